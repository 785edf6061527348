"""The REACT planner in the paper's scenarios (issue: behaviour that tests must show).

Measured Δt_wf = t_w − t_f are reported in docs/closed-loop.md next to the paper's Table 4.
A known shortfall would be a strict expected failure with the measured reason, so that it
turns into a failure the day it is fixed; there is none at present.
"""

import math

import numpy as np
import pytest

from react_mpc.sim import CruiseController, HumanDriver, ReactController, load_scenario, metrics, simulate

HAZARDOUS = ("car_following_braking", "cut_in", "rear_approaching", "intersection",
             "highway_cut_in", "highway_chain_braking")
# Euro NCAP AEB car-to-car rear, UN R157 (ALKS) — their nominal cases (the families vary them)
PROTOCOLS = ("ccr_stationary", "ccr_moving", "ccr_braking", "r157_cut_in", "r157_cut_out", "r157_deceleration")
NORMAL = ("free_driving", "steady_following", "overtaken", "adjacent_close", "ngsim_following")
ESCAPES = ("parked_car_free_lane",)  # only a swerve avoids the nominal case (issue 26)

_RUNS: dict = {}


def run(name: str, controller: str = "react"):
    if (name, controller) not in _RUNS:
        scenario = load_scenario(name)
        driver = {"react": ReactController, "human": HumanDriver, "cruise": CruiseController}[controller]()
        result = simulate(scenario, driver)
        _RUNS[name, controller] = (result, metrics(scenario, result.log))
    return _RUNS[name, controller]


@pytest.mark.parametrize("name", HAZARDOUS + PROTOCOLS + ESCAPES)
def test_react_planner_avoids_every_collision(name):
    _, m = run(name)
    assert not m["collision"], m


def test_no_parked_car_variation_collides_and_those_braking_cannot_avoid_are_passed_in_the_free_lane():
    from react_mpc.bench.families import load_family, variation
    from react_mpc.bench.sweep import avoidable

    family = load_family("parked_car_free_lane")
    unavoidable_by_braking = 0
    for index in range(family.variations):
        scenario = variation(family, index, 0)
        log = simulate(scenario, ReactController()).log
        m = metrics(scenario, log)
        assert not m["collision"], (index, m)
        if not avoidable(scenario):  # only a swerve avoids it: the ego ends in the free lane,
            unavoidable_by_braking += 1  # and it swerves at speed, not braking to walking pace beside the car
            assert log.ego[-1, 1] > scenario.road.road.lanes[1].offset - 1.0, index
            assert log.ego[:, 3].min() > 0.8 * scenario.ego.speed, index
    assert unavoidable_by_braking == 5  # the family holds cases only a swerve avoids (seed 0)


EARLY = list(HAZARDOUS)


@pytest.mark.parametrize("name", EARLY)
def test_react_warns_before_t_f_plus_3_s(name):
    scenario = load_scenario(name)
    _, m = run(name)
    assert m["first_warning_time"] is not None
    assert m["first_warning_time"] < scenario.annotations.t_f + 3.0
    assert not m["false_alarm"]


MONITORED = list(HAZARDOUS)


@pytest.mark.parametrize("name", MONITORED)
def test_react_as_a_monitor_warns_the_unwarned_driver_before_t_f_plus_3_s(name):
    # The human driver has no warning of its own: the log's levels are REACT's, assessed every step.
    scenario = load_scenario(name)
    _, m = run(name, "human")
    assert m["first_warning_time"] is not None and not m["false_alarm"]
    assert scenario.annotations.t_f <= m["first_warning_time"] < scenario.annotations.t_f + 3.0


@pytest.mark.parametrize("name", NORMAL)
def test_no_false_alarm_in_normal_driving(name):
    _, m = run(name)
    assert not m["false_alarm"] and not m["collision"], m


@pytest.mark.parametrize("name", [
    "car_following_braking",
    "intersection",
    "rear_approaching",  # the modelled human watches ahead and never brakes for it: t_d = ∞
])
def test_the_human_reacts_later_than_react_warns(name):
    react, m = run(name)
    human, _ = run(name, "human")
    braking = np.flatnonzero(human.log.note == "human: braking")
    t_d = human.log.time[braking[0]] if braking.size else np.inf
    assert m["first_warning_time"] is not None and m["first_warning_time"] < t_d


