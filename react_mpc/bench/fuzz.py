"""The fuzz and fault campaign: random valid scenes through the planner, injected solver
faults, and mutated scenario files through the loader.

``python -m react_mpc.bench fuzz`` runs all three, seeded, and counts what must be zero:

* **planner steps** (:func:`fuzz_planner`) — random valid scenes (1–4 lanes, 0–32
  participants of every kind, stopped, reversing, crossing, up to 60 m/s, overlapping the
  ego, an ego off the road, random actuator state, brake pedal and desired speed), each as
  an isolated step and as a short closed loop in which the ego follows its first control.
  Counted: exceptions, non-finite outputs, the status mix, every vehicle-limit violation
  of a plan reported ``ok`` (acceleration, steering, jerk, steering rate, lateral
  acceleration, friction circle, speed) and of a fallback, and ``ok`` plans whose ego
  footprint overlaps a predicted participant's.
* **faults** (:func:`fuzz_faults`) — the solver raises, returns NaN, garbage or the wrong
  shape, or is slow against a deadline; every step must return a finite, flagged plan
  within the vehicle's limits, and the planner must recover once the fault is gone.
* **scenario files** (:func:`fuzz_scenarios`) — mutations of the shipped files; every one
  must load, or fail with one :class:`ScenarioError` that names the file; none may crash
  with another exception or hang.
"""

from __future__ import annotations

import functools
import math
import os
import re
import signal
import tempfile
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import _validate as check
from ..lanes import ReferencePath
from ..ocp.solvers import SolverResult
from ..params import PARTICIPANT_KINDS
from ..planner import Planner, controller_parameters
from ..planner.inputs import check_on_road
from ..planner.prediction import predict
from ..resources import data_dir
from ..scene import EgoState, Participant, Road
from ..sim.geometry import corners, overlap
from ..sim.scenario import RoadSpec
from ..traffic import Traffic
from ..vehicle.bicycle import lateral_acceleration
from ..vehicle.limits import grip_usage, rate_exceeded

#: Numerical slack of the limit checks (the planner's own verification uses the same).
_TOL = 1e-6


@dataclass
class Tally:
    """Counts of one campaign; ``merge`` adds another's. The planner campaign's also holds
    one per road type (``by_road``), whose sum it is."""

    steps: int = 0
    statuses: Counter = field(default_factory=Counter)
    exceptions: Counter = field(default_factory=Counter)
    non_finite: int = 0
    ok_violations: Counter = field(default_factory=Counter)  # limit -> ok plans breaking it
    fallback_violations: Counter = field(default_factory=Counter)
    ok_overlaps: int = 0
    left_road: int = 0  # closed loops ended by the ego leaving the planner's domain (not a defect)
    examples: list = field(default_factory=list)  # a few reproducers (seed, scene index, road type, what)
    by_road: dict = field(default_factory=dict)  # road type -> its Tally

    def merge(self, other: "Tally") -> "Tally":
        self.steps += other.steps
        for name in ("statuses", "exceptions", "ok_violations", "fallback_violations"):
            getattr(self, name).update(getattr(other, name))
        self.non_finite += other.non_finite
        self.ok_overlaps += other.ok_overlaps
        self.left_road += other.left_road
        self.examples += other.examples[: max(0, 10 - len(self.examples))]
        for road, tally in other.by_road.items():
            self.by_road.setdefault(road, Tally()).merge(tally)
        return self

    @property
    def defects(self) -> int:
        """What must be zero: exceptions, non-finite outputs, ok plans breaking a limit or
        overlapping a prediction, fallbacks breaking a limit."""
        return (sum(self.exceptions.values()) + self.non_finite + sum(self.ok_violations.values())
                + self.ok_overlaps + sum(self.fallback_violations.values()))

    @property
    def solver_failure_rate(self) -> float:
        """The share of steps whose solve failed (status ``solver_failed``)."""
        return self.statuses["solver_failed"] / self.steps if self.steps else 0.0

    def as_dict(self) -> dict:
        out = {"steps": self.steps, "statuses": dict(self.statuses), "exceptions": dict(self.exceptions),
               "non_finite": self.non_finite, "ok_violations": dict(self.ok_violations),
               "fallback_violations": dict(self.fallback_violations), "ok_overlaps": self.ok_overlaps,
               "left_road": self.left_road, "defects": self.defects, "solver_failure_rate": self.solver_failure_rate, "examples": self.examples}
        if self.by_road:
            out["roads"] = {road: self.by_road[road].as_dict() for road in ROAD_TYPES if road in self.by_road}
        return out


