"""``python -m react_mpc.bench commonroad``: the planner on CommonRoad files others published.

Each file of the suite (default: ``scenarios/commonroad/published/``, provenance and
licences in its README) is driven by :func:`react_mpc.adapters.commonroad.run_scenario`
(its first planning problem) or refused with the adapter's one line, and scored: goal
reached, collision (exact occupancies, commonroad-io's shapes; whether a recorded obstacle
ran into the ego from behind), smallest gap, time off the road, mean speed beside the
traffic around, comfort (peak jerk, peak lateral acceleration) and the planner's step time.
Each result is stored as it ends in the benchmark's SQLite database (table
``commonroad_runs``, keyed by the file's id and content and the package version), so a
rerun resumes; after changing the code, give another ``--db`` (the version does not change
between releases). Needs the ``commonroad`` extra.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Callable

import numpy as np

from .. import __version__

#: Dynamic obstacles within this distance of the ego [m] are "the traffic around" it.
TRAFFIC_RADIUS = 50.0

SCHEMA = """
CREATE TABLE IF NOT EXISTS commonroad_runs (
    scenario TEXT NOT NULL, digest TEXT NOT NULL, version TEXT NOT NULL, data TEXT NOT NULL,
    PRIMARY KEY (scenario, digest, version)
)
"""


def suite(paths=None) -> dict[str, Path]:
    """Benchmark id → file: the shipped published suite, or the files (``.xml``, ``.xml.gz``)
    and folders of them in ``paths``."""
    from ..adapters.commonroad import published_scenarios

    if not paths:
        return published_scenarios()
    out: dict[str, Path] = {}
    for path in map(Path, paths):
        files = sorted([*path.glob("*.xml"), *path.glob("*.xml.gz")]) if path.is_dir() else [path]
        for file in files:
            if not file.is_file():
                raise ValueError(f"{file}: no such CommonRoad file")
            out[file.name.removesuffix(".gz").removesuffix(".xml")] = file
    return out


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def _traffic_speed(scenario, run) -> float | None:
    """Mean speed of the other dynamic obstacles within :data:`TRAFFIC_RADIUS` of the ego over the run."""
    from ..adapters.commonroad import ObstacleTracks

    tracks = ObstacleTracks(scenario).without(run.left_out)
    speeds = []
    for k, state in zip(run.time_steps, run.states):
        for track in tracks.present(int(k)):
            row = track.row(int(k))
            if not track.static and math.hypot(row[0] - state[0], row[1] - state[1]) < TRAFFIC_RADIUS:
                speeds.append(row[3])
    return float(np.mean(speeds)) if speeds else None


def score(run, scenario) -> dict:
    """The suite's figures of one :class:`~react_mpc.adapters.commonroad.CommonRoadRun`."""
    states, dt = run.states, run.dt
    on_road = [run.road.lane_index(x, y) is not None for x, y in states[:, :2]]
    heading_rate = np.diff(np.unwrap(states[:, 2])) / dt
    lateral = np.abs(states[1:, 3] * heading_rate) if len(states) > 1 else np.zeros(0)
    accelerations = run.controls[:, 0]
    jerk = np.abs(np.diff(accelerations)) / dt if len(accelerations) > 1 else np.zeros(0)
    step_ms = np.array([1e3 * plan.step_time for plan in run.plans])
    return {
        "outcome": "driven", "planning_problem": run.planning_problem_id, "steps": run.steps, "dt": dt,
        "goal_reached": run.goal_reached, "has_goal": run.has_goal,
        "goal_time": None if run.goal_time_step is None else (run.goal_time_step - int(run.time_steps[0])) * dt,
        "collision": run.collision, "rear_ended": run.rear_ended,
        "min_gap": run.min_gap if math.isfinite(run.min_gap) else None,
        "off_road_time": float(np.sum(~np.array(on_road)) * dt),
        "mean_speed": run.mean_speed, "traffic_speed": _traffic_speed(scenario, run),
        "peak_jerk": float(np.max(jerk)) if len(jerk) else 0.0,
        "peak_lateral": float(np.max(lateral)) if len(lateral) else 0.0,
        "step_median_ms": float(np.median(step_ms)) if len(step_ms) else None,
        "step_max_ms": float(np.max(step_ms)) if len(step_ms) else None,
        "statuses": {s: sum(p.status == s for p in run.plans) for s in sorted({p.status for p in run.plans})},
    }


