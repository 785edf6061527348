"""The planner embedded exactly as the README shows — ``EgoState(x, y, heading, speed)``,
no actuator state passed — in Euro NCAP-style car-to-car rear cases, driving a plant of
the test's own that applies only each plan's first control."""

import math

import numpy as np
import pytest

from react_mpc import EgoState, Participant, Planner, Road, vehicle_parameters

DT = 0.1
SEDAN = vehicle_parameters("sedan")


def _plant(state, control):
    """A kinematic bicycle (rear-axle-free form at the centre of gravity), explicit Euler
    in ten substeps: independent of the project's own CasADi model."""
    x, y, heading, speed = state
    accel, steer = control
    for _ in range(10):
        h = DT / 10
        slip = math.atan(SEDAN.lr / SEDAN.wheelbase * math.tan(steer))
        x += h * speed * math.cos(heading + slip)
        y += h * speed * math.sin(heading + slip)
        heading += h * speed / SEDAN.lr * math.sin(slip)
        speed = max(speed + h * accel, 0.0)
    return x, y, heading, speed


def _avoidable_by_full_braking(v0, gap, target_speed, target_decel):
    """Does braking at the vehicle's limit, reached at its jerk limit from zero, keep a
    1.0 m margin? (the cases the test holds the planner to)"""
    ego_x, ego_v, lead_x, lead_v, accel = 0.0, v0, gap, target_speed, 0.0
    for _ in range(400):
        accel = max(accel - SEDAN.max_jerk * DT, -SEDAN.max_brake)
        ego_v = max(ego_v + accel * DT, 0.0)
        lead_v = max(lead_v - target_decel * DT, 0.0)
        ego_x += ego_v * DT
        lead_x += lead_v * DT
        if lead_x - ego_x < 1.0:
            return False
    return True


CASES = ([("CCRs", v, 0.0, 0.0, v / 3.6 * 4.0) for v in range(10, 90, 10)]  # stationary target, TTC 4 s
         + [("CCRm", v, 20.0, 0.0, (v - 20) / 3.6 * 4.0) for v in range(30, 90, 10)]  # 20 km/h target, TTC 4 s
         + [("CCRb", 50, 50.0, d, g) for g in (12.0, 40.0) for d in (2.0, 6.0)])  # both 50 km/h, lead brakes


@pytest.mark.parametrize("protocol, ego_kmh, target_kmh, target_decel, gap", CASES,
                         ids=[f"{c[0]}-{c[1]}kmh-{c[2]:g}-{c[3]:g}-{c[4]:.0f}m" for c in CASES])
def test_embedded_as_documented_the_planner_brakes_where_full_braking_avoids_the_crash(
        protocol, ego_kmh, target_kmh, target_decel, gap):
    v0, target_speed = ego_kmh / 3.6, target_kmh / 3.6
    road = Road.straight(lanes=1)  # no room to swerve: braking is the only answer
    planner = Planner()
    state = (0.0, 0.0, 0.0, v0)
    length = 4.5
    lead_x, lead_v = gap + length, target_speed
    min_gap, peak_brake = math.inf, 0.0
    for _ in range(150):
        ego = EgoState(x=state[0], y=state[1], heading=state[2], speed=state[3])  # as the README does
        lead = Participant(kind="car", x=lead_x, y=0.0, heading=0.0, speed=lead_v,
                           acceleration=-target_decel if lead_v > 0 else 0.0)
        plan = planner.step(ego, [lead], road, desired_speed=v0)
        control = plan.controls[0]
        peak_brake = max(peak_brake, -float(control[0]))
        state = _plant(state, control)
        lead_v_next = max(lead_v - target_decel * DT, 0.0)
        lead_x += 0.5 * (lead_v + lead_v_next) * DT
        lead_v = lead_v_next
        min_gap = min(min_gap, lead_x - state[0] - length)
        if state[3] < 0.05 and lead_v == 0.0:
            break
    if _avoidable_by_full_braking(v0, gap, target_speed, target_decel):
        assert min_gap > 0.0, f"collision (min gap {min_gap:.2f} m, peak braking {peak_brake:.1f} m/s²)"
    else:
        pytest.skip(f"not avoidable by braking alone (min gap {min_gap:.2f} m)")


def test_an_omitted_actuator_state_is_the_planners_own_last_command():
    # one lane: braking is the only avoidance (with a lane beside, the planner swerves at speed)
    road = Road.straight(lanes=1)
    planner = Planner()
    lead = Participant(kind="car", x=20.0, y=0.0, heading=0.0, speed=0.0)
    first = planner.step(EgoState(x=0.0, y=0.0, heading=0.0, speed=13.9), [lead], road)
    second = planner.step(EgoState(x=1.39, y=0.0, heading=0.0, speed=13.8), [lead], road)
    # The jerk limit binds from the last command, not from zero.
    reach = SEDAN.max_jerk * DT
    assert second.controls[0][0] >= first.controls[0][0] - reach - 1e-6
    assert second.controls[0][0] < -reach - 0.5  # further than one jerk step from zero
    planner.reset()
    again = planner.step(EgoState(x=0.0, y=0.0, heading=0.0, speed=13.9), [lead], road)
    np.testing.assert_array_equal(again.controls, first.controls)  # after reset, from zero again
    given = planner.step(EgoState(x=1.39, y=0.0, heading=0.0, speed=13.8, acceleration=0.0, steering=0.0),
                         [lead], road)
    assert given.controls[0][0] >= -reach - 1e-6  # a caller's actuator state is taken as given
