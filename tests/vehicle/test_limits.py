"""The vehicle's limits: the actuators' reach, the friction ellipse and the rate check."""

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
