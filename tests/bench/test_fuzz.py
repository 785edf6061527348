"""The fuzz and fault campaign (``python -m react_mpc.bench fuzz``): a small seeded slice
runs here and must find nothing; the 10⁵-step figures of docs/robustness.md come from the command."""

import types
from pathlib import Path

import numpy as np
import pytest

from react_mpc.bench.__main__ import main
from react_mpc.bench.fuzz import (FAULTS, ROAD_TYPES, fuzz_faults, fuzz_planner, fuzz_scenarios, mutate, random_scene,
                                   tightest_radius, violations)
from react_mpc.params import vehicle_parameters
from react_mpc.planner import Planner
from react_mpc.sim import ScenarioError
from react_mpc.sim.scenario import scenario_from_data


def test_a_seeded_slice_of_random_scenes_finds_no_defect_on_any_road_type():
    tally = fuzz_planner(24, seed=0, loop_steps=4)
    assert tally.steps == 24 * 5
    assert tally.defects == 0, tally.as_dict()
    assert tally.statuses["ok"] > 0 and sum(tally.statuses.values()) > tally.statuses["ok"]  # both kinds seen
    assert set(tally.by_road) == set(ROAD_TYPES)
    for road_type, part in tally.by_road.items():  # every road type drawn in turn, each clean
        assert part.steps == 6 * 5 and part.defects == 0, (road_type, part.as_dict())
    assert sum(part.steps for part in tally.by_road.values()) == tally.steps


def _road_table(lanes, width, radius, side):
    if side.startswith("turn_"):
        return {"type": "intersection", "lanes": lanes, "lane_width": width, "route": side[5:], "turn_radius": radius}
    return {"type": "curved", "lanes": lanes, "lane_width": width,
            "pieces": [{"length": 1.0, "radius": radius if side == "left" else -radius}]}


def _loads(table) -> bool:
    data = {"name": "t", "duration": 0.1, "road": table, "ego": {"x": 0.0, "y": 0.0, "speed_kmh": 0.0},
            "annotations": {"hazardous": False}}
    try:
        scenario_from_data(data, Path("t.toml"))
        return True
    except ScenarioError:
        return False


@pytest.mark.parametrize("side", ["left", "right", "turn_left", "turn_right"])
def test_the_tightest_radius_is_the_loaders_own_bound(side):
    radius = tightest_radius(3, 3.5, side)
    assert _loads(_road_table(3, 3.5, radius * 1.001, side))
    assert not _loads(_road_table(3, 3.5, radius * 0.999, side))


def test_random_scenes_cover_each_road_type_and_are_seeded():
    vehicle = vehicle_parameters("sedan")
    rng = np.random.default_rng(5)
    scenes = {road_type: [random_scene(rng, vehicle, road_type) for _ in range(24)] for road_type in ROAD_TYPES}
    assert all(scene.road.is_straight for scene in scenes["straight"])
    curved = [scene.road for scene in scenes["curved"]]
    # arcs down to the tightest radius these lanes take, and straight pieces between them
    tightest = [1 / road.max_curvature() / tightest_radius(len(road.lanes), road.lanes[0].width,
                                                            "left" if max(s.curvature for s in road.reference.segments)
                                                            == road.max_curvature() else "right")
                for road in curved if road.max_curvature() > 0]
    assert min(tightest) < 1.5 and any(seg.curvature == 0.0 for road in curved for seg in road.reference.segments)
    assert all(len(scene.road.reference.segments) > 1 for scene in scenes["sampled"][:10] if not scene.road.is_straight)
    junctions = scenes["junction"]
    assert all(scene.crossing is not None for scene in junctions)
    turns = [scene.road.reference.segments[1].curvature for scene in junctions if not scene.road.is_straight]
    assert min(turns) < 0 < max(turns) and len(turns) < len(junctions)  # left, right and straight across
    crossing = [p for scene in junctions + scenes["curved"] for p in scene.participants
                if p.kind in ("pedestrian", "cyclist") and p.speed < 8.0]
    assert len(crossing) > 20
    again = random_scene(np.random.default_rng(9), vehicle, "sampled")
    assert again == random_scene(np.random.default_rng(9), vehicle, "sampled")


@pytest.mark.parametrize("fault", FAULTS)
def test_an_injected_solver_fault_gives_a_flagged_plan_within_the_limits_and_the_planner_recovers(fault):
    tally = fuzz_faults(4, seed=1, faults=(fault,))[fault]
    assert tally.defects == 0, tally.as_dict()
    assert tally.statuses["ok"] == 0  # never reported as a sound solve
    assert tally.statuses["recovered"] == tally.statuses["recoverable"]


def test_mutated_scenario_files_load_or_fail_naming_the_file():
    outcomes = fuzz_scenarios(300, seed=2)
    assert set(outcomes) <= {"ok", "error"}, outcomes
    assert outcomes["ok"] > 0 and outcomes["error"] > 0


