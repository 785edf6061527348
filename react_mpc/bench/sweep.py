"""Controllers × scenario families × seeded variations, in parallel, into SQLite.

Each run is one (controller, family, variation, seed) and becomes one row of the
results database, written in its own transaction the moment it finishes; rerunning the
same command skips the rows already there, so an interrupted sweep resumes. Runs go to
persistent worker processes (controllers, and the planner's compiled problems, are built
once per worker); a run that raises is recorded as ``error``, one that exceeds the
per-run time limit or kills its worker as ``timeout`` / ``crashed``, and the sweep goes on.
"""

from __future__ import annotations

import importlib
import json
import logging
import math
import multiprocessing as mp
import os
import signal
import sqlite3
import sys
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing.connection import wait
from pathlib import Path

import numpy as np

from .. import __version__
from ..resources import parameter_set
from ..risk.baselines import ttc
from ..sim import ACCController, CruiseController, HumanDriver, MirrorDriver, ReactController, metrics, simulate
from ..sim.controllers import Action, lane_keeping_steer
from .families import content_digest, load_family, scenario_sources, variation

_G = 9.81  # [m/s²]
_log = logging.getLogger(__name__)

COLUMNS = ("collision", "impact_speed", "min_gap", "min_ttc", "first_warning_time", "lead_time", "false_alarm",
           "miss", "first_response_time", "response_lead_time", "response_false_alarm", "response_miss",
           "peak_deceleration", "peak_jerk", "latency_median_ms", "latency_p99_ms", "fallback_steps",
           # driving quality (react_mpc.sim.metrics.driving_quality)
           "level_changes", "quick_reversals", "rms_jerk", "time_hard_braking", "needless_stop_time", "creep",
           "rear_braking_time", "progress", "preventable")


class AEBController(CruiseController):
    """Plain cruise control plus autonomous emergency braking: full braking while the
    time to collision with the lead in the lane is below a threshold (the classic AEB)."""

    name = "aeb"

    def __init__(self, vehicle: str = "sedan", threshold: float = 1.6):
        super().__init__(vehicle)
        self.threshold = threshold

    def act(self, t, ego, participants, road, desired_speed, braking) -> Action:
        action = super().act(t, ego, participants, road, desired_speed, braking)
        if participants and ttc(ego, participants, road).value < self.threshold:
            return Action(np.array([-self.vehicle.max_brake, action.control[1]]), note="aeb: braking",
                          responding=True)
        return action


class _Oracle(CruiseController):
    """Full braking (or full acceleration) in lane from t_f on: decides avoidability."""

    name = "oracle"

    def __init__(self, start: float, accelerate: bool):
        super().__init__()
        self.start, self.accelerate = start, accelerate

    def act(self, t, ego, participants, road, desired_speed, braking) -> Action:
        if t < self.start:
            return super().act(t, ego, participants, road, desired_speed, braking)
        accel = self.vehicle.max_accel if self.accelerate else -self.vehicle.max_brake
        return Action(np.array([accel, lane_keeping_steer(ego, road, self.vehicle)]))


def avoidable(scenario) -> bool | None:
    """A hazardous variation is avoidable when full braking, or full acceleration, in lane
    from t_f on (no reaction time) avoids every collision; None when not hazardous."""
    if not scenario.annotations.hazardous:
        return None
    return any(simulate(scenario, _Oracle(scenario.annotations.t_f, accelerate), monitor=False).log.collision < 0
               for accelerate in (False, True))


