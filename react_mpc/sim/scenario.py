"""Scenario files: a validated, human-editable TOML description of one closed-loop case.

The format is documented in ``scenarios/README.md``. Loading checks every key and value
and reports a problem as ``<file>: <key>: <reason>``; a loaded :class:`Scenario` is
immutable and knows nothing of controllers.
"""

from __future__ import annotations

import codecs
import logging
import math
import tomllib
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..params import PARTICIPANT_KINDS, participant_type, vehicle_parameters
from ..resources import data_dir
from .._files import MAX_STEM, stem_problem
from .._repr import num as _num, plural as _plural, summary as _summary, text as _text
from ..lanes import ReferencePath
from ..scene import (MARKINGS, MAX_ACCELERATION, MAX_BODY_SIZE, MAX_COORDINATE, MAX_LANE_WIDTH, MAX_MASS, MAX_SPEED,
                     MIN_LANE_WIDTH, MIN_MASS, EgoState, Participant, Road)
from .geometry import SAME_POINT, corners, distinct_points, overlap

_log = logging.getLogger(__name__)

KMH = 1 / 3.6
BEHAVIOURS = ("constant", "speed_change", "lane_change", "path", "idm", "replay", "lane")
ROAD_TYPES = ("straight", "curved", "intersection")
ROUTES = ("straight", "left", "right")

#: What a scenario file may ask for, checked before any work is done (scenarios/README.md):
#: beyond these a value has no meaning for a road vehicle, or the run would not end.
LIMITS = {
    "file_bytes": 10_000_000,  # a scenario file, and a replay CSV
    "duration": 3600.0,  # [s]
    "steps": 100_000,  # duration / dt
    "dt": 1.0,  # [s]
    "lanes": 64,
    "lane_width": MAX_LANE_WIDTH,  # [m], and at least MIN_LANE_WIDTH (the API's bounds, react_mpc/scene.py)
    "participants": 1000,
    "coordinate": MAX_COORDINATE,  # |x|, |y| [m]
    "speed_kmh": MAX_SPEED / KMH,  # every speed, desired and target speed [km/h]
    "accel": MAX_ACCELERATION,  # [m/s²]
    "size": MAX_BODY_SIZE,  # length, width [m]
    "mass": MAX_MASS,  # [kg], and at least MIN_MASS (the API's bounds, react_mpc/scene.py)
    "time": 3600.0,  # behaviour times [s]
    "turn_radius_min": 1.0,  # [m], as a curved road's |radius|
    "distance": 10_000.0,  # lateral offsets, trigger gaps [m]
    "waypoints": 10_000,
    "replay_rows": 1_000_000,
    "name": MAX_STEM,  # characters; the name is a file stem (react_mpc/_files.py::stem_problem)
}


class ScenarioError(ValueError):
    """A scenario file that cannot be used: names the file, the key and the reason."""


_MISSING = object()


