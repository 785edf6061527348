"""Result objects print a short summary, never their arrays (issue: "`a.map` floods a REPL")."""

import dataclasses
import math

import numpy as np
import pytest

from react_mpc import EgoState, Planner, Road, assess
from react_mpc.risk import RiskMap
from react_mpc.risk.riskmap import preview, preview_times
from react_mpc.risk.inputs import resolve_scene
from react_mpc.sim import CruiseController, Log, ReactController, load_scenario, simulate

from tests.helpers import car, ego_at


def summary(obj, max_lines: int = 3) -> str:
    """repr(obj), checked to be a short human summary: few lines, no array dump, str() the same."""
    text = repr(obj)
    lines = text.splitlines()
    assert 1 <= len(lines) <= max_lines, text
    assert all(len(line) <= 200 for line in lines), text
    assert "[[" not in text and "array(" not in text and "np.float" not in text, text
    assert "no summary" not in text, text  # the guard did not have to step in
    assert text.startswith(type(obj).__name__ + "("), text
    assert str(obj) == text
    return text


@pytest.fixture(scope="module")
def road() -> Road:
    return Road.straight(lanes=2, lane_width=3.5)


@pytest.fixture(scope="module")
def planner() -> Planner:
    return Planner()


def test_an_assessment_names_its_level_risk_direction_and_summarises_its_map(road):
    a = assess(ego_at(13.9), [car(15.0, 0.0, 0.0, id="B")], road)
    text = summary(a)
    assert a.level == 2
    assert f"level={a.level} (emergency)" in text and f"R_t={a.risk:.3f}" in text
    assert f"T1'={a.thresholds[0]:.2f} T2'={a.thresholds[1]:.2f}" in text
    assert f"d*={a.direction}" in text and "car B (#0)" in text
    assert repr(a.message) in text and f"lookahead={a.lookahead:.1f} s" in text
    assert repr(a.map) in text


def test_a_risk_map_gives_cells_extent_peak_and_reachable_cells(road):
    grid = assess(ego_at(13.9), [car(15.0, 0.0, 0.0)], road).map
    text = summary(grid, max_lines=1)
    assert f"{grid.along.size}×{grid.across.size} cells" in text
    length = (grid.along[-1] - grid.along[0]) * grid.along.size / (grid.along.size - 1)
    width = (grid.across[-1] - grid.across[0]) * grid.across.size / (grid.across.size - 1)
    assert f"over {length:.1f} m × {width:.1f} m" in text
    assert f"reachable {int(grid.reachable.sum())}/{grid.reachable.size}" in text
    assert "1 participant," in text and " in F," in text  # the stopped car straight ahead
    assert "J in" in text  # the peak energy carries its unit


def test_an_empty_scene_and_its_preview_batch_print_short(road):
    a = assess(ego_at(10.0), [], road)
    text = summary(a)
    assert "level=0 (safe)" in text and "dominant=road" in text and "0 participants" in text
    ego, others, road_, params = resolve_scene(ego_at(10.0), [car(20.0, 0.0, 5.0)], road, "default")
    batch = preview(ego, others, road_, params, preview_times(params.grid))
    text = summary(batch, max_lines=1)
    assert f"{batch.times.size} scenes" in text and "1/1 participants near Ω" in text


def test_a_plan_gives_status_level_mode_horizon_first_control_and_timing(planner, road):
    planner.reset()
    plan = planner.step(ego_at(13.9), [car(15.0, 0.0, 0.0, id="B")], road, desired_speed=13.9)
    text = summary(plan)
    assert f"status={plan.status!r}" in text and f"level={plan.level}" in text and f"mode={plan.mode!r}" in text
    assert f"horizon {len(plan.controls)} stages" in text
    assert f"a={plan.controls[0, 0]:+.2f} m/s² δ={plan.controls[0, 1]:+.3f} rad" in text
    assert f"solve {1e3 * plan.solve_time:.1f} ms" in text and f"safe={plan.safe}" in text
    assert plan.cost._evaluate is not None  # printing did not evaluate the lazy cost breakdown