# --- random valid scenes ----------------------------------------------------------------
#: The road types a campaign draws, in turn (scene i: ROAD_TYPES[i % 4]): every kind of
#: road the planner takes — a straight road; a curved one of straight and circular pieces
#: as a scenario file gives it; a sampled centre line with map noise through
#: ``ReferencePath.through`` (what the SUMO, CommonRoad and highway-env adapters build); the
#: route of a turn at a junction as the scenario loader builds it.
ROAD_TYPES = ("straight", "curved", "sampled", "junction")
#: Lane widths drawn [m]: a 10 cm grid, so the tightest radius of a lane layout is found once.
_WIDTHS = tuple(np.round(np.arange(2.8, 4.0001, 0.1), 1))
#: The widest radius drawn for a curved road's arc, and for a junction's turn [m].
_WIDEST_ARC, _WIDEST_TURN = 2000.0, 40.0


@dataclass(frozen=True)
class FuzzScene:
    """One random valid scene and the road type it was drawn for."""

    road_type: str  # one of ROAD_TYPES
    ego: EgoState
    participants: tuple[Participant, ...]
    road: Road  # the ego's road (a junction's: the ego's route through it)
    braking: float  # the brake pedal S_brake
    desired: float  # the desired speed [m/s]
    crossing: Road | None = None  # a junction's crossing road (the cross traffic's)


def _loaded_road(table: dict) -> RoadSpec:
    """The road of a [road] table as the scenario loader builds it (its checks, its
    junction routes): raises ScenarioError where a file would be refused."""
    from ..sim.scenario import scenario_from_data

    data = {"name": "fuzz", "duration": 0.1, "road": table, "ego": {"x": 0.0, "y": 0.0, "speed_kmh": 0.0},
            "annotations": {"hazardous": False}}
    return scenario_from_data(data, Path("fuzz.toml")).road


def _accepted(table: dict) -> bool:
    from ..sim.scenario import ScenarioError

    try:
        _loaded_road(table)
        return True
    except ScenarioError:
        return False


@functools.lru_cache(maxsize=None)
def tightest_radius(lanes: int, width: float, side: str) -> float:
    """The smallest radius [m] the scenario loader accepts for a curved road's arc
    (``side`` "left" or "right", the turn's direction) or, with ``side`` "turn_left" /
    "turn_right", for a junction's ``turn_radius`` — found by bisection on the loader itself,
    so the campaign follows whatever it refuses."""
    def table(radius: float) -> dict:
        base = {"lanes": lanes, "lane_width": width}
        if side.startswith("turn_"):
            return {**base, "type": "intersection", "route": side[5:], "turn_radius": radius}
        return {**base, "type": "curved", "pieces": [{"length": 1.0, "radius": radius if side == "left" else -radius}]}

    low, high = 1e-3, 100.0  # a turn_radius is at most 100 m
    if not _accepted(table(high)):
        raise ValueError(f"no radius up to {high:g} m is accepted for {lanes} lanes of {width} m ({side})")
    for _ in range(20):  # to 1e-5 of the radius: the loader's own bound
        middle = math.sqrt(low * high)
        low, high = (low, middle) if _accepted(table(middle)) else (middle, high)
    return high


def _radius(rng: np.random.Generator, tightest: float, widest: float) -> float:
    """A radius in [tightest, widest]: a third of them within 1.5× the tightest, the rest log-uniform."""
    if rng.random() < 1 / 3:
        return tightest * float(rng.uniform(1.0, 1.5))
    return float(math.exp(rng.uniform(math.log(tightest), math.log(max(widest, tightest)))))


def _pieces(rng: np.random.Generator, lanes: int, width: float) -> list[dict]:
    """1–4 pieces of a curved road: straights and arcs of either hand down to the tightest
    radius the loader accepts for these lanes."""
    pieces = []
    for _ in range(int(rng.integers(1, 5))):
        length = float(rng.uniform(10.0, 250.0))
        if rng.random() < 0.25:
            pieces.append({"length": length})
            continue
        side = "left" if rng.random() < 0.5 else "right"
        radius = _radius(rng, tightest_radius(lanes, width, side), _WIDEST_ARC)
        # no arc beyond a full turn: a road does not loop over itself
        pieces.append({"length": min(length, 1.5 * math.pi * radius), "radius": radius if side == "left" else -radius})
    return pieces