class _Table:
    """Typed access to one TOML table that remembers which keys were read."""

    def __init__(self, data: Any, file: str, where: str):
        self.file, self.where = file, where
        if not isinstance(data, dict):
            self.fail("", f"must be a table, got {data!r}")
        self.data, self.used = data, set()

    def fail(self, key: str, reason: str):
        name = f"{self.where}.{key}" if self.where and key else (self.where or key)
        raise ScenarioError(f"{self.file}: {name}: {reason}")

    def _get(self, key, default):
        self.used.add(key)
        if key in self.data:
            return self.data[key]
        if default is _MISSING:
            self.fail(key, "missing")
        return default

    def number(self, key: str, default: Any = _MISSING, *, minimum: float | None = None,
               positive: bool = False, maximum: float | None = None) -> float:
        """A finite number; ``maximum`` bounds it above (and, with no ``minimum`` and not
        ``positive``, |value|): the limits of :data:`LIMITS`."""
        value = self._get(key, default)
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            self.fail(key, f"must be a finite number, got {value!r}")
        if positive and value <= 0:
            self.fail(key, f"must be > 0, got {value!r}")
        if minimum is not None and value < minimum:
            self.fail(key, f"must be >= {minimum}, got {value!r}")
        if maximum is not None:
            symmetric = minimum is None and not positive
            if (abs(value) if symmetric else value) > maximum:
                bound = f"in [-{maximum:g}, {maximum:g}]" if symmetric else f"<= {maximum:g}"
                self.fail(key, f"must be {bound}, got {value!r}")
        return float(value)

    def integer(self, key: str, default: Any = _MISSING, *, minimum: int = 0, maximum: int | None = None) -> int:
        value = self._get(key, default)
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            self.fail(key, f"must be an integer >= {minimum}, got {value!r}")
        if maximum is not None and value > maximum:
            self.fail(key, f"must be an integer <= {maximum}, got {value!r}")
        return value

    def string(self, key: str, default: Any = _MISSING, choices: tuple[str, ...] | None = None) -> str:
        value = self._get(key, default)
        if value is None:
            return None
        if not isinstance(value, str):
            self.fail(key, f"must be a string, got {value!r}")
        if choices is not None and value not in choices:
            self.fail(key, f"must be one of {', '.join(choices)}; got {value!r}")
        return value

    def boolean(self, key: str, default: Any = _MISSING) -> bool:
        value = self._get(key, default)
        if not isinstance(value, bool):
            self.fail(key, f"must be true or false, got {value!r}")
        return value

    def table(self, key: str, default: Any = _MISSING) -> "_Table":
        value = self._get(key, default)
        where = f"{self.where}.{key}" if self.where else key
        return _Table(value, self.file, where)

    def points(self, key: str) -> tuple[tuple[float, float], ...]:
        value = self._get(key, _MISSING)
        if isinstance(value, list) and len(value) > LIMITS["waypoints"]:
            self.fail(key, f"must hold at most {LIMITS['waypoints']} points, got {len(value)}")
        ok = isinstance(value, list) and len(value) >= 2 and all(
            isinstance(p, list) and len(p) == 2 and all(
                isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) for c in p)
            for p in value)
        if not ok:
            self.fail(key, f"must be a list of at least two [x, y] points, got {value!r}")
        return tuple((float(p[0]), float(p[1])) for p in value)

    def done(self) -> None:
        unknown = set(self.data) - self.used
        if unknown:
            self.fail(sorted(unknown)[0], f"unknown key (known here: {', '.join(sorted(self.used))})")


@dataclass(frozen=True)
class RoadSpec:
    """The roads of a scenario. ``road`` is the ego's: what the planner and REACT see —
    on a turn at an intersection, its route, whose lanes follow the turn from the
    approach road's lanes to the crossing road's."""

    kind: str  # "straight", "curved" or "intersection"
    road: Road  # the ego's road or route (what the planner and REACT see)
    crossing: Road | None = None  # the crossing road of an intersection (drawn; participants use it)
    approach: Road | None = None  # the road the ego arrives on, when its route turns off it
    route: str = "straight"  # through an intersection: "straight", "left" or "right"

    @property
    def roads(self) -> tuple[Road, ...]:
        """Every road of the scene, the ego's first (what a figure draws)."""
        return tuple(road for road in (self.road, self.approach, self.crossing) if road is not None)

    @_summary
    def __repr__(self) -> str:
        crossing = "" if self.crossing is None else f", crossing {_lanes(self.crossing)}"
        route = "" if self.route == "straight" else f", turning {self.route}"
        curved = "" if self.road.is_straight or self.route != "straight" else ", curved"
        return f"RoadSpec({self.kind!r}, {_lanes(self.road)}{curved}{crossing}{route})"


