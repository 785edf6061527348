import sqlite3

import numpy as np
import pytest

from react_mpc.bench.families import load_family, variation
from react_mpc.bench.report import report, summarise, wilson
from react_mpc.bench.sweep import make_controller, plan_cases, sweep

METRICS = ("collision", "impact_speed", "min_gap", "min_ttc", "first_warning_time", "lead_time", "false_alarm", "miss",
           "peak_deceleration", "peak_jerk", "avoidable", "preventable")


def rows(db):
    with sqlite3.connect(db) as connection:
        connection.row_factory = sqlite3.Row
        return [dict(r) for r in connection.execute("SELECT * FROM runs ORDER BY controller, scenario, variation")]


def test_same_seed_same_variations_and_different_seed_different_ones():
    family = load_family("car_following_braking")
    a = [variation(family, i, seed=3) for i in range(4)]
    b = [variation(family, i, seed=3) for i in range(4)]
    c = [variation(family, i, seed=4) for i in range(4)]
    assert a == b and a != c
    speeds = [s.ego.speed * 3.6 for s in a]
    assert all(15.0 <= v <= 25.0 for v in speeds) and len(set(speeds)) == 4
    assert all(s.annotations.t_f == s.participants[0].behaviour.params["at"] for s in a)  # [family.follow]


def test_same_command_same_metrics(tmp_path):
    cases = plan_cases(["aeb", "cruise"], ["car_following_braking", "cut_in"], 2, seed=1)
    for name in ("a", "b"):
        sweep(cases, tmp_path / f"{name}.sqlite", jobs=2, progress=False)
    first, second = rows(tmp_path / "a.sqlite"), rows(tmp_path / "b.sqlite")
    assert len(first) == len(cases) and all(r["status"] == "ok" for r in first)
    for x, y in zip(first, second):
        assert [x[k] for k in METRICS] == [y[k] for k in METRICS]


def test_failures_are_recorded_and_a_rerun_completes_only_what_is_missing(tmp_path):
    db = tmp_path / "runs.sqlite"
    fake = "tests.bench.fake_controllers"
    cases = plan_cases([f"{fake}:Raising", f"{fake}:Hanging", "cruise"], ["free_driving"], 2, seed=0)
    interrupted = [c for c in cases if c.controller == "cruise"][:1]  # a sweep stopped after one run
    assert sweep(interrupted, db, jobs=1, progress=False)["ok"] == 1
    counts = sweep(cases, db, jobs=2, time_limit=5.0, progress=False)
    assert counts == {"skipped": 1, "ok": 1, "error": 2, "timeout": 2, "crashed": 0}
    status = {(r["controller"].split(":")[-1], r["variation"]): r["status"] for r in rows(db)}
    assert status == {("Raising", 0): "error", ("Raising", 1): "error", ("Hanging", 0): "timeout",
                      ("Hanging", 1): "timeout", ("cruise", 0): "ok", ("cruise", 1): "ok"}
    assert "injected failure" in next(r["detail"] for r in rows(db) if r["status"] == "error")
    again = sweep(cases, db, jobs=2, time_limit=5.0, progress=False)
    assert again["skipped"] == len(cases) and again["ok"] == 0


def test_a_user_controller_runs_through_the_whole_pipeline(tmp_path):
    db = tmp_path / "user.sqlite"
    cases = plan_cases(["tests.bench.fake_controllers:Coasting"], ["car_following_braking"], 2, seed=0)
    assert sweep(cases, db, jobs=1, progress=False)["ok"] == 2
    (summary,) = report(db)
    assert summary["controller"] == "tests.bench.fake_controllers:Coasting"
    assert summary["collision_rate"] == 1.0  # coasting into a braking lead


def test_unknown_controllers_are_named():
    with pytest.raises(ValueError, match="unknown controller 'warp'"):
        make_controller("warp")
    with pytest.raises(ValueError, match="controller 'nosuch.module:X'"):
        make_controller("nosuch.module:X")


