"""The mode supervisor's states and transitions, on their own (no solver)."""

import dataclasses
import math

import pytest

from react_mpc import EgoState, Participant, Road, controller_parameters
from react_mpc.planner.following import following_speed
from react_mpc.planner.supervisor import Supervisor
from react_mpc.traffic import Traffic

P = controller_parameters()
F = P.following  # the car-following group
ROAD = Road.straight(lanes=2)
HOLD = round(P.levels.level_hold / P.dt)


def ego(speed, x=0.0, y=0.0):
    return EgoState(x=x, y=y, heading=0.0, speed=speed)


def car(x, speed, y=0.0, acceleration=0.0):
    return Participant(kind="car", x=x, y=y, heading=0.0, speed=speed, acceleration=acceleration)


def decide(s, level, direction, threat, e, others=None, desired=14.0, nearness=0.0):
    others = [threat] if others is None and threat is not None else (others or [])
    return s.decide(level, direction, threat, Traffic(e, others, ROAD), desired, nearness)


def test_a_warning_ahead_enters_decelerate_with_a_target_latched_at_entry():
    s = Supervisor(P)
    lead = car(25.0, 10.0)
    first = decide(s, 1, "F", lead, ego(14.0))
    assert (first.state, first.warning, first.level) == ("decelerate", 1, 1)
    assert first.target_speed == pytest.approx(P.decelerate.speed_factor * 14.0)
    later = decide(s, 1, "F", car(24.0, 10.0), ego(11.0))  # slower now: the target does not ratchet down
    assert later.target_speed == first.target_speed


def test_an_emergency_ahead_brakes_in_good_time_towards_the_threat():
    s = Supervisor(P)
    stopped = car(70.0, 0.0)
    d = decide(s, 2, "F", stopped, ego(20.0))
    gap = 70.0 - 4.5
    assert d.state == "emergency" and d.level == 2
    assert d.target_speed == pytest.approx(following_speed(gap, 0.0, 0.0, F.emergency_decel, F.standstill_gap))
    assert d.target_speed < 20.0
    assert d.swerve_speed is None  # braking at evade_decel will do: no swerve
    close = decide(s, 2, "F", car(8.0, 0.0), ego(15.0))
    assert close.target_speed == 0.0  # inside the standstill gap: stop ...
    assert close.swerve_speed == 15.0  # ... unless a lane opens: braking will not do, the swerve holds the speed
    faster = decide(Supervisor(P), 2, "F", car(12.0, 18.0), ego(15.0))
    assert faster.target_speed == pytest.approx(15.0)  # never above the speed at entry


def test_a_level_is_left_only_after_react_was_lower_for_level_hold():
    s = Supervisor(P)
    lead = car(25.0, 14.0)
    decide(s, 1, "F", lead, ego(14.0))
    states = [decide(s, 0, "F", lead, ego(14.0)).state for _ in range(HOLD + 2)]
    assert states[:HOLD] == ["decelerate"] * HOLD and states[-1] == "nominal"


def test_a_receding_threat_resolves_a_warning_at_once_with_hysteresis():
    s = Supervisor(P)
    assert decide(s, 1, "F", car(12.0, 10.0), ego(12.0)).state == "decelerate"  # closing at 2 m/s
    pulling_away = car(12.0, 14.0)  # opening at 2 m/s
    assert decide(s, 1, "F", pulling_away, ego(12.0)).state == "nominal"
    hovering = car(12.0, 12.3)  # within ±0.5 m/s: still receding (hysteresis)
    assert decide(s, 1, "F", hovering, ego(12.0)).state == "nominal"
    assert decide(s, 1, "F", car(12.0, 11.0), ego(12.0)).state == "decelerate"  # closing again
    assert decide(Supervisor(P), 2, "F", pulling_away, ego(12.0)).state == "emergency"  # level 2 is obeyed


@pytest.mark.parametrize("direction", ["B", "RL", "RR"])
def test_a_threat_behind_is_answered_by_keeping_or_gaining_speed(direction):
    s = Supervisor(P)
    behind = car(-12.0, 9.0)
    d = decide(s, 1, direction, behind, ego(6.0), desired=6.0)
    assert d.state == "rear" and d.warning == 1 and d.level == 0  # comfort limits, no braking target
    assert d.target_speed >= 6.0 and d.min_accel == 0.0  # and no braking at all
    d2 = decide(s, 2, direction, behind, ego(6.0), desired=6.0)
    assert d2.state == "rear" and d2.level == 2 and d2.target_speed == pytest.approx(6.0 + P.emergency.rear_speed_gain)


def test_stopped_behind_a_stopped_car_the_ego_holds_until_it_moves():
    s = Supervisor(P)
    stopped = car(12.0, 0.0)
    d = decide(s, 0, "F", stopped, ego(0.0))
    assert d.state == "hold" and d.max_accel == 0.0 and d.target_speed == 0.0
    moving = decide(s, 0, "F", car(12.0, 2.0), ego(0.0))
    assert moving.state == "nominal" and moving.max_accel is None
    beside = decide(Supervisor(P), 0, "F", car(12.0, 0.0, y=3.5), ego(0.0))  # not in the lane: no hold
    assert beside.state == "nominal"