def _lanes(road: Road) -> str:
    """"2 lanes × 3.5 m" (or the range of widths) of a road, for the reprs."""
    widths = sorted({lane.width for lane in road.lanes})
    width = f"{widths[0]:g} m" if len(widths) == 1 else f"{widths[0]:g}–{widths[-1]:g} m"
    return f"{_plural(len(road.lanes), 'lane')} × {width}"


#: Unit and scale of each behaviour parameter in the reprs (speeds are stored in m/s, shown in km/h).
_BEHAVIOUR_UNITS = {"at": ("s", 1.0), "trigger_gap": ("m", 1.0), "target": ("km/h", 3.6), "accel": ("m/s²", 1.0),
                    "duration": ("s", 1.0), "lateral": ("m", 1.0), "desired": ("km/h", 3.6)}


def _behaviour_value(key: str, value) -> str:
    if key in _BEHAVIOUR_UNITS and isinstance(value, (int, float)) and not isinstance(value, bool):
        unit, scale = _BEHAVIOUR_UNITS[key]
        return f"{key}={value * scale:.3g} {unit}"
    if key == "waypoints" and isinstance(value, (tuple, list)) and value:
        (x0, y0), (x1, y1) = value[0], value[-1]
        return f"{_plural(len(value), 'waypoint')} ({x0:g}, {y0:g}) → ({x1:g}, {y1:g}) m"
    if key == "trajectory" and isinstance(value, dict):
        times = np.asarray(value.get("time", ()), float)
        span = f", t = {times[0]:g}…{times[-1]:g} s" if times.size else ""
        return f"trajectory of {_plural(times.size, 'sample')}{span} ({', '.join(value)})"
    if isinstance(value, np.ndarray):
        return f"{key}=<array {'×'.join(map(str, value.shape))}>"
    text = repr(value)
    return f"{key}={text if len(text) <= 40 else text[:39] + '…'}"


@dataclass(frozen=True)
class Behaviour:
    """How a participant moves; ``params`` are the validated keys of its behaviour table."""

    type: str
    params: dict = field(default_factory=dict)

    @_summary
    def __repr__(self) -> str:
        """The parameters with their units; a replay's trajectory and a path's waypoints summarised."""
        items = [_behaviour_value(key, value) for key, value in self.params.items() if value is not None]
        return f"Behaviour({', '.join([repr(self.type)] + items)})"


@dataclass(frozen=True)
class ParticipantSpec:
    initial: Participant
    behaviour: Behaviour

    @_summary
    def __repr__(self) -> str:
        p = self.initial
        return (f"ParticipantSpec({p.label} at ({p.x:.1f}, {p.y:.1f}) m heading {math.degrees(p.heading):.0f}° "
                f"{p.speed * 3.6:.1f} km/h, {self.behaviour!r})")


@dataclass(frozen=True)
class Annotations:
    hazardous: bool  # is there a hazard to warn about at all?
    t_f: float | None  # when the hazard-creating event starts [s] (None: not hazardous)
    reaction_allowance: float  # a warning must come this long before the point of no return [s]


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    file: str
    duration: float  # [s]
    dt: float  # [s]
    road: RoadSpec
    ego: EgoState
    desired_speed: float  # [m/s]
    participants: tuple[ParticipantSpec, ...]
    annotations: Annotations

    @property
    def steps(self) -> int:
        return int(round(self.duration / self.dt))

    @_summary
    def __repr__(self) -> str:
        """Name, duration, road, ego, the participants (the first few) and the annotations."""
        road = self.road
        road_text = f"{road.kind}, {_lanes(road.road)}"
        if road.crossing is not None:
            road_text += f" + crossing {_lanes(road.crossing)}"
        ego = self.ego
        shown = ", ".join(f"{spec.initial.label} ({spec.behaviour.type})" for spec in self.participants[:4])
        more = len(self.participants) - 4
        others = _plural(len(self.participants), "participant") + (f": {shown}" if shown else "")
        if more > 0:
            others += f", … {more} more"
        notes = self.annotations
        if notes.hazardous:
            hazard = (f"hazardous from t_f={_num(notes.t_f, 'g')} s, "
                      f"reaction allowance {_num(notes.reaction_allowance, 'g')} s")
        else:
            hazard = "not hazardous"
        description = f",\n  {_text(self.description, 150)}" if self.description else ""
        return (f"Scenario({self.name!r}, {_num(self.duration, 'g')} s at dt={_num(self.dt, 'g')} s "
                f"({self.steps} steps), road: {road_text}, ego: {ego.vehicle} at {ego.speed * 3.6:.1f} km/h "
                f"(desired {self.desired_speed * 3.6:.1f} km/h),\n"
                f"  {others}; {hazard}{description})")


