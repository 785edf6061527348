"""Curved lanes and turns in closed loop (issue 13): REACT's Ω and sectors and the planner's
lane and road bounds follow the lanes, the curved cut-in and the left turn across an
oncoming car run without collision, and straight roads give what they gave before."""

from __future__ import annotations

import dataclasses
import math
import re
from functools import lru_cache

import numpy as np
import pytest

from react_mpc import EgoState, Participant, Planner, Road, assess
from react_mpc.lanes import ReferencePath
from react_mpc.risk.riskmap import frame_heading
from react_mpc.sim import load_scenario, simulate
from react_mpc.sim.controllers import HumanDriver, ReactController
from react_mpc.vehicle.bicycle import steer_for_curvature
from react_mpc.params import vehicle_parameters

RADIUS = 150.0
CURVE = Road(lanes=Road.straight(2, 3.5).lanes,
             path=ReferencePath.from_pieces((0.0, 0.0), 0.0, [(20.0, 0.0), (RADIUS * math.pi, 1 / RADIUS)]))


def _on_curve(s: float, d: float, speed: float, kind: str | None = None, **extra):
    x, y = (float(v) for v in CURVE.from_frame(s, d))
    heading = float(CURVE.heading_along(s))
    if kind is None:
        return EgoState(x, y, heading, speed, **extra)
    return Participant(kind, x, y, heading, speed, **extra)


@lru_cache(maxsize=None)
def _run(name: str, controller: str):
    return simulate(load_scenario(name), ReactController() if controller == "react" else HumanDriver())


def test_omega_and_the_sectors_are_aligned_with_the_lane_at_the_ego_not_with_the_road_start():
    s = 20.0 + RADIUS * math.radians(60.0)  # the lane heads 60° from the road's start here
    ego = _on_curve(s, 0.0, 15.0)
    lead = _on_curve(s + 20.0, 0.0, 5.0, "car")  # in the ego's lane, 20 m on along the curve
    assert frame_heading(ego, CURVE) == pytest.approx(math.radians(60.0), abs=1e-9)
    assessment = assess(ego, [lead], CURVE, desired_speed=15.0)
    assert assessment.level >= 1 and assessment.direction == "F"
    beside = _on_curve(s, 3.5, 15.0, "car")  # abreast in the lane to the left
    assert assess(ego, [beside], CURVE, desired_speed=15.0).direction == "L"


def test_a_plan_on_a_curve_follows_its_lane_with_the_curvature_as_feed_forward():
    planner = Planner()
    ego = _on_curve(20.0 + 10.0, 0.0, 20.0, acceleration=0.0, steering=0.0)
    plan = None
    for _ in range(15):  # settle from zero steering into the curve's steady state
        plan = planner.step(ego, [], CURVE, desired_speed=20.0)
        x, y, h, v = planner.model.step(np.array([ego.x, ego.y, ego.heading, ego.speed]), plan.controls[0])
        ego = EgoState(float(x), float(y), float(h), float(v), acceleration=float(plan.controls[0][0]),
                       steering=float(plan.controls[0][1]))
    assert plan.status == "ok"
    s, d = CURVE.to_frame(plan.states[:, 0], plan.states[:, 1])
    assert np.all(s > 20.0) and np.max(np.abs(d)) < 0.15  # 3 s along the arc within 15 cm of the lane centre
    heading_error = plan.states[:, 2] - CURVE.heading_along(s)
    assert np.max(np.abs(heading_error)) < 0.02
    steady = float(steer_for_curvature(1 / RADIUS, vehicle_parameters("sedan")))
    assert plan.controls[5:, 1] == pytest.approx(np.full(len(plan.controls) - 5, steady), abs=0.004)


def test_a_plan_keeps_the_road_edges_of_a_curve_when_it_avoids():
    planner = Planner()
    s = 20.0 + 30.0
    ego = _on_curve(s, 0.0, 15.0, acceleration=0.0, steering=float(steer_for_curvature(1 / RADIUS, vehicle_parameters("sedan"))))
    parked = _on_curve(s + 35.0, 0.0, 0.0, "static_obstacle")
    for _ in range(30):
        plan = planner.step(ego, [parked], CURVE, desired_speed=15.0)
        x, y, h, v = planner.model.step(np.array([ego.x, ego.y, ego.heading, ego.speed]), plan.controls[0])
        ego = EgoState(float(x), float(y), float(h), float(v), acceleration=float(plan.controls[0][0]),
                       steering=float(plan.controls[0][1]))
        _, d = CURVE.to_frame(plan.states[:, 0], plan.states[:, 1])
        low, high = CURVE.boundaries()[0][0], CURVE.boundaries()[-1][0]
        assert np.all(d >= low + 0.5) and np.all(d <= high - 0.5), "the plan left the curved road"
        assert plan.safe or plan.fallback


