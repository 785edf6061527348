"""Risk map, warnings and messages (§3.1.2, §3.2, Algorithm 1) on the paper's situations."""

import math

import numpy as np
import pytest

from react_mpc import EgoState, Participant, Road, assess
from react_mpc.risk import SECTORS

from tests.helpers import car, ego_at

KMH = 1 / 3.6


def test_public_surface_as_documented(two_lane_road):
    ego = EgoState(x=0.0, y=0.0, heading=0.0, speed=5.3)
    lead = Participant(kind="car", x=15.0, y=0.0, heading=0.0, speed=5.0)
    a = assess(ego, [lead], two_lane_road)
    assert a.level in (0, 1, 2)
    assert a.direction in SECTORS
    assert 0.0 <= a.risk <= 1.0 and a.raw_risk >= 0.0
    assert isinstance(a.message, str) and a.message
    assert set(a.sector_risks) == set(SECTORS)
    assert a.map.total.shape == a.map.world_x.shape
    with pytest.raises(TypeError):
        a.sector_risks["F"] = 0.0  # the result is immutable
    with pytest.raises(ValueError, match="read-only"):
        a.map.participant_risk[0, 0, 0] = 0.0


def test_steady_lead_at_15_m_is_safe(two_lane_road):
    ego = ego_at(19 * KMH)
    lead = car(15.0 + 4.5, 0.0, 18 * KMH)  # 15 m bumper-to-bumper gap (Table 3)
    assert assess(ego, [lead], two_lane_road).level == 0


def gap(ego_x, lead_x, length=4.5):
    return lead_x - ego_x - length


def test_hard_braking_lead_escalates_to_warning_then_emergency_before_the_gap_closes(two_lane_road):
    """Ego keeps 19 km/h (no reaction); the lead brakes at 6 m/s² from 18 km/h, 15 m ahead."""
    dt, ego_x, lead_x, lead_v = 0.05, 0.0, 19.5, 18 * KMH
    ego_v = 19 * KMH
    levels = []
    while gap(ego_x, lead_x) > 2.0:
        a = assess(ego_at(ego_v, x=ego_x), [car(lead_x, 0.0, lead_v)], two_lane_road)
        levels.append((a.level, a.direction))
        ego_x += ego_v * dt
        lead_x += lead_v * dt
        lead_v = max(lead_v - 6.0 * dt, 0.0)
    sequence = [level for level, _ in levels]
    assert sequence[0] == 0
    assert 1 in sequence and 2 in sequence
    assert sequence.index(1) < sequence.index(2)
    assert all(direction == "F" for level, direction in levels if level == 2)


def cut_in_history(two_lane_road, steps=60, dt=0.05, ahead=15.0, v=30 * KMH, u=15 * KMH):
    """Ego in the left lane at ``v``; a slower car (``u``) in the right lane ``ahead`` m in front
    (centres) moves across at ~1 m/s (paper Fig. 3: the cutter is slower than the ego)."""
    heading = math.asin(1.0 / u)
    ego_x, other_x, other_y = 0.0, ahead, 0.0
    history = []
    for _ in range(steps):
        ego = ego_at(v, x=ego_x, y=3.5)
        other = car(other_x, other_y, u, heading)
        history.append((ego, other, assess(ego, [other], two_lane_road)))
        ego_x += v * dt
        other_x += u * math.cos(heading) * dt
        other_y += u * math.sin(heading) * dt
    return history


def test_cut_in_from_the_right_warns_while_the_car_is_still_crossing_the_line(two_lane_road):
    history = cut_in_history(two_lane_road)
    first = next((ego, other, a) for ego, other, a in history if a.level >= 1)
    ego, other, a = first
    assert a.direction in ("F", "FR", "R")  # where the cutter is now, seen from the ego
    assert a.dominant is other and "cutting in" in a.message
    line = 1.75
    assert abs(other.y - line) < other.width / 2 + 0.9  # the car's body is still on the lane line
    assert other.y < 3.5 - 1.75  # its centre has not yet entered the ego lane


def test_fast_vehicle_from_behind_is_reported_from_the_rear(two_lane_road):
    ego = ego_at(15 * KMH)
    rear = car(-12.0, 0.0, 20 * KMH)  # 7.5 m gap, closing at 5 km/h
    a = assess(ego, [rear], two_lane_road)
    assert a.direction == "B"
    assert a.level == 1 and a.message.startswith("Car approaching from the rear")
    assert a.message.endswith(": keep lane, watch the gap")
    closer = assess(ego, [car(-6.0, 0.0, 30 * KMH)], two_lane_road)
    assert closer.level == 2 and closer.message.endswith("from the rear: keep lane, accelerate")