# --- driving quality: what a passenger would accept -------------------------------------
# Bounds, each justified by what a good driver does. All but one failed on the planner
# before the mode supervisor (e16fc08) in at least one scenario: 18 level changes in RV, 8
# in CF and 7 in CI; 3 quick reversals in CF; 3.4 m of creep behind the stopped lead in CF;
# 1.2 s of braking in front of the car behind in RV. The needless-stop bound did not (the
# earlier planner never stopped needlessly): it guards the new hold state.

@pytest.mark.parametrize("name", HAZARDOUS + PROTOCOLS + ESCAPES + NORMAL)
def test_a_hazard_changes_the_level_at_most_four_times_and_normal_driving_never(name):
    # Per hazard, as the issue asks: entering, escalating, easing and leaving a warning
    # about one participant; a second participant (the van parked beside a cut-in) is a
    # hazard of its own.
    _, m = run(name)
    if name in NORMAL:
        assert m["level_changes"] == 0, m["level_changes"]
    else:
        assert m["level_changes_per_hazard"] <= 4, (m["level_changes_per_hazard"], m["level_changes"])


@pytest.mark.parametrize("name", HAZARDOUS + PROTOCOLS + ESCAPES + NORMAL)
def test_the_acceleration_does_not_reverse_within_a_second_more_than_once(name):
    # One quick reversal is a new threat (the cut-in car leaving, the parked van beside it
    # taking its place); a second is a controller that hunts. Normal driving: none.
    _, m = run(name)
    assert m["quick_reversals"] <= (0 if name in NORMAL else 1), m["quick_reversals"]


@pytest.mark.parametrize("name, criterion", [("ccr_stationary", 2.1), ("ccr_braking", 2.4), ("ccr_moving", 2.0)],
                         ids=["stopped lead", "decelerating lead", "slower lead"])
def test_react_meets_the_nhtsa_forward_collision_warning_criteria(name, criterion):
    # NHTSA's FCW confirmation test (the nominal cases of the three files): the warning must
    # come at TTC >= 2.1 s (stopped lead), 2.4 s (decelerating lead), 2.0 s (slower lead).
    # REACT monitors a driver who holds the speed, as NHTSA's test driver does until the
    # warning, so the hazard unfolds as in the test.
    _, m = run(name, "cruise")
    assert m["ttc_at_first_warning"] is not None and m["ttc_at_first_warning"] >= criterion, m["ttc_at_first_warning"]


@pytest.mark.parametrize("name", HAZARDOUS + PROTOCOLS + NORMAL)
def test_no_needless_stop_no_creep_and_no_braking_for_a_threat_behind(name):
    _, m = run(name)
    assert m["needless_stop_time"] <= 0.5 + 1e-9  # moving off within 0.5 s of the way clearing
    assert m["creep"] < 0.1  # stopped behind a stopped car, the ego stays stopped
    assert m["rear_braking_time"] == 0.0  # a car closing from behind is never braked for


def test_the_mirror_checking_driver_escapes_a_car_from_behind_that_the_plain_human_ignores():
    # The fair rear-threat baseline: it speeds up where the plain human model, watching
    # ahead only, never reacts.
    scenario = load_scenario("rear_approaching")
    from react_mpc.sim import MirrorDriver
    mirror = simulate(scenario, MirrorDriver())
    plain, _ = run("rear_approaching", "human")
    assert any(mirror.log.response) and not any(plain.log.response)
    assert mirror.log.ego[:, 3].max() > plain.log.ego[:, 3].max() + 1.0
    assert metrics(scenario, mirror.log)["min_gap"] > metrics(scenario, plain.log)["min_gap"]