def _road(table: _Table) -> RoadSpec:
    kind = table.string("type", choices=ROAD_TYPES)
    lanes = table.integer("lanes", minimum=1, maximum=LIMITS["lanes"])
    width = table.number("lane_width", 3.5, minimum=MIN_LANE_WIDTH, maximum=LIMITS["lane_width"])
    inner = table.string("inner", "dashed", choices=MARKINGS)
    edges = table.string("edges", "solid", choices=MARKINGS)
    road = Road.straight(lanes=lanes, lane_width=width, inner=inner, edges=edges)
    if kind == "curved":
        path = _pieces(table)
        try:
            road = Road(lanes=road.lanes, path=path)
        except ValueError as error:
            table.fail("pieces", str(error))
        table.done()
        return RoadSpec(kind, road)
    crossing, approach, route = None, None, "straight"
    if kind == "intersection":
        at = table.number("crossing_x", 0.0, maximum=LIMITS["coordinate"])
        crossing_lanes = table.integer("crossing_lanes", 2, minimum=1, maximum=LIMITS["lanes"])
        # The crossing road runs north through x = crossing_x, its lane 0 east of that line.
        crossing = Road.straight(lanes=crossing_lanes, lane_width=width, inner=inner, edges=edges,
                                 origin=(at + width / 2, 0.0), heading=math.pi / 2)
        route = table.string("route", "straight", choices=ROUTES)
        if route != "straight":
            approach = road
            road = _turn(table, road, crossing, route, at, width)
    table.done()
    return RoadSpec(kind, road, crossing, approach, route)


def _pieces(table: _Table) -> ReferencePath:
    """The reference path of a curved road: its start pose and [[road.pieces]] of a
    ``length`` each, straight or, with a signed ``radius`` (positive: turning left), an arc."""
    start = table._get("start", [0.0, 0.0])
    if not (isinstance(start, list) and len(start) == 2 and all(
            isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c)
            and abs(c) <= LIMITS["coordinate"] for c in start)):
        table.fail("start", f"must be [x, y] in metres, got {start!r}")
    heading = math.radians(table.number("heading_deg", 0.0, maximum=3600.0))
    raw = table._get("pieces", _MISSING)
    if not isinstance(raw, list) or not raw or len(raw) > LIMITS["waypoints"]:
        table.fail("pieces", f"must be an array of 1 to {LIMITS['waypoints']} tables [[road.pieces]], got {raw!r}")
    pieces = []
    for i, entry in enumerate(raw):
        piece = _Table(entry, table.file, f"{table.where}.pieces[{i}]")
        length = piece.number("length", positive=True, maximum=LIMITS["distance"])
        radius = piece.number("radius", None, maximum=1e6)
        if radius is not None and abs(radius) < 1.0:
            piece.fail("radius", f"must be at least 1 m in magnitude (positive turns left), got {radius!r}")
        piece.done()
        pieces.append((length, 0.0 if radius is None else 1.0 / radius))
    try:
        return ReferencePath.from_pieces((float(start[0]), float(start[1])), heading, pieces)
    except ValueError as error:  # a piece's end beyond the coordinate limit
        table.fail("pieces", str(error))


#: How far before the crossing a turn's route starts, and how far past it it runs [m].
_ROUTE_APPROACH, _ROUTE_EXIT = 500.0, 500.0