def test_the_nominal_target_comes_down_gently_and_respects_a_lead():
    s = Supervisor(P)
    decide(s, 1, "B", car(-10.0, 9.0), ego(8.0), desired=6.0)  # a rear escape at 8 m/s
    for _ in range(HOLD + 1):
        d = decide(s, 0, "B", None, ego(8.0), others=[], desired=6.0)
    assert d.state == "nominal" and 6.0 < d.target_speed < 8.0  # ramping at target_ramp, not at once
    steps = 10
    for _ in range(steps):
        later = decide(s, 0, "F", None, ego(8.0), others=[], desired=6.0)
    assert later.target_speed == pytest.approx(max(6.0, d.target_speed - steps * F.target_ramp * P.dt))
    lead = car(50.0, 0.0)  # stopped, far enough to need less than the nominal braking
    capped = decide(Supervisor(P), 0, "F", None, ego(14.0), others=[lead], desired=14.0)
    assert capped.state == "nominal"
    # Gipps' safe speed: reacting after follow_time, then braking at follow_decel, to stop
    # standstill_gap behind it
    b, tau, room = F.follow_decel, F.follow_time, 50.0 - 4.5 - F.standstill_gap
    assert capped.target_speed == pytest.approx(-b * tau + math.sqrt((b * tau) ** 2 + 2 * b * room))


def test_a_lead_that_needs_more_braking_than_the_mode_has_raises_the_level_whatever_react_says():
    braking = car(16.5, 20.0, acceleration=-6.0)  # 12 m ahead at 72 km/h, braking at 6 m/s²: needs 4.8 m/s²
    d = decide(Supervisor(P), 0, "F", None, ego(20.0), others=[braking], desired=20.0)  # REACT silent
    assert d.state == "decelerate" and d.warning == 1
    s = Supervisor(P)
    closer = car(10.5, 20.0, acceleration=-6.0)  # 6 m ahead: needs 6.5 m/s², more than decelerate's 5
    d = decide(s, 0, "F", None, ego(20.0), others=[closer], desired=20.0)
    assert d.state == "emergency" and d.warning == 2
    easing = car(40.0, 18.0)  # needs 0.2 m/s²: well below half the emergency's braking
    for _ in range(HOLD + 2):
        d = decide(s, 0, "F", None, ego(19.0), others=[easing], desired=20.0)
    assert d.state == "nominal"
    gentle = decide(Supervisor(P), 0, "F", None, ego(14.0), others=[car(60.0, 12.0)], desired=14.0)
    assert gentle.state == "nominal"  # a lead that is easy to follow raises nothing


def test_a_braking_lead_is_followed_to_where_it_stops():
    gap, speed = 30.0, 10.0
    steady = following_speed(gap, speed, 0.0, 2.0, 4.0)
    braking = following_speed(gap, speed, -6.0, 2.0, 4.0)
    assert braking < steady and braking == pytest.approx(math.sqrt(2 * 2.0 * (gap + speed**2 / 12.0 - 4.0)))
    assert following_speed(gap, speed, -0.5, 2.0, 4.0) == steady  # braking gently: the steady bound is tighter


def test_without_mode_selection_the_desired_speed_is_tracked_whatever_react_says():
    plain = Supervisor(controller_parameters("no_risk"))
    d = decide(plain, 2, "F", car(10.0, 0.0), ego(14.0))
    assert d.state == "nominal" and d.level == 0 and d.target_speed == 14.0


@pytest.mark.parametrize("level", [0, 1, 2])
def test_a_lead_that_needs_braking_outranks_a_threat_behind(level):
    # A car closing from behind cannot be escaped forward into a slow lead that needs braking.
    s = Supervisor(P)
    behind, slow_lead = car(-12.0, 28.0), car(40.0, 5.0)  # the lead needs 3.6 m/s²
    d = decide(s, level, "B", behind, ego(20.0), others=[behind, slow_lead], desired=20.0)
    assert d.direction == "F" and d.state in ("decelerate", "emergency") and d.level >= 1
    assert d.target_speed < 20.0


def moving(x, y, speed, heading):
    return Participant(kind="car", x=x, y=y, heading=heading, speed=speed)


def test_a_car_cutting_in_is_a_lead_for_the_backstop_before_it_is_in_the_lane():
    # 12 m ahead in the left lane at 4 m/s while the ego does 15: 11 m/s closing.
    cutting = moving(16.5, 3.3, 4.2, -0.3)  # 1.2 m/s towards the ego's lane, its edge 0.6 m from the line
    d = decide(Supervisor(P), 0, "F", None, ego(15.0), others=[cutting], desired=15.0)  # REACT silent
    assert d.state == "emergency" and d.warning == 2 and d.direction == "F"
    keeping = moving(16.5, 3.5, 4.2, 0.0)  # the same car keeping its lane is no lead
    assert decide(Supervisor(P), 0, "F", None, ego(15.0), others=[keeping], desired=15.0).state == "nominal"
    leaving = moving(16.5, 3.5, 4.2, 0.3)  # drifting away from the ego's lane
    assert decide(Supervisor(P), 0, "F", None, ego(15.0), others=[leaving], desired=15.0).state == "nominal"
    unaware = Supervisor(P.replace(cut_in_time=0.0))
    assert decide(unaware, 0, "F", None, ego(15.0), others=[cutting], desired=15.0).state == "nominal"


