import math

import pytest

from react_mpc import EgoState, Road, controller_parameters, vehicle_parameters
from react_mpc.planner.modes import select_mode
from react_mpc.planner.supervisor import Decision, State, Supervisor

CONTROLLER = controller_parameters()
SEDAN = vehicle_parameters()
LEVEL_STATES = (State.NOMINAL, State.DECELERATE, State.EMERGENCY)


def decision(level, direction, target=14.0, **limits):
    return Decision(LEVEL_STATES[level], level, level, direction, target, **limits)


def mode(level, direction, road, lane=0, controller=CONTROLLER, against=False, **decided):
    return select_mode(decision(level, direction, **decided), lane, road, controller, SEDAN, against)


def test_level_0_is_comfortable_and_keeps_the_lane(two_lane_road):
    m = mode(0, "F", two_lane_road)
    assert m.name == "nominal"
    assert (m.min_accel, m.max_accel) == (-CONTROLLER.nominal.max_brake, CONTROLLER.nominal.max_accel)
    assert m.lateral_band == (-1.75, 1.75) and m.opened == ()
    assert m.target_speed == 14.0


def test_level_1_forbids_acceleration_and_keeps_the_supervisors_target(two_lane_road):
    m = mode(1, "F", two_lane_road, target=9.8)
    assert m.name == "decelerate" and m.max_accel == 0.0
    assert m.min_accel < -CONTROLLER.nominal.max_brake  # stronger braking than nominal
    assert m.target_speed == 9.8  # the decision's: select_mode has no target rule of its own
    assert m.lateral_band == (-1.75, 1.75)
    assert mode(0, "F", two_lane_road, target=99.0).target_speed == SEDAN.max_speed  # but the vehicle's top speed


def test_an_escalation_is_the_supervisors_emergency_of_the_same_direction():
    supervisor, ego = Supervisor(CONTROLLER), EgoState(x=0.0, y=0.0, heading=0.0, speed=14.0)
    ahead = supervisor.escalated(decision(1, "F", target=9.8, lane=1, via=0), ego, 20.0)
    assert (ahead.state, ahead.level, ahead.warning) == (State.EMERGENCY, 2, 1)
    assert ahead.target_speed == pytest.approx(CONTROLLER.emergency.speed_factor * 14.0)  # min(desired, v)
    assert (ahead.lane, ahead.via, ahead.open_lanes) == (1, 0, True)  # a pass's lanes kept, the lanes open
    behind = supervisor.escalated(decision(0, "B"), ego, 14.0)
    assert behind.target_speed == pytest.approx(14.0 + CONTROLLER.emergency.rear_speed_gain)  # forward
    held = Decision(State.EMERGENCY, 2, 2, "F", 3.0, open_lanes=False)
    assert supervisor.escalated(held, ego, 14.0).target_speed == 3.0  # the emergency's own target stays


def test_level_2_opens_the_safe_side_behind_a_dashed_marking(two_lane_road):
    front = mode(2, "F", two_lane_road)
    assert front.name == "emergency" and front.min_accel == -SEDAN.max_brake
    assert front.opened == ("left",) and front.lateral_band == (-1.75, 5.25)
    from_left = mode(2, "FL", two_lane_road, lane=0)
    assert from_left.opened == ()  # the safe side (right) is the road edge
    assert mode(2, "R", two_lane_road, lane=0).opened == ("left",)
    assert mode(2, "L", two_lane_road, lane=1).opened == ("right",)


def test_level_2_never_crosses_a_solid_line_or_the_road_edge():
    solid = Road.straight(lanes=2, inner="solid")
    assert mode(2, "F", solid).opened == () and mode(2, "F", solid).lateral_band == (-1.75, 1.75)
    single = Road.straight(lanes=1)
    assert mode(2, "R", single).lateral_band == (-1.75, 1.75)