def _turn(table: _Table, approach: Road, crossing: Road, route: str, at: float, width: float) -> Road:
    """The ego's route through the crossing: along lane 0 of its road, a quarter circle of
    ``turn_radius``, and on along the crossing road's lane of its direction (left: lane 0,
    northbound; right: the outermost lane, southbound) — the approach road's lanes carried
    round the turn, so the lanes beside the ego stay the lanes beside it."""
    default = 10.0 if route == "left" else 6.0
    radius = table.number("turn_radius", default, minimum=LIMITS["turn_radius_min"], maximum=100.0)
    left = route == "left"
    # Lane i of the northbound crossing road is offset_i to its left, west: x = x0 − offset_i.
    exit_x = crossing.origin[0] - (crossing.lanes[0].offset if left else crossing.lanes[-1].offset)
    arc_start = exit_x - radius  # either way the quarter circle ends radius metres further east
    try:  # the route's own checks (its lanes round the turn) are the turn radius's
        path = ReferencePath.from_pieces((arc_start - _ROUTE_APPROACH, 0.0), 0.0,
                                         [(_ROUTE_APPROACH, 0.0),
                                          (radius * math.pi / 2, (1.0 if left else -1.0) / radius), (_ROUTE_EXIT, 0.0)])
        return Road(lanes=approach.lanes, path=path)
    except ValueError as error:
        table.fail("turn_radius", f"{radius:g} m gives no route: {error}")


def _pose(table: _Table, road: Road) -> dict:
    """x, y, heading, speed (and the body) of a [ego] or [[participants]] table: in the
    world (``x``, ``y``, ``heading_deg`` from the x axis) or in the road's lane frame (``s``
    along the road, ``d`` to its left, ``heading_deg`` from the road's direction there) —
    the natural way to place a car in a lane of a curved road."""
    c = LIMITS["coordinate"]
    if "s" in table.data or "d" in table.data:
        if "x" in table.data or "y" in table.data:
            table.fail("x" if "x" in table.data else "y",
                       "give a position as x, y (world) or as s, d (lane frame), not both")
        s, d = table.number("s", maximum=c), table.number("d", 0.0, maximum=c)
        x, y = (float(v) for v in road.from_frame(s, d))
        if not (abs(x) <= c and abs(y) <= c):
            table.fail("s", f"the lane-frame position ({s:g}, {d:g}) is at ({x:g}, {y:g}), beyond ±{c:g} m")
        heading = float(road.heading_along(s)) + math.radians(table.number("heading_deg", 0.0, maximum=3600.0))
    else:
        x, y = table.number("x", maximum=c), table.number("y", maximum=c)
        heading = math.radians(table.number("heading_deg", 0.0, maximum=3600.0))
    pose = dict(x=x, y=y, heading=heading, speed=table.number("speed_kmh", minimum=0.0, maximum=LIMITS["speed_kmh"]) * KMH)
    for key, low, high in (("length", None, LIMITS["size"]), ("width", None, LIMITS["size"]),
                           ("mass", MIN_MASS, LIMITS["mass"])):
        value = table.number(key, None, positive=True, minimum=low, maximum=high)
        if value is not None:
            pose[key] = value
    return pose


