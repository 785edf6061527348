"""The vehicle's limits: the actuators' reach, the friction ellipse and the rate check."""

import re
from pathlib import Path

import numpy as np
import pytest

from react_mpc.params import vehicle_parameters
from react_mpc.vehicle import grip_usage, limit_controls, rate_exceeded

SEDAN = vehicle_parameters("sedan")
DT = 0.1


def test_a_command_within_reach_is_delivered_as_it_is():
    assert limit_controls([0.5, 0.01], [0.4, 0.0], SEDAN, DT).tolist() == [0.5, 0.01]


def test_a_command_out_of_reach_is_held_to_the_rate_limits_from_the_applied_inputs():
    delivered = limit_controls([-100.0, 10.0], [0.0, 0.0], SEDAN, DT)
    assert delivered[0] == pytest.approx(-SEDAN.max_jerk * DT)
    assert delivered[1] == pytest.approx(SEDAN.max_steer_rate * DT)


def test_the_magnitude_limits_hold_when_the_rates_would_reach_beyond_them():
    near = [-SEDAN.max_brake + 0.1, SEDAN.max_steer - 0.01]
    delivered = limit_controls([-100.0, 10.0], near, SEDAN, DT)
    assert delivered.tolist() == [-SEDAN.max_brake, SEDAN.max_steer]


def test_grip_usage_is_one_at_full_braking_straight_ahead():
    assert grip_usage(10.0, -SEDAN.max_brake, 0.0, SEDAN) == pytest.approx(1.0)


def test_the_rate_check_flags_the_stage_that_changes_too_fast_unless_the_car_stops():
    states = np.array([[0.0, 0.0, 0.0, 10.0], [1.0, 0.0, 0.0, 10.0], [2.0, 0.0, 0.0, 10.0]])
    controls = np.array([[0.0, 0.0], [-SEDAN.max_jerk * DT * 2, SEDAN.max_steer_rate * DT * 2]])
    jerk, steering = rate_exceeded(states, controls, [0.0, 0.0], SEDAN, DT)
    assert jerk.tolist() == [False, True] and steering.tolist() == [False, True]
    states[2, 3] = 0.0  # braking that stops the car within the stage is cut short: no jerk
    jerk, _ = rate_exceeded(states, controls, [0.0, 0.0], SEDAN, DT)
    assert jerk.tolist() == [False, False]


# --- the lateral limit: one formula, the model's own (issue 28) ----------------------------
_TAN_FORM = re.compile(r"tan\s*\(?\s*δ\s*\)?\s*/\s*(L|wheelbase)\b")


def test_the_lateral_limit_is_documented_as_the_formula_it_is_enforced_on():
    """It was documented as v² tan δ / L but enforced as v² sin β / l_r (61 fallback plans
    beyond the documented one by up to 0.2 m/s²): every parameter file, doc and comment
    names the enforced one."""
    root = Path(__file__).resolve().parents[2]
    # (docs/design-choices.md names the formula it is not, in the entry that chose)
    docs = [path for path in root.glob("docs/*.md") if path.name != "design-choices.md"]
    files = [root / "README.md", *docs, *root.glob("models/*.toml"), *root.glob("react_mpc/**/*.py")]
    stating = [f"{path.relative_to(root)}:{n}" for path in files
               for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1) if _TAN_FORM.search(line)]
    assert not stating, stating
    vehicles = (root / "models" / "vehicles.toml").read_text(encoding="utf-8")
    assert "max_lateral_accel = 7.0     # tyre limit on v^2 * sin(β) / lr" in vehicles


def test_a_plans_lateral_acceleration_is_speed_times_yaw_rate_and_within_the_limit():
    """The enforced a_lat = v² sin β / l_r is what the vehicle feels driving a plan, v·ψ̇: on
    the README's swerve (a stopped car 24 m ahead at 50 km/h) the plan's controls driven by
    the bicycle turn each stage by lateral_acceleration / v̄ · dt (v̄ its mean speed); at each
    stage's fastest speed the plan keeps the limit, which the v² tan δ / L it was documented
    as does not measure."""
    from react_mpc import EgoState, Participant, Planner, Road
    from react_mpc.vehicle.bicycle import lateral_acceleration

    planner = Planner()
    plan = planner.step(EgoState(x=0.0, y=0.0, heading=0.0, speed=13.9),
                        [Participant(kind="car", x=24.0, y=0.0, heading=0.0, speed=0.0)], Road.straight(lanes=2),
                        desired_speed=13.9)
    steer = plan.controls[:, 1]
    assert plan.status == "ok" and np.abs(steer).max() > 0.05  # a swerve, not a straight line
    driven = planner.model.rollout(plan.states[0], plan.controls)
    v = driven[:, 3]
    mean = (v[:-1] + v[1:]) / 2
    yaw_rate = np.diff(driven[:, 2]) / plan.dt
    np.testing.assert_allclose(mean * yaw_rate, lateral_acceleration(mean, steer, SEDAN), rtol=1e-9, atol=1e-9)
    fastest = np.maximum(plan.states[:-1, 3], plan.states[1:, 3])
    enforced = np.abs(lateral_acceleration(fastest, steer, SEDAN))
    assert enforced.max() <= SEDAN.max_lateral_accel * 1.01  # verification's own tolerance
    assert np.all(np.abs(fastest**2 * np.tan(steer) / SEDAN.wheelbase) >= enforced)  # larger by 1/cos β