def test_a_fallback_plan_and_a_broken_plan_print_without_raising(planner, road):
    planner.reset()
    planner.deadline = 1e-9  # read at every step: no solve can finish, the fallback brakes
    try:
        fallback = planner.step(ego_at(13.9), [car(30.0, 0.0, 0.0)], road, desired_speed=13.9)
    finally:
        planner.deadline = None
    assert fallback.fallback
    text = summary(fallback)
    assert "status='deadline' (fallback)" in text and "full braking" in text

    nan = dataclasses.replace(fallback, states=np.full_like(fallback.states, np.nan),
                              controls=np.full_like(fallback.controls, np.nan), solve_time=math.nan,
                              defect=math.nan, max_collision_slack=math.nan)
    assert "a=nan m/s² δ=nan rad" in summary(nan)
    empty = dataclasses.replace(fallback, states=np.zeros((1, 4)), controls=np.zeros((0, 2)), assessment=None)
    assert "first control none" in summary(empty) and "no assessment" in repr(empty)


def test_a_repr_never_raises_even_on_a_malformed_object():
    broken = RiskMap(*[np.zeros(0)] * 9)
    text = repr(broken)
    assert text.startswith("RiskMap(") and len(text.splitlines()) == 1


def test_a_scenario_gives_name_duration_road_and_participants():
    scenario = load_scenario("intersection")
    text = summary(scenario)
    assert text.startswith(f"Scenario({scenario.name!r}, {scenario.duration:g} s")
    assert f"({scenario.steps} steps)" in text and "road: intersection, 2 lanes" in text and "crossing" in text
    assert f"{len(scenario.participants)} participant" in text
    assert all(spec.initial.label in text for spec in scenario.participants)
    for part in (scenario.road, *scenario.participants, *(s.behaviour for s in scenario.participants)):
        summary(part, max_lines=1)
    assert "0 participants; not hazardous" in summary(load_scenario("free_driving"))


def test_a_replayed_trajectory_is_summarised_not_dumped():
    scenario = load_scenario("ngsim_following")
    text = summary(scenario)
    spec = scenario.participants[0]
    samples = spec.behaviour.params["trajectory"]["time"].size
    assert f"trajectory of {samples} samples" in summary(spec, max_lines=1)
    assert len(repr(scenario)) < 600  # the default repr printed every sample (about 30 000 characters)


def test_a_run_and_its_log_give_outcome_levels_and_timing(tmp_path):
    scenario = load_scenario("intersection")
    run = simulate(scenario, CruiseController())  # plain cruise hits the crossing car
    log = run.log
    assert log.collision >= 0
    for text in (summary(run), summary(log)):
        assert repr(scenario.name) in text and f"controller={log.controller!r}" in text
        hit = str(log.participant_ids[log.collision])
        assert f"collision: participant {hit!r} at {log.collision_time:.1f} s" in text
        assert "levels 0→1→2" in text and f"peak R_t={np.nanmax(log.risk):.3f}" in text
    assert f"{log.time.size}/{scenario.steps} steps" in repr(run) and "no plans" in repr(run)
    assert f"{log.time.size} steps × {log.dt:g} s" in repr(log) and "latency mean" in repr(log)
    assert repr(Log.load(log.save(tmp_path / "log.npz"))) == repr(log)


def test_a_planned_run_counts_its_plans(planner):
    scenario = dataclasses.replace(load_scenario("intersection"), duration=0.5)
    run = simulate(scenario, ReactController(planner))
    text = summary(run)
    statuses = [plan.status for plan in run.plans]
    assert f"{len(statuses)} plans: " in text and f"{statuses.count('ok')} ok" in text
    assert "collision: none" in text and "levels 0" in text
    unmonitored = simulate(scenario, CruiseController(), monitor=False)
    assert "levels –" in summary(unmonitored) and "R_t not assessed" in repr(unmonitored.log)


def test_small_input_objects_keep_their_dataclass_repr():
    ego = EgoState(x=0.0, y=0.0, heading=0.0, speed=1.0)
    assert repr(ego).startswith("EgoState(x=0.0, y=0.0, heading=0.0, speed=1.0")


def test_a_solver_result_gives_its_status_not_its_decision_vector():
    from react_mpc.ocp.solvers import SolverResult

    text = repr(SolverResult(np.linspace(0.0, 1.0, 400), "deadline", "stopped at the deadline", 3, 0.0123))
    assert "'deadline'" in text and "400 values" in text and "12.30 ms" in text and "0.5" not in text


def test_a_planner_and_its_controller_print_their_configuration():
    from react_mpc import Planner
    from react_mpc.sim import ReactController

    planner = Planner(backend="ipopt", deadline=0.05, warm_up=False)
    text = repr(planner)
    assert text.startswith("Planner(ipopt,") and "deadline 50 ms" in text and "0 problem(s) built" in text
    assert "0x" not in repr(ReactController(planner)) and repr(planner) in repr(ReactController(planner))
