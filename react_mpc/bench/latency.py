"""Latency of one REACT assessment and of one planner step per backend, where a step's
time goes, what a planner costs to start, and how a real-time deadline behaves under load.

Timing is what this module measures, so it is the one place that reads the clock for a
figure; nothing it measures feeds back into a plan (the deadline study is the user's
explicit real-time mode).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from typing import Callable

import numpy as np

from ..params import risk_parameters
from ..risk import assess
from ..scene import EgoState, Participant, Road


#: The road shapes the latency benchmark times on (``--road``).
ROADS = ("straight", "curved")
#: ``--road curved``: three lanes round a left-hand arc of this radius [m], the ego this far along it [m].
CURVE_RADIUS, CURVE_EGO_S = 300.0, 200.0


def _road(shape: str) -> tuple[Road, callable]:
    """The three-lane road of the benchmark and a map from (along, lateral) around the ego —
    x and y of the straight road, whose lane 1 runs along y = 0 — to world poses on it."""
    from ..lanes import ReferencePath

    if shape == "straight":
        road = Road.straight(lanes=3, origin=(0.0, -3.5))
        return road, lambda along, lateral, heading=0.0: (along, lateral, heading)
    path = ReferencePath.from_pieces((0.0, -3.5), 0.0, [(2 * CURVE_EGO_S + 200.0, 1.0 / CURVE_RADIUS)])
    road = Road(lanes=Road.straight(lanes=3).lanes, path=path)

    def pose(along, lateral, heading=0.0):
        s = CURVE_EGO_S + along
        x, y = road.from_frame(s, lateral + 3.5)
        return float(x), float(y), float(path.heading_along(s)) + heading
    return road, pose


def random_scene(n: int, rng: np.random.Generator, shape: str = "straight") -> tuple[EgoState, list[Participant], Road]:
    road, pose = _road(shape)
    x, y, h = pose(0.0, 0.0)
    ego = EgoState(x=x, y=y, heading=h, speed=15.0)
    kinds = ["car", "truck", "motorcycle", "cyclist", "pedestrian"]
    others = []
    for _ in range(n):
        kind = str(rng.choice(kinds))
        px, py, ph = pose(float(rng.uniform(-40, 60)), float(rng.uniform(-5, 5)), float(rng.uniform(-0.3, 0.3)))
        others.append(Participant(kind=kind, x=px, y=py, heading=ph, speed=float(rng.uniform(0, 25))))
    return ego, others, road


def time_call(call, repeats: int) -> np.ndarray:
    for _ in range(min(50, repeats)):  # warm caches
        call()
    samples = np.empty(repeats)
    for i in range(repeats):
        start = time.perf_counter()
        call()
        samples[i] = time.perf_counter() - start
    return samples


def summary(samples: np.ndarray) -> dict[str, float]:
    return {
        "median_ms": float(np.median(samples) * 1e3),
        "p99_ms": float(np.percentile(samples, 99) * 1e3),
        "max_ms": float(samples.max() * 1e3),
    }


def assessment_latency(counts=(1, 8, 32), repeats: int = 2000, seed: int = 0, road: str = "straight") -> list[dict]:
    rng = np.random.default_rng(seed)
    params = risk_parameters()
    cells = params.grid.n_long * params.grid.n_lat
    rows = []
    for n in counts:
        ego, others, lanes = random_scene(n, rng, road)
        stats = summary(time_call(lambda: assess(ego, others, lanes, parameters=params), repeats))
        stats.update(participants=n, cells=cells, us_per_participant_cell=stats["median_ms"] * 1e3 / (n * cells))
        rows.append({"name": "assess", **stats})
    return rows


def traffic_scene(n: int, rng: np.random.Generator, shape: str = "straight") -> tuple[EgoState, list[Participant], Road]:
    """Three lanes of traffic around the ego, no participant overlapping another or the ego
    (on ``shape`` "curved": the same scene along the lanes of a 300 m-radius curve)."""
    road, pose = _road(shape)
    x0, y0, h0 = pose(0.0, 0.0)
    ego = EgoState(x=x0, y=y0, heading=h0, speed=15.0)
    placed: list[tuple[float, float]] = []
    others: list[Participant] = []
    while len(others) < n:
        x, lane = float(rng.uniform(-60, 100)), int(rng.integers(0, 3))
        y = -3.5 + 3.5 * lane
        if (lane == 1 and abs(x) < 15) or any(abs(a - x) < 8 and abs(b - y) < 1 for a, b in placed):
            continue
        placed.append((x, y))
        px, py, ph = pose(x, y)
        others.append(Participant(kind="car", x=px, y=py, heading=ph, speed=float(rng.uniform(10, 18))))
    return ego, others, road


#: Where a planner step's time goes (``Plan.timing``), in the order reported.
PARTS = ("prediction", "assessment", "linearisation", "qp", "other")


def planner_latency(counts=(1, 8, 32), repeats: int = 200, seed: int = 0,
                    backends=(("rti", "hpipm"), ("rti", "osqp"), ("ipopt", None)),
                    progress: Callable[[int, int], None] | None = None, road: str = "straight") -> list[dict]:
    """One full planner step (prediction, assessment, solve) per backend on the same scenes.

    The planner is stepped repeatedly on one scene, so the real-time backend runs warm
    (one SQP iteration from the shifted solution), as it does in the loop. OSQP and IPOPT
    are timed on a tenth of the repeats (at least 10). Each row also gives the median
    share of the step spent in each of :data:`PARTS` and the construction time of the
    planner (its warm-up; problems already built by an earlier row of the same process
    are shared, so only the first row of a backend pays for them: ``startup_s``).
    ``progress(done, total)`` is called after each (count, backend) case.
    """
    from ..planner import Planner, controller_parameters

    rows = []
    for n in counts:
        ego, others, lanes = traffic_scene(n, np.random.default_rng(seed + n), road)
        medians = {}
        for backend, qp in backends:
            name = backend if qp is None else f"{backend}+{qp}"
            params = controller_parameters() if qp is None else controller_parameters().replace(qp_solver=qp)
            started = time.perf_counter()
            planner = Planner(params, backend=backend)
            startup = time.perf_counter() - started
            count = repeats if (backend, qp) == ("rti", "hpipm") else max(10, repeats // 10)
            plans = []

            def step():
                plans.append(planner.step(ego, others, lanes, desired_speed=15.0))

            stats = summary(time_call(step, count))
            timed = plans[-count:]
            medians[name] = stats["median_ms"]
            shares = {part: float(np.median([p.timing[part] / p.step_time for p in timed])) for part in PARTS}
            stats.update(participants=n, startup_s=startup, fallbacks=sum(p.fallback for p in timed),
                         levels="".join(sorted({str(p.level) for p in plans})), shares=shares)
            rows.append({"name": f"plan {name}", **stats})
            if progress is not None:
                progress(len(rows), len(counts) * len(backends))
        for row in rows[-len(backends):]:
            row["ipopt_over_this"] = medians.get("ipopt", float("nan")) / row["median_ms"]
    return rows


def deadline_study(deadline: float = 0.05, load: int = 2, scenario: str = "highway_cut_in") -> dict:
    """The closed loop of ``scenario`` with the planner's wall-clock ``deadline`` [s], while
    ``load`` busy processes compete for the cores: how many steps fell back, and the
    longest run of consecutive fallbacks (a miss must not chain)."""
    from ..planner import Planner
    from ..sim import ReactController, load_scenario, simulate

    loaded = load_scenario(scenario)
    controller = ReactController(planner=Planner(vehicle=loaded.ego.vehicle, deadline=deadline))
    burners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(load)]
    try:
        run = simulate(loaded, controller)
    finally:
        for burner in burners:
            burner.kill()
            burner.wait()
    statuses = [plan.status for plan in run.plans if plan is not None]
    longest = current = 0
    for status in statuses:
        current = current + 1 if status != "ok" else 0
        longest = max(longest, current)
    return {"scenario": scenario, "deadline_ms": 1e3 * deadline, "load_processes": load, "cpus": os.cpu_count(),
            "steps": len(statuses), "deadline_misses": statuses.count("deadline"),
            "fallbacks": sum(s != "ok" for s in statuses), "longest_fallback_run": longest,
            "collision": bool(run.log.collision >= 0),
            "step_ms": summary(np.array([p.step_time for p in run.plans if p is not None]))}


#: The road types the closed-loop latency reports apart, each with its own targets (issue 27).
LOOP_ROADS = ("straight", "curved", "junction", "commonroad")
#: How many of a family's hazardous variations the closed loop drives besides its nominal scenario.
LOOP_VARIATIONS = 2
#: Of a family's variations, how many are looked at to find the hazardous ones.
LOOP_SEARCH = 20
#: How many of the slowest steps the closed loop lists, with what they did.
SLOWEST = 10
#: The real-time targets per road type [ms]: median, p99, max (None: no target), on one core.
LOOP_TARGETS = {"straight": (2.0, 5.0, 10.0), "curved": (3.0, 8.0, None), "junction": (3.0, 8.0, None),
                "commonroad": (4.0, 10.0, None)}


def loop_cases(variations: int = LOOP_VARIATIONS, seed: int = 0, scenarios=None) -> list[tuple[str, str, object]]:
    """(family, label, scenario) of every shipped family's nominal scenario (``scenarios``:
    these names only) and its first ``variations`` hazardous variations under ``seed`` —
    where the planner is needed, which a repeated calm scene never shows."""
    from ..sim import list_scenarios, load_scenario
    from .families import load_family, variation

    cases = []
    for name in (list_scenarios() if scenarios is None else scenarios):
        cases.append((name, "nominal", load_scenario(name)))
        family, found = load_family(name), 0
        for index in range(min(family.variations, LOOP_SEARCH)):
            if found >= variations:
                break
            scenario = variation(family, index, seed)
            if scenario.annotations.hazardous:
                cases.append((name, f"variation {index}", scenario))
                found += 1
    return cases


def _road_type(spec) -> str:
    return "junction" if spec.kind == "intersection" else ("straight" if spec.road.is_straight else "curved")


def _step_row(family: str, label: str, road: str, t: float, plan, participants: int) -> dict:
    return {"family": family, "case": label, "road": road, "t": round(float(t), 3),
            "step_ms": 1e3 * plan.step_time, "status": plan.status, "mode": plan.mode, "level": int(plan.level),
            "solves": int(plan.solves), "iterations": int(plan.iterations), "participants": participants,
            "timing_ms": {part: 1e3 * plan.timing.get(part, 0.0) for part in PARTS}, "detail": plan.detail[:160]}


def closed_loop_latency(variations: int = LOOP_VARIATIONS, seed: int = 0, scenarios=None, commonroad: bool = True,
                        progress: Callable[[int, int], None] | None = None) -> dict:
    """Every planner step of the closed loops of :func:`loop_cases` and, with ``commonroad``
    and commonroad-io installed, of the shipped CommonRoad scenarios: per family and per
    road type the median, p99 and max step time and the share of steps by status and mode,
    and the :data:`SLOWEST` slowest steps with what they did (status, mode, solves,
    iterations, where the time went, the plan's detail). One planner per vehicle set,
    warmed up before its first run and reset between runs, as a vehicle's stack keeps it."""
    from ..planner import Planner
    from ..sim import ReactController, simulate

    cases = loop_cases(variations, seed, scenarios)
    files = []
    if commonroad:
        from ..adapters.commonroad.reading import shipped_scenarios
        files = sorted(shipped_scenarios().items())
    planners: dict = {}

    def planner_for(vehicle: str) -> Planner:
        if vehicle not in planners:
            planners[vehicle] = Planner(vehicle=vehicle)
        return planners[vehicle]

    rows: list[dict] = []
    total = len(cases) + len(files)
    for done, (family, label, scenario) in enumerate(cases, 1):
        run = simulate(scenario, ReactController(planner_for(scenario.ego.vehicle)))
        road, count = _road_type(scenario.road), len(scenario.participants)
        rows += [_step_row(family, label, road, t, plan, count)
                 for t, plan in zip(run.log.time, run.plans) if plan is not None]
        if progress is not None:
            progress(done, total)
    skipped = None
    if files:
        from ..adapters.commonroad import run_scenario
    for done, (name, path) in enumerate(files, len(cases) + 1):
        planner = planner_for("sedan")
        planner.reset()
        try:
            run = run_scenario(path, planner)
        except ImportError as error:  # the commonroad extra is not installed: the shipped scenes only
            skipped = str(error)
            break
        rows += [_step_row(name, "commonroad", "commonroad", k * plan.dt, plan, -1) for k, plan in enumerate(run.plans)]
        if progress is not None:
            progress(done, total)
    return {**loop_summary(rows), "commonroad_skipped": skipped}


def _stats(rows: list[dict]) -> dict:
    times = np.array([r["step_ms"] for r in rows])
    statuses, modes = {}, {}
    for r in rows:
        statuses[r["status"]] = statuses.get(r["status"], 0) + 1
        modes[r["mode"]] = modes.get(r["mode"], 0) + 1
    return {"steps": len(rows), "median_ms": float(np.median(times)), "p99_ms": float(np.percentile(times, 99)),
            "max_ms": float(times.max()), "mean_solves": float(np.mean([r["solves"] for r in rows])),
            "status": {k: v / len(rows) for k, v in sorted(statuses.items(), key=lambda kv: -kv[1])},
            "mode": {k: v / len(rows) for k, v in sorted(modes.items(), key=lambda kv: -kv[1])}}


def loop_summary(rows: list[dict]) -> dict:
    """The closed loop's figures from its per-step rows (see :func:`closed_loop_latency`)."""
    if not rows:
        raise ValueError("closed-loop latency: no planner step was run")
    families = {}
    for r in rows:
        families.setdefault((r["road"], r["family"]), []).append(r)
    roads = {}
    for road in LOOP_ROADS:
        group = [r for r in rows if r["road"] == road]
        if group:
            stats = _stats(group)
            targets = dict(zip(("median_ms", "p99_ms", "max_ms"), LOOP_TARGETS[road]))
            stats["targets_ms"] = {k: v for k, v in targets.items() if v is not None}
            stats["within_targets"] = all(stats[k] <= v for k, v in stats["targets_ms"].items())
            roads[road] = stats
    slowest = sorted(rows, key=lambda r: -r["step_ms"])[:SLOWEST]
    return {"overall": _stats(rows), "roads": roads,
            "families": [{"road": road, "family": family, **_stats(group)}
                         for (road, family), group in sorted(families.items(), key=lambda kv: (
                             LOOP_ROADS.index(kv[0][0]), kv[0][1]))],
            "slowest": slowest}


_CONSTRUCT = """
import json, sys, time
started = time.perf_counter()
from react_mpc import Planner
from react_mpc.ocp import codegen
imported = time.perf_counter()
spent = [0.0]
generated = codegen.generated
def timed(*args, **kwargs):  # the time spent finding, compiling and loading libraries
    began = time.perf_counter()
    try:
        return generated(*args, **kwargs)
    finally:
        spent[0] += time.perf_counter() - began
codegen.generated = timed
planner = Planner(codegen=sys.argv[1])
done = time.perf_counter()
print(json.dumps({"import_s": imported - started, "construct_s": done - imported, "codegen_s": spent[0],
                  **codegen.counts(),
                  "generated": sum(bool(n) for n in planner.generated_code().values()),
                  "problems": len(planner.generated_code())}))
"""


def construction_time(mode: str) -> dict:
    """A default Planner's construction in a fresh process (nothing built before it) with
    ``codegen=mode``: seconds, of which in finding, compiling and loading libraries, and
    how many it compiled and loaded."""
    import json

    run = subprocess.run([sys.executable, "-c", _CONSTRUCT, mode], capture_output=True, text=True, check=True)
    return {"mode": mode, **json.loads(run.stdout.strip().splitlines()[-1])}


def codegen_latency(counts=(1, 8, 32), repeats: int = 200, seed: int = 0, roads=ROADS,
                    progress: Callable[[int, int], None] | None = None) -> dict:
    """The planner step on CasADi's virtual machine against generated code, interleaved.

    First three constructions of the default planner, each in a fresh process: with
    ``codegen="build"`` (it compiles what the cache lacks — with an empty cache, the
    first construction on a machine), then with "load" (a warm cache) and "off". Then two
    planners in this process, one per path, are stepped alternately on the same scenes
    (the order swapped every step), so both see the same machine state; each row gives
    both paths' median / p99 / max step time, their linearisation medians, the ratios,
    and whether every plan of the two was identical."""
    from ..planner import Planner

    constructions = [construction_time(mode) for mode in ("build", "load", "off")]
    planners = {"vm": Planner(codegen="off"), "generated": Planner(codegen="load")}
    rows, total = [], len(counts) * len(roads)
    for road in roads:
        for n in counts:
            ego, others, lanes = traffic_scene(n, np.random.default_rng(seed + n), road)
            samples = {name: [] for name in planners}
            plans = {name: [] for name in planners}
            for planner in planners.values():
                planner.reset()
            for i in range(repeats + 20):  # the first 20 of each: warm caches, not timed
                for name in (("vm", "generated") if i % 2 == 0 else ("generated", "vm")):
                    started = time.perf_counter()
                    plan = planners[name].step(ego, others, lanes, desired_speed=15.0)
                    if i >= 20:
                        samples[name].append(time.perf_counter() - started)
                        plans[name].append(plan)
            row = {"road": road, "participants": n,
                   "identical": all(np.array_equal(a.controls, b.controls) and np.array_equal(a.states, b.states)
                                    for a, b in zip(plans["vm"], plans["generated"]))}
            for name in planners:
                row[name] = summary(np.array(samples[name]))
                row[name]["linearisation_ms"] = float(np.median([p.timing["linearisation"] for p in plans[name]]) * 1e3)
            row["median_ratio"] = row["vm"]["median_ms"] / row["generated"]["median_ms"]
            row["p99_ratio"] = row["vm"]["p99_ms"] / row["generated"]["p99_ms"]
            row["linearisation_ratio"] = row["vm"]["linearisation_ms"] / row["generated"]["linearisation_ms"]
            rows.append(row)
            if progress is not None:
                progress(len(rows), total)
    generated = planners["generated"].generated_code()
    return {"constructions": constructions, "rows": rows, "load_average": list(os.getloadavg()),
            "generated_problems": sum(bool(names) for names in generated.values()), "problems": len(generated)}
