"""Latency of one full REACT assessment (grid + sectors + level) for 1, 8 and 32 participants."""

from __future__ import annotations

import time

import numpy as np

from ..params import risk_parameters
from ..risk import assess
from ..scene import EgoState, Participant, Road


def random_scene(n: int, rng: np.random.Generator) -> tuple[EgoState, list[Participant], Road]:
    road = Road.straight(lanes=3, origin=(0.0, -3.5))
    ego = EgoState(x=0.0, y=0.0, heading=0.0, speed=15.0)
    kinds = ["car", "truck", "motorcycle", "cyclist", "pedestrian"]
    others = [
        Participant(kind=str(rng.choice(kinds)), x=float(rng.uniform(-40, 60)), y=float(rng.uniform(-5, 5)),
                    heading=float(rng.uniform(-0.3, 0.3)), speed=float(rng.uniform(0, 25)))
        for _ in range(n)
    ]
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


def assessment_latency(counts=(1, 8, 32), repeats: int = 2000, seed: int = 0) -> list[dict]:
    rng = np.random.default_rng(seed)
    params = risk_parameters()
    cells = params.n_long * params.n_lat
    rows = []
    for n in counts:
        ego, others, road = random_scene(n, rng)
        stats = summary(time_call(lambda: assess(ego, others, road, parameters=params), repeats))
        stats.update(participants=n, cells=cells, us_per_participant_cell=stats["median_ms"] * 1e3 / (n * cells))
        rows.append({"name": "assess", **stats})
    return rows


def traffic_scene(n: int, rng: np.random.Generator) -> tuple[EgoState, list[Participant], Road]:
    """Three lanes of traffic around the ego, no participant overlapping another or the ego."""
    road = Road.straight(lanes=3, origin=(0.0, -3.5))
    ego = EgoState(x=0.0, y=0.0, heading=0.0, speed=15.0)
    others: list[Participant] = []
    while len(others) < n:
        x, lane = float(rng.uniform(-60, 100)), int(rng.integers(0, 3))
        y = -3.5 + 3.5 * lane
        if (lane == 1 and abs(x) < 15) or any(abs(o.x - x) < 8 and abs(o.y - y) < 1 for o in others):
            continue
        others.append(Participant(kind="car", x=x, y=y, heading=0.0, speed=float(rng.uniform(10, 18))))
    return ego, others, road


def planner_latency(counts=(1, 8, 32), repeats: int = 200, seed: int = 0,
                    backends=(("rti", "hpipm"), ("rti", "osqp"), ("ipopt", None))) -> list[dict]:
    """One full planner step (prediction, assessment, solve) per backend on the same scenes.

    The planner is stepped repeatedly on one scene, so the real-time backend runs warm
    (one SQP iteration from the shifted solution), as it does in the loop.
    """
    from ..planner import Planner, controller_parameters

    rows = []
    for n in counts:
        ego, others, road = traffic_scene(n, np.random.default_rng(seed + n))
        medians = {}
        for backend, qp in backends:
            params = controller_parameters() if qp is None else controller_parameters().replace(qp_solver=qp)
            planner = Planner(params, backend=backend)
            count = repeats if backend == "rti" else max(10, repeats // 10)
            plans = []

            def step():
                plans.append(planner.step(ego, others, road, desired_speed=15.0))

            stats = summary(time_call(step, count))
            name = backend if qp is None else f"{backend}+{qp}"
            medians[name] = stats["median_ms"]
            stats.update(participants=n, fallbacks=sum(p.fallback for p in plans[-count:]),
                         levels="".join(sorted({str(p.level) for p in plans})))
            rows.append({"name": f"plan {name}", **stats})
        for row in rows[-len(backends):]:
            row["ipopt_over_this"] = medians.get("ipopt", float("nan")) / row["median_ms"]
    return rows
