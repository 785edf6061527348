"""Backends agree, the real-time plan is dynamically consistent, failures fall back safely."""

import numpy as np
import pytest

from react_mpc import EgoState, Planner, controller_parameters
from react_mpc.ocp.solvers import SolverResult
from tests.helpers import car, ego_at
from tests.planner_loop import run


@pytest.mark.parametrize("scene", [[], [car(40.0, 0.0, 10.0)]], ids=["free", "slower lead"])
def test_rti_and_ipopt_agree_on_simple_problems(two_lane_road, scene):
    ego = ego_at(12.0, y=0.3)
    plans = {b: Planner(backend=b).step(ego, scene, two_lane_road, desired_speed=14.0) for b in ("rti", "ipopt")}
    assert all(p.status == "ok" for p in plans.values())
    difference = np.abs(plans["rti"].controls[0] - plans["ipopt"].controls[0])
    assert difference[0] < 0.02 and difference[1] < 0.005  # [m/s²], [rad]
    assert np.abs(plans["rti"].states - plans["ipopt"].states).max() < 0.1


def test_hpipm_and_osqp_subproblems_give_the_same_plan(two_lane_road):
    ego = ego_at(12.0, y=0.3)
    # OSQP is slow on this problem (docs/performance.md); the iteration cap here is about agreement, not speed.
    plans = [Planner(controller_parameters().replace(qp_solver=qp, osqp_max_iter=100000))
             .step(ego, [], two_lane_road, desired_speed=14.0) for qp in ("hpipm", "osqp")]
    assert all(p.status == "ok" for p in plans)
    assert np.abs(plans[0].controls[0] - plans[1].controls[0]).max() < 0.05  # OSQP stops at eps = 1e-4


def test_real_time_plans_are_dynamically_consistent_every_step(two_lane_road):
    plans, _ = run(Planner(), ego_at(13.9), [car(30.0, 0.0, 5.0)], two_lane_road, 30, desired_speed=13.9)
    assert max(p.defect for p in plans) < 0.05


def test_an_impossible_deadline_gives_a_flagged_finite_fallback_and_the_planner_recovers(two_lane_road):
    planner = Planner(deadline=1e-9)
    ego = ego_at(13.9)
    plan = planner.step(ego, [car(30.0, 0.0, 0.0)], two_lane_road, desired_speed=13.9)
    assert plan.fallback and plan.status == "deadline" and "full braking" in plan.detail
    assert np.all(np.isfinite(plan.states)) and np.all(np.isfinite(plan.controls))
    # full braking, reached at the jerk limit from the brakes released (the actuators' own rate)
    v = planner.vehicle
    assert plan.controls[0][0] == pytest.approx(-v.max_jerk * planner.parameters.dt)
    # full braking, less only what the friction ellipse gives to the lane-keeping steering
    from react_mpc.ocp.problem import grip_usage

    assert plan.controls[:, 0].min() == pytest.approx(-v.max_brake, abs=1e-3)
    fastest = np.maximum(plan.states[:-1, 3], plan.states[1:, 3])
    assert np.all(grip_usage(fastest, plan.controls[:, 0], plan.controls[:, 1], v) <= 1.0 + 1e-9)
    planner.deadline = None  # read at every step
    assert planner.step(ego, [car(30.0, 0.0, 0.0)], two_lane_road, desired_speed=13.9).status == "ok"