def test_the_mutator_is_seeded_and_changes_the_file():
    text = "name = 'a'\nduration = 5.0\n[road]\nlanes = 2\n"
    a = [mutate(text, np.random.default_rng(3)) for _ in range(2)]
    assert a[0] == a[1] and a[0] != text.encode()


def test_the_limit_check_catches_what_it_is_for():
    planner = Planner()
    v, dt = planner.vehicle, planner.parameters.dt
    controls = np.zeros((planner.horizon, 2))
    controls[3, 0] = -v.max_brake - 1.0  # beyond full braking, and a jump
    controls[5, 1] = v.max_steer + 0.1
    states = planner.model.rollout(np.array([0.0, 0.0, 0.0, 20.0]), controls)
    plan = types.SimpleNamespace(states=states, controls=controls)
    assert {"acceleration", "jerk", "steering", "steering_rate"} <= set(violations(plan, planner, np.zeros(2)))
    calm = types.SimpleNamespace(states=planner.model.rollout(np.array([0.0, 0.0, 0.0, 20.0]), np.zeros_like(controls)),
                                 controls=np.zeros_like(controls))
    assert violations(calm, planner, np.zeros(2)) == []
    assert dt > 0


def test_the_command_reports_zero_defects_and_exits_0(capsys):
    code = main(["fuzz", "--steps", "12", "--loop-steps", "2", "--mutations", "20", "--fault-scenes", "1",
                 "--jobs", "1", "--quiet"])
    out = capsys.readouterr().out
    assert code == 0 and "defects: 0" in out and "planner: 12 steps" in out
    assert all(f"  {road_type}" in out for road_type in ROAD_TYPES) and "solver_failed" in out
    with pytest.raises(SystemExit) as exit_:
        main(["fuzz", "--steps", "0"])
    assert exit_.value.code == 2


def test_a_solver_that_reports_a_non_finite_time_is_not_trusted():
    import dataclasses

    from react_mpc import EgoState, Road

    planner = Planner()
    for key, (problem, solver) in list(planner._problems.items()):
        real = solver.solve

        def lying(*args, _real=real, **kwargs):
            return dataclasses.replace(_real(*args, **kwargs), solve_time=float("nan"))

        solver.solve = lying
    plan = planner.step(EgoState(x=0.0, y=0.0, heading=0.0, speed=10.0), [], Road.straight(lanes=2))
    assert plan.fallback and plan.status == "non_finite" and "timing" in plan.detail
    assert all(np.isfinite(v) for v in plan.timing.values()) and np.all(np.isfinite(plan.controls))


def test_a_loader_that_hangs_or_crashes_is_reported_as_such(tmp_path, monkeypatch):
    import time

    import react_mpc.sim
    from react_mpc.bench.fuzz import check_scenario_file

    path = tmp_path / "any.toml"
    path.write_text("name = 'x'\n")
    monkeypatch.setattr(react_mpc.sim, "load_scenario", lambda p: time.sleep(30))
    assert check_scenario_file(path, time_limit=0.2) == "hang"
    monkeypatch.setattr(react_mpc.sim, "load_scenario", lambda p: {}["missing"])
    assert check_scenario_file(path).startswith("crash: KeyError")


def test_ok_plans_on_curves_are_checked_against_the_predictions_the_planner_made():
    # The campaign's scene 258 (seed 0: chunk 2, its 9th scene), a sampled centre line: the
    # planner predicts the participants along the lanes there; the check predicted them on
    # straight lines and counted six ok plans as overlapping paths nobody planned with.
    tally = fuzz_planner(9, seed=2, first=250)
    assert tally.by_road["sampled"].steps == 3 * 6
    assert tally.ok_overlaps == 0, tally.examples


def test_a_closed_loop_that_drives_the_ego_out_of_the_planners_domain_ends_and_is_counted(monkeypatch):
    # An ego drawn 3 m beside the road, heading straight away from it at 40 m/s, is beyond
    # OFF_ROAD_LANES lane widths of the edge within the loop; step refuses such an ego by
    # contract, which the campaign counted as an exception defect (35 in 25,000 steps).
    from react_mpc import EgoState, Road
    from react_mpc.bench import fuzz

    road = Road.straight(lanes=1)
    ego = EgoState(x=0.0, y=1.75 + 3.0, heading=1.5708, speed=40.0, vehicle="sedan")
    scene = fuzz.FuzzScene("straight", ego, (), road, 0.0, 40.0)
    monkeypatch.setattr(fuzz, "random_scene", lambda rng, vehicle, road_type: scene)
    tally = fuzz_planner(1, seed=0, loop_steps=5, roads=("straight",))
    assert tally.defects == 0 and not tally.exceptions
    assert tally.left_road == 1 and 1 <= tally.steps < 6  # the loop stopped before its sixth step
    assert fuzz._on_the_road(ego, road) and not fuzz._on_the_road(
        EgoState(x=0.0, y=1.75 + 3 * 3.5 + 0.1, heading=0.0, speed=10.0), road)