def test_the_report_equals_what_the_rows_say(tmp_path):
    db = tmp_path / "r.sqlite"
    sweep(plan_cases(["cruise", "aeb"], ["car_following_braking", "free_driving"], 3, seed=2), db, jobs=2,
          progress=False)
    data = rows(db)
    for s in summarise(data):
        group = [r for r in data if r["controller"] == s["controller"] and r["scenario"] == s["scenario"]]
        collisions = sum(r["collision"] for r in group)
        assert s["runs"] == len(group) == 3
        assert s["collision_rate"] == pytest.approx(collisions / 3)
        assert s["collision_ci"] == pytest.approx(wilson(collisions, 3))
        assert s["false_alarm_rate"] == pytest.approx(np.mean([r["false_alarm"] for r in group]))
        assert s["response_false_alarm_rate"] == pytest.approx(np.mean([r["response_false_alarm"] for r in group]))
        if s["hazardous"]:
            assert s["response_miss_rate"] == pytest.approx(np.mean([r["response_miss"] for r in group]))
        gaps = [r["min_gap"] for r in group if r["min_gap"] is not None]
        assert s["min_gap"] == (pytest.approx(min(gaps)) if gaps else None)
        # driving quality is stored per run and summarised per family
        assert s["level_changes_mean"] == pytest.approx(np.mean([r["level_changes"] for r in group]))
        assert s["progress_mean"] == pytest.approx(np.mean([r["progress"] for r in group]))
        assert s["creep_rate"] == pytest.approx(np.mean([r["creep"] > 0.1 for r in group]))


def test_a_database_of_an_older_layout_is_refused_by_name(tmp_path):
    db = tmp_path / "old.sqlite"
    with sqlite3.connect(db) as old:
        old.execute("CREATE TABLE runs (controller TEXT, scenario TEXT, variation INTEGER, seed INTEGER, "
                    "version TEXT, status TEXT, collision INTEGER)")
    with pytest.raises(ValueError, match="older layout.*response_miss"):
        sweep(plan_cases(["cruise"], ["free_driving"], 1, seed=0), db, jobs=1, progress=False)


def test_wilson_interval_matches_a_known_value():
    low, high = wilson(0, 50)
    assert low == 0.0 and high == pytest.approx(0.0713, abs=1e-4)
    assert wilson(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)