def _sampled_line(rng: np.random.Generator, lanes: int, width: float, origin, heading: float) -> Road:
    """A centre line as a map gives it: points every 0.5–5 m along a curve whose curvature
    varies linearly between random knots (clothoids, as roads are built), with 0–5 cm of
    noise, through :meth:`ReferencePath.through`. Curvatures stay inside what the lanes take."""
    reach = max((lanes - 0.5) * width, width / 2)
    limit = 0.9 / reach  # |κ|·reach < 0.9 on the drawn curve; the fitted arcs add noise
    knots = int(rng.integers(2, 6))
    spacing = float(rng.uniform(0.5, 5.0))
    length = float(rng.uniform(100.0, 500.0))
    s = np.arange(0.0, length + spacing, spacing)
    curvature = np.interp(s, np.linspace(0.0, length, knots),
                          rng.choice([-1.0, 1.0], knots) * limit * rng.random(knots) ** 2)
    theta = heading + np.concatenate([[0.0], np.cumsum(0.5 * (curvature[1:] + curvature[:-1]) * np.diff(s))])
    step = np.diff(s)
    mid = 0.5 * (theta[1:] + theta[:-1])
    x = origin[0] + np.concatenate([[0.0], np.cumsum(step * np.cos(mid))])
    y = origin[1] + np.concatenate([[0.0], np.cumsum(step * np.sin(mid))])
    noise = float(rng.choice([0.0, 0.005, 0.02, 0.05]))
    points = np.column_stack([x, y]) + rng.normal(0.0, noise, (len(s), 2))
    return Road(lanes=Road.straight(lanes=lanes, lane_width=width).lanes, path=ReferencePath.through(points))


def random_road(rng: np.random.Generator, road_type: str) -> tuple[Road, Road | None, tuple[float, float]]:
    """(the ego's road, a junction's crossing road or None, the stretch of s the ego is
    placed on) of ``road_type``."""
    lanes = int(rng.integers(1, 5))
    width = float(rng.choice(_WIDTHS))
    heading = float(rng.uniform(-math.pi, math.pi))
    origin = (float(rng.uniform(-1e4, 1e4)), float(rng.uniform(-1e4, 1e4)))
    if road_type == "straight":
        return Road.straight(lanes=lanes, lane_width=width, origin=origin, heading=heading), None, (0.0, 0.0)
    if road_type == "curved":
        road = _loaded_road({"type": "curved", "lanes": lanes, "lane_width": width, "start": list(origin),
                             "heading_deg": math.degrees(heading), "pieces": _pieces(rng, lanes, width)}).road
        return road, None, (0.0, road.reference.length)
    if road_type == "sampled":
        for attempt in range(20):  # noise can fold a fitted arc inside the lanes: the Road refuses it, draw again
            try:
                road = _sampled_line(rng, lanes, width, origin, heading)
                return road, None, (0.0, road.reference.length)
            except ValueError:
                if attempt == 19:
                    raise
    if road_type == "junction":
        route = str(rng.choice(["left", "left", "right", "right", "straight"]))
        table = {"type": "intersection", "lanes": lanes, "lane_width": width, "crossing_lanes": int(rng.integers(1, 5)),
                 "route": route}
        if route != "straight":
            table["turn_radius"] = _radius(rng, tightest_radius(lanes, width, f"turn_{route}"), _WIDEST_TURN)
        spec = _loaded_road(table)
        if route == "straight":  # across the junction at x = 0
            return spec.road, spec.crossing, (-60.0, 20.0)
        # from 60 m before the turn to 20 m after it (the route's first piece is its approach)
        approach, arc = (segment.length for segment in spec.road.reference.segments[:2])
        return spec.road, spec.crossing, (approach - 60.0, approach + arc + 20.0)
    raise ValueError(f"road_type must be one of {', '.join(ROAD_TYPES)}, got {road_type!r}")


def _on(road: Road, station: float, lateral: float) -> tuple[float, float, float]:
    """(x, y, road heading) of a road-frame point."""
    x, y = road.from_frame(station, lateral)
    return float(x), float(y), float(road.heading_along(station))