class _CarefulDriver(CruiseController):
    """UN R157's competent and careful driver (``models/drivers.toml`` [careful]): cruise
    control until the risk is perceived — at t_f, or for a scenario with a lane change,
    once a participant has moved more than ``wandering`` sideways from where it started —
    then, ``reaction_time`` later, braking that builds up to ``max_brake_g`` over
    ``build_up`` (no steering: the regulation's driver brakes in lane)."""

    name = "careful"

    def __init__(self, scenario):
        super().__init__(scenario.ego.vehicle)
        params = parameter_set("drivers.toml", "careful")
        self.wandering, self.reaction = params["wandering"], params["reaction_time"]
        self.max_brake = min(params["max_brake_g"] * _G, self.vehicle.max_brake)
        self.build_up = params["build_up"]
        self.t_f = scenario.annotations.t_f
        self.lateral = any(spec.behaviour.type == "lane_change" for spec in scenario.participants)
        self.start: list[tuple[float, float]] | None = None
        self.braking_from: float | None = None

    def act(self, t, ego, participants, road, desired_speed, braking) -> Action:
        if self.start is None:
            self.start = [(p.x, p.y) for p in participants]
        if self.braking_from is None and t >= self.t_f:
            moved = [abs(float(road.to_frame(p.x, p.y)[1] - road.to_frame(*start)[1]))
                     for p, start in zip(participants, self.start)]
            if not self.lateral or max(moved, default=0.0) > self.wandering:
                self.braking_from = t + self.reaction
        if self.braking_from is None or t < self.braking_from:
            return super().act(t, ego, participants, road, desired_speed, braking)
        accel = -self.max_brake * min((t - self.braking_from) / self.build_up, 1.0)
        return Action(np.array([accel, lane_keeping_steer(ego, road, self.vehicle)]), note="careful")


def preventable(scenario) -> bool | None:
    """A hazardous variation is preventable when UN R157's competent and careful driver
    avoids every collision: the regulation's own yardstick, stricter than
    :func:`avoidable` (no perception, no reaction time); None when not hazardous."""
    if not scenario.annotations.hazardous:
        return None
    return bool(simulate(scenario, _CarefulDriver(scenario), monitor=False).log.collision < 0)


CONTROLLERS = {
    "react": lambda: ReactController(),
    "react-ipopt": lambda: ReactController(backend="ipopt"),
    "react-osqp": lambda: ReactController(parameters=_default_with(qp_solver="osqp")),
    "react-lane": lambda: ReactController(parameters=_default_with(prediction="lane_following")),
    "no-risk": lambda: ReactController(parameters="no_risk"),
    "drf": lambda: ReactController(parameters="drf"),
    "cruise": CruiseController,
    "acc": ACCController,
    "aeb": AEBController,
    "human": HumanDriver,
    "human-mirror": MirrorDriver,  # the human who also checks the mirror: the fair rear-threat baseline
}


def _default_with(**changes):
    """The planner's default parameter set with ``changes``."""
    from ..planner import controller_parameters

    return controller_parameters().replace(**changes)


def make_controller(name: str):
    """A registered controller, or ``module:attribute`` naming a class or factory."""
    if name in CONTROLLERS:
        return CONTROLLERS[name]()
    if ":" in name:
        module, attribute = name.split(":", 1)
        try:
            factory = getattr(importlib.import_module(module), attribute)
        except (ImportError, AttributeError) as error:
            raise ValueError(f"controller {name!r}: {error}") from None
        if not callable(factory):
            raise ValueError(f"controller {name!r}: {attribute} is not a class or factory")
        try:
            controller = factory()
        except Exception as error:  # the user's factory: say which one failed, and how
            raise ValueError(f"controller {name!r}: {type(error).__name__}: {error}") from None
        for method in ("reset", "act"):
            if not callable(getattr(controller, method, None)):
                raise ValueError(f"controller {name!r} has no {method}() method")
        return controller
    raise ValueError(f"unknown controller {name!r}; registered: {', '.join(CONTROLLERS)}, or module:attribute")


@dataclass(frozen=True)
class Case:
    """One run: ``controller`` on variation ``variation`` of family ``family`` under
    ``seed``. ``source`` is the scenario file (a shipped name when empty) and ``digest``
    its content hash, so that an edited file is a new scenario for the database."""
    controller: str
    family: str
    variation: int
    seed: int
    source: str = ""
    digest: str = ""

    @property
    def key(self) -> tuple:
        """The run's key in the results database (with the package version)."""
        return (self.controller, self.family, self.digest, self.variation, self.seed)