@pytest.mark.parametrize("speed_kmh, passing_kmh", [(20.0, 10.0), (50.0, 20.0), (100.0, 20.0)])
def test_normal_driving_raises_no_alarm(two_lane_road, speed_kmh, passing_kmh):
    """Free road, 2 s headway, being passed. Known limit: eq. 4 counts a participant's absolute
    kinetic energy, so being passed at twice one's own speed at 20 km/h does raise level 1."""
    v = speed_kmh * KMH
    ego = ego_at(v)
    assert assess(ego, [], two_lane_road).level == 0  # free road
    headway = car(2.0 * v + 4.5, 0.0, v)  # steady following, 2 s headway
    assert assess(ego, [headway], two_lane_road).level == 0
    for offset in np.linspace(-30.0, 30.0, 25):  # a faster car passing in the adjacent lane
        passing = car(offset, 3.5, v + passing_kmh * KMH)
        assert assess(ego, [passing], two_lane_road).level == 0, offset


def test_full_braking_state_gives_level_zero(two_lane_road):
    ego = ego_at(50 * KMH)
    stopped = car(10.0, 0.0, 0.0)
    assert assess(ego, [stopped], two_lane_road).level == 2
    assert assess(ego, [stopped], two_lane_road, braking=1.0).level == 0


def test_partial_braking_lowers_the_emergency_threshold(two_lane_road):
    ego = ego_at(50 * KMH)
    lead = car(41.0, 0.0, 20 * KMH)  # closing at 30 km/h, 36.5 m gap (4.4 s): a warning, not an emergency
    free, braking = assess(ego, [lead], two_lane_road), assess(ego, [lead], two_lane_road, braking=0.5)
    assert free.level == 1 and 0.35 <= free.risk < 0.7
    assert braking.thresholds[1] == pytest.approx(0.5 * free.thresholds[1])
    assert braking.level == 2


def test_delta_v_in_kmh_raises_t1_below_the_desired_speed_and_lowers_it_above():
    ego = ego_at(10.0)
    slow = assess(ego, [], Road.straight(), desired_speed=10.0 + 15 * KMH)  # Δv = +15 km/h
    fast = assess(ego, [], Road.straight(), desired_speed=10.0 - 15 * KMH)
    assert slow.thresholds[0] == pytest.approx(0.3 * (1 + 15 / 30))
    assert fast.thresholds[0] == pytest.approx(0.3 * (1 - 15 / 30))


def test_dominant_participant_is_the_one_in_the_dominant_sector(two_lane_road):
    ego = ego_at(50 * KMH)
    far = car(40.0, 0.0, 50 * KMH, id="far")
    stopped = car(12.0, 0.0, 0.0, kind="truck", id="T1")
    a = assess(ego, [far, stopped], two_lane_road)
    assert a.direction == "F" and a.dominant_index == 1 and a.dominant.id == "T1"
    assert a.message.startswith("Truck T1 stopped from the front")


def test_off_road_cells_are_not_part_of_the_reachable_space(two_lane_road):
    a = assess(ego_at(10.0), [], two_lane_road)
    _, lateral = two_lane_road.to_frame(a.map.world_x, a.map.world_y)
    assert not a.map.reachable[lateral < -1.75].any()
    assert a.map.reachable[(lateral > -1.7) & (lateral < 5.2)].all()


def test_omega_follows_the_road_not_the_egos_yaw():
    """At 80 km/h Ω reaches 44 m ahead: aligned with a 3° yaw its tip would lie in the next lane."""
    road = Road.straight(lanes=2, lane_width=3.75)
    ego = EgoState(x=0.0, y=-0.4, heading=0.054, speed=22.2)  # steering back to the lane centre
    a = assess(ego, [], road)
    _, lateral = road.to_frame(a.map.world_x, a.map.world_y)
    np.testing.assert_allclose(lateral.min(axis=1), lateral.max(axis=1))  # rows run along the road
    assert lateral.max() < -0.4 + 1.75 + 1e-9
    # The regression it fixes (sweep family "overtaken"): a car passing at 121 km/h in the next lane.
    overtaker = car(2.0, 3.75, 33.6)
    assert assess(ego, [overtaker], road).level == 0
    facing_back = assess(EgoState(x=0.0, y=0.0, heading=math.pi - 0.05, speed=10.0), [], road)
    assert facing_back.map.world_x[0, -1] < facing_back.map.world_x[0, 0]  # Ω ahead of an ego driving against s


def test_a_closing_lead_is_flagged_at_motorway_speed_too():
    """Ω of a fixed length (docs/design-choices.md, choice 5): an Ω growing with speed diluted this to nothing."""
    road = Road.straight(lanes=3, lane_width=3.75)
    ego = ego_at(100 * KMH)
    levels = {gap: assess(ego, [car(gap + 4.5, 0.0, 80 * KMH)], road).level for gap in range(10, 62, 2)}
    assert max(levels.values()) >= 1
    assert levels[60] == 0  # 10.8 s to collision: nothing yet
    assert assess(ego, [car(2.0 * 100 * KMH + 4.5, 0.0, 100 * KMH)], road).level == 0  # 2 s headway, same speed