def random_scene(rng: np.random.Generator, vehicle, road_type: str = "straight") -> FuzzScene:
    """A scene on a road of ``road_type``: valid, and as hostile as valid input gets."""
    road, crossing, stretch = random_road(rng, road_type)
    lanes, width = len(road.lanes), road.lanes[0].width
    low, high = -width / 2, (lanes - 0.5) * width
    s0 = float(rng.uniform(*stretch)) if stretch[1] > stretch[0] else stretch[0]
    # off the road: up to 3 m beyond its edge, inside the planner's bound (OFF_ROAD_LANES
    # widths of a lane of at least 2.8 m, planner/inputs.py), so still valid input
    off_road = rng.random() < 0.1
    lateral = float(rng.uniform(low - 3.0, high + 3.0) if off_road else rng.uniform(low + 0.9, high - 0.9))
    ex, ey, road_heading = _on(road, s0, lateral)
    reversed_ego = rng.random() < 0.05
    ego_heading = road_heading + (math.pi if reversed_ego else 0.0) + float(rng.normal(0.0, 0.05))
    speed = 0.0 if rng.random() < 0.1 else float(rng.uniform(0.0, vehicle.max_speed))
    acceleration = None if rng.random() < 0.3 else float(rng.uniform(-vehicle.max_brake, vehicle.max_accel))
    steering = None if rng.random() < 0.3 else float(rng.uniform(-1.0, 1.0) * vehicle.max_steer * rng.random())
    ego = EgoState(x=ex, y=ey, heading=ego_heading, speed=speed, acceleration=acceleration, steering=steering)
    participants = []
    for i in range(int(rng.integers(0, 33))):
        kind = str(rng.choice(PARTICIPANT_KINDS))
        roll = rng.random()
        if roll < 0.15:  # a pedestrian or cyclist crossing the road ahead, from beyond either edge
            kind = "pedestrian" if rng.random() < 0.6 else "cyclist"
            station = s0 + float(rng.uniform(3.0, 80.0))
            side = 1.0 if rng.random() < 0.5 else -1.0
            across = (high if side > 0 else low) + side * float(rng.uniform(-1.0, 3.0))
            px, py, h = _on(road, station, across)
            top = 2.5 if kind == "pedestrian" else 8.0
            participants.append(Participant(kind=kind, x=px, y=py, heading=h - side * math.pi / 2
                                            + float(rng.normal(0.0, 0.2)), speed=float(rng.uniform(0.0, top)),
                                            acceleration=float(rng.uniform(-1.0, 1.0)), id=i))
            continue
        on = crossing if (crossing is not None and roll < 0.4) else road
        if rng.random() < 0.05:  # overlapping the ego
            px, py = ex + float(rng.uniform(-2.0, 2.0)), ey + float(rng.uniform(-1.0, 1.0))
            h = road_heading
        else:
            if on is crossing:  # cross traffic, either way, within 60 m of the junction
                c_lanes, c_width = len(crossing.lanes), crossing.lanes[0].width
                station = float(rng.uniform(-60.0, 60.0))
                across = float(rng.uniform(-c_width / 2 - 2.0, (c_lanes - 0.5) * c_width + 2.0))
            else:
                station = s0 + float(rng.uniform(-60.0, 120.0))
                across = float(rng.uniform(low - 2.0, high + 2.0))
            px, py, h = _on(on, station, across)
        roll = rng.random()
        if roll < 0.1:
            p_heading = h + math.pi  # oncoming, or reversing down the road
        elif roll < 0.2:
            p_heading = float(rng.uniform(-math.pi, math.pi))  # any direction
        else:
            p_heading = h + float(rng.normal(0.0, 0.1))
        p_speed = 0.0 if (kind == "static_obstacle" or rng.random() < 0.2) else float(rng.uniform(0.0, 60.0))
        participants.append(Participant(kind=kind, x=px, y=py, heading=p_heading, speed=p_speed,
                                        acceleration=float(rng.uniform(-8.0, 3.0)), id=i))
    braking = float(rng.choice([0.0, 0.0, float(rng.random()), 1.0]))
    desired = float(rng.uniform(0.0, vehicle.max_speed))
    return FuzzScene(road_type, ego, tuple(participants), road, braking, desired, crossing)