def test_closing_on_a_lead_that_limits_the_speed_the_nominal_target_does_not_rise():
    # 25.5 m behind a car at 5.6 m/s at 6.8 m/s: the following cap alone allows 8 m/s.
    lead = car(30.0, 5.6)
    d = decide(Supervisor(P), 0, "F", None, ego(6.8), others=[lead], desired=11.0)
    assert following_speed(25.5, 5.6, 0.0, F.follow_decel, F.standstill_gap, F.follow_time) > 8.0
    assert d.target_speed == pytest.approx(6.8)
    matched = decide(Supervisor(P), 0, "F", None, ego(5.6), others=[lead], desired=11.0)  # not closing
    assert matched.target_speed > 5.6


def test_after_a_rear_escape_the_ego_keeps_the_speed_of_the_car_behind_while_it_is_close():
    s = Supervisor(P)
    behind = car(-20.0, 5.7)  # 15.5 m behind at 5.7 m/s: within follower_time
    decide(s, 2, "B", behind, ego(6.8), desired=3.7)
    for _ in range(HOLD + 60):  # long after the ramp would have reached the desired 3.7 m/s
        d = decide(s, 0, "F", None, ego(6.0), others=[behind], desired=3.7)
    assert d.state == "nominal" and d.target_speed == pytest.approx(5.7)
    far = car(-6.0 - 5.7 * F.follower_time - 4.5, 5.7)  # beyond follower_time: released for good
    d = decide(s, 0, "F", None, ego(6.0), others=[far], desired=3.7)
    later = decide(s, 0, "F", None, ego(6.0), others=[behind], desired=3.7)
    assert d.target_speed < 5.7 and later.target_speed < 5.7
    plain = decide(Supervisor(P), 0, "F", None, ego(3.7), others=[behind], desired=3.7)  # no escape before
    assert plain.target_speed == pytest.approx(3.7)


def test_a_stopped_ego_waits_for_a_crossing_car_to_clear_its_lane():
    s = Supervisor(P)
    approaching = moving(16.0, -8.0, 6.0, math.pi / 2)  # 1 s from the lane, crossing it
    assert decide(s, 0, "F", None, ego(0.0), others=[approaching]).state == "hold"
    straddling = moving(16.0, -2.0, 6.0, math.pi / 2)  # centre outside, body over the line
    assert decide(s, 0, "F", None, ego(0.0), others=[straddling]).state == "hold"
    inside = moving(16.0, 0.0, 6.0, math.pi / 2)  # in the lane and crossing it: clearing the way
    assert decide(s, 0, "F", None, ego(0.0), others=[inside]).state == "nominal"
    leaving = moving(16.0, 2.0, 6.0, math.pi / 2)  # centre past the lane, body still over the line
    assert decide(Supervisor(P), 0, "F", None, ego(0.0), others=[leaving]).state == "nominal"
    distant = moving(16.0, -30.0, 6.0, math.pi / 2)  # 4.7 s away: more than move_off_time
    assert decide(Supervisor(P), 0, "F", None, ego(0.0), others=[distant]).state == "nominal"


def test_a_held_emergency_does_not_brake_for_a_threat_the_ego_has_passed():
    s = Supervisor(P)
    ahead = car(20.0, 19.0)
    assert decide(s, 2, "F", ahead, ego(27.0), desired=27.0).target_speed < 22.0  # braking towards it
    beside = car(-1.0, 19.0, y=-3.0)  # swerved past it: now beside and behind the ego's front
    d = decide(s, 2, "F", beside, ego(26.0), desired=27.0)
    assert d.state == "emergency" and d.target_speed == pytest.approx(26.0)


def test_an_oncoming_car_gone_by_is_no_rear_threat_but_a_follower_outrun_still_is():
    gone_by = Participant(kind="car", x=-15.0, y=3.5, heading=math.pi, speed=14.0)  # westbound, behind
    s = Supervisor(P)
    d = decide(s, 2, "RL", gone_by, ego(2.0), desired=8.0)
    assert d.state == "nominal" and d.level == 0  # no escape forward from a car driving away
    follower = car(-15.0, 5.0)  # behind, same direction, slower than the ego: the range opens too
    s = Supervisor(P)
    decide(s, 0, "F", None, ego(8.0), others=[follower], desired=8.0)
    for _ in range(3):  # the hysteresis of "receding" needs the range to open on successive steps
        d = decide(s, 2, "B", follower, ego(8.0), desired=8.0)
    assert d.state == "rear"


