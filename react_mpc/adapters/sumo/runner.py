"""The runner: the REACT planner or SUMO's Krauss driver as the ego of the generated highway,
with the collisions and the emergency braking SUMO reports."""

from __future__ import annotations

import math
import re
import tempfile
from collections import Counter
from pathlib import Path
from typing import Sequence

import numpy as np

from ... import _validate as check
from ...planner import Planner
from .driver import ReactDriver
from .frames import centre_of, heading_of
from .network import EDGE_LENGTH, highway, routes
from .scene import RADIUS, subscribe, unsubscribe
from .session import start

_EMERGENCY = re.compile(r"Vehicle '([^']+)' performs emergency braking.*?time=(-?\d+(?:\.\d+)?)")


def emergency_braking(log: str | Path) -> list[tuple[str, float]]:
    """The (vehicle, time [s]) of each emergency braking SUMO's warnings in ``log`` report."""
    text = Path(log).read_text(encoding="utf-8", errors="replace") if Path(log).is_file() else ""
    return [(m.group(1), float(m.group(2))) for m in _EMERGENCY.finditer(text)]


#: The ego departs after SUMO's traffic has run this long [s] ...
WARM_UP = 30.0
#: ... and its run ends this far before the end of the highway [m].
END_MARGIN = 150.0


def run(seconds: float = 120.0, seed: int = 1, ego: str = "react", *, lanes: int = 3, traffic: float = 3600.0,
        desired_speed: float = 30.0, planner: Planner | None = None, progress=None) -> dict:
    """``seconds`` of the ego on a generated highway (:func:`highway`, long enough for the
    run) in SUMO's traffic (:func:`routes`, seed ``seed``), driven by the REACT planner
    (``ego="react"``) or SUMO's Krauss driver (``ego="krauss"``). Returns the ego's
    collisions (with whom, when), the emergency braking SUMO reported while the ego drove
    (by the ego; by the others within :data:`RADIUS` of it at the time; by any vehicle else),
    its mean speed, distance, lane changes, hardest braking, and for the planner the plans'
    statuses. ``progress(done, total)`` is told each step."""
    check.one_of("ego", ego, ("react", "krauss"))
    seconds = check.in_range("seconds", seconds, 0.1, 3600.0)
    lanes = check.positive_int("lanes", lanes)
    desired_speed = check.in_range("desired_speed", desired_speed, 1.0, 40.0)
    dt = 0.1 if planner is None else planner.parameters.dt
    length = 1000.0 * math.ceil((desired_speed * 1.15 * seconds + 2 * END_MARGIN + 200.0) / 1000.0)
    with tempfile.TemporaryDirectory(prefix="react_mpc-sumo-") as tmp:
        folder = Path(tmp)
        net = highway(folder, lanes, length)
        count = max(1, math.ceil(length / EDGE_LENGTH - 1e-9))
        vehicle = planner.vehicle if planner is not None else None
        body = {} if vehicle is None else {"ego_size": (vehicle.length, vehicle.width)}
        rou = routes(folder, [f"e{i}" for i in range(count)], end=WARM_UP + seconds + 60.0, ego_depart=WARM_UP,
                     traffic=traffic, ego_speed=desired_speed, ego_lane=min(1, lanes - 1), **body)
        log = folder / "warnings.log"
        sumo, close = start(["-n", str(net), "-r", str(rou), "--step-length", f"{dt:g}", "--seed", str(int(seed)),
                             "--collision.action", "warn", "--collision.mingap-factor", "0",
                             "--collision.check-junctions", "true", "--lanechange.duration", "2",
                             "--no-step-log", "true", "--no-warnings", "true", "--error-log", str(log),
                             "--duration-log.disable", "true"])
        try:
            result = _drive(sumo, ego, seconds, desired_speed, planner, length, progress)
        finally:
            close()
        braking = [(who, t) for who, t in emergency_braking(log) if result["begin"] - 1e-6 <= t < result["end"] - 1e-6]
    near = result.pop("near")

    def close_by(who, t):  # a warning's time is the start of its step; near is recorded at the step's end
        k = round(t / dt)
        return who in near.get(k, ()) or who in near.get(k + 1, ())

    result["emergency_braking_ego"] = sum(who == "ego" for who, _ in braking)
    result["emergency_braking_near"] = sum(who != "ego" and close_by(who, t) for who, t in braking)
    result["emergency_braking_others"] = sum(who != "ego" for who, _ in braking)
    result.update(seed=int(seed), lanes=lanes, traffic=float(traffic), length=length)
    return result


