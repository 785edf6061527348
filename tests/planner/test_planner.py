"""Closed-loop behaviour of the planner (issue: "Behaviour that tests must show")."""

import dataclasses
import math

import numpy as np
import pytest

from react_mpc import EgoState, Planner, Road, controller_parameters
from tests.helpers import car, ego_at
from tests.planner_loop import advance, overlaps, run, sqp_iterations

DT = 0.1


def planned_overlap(plan, obstacle) -> bool:
    """Does any planned pose of the ego overlap the (stationary) obstacle's footprint?"""
    return any(overlaps(EgoState(x=s[0], y=s[1], heading=s[2], speed=max(s[3], 0.0)), obstacle)
               for s in plan.states)


def trajectory(participant, steps):
    out = [participant]
    for _ in range(steps):
        out.append(advance(out[-1], DT))
    return out


def test_free_road_tracks_lane_centre_and_desired_speed_smoothly(two_lane_road):
    planner = Planner()
    plans, egos = run(planner, ego_at(12.0), [], two_lane_road, 60, desired_speed=14.0)
    assert {p.level for p in plans} == {0} and {p.mode for p in plans} == {"nominal"}
    assert all(p.status == "ok" for p in plans)
    assert max(abs(e.y) for e in egos) < 0.02 and max(abs(e.heading) for e in egos) < 1e-3
    assert egos[-1].speed == pytest.approx(14.0, abs=0.2)
    accel = np.array([p.controls[0][0] for p in plans])
    assert accel.max() <= controller_parameters().nominal.max_accel + 1e-6
    jerk = np.abs(np.diff(np.r_[0.0, accel])) / DT
    assert jerk.max() <= planner.vehicle.max_jerk + 1e-6


def test_stationary_car_too_close_to_stop_for_is_passed_in_the_free_lane(two_lane_road):
    obstacle = car(15.0, 0.0, 0.0)  # 50 km/h, 10.5 m gap: braking alone needs ≈ 16 m
    plans, egos = run(Planner(), ego_at(13.9), [obstacle], two_lane_road, 40, desired_speed=13.9)
    assert 2 in {p.level for p in plans}
    assert not any(overlaps(e, obstacle) for e in egos)
    assert egos[-1].y > 1.75 + egos[-1].width / 2  # wholly in the left lane
    assert all(not planned_overlap(p, obstacle) for p in plans if not p.fallback)
    # it braked while swerving (the swerve alone does not clear the car from 10.5 m), but
    # not to a crawl: the swerve holds the speed the collision rows leave (design choice 71)
    assert 0.7 * 13.9 < min(e.speed for e in egos) < 13.9 - 2.0


@pytest.mark.parametrize("blocked", ["solid line", "occupied lane"])
def test_without_a_usable_adjacent_lane_it_brakes_in_lane(blocked):
    road = Road.straight(lanes=2, inner="solid" if blocked == "solid line" else "dashed")
    obstacle = car(24.0, 0.0, 0.0)  # room to stop
    others = [obstacle] + ([car(22.0, 3.5, 0.0)] if blocked == "occupied lane" else [])
    plans, egos = run(Planner(), ego_at(13.9), others, road, 50, desired_speed=13.9)
    assert not any(overlaps(e, o) for e in egos for o in others)
    assert max(abs(e.y) for e in egos) + egos[0].width / 2 < 1.75  # body never leaves the lane
    assert min(e.speed for e in egos) < 1.0  # from 13.9 m/s: it (nearly) stops behind the obstacle
    assert egos[-1].x < obstacle.x - obstacle.length / 2 - egos[-1].length / 2
    assert all(not planned_overlap(p, obstacle) for p in plans if not p.fallback)


def test_braking_lead_raises_the_level_and_the_plan_decelerates_earlier_than_plain_tracking(two_lane_road):
    lead = car(20.0, 0.0, 13.9, acceleration=-6.0)
    leads = trajectory(lead, 40)
    results = {}
    for name in ("default", "no_risk"):
        plans, egos = run(Planner(name), ego_at(13.9), [lead], two_lane_road, 40, desired_speed=13.9)
        braking = [i for i, p in enumerate(plans) if p.controls[0][0] < -1.0]
        gaps = [l.x - e.x for e, l in zip(egos, leads)]
        results[name] = (plans, braking[0], min(gaps), any(overlaps(e, l) for e, l in zip(egos, leads)))
    plans, first_brake, min_gap, collided = results["default"]
    assert max(p.level for p in plans) == 2
    assert first_brake < results["no_risk"][1]
    # REACT keeps at least the standstill gap on its own plans; plain tracking's plans end
    # inside the braking lead and are caught by the verification (the last stage included),
    # so it is saved by verified braking fallbacks, not by its plans.
    assert min_gap >= Planner().parameters.following.standstill_gap and all(p.status == "ok" for p in plans)
    assert any(p.status == "constraint_violation" for p in results["no_risk"][0])
    assert not collided and not results["no_risk"][3]