def _stopping_gap(speed, gap, lead_speed, lead_decel, reaction, decel, dt=0.0005):
    """Simulate: the lead brakes at ``lead_decel`` to a stop from now; the follower holds
    ``speed`` for ``reaction``, then brakes at ``decel`` to a stop. The smallest gap."""
    x_f, v_f, x_l, v_l, t, smallest = 0.0, speed, gap, lead_speed, 0.0, gap
    while v_f > 0.0 or v_l > 0.0:
        v_f = v_f if t < reaction else max(v_f - decel * dt, 0.0)
        v_l = max(v_l - lead_decel * dt, 0.0)
        x_f, x_l, t = x_f + v_f * dt, x_l + v_l * dt, t + dt
        smallest = min(smallest, x_l - x_f)
    return smallest


@pytest.mark.parametrize("gap, lead_speed, lead_accel", [(30.0, 10.0, 0.0), (30.0, 10.0, -4.0), (15.0, 6.6, -1.1),
                                                         (60.0, 25.0, -6.0), (12.0, 0.0, 0.0)])
def test_following_speed_stops_behind_a_lead_that_brakes_as_hard_and_is_no_more_cautious(gap, lead_speed, lead_accel):
    # Gipps' assumption: the lead may brake at any moment, at least as hard as the follower
    # will (follow_decel), or harder if it already does; the follower reacts follow_time later.
    b, s0, tau = F.follow_decel, F.standstill_gap, F.follow_time
    cap = following_speed(gap, lead_speed, lead_accel, b, s0, tau)
    lead_decel = max(b, -lead_accel)
    assert _stopping_gap(cap, gap, lead_speed, lead_decel, tau, b) >= s0 - 0.05
    assert _stopping_gap(1.05 * cap + 0.2, gap, lead_speed, lead_decel, tau, b) < s0  # the bound, not a guess


def test_following_keeps_a_time_gap():
    b, s0, tau = F.follow_decel, F.standstill_gap, F.follow_time
    for lead_speed in (5.0, 15.0, 30.0):  # the steady gap is s0 + tau * v: there the cap is the lead's speed
        steady = s0 + tau * lead_speed
        assert following_speed(steady, lead_speed, 0.0, b, s0, tau) == pytest.approx(lead_speed)
        assert following_speed(steady - 5.0, lead_speed, 0.0, b, s0, tau) < lead_speed  # closer: open the gap
        assert following_speed(steady + 5.0, lead_speed, 0.0, b, s0, tau) > lead_speed
    # a lead braking harder than follow_decel lowers the cap; one braking gently does not
    # (Gipps already allows for it braking at follow_decel)
    assert following_speed(30.0, 10.0, -4.0, b, s0, tau) < following_speed(30.0, 10.0, 0.0, b, s0, tau)
    assert following_speed(30.0, 10.0, -1.0, b, s0, tau) == following_speed(30.0, 10.0, 0.0, b, s0, tau)


def test_too_close_behind_a_faster_lead_the_ego_does_not_brake_to_open_the_gap():
    faster = car(10.0, 6.0)  # 5.5 m ahead, 1.5 m/s faster: inside the time gap, opening by itself
    d = decide(Supervisor(P), 0, "F", None, ego(4.5), others=[faster], desired=10.0)
    assert following_speed(5.5, 6.0, 0.0, F.follow_decel, F.standstill_gap, F.follow_time) < 4.5
    assert d.target_speed == pytest.approx(4.5)
    slower = car(10.0, 3.0)  # the same gap to a slower one: the ego slows
    assert decide(Supervisor(P), 0, "F", None, ego(4.5), others=[slower], desired=10.0).target_speed < 3.0
    braking = car(10.0, 6.0, acceleration=-3.0)  # faster but braking: it will not open the gap
    assert decide(Supervisor(P), 0, "F", None, ego(4.5), others=[braking], desired=10.0).target_speed < 4.5


def test_back_in_nominal_a_short_time_gap_is_restored_gently():
    s = Supervisor(P)
    lead = car(20.0, 9.0)  # 15.5 m ahead: the time gap wants 8.7 m/s, the ego is at 12 m/s
    decide(s, 2, "F", lead, ego(12.0))
    d = decide(s, 0, "F", None, ego(12.0), others=[lead], desired=25.0)
    for _ in range(HOLD):
        d = decide(s, 0, "F", None, ego(12.0), others=[lead], desired=25.0)
    assert d.state == "nominal"
    cap = following_speed(15.5, 9.0, 0.0, F.follow_decel, F.standstill_gap, F.follow_time)
    assert cap < 10.0 < d.target_speed < 12.0  # coming down at gap_ramp, not at once
    fresh = decide(Supervisor(P), 0, "F", None, ego(12.0), others=[lead], desired=25.0)
    assert fresh.target_speed == pytest.approx(cap)  # in steady nominal driving the cap holds at once