def _behaviour(table: _Table, base: Path) -> Behaviour:
    kind = table.string("type", choices=BEHAVIOURS)
    p: dict[str, Any] = {}
    time, distance, accel, speed = LIMITS["time"], LIMITS["distance"], LIMITS["accel"], LIMITS["speed_kmh"]
    if kind == "speed_change":
        p["at"] = table.number("at", None, minimum=0.0, maximum=time)
        p["trigger_gap"] = table.number("trigger_gap", None, positive=True, maximum=distance)
        if (p["at"] is None) == (p["trigger_gap"] is None):
            table.fail("at", "give exactly one of 'at' [s] or 'trigger_gap' [m]")
        p["target"] = table.number("target_kmh", minimum=0.0, maximum=speed) * KMH
        p["accel"] = table.number("accel", positive=True, maximum=accel)
    elif kind == "lane_change":
        p["at"] = table.number("at", minimum=0.0, maximum=time)
        p["duration"] = table.number("duration", positive=True, maximum=time)
        p["lateral"] = table.number("lateral", maximum=distance)
        target = table.number("target_kmh", None, minimum=0.0, maximum=speed)
        p["target"] = None if target is None else target * KMH
        p["accel"] = table.number("accel", 1.0, positive=True, maximum=accel)
    elif kind == "lane":  # along the ego's road, on curves too; an optional lane and speed change
        p["at"] = table.number("at", 0.0, minimum=0.0, maximum=time)
        p["duration"] = table.number("duration", 4.0, positive=True, maximum=time)
        p["lateral"] = table.number("lateral", 0.0, maximum=distance)
        target = table.number("target_kmh", None, minimum=0.0, maximum=speed)
        p["target"] = None if target is None else target * KMH
        p["accel"] = table.number("accel", 1.0, positive=True, maximum=accel)
    elif kind == "path":
        p["waypoints"] = table.points("waypoints")
    elif kind == "idm":
        p["leader"] = table.string("leader")
        desired = table.number("desired_kmh", None, minimum=0.0, maximum=speed)
        p["desired"] = None if desired is None else desired * KMH
    elif kind == "replay":
        name = table.string("csv")
        csv = base / name
        try:  # a name the system cannot take (too long, a NUL byte) is the file's mistake too
            found = "\0" not in name and csv.is_file()
            size = csv.stat().st_size if found else 0
        except OSError as error:
            table.fail("csv", f"cannot read {_text(name)}: {error.strerror or error}")
        if not found:
            table.fail("csv", f"no such file {_text(str(csv), 200)}")
        if size > LIMITS["file_bytes"]:
            table.fail("csv", f"{csv.name} is larger than {LIMITS['file_bytes']} bytes")
        columns = table.table("columns")
        names = {k: columns.string(k) for k in ("time", "position", "speed")}
        names["accel"] = columns.string("accel", None)
        columns.done()
        p["trajectory"] = _read_replay(csv, names, table)
    table.done()
    return Behaviour(kind, p)


def _read_replay(path: Path, names: dict, table: _Table) -> dict:
    """Columns of a recorded trajectory (comma-separated with a header row)."""
    try:
        with path.open(encoding="utf-8") as handle:
            header = [name.strip() for name in handle.readline().strip().split(",")]
            with warnings.catch_warnings():  # no data is reported below, as an error
                warnings.simplefilter("ignore", UserWarning)
                rows = np.loadtxt(handle, delimiter=",", ndmin=2, max_rows=LIMITS["replay_rows"] + 1)
    except (UnicodeDecodeError, ValueError) as error:  # text that is not numbers, bytes that are not text
        table.fail("csv", f"{path.name} is not a comma-separated table of numbers with a header row: {error}")
    if rows.shape[0] < 2:
        table.fail("csv", f"{path.name} needs at least two rows of data, got {rows.shape[0]}")
    if rows.shape[0] > LIMITS["replay_rows"]:
        table.fail("csv", f"{path.name} has more than {LIMITS['replay_rows']} rows")
    if rows.shape[1] != len(header):
        table.fail("csv", f"{path.name} has {len(header)} header names but {rows.shape[1]} columns of data")
    out = {}
    for key, column in names.items():
        if column is None:
            continue
        if column not in header:
            table.fail(f"columns.{key}", f"{path.name} has no column {column!r} (it has {', '.join(header)})")
        values = rows[:, header.index(column)]
        if not np.all(np.isfinite(values)):
            table.fail(f"columns.{key}", f"{path.name} column {column!r} holds non-finite values")
        out[key] = values
    if np.any(np.diff(out["time"]) <= 0):
        table.fail("columns.time", f"{path.name} times must increase")
    return out