@pytest.mark.parametrize("failure", ["raises", "nan"])
def test_a_broken_solver_never_breaks_the_loop(two_lane_road, monkeypatch, failure, caplog):
    planner = Planner()
    ego, scene = ego_at(10.0), [car(40.0, 0.0, 8.0)]
    healthy = planner.step(ego, scene, two_lane_road)
    assert healthy.status == "ok"
    _, solver = next(iter(planner._problems.values()))

    def broken(z, p, bounds, iterations, deadline):
        if failure == "raises":
            raise RuntimeError("injected")
        return SolverResult(np.full_like(z, np.nan), "ok", "injected", 1, 1e-3)

    monkeypatch.setattr(solver, "solve", broken)
    with caplog.at_level("DEBUG", logger="react_mpc.planner"):
        plan = planner.step(ego, scene, two_lane_road)
    assert plan.status == ("error" if failure == "raises" else "non_finite")
    assert any(f"plan status {plan.status}" in r.getMessage() for r in caplog.records)  # logged, not printed
    assert "shifted previous plan" in plan.detail  # the previous plan is still collision-free
    assert np.all(np.isfinite(plan.states)) and np.all(np.isfinite(plan.controls))
    monkeypatch.undo()
    assert planner.step(ego, scene, two_lane_road).status == "ok"


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(desired_speed=-1.0), r"desired_speed must be >= 0, got -1.0"),
        (dict(desired_speed=float("nan")), r"desired_speed must be finite, got nan"),
        (dict(braking=2.0), r"braking must lie in \[0.0, 1.0\], got 2.0"),
        (dict(predictions=[np.zeros((3, 2))]), r"predictions\[0\] must have shape \(31, 2\.\.4\)"),
    ],
)
def test_bad_step_input_is_named(two_lane_road, kwargs, match):
    with pytest.raises(ValueError, match=match):
        Planner().step(ego_at(10.0), [car(30.0, 0.0, 8.0)], two_lane_road, **kwargs)


def test_bad_planner_configuration_is_named():
    with pytest.raises(ValueError, match="Planner.backend must be one of rti, ipopt"):
        Planner(backend="acados")
    with pytest.raises(ValueError, match="unknown parameter set 'lorry'"):
        Planner(vehicle="lorry")


def test_the_braking_fallback_keeps_the_jerk_and_steering_rate_limits(two_lane_road):
    planner = Planner(deadline=1e-9)  # every step falls back
    ego = EgoState(x=0.0, y=0.8, heading=0.1, speed=13.9, acceleration=1.0, steering=0.05)
    plan = planner.step(ego, [car(30.0, 0.0, 0.0)], two_lane_road, desired_speed=13.9)
    assert plan.fallback and "full braking" in plan.detail
    v, dt = planner.vehicle, planner.parameters.dt
    inputs = np.vstack([[ego.acceleration, ego.steering], plan.controls])
    # At standstill the braking stops taking effect (the speed, not the jerk, ends it).
    moving = (plan.states[1:, 3] > 1e-9) & (plan.states[:-1, 3] > 1e-9)
    assert np.all(np.abs(np.diff(inputs[:, 0]))[moving] <= v.max_jerk * dt + 1e-9)
    assert np.all(np.abs(np.diff(inputs[:, 1])) <= v.max_steer_rate * dt + 1e-9)
    # full braking, less only what the friction ellipse gives to the lane-keeping steering
    from react_mpc.ocp.problem import grip_usage

    assert plan.controls[:, 0].min() == pytest.approx(-v.max_brake, abs=1e-3)
    fastest = np.maximum(plan.states[:-1, 3], plan.states[1:, 3])
    assert np.all(grip_usage(fastest, plan.controls[:, 0], plan.controls[:, 1], v) <= 1.0 + 1e-9)


def test_random_dense_scenes_always_yield_finite_plans(two_lane_road):
    rng = np.random.default_rng(7)
    planner = Planner()
    for _ in range(15):
        scene = [car(float(rng.uniform(-15, 30)), float(rng.uniform(-2, 5)), float(rng.uniform(0, 20)),
                     heading=float(rng.uniform(-1, 1))) for _ in range(int(rng.integers(0, 6)))]
        plan = planner.step(ego_at(float(rng.uniform(0, 20))), scene, two_lane_road)
        assert np.all(np.isfinite(plan.states)) and np.all(np.isfinite(plan.controls))
        assert all(np.isfinite(v) for v in plan.cost.values())