def test_risk_is_invariant_to_rotating_the_whole_scene():
    road = Road.straight(lanes=2)
    ego, lead = ego_at(10.0), car(12.0, 0.5, 3.0, heading=0.1)
    base = assess(ego, [lead], road)
    angle = 0.7
    c, s = math.cos(angle), math.sin(angle)
    rotated = assess(
        EgoState(x=0.0, y=0.0, heading=angle, speed=10.0),
        [Participant(kind="car", x=c * 12.0 - s * 0.5, y=s * 12.0 + c * 0.5, heading=0.1 + angle, speed=3.0)],
        Road.straight(lanes=2, heading=angle),
    )
    assert rotated.risk == pytest.approx(base.risk, rel=1e-9)
    assert rotated.direction == base.direction


def test_cut_in_is_flagged_by_react_before_ttc_and_thw(two_lane_road):
    """Paper Fig. 3: TTC and THW only react once the cut-in has reduced the longitudinal gap."""
    from react_mpc.risk.baselines import thw, ttc

    history = cut_in_history(two_lane_road, steps=80)
    react_first = next(i for i, (_, _, a) in enumerate(history) if a.level >= 1)
    longitudinal = [i for i, (ego, other, _) in enumerate(history)
                    if ttc(ego, [other], two_lane_road).level >= 1 or thw(ego, [other], two_lane_road).level >= 1]
    assert not longitudinal or react_first < longitudinal[0]


def test_without_a_road_the_ego_drives_in_one_lane_of_its_own():
    ego = EgoState(x=30.0, y=50.0, heading=1.0, speed=10.0)
    assert assess(ego, []).level == 0
    assert assess(ego, []).risk == pytest.approx(assess(ego_at(10.0), [], Road.straight(lanes=1)).risk)


def test_the_preview_batch_equals_assessing_each_predicted_scene():
    from react_mpc import risk_parameters
    from react_mpc.risk.riskmap import build_risk_map, mean_risk, predicted, preview_mean_risks, preview_times

    road = Road.straight(lanes=3, origin=(0.0, -3.5))
    ego = EgoState(x=0.0, y=0.0, heading=0.1, speed=8.0)
    others = (car(15.0, 1.0, 3.0, heading=0.3), car(-12.0, -3.0, 12.0, kind="truck"))
    params = risk_parameters()
    times = preview_times(params.grid)
    assert times[-1] == pytest.approx(params.grid.preview_time) and len(times) > 1
    one_by_one = [mean_risk(m.total, m) for m in (build_risk_map(*predicted(ego, others, road, t), road, params)
                                                    for t in times)]
    np.testing.assert_allclose(preview_mean_risks(ego, others, road, params, times), one_by_one, rtol=1e-12)


def test_the_preview_sees_a_crossing_car_that_the_current_scene_alone_does_not():
    from react_mpc import risk_parameters

    ego = ego_at(20 * KMH, x=-20.0)  # 20 m from the crossing at x = 0, 3.6 s away
    crossing = car(1.75, -20.0, 20 * KMH, heading=math.pi / 2)  # arrives at the same time
    now = assess(ego, [crossing], Road.straight(lanes=2, origin=(-60.0, 0.0)))
    assert now.level >= 1 and now.lookahead > 0 and now.direction in ("FR", "R", "F")
    no_preview = risk_parameters().replace(preview_time=0.0)
    assert assess(ego, [crossing], Road.straight(lanes=2, origin=(-60.0, 0.0)), parameters=no_preview).level == 0


def test_leaving_out_far_participants_changes_nothing_measurable(monkeypatch):
    from react_mpc import risk_parameters
    from react_mpc.risk import riskmap

    road = Road.straight(lanes=3, lane_width=3.5)
    ego = EgoState(x=0.0, y=3.5, heading=0.05, speed=20.0)
    others = (car(18.0, 3.0, 15.0), car(-9.0, 0.0, 26.0, kind="truck"), car(160.0, 3.5, 10.0),
              car(-120.0, 7.0, 30.0), car(30.0, 40.0, 12.0, heading=-math.pi / 2))
    params = risk_parameters()
    times = riskmap.preview_times(params.grid)
    rows = riskmap.participant_rows(others)[None]
    near = riskmap._near_omega(ego, rows, 0.0, 0.0, riskmap.frame_heading(ego, road), params)
    assert near.tolist() == [True, True, False, False, False]
    culled = riskmap.preview_mean_risks(ego, others, road, params, times)
    map_culled = riskmap.build_risk_map(ego, others, road, params)
    monkeypatch.setattr(riskmap, "_FAR", math.inf)
    np.testing.assert_allclose(culled, riskmap.preview_mean_risks(ego, others, road, params, times), rtol=1e-12)
    exact = riskmap.build_risk_map(ego, others, road, params)
    np.testing.assert_allclose(map_culled.participant_risk, exact.participant_risk, rtol=1e-12, atol=1e-9)
