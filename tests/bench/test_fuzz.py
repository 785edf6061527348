"""The fuzz and fault campaign (``python -m react_mpc.bench fuzz``): a small seeded slice
runs here and must find nothing; the 10⁵-step figures of docs/robustness.md come from the command."""

import types

import numpy as np
import pytest

from react_mpc.bench.__main__ import main
from react_mpc.bench.fuzz import FAULTS, fuzz_faults, fuzz_planner, fuzz_scenarios, mutate, violations
from react_mpc.planner import Planner


def test_a_seeded_slice_of_random_scenes_finds_no_defect():
    tally = fuzz_planner(24, seed=0, loop_steps=4)
    assert tally.steps == 24 * 5
    assert tally.defects == 0, tally.as_dict()
    assert tally.statuses["ok"] > 0 and sum(tally.statuses.values()) > tally.statuses["ok"]  # both kinds seen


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