def violations(plan, planner: Planner, applied: np.ndarray) -> list[str]:
    """The vehicle limits a plan breaks at any stage (applied: the actuator state it
    started from, as the planner took it)."""
    v = planner.vehicle
    dt = planner.parameters.dt
    states, controls = np.asarray(plan.states), np.asarray(plan.controls)
    out = []
    a, steer = controls[:, 0], controls[:, 1]
    if np.any(a < -v.max_brake - _TOL) or np.any(a > v.max_accel + _TOL):
        out.append("acceleration")
    if np.any(np.abs(steer) > v.max_steer + _TOL):
        out.append("steering")
    jerk, steering_rate = rate_exceeded(states, controls, applied, v, dt)
    if np.any(jerk):
        out.append("jerk")
    if np.any(steering_rate):
        out.append("steering_rate")
    if np.any(states[:, 3] < -_TOL) or np.any(states[1:, 3] > max(v.max_speed, states[0, 3]) + _TOL):
        out.append("speed")
    fastest = np.maximum(states[:-1, 3], states[1:, 3])
    # A state already beyond a limit is left at the rate limits, not at once: the
    # limit at a stage is the larger of the vehicle's and what the first stage had.
    lateral = np.abs(lateral_acceleration(fastest, steer, v))
    start_lateral = abs(float(lateral_acceleration(states[0, 3], applied[1], v)))
    if np.any(lateral > max(v.max_lateral_accel, start_lateral) * 1.01):
        out.append("lateral_acceleration")
    grip = grip_usage(fastest, a, steer, v)
    start_grip = float(grip_usage(states[0, 3], applied[0], applied[1], v))
    if np.any(grip > max(1.0, start_grip) + 1e-3):
        out.append("friction_circle")
    return out


def overlaps_prediction(plan, ego: EgoState, participants, planner: Planner, road: Road | None = None) -> bool:
    """Does the planned ego footprint overlap a participant's predicted one at a stage?
    Predicted as the planner predicts them on ``road`` — on a curved road its
    constant-velocity model follows the lanes; straight lines there (the check's own
    prediction before) flagged ok plans on curves for overlapping paths nobody planned with."""
    if not participants:
        return False
    predicted = predict(participants, planner.horizon, planner.parameters.dt, planner.parameters.prediction, None,
                        road)
    for k in range(1, len(plan.states)):
        x, y, heading, _ = plan.states[k]
        body = corners(x, y, heading, ego.length, ego.width)
        for j, other in enumerate(participants):
            px, py, ph, _ = predicted[j, k]
            if overlap(body, corners(px, py, ph, other.length, other.width)):
                return True
    return False


def _check(plan, ego, participants, planner, applied, tally: Tally, where, road: Road | None = None) -> None:
    tally.steps += 1
    tally.statuses[plan.status] += 1
    if not (np.all(np.isfinite(plan.states)) and np.all(np.isfinite(plan.controls))):
        tally.non_finite += 1
        tally.examples.append((*where, "non-finite plan"))
        return
    broken = violations(plan, planner, applied)
    # ok plans, and every other (fallbacks, the mitigation of an unsafe step): all are driven
    target = tally.ok_violations if plan.status == "ok" else tally.fallback_violations
    target.update(broken)
    if broken:
        tally.examples.append((*where, f"{plan.status}: {', '.join(broken)}"))
    if plan.status == "ok":
        starting = [p for p in participants if not overlap(
            corners(ego.x, ego.y, ego.heading, ego.length, ego.width), corners(p.x, p.y, p.heading, p.length, p.width))]
        if len(starting) == len(participants) and overlaps_prediction(plan, ego, participants, planner, road):
            tally.ok_overlaps += 1
            tally.examples.append((*where, "ok plan overlaps a prediction"))