def load_scenario(source: str | Path) -> Scenario:
    """Load a scenario by name (a file of ``scenarios/``) or by path."""
    data, path = read_scenario_file(source)
    data.pop("family", None)  # variation ranges for the benchmark (react_mpc.bench.families)
    scenario = scenario_from_data(data, path)
    if scenario.name != path.stem:  # allowed, but outputs and results go by the name
        _log.warning("%s: name = %r differs from the file name; outputs and results are named %r", path,
                     scenario.name, scenario.name)
    return scenario


def read_scenario_file(source: str | Path) -> tuple[dict, Path]:
    """The raw TOML table of a scenario (by name or path) and its path."""
    path = Path(source)
    if path.suffix != ".toml":
        if path.is_file():
            raise ScenarioError(f"{source}: a scenario file must be a .toml file")
        path = data_dir("scenarios") / f"{source}.toml"
    if not path.is_file():
        raise ScenarioError(f"{source}: no such scenario file (shipped: {', '.join(list_scenarios())})")
    if path.stat().st_size > LIMITS["file_bytes"]:
        raise ScenarioError(f"{path.name}: larger than {LIMITS['file_bytes']} bytes")
    try:
        raw = path.read_bytes()
        # A byte-order mark (Windows editors write one) is no TOML statement; the text after it is read.
        return tomllib.loads(raw.removeprefix(codecs.BOM_UTF8).decode("utf-8")), path
    except tomllib.TOMLDecodeError as error:
        raise ScenarioError(f"{path.name}: not valid TOML: {error}") from None
    except UnicodeDecodeError as error:
        raise ScenarioError(f"{path.name}: not valid TOML (not UTF-8 text: {error.reason} at byte {error.start})") \
            from None


def scenario_from_data(data: dict, path: Path) -> Scenario:
    """Validate a scenario table (as read from ``path``, which names it in errors and
    anchors relative file references). Every problem is a :class:`ScenarioError` that
    names the file."""
    try:
        return _scenario(data, path)
    except ScenarioError:
        raise
    except (ValueError, TypeError, KeyError, IndexError, OverflowError) as error:  # a data object refused it
        raise ScenarioError(f"{path.name}: {error}") from None


def scenario_name(top: _Table) -> str:
    """The scenario's ``name``: the demo's figures and logs are files of that name, so it
    must be one (``_files.stem_problem``) — refused on loading, before any work."""
    name = top.string("name")
    problem = stem_problem(name)
    if problem is not None:
        top.fail("name", f"names the output files, so it {problem}; got {_text(name)}")
    return name