def _drive(sumo, ego: str, seconds: float, desired_speed: float, planner: Planner | None, length: float,
           progress) -> dict:
    v = sumo.vehicle
    dt = float(sumo.simulation.getDeltaT())
    while "ego" not in v.getIDList():
        if sumo.simulation.getTime() > WARM_UP + 120.0:
            raise RuntimeError("SUMO did not insert the ego within 120 s of its departure (the lane stays blocked)")
        sumo.simulationStep()
    driver = None
    if ego == "react":
        driver = ReactDriver(planner if planner is not None else Planner(), "ego", sumo, desired_speed=desired_speed)
    steps = int(round(seconds / dt))
    subscribe(sumo, "ego", RADIUS)  # who is near the ego, step by step (the driver's subscription too)
    near: dict[int, frozenset] = {}
    begin = float(sumo.simulation.getTime())
    heading = heading_of(v.getAngle("ego"))
    centre = np.array(centre_of(v.getPosition("ego"), heading, v.getLength("ego")))
    speeds, distance, hardest, lane_changes = [float(v.getSpeed("ego"))], 0.0, 0.0, 0
    lane = v.getLaneIndex("ego")
    statuses: Counter = Counter()
    collisions, touching = [], set()
    done = 0
    for done in range(1, steps + 1):
        if driver is not None:
            statuses[driver.step().status] += 1
        sumo.simulationStep()
        if "ego" not in v.getIDList():
            break
        now = {(c.collider, c.victim) for c in sumo.simulation.getCollisions() if "ego" in (c.collider, c.victim)}
        for pair in sorted(now - touching):
            collisions.append((pair[1] if pair[0] == "ego" else pair[0], float(sumo.simulation.getTime())))
        touching = now
        near[round(sumo.simulation.getTime() / dt)] = frozenset(v.getContextSubscriptionResults("ego") or ()) - {"ego"}
        heading = heading_of(v.getAngle("ego"))
        point = np.array(centre_of(v.getPosition("ego"), heading, v.getLength("ego")))
        distance += float(np.hypot(*(point - centre)))
        centre = point
        speed = float(v.getSpeed("ego"))
        hardest = max(hardest, (speeds[-1] - speed) / dt)
        speeds.append(speed)
        if not v.getRoadID("ego").startswith(":"):
            index = v.getLaneIndex("ego")
            lane_changes += index != lane
            lane = index
        if progress is not None:
            progress(done, steps)
        if centre[0] > length - END_MARGIN:
            break
    if driver is not None:
        driver.release()
    elif "ego" in v.getIDList():
        unsubscribe(sumo, "ego")
    end = float(sumo.simulation.getTime())
    return {"ego": ego, "begin": begin, "end": end, "seconds": end - begin, "steps": done,
            "collisions": collisions, "mean_speed": float(np.mean(speeds)), "distance": distance,
            "lane_changes": lane_changes, "hardest_braking": hardest, "statuses": dict(statuses),
            "version": sumo.getVersion()[1], "api": getattr(sumo, "__name__", "traci"), "near": near}


#: The runner's table: (heading, width, the cell of a result).
_COLUMNS = (
    ("ego", -7, lambda r: r["ego"]),
    ("driven", 8, lambda r: f"{r['seconds']:.1f} s"),
    ("collisions", 10, lambda r: f"{len(r['collisions'])}"),
    ("emergency braking", 19, lambda r: f"{r['emergency_braking_ego']} / {r['emergency_braking_near']} / "
                                        f"{r['emergency_braking_others']}"),
    ("mean speed", 10, lambda r: f"{r['mean_speed']:.1f} m/s"),
    ("distance", 8, lambda r: f"{r['distance']:.0f} m"),
    ("lane changes", 12, lambda r: f"{r['lane_changes']}"),
    ("hardest braking", 15, lambda r: f"{r['hardest_braking']:.1f} m/s²"),
)


def table(results: Sequence[dict]) -> list[str]:
    """The runner's lines: one row per driver, then who collided with whom."""
    def row(cells):
        return "  ".join(f"{cell:<{-w}}" if w < 0 else f"{cell:>{w}}" for cell, (_, w, _) in zip(cells, _COLUMNS))

    lines = [row([name for name, _, _ in _COLUMNS]).rstrip()]
    lines += [row([cell(r) for _, _, cell in _COLUMNS]) for r in results]
    lines.append(f"(emergency braking: by the ego / by the others within {RADIUS:g} m of it / by the others "
                 "anywhere, as SUMO warns of it)")
    for r in results:
        for who, t in r["collisions"]:
            lines.append(f"{r['ego']}: collision with {who} at t = {t:.1f} s")
    return lines