def test_a_cut_in_too_late_to_avoid_is_met_braking_not_coasting():
    # UN R157 cut-in, variation 14 of the family: a car at 15 km/h moves into the lane 35 m
    # ahead of an ego at 55 km/h. Only full braking within 0.3 s of its first lateral
    # motion avoids it; once no plan is collision-free the planner must mitigate. The
    # optimiser alone coasted past (impact at 10.4 m/s, no braking from 2.9 s on); the
    # mitigation brakes fully — at a third of AEB's impact speed. (With the limit on
    # passing slower traffic on the right the ego arrives slow enough to avoid it: the
    # limit is lifted here to keep the late cut-in.)
    from react_mpc.bench.families import load_family, variation
    from react_mpc import Planner, controller_parameters, vehicle_parameters
    from react_mpc.bench.sweep import AEBController

    scenario = variation(load_family("r157_cut_in"), 14, 0)
    assert metrics(scenario, simulate(scenario, ReactController()).log)["collision"] is False
    unlimited = Planner(controller_parameters().replace(undertake_speed=math.inf))
    react = simulate(scenario, ReactController(unlimited))
    aeb = metrics(scenario, simulate(scenario, AEBController()).log)
    m = metrics(scenario, react.log)
    assert aeb["collision"] and m["impact_speed"] < aeb["impact_speed"] / 3
    unsafe = np.array(["unsafe" in str(note) for note in react.log.note])
    assert unsafe.any()
    accel = react.log.control[:, 0]
    vehicle = vehicle_parameters(scenario.ego.vehicle)
    step = vehicle.max_jerk * scenario.dt
    # From the first unsafe step on, the command falls at the jerk limit to full braking —
    # all the friction ellipse leaves beside the steering — and stays there.
    from react_mpc.vehicle.bicycle import lateral_acceleration

    first = int(np.argmax(unsafe))
    for k in range(first + 1, len(accel)):
        if not (np.isfinite(accel[k]) and unsafe[k]):
            break
        speed, steer = react.log.ego[k, 3], react.log.control[k, 1]
        used = min((lateral_acceleration(speed, steer, vehicle) / vehicle.max_lateral_accel) ** 2, 1.0)
        full = -vehicle.max_brake * np.sqrt(1.0 - used)
        assert accel[k] <= max(accel[k - 1] - step, full) + 1e-6, (k, accel[k - 1], accel[k], full)


def test_stopped_behind_a_broken_down_car_the_ego_pulls_out_round_it_and_drives_on():
    # CCRs run on for 40 s: the ego stops behind the stationary car, holds pass_wait, pulls
    # out round it through the free lane and comes back up to its desired speed — without
    # touching it, creeping up to it, or more than the approach's level changes.
    import dataclasses

    from react_mpc import controller_parameters, vehicle_parameters
    from react_mpc.vehicle.bicycle import lateral_acceleration

    scenario = dataclasses.replace(load_scenario("ccr_stationary"), duration=40.0)
    result = simulate(scenario, ReactController())
    log, m = result.log, metrics(scenario, result.log)
    assert not m["collision"] and m["min_gap"] > 1.0
    notes = list(log.note)
    assert "hold" in notes and "pass" in notes and notes.index("hold") < notes.index("pass")
    held = np.flatnonzero(log.note == "hold")
    assert (held[-1] - held[0] + 2) * log.dt >= 5.0 - 1e-9  # pass_wait first (the pass starts on its last step)
    target = log.participants[0, 0]
    assert log.ego[-1, 0] > target[0] + 100.0  # well past it
    assert log.ego[-1, 3] == pytest.approx(scenario.desired_speed, abs=0.5)
    assert m["creep"] < 0.1 and m["level_changes_per_hazard"] <= 4 and m["quick_reversals"] <= 1
    passing = log.control[log.note == "pass", 0]
    assert passing.min() >= -2.5 - 1e-6 and passing.max() <= 1.5 + 1e-6  # within the nominal comfort limits
    # out and back as a planned lane change: within pass_lateral_accel but where the
    # recovery rule lifts it for a few steps to stop the drift (at the nominal limit the ego
    # came back across the lane at 2.9 m/s² for 1 s)
    vehicle, limit = vehicle_parameters(), controller_parameters().passing.pass_lateral_accel
    moving = (log.note == "pass") & (log.ego[:, 3] > 2.0)
    lateral = np.abs(lateral_acceleration(log.ego[moving, 3], log.control[moving, 1], vehicle))
    assert np.percentile(lateral, 90) <= 1.02 * limit, np.percentile(lateral, 90)