def test_the_curved_cut_in_is_avoided_within_the_curved_lanes():
    log = _run("curved_cut_in", "react").log
    road = load_scenario("curved_cut_in").road.road
    assert log.collision < 0
    s, d = road.to_frame(log.ego[:, 0], log.ego[:, 1])
    assert s[-1] - s[0] > 240.0  # it drove the curve, not off it
    assert np.all(np.abs(d - 3.75) < 0.6)  # in the middle lane throughout (braking, not swerving)
    heading_error = np.abs(np.remainder(log.ego[:, 2] - road.heading_along(s) + math.pi, 2 * math.pi) - math.pi)
    assert heading_error.max() < math.radians(3.0)
    t_f = load_scenario("curved_cut_in").annotations.t_f
    # it braked for the cutter within a second of its first lateral motion (REACT's
    # warning is not needed for that: the time-gap following brakes before REACT's field
    # reaches T1')
    soon = (log.time >= t_f) & (log.time <= t_f + 1.0)
    assert log.control[soon, 0].min() <= -2.0
    assert np.nanmin(log.clearance) > 2.0


def test_the_human_driver_keeps_its_lane_on_the_curve_with_the_feed_forward():
    log = _run("curved_cut_in", "human").log
    road = load_scenario("curved_cut_in").road.road
    _, d = road.to_frame(log.ego[:, 0], log.ego[:, 1])
    assert np.all(np.abs(d - 3.75) < 0.3)


def test_the_left_turn_yields_to_the_oncoming_car_and_completes_the_turn():
    scenario = load_scenario("left_turn")
    log = _run("left_turn", "react").log
    assert log.collision < 0
    # in the oncoming lane (y > 1.75 − half the ego's width) only after the oncoming car went by
    inside = np.flatnonzero(log.ego[:, 1] > 1.75 - 0.9)
    assert inside.size, "the ego never turned"
    oncoming_x = log.participants[inside[0], 0, 0]
    assert oncoming_x < log.ego[inside[0], 0] - 5.0
    # it completed the turn onto the crossing road's northbound lane, heading north
    assert log.ego[-1, 1] > 10.0
    assert abs(log.ego[-1, 0] - (scenario.road.crossing.origin[0])) < 0.6
    assert abs(math.degrees(log.ego[-1, 2]) - 90.0) < 8.0
    # and the turn was driven within the route's lanes, at a speed the curve allows
    s, d = scenario.road.road.to_frame(log.ego[:, 0], log.ego[:, 1])
    assert np.all(np.abs(d) < 1.0)
    on_arc = (s > 500.0) & (s < 500.0 + 10.0 * math.pi / 2)
    # within 25 % of the comfort bound the curve speed keeps (models/controller.toml curve_lateral_accel = 2;
    # the excess is the ego speeding up as it leaves the arc)
    assert on_arc.any() and np.max(log.ego[on_arc, 3] ** 2 / 10.0) < 2.5  # lateral acceleration [m/s²]


def test_the_left_turn_is_a_real_hazard_the_unwarned_human_does_not_yield():
    assert _run("left_turn", "human").log.collision >= 0


# Recorded at commit 3fd224d, before roads had reference paths (Road.straight only): the
# last ego state, the smallest clearance and the summed warning levels of three straight
# and crossing scenarios with the human driver (the simulator, the road frame and the
# drivers' lane keeping; the REACT planner's rows were dropped when its supervisor changed
# on purpose, issue 16). Lane frames and curve feed-forward must leave them as they were.
BEFORE = [
    ("highway_cut_in", "human", [241.600179882, 3.75, 0.0, 19.503981543], 7.552222428, 14),
    ("ccr_braking", "human", [135.383633281, 0.0, 0.0, 0.50395602], 2.643966719, 118),
    ("intersection", "human", [11.37233454, 0.0, 0.0, 5.327189619], 2.605176423, 94),
]