def run_case(case: Case, cache: dict) -> dict:
    """One run's database row (without the key columns)."""
    source = case.source or case.family
    if ("family", source) not in cache:
        family = load_family(source)
        if case.digest and content_digest(family.path) != case.digest:  # its row would carry the wrong key
            raise ValueError(f"{family.path}: the scenario file changed since the sweep was planned")
        cache["family", source] = family
    scenario = variation(cache["family", source], case.variation, case.seed)
    key = ("controller", case.controller)
    if key not in cache:
        cache[key] = make_controller(case.controller)
    log = simulate(scenario, cache[key]).log
    m = metrics(scenario, log)
    row = {c: m.get(c) for c in COLUMNS if c in m}
    row["latency_median_ms"], row["latency_p99_ms"] = m["latency_ms"]["median"], m["latency_ms"]["p99"]
    row["hazardous"] = scenario.annotations.hazardous
    key = ("avoidable", case.family, case.variation, case.seed)  # the same for every controller
    if key not in cache:
        cache[key] = avoidable(scenario)
    row["avoidable"] = cache[key]
    key = ("preventable", case.family, case.variation, case.seed)
    if key not in cache:
        cache[key] = preventable(scenario)
    row["preventable"] = cache[key]
    row["metrics"] = json.dumps(m)
    return row


def _exit_with(parent: int) -> None:
    """Watch the parent process; leave at once when it is gone (it was killed: nobody will
    send work or read results, and an orphan would block in ``recv`` for ever)."""
    while True:
        time.sleep(_ORPHAN_POLL)
        if os.getppid() != parent:
            os._exit(3)


#: How often a worker checks that its parent is alive [s].
_ORPHAN_POLL = 0.5


def _worker(connection, parent: int | None = None) -> None:
    if parent is not None:
        threading.Thread(target=_exit_with, args=(parent,), daemon=True).start()
    cache: dict = {}
    while True:
        case = connection.recv()
        if case is None:
            return
        try:
            connection.send(("ok", run_case(case, cache), ""))
        except Exception:  # a failing run is a result, not the end of the sweep
            connection.send(("error", None, traceback.format_exc(limit=3)))