def test_a_warning_s_threat_still_ahead_is_not_sped_towards_until_passed():
    s = Supervisor(P)
    parked = car(22.0, 0.0, y=3.5)  # a van in the next lane
    decide(s, 1, "F", parked, ego(2.6), desired=5.4)
    for _ in range(HOLD + 1):
        d = decide(s, 0, "F", None, ego(2.4), others=[parked], desired=5.4)
    assert d.state == "nominal" and d.max_accel == 0.0  # no speeding up towards it
    assert d.target_speed == pytest.approx(5.4)  # (the target stays: the speed is held, not lowered)
    passed = decide(s, 0, "F", None, ego(2.2, x=30.0), others=[parked], desired=5.4)
    assert passed.max_accel is None  # its centre behind the ego's front: released for good
    assert decide(s, 0, "F", None, ego(2.2), others=[parked], desired=5.4).max_accel is None
    pacing = Supervisor(P)  # a car in the next lane at the ego's speed: released after watch_time
    beside = car(8.0, 15.0, y=3.5)
    decide(pacing, 1, "F", beside, ego(15.0), desired=25.0)
    held = [decide(pacing, 0, "F", None, ego(15.0), others=[car(8.0, 15.0, y=3.5)], desired=25.0).max_accel
            for _ in range(HOLD + round(F.watch_time / P.dt) + 2)]
    assert held[HOLD + 1] == 0.0 and held[-1] is None


def test_an_emergency_brakes_in_the_lane_when_braking_will_do():
    cutting_in = Participant(kind="car", x=17.0, y=2.6, heading=-0.15, speed=19.8)  # over the line, 12.5 m ahead
    d = decide(Supervisor(P), 2, "F", cutting_in, ego(27.8))  # needs 4 m/s²
    assert d.state == "emergency" and not d.open_lanes
    close = Participant(kind="car", x=9.0, y=2.6, heading=-0.15, speed=12.0)  # needs 16 m/s²: swerving may help
    s = Supervisor(P)
    assert decide(s, 2, "F", close, ego(27.8)).open_lanes
    assert not decide(s, 2, "F", cutting_in, ego(27.8)).open_lanes  # not swerved yet: the need decides afresh
    assert decide(s, 2, "F", close, ego(27.8, y=0.8)).open_lanes  # swerving: 0.8 m off its lane centre
    assert decide(s, 2, "F", cutting_in, ego(27.8, y=0.8)).open_lanes  # ... so open until the emergency ends
    lead, beside = car(40.0, 20.0), car(0.0, 27.0, y=3.5)  # REACT's threat is not the lead (the car beside)
    assert decide(Supervisor(P), 2, "L", beside, ego(27.8), others=[lead, beside]).open_lanes
    assert not decide(Supervisor(P), 2, "F", lead, ego(27.8), others=[lead, beside]).open_lanes
    assert not decide(Supervisor(P), 2, "F", None, ego(27.8), others=[lead]).open_lanes  # d* on the road: the lead decides
    assert decide(Supervisor(P), 2, "F", None, ego(27.8), others=[]).open_lanes  # no lead at all


def test_a_held_emergency_about_the_road_for_a_step_still_targets_its_participant():
    s = Supervisor(P)
    lead = car(40.0, 6.5, acceleration=-7.0)  # braking hard 35.5 m ahead
    first = decide(s, 2, "F", lead, ego(10.0))
    road_step = decide(s, 2, "F", None, ego(10.0), others=[car(40.65, 6.5)])  # d* on the road this step
    assert road_step.state == "emergency" and road_step.target_speed == pytest.approx(first.target_speed)
    assert road_step.target_speed > 6.0  # not a full stop 35 m behind a moving car
    again = decide(s, 2, "F", None, ego(10.0), others=[car(41.3, 6.5)])  # and the next (no id: found again)
    assert again.target_speed == pytest.approx(first.target_speed)


def test_the_rear_state_never_brakes_and_escapes_no_faster_than_the_lead_allows():
    behind = car(-12.0, 12.0)
    d = decide(Supervisor(P), 2, "B", behind, ego(8.0), desired=8.0)
    assert d.state == "rear" and d.min_accel == 0.0
    lead = car(18.0, 8.0)  # 13.5 m ahead at the ego's speed: inside its time gap
    capped = decide(Supervisor(P), 2, "B", behind, ego(8.0), others=[behind, lead], desired=8.0)
    assert capped.state == "rear" and capped.target_speed == pytest.approx(8.0)  # keep speed, no escape into it


def test_near_a_warning_the_ego_stops_closing_on_its_lead():
    lead = car(17.6, 2.75)  # stop-and-go: 13 m ahead, the ego 1.4 m/s faster
    near = 1.0 - 0.5 * P.levels.warning_margin
    calm = decide(Supervisor(P), 0, "F", None, ego(4.2), others=[lead], desired=12.0, nearness=0.5)
    close = decide(Supervisor(P), 0, "F", None, ego(4.2), others=[lead], desired=12.0, nearness=near)
    assert calm.target_speed > 2.75 and close.target_speed == pytest.approx(2.75)
    behind = decide(Supervisor(P), 0, "B", None, ego(4.2), others=[lead], desired=12.0, nearness=near)
    assert behind.target_speed > 2.75  # REACT near a warning about the car behind: no braking for it