@pytest.mark.parametrize("name, controller, last, clearance, levels", BEFORE, ids=[f"{b[0]}-{b[1]}" for b in BEFORE])
def test_straight_road_results_are_unchanged(name, controller, last, clearance, levels):
    log = _run(name, controller).log
    assert log.ego[-1] == pytest.approx(last, abs=1e-6)
    assert float(np.nanmin(log.clearance)) == pytest.approx(clearance, abs=1e-6)
    assert int(log.level.sum()) == levels


def test_a_participant_in_the_inner_lane_is_predicted_at_its_own_speed_round_the_curve():
    from react_mpc.planner.prediction import lane_following

    times = 0.1 * np.arange(31)
    inner = _on_curve(40.0, 3.5, 10.0, "car")  # lane 1 of the left-hand curve: the shorter way round
    track = lane_following(inner, times, CURVE)
    travelled = np.sum(np.hypot(*np.diff(track[:, :2], axis=0).T))
    assert travelled == pytest.approx(10.0 * 3.0, rel=0.005)  # 10 m/s along its own lane, not the reference's
    _, d = CURVE.to_frame(track[:, 0], track[:, 1])
    assert d == pytest.approx(np.full(len(times), 3.5), abs=1e-6)
    assert track[-1, 2] == pytest.approx(float(CURVE.heading_at(track[-1, 0], track[-1, 1])), abs=1e-6)


def test_curved_scenarios_report_bad_roads_and_positions_by_their_key(tmp_path):
    from react_mpc.sim import ScenarioError

    base = load_scenario("curved_cut_in").file
    text = open(base, encoding="utf-8").read()
    cases = {
        "radius = 500.0": ("radius = 3.0", "road.pieces: Road.path curves with radius 3 m"),
        's = 45.0\nd = 3.75\nspeed_kmh = 100.0\n[participants.behaviour]\ntype = "lane"':
            ('s = 45.0\nd = 3.75\nheading_deg = 50.0\nspeed_kmh = 100.0\n[participants.behaviour]\ntype = "lane"',
             "participants[0].behaviour.type: 'lane' follows the ego's road"),
        "[ego]\ns = 0.0": ("[ego]\nx = 0.0\ns = 0.0", "ego.x: give a position as x, y (world) or as s, d"),
    }
    for old, (new, message) in cases.items():
        assert old in text, old
        path = tmp_path / "curved_cut_in.toml"
        path.write_text(text.replace(old, new, 1), encoding="utf-8")
        with pytest.raises(ScenarioError, match=re.escape(message)):
            load_scenario(path)


def test_handed_over_mid_curve_beyond_the_comfort_limit_it_keeps_the_lane_and_slows():
    # 25 m/s on a 100 m radius: 6.25 m/s² of lateral acceleration, beyond the nominal 3.
    # The lane's curvature is what the ego needs to stay in it, so the limit rises to it
    # (choice 50) and the planner brakes, within the nominal mode's comfort braking, towards
    # the curve speed: no fallback. With the
    # comfort limit as a hard bound, the first ten steps were fallbacks.
    radius = 100.0
    curve = Road(lanes=Road.straight(2, 3.5).lanes,
                 path=ReferencePath.from_pieces((0.0, 0.0), 0.0, [(20.0, 0.0), (radius * math.pi, 1 / radius)]))
    x, y = (float(v) for v in curve.from_frame(60.0, 0.0))
    ego = EgoState(x, y, float(curve.heading_along(60.0)), 25.0)
    planner = Planner()
    for _ in range(30):
        plan = planner.step(ego, [], curve, desired_speed=25.0)
        assert plan.status == "ok" and plan.safe, plan.detail
        assert plan.controls[0][0] >= -planner.parameters.nominal.max_brake - 1e-6
        state = planner.model.step(np.array([ego.x, ego.y, ego.heading, ego.speed]), plan.controls[0])
        ego = EgoState(*(float(v) for v in state), acceleration=float(plan.controls[0][0]),
                       steering=float(plan.controls[0][1]))
        assert abs(float(curve.to_frame(ego.x, ego.y)[1])) < 0.1
    assert ego.speed < 22.0