def fuzz_planner(scenes: int, seed: int = 0, backend: str = "rti", loop_steps: int = 5, qp_solver: str = "hpipm",
                 progress=None, roads: tuple[str, ...] = ROAD_TYPES, first: int = 0) -> Tally:
    """``scenes`` random scenes, each an isolated step and a closed loop of
    ``loop_steps`` steps (the ego follows its first control; participants at constant
    velocity); scene i on a road of type ``roads[(first + i) % len(roads)]`` (``first``: the
    chunk's first scene in a campaign, so every road type is drawn in turn across chunks)."""
    for road_type in roads:
        check.one_of("fuzz_planner roads", road_type, ROAD_TYPES)
    parameters = controller_parameters().replace(qp_solver=qp_solver)
    planner = Planner(parameters, backend=backend)
    tallies = {road_type: Tally() for road_type in roads}
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0xF022]))
    for index in range(scenes):
        road_type = roads[(first + index) % len(roads)]
        tally = tallies[road_type]
        try:  # drawing the scene too: a road the library refuses to build from valid points is a defect
            scene = random_scene(rng, planner.vehicle, road_type)
            ego, participants, road, braking, desired = (scene.ego, scene.participants, scene.road, scene.braking,
                                                         scene.desired)
            planner.reset()
            for step in range(1 + loop_steps):
                if step and not _on_the_road(ego, road):
                    # An ego drawn beside the road at any heading (up to 60 m/s, 3 m off) can
                    # leave the planner's domain within the loop (OFF_ROAD_LANES widths beyond
                    # the edge), where step refuses it by contract: the loop ends, counted.
                    tally.left_road += 1
                    break
                applied = planner._applied(ego)
                plan = planner.step(ego, participants, road, braking=braking, desired_speed=desired)
                _check(plan, ego, participants, planner, applied, tally, (seed, index, road_type, step), road)
                if not np.all(np.isfinite(plan.controls)):
                    break
                x, y, heading, speed = planner.model.step(np.array([ego.x, ego.y, ego.heading, ego.speed]),
                                                           plan.controls[0])
                # the plant's actuator state half the time, the planner's own memory otherwise
                given = index % 2 == 0
                ego = EgoState(x=x, y=y, heading=heading, speed=min(max(speed, 0.0), 100.0), vehicle="sedan",
                               acceleration=float(plan.controls[0][0]) if given else None,
                               steering=float(plan.controls[0][1]) if given else None)
                participants = [_advance(p, parameters.dt) for p in participants]
        except Exception as error:  # the defect this campaign exists to find
            tally.steps += 1
            tally.exceptions[f"{type(error).__name__}: {str(error)[:80]}"] += 1
            tally.examples.append((seed, index, road_type, "exception", f"{type(error).__name__}: {error}"[:200]))
        if progress is not None:
            progress(1)
    total = Tally()
    for road_type in roads:
        total.merge(tallies[road_type])
    total.by_road = tallies
    return total


def _on_the_road(ego: EgoState, road: Road) -> bool:
    """Is ``ego`` within the planner's domain on ``road`` (:func:`check_on_road`)?"""
    try:
        check_on_road(Traffic(ego, (), road))
    except ValueError:
        return False
    return True


def _advance(p: Participant, dt: float) -> Participant:
    return Participant(kind=p.kind, x=p.x + p.speed * math.cos(p.heading) * dt,
                       y=p.y + p.speed * math.sin(p.heading) * dt, heading=p.heading, speed=p.speed,
                       acceleration=p.acceleration, length=p.length, width=p.width, mass=p.mass, id=p.id)


# --- injected solver faults -------------------------------------------------------------
FAULTS = ("raise", "nan", "garbage", "shape", "slow")