def test_passing_slower_traffic_on_the_right_is_at_most_undertake_speed_faster():
    from react_mpc.planner.following import undertaking_speed

    left = car(0.0, 8.3, y=3.5)  # alongside, in the lane to the left (right-hand traffic)
    assert undertaking_speed(Traffic(ego(15.3), [left], ROAD), F) == pytest.approx(8.3 + F.undertake_speed)
    ahead = car(10.0, 8.3, y=3.5)  # 5.5 m ahead
    slowing = undertaking_speed(Traffic(ego(15.3), [ahead], ROAD), F)
    assert 8.3 + F.undertake_speed < slowing < 15.3  # slowing in good time
    right = car(0.0, 8.3, y=0.0)  # the ego in the left lane overtakes it on the left: no limit
    assert undertaking_speed(Traffic(ego(15.3, y=3.5), [right], ROAD), F) == math.inf
    passed = car(-6.0, 8.3, y=3.5)
    assert undertaking_speed(Traffic(ego(15.3), [passed], ROAD), F) == math.inf
    left_hand = P.replace(traffic_side="left")
    assert undertaking_speed(Traffic(ego(15.3), [left], ROAD), left_hand.following) == math.inf
    assert undertaking_speed(Traffic(ego(15.3, y=3.5), [right], ROAD), left_hand.following) == \
        pytest.approx(8.3 + F.undertake_speed)
    d = decide(Supervisor(P), 0, "F", None, ego(15.3), others=[left], desired=15.3)
    assert d.target_speed == pytest.approx(8.3 + F.undertake_speed)
    against = EgoState(x=0.0, y=0.0, heading=math.pi, speed=15.3)  # driving against the road's s: its left is lane -1
    beside = Participant(kind="car", x=0.0, y=3.5, heading=math.pi, speed=8.3)
    assert undertaking_speed(Traffic(against, [beside], ROAD), F) == math.inf  # to its right: overtaken on the left
    from react_mpc.lanes import ReferencePath

    curve = Road.straight(lanes=2).__class__(Road.straight(lanes=2).lanes,
                                              path=ReferencePath.from_pieces((0.0, 0.0), 0.0, [(400.0, 1 / 300.0)]))
    # a left-hand curve, the ego in the left lane: a slower car in the lane to its right 70 m
    # ahead appears to the left of the ego's heading, and is still overtaken on the left
    x, y = curve.from_frame(70.0, 0.0)
    right_ahead = Participant(kind="car", x=float(x), y=float(y), heading=float(curve.heading_at(x, y)), speed=15.0)
    ex, ey = curve.from_frame(0.0, 3.5)
    on_curve = EgoState(x=float(ex), y=float(ey), heading=float(curve.heading_at(ex, ey)), speed=25.0)
    assert undertaking_speed(Traffic(on_curve, [right_ahead], curve), F) == math.inf


WAIT = round(P.passing.pass_wait / P.dt)


def held(s, stopped, others=None, steps=WAIT, e=None):
    """``steps`` decisions stopped behind ``stopped``; the last one."""
    others = [stopped] if others is None else others
    for _ in range(steps):
        d = decide(s, 0, "F", stopped, e or ego(0.0), others=others)
    return d


def test_held_behind_a_stopped_car_the_ego_pulls_out_round_it_when_the_next_lane_is_clear():
    s = Supervisor(P)
    stopped = car(12.0, 0.0)
    assert held(s, stopped, steps=WAIT - 1).state == "hold"  # waits pass_wait first
    d = held(s, stopped, steps=1)
    assert (d.state, d.lane, d.via) == ("pass", 1, 0)  # the overtaking side: the lane to the left
    assert d.warning == 0 and d.target_speed == pytest.approx(min(14.0, P.passing.pass_speed))
    assert d.max_lateral_accel == P.passing.pass_lateral_accel < P.nominal.max_lateral_accel  # a lane change, not a swerve
    # ... and goes on passing while REACT warns about the car it passes, at level 1 or 2
    assert decide(s, 1, "F", stopped, ego(1.0, x=2.0, y=1.0), others=[stopped]).state == "pass"
    assert decide(s, 2, "F", stopped, ego(1.5, x=3.0, y=1.5)).state == "pass"
    # over the line and pass_clearance beyond the car: back into the first lane ...
    past = 12.0 + 4.5 + P.passing.pass_clearance + 0.1
    d = decide(s, 0, "F", None, ego(8.0, x=past, y=3.5), others=[stopped])
    assert (d.state, d.lane, d.via) == ("pass", 0, 1)
    assert d.target_speed == pytest.approx(14.0)  # past it, no longer held to pass_speed
    assert d.max_lateral_accel == P.passing.pass_lateral_accel
    d = decide(s, 0, "F", None, ego(8.0, x=past + 8.0, y=1.0), others=[stopped])
    assert (d.state, d.lane) == ("pass", 0)  # still on the way
    drifting = EgoState(x=past + 16.0, y=0.2, heading=-0.1, speed=8.0)  # in the lane, 0.8 m/s across it
    assert decide(s, 0, "F", None, drifting, others=[stopped]).state == "pass"  # not settled yet
    d = decide(s, 0, "F", None, ego(8.0, x=past + 16.0, y=0.2), others=[stopped])
    assert d.state == "nominal" and d.lane is None  # ... and settled in it: nominal there
    assert d.max_lateral_accel is None