def test_a_sweep_on_a_local_dask_cluster_gives_the_process_pool_results(tmp_path):
    distributed = pytest.importorskip("distributed")
    cases = plan_cases(["aeb", "tests.bench.fake_controllers:Raising"], ["car_following_braking"], 2, seed=5)
    sweep(cases, tmp_path / "local.sqlite", jobs=2, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        counts = sweep(cases, tmp_path / "dask.sqlite", scheduler=cluster.scheduler_address, progress=False)
    assert counts["ok"] == 2 and counts["error"] == 2
    local, remote = rows(tmp_path / "local.sqlite"), rows(tmp_path / "dask.sqlite")
    assert [(r["controller"], r["variation"], r["status"]) for r in local] == \
        [(r["controller"], r["variation"], r["status"]) for r in remote]
    for x, y in zip(local, remote):
        assert [x[k] for k in METRICS] == [y[k] for k in METRICS]


def test_the_careful_driver_of_r157_needs_more_room_than_the_physical_oracle():
    # preventable (UN R157's competent and careful driver: perception, 0.75 s reaction,
    # braking built up to 0.774 g) implies avoidable (full braking or acceleration at t_f);
    # in the R157 cut-in family some physically avoidable cut-ins are not preventable.
    from react_mpc.bench.sweep import avoidable, preventable

    family = load_family("r157_cut_in")
    pairs = [(avoidable(s), preventable(s)) for s in (variation(family, i, 0) for i in range(12))]
    assert all(a for a, p in pairs if p)
    assert any(a and not p for a, p in pairs) and any(p for _, p in pairs)
    assert preventable(variation(load_family("free_driving"), 0, 0)) is None  # not hazardous


def test_the_careful_driver_waits_for_the_cut_in_to_leave_the_wandering_zone():
    from react_mpc.bench.sweep import _CarefulDriver
    from react_mpc.sim import load_scenario, simulate

    scenario = load_scenario("r157_cut_in")
    driver = _CarefulDriver(scenario)
    log = simulate(scenario, driver, monitor=False).log
    start = scenario.participants[0].initial.y
    k = int(np.argmax(np.abs(log.participants[:, 0, 1] - start) > driver.wandering))
    braking = np.flatnonzero(log.control[:, 0] < -0.1)
    assert braking.size and log.time[braking[0]] >= log.time[k] + driver.reaction - 1e-9
    assert log.time[braking[0]] <= log.time[k] + driver.reaction + 2 * scenario.dt
    assert np.min(log.control[:, 0]) >= -0.774 * 9.81 - 1e-9


FAKE = "tests.bench.fake_controllers"


def test_failed_runs_are_kept_unless_retried_and_a_killed_worker_says_how_it_died(tmp_path, monkeypatch):
    db = tmp_path / "runs.sqlite"
    marker = tmp_path / "fault"
    marker.touch()
    monkeypatch.setenv("REACT_MPC_TEST_FLAKY", str(marker))
    cases = plan_cases([f"{FAKE}:Flaky", f"{FAKE}:Dying"], ["free_driving"], 1, seed=0)
    assert sweep(cases, db, jobs=1, progress=False) == {"skipped": 0, "ok": 0, "error": 1, "timeout": 0, "crashed": 1}
    assert next(r["detail"] for r in rows(db) if r["status"] == "crashed") == "worker killed by SIGKILL"
    marker.unlink()  # the transient fault is gone
    assert sweep(cases, db, jobs=1, progress=False)["skipped"] == 2  # a plain resume keeps failed rows
    again = sweep(cases, db, jobs=1, progress=False, retry_failed=True)
    assert again["ok"] == 1 and again["crashed"] == 1 and again["skipped"] == 0
    assert {r["controller"].split(":")[-1]: r["status"] for r in rows(db)} == {"Flaky": "ok", "Dying": "crashed"}


def test_a_second_sweep_on_the_same_database_is_refused(tmp_path):
    from react_mpc.bench.sweep import DatabaseBusy, _lock

    db = tmp_path / "runs.sqlite"
    held = _lock(db)
    try:
        with pytest.raises(DatabaseBusy, match=r"another sweep \(pid \d+\) is writing to .*runs\.sqlite"):
            sweep(plan_cases(["cruise"], ["free_driving"], 1, seed=0), db, jobs=1, progress=False)
    finally:
        held.close()
    assert sweep(plan_cases(["cruise"], ["free_driving"], 1, seed=0), db, jobs=1, progress=False)["ok"] == 1


def test_killing_the_sweep_leaves_no_worker_behind_and_the_resumed_database_is_complete(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    db = tmp_path / "killed.sqlite"
    script = (f"from react_mpc.bench.sweep import plan_cases, sweep\n"
              f"cases = plan_cases(['cruise', '{FAKE}:Slow'], ['free_driving'], 3, seed=0)\n"
              f"sweep(cases, {str(db)!r}, jobs=2, progress=False)\n")
    parent = subprocess.Popen([sys.executable, "-c", script], cwd=os.getcwd())
    workers: list[int] = []
    for _ in range(600):  # until both workers run (a slow run takes 10 s)
        out = subprocess.run(["pgrep", "-P", str(parent.pid)], capture_output=True, text=True).stdout
        workers = [int(p) for p in out.split()]
        if len(workers) >= 2 and db.exists():
            break
        time.sleep(0.05)
    assert len(workers) >= 2
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    for _ in range(200):  # the workers notice within a poll or two
        alive = [p for p in workers if os.path.exists(f"/proc/{p}") and
                 "Z" not in open(f"/proc/{p}/stat").read().split()[2]]
        if not alive:
            break
        time.sleep(0.05)
    assert not alive, f"orphaned workers {alive}"
    cases = plan_cases(["cruise", f"{FAKE}:Slow"], ["free_driving"], 3, seed=0)
    sweep(cases, db, jobs=2, progress=False)  # resume
    whole = tmp_path / "whole.sqlite"
    sweep(cases, whole, jobs=2, progress=False)
    keys = ("controller", "scenario", "variation", "seed", "status", *METRICS)
    assert [[r[k] for k in keys] for r in rows(db)] == [[r[k] for k in keys] for r in rows(whole)]


def test_react_rows_are_identical_with_and_without_both_cores_busy(tmp_path):
    import multiprocessing

    cases = plan_cases(["react"], ["cut_in", "r157_cut_in"], 2, seed=5)
    sweep(cases, tmp_path / "quiet.sqlite", jobs=1, progress=False)
    busy = [multiprocessing.Process(target=_spin, daemon=True) for _ in range(2)]
    for process in busy:
        process.start()
    try:
        sweep(cases, tmp_path / "loaded.sqlite", jobs=2, progress=False)
    finally:
        for process in busy:
            process.kill()
    keys = ("status", *METRICS, "level_changes", "rms_jerk", "fallback_steps", "progress")
    quiet, loaded = rows(tmp_path / "quiet.sqlite"), rows(tmp_path / "loaded.sqlite")
    assert len(quiet) == len(cases) and all(r["status"] == "ok" for r in quiet)
    assert [[r[k] for k in keys] for r in quiet] == [[r[k] for k in keys] for r in loaded]


def _spin():
    while True:
        pass


def _user_scenario(folder, name, speed_low=30.0):
    """A copy of the shipped free_driving family under another name (and speed range)."""
    from react_mpc.resources import data_dir

    text = (data_dir("scenarios") / "free_driving.toml").read_text(encoding="utf-8")
    text = text.replace('name = "free_driving"', f'name = "{name}"', 1)
    text = text.replace('"ego.speed_kmh" = [30.0, 60.0]', f'"ego.speed_kmh" = [{speed_low}, 60.0]', 1)
    path = folder / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_user_scenario_files_and_folders_are_families_keyed_by_content(tmp_path):
    folder = tmp_path / "mine"
    folder.mkdir()
    path = _user_scenario(folder, "my_road")
    _user_scenario(folder, "my_other_road")
    db = tmp_path / "bench.sqlite"
    cases = plan_cases(["cruise"], [str(folder), "free_driving"], 1, seed=0)
    assert sorted({c.family for c in cases}) == ["free_driving", "my_other_road", "my_road"]
    assert sweep(cases, db, jobs=1, progress=False)["ok"] == 3
    # The same content again is the same runs; the shipped name and the shipped file are one family.
    from react_mpc.resources import data_dir

    again = plan_cases(["cruise"], [str(path), "free_driving", str(data_dir("scenarios") / "free_driving.toml")], 1,
                       seed=0)
    assert len(again) == 2  # the shipped file given twice (name and path) is planned once
    assert sweep(again, db, jobs=1, progress=False)["skipped"] == 2
    # An edited file is another scenario: it runs again, and the report tells the versions apart.
    _user_scenario(folder, "my_road", speed_low=40.0)
    edited = plan_cases(["cruise"], [str(path)], 1, seed=0)
    assert edited[0].digest != again[0].digest
    assert sweep(edited, db, jobs=1, progress=False)["ok"] == 1
    stored = rows(db)
    assert {r["scenario_file"] for r in stored if r["scenario"] == "my_road"} == {str(path.resolve())}
    names = {s["scenario"] for s in report(db)}
    assert {f"my_road@{edited[0].digest[:8]}", f"my_road@{again[0].digest[:8]}", "my_other_road"} <= names


def test_two_different_files_with_one_name_are_refused(tmp_path):
    from react_mpc.sim.scenario import ScenarioError

    (tmp_path / "a").mkdir(), (tmp_path / "b").mkdir()
    first = _user_scenario(tmp_path / "a", "same")
    second = _user_scenario(tmp_path / "b", "same", speed_low=45.0)
    with pytest.raises(ValueError, match="same"):
        plan_cases(["cruise"], [str(first), str(second)], 1, seed=0)
    with pytest.raises(ScenarioError, match="neither a shipped scenario"):
        plan_cases(["cruise"], [str(tmp_path / "nothing.toml")], 1, seed=0)
    (tmp_path / "empty").mkdir()
    with pytest.raises(ScenarioError, match="no .toml"):
        plan_cases(["cruise"], [str(tmp_path / "empty")], 1, seed=0)


def test_the_sweep_command_takes_a_user_folder(tmp_path, capsys):
    from react_mpc.bench.__main__ import main

    folder = tmp_path / "mine"
    folder.mkdir()
    _user_scenario(folder, "my_road")
    code = main(["sweep", "--controllers", "cruise", "--scenarios", str(folder), "--variations", "2", "--jobs", "1",
                 "--db", str(tmp_path / "bench.sqlite"), "--out", str(tmp_path), "--quiet"])
    out = capsys.readouterr().out
    assert code == 0 and "2 runs: skipped 0, ok 2" in out and "my_road" in out


def test_failed_runs_are_logged_as_warnings(tmp_path, caplog):
    cases = plan_cases(["tests.bench.fake_controllers:Raising"], ["free_driving"], 1, seed=0)
    with caplog.at_level("WARNING", logger="react_mpc"):
        assert sweep(cases, tmp_path / "bench.sqlite", jobs=1, progress=False)["error"] == 1
    records = [r for r in caplog.records if r.name == "react_mpc.bench.sweep"]
    assert len(records) == 1 and "free_driving" in records[0].getMessage() and "error" in records[0].getMessage()


def test_a_file_edited_after_planning_is_an_error_row_not_a_mislabelled_one(tmp_path):
    folder = tmp_path / "mine"
    folder.mkdir()
    path = _user_scenario(folder, "my_road")
    cases = plan_cases(["cruise"], [str(path)], 1, seed=0)
    _user_scenario(folder, "my_road", speed_low=45.0)  # edited before the run
    assert sweep(cases, tmp_path / "bench.sqlite", jobs=1, progress=False)["error"] == 1
    assert "changed since the sweep was planned" in rows(tmp_path / "bench.sqlite")[0]["detail"]