class _FaultySolver:
    """A solver whose ``solve`` fails in one way, delegating everything else."""

    def __init__(self, solver, fault: str, rng: np.random.Generator, delay: float):
        self._solver, self._fault, self._rng, self._delay = solver, fault, rng, delay

    def __getattr__(self, name):
        return getattr(self._solver, name)

    def solve(self, z, p, bounds, iterations=1, deadline=None):
        if self._fault == "raise":
            raise RuntimeError("injected solver fault")
        if self._fault == "slow":
            time.sleep(self._delay)
            return self._solver.solve(z, p, bounds, iterations, deadline)
        if self._fault == "nan":
            return SolverResult(np.full_like(z, np.nan), "ok", "injected NaN", 1, 0.0)
        if self._fault == "garbage":
            return SolverResult(self._rng.normal(0.0, 1e3, z.shape), "ok", "injected garbage", 1, 0.0)
        return SolverResult(np.zeros(len(z) // 2), "ok", "injected wrong shape", 1, 0.0)  # "shape"


def fuzz_faults(scenes: int, seed: int = 0, faults=FAULTS, deadline: float = 0.02) -> dict[str, Tally]:
    """For each fault, ``scenes`` random scenes stepped with the fault injected and then
    once more without it; a tally per fault (plus ``recovered``: steps after the fault
    that were ``ok`` again, out of those that were ``ok`` on a fault-free planner)."""
    out = {}
    for fault in faults:
        rng = np.random.default_rng(np.random.SeedSequence([seed, 0xFA17, FAULTS.index(fault)]))
        planner = Planner(deadline=deadline if fault == "slow" else None)
        reference = Planner()
        originals = dict(planner._problems)
        faulty = {key: (problem, _FaultySolver(solver, fault, rng, 2 * deadline))
                  for key, (problem, solver) in originals.items()}
        tally = Tally()
        tally.statuses["recovered"] = 0
        tally.statuses["recoverable"] = 0
        for index in range(scenes):
            scene = random_scene(rng, planner.vehicle, ROAD_TYPES[index % len(ROAD_TYPES)])
            ego, participants, road, braking, desired = (scene.ego, scene.participants, scene.road, scene.braking,
                                                         scene.desired)
            planner.reset()
            reference.reset()
            try:
                planner._problems = faulty
                applied = planner._applied(ego)
                plan = planner.step(ego, participants, road, braking=braking, desired_speed=desired)
                _check(plan, ego, participants, planner, applied, tally, (seed, index, fault), road)
                if plan.status == "ok":  # a fault may never pass for a sound solve
                    tally.exceptions["fault reported ok"] += 1
                planner._problems = originals
                planner.reset()
                budget, planner.deadline = planner.deadline, None  # recovery is judged by no clock
                try:
                    again = planner.step(ego, participants, road, braking=braking, desired_speed=desired)
                finally:
                    planner.deadline = budget
                fresh = reference.step(ego, participants, road, braking=braking, desired_speed=desired)
                if fresh.status == "ok":
                    tally.statuses["recoverable"] += 1
                    tally.statuses["recovered"] += again.status == "ok"
            except Exception as error:
                tally.exceptions[f"{type(error).__name__}: {str(error)[:80]}"] += 1
            finally:
                planner._problems = originals
        out[fault] = tally
    return out


# --- mutated scenario files -------------------------------------------------------------
_VALUES = ("1e308", "-1e308", "0", "-1", "1e18", "nan", "inf", "-inf", '"5"', "true", "[1]", "{}", '"x"', "1000000",
           "0.01", "[]", "[[1, 2]]", '"constant"', '"lane_change"', "3")


def mutate(text: str, rng: np.random.Generator) -> bytes:
    """One random mutation (or a few) of a scenario file's text."""
    lines = text.splitlines()
    for _ in range(int(rng.integers(1, 4))):
        if not lines:
            break
        i = int(rng.integers(len(lines)))
        roll = rng.random()
        if roll < 0.45 and "=" in lines[i]:
            key = lines[i].split("=", 1)[0]
            lines[i] = f"{key}= {rng.choice(_VALUES)}"
        elif roll < 0.55:
            del lines[i]
        elif roll < 0.62:
            lines.insert(i, lines[i])  # a duplicate key or table
        elif roll < 0.7:
            lines[i] = re.sub(r"\d+(\.\d+)?", lambda m: str(rng.choice(_VALUES[:8] + ("1e6", "-0.0"))), lines[i])
        elif roll < 0.76:
            lines.insert(i, rng.choice(["[family]", "[road]", "[[participants]]", "[participants.behaviour]",
                                        "[family.ranges]", "variations = 1e18", '"ego.speed_kmh" = [1]']))
        elif roll < 0.82:
            lines[i] = lines[i][: int(rng.integers(len(lines[i]) + 1))]  # truncated line
        elif roll < 0.88:
            lines.insert(i, f"participants.{int(rng.integers(0, 3))}.x = {rng.choice(_VALUES)}")
        else:
            lines = lines[: i + 1]  # truncated file
    data = "\n".join(lines).encode()
    if rng.random() < 0.03:  # bytes that are not text
        at = int(rng.integers(len(data) + 1))
        data = data[:at] + bytes(rng.integers(0, 256, 16).tolist()) + data[at:]
    return data


class _Hang(Exception):
    pass


def _alarm(signum, frame):
    raise _Hang()


def check_scenario_file(path: Path, time_limit: float = 10.0) -> str:
    """"ok" (loads, and a short run works), "error" (one ScenarioError naming the
    file), "unnamed" (a ScenarioError without the file's name), "crash: ..." or "hang"."""
    from dataclasses import replace

    from ..bench.families import load_family
    from ..sim import CruiseController, ScenarioError, load_scenario, metrics, simulate

    timed = hasattr(signal, "setitimer")  # not on Windows: no hang detection there
    if timed:
        previous = signal.signal(signal.SIGALRM, _alarm)
        signal.setitimer(signal.ITIMER_REAL, time_limit)
    try:
        scenario = load_scenario(path)
        load_family(path)
        short = replace(scenario, duration=min(scenario.duration, 20 * scenario.dt))
        metrics(short, simulate(short, CruiseController(scenario.ego.vehicle), monitor=False).log)
        return "ok"
    except ScenarioError as error:
        return "error" if str(error).startswith(path.name) else f"unnamed: {error}"[:200]
    except _Hang:
        return "hang"
    except Exception as error:  # the defect this campaign exists to find
        return f"crash: {type(error).__name__}: {error}"[:200]
    finally:
        if timed:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            signal.signal(signal.SIGALRM, previous)


def fuzz_scenarios(mutations: int, seed: int = 0, progress=None) -> Counter:
    """``mutations`` mutated copies of the shipped scenario files, each checked; the
    counter's keys are the outcomes of :func:`check_scenario_file`."""
    sources = sorted(data_dir("scenarios").glob("*.toml"))
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x5CE]))
    outcomes: Counter = Counter()
    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder)
        (root / "data").symlink_to(data_dir("scenarios") / "data")  # the replays' CSV files
        for n in range(mutations):
            source = sources[int(rng.integers(len(sources)))]
            path = root / f"mutant_{n}.toml"
            path.write_bytes(mutate(source.read_text(), rng))
            outcome = check_scenario_file(path)
            outcomes["error" if outcome == "error" else "ok" if outcome == "ok" else outcome] += 1
            path.unlink()
            if progress is not None:
                progress(1)
    return outcomes