def test_no_pass_round_a_queue_a_car_coming_in_the_next_lane_or_from_a_lane_change():
    stopped = car(12.0, 0.0)
    queued = held(Supervisor(P), stopped, others=[stopped, car(25.0, 0.0)], steps=WAIT + 5)
    assert queued.state == "hold"  # someone ahead of it: a queue, not a broken-down car
    coming = car(-60.0, 20.0, y=3.5)  # 3 s behind in the next lane, less than pass_gap_time
    assert held(Supervisor(P), stopped, others=[stopped, coming], steps=WAIT + 5).state == "hold"
    far = car(-300.0, 20.0, y=3.5)  # 15 s behind
    assert held(Supervisor(P), stopped, others=[stopped, far], steps=WAIT).state == "pass"
    beside = car(-2.0, 0.0, y=3.5)  # a car standing beside the ego in the next lane
    assert held(Supervisor(P), stopped, others=[stopped, beside], steps=WAIT + 5).state == "hold"
    oncoming = Participant(kind="car", x=220.0, y=3.5, heading=math.pi, speed=20.0)  # reaches the pass in 9.6 s
    assert held(Supervisor(P), stopped, others=[stopped, oncoming], steps=WAIT + 5).state == "hold"
    walker = Participant(kind="pedestrian", x=8.0, y=0.0, heading=0.0, speed=0.0)
    assert held(Supervisor(P), walker, steps=WAIT + 5).state == "hold"  # people are not driven round
    crossing = Participant(kind="pedestrian", x=8.0, y=-2.5, heading=math.pi / 2, speed=1.2)
    far_ahead = car(24.0, 0.0)  # a lone stopped car ahead, but the ego holds for the crossing walker
    assert held(Supervisor(P), far_ahead, others=[far_ahead, crossing], steps=WAIT + 5).state == "hold"


def test_a_pass_is_given_up_before_the_line_and_ended_by_an_emergency():
    s = Supervisor(P)
    stopped = car(12.0, 0.0)
    assert held(s, stopped).state == "pass"
    late = car(-40.0, 20.0, y=3.5)  # comes up in the next lane while the ego is still in its own
    d = decide(s, 0, "F", None, ego(0.3, x=0.2, y=0.3), others=[stopped, late])
    assert d.state == "hold" and d.lane is None
    over = EgoState(x=3.0, y=1.6, heading=0.3, speed=2.0)  # pulling out, the body over the line
    oncoming = Participant(kind="car", x=60.0, y=3.5, heading=math.pi, speed=15.0)
    s = Supervisor(P)
    held(s, stopped)
    d = decide(s, 2, "F", oncoming, over, others=[stopped, oncoming])
    assert d.state == "emergency" and d.lane is None and s.passing is None  # an emergency ahead ends it
    s = Supervisor(P)
    held(s, stopped)
    behind = car(-12.0, 12.0, y=3.5)
    d = decide(s, 2, "RL", behind, over, others=[stopped, behind])
    assert (d.state, d.lane, d.via) == ("rear", 1, 0) and d.min_accel == 0.0  # from behind, over the line: goes on
    assert s.passing is not None
    s = Supervisor(P)
    held(s, stopped)
    d = decide(s, 2, "RL", behind, ego(0.3, x=0.2, y=0.2), others=[stopped, behind])
    assert s.passing is None and d.lane is None  # ... still in its own lane: the emergency ends it
    s = Supervisor(P)
    held(s, stopped)
    coming = car(-40.0, 20.0, y=3.5)  # REACT warns (level 1) about a car coming up in the lane beside
    d = decide(s, 1, "RL", coming, ego(0.3, x=0.2, y=0.2), others=[stopped, coming])
    assert s.passing is None and d.lane is None  # still in its own lane: the pass is given up
    s = Supervisor(P)
    held(s, stopped)
    over = ego(1.0, x=2.0, y=1.2)  # the body over the line already
    d = decide(s, 1, "RL", coming, over, others=[stopped, coming])
    assert (d.state, d.lane, d.via) == ("rear", 1, 0) and d.min_accel == 0.0  # goes on, never braking


def test_a_pass_takes_the_other_side_when_the_overtaking_side_has_no_lane():
    stopped = car(12.0, 0.0, y=3.5)  # the ego in the left lane of two: no lane further left
    d = held(Supervisor(P), stopped, e=ego(0.0, y=3.5))
    assert (d.state, d.lane, d.via) == ("pass", 0, 1)
    never = controller_parameters().replace(pass_wait=math.inf)
    assert held(Supervisor(never), car(12.0, 0.0), steps=WAIT * 4).state == "hold"


def test_a_threat_behind_while_stopped_behind_a_stopped_car_is_no_reason_to_creep_forward():
    stopped, behind = car(12.0, 0.0), car(-30.0, 20.0, y=3.5)
    d = decide(Supervisor(P), 1, "RL", behind, ego(0.0), others=[stopped, behind])
    assert d.state == "rear" and d.max_accel == 0.0 and d.target_speed == 0.0 and d.min_accel == 0.0
    free = decide(Supervisor(P), 1, "RL", behind, ego(0.0), others=[behind])  # nothing ahead: escape forward
    assert free.state == "rear" and free.max_accel is None


