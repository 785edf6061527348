"""The OCP's hard bounds leave every step a feasible QP (issue 28, item 5: the solver
failures on curves). A bound no plan can meet is not a hard case for the solver but a
mistake of the bounds: HPIPM stops with "minimum step" and the step falls back."""

import numpy as np
import pytest

from react_mpc import EgoState, Participant, Planner
from react_mpc.ocp.instance import StepScene, instantiate
from react_mpc.planner.modes import select_mode
from react_mpc.planner.supervisor import Decision
from react_mpc.sim.scenario import scenario_from_data
from react_mpc.vehicle.limits import grip_usage


def curve_road(radius: float = 25.0):
    data = {"name": "curve", "duration": 0.1, "ego": {"x": 0.0, "y": 0.0, "speed_kmh": 0.0},
            "road": {"type": "curved", "lanes": 2, "lane_width": 3.5,
                     "pieces": [{"length": 30.0}, {"length": 60.0, "radius": radius}]},
            "annotations": {"hazardous": False}}
    from pathlib import Path
    return scenario_from_data(data, Path("curve.toml")).road.road


@pytest.mark.parametrize("start, expected", [(5.0, {"ok"}), (20.0, {"ok", "constraint_violation"})])
def test_a_car_stopped_ahead_of_a_tight_curve_is_planned_for_not_a_failed_solve(start, expected):
    # 54 km/h towards a 25 m curve, a car stopped in the lane 25 m ahead: emergency braking.
    # The curve-speed bound asked for the mode's full braking at the jerk limit — one
    # admissible speed profile, and one the friction rows forbid: every solve failed.
    road = curve_road()
    planner = Planner()
    x, y = road.from_frame(start, 0.0)
    px, py = road.from_frame(start + 25.0, 0.0)
    ego = EgoState(x=float(x), y=float(y), heading=float(road.heading_along(start)), speed=15.0,
                   acceleration=0.0, steering=0.0)
    stopped = Participant(kind="car", x=float(px), y=float(py), heading=float(road.heading_along(start + 25.0)),
                          speed=0.0, id=1)
    plan = planner.step(ego, [stopped], road, desired_speed=15.0)
    assert plan.mode == "emergency"
    # in the curve (start 20 m: 5 m into it) one real-time iteration may still overshoot
    # the friction row, and a verified fallback brakes instead — but the QP is solved
    assert plan.status in expected, plan.detail
    assert plan.controls[:, 0].min() < -5.0  # it does brake hard


def test_the_friction_rows_admit_the_least_grip_the_rate_limits_allow():
    # At 25 m/s with the steering in force far beyond the lateral limit, the rate limit
    # keeps the grip use above 1 for some stages; the planned bound of those stages must
    # still admit the least use the rates allow (it was 0.9 × that: no feasible point).
    from react_mpc import Road

    planner = Planner()
    v, dt = planner.vehicle, planner.parameters.dt
    road = Road.straight(lanes=2)
    applied = np.array([-6.0, 0.25])
    ego = EgoState(x=0.0, y=0.0, heading=0.0, speed=25.0, acceleration=applied[0], steering=applied[1])
    problem, _ = planner._problem(1, planner._boundaries(road))
    scene = StepScene(ego=ego, others=(), predicted=np.zeros((0, planner.horizon + 1, 4)), road=road,
                      x0=np.array([0.0, 0.0, 0.0, 25.0]), heading_ref=0.0, applied=applied, curve=None, risk_scale=1.0)
    mode = select_mode(Decision("nominal", 0, 0, "F", 25.0), 0, road, planner.parameters, v)
    states = np.column_stack([25.0 * dt * np.arange(planner.horizon + 1), np.zeros((planner.horizon + 1, 2)),
                              np.full(planner.horizon + 1, 25.0)])
    instance = instantiate(problem, scene, mode, states, planner.parameters.weights, v)
    steps = np.arange(1, planner.horizon + 1)
    # the inputs nearest zero the rates reach, at the stage's start speed (the row's second end)
    accel = np.minimum(applied[0] + v.max_jerk * dt * steps, 0.0)
    steer = np.maximum(applied[1] - v.max_steer_rate * dt * steps, 0.0)
    start_speed = 25.0 + dt * np.cumsum(accel) - dt * accel
    least = grip_usage(start_speed, accel, steer, v)
    assert least[0] > 1.0  # the rates do hold it beyond the circle at first
    upper = instance.bounds[3][problem.grip_rows].reshape(-1, 2)
    assert np.all(upper[:, 1] >= least - 1e-9)