# --- the command ------------------------------------------------------------------------
def _planner_chunk(args) -> Tally:
    scenes, seed, backend, loop_steps, qp_solver, first = args
    return fuzz_planner(scenes, seed, backend, loop_steps, qp_solver, first=first)


def _scenario_chunk(args) -> Counter:
    mutations, seed = args
    return fuzz_scenarios(mutations, seed)


def _mapped(function, chunks, jobs: int):
    """``function`` over ``chunks``, in order: in this process, or in ``jobs`` workers."""
    if jobs == 1:
        yield from map(function, chunks)
        return
    with ProcessPoolExecutor(jobs) as pool:
        yield from pool.map(function, chunks)


def campaign(steps: int, mutations: int, fault_scenes: int, seed: int = 0, solver: tuple[str, str] = ("rti", "hpipm"),
             jobs: int = 1, loop_steps: int = 5, progress=None) -> dict:
    """The whole campaign; ``steps`` planner steps in all (isolated and closed-loop);
    ``solver`` is the planner's (backend, QP solver)."""
    backend, qp_solver = solver
    scenes = max(1, math.ceil(steps / (1 + loop_steps)))
    jobs = max(1, jobs)
    chunks = [(len(part), seed * 1000 + i, backend, loop_steps, qp_solver, int(part[0]))
              for i, part in enumerate(np.array_split(np.arange(scenes), jobs * 4)) if len(part)]
    started = time.perf_counter()
    planner_tally = Tally()
    for tally in _mapped(_planner_chunk, chunks, jobs):
        planner_tally.merge(tally)
        if progress is not None:
            progress(f"planner: {planner_tally.steps} steps")
    planner_time = time.perf_counter() - started
    faults = fuzz_faults(fault_scenes, seed) if fault_scenes else {}
    if progress is not None and faults:
        progress("faults: done")
    outcomes: Counter = Counter()
    parts = [(len(p), seed * 1000 + i) for i, p in enumerate(np.array_split(np.arange(mutations), jobs * 4))
             if len(p)]
    for counter in _mapped(_scenario_chunk, parts, jobs):
        outcomes.update(counter)
    if progress is not None and mutations:
        progress(f"scenario files: {sum(outcomes.values())} mutants")
    bad_files = {k: v for k, v in outcomes.items() if k not in ("ok", "error")}
    return {"seed": seed, "backend": backend, "qp_solver": qp_solver, "planner": planner_tally.as_dict(),
            "planner_wall_s": planner_time, "faults": {k: v.as_dict() for k, v in faults.items()},
            "scenario_files": dict(outcomes), "scenario_file_defects": sum(bad_files.values()),
            "defects": planner_tally.defects + sum(t.defects for t in faults.values()) + sum(bad_files.values()),
            "cpus": os.cpu_count()}