def test_a_swerve_holds_its_speed_only_where_a_lane_opens(two_lane_road):
    # the supervisor's swerve_speed replaces the target of stopping behind the threat only
    # where the mode opens a lane to swerve into; elsewhere braking is the avoidance
    swerve = mode(2, "F", two_lane_road, target=0.0, swerve_speed=15.0)
    assert swerve.opened == ("left",) and swerve.target_speed == 15.0
    assert mode(2, "F", Road.straight(lanes=1), target=0.0, swerve_speed=15.0).target_speed == 0.0
    assert mode(2, "F", Road.straight(lanes=2, inner="solid"), target=0.0, swerve_speed=15.0).target_speed == 0.0
    assert mode(2, "F", two_lane_road, target=0.0).target_speed == 0.0
    escalated = Supervisor(CONTROLLER).escalated(decision(2, "F", target=0.0, swerve_speed=15.0),
                                                  EgoState(x=0.0, y=0.0, heading=0.0, speed=15.0), 15.0)
    assert escalated.swerve_speed == 15.0  # an escalation keeps the swerve


def test_a_threat_from_behind_allows_forward_acceleration(two_lane_road):
    rear = mode(2, "B", two_lane_road)
    assert rear.max_accel == SEDAN.max_accel
    assert mode(2, "F", two_lane_road).max_accel == 0.0


def test_a_lateral_acceleration_override_only_tightens_the_modes_limit(two_lane_road):
    # the supervisor's pass moves over as a planned lane change, within its own limit
    tight = mode(0, "F", two_lane_road, max_lateral_accel=1.5)
    assert tight.max_lateral_accel == 1.5 < mode(0, "F", two_lane_road).max_lateral_accel
    loose = mode(0, "F", two_lane_road, max_lateral_accel=50.0)
    assert loose.max_lateral_accel == CONTROLLER.nominal.max_lateral_accel
    assert mode(0, "F", two_lane_road, max_accel=0.5).max_accel == 0.5
    assert mode(0, "F", two_lane_road, min_accel=0.0).min_accel == 0.0  # the rear state: no braking
    assert mode(2, "F", two_lane_road, open_lanes=False).opened == ()  # braking will do: the lane only


def test_without_mode_selection_every_level_plans_nominally(two_lane_road):
    plain = controller_parameters("no_risk")
    m = mode(2, "F", two_lane_road, controller=plain)
    assert m.level == 0 and (m.min_accel, m.opened) == (-plain.nominal.max_brake, ())  # nominal's bounds
    ego = EgoState(x=0.0, y=0.0, heading=0.0, speed=14.0)
    from react_mpc.traffic import Traffic

    assert Supervisor(plain).decide(2, "F", None, Traffic(ego, [], two_lane_road), 14.0).state == State.NOMINAL
    assert plain.weights.risk == 0.0


def test_driving_against_the_road_axis_swaps_the_sides(two_lane_road):
    # Westbound in lane 1: the ego's right is the road's left (no lane there), its left is lane 0.
    m = mode(2, "FR", two_lane_road, lane=1, against=True)
    assert m.opened == ("left",) and m.lateral_band == (-1.75, 5.25)
    assert mode(2, "FL", two_lane_road, lane=1, against=True).opened == ()


def test_the_recovery_lateral_acceleration_stops_the_drift_at_the_band_edge():
    from react_mpc.planner.modes import recovery_lateral_accel

    band, half = (-1.75, 1.75), 0.9
    speed, heading = 20.0, -0.1  # drifting right at 2 m/s
    need = recovery_lateral_accel(speed, heading, -0.3, half, band, 0.0)
    # Decelerating the drift at `need`, the body's edge comes to rest exactly on the band's edge.
    drift, edge, dt = speed * math.sin(heading), -0.3 - half, 1e-4
    while drift < 0.0:
        edge += drift * dt + 0.5 * need * dt**2
        drift += need * dt
    assert edge == pytest.approx(band[0], abs=1e-3)
    # the lane's own curvature adds v²|κ|; a drift away from the nearer edge uses the far one
    assert recovery_lateral_accel(speed, heading, -0.3, half, band, 0.01) == pytest.approx(need + 4.0)
    assert recovery_lateral_accel(speed, 0.0, -0.3, half, band, 0.0) == 0.0
    away = recovery_lateral_accel(speed, 0.1, -0.3, half, band, 0.0)
    assert away == pytest.approx((speed * math.sin(0.1))**2 / (2 * (1.75 - 0.6)))
    assert recovery_lateral_accel(speed, heading, -0.9, half, band, 0.0) == math.inf  # at the edge already
