import math

import numpy as np
import pytest

from react_mpc.planner.prediction import predict
from react_mpc.scene import Road
from tests.helpers import car


def test_constant_velocity_is_a_straight_line_at_the_current_speed():
    out = predict([car(1.0, 2.0, 10.0, heading=math.pi / 2)], horizon=10, dt=0.1)[0]
    assert out.shape == (11, 4)
    np.testing.assert_allclose(out[:, 0], 1.0, atol=1e-12)
    np.testing.assert_allclose(out[:, 1], 2.0 + 10.0 * 0.1 * np.arange(11))
    np.testing.assert_allclose(out[:, 3], 10.0)


def test_constant_acceleration_stops_a_braking_participant_without_reversing():
    out = predict([car(0.0, 0.0, 6.0, acceleration=-4.0)], horizon=30, dt=0.1, model="constant_acceleration")[0]
    stop_distance = 6.0**2 / (2 * 4.0)  # v²/2a
    assert out[-1, 0] == pytest.approx(stop_distance)
    assert out[-1, 3] == 0.0
    assert np.all(np.diff(out[:, 0]) >= 0.0)


def test_constant_turn_rate_stays_on_its_circle():
    speed, omega = 8.0, 0.4
    out = predict([car(0.0, 0.0, speed, yaw_rate=omega)], horizon=30, dt=0.1, model="constant_turn_rate")[0]
    radius = speed / omega  # centre of the turn at (0, R)
    np.testing.assert_allclose(np.hypot(out[:, 0], out[:, 1] - radius), radius, rtol=1e-12)
    np.testing.assert_allclose(out[:, 2], omega * 0.1 * np.arange(31))


def test_lane_following_ends_a_lane_change_in_the_target_lane():
    road = Road.straight(lanes=3, lane_width=3.75)
    heading = 0.12  # drifting left out of lane 0 at 20 m/s: 2.4 m/s across
    out = predict([car(0.0, 0.5, 20.0, heading=heading)], horizon=30, dt=0.1, model="lane_following", road=road)[0]
    arrive = (3.75 - 0.5) / (20.0 * math.sin(heading))
    settled = out[np.arange(31) * 0.1 > arrive]
    np.testing.assert_allclose(settled[:, 1], 3.75)  # lane 1's centre, not on into lane 2
    np.testing.assert_allclose(settled[:, 2], 0.0)
    np.testing.assert_allclose(np.diff(out[:, 0]), 20.0 * math.cos(heading) * 0.1)
    constant = predict([car(0.0, 0.5, 20.0, heading=heading)], horizon=30, dt=0.1)[0]
    assert constant[-1, 1] > 7.0  # where constant velocity has it: the far lane


def test_lane_following_leaves_crossing_traffic_and_lane_keepers_at_constant_velocity():
    road = Road.straight(lanes=2)
    for participant in (car(10.0, -8.0, 6.0, heading=math.pi / 2), car(5.0, 3.5, 9.0, heading=math.pi)):
        np.testing.assert_allclose(predict([participant], 20, 0.1, model="lane_following", road=road),
                                   predict([participant], 20, 0.1))
    with pytest.raises(ValueError, match="needs the road"):
        predict([car(0.0, 0.0, 5.0)], 10, 0.1, model="lane_following")


def test_an_external_trajectory_is_completed_with_heading_and_speed():
    t = 0.1 * np.arange(31)
    supplied = np.column_stack([5.0 * t, 5.0 * t])  # 45° at 5·√2 m/s
    out = predict([car(0, 0, 0.0), car(50, 0, 3.0)], horizon=30, dt=0.1, supplied=[supplied, None])
    np.testing.assert_allclose(out[0, :, 2], math.pi / 4)
    np.testing.assert_allclose(out[0, :, 3], 5.0 * math.sqrt(2))
    np.testing.assert_allclose(out[1, -1, 0], 50 + 3.0 * 3.0)  # None: the motion model


@pytest.mark.parametrize(
    "supplied, match",
    [
        ([np.zeros((10, 2))], r"predictions\[0\] must have shape \(31, 2\.\.4\)"),
        ([np.full((31, 2), np.nan)], r"predictions\[0\] must be finite"),
        ([np.zeros((31, 4)) - 1.0], r"predictions\[0\] speeds"),
        ([], r"one entry per participant \(1\), got 0"),
        ("abc", r"predictions must be a sequence"),
    ],
)
def test_bad_external_predictions_name_the_entry(supplied, match):
    with pytest.raises(ValueError, match=match):
        predict([car(0, 0, 1.0)], horizon=30, dt=0.1, supplied=supplied)


def test_a_supplied_standstill_keeps_the_participants_heading():
    parked = car(10.0, 0.0, 0.0, heading=math.pi / 2)
    out = predict([parked], horizon=30, dt=0.1, supplied=[np.tile([10.0, 0.0], (31, 1))])[0]
    np.testing.assert_allclose(out[:, 2], math.pi / 2)
    np.testing.assert_allclose(out[:, 3], 0.0)


def test_lane_following_starts_from_the_current_state_even_with_no_lane_to_enter():
    road = Road.straight(lanes=2, lane_width=3.5)  # lane centres 0 and 3.5
    drifting_out = car(0.0, 3.8, 20.0, heading=0.1)  # past the last centre, moving further left
    out = predict([drifting_out], horizon=10, dt=0.1, model="lane_following", road=road)[0]
    np.testing.assert_allclose(out[0], [0.0, 3.8, 0.1, 20.0])
    np.testing.assert_allclose(out[1:, 1], 3.8)  # it keeps its place on the road from then on


def test_a_lane_follower_on_a_noisy_map_road_travels_at_its_speed():
    """The lane-following prediction converts the speed along the lane to one along s with
    the road's 10 m turn (design choice 54), not a short arc's noisy curvature (which
    sent a car at 20 m/s in the left lane up to 1.2 m too far in 3 s)."""
    from tests.vehicle.test_lane_keeping import noisy_straight_road
    road = noisy_straight_road()
    errors = []
    for s0 in np.arange(20.0, 140.0, 1.0):
        x, y = road.from_frame(s0, 3.5)
        out = predict([car(float(x), float(y), 20.0, heading=float(road.heading_along(s0)))], horizon=30, dt=0.1,
                      model="lane_following", road=road)[0]
        errors.append(abs(float(road.to_frame(out[-1, 0], out[-1, 1])[0]) - s0 - 60.0))
    assert max(errors) < 0.3