@pytest.mark.parametrize("state", [dict(speed=0.0, acceleration=-5.0), dict(speed=0.5, acceleration=-8.0),
                                   dict(speed=0.0, acceleration=-8.0), dict(speed=0.2, acceleration=-8.0, steering=0.5),
                                   dict(speed=40.0, acceleration=3.0), dict(speed=13.9, acceleration=-8.0)],
                         ids=["stopped-braking", "stopping-full", "stopped-full", "stopping-steered", "top-speed",
                              "full-braking"])
@pytest.mark.parametrize("ahead", [False, True], ids=["free", "slower-car-ahead"])
def test_the_problem_is_feasible_from_every_state_the_plant_reaches(two_lane_road, state, ahead):
    # Stopped with the brakes still applied, or at top speed still accelerating, the jerk
    # limit makes v >= 0 (v <= v_max) unreachable at the first stages: a hard bound there
    # made the QP infeasible. The plan never reverses and keeps the speed limit.
    others = [car(25.0, 0.0, max(state["speed"] - 2.0, 0.0))] if ahead else []  # avoidable: 2 m/s slower
    plan = Planner().step(EgoState(x=0.0, y=0.0, heading=0.0, **state), others, two_lane_road, desired_speed=10.0)
    assert plan.status == "ok" and plan.safe, plan.detail
    assert plan.states[:, 3].min() >= 0.0
    assert plan.states[-1, 3] <= Planner().vehicle.max_speed + 1e-9


def test_the_risk_term_s_qp_curvature_is_convex_and_bends_along_its_slope():
    from react_mpc.ocp.solvers import positive_part, risk_curvature

    rng = np.random.default_rng(3)
    raw = rng.normal(size=(20, 4, 4))
    hessians = 0.5 * (raw + np.swapaxes(raw, 1, 2))  # indefinite, as on the flank of a field
    gradients = rng.normal(size=(20, 4))
    values = rng.uniform(0.01, 2.0, size=20)
    blocks = risk_curvature(hessians, gradients, values)
    assert np.all(np.linalg.eigvalsh(blocks) >= -1e-9)  # a convex QP
    along = np.einsum("ki,kij,kj->k", gradients, blocks, gradients)
    slope = np.sum(gradients**2, axis=1)
    assert np.all(along >= slope**2 / (2.0 * values) - 1e-9)  # the Gauss-Newton curvature of U = (sqrt U)^2
    flat = risk_curvature(hessians, np.zeros((20, 4)), values)  # no slope: the exact curvature's positive part
    assert np.allclose(flat, positive_part(hessians))
    # U falling to 0 at a finite slope (a participant's energy at its clamp): bounded
    from react_mpc.ocp.solvers import RISK_FLOOR
    vanishing = risk_curvature(hessians, gradients, np.zeros(20))
    assert np.all(np.isfinite(vanishing))
    assert np.allclose(np.einsum("ki,kij,kj->k", gradients, vanishing - positive_part(hessians), gradients),
                       slope**2 / (2.0 * RISK_FLOOR))


def test_a_qp_the_fast_hpipm_mode_stalls_on_is_solved_again_in_its_robust_mode(two_lane_road):
    # HPIPM's fast mode stopped at its iteration limit on feasible QPs (emergency braking at
    # speed on curves, a quarter of the fuzz campaign's remaining solver failures there):
    # the same QP is solved again in the robust mode, within the same iteration limit.
    class Stalled:  # the fast mode, reporting its iteration limit
        def __init__(self, call):
            self._call = call

        def __call__(self, *args):
            return self._call(*args)

        def stats(self):
            return {"success": False, "return_status": 1, "iter_count": 50}

    planner = Planner()
    for _, solver in planner._problems.values():
        solver._qp._call = Stalled(solver._qp._call)
    plan = planner.step(ego_at(15.0), [], two_lane_road, desired_speed=15.0)
    assert plan.status == "ok", plan.detail
    assert "robust mode: 0" in plan.detail
    assert np.all(np.isfinite(plan.controls))