# --- the results database -------------------------------------------------------------
SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    controller TEXT NOT NULL, scenario TEXT NOT NULL, scenario_hash TEXT NOT NULL, variation INTEGER NOT NULL,
    seed INTEGER NOT NULL, scenario_file TEXT,
    version TEXT NOT NULL, status TEXT NOT NULL, detail TEXT, hazardous INTEGER, avoidable INTEGER,
    collision INTEGER, impact_speed REAL, min_gap REAL, min_ttc REAL, first_warning_time REAL, lead_time REAL,
    false_alarm INTEGER, miss INTEGER, first_response_time REAL, response_lead_time REAL,
    response_false_alarm INTEGER, response_miss INTEGER, peak_deceleration REAL, peak_jerk REAL, latency_median_ms REAL,
    latency_p99_ms REAL, fallback_steps INTEGER, level_changes INTEGER, quick_reversals INTEGER, rms_jerk REAL,
    time_hard_braking REAL, needless_stop_time REAL, creep REAL, rear_braking_time REAL, progress REAL,
    preventable INTEGER, wall_time REAL, metrics TEXT,
    PRIMARY KEY (controller, scenario, scenario_hash, variation, seed, version)
)
"""


def open_table(path: Path, schema: str) -> sqlite3.Connection:
    """The results database at ``path`` with the table ``schema`` creates: the file created if
    missing, in WAL mode (a reader may look while a study writes). Each study keeps its own
    table in the one database (the sweep's ``runs``, the warning study's, the CommonRoad suite's)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    connection = sqlite3.connect(path)
    connection.execute("PRAGMA journal_mode=WAL")
    connection.execute(schema)
    return connection


def connect(path: Path) -> sqlite3.Connection:
    """The results database at ``path`` to write to: created if missing, in WAL mode."""
    connection = open_table(path, SCHEMA)
    _check_layout(connection, path)
    return connection


def connect_readonly(path: Path) -> sqlite3.Connection:
    """The results database at ``path`` to read (the report): opened read-only, so a file
    that is not one — someone else's SQLite file, a mistyped ``--db`` — is refused as it
    was, never given a ``runs`` table or switched to WAL. ``ValueError`` for a missing file
    or one without this package's ``runs`` table."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"no such results database {path}")
    # The layout is checked on an immutable view first: even read-only, SQLite leaves -wal and
    # -shm files beside a WAL-mode file it opens, and beside someone else's file nobody removes them.
    probe = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro&immutable=1", uri=True)
    try:
        _check_layout(probe, path)
    finally:
        probe.close()
    # A results database: read it as a live one (a sweep may be writing it).
    return sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True)


def _check_layout(connection: sqlite3.Connection, path: Path) -> None:
    present = {row[1] for row in connection.execute("PRAGMA table_info(runs)")}
    if not present:
        connection.close()
        raise ValueError(f"{path} is not a react-mpc results database (it has no table 'runs')")
    missing = [c for c in ("scenario_hash", *COLUMNS) if c not in present]
    if missing:
        connection.close()
        raise ValueError(f"results database {path} has an older layout (no column {', '.join(missing)}); "
                         "move it away or give another --db")


def _store(connection, case: Case, status: str, row: dict | None, detail: str, wall: float) -> None:
    if status != "ok":
        lines = (detail or "").strip().splitlines()
        _log.warning("run %s / %s / variation %d / seed %d: %s (%s)", case.controller, case.family, case.variation,
                     case.seed, status, lines[-1] if lines else "no detail")
    values = {"controller": case.controller, "scenario": case.family, "scenario_hash": case.digest,
              "scenario_file": case.source, "variation": case.variation, "seed": case.seed, "version": __version__,
              "status": status, "detail": detail, "wall_time": wall}
    if row:
        values.update(row)
    names = ", ".join(values)
    with connection:  # one transaction per finished run
        connection.execute(f"INSERT OR REPLACE INTO runs ({names}) VALUES ({', '.join('?' * len(values))})",
                           list(values.values()))


#: Statuses of a run that did not finish; ``--retry-failed`` runs them again.
FAILED = ("error", "timeout", "crashed")


def done_cases(connection, retry_failed: bool = False) -> set[tuple]:
    """Keys of the runs of this version already in the database (without the failed ones
    when ``retry_failed``)."""
    query = "SELECT controller, scenario, scenario_hash, variation, seed FROM runs WHERE version = ?"
    if retry_failed:
        query += f" AND status NOT IN ({', '.join('?' * len(FAILED))})"
    rows = connection.execute(query, (__version__, *(FAILED if retry_failed else ())))
    return {tuple(r) for r in rows}


class DatabaseBusy(RuntimeError):
    """Another sweep is writing to the same results database."""


def _lock(database: Path):
    """An exclusive lock beside the database for this sweep (released by the OS when the
    process ends, however it ends): two sweeps on one database would run every case
    twice. Returns the open lock file, or None where ``fcntl`` is unavailable."""
    try:
        import fcntl
    except ImportError:  # Windows: no lock; run one sweep per database
        return None
    handle = open(database.with_name(database.name + ".lock"), "a+")
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.seek(0)
        holder = handle.read().strip() or "?"
        handle.close()
        raise DatabaseBusy(f"another sweep (pid {holder}) is writing to {database}; wait for it or give another --db")
    handle.seek(0)
    handle.truncate()
    handle.write(str(os.getpid()))
    handle.flush()
    return handle


def _exit_detail(process) -> str:
    """What became of a worker that died: its exit code or the signal that killed it."""
    process.join(5)
    code = process.exitcode
    if code is None:
        return "worker stopped answering (still running)"
    if code < 0:
        try:
            return f"worker killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"worker killed by signal {-code}"
    return f"worker exited with code {code}"


#: A run's seed is stored in SQLite's INTEGER column: a signed 64-bit integer.
MAX_SEED = 2**63 - 1


def plan_cases(controllers, scenarios, variations: int | None, seed: int) -> list[Case]:
    """Every (controller, variation) of each scenario family; ``scenarios`` are shipped
    names, scenario files or folders of them (see :func:`scenario_sources`). Raises
    :class:`~react_mpc.sim.scenario.ScenarioError` for a bad file, ``ValueError`` for two
    different files that declare the same scenario name or a ``seed`` outside [0, MAX_SEED]
    (refused before any run: the database could not store it)."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        raise ValueError(f"seed must be an integer in [0, {MAX_SEED}] (2**63 - 1), got {seed!r}")
    cases, seen = [], {}
    for source in scenario_sources(scenarios):
        family = load_family(source)
        digest = content_digest(family.path)
        if family.name in seen:
            if seen[family.name][1] != digest:
                raise ValueError(f"two different scenario files are named {family.name!r}: {seen[family.name][0]} "
                                 f"and {source}; give one another name")
            continue  # the same file twice (a name and its path, a folder and a file in it): once
        seen[family.name] = (source, digest)
        count = family.variations if variations is None else variations
        shipped = "" if source == family.name and "/" not in source else str(Path(source).resolve())
        cases += [Case(c, family.name, i, seed, shipped, digest) for c in controllers for i in range(count)]
    return cases


def _dask_run(case: Case) -> tuple:
    """A run on a Dask worker; controllers are cached on the worker like in a local worker."""
    import threading

    from distributed import get_worker

    # A Dask worker may run several tasks at once in threads: one cache (planners with
    # their warm starts and evaluation buffers) per thread.
    worker = get_worker()
    caches = getattr(worker, "_react_mpc_caches", None)
    if caches is None:
        caches = worker._react_mpc_caches = {}
    cache = caches.setdefault(threading.get_ident(), {})
    start = time.monotonic()
    try:
        return "ok", run_case(case, cache), "", time.monotonic() - start
    except Exception:
        return "error", None, traceback.format_exc(limit=3), time.monotonic() - start


def _no_progress(done: int, total: int) -> None:
    pass


def _sweep_dask(todo: list[Case], connection, scheduler: str, time_limit: float, counts: dict,
                progress: Callable[[int, int], None]) -> None:
    """The same runs on a Dask distributed cluster; rows are written here as results arrive."""
    try:
        from distributed import Client, wait as dask_wait
    except ImportError:
        raise ValueError("--scheduler needs the 'dask' extra: pip install 'react-mpc[dask]'") from None
    with Client(scheduler, timeout=10) as client:  # an unreachable address fails in 10 s, not 30
        futures = {client.submit(_dask_run, case, pure=False): case for case in todo}
        started = time.monotonic()
        pending = set(futures)
        while pending:
            try:
                done, pending = dask_wait(pending, timeout=1.0, return_when="FIRST_COMPLETED")
            except TimeoutError:  # nothing finished within the second (distributed raises here)
                done = set()
            for future in done:
                case = futures[future]
                try:
                    status, row, detail, wall = future.result()
                except Exception as error:  # the worker died under the task
                    status, row, detail, wall = "crashed", None, repr(error), time.monotonic() - started
                _store(connection, case, status, row, detail, wall)
                counts[status] += 1
            if done:
                progress(len(todo) - len(pending), len(todo))
            # A task may wait in a queue, so its own limit counts from when the sweep
            # could have started it: limit × (position in the queue / workers + 1).
            workers = max(1, len(client.scheduler_info()["workers"]))
            for future in list(pending):
                position = todo.index(futures[future])
                if time.monotonic() - started > time_limit * (position // workers + 1):
                    future.cancel()
                    pending.discard(future)
                    _store(connection, futures[future], "timeout", None, f"exceeded {time_limit:g} s",
                           time_limit)
                    counts["timeout"] += 1


def sweep(cases: list[Case], database: Path, jobs: int = 2, time_limit: float = 120.0,
          progress: Callable[[int, int], None] | None = None, scheduler: str | None = None,
          retry_failed: bool = False) -> dict:
    """Run every case not yet in ``database`` (with ``retry_failed``, also those that
    ended in error, timeout or a crash); returns counts by status. With ``scheduler`` (a
    Dask scheduler address) the runs go to that cluster instead of local worker
    processes. One sweep per database at a time: a second one raises
    :class:`DatabaseBusy`. ``progress(done, total)`` is called as runs finish (the command
    line passes its progress display)."""
    if not (isinstance(jobs, int) and jobs >= 1):
        raise ValueError(f"jobs must be an integer >= 1, got {jobs!r}")
    if not (isinstance(time_limit, (int, float)) and math.isfinite(time_limit) and time_limit > 0):
        raise ValueError(f"time_limit must be a number of seconds > 0, got {time_limit!r}")
    database = Path(database)
    database.parent.mkdir(parents=True, exist_ok=True)
    lock = _lock(database)
    try:
        return _sweep(cases, database, jobs, time_limit, progress, scheduler, retry_failed)
    finally:
        if lock is not None:
            lock.close()


def _sweep(cases, database, jobs, time_limit, progress, scheduler, retry_failed) -> dict:
    connection = connect(database)
    done = done_cases(connection, retry_failed)
    todo = [c for c in cases if c.key not in done]
    counts = {"skipped": len(cases) - len(todo), "ok": 0, "error": 0, "timeout": 0, "crashed": 0}
    progress = progress or _no_progress
    if scheduler is not None:
        try:
            _sweep_dask(todo, connection, scheduler, time_limit, counts, progress)
        finally:
            connection.close()
        return counts
    context = mp.get_context("fork" if sys.platform.startswith("linux") else "spawn")

    def spawn():
        parent, child = context.Pipe()
        process = context.Process(target=_worker, args=(child, os.getpid()), daemon=True)
        process.start()
        child.close()
        return parent, process

    pending = list(reversed(todo))
    busy: dict = {}  # connection -> (case, start, process)
    idle = [spawn() for _ in range(max(1, min(jobs, len(todo))))]
    finished = reported = 0
    try:
        while pending or busy:
            while idle and pending:
                conn, process = idle.pop()
                case = pending.pop()
                conn.send(case)
                busy[conn] = (case, time.monotonic(), process)
            ready = wait(list(busy), timeout=0.2)
            now = time.monotonic()
            for conn in list(busy):
                case, start, process = busy[conn]
                if conn in ready:
                    try:
                        status, row, detail = conn.recv()
                    except EOFError:
                        status, row, detail = "crashed", None, _exit_detail(process)
                    _store(connection, case, status, row, detail, now - start)
                    counts[status] += 1
                    finished += 1
                    del busy[conn]
                    if status == "crashed":
                        process.join(1)
                        idle.append(spawn())
                    else:
                        idle.append((conn, process))
                elif now - start > time_limit:
                    process.kill()
                    process.join(1)
                    _store(connection, case, "timeout", None, f"exceeded {time_limit:g} s", now - start)
                    counts["timeout"] += 1
                    finished += 1
                    del busy[conn]
                    idle.append(spawn())
            if finished != reported:
                reported = finished
                progress(finished, len(todo))
    finally:
        for conn, process in idle + [(c, p) for c, (_, _, p) in busy.items()]:
            try:
                conn.send(None)
            except (BrokenPipeError, OSError):
                pass
            process.join(1)
            if process.is_alive():
                process.kill()
        connection.close()
    return counts
