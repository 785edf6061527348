"""Kinematic bicycle model, centre-of-gravity reference, in CasADi.

States (x, y, ψ, v): position of the centre of gravity [m], heading [rad], speed [m/s].
Controls (a, δ): longitudinal acceleration [m/s²], front steering angle [rad].

    β = atan(l_r / L · tan δ)          slip angle at the centre of gravity
    ẋ = v cos(ψ + β),  ẏ = v sin(ψ + β),  ψ̇ = v sin β / l_r,  v̇ = a

Discretised with one classical Runge–Kutta (RK4) step of length ``dt``. The functions
are built once per (parameters, dt) and reused by the planner (symbolically) and by the
simulator (numerically), so the plant and the prediction model are the same mathematics.
"""

from __future__ import annotations

from functools import cached_property

import casadi as ca
import numpy as np

from .. import _validate as check
from .._casadi import NumpyFunction
from ..params import VehicleParameters, vehicle_parameters

STATES = ("x", "y", "heading", "speed")
CONTROLS = ("acceleration", "steering")


class KinematicBicycle:
    """The continuous and RK4-discretised bicycle for one vehicle and one step length."""

    def __init__(self, parameters: VehicleParameters | str = "sedan", dt: float = 0.1):
        self.parameters = vehicle_parameters(parameters) if isinstance(parameters, str) else parameters
        if not isinstance(self.parameters, VehicleParameters):
            raise ValueError(f"parameters must be VehicleParameters or a set name, got {parameters!r}")
        self.dt = check.positive("KinematicBicycle.dt", dt)

    def derivative(self, state, control):
        """Right-hand side ẋ = f(x, u) for CasADi or numeric column vectors."""
        lr, wheelbase = self.parameters.lr, self.parameters.wheelbase
        heading, speed = state[2], state[3]
        slip = ca.atan(lr / wheelbase * ca.tan(control[1]))
        return ca.vertcat(
            speed * ca.cos(heading + slip),
            speed * ca.sin(heading + slip),
            speed * ca.sin(slip) / lr,
            control[0],
        )

    @cached_property
    def continuous(self) -> ca.Function:
        x, u = ca.SX.sym("x", 4), ca.SX.sym("u", 2)
        return ca.Function("bicycle", [x, u], [self.derivative(x, u)], ["x", "u"], ["dx"])

    @cached_property
    def discrete(self) -> ca.Function:
        """x_{k+1} = F(x_k, u_k): one RK4 step of length dt, controls held constant."""
        x, u = ca.SX.sym("x", 4), ca.SX.sym("u", 2)
        f, h = self.continuous, self.dt
        k1 = f(x, u)
        k2 = f(x + h / 2 * k1, u)
        k3 = f(x + h / 2 * k2, u)
        k4 = f(x + h * k3, u)
        return ca.Function("bicycle_rk4", [x, u], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)], ["x", "u"], ["x_next"])

    @cached_property
    def _discrete_numpy(self) -> NumpyFunction:
        return NumpyFunction(self.discrete)

    def step(self, state: np.ndarray, control: np.ndarray) -> np.ndarray:
        """One numeric step of the plant. The vehicle does not reverse: braking that would
        carry the speed below zero within the step is limited to stop it exactly at the
        step's end (the planner enforces v >= 0 as a constraint instead)."""
        state = np.asarray(state, float)
        control = np.array(control, float)
        control[0] = max(control[0], -state[3] / self.dt)
        out = self._discrete_numpy(state, control)[0]
        out[3] = max(out[3], 0.0)  # round-off only
        return out

    def rollout(self, state: np.ndarray, controls: np.ndarray) -> np.ndarray:
        """States (N+1, 4) from ``state`` under ``controls`` (N, 2)."""
        states = [np.asarray(state, float)]
        for control in np.asarray(controls, float):
            states.append(self.step(states[-1], control))
        return np.array(states)


def lateral_steer_limit(speed, lateral_accel: float, vehicle: VehicleParameters):
    """The largest |δ| whose lateral acceleration v·ψ̇ = v² sin β / l_r, β = atan(l_r/L · tan δ),
    stays within ``lateral_accel`` at ``speed`` in the kinematic bicycle above,
    capped by the vehicle's steering limit."""
    speed = np.maximum(np.asarray(speed, float), 1e-3)
    sin_beta = np.minimum(lateral_accel * vehicle.lr / speed**2, 1.0)
    delta = np.arctan(vehicle.wheelbase / vehicle.lr * np.tan(np.arcsin(sin_beta)))
    return np.minimum(delta, vehicle.max_steer)


def lateral_acceleration(speed, steering, vehicle: VehicleParameters):
    """v² sin β / l_r of the kinematic bicycle [m/s²] (signed: left positive); numpy, or a
    CasADi expression for symbolic arguments (the OCP's friction circle)."""
    if isinstance(speed, (ca.SX, ca.MX)) or isinstance(steering, (ca.SX, ca.MX)):
        return speed**2 * ca.sin(ca.atan(vehicle.lr / vehicle.wheelbase * ca.tan(steering))) / vehicle.lr
    beta = np.arctan(vehicle.lr / vehicle.wheelbase * np.tan(np.asarray(steering, float)))
    return np.asarray(speed, float) ** 2 * np.sin(beta) / vehicle.lr


def steer_for_curvature(curvature, vehicle: VehicleParameters):
    """The steering angle δ [rad] whose steady circle has path curvature κ [1/m] (left +) in
    the bicycle above: κ = sin β / l_r, δ = atan(L / l_r · tan β) — the feed-forward that
    holds a curved lane, capped at the steering limit."""
    sin_beta = np.clip(np.asarray(curvature, float) * vehicle.lr, -0.99, 0.99)
    delta = np.arctan(vehicle.wheelbase / vehicle.lr * np.tan(np.arcsin(sin_beta)))
    return np.clip(delta, -vehicle.max_steer, vehicle.max_steer)
