"""The IPOPT backend converges on the reference scene of ``bench latency --peers``.

Behind a slower car the ego settles where the car's energy of eq. 4 (|v_j|² + β·cosθ·|v_ij|²,
the car receding) crosses zero. Clamped by an exact max, the objective had a kink there:
IPOPT, which assumes a twice-differentiable problem, cycled at the kink and hit its
200-iteration cap at steps 40 and 41 of the loop (then a fallback). The clamp's corner is
rounded now (``risk.field.positive_part``)."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from react_mpc.bench.peers import ProjectPeer, scene
from react_mpc.params import risk_parameters
from react_mpc.risk import field
from react_mpc.vehicle.plant import Plant


def test_the_ipopt_planner_converges_at_every_step_of_the_scene():
    peer = ProjectPeer("ipopt")
    ego, car, _ = scene()
    plant = Plant("sedan", 0.1, np.zeros(2))
    state = np.array([ego.x, ego.y, ego.heading, ego.speed, 0.0, 0.0])
    statuses, iterations = [], []
    for _ in range(45):  # past steps 40 and 41, where the iteration cap was hit
        out = peer.step(state, car)
        statuses.append(peer.plan.status)
        iterations.append(peer.plan.iterations)
        applied = plant.command(out["control"])
        state = np.r_[plant.step(state[:4]), applied]
        car = dataclasses.replace(car, x=car.x + car.speed * 0.1)
    assert statuses == ["ok"] * 45, [(k, s, i) for k, (s, i) in enumerate(zip(statuses, iterations)) if s != "ok"]
    assert max(iterations) < 200  # IPOPT's max_iter: none at the cap


def test_the_energy_clamp_is_exact_outside_its_band_and_smooth_inside():
    width = risk_parameters().field.energy_smoothing
    positive_part, NUMPY, CASADI = field.positive_part, field.NUMPY, field.CASADI
    values = np.array([-50.0, -width, -0.3 * width, 0.0, 0.4 * width, width, 2 * width, 400.0])
    smooth = positive_part(values, width, NUMPY)
    outside = np.abs(values) >= width
    assert np.array_equal(smooth[outside], np.maximum(values, 0.0)[outside])
    assert np.all(smooth >= np.maximum(values, 0.0)) and np.all(smooth <= np.maximum(values, 0.0) + width / 4)
    e = ca.SX.sym("e")
    slope = ca.Function("d", [e], [ca.gradient(positive_part(e, width, CASADI), e)])
    for at in (-width, width, 0.0):  # no jump of the derivative anywhere, at 0 above all
        below, above = float(slope(at - 1e-7)), float(slope(at + 1e-7))
        assert above == pytest.approx(below, abs=1e-6)