def test_a_car_that_moves_off_while_the_ego_is_out_in_the_lane_beside_sends_it_back():
    s = Supervisor(P)
    stopped = car(12.0, 0.0)
    held(s, stopped)
    out = ego(5.0, x=8.0, y=2.6)  # over the line, its centre in the lane beside
    assert decide(s, 0, "F", None, out, others=[stopped]).lane == 1
    moving = car(12.5, 1.0)
    d = decide(s, 0, "F", None, out, others=[moving])
    assert (d.state, d.lane, d.via) == ("pass", 0, 1)  # back into the first lane, not on in the lane beside
    assert decide(s, 1, "F", moving, out, others=[moving]).warning == 1  # and its warnings count again
    d = decide(s, 0, "F", None, ego(5.0, x=30.0, y=0.1), others=[moving])
    assert d.state != "pass" and d.lane is None
    # moved off while the ego, its body back in its lane, still drifts across it: it
    # settles there first (the pass's limits), then nominal
    s = Supervisor(P)
    held(s, stopped)
    decide(s, 0, "F", None, out, others=[stopped])
    drifting = EgoState(x=2.0, y=0.3, heading=-0.15, speed=5.0)  # in its lane, 0.75 m/s across it
    away = car(14.0, 6.0)  # the stopped car, moving off faster than the ego
    d = decide(s, 0, "F", None, drifting, others=[away])
    assert (d.state, d.lane) == ("pass", 0) and d.max_lateral_accel == P.passing.pass_lateral_accel
    assert decide(s, 0, "F", None, ego(5.0, x=2.5, y=0.2), others=[away]).state == "nominal"


def test_on_the_way_back_a_slow_car_ahead_in_the_lane_beside_is_followed():
    s = Supervisor(P)
    stopped = car(12.0, 0.0)
    held(s, stopped)
    past = 12.0 + 4.5 + P.passing.pass_clearance + 0.1
    out = ego(8.0, x=past, y=3.5)
    slow = car(past + 20.0, 3.0, y=3.5)  # at walking pace in the lane beside, 15.5 m ahead
    d = decide(s, 0, "F", None, out, others=[stopped, slow])
    assert (d.state, d.lane) == ("pass", 0)
    assert d.target_speed == pytest.approx(following_speed(20.0 - 4.5, 3.0, 0.0, F.follow_decel, F.standstill_gap,
                                                           F.follow_time))
    assert d.target_speed < 8.0  # not up to the desired speed towards it
    alone = Supervisor(P)
    held(alone, stopped)
    assert decide(alone, 0, "F", None, out, others=[stopped]).target_speed == pytest.approx(14.0)


def test_the_docstring_shows_the_machines_own_table():
    import react_mpc.planner.supervisor as module

    assert module.transition_table() in module.__doc__  # regenerate the docstring's table when TRANSITIONS change
    assert {row.state for row in module.TRANSITIONS} == set(module.State)  # every state has its row


def test_the_state_is_the_first_row_that_holds():
    from react_mpc.planner.supervisor import Situation, State, next_state

    assert next_state(Situation(level=0, behind=False, passing=True, held=True)) is State.PASS
    assert next_state(Situation(level=0, behind=True, passing=False, held=True)) is State.HOLD
    assert next_state(Situation(level=0, behind=True, passing=False, held=False)) is State.NOMINAL
    assert next_state(Situation(level=1, behind=True, passing=True, held=False)) is State.REAR
    assert next_state(Situation(level=2, behind=False, passing=True, held=False)) is State.EMERGENCY
    assert next_state(Situation(level=1, behind=False, passing=False, held=True)) is State.DECELERATE


def test_a_pass_is_a_value_with_an_explicit_phase():
    from react_mpc.planner.passing import Pass, Phase

    stopped = car(12.0, 0.0)
    s = Supervisor(P)
    d = held(s, stopped)
    assert d.state == "pass" and s.passing == Pass(stopped, 1, 0, Phase.OUT)
    assert (s.passing.into, s.passing.via) == (1, 0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.passing.phase = Phase.BACK


def test_the_architecture_page_shows_the_same_table():
    from pathlib import Path

    from react_mpc.planner.supervisor import transition_table

    page = (Path(__file__).resolve().parents[2] / "docs" / "architecture.md").read_text(encoding="utf-8")
    assert transition_table() in page


def test_a_pass_given_up_at_once_waits_pass_wait_again():
    s = Supervisor(P)
    stopped = car(12.0, 0.0)
    assert held(s, stopped).state == "pass"  # held pass_wait: out it goes
    beside = car(0.0, 0.0, y=3.5)  # the lane beside fills before the ego has moved over
    assert held(s, stopped, others=[stopped, beside], steps=1).state == "hold"  # given up
    # the lane clear again: pass_wait counts from entering HOLD, the step it gave up on the first
    assert held(s, stopped, steps=WAIT - 2).state == "hold"
    assert held(s, stopped, steps=1).state == "pass"