def _scenario(data: dict, path: Path) -> Scenario:
    file = path.name
    top = _Table(data, file, "")
    name = scenario_name(top)
    description = top.string("description", "")
    duration = top.number("duration", positive=True, maximum=LIMITS["duration"])
    dt = top.number("dt", 0.1, positive=True, maximum=LIMITS["dt"])
    steps = int(round(duration / dt))
    if not 1 <= steps <= LIMITS["steps"]:
        top.fail("duration", f"must be between dt and {LIMITS['steps']} steps of dt = {dt:g} s "
                             f"({duration:g} s is {duration / dt:g} steps)")
    road = _road(top.table("road"))

    ego_table = top.table("ego")
    vehicle = ego_table.string("vehicle", "sedan")
    try:
        vehicle_parameters(vehicle)
    except ValueError as error:
        ego_table.fail("vehicle", str(error))
    pose = _pose(ego_table, road.road)
    desired = ego_table.number("desired_kmh", pose["speed"] / KMH, minimum=0.0, maximum=LIMITS["speed_kmh"]) * KMH
    ego_table.done()
    ego = EgoState(vehicle=vehicle, **pose)

    specs = []
    raw = top._get("participants", [])
    if not isinstance(raw, list):
        top.fail("participants", f"must be an array of tables [[participants]], got {raw!r}")
    if len(raw) > LIMITS["participants"]:
        top.fail("participants", f"must hold at most {LIMITS['participants']} participants, got {len(raw)}")
    ids = set()
    for i, entry in enumerate(raw):
        table = _Table(entry, file, f"participants[{i}]")
        kind = table.string("kind", choices=PARTICIPANT_KINDS)
        ident = table.string("id", str(i + 1))
        if ident in ids or ident == "ego":
            table.fail("id", f"must be unique and not 'ego', got {ident!r}")
        ids.add(ident)
        participant_type(kind)
        pose = _pose(table, road.road)
        behaviour = _behaviour(table.table("behaviour", {"type": "constant"}), path.parent)
        table.done()
        participant = Participant(kind=kind, id=ident, **pose)
        if behaviour.type == "idm" and behaviour.params["leader"] == ident:
            table.fail("behaviour.leader", f"participant {ident!r} cannot follow itself (give another id or 'ego')")
        if behaviour.type == "path" and len(distinct_points([(participant.x, participant.y),
                                                             *behaviour.params["waypoints"]])) < 2:
            table.fail("behaviour.waypoints", f"the path has no length: every waypoint is within {SAME_POINT:g} m of "
                                              f"the participant's position ({participant.x:g}, {participant.y:g})")
        if behaviour.type == "lane":  # it follows the ego's road: it must be driving along it
            off = math.remainder(participant.heading - float(road.road.heading_at(participant.x, participant.y)),
                                 math.pi)
            if abs(off) > math.radians(30.0):
                table.fail("behaviour.type", f"'lane' follows the ego's road, but this participant heads "
                                             f"{math.degrees(off):+.0f}° off its direction (at most ±30°)")
        specs.append(ParticipantSpec(participant, behaviour))
    for i, spec in enumerate(specs):
        if spec.behaviour.type == "idm" and spec.behaviour.params["leader"] not in ids | {"ego"}:
            top.fail(f"participants[{i}].behaviour.leader", f"no participant with id {spec.behaviour.params['leader']!r}")

    notes = top.table("annotations")
    hazardous = notes.boolean("hazardous")
    t_f = notes.number("t_f", None, minimum=0.0, maximum=LIMITS["time"])
    if hazardous and t_f is None:
        notes.fail("t_f", "a hazardous scenario needs the time t_f of the hazard-creating event")
    allowance = notes.number("reaction_allowance", 1.0, minimum=0.0, maximum=LIMITS["time"])
    notes.done()
    top.done()

    bodies = [("ego", corners(ego.x, ego.y, ego.heading, ego.length, ego.width))]
    bodies += [(f"participants[{i}]", corners(s.initial.x, s.initial.y, s.initial.heading, s.initial.length,
                                              s.initial.width)) for i, s in enumerate(specs)]
    # Sweep and prune along x: only bodies whose x extents meet are tested, so a file of
    # many participants along a road loads in near-linear time, not quadratic.
    order = sorted(range(len(bodies)), key=lambda i: float(bodies[i][1][:, 0].min()))
    active: list[int] = []
    for b in order:
        low = float(bodies[b][1][:, 0].min())
        active = [a for a in active if float(bodies[a][1][:, 0].max()) >= low]
        for a in active:
            if overlap(bodies[a][1], bodies[b][1]):
                first, second = sorted((a, b))
                raise ScenarioError(f"{file}: {bodies[second][0]}: initial position overlaps {bodies[first][0]}")
        active.append(b)
    return Scenario(name=name, description=description, file=str(path), duration=duration, dt=dt, road=road,
                    ego=ego, desired_speed=desired, participants=tuple(specs),
                    annotations=Annotations(hazardous, t_f if hazardous else None, allowance))


def list_scenarios() -> list[str]:
    """Names of the shipped scenarios."""
    return sorted(p.stem for p in data_dir("scenarios").glob("*.toml"))