def test_fast_car_from_behind_makes_the_emergency_plan_accelerate(two_lane_road):
    ego = ego_at(4.2)  # 15 km/h; the car behind closes at 2.8 m/s from 9 m: escapable forward
    plan = Planner().step(ego, [car(-9.0, 0.0, 7.0)], two_lane_road, desired_speed=4.2)
    assert plan.level == 2 and plan.direction == "B" and plan.mode == "rear"
    assert plan.controls[:, 0].max() > 1.0
    assert plan.states[-1, 3] > ego.speed + 2.0
    assert plan.cost["slack"] < 1e-2  # and the escape is collision-free (slack ~ solver tolerance)
    assert np.all(np.abs(plan.states[:, 1]) + ego.width / 2 < 1.75)  # keeps its lane


def test_cut_in_from_the_right_slows_or_shifts_left(two_lane_road):
    ego = ego_at(5.6, y=3.5)  # 20 km/h in the left lane
    cutter = car(10.0, 1.2, 4.5, heading=0.25)  # 16 km/h, slower (paper Fig. 3), entering from the right
    plans, egos = run(Planner(), ego, [cutter], two_lane_road, 15, desired_speed=5.6)
    assert max(p.level for p in plans) >= 1
    slowed = min(e.speed for e in egos) < ego.speed - 0.3
    shifted = max(e.y for e in egos) > ego.y + 0.1
    assert slowed or shifted
    assert all(e.y < 5.25 - e.width / 2 + 0.05 for e in egos)  # never past the left road edge