def evaluate(path: Path, planner) -> dict:
    """Drive (or have refused) one file's first planning problem; its :func:`score`. A refusal
    is the adapter's one line for what it cannot represent (reading the file, building the
    route, the road and the ego); anything raised while driving or scoring is a defect, kept
    as an ``error`` row so that the suite goes on."""
    from ..adapters.commonroad import CommonRoadDriver, load, run_scenario

    try:
        scenario, problems = load(path)
        found = problems.planning_problem_dict
        if not found:
            raise ValueError("the file has no planning problem")
        problem = found[min(found)]
        CommonRoadDriver(planner, scenario, problem)  # what the adapter refuses, it refuses here
    except ValueError as error:
        return {"outcome": "refused", "reason": str(error).splitlines()[0]}
    try:
        return score(run_scenario((scenario, problems), planner, planning_problem_id=problem.planning_problem_id),
                     scenario)
    except Exception as error:  # a defect: kept as a result, the suite goes on
        return {"outcome": "error", "reason": f"{type(error).__name__}: {error}".splitlines()[0]}


def run_suite(files: dict[str, Path], database: Path,
              progress: Callable[[int, int], None] | None = None) -> tuple[dict[str, dict], int]:
    """Every file's row (id → row), those of this version and content already in
    ``database`` read back, the others run and stored as each ends; and how many were run."""
    from ..planner import Planner

    from .sweep import open_table

    connection = open_table(database, SCHEMA)
    try:
        keys = {name: _digest(path) for name, path in files.items()}
        stored = {(r[0], r[1]): json.loads(r[2]) for r in connection.execute(
            "SELECT scenario, digest, data FROM commonroad_runs WHERE version = ?", (__version__,))}
        rows, ran, planner = {}, 0, None
        for i, (name, path) in enumerate(files.items()):
            row = stored.get((name, keys[name]))
            if row is None:
                planner = Planner() if planner is None else planner  # built once, for the first file run
                row = evaluate(path, planner)
                with connection:  # one transaction per finished file
                    connection.execute("INSERT OR REPLACE INTO commonroad_runs VALUES (?, ?, ?, ?)",
                                       (name, keys[name], __version__, json.dumps(row)))
                ran += 1
            rows[name] = row
            if progress is not None:
                progress(i + 1, len(files))
        return rows, ran
    finally:
        connection.close()


def summary(rows: dict[str, dict]) -> dict:
    """Counts over the suite: driven, refused, goals, collisions (rear-ends among them)."""
    driven = [r for r in rows.values() if r["outcome"] == "driven"]
    return {"files": len(rows), "driven": len(driven),
            "refused": sum(r["outcome"] == "refused" for r in rows.values()),
            "errors": sum(r["outcome"] == "error" for r in rows.values()),
            "goal_reached": sum(bool(r["goal_reached"]) for r in driven),
            "collisions": sum(r["collision"] is not None for r in driven),
            "rear_ended": sum(bool(r["rear_ended"]) for r in driven),
            "off_road_time": sum(r["off_road_time"] for r in driven)}


def table(rows: dict[str, dict]) -> list[str]:
    """The printed table, one line per file."""
    def cell(value, spec, unit=""):
        return "—" if value is None else f"{value:{spec}}{unit}"

    lines = [f"{'scenario':<38}{'goal':>6}{'collision':>12}{'gap':>7}{'off-road':>9}{'speed (traffic)':>17}"
             f"{'jerk':>7}{'lat':>6}{'step ms':>13}"]
    for name, r in rows.items():
        if r["outcome"] != "driven":
            lines.append(f"{name:<38} {r['outcome']}: {r['reason']}")
            continue
        goal = "yes" if r["goal_reached"] else ("—" if not r["has_goal"] else "no")
        hit = "none" if r["collision"] is None else f"{r['collision']}{' (rear)' if r['rear_ended'] else ''}"
        speed = f"{r['mean_speed']:.1f} ({cell(r['traffic_speed'], '.1f')})"
        steps = f"{cell(r['step_median_ms'], '.0f')}/{cell(r['step_max_ms'], '.0f')}"
        lines.append(f"{name:<38}{goal:>6}{hit:>12}{cell(r['min_gap'], '.2f'):>7}{r['off_road_time']:>8.1f}s"
                     f"{speed:>17}{r['peak_jerk']:>7.1f}{r['peak_lateral']:>6.1f}{steps:>13}")
    return lines


__all__ = ["SCHEMA", "TRAFFIC_RADIUS", "evaluate", "run_suite", "score", "suite", "summary", "table"]