def test_plan_is_immutable_and_complete(two_lane_road):
    plan = Planner().step(ego_at(10.0), [car(30.0, 0.0, 8.0)], two_lane_road)
    assert plan.states.shape == (31, 4) and plan.controls.shape == (30, 2)
    assert np.array_equal(plan.first_control, plan.controls[0])
    with pytest.raises(ValueError):
        plan.states[0, 0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        plan.level = 2
    assert set(plan.cost) == {"tracking", "comfort", "risk", "slack"}
    assert plan.solve_time > 0 and plan.step_time >= plan.solve_time and plan.iterations >= 1
    np.testing.assert_allclose(plan.times[-1], 3.0)


def test_a_plan_that_needs_collision_slack_is_escalated_to_the_emergency_bounds(two_lane_road):
    from react_mpc import risk_parameters

    silent = risk_parameters().replace(T1=0.98, T2=0.99, preview_time=0.0)  # REACT stays at level 0 here
    # A car crossing from the right (no lead in the lane, so the supervisor's backstop does
    # not see it either): only the collision constraints know of the conflict.
    obstacle = car(30.0, -14.0, 7.0, heading=math.pi / 2)
    planner = Planner(risk=silent)
    plans, egos = run(planner, ego_at(13.9), [obstacle], two_lane_road, 40, desired_speed=13.9)
    assert plans[0].level == 0 and plans[0].mode == "emergency" and plans[0].safe
    assert "escalated from nominal" in plans[0].detail or plans[0].status == "constraint_violation"
    assert all(p.status != "unsafe" for p in plans)
    others = [obstacle]
    for ego in egos:  # the crossing car where it was at each step
        assert not overlaps(ego, others[-1])
        others.append(advance(others[-1], planner.parameters.dt))
    assert min(p.controls[0][0] for p in plans) < -planner.parameters.nominal.max_brake


def test_desired_speed_above_top_speed_is_capped_not_refused(two_lane_road):
    plan = Planner().step(ego_at(30.0), [], two_lane_road, desired_speed=100.0)
    assert plan.status == "ok" and plan.limits.target_speed == Planner().vehicle.max_speed


def test_the_drf_ablation_plans_with_the_drf_and_its_levels(two_lane_road):
    from react_mpc.risk.baselines import drf

    ego, parked = ego_at(13.9), car(24.0, 0.0, 0.0)
    planner = Planner("drf")
    plan = planner.step(ego, [parked], two_lane_road, desired_speed=13.9)
    assert plan.level == drf(ego, [parked], two_lane_road).level == 2 and plan.mode == "emergency"
    assert plan.status == "ok" and plan.cost["risk"] > 0.0
    # Behind the ego the DRF (a field ahead along the path) costs nothing; REACT's field does not vanish.
    behind = [car(-12.0, 0.0, 13.9)]
    drf_behind = Planner("drf").step(ego, behind, two_lane_road).cost["risk"]
    assert drf_behind < 1e-5  # only the logistic tail of the smoothed window
    assert Planner().step(ego, behind, two_lane_road).cost["risk"] > 100 * drf_behind
    plans, egos = run(Planner("drf"), ego, [parked], two_lane_road, 40, desired_speed=13.9)
    assert not any(overlaps(e, parked) for e in egos)


def test_a_warning_level_is_held_for_level_hold_then_released(two_lane_road):
    planner = Planner()
    hold = round(planner.parameters.levels.level_hold / planner.parameters.dt)
    ego = ego_at(10.0)
    warned = planner.step(ego, [car(16.0, 0.0, 0.0)], two_lane_road, desired_speed=10.0)
    assert warned.assessment.level >= 1 and warned.level == warned.assessment.level
    levels = [planner.step(ego, [], two_lane_road, desired_speed=10.0) for _ in range(hold + 2)]
    assert all(p.assessment.level == 0 for p in levels)  # REACT sees nothing any more
    assert [p.level for p in levels] == [warned.level] * hold + [0, 0]
    assert levels[0].mode != "nominal" and levels[-1].mode == "nominal"
    planner.reset()
    assert planner.step(ego, [], two_lane_road, desired_speed=10.0).level == 0
    unheld = Planner(controller_parameters().replace(level_hold=0.0))
    unheld.step(ego, [car(16.0, 0.0, 0.0)], two_lane_road, desired_speed=10.0)
    assert unheld.step(ego, [], two_lane_road, desired_speed=10.0).level == 0


@pytest.mark.parametrize("lanes", [1, 2])
def test_a_plan_reported_ok_never_overlaps_a_predicted_participant(lanes):
    # A parked car 6 m ahead of an ego at 50 km/h cannot be avoided by braking (12 m needed);
    # the planner must not call a plan through it "ok".
    road = Road.straight(lanes=lanes)
    parked = car(10.5, 0.0, 0.0)
    plans, egos = run(Planner(), ego_at(13.9), [parked], road, 12, desired_speed=13.9)
    assert any(p.status != "ok" for p in plans)  # the scene is not solvable collision-free
    for plan in plans:
        through = [overlaps(EgoState(x=s[0], y=s[1], heading=s[2], speed=s[3]), parked) for s in plan.states[1:]]
        if plan.status == "ok":
            assert plan.safe and not any(through), plan.detail
        assert plan.safe == (plan.status == "ok") or plan.fallback
        assert np.all(np.isfinite(plan.controls))


def test_an_emergency_that_brakes_and_swerves_shares_the_tyres_grip():
    # 50 km/h, a parked car 10.5 m ahead, the left lane free: the swerve alone does not clear
    # it, so the plan brakes too; braking (8 m/s²) and cornering (7 m/s²) may not both be
    # used in full — the friction circle of the vehicle's limits. (From 30 m at 72 km/h the
    # swerve clears the car at speed: design choice 71.)
    from react_mpc.ocp.problem import grip_usage
    from react_mpc.vehicle.bicycle import lateral_acceleration

    planner = Planner()
    parked = car(15.0, 0.0, 0.0)
    plans, egos = run(planner, ego_at(13.9), [parked], Road.straight(lanes=2), 12, desired_speed=13.9)
    v = planner.vehicle
    both = False
    for plan in plans:
        if plan.status != "ok":
            continue
        fastest = np.maximum(plan.states[:-1, 3], plan.states[1:, 3])
        lateral = np.abs(lateral_acceleration(fastest, plan.controls[:, 1], v))
        assert np.all(grip_usage(fastest, plan.controls[:, 0], plan.controls[:, 1], v) <= 1.0 + 1e-3)
        both |= bool(np.any((plan.controls[:, 0] < -4.0) & (lateral > 3.0)))
    assert both  # it brakes and swerves at once, within the circle
    assert not any(overlaps(e, parked) for e in egos)


def test_a_plan_that_ends_inside_a_participant_is_not_ok():
    # The OCP has no collision rows at the last stage; the verification checks it.
    planner = Planner()
    ego = EgoState(x=0.0, y=0.0, heading=0.0, speed=15.0)
    end = planner.step(ego, [], None, desired_speed=15.0).states[-1]
    far = car(200.0, 60.0, 0.0)
    predicted = np.tile([200.0, 60.0, 0.0, 0.0], (planner.horizon + 1, 1))
    predicted[-1] = [end[0], end[1], 0.0, 0.0]  # there, at stage N only, where the ego would end
    planner.reset()
    plan = planner.step(ego, [far], None, desired_speed=15.0, predictions=[predicted])
    assert plan.status != "ok"
    assert np.hypot(*(plan.states[-1, :2] - predicted[-1, :2])) > 2.0 or not plan.safe


def test_a_drift_across_the_lane_is_caught_within_the_lane_not_by_full_braking():
    # Nominal, no one about, the ego at 20 m/s heading 0.1 rad towards its lane's right
    # edge (2 m/s across): stopping that within the lane needs about 3.5 m/s², more than
    # the nominal mode's 3 m/s² comfort limit. The limit rises to what the drift needs
    # (choice 50): the plan stays in the lane at its speed. Without it the plan had to
    # cross the line, and the step fell back to full braking.
    ego = EgoState(x=0.0, y=-0.3, heading=-0.1, speed=20.0, acceleration=0.0, steering=0.0)
    road = Road.straight(lanes=2, lane_width=3.5)
    planner = Planner()
    plan = planner.step(ego, [], road, desired_speed=20.0)
    assert plan.status == "ok" and plan.safe, plan.detail
    half = 0.5 * planner.vehicle.width
    low, high = plan.limits.lateral_band
    assert np.all(plan.states[:, 1] - half >= low - 0.05) and np.all(plan.states[:, 1] + half <= high + 0.05)
    assert plan.controls[:, 0].min() > -0.5  # no braking for it
    assert plan.limits.max_lateral_accel > controller_parameters().nominal.max_lateral_accel


def test_without_the_recovery_rule_the_same_drift_needs_the_fallback():
    # The counterpart of the test above, so that it keeps meaning something: with the
    # nominal comfort limit as a hard bound, no plan keeps the lane.
    ego = EgoState(x=0.0, y=-0.3, heading=-0.1, speed=20.0, acceleration=0.0, steering=0.0)
    plan = Planner(controller_parameters().replace(recovery_margin=0.0)).step(
        ego, [], Road.straight(lanes=2, lane_width=3.5), desired_speed=20.0)
    assert plan.status != "ok" or not plan.safe


def test_a_plan_counts_the_solves_its_step_made():
    # What makes a step slow (bench latency's closed loop): a straight nominal step solves
    # once; on a curve a plan far from its guess is solved again about itself, and a refined
    # or escalated plan is a second solve.
    from react_mpc.sim import ReactController, load_scenario, simulate

    first = Planner(warm_up=False).step(EgoState(x=0.0, y=0.0, heading=0.0, speed=10.0), [], Road.straight())
    assert first.solves == 1
    run = simulate(load_scenario("curved_cut_in"), ReactController(Planner(warm_up=False)))
    plans = [p for p in run.plans if p is not None]
    assert all(p.solves >= 1 for p in plans)
    assert all(p.solves >= 2 for p in plans if p.detail.startswith(("refined", "escalated")))
    assert any(p.solves >= 2 for p in plans)


def test_a_step_spends_at_most_its_iteration_budget_after_its_first_solve():
    # The emergency path (re-linearisation on a curve, escalation, refinement) drew up to 15
    # SQP iterations after a step's first solve in the curved cut-in; the budget is a count,
    # so the plan does not depend on the machine.
    from react_mpc.sim import ReactController, load_scenario, simulate

    extra = 2
    parameters = controller_parameters().replace(extra_iterations=extra)
    planner = Planner(parameters, warm_up=False)
    with sqp_iterations(planner) as per_step:
        simulate(load_scenario("curved_cut_in"), ReactController(planner))
    # The manoeuvre classes add their own budget, and run only where the optimiser's plan
    # failed verification: such a step ends in a lane change or a mitigation.
    classes = parameters.solver.manoeuvre_iterations
    tried = [plan.detail.startswith("lane change") or plan.status in ("constraint_violation", "unsafe")
             for _, plan in per_step]
    assert all(sum(s[1:]) <= extra + (classes if t else 0) for (s, _), t in zip(per_step, tried))
    assert any(sum(s[1:]) == extra and plan.solves >= 2 for s, plan in per_step)  # the budget was reached
    assert all(len(s) == plan.solves for s, plan in per_step)
    assert all(np.all(np.isfinite(plan.controls)) for _, plan in per_step)


def test_the_iteration_budget_is_at_least_one_iteration():
    with pytest.raises(ValueError, match=r"SolverParameters\.extra_iterations must be a positive integer, got 0"):
        controller_parameters().replace(extra_iterations=0)
