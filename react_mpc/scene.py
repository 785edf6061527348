"""The data model: ego state, traffic participants and the road.

Plain, validated, immutable objects in SI units (positions [m], heading [rad, from the
x axis, counter-clockwise], speed [m/s], acceleration [m/s^2], mass [kg]). They carry no
planning logic; the risk model and the planner consume them.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from . import _validate as check
from .lanes import MAX_COORDINATE, ReferencePath
from .params import PARTICIPANT_KINDS, participant_type, vehicle_parameters

MARKINGS = ("dashed", "solid", "road_edge")

#: Speeds above this are refused as input errors (360 km/h) [m/s]; it keeps every
#: energy term far from floating-point overflow.
MAX_SPEED = 100.0
#: |acceleration| above this is refused [m/s²]: two g, beyond any tyre's grip.
MAX_ACCELERATION = 20.0
#: |yaw rate| above this is refused [rad/s].
MAX_YAW_RATE = 10.0
#: Roads of more lanes than this are refused.
MAX_LANES = 64
#: Lanes wider than this are refused [m].
MAX_LANE_WIDTH = 20.0
#: Lanes narrower than this are refused [m]: no road user travels in one. The narrowest
#: lanes of real maps are bicycle lanes and sidewalks (CommonRoad's bicycle lanelets, SUMO's
#: 2 m sidewalks, about 1–2 m); the shipped scenarios' lanes are 3.0–3.75 m, highway-env's
#: 4 m. The scenario loader takes its floor from here.
MIN_LANE_WIDTH = 1.0
#: A body's length or width above this is refused [m]: longer than any road vehicle (a
#: road train is about 50 m); the scenario loader's limit too.
MAX_BODY_SIZE = 50.0
#: Masses outside [MIN_MASS, MAX_MASS] are refused [kg], here and by the scenario loader:
#: nothing on a road weighs less than a kilogram or more than a thousand tonnes. Beyond
#: them the kinetic-energy terms under- or overflow (an ego of 1e-300 kg gave non-finite
#: plans, a participant of 1e308 kg a solver error).
MIN_MASS = 1.0
MAX_MASS = 1e6


def _fill_body(obj, owner: str, defaults) -> None:
    """Validate length, width and mass, taking the missing ones from ``defaults``."""
    for name, low, high in (("length", 0.0, MAX_BODY_SIZE), ("width", 0.0, MAX_BODY_SIZE),
                            ("mass", MIN_MASS, MAX_MASS)):
        value = getattr(obj, name)
        if value is None:
            value = getattr(defaults, name)
        else:
            value = check.in_range(f"{owner}.{name}", check.positive(f"{owner}.{name}", value), low, high)
        object.__setattr__(obj, name, value)


@dataclass(frozen=True)
class EgoState:
    """The ego vehicle's state (centre of gravity), with its body and mass.

    ``length``, ``width`` and ``mass`` default to the ``vehicle`` set in
    ``models/vehicles.toml``. ``acceleration`` and ``steering`` are the actuator state in
    force now; left ``None``, a planner continues from its own last command (from zero
    after ``reset()``), and the risk model reads them as zero.
    """

    x: float
    y: float
    heading: float
    speed: float
    acceleration: float | None = None  # [m/s²]
    steering: float | None = None  # front-wheel steering angle [rad]
    vehicle: str = "sedan"
    length: float | None = None
    width: float | None = None
    mass: float | None = None

    def __post_init__(self) -> None:
        for name in ("x", "y"):
            object.__setattr__(self, name, check.bounded(f"EgoState.{name}", getattr(self, name), MAX_COORDINATE))
        object.__setattr__(self, "heading", check.finite("EgoState.heading", self.heading))
        if self.acceleration is not None:
            object.__setattr__(self, "acceleration",
                               check.bounded("EgoState.acceleration", self.acceleration, MAX_ACCELERATION))
        object.__setattr__(self, "speed", check.in_range("EgoState.speed", self.speed, 0.0, MAX_SPEED))
        if not isinstance(self.vehicle, str):
            raise ValueError(f"EgoState.vehicle must be the name of a vehicle set, got {self.vehicle!r}")
        vehicle = vehicle_parameters(self.vehicle)
        if self.steering is not None:  # the wheels cannot turn further than the vehicle's lock
            object.__setattr__(self, "steering", check.bounded("EgoState.steering", self.steering, vehicle.max_steer))
        _fill_body(self, "EgoState", vehicle)

    @property
    def velocity(self) -> np.ndarray:
        """Velocity vector in the world frame [m/s]."""
        return self.speed * np.array([math.cos(self.heading), math.sin(self.heading)])


@dataclass(frozen=True)
class Participant:
    """One other traffic participant; body and mass default from ``models/participants.toml``."""

    kind: str
    x: float
    y: float
    heading: float
    speed: float
    acceleration: float = 0.0
    yaw_rate: float = 0.0  # [rad/s], used by constant-turn-rate prediction
    length: float | None = None
    width: float | None = None
    mass: float | None = None
    id: str | int | None = None

    def __post_init__(self) -> None:
        check.one_of("Participant.kind", self.kind, PARTICIPANT_KINDS)
        for name, bound in (("x", MAX_COORDINATE), ("y", MAX_COORDINATE), ("acceleration", MAX_ACCELERATION),
                            ("yaw_rate", MAX_YAW_RATE)):
            object.__setattr__(self, name, check.bounded(f"Participant.{name}", getattr(self, name), bound))
        object.__setattr__(self, "heading", check.finite("Participant.heading", self.heading))
        object.__setattr__(self, "speed", check.in_range("Participant.speed", self.speed, 0.0, MAX_SPEED))
        _fill_body(self, "Participant", participant_type(self.kind))

    @property
    def severity(self) -> float:
        """λ_j of eq. 4–5, from the participant's type."""
        return participant_type(self.kind).severity

    @property
    def velocity(self) -> np.ndarray:
        """Velocity vector in the world frame [m/s]."""
        return self.speed * np.array([math.cos(self.heading), math.sin(self.heading)])

    @property
    def label(self) -> str:
        """A readable name: the kind and the id ("car B")."""
        name = self.kind.replace("_", " ")
        if self.id is None or str(self.id).replace("_", " ") in name.split(" "):  # no "static obstacle obstacle"
            return name
        return f"{name} {self.id}"


@dataclass(frozen=True)
class Lane:
    """A lane: its centre line's lateral offset d from the road's reference path, width and markings."""

    offset: float  # lateral offset of the centre line from the road's reference path [m]
    width: float  # [m]
    left: str  # marking on the lane's left boundary (one of MARKINGS)
    right: str  # marking on the lane's right boundary

    def __post_init__(self) -> None:
        object.__setattr__(self, "offset", check.bounded("Lane.offset", self.offset, MAX_COORDINATE))
        object.__setattr__(self, "width", check.in_range("Lane.width", self.width, MIN_LANE_WIDTH, MAX_LANE_WIDTH))
        check.one_of("Lane.left", self.left, MARKINGS)
        check.one_of("Lane.right", self.right, MARKINGS)


@dataclass(frozen=True)
class Road:
    """A multi-lane road along a reference path (``react_mpc/lanes.py``).

    Lanes are ordered right to left, contiguous, and parallel to the path at their
    offsets d. The road frame has its s axis along the path and its d axis to the left;
    the outermost boundaries are the road's limits (the ego never plans beyond them). A
    straight road is the path through ``origin`` along ``heading`` (give ``path`` for a
    curved one; ``origin`` and ``heading`` are then its start). Everything above asks a
    road only for its frame and ``boundaries``. Queries keyed by world points end in
    ``_at`` (``heading_at(x, y)``, ``curvature_at(x, y)``, ``frame_at(x, y)``), queries keyed
    by arc length s along the road in ``_along`` (``heading_along(s)``, ``curvature_along(s)``)
    or take s by name (``mean_curvature(s)``, ``tangent_frames(s)``); ``to_frame`` and
    ``from_frame`` go between the two.
    """

    lanes: tuple[Lane, ...]
    origin: tuple[float, float] = (0.0, 0.0)
    heading: float = 0.0
    path: ReferencePath | None = None  # None: the straight line through origin along heading
    _reference: ReferencePath = dataclasses.field(init=False, repr=False, compare=False, hash=False)

    def __post_init__(self) -> None:
        if not isinstance(self.lanes, (tuple, list)):
            raise ValueError(f"Road.lanes must be a sequence of Lane, got {self.lanes!r}")
        lanes = tuple(self.lanes)
        if not lanes:
            raise ValueError("Road.lanes must hold at least one lane, got none")
        if len(lanes) > MAX_LANES:
            raise ValueError(f"Road.lanes must hold at most MAX_LANES = {MAX_LANES} lanes, got {len(lanes)}")
        for i, lane in enumerate(lanes):
            if not isinstance(lane, Lane):
                raise ValueError(f"Road.lanes[{i}] must be a Lane, got {lane!r}")
        for i, (right, left) in enumerate(zip(lanes, lanes[1:])):
            gap = (left.offset - left.width / 2) - (right.offset + right.width / 2)
            if abs(gap) > 1e-6:
                raise ValueError(f"Road.lanes[{i + 1}] must adjoin lane {i} (ordered right to left), gap {gap!r} m")
            if right.left != left.right:
                raise ValueError(
                    f"Road.lanes[{i + 1}].right is {left.right!r} but lanes[{i}].left is {right.left!r}: "
                    "a shared boundary has one marking"
                )
        object.__setattr__(self, "lanes", lanes)
        if self.path is not None:
            if not isinstance(self.path, ReferencePath):
                raise ValueError(f"Road.path must be a ReferencePath, got {self.path!r}")
            start = self.path.segments[0]
            object.__setattr__(self, "origin", (start.x, start.y))
            object.__setattr__(self, "heading", start.heading)
            # A boundary at d folds over the centre of a curve of curvature κ where κ·d ≥ 1 — the
            # inside of the curve only (left of a left-hand curve, right of a right-hand one).
            right, left = lanes[0].offset - lanes[0].width / 2, lanes[-1].offset + lanes[-1].width / 2
            curvature = np.array([segment.curvature for segment in self.path.segments])
            for kappa, reach in ((max(curvature.max(), 0.0), left), (min(curvature.min(), 0.0), right)):
                if kappa * reach >= 0.95:
                    raise ValueError(f"Road.path curves with radius {1 / abs(kappa):.3g} m, too tight for lanes "
                                     f"reaching {abs(reach):.3g} m from it on the inside of the curve")
            object.__setattr__(self, "_reference", self.path)
            return
        if not isinstance(self.origin, (tuple, list)) or len(self.origin) != 2:
            raise ValueError(f"Road.origin must be (x, y), got {self.origin!r}")
        origin = (check.bounded("Road.origin[0]", self.origin[0], MAX_COORDINATE),
                  check.bounded("Road.origin[1]", self.origin[1], MAX_COORDINATE))
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "heading", check.finite("Road.heading", self.heading))
        object.__setattr__(self, "_reference", ReferencePath.straight(origin, self.heading))

    @classmethod
    def straight(
        cls,
        lanes: int = 2,
        lane_width: float = 3.5,
        *,
        inner: str = "dashed",
        edges: str = "solid",
        origin: tuple[float, float] = (0.0, 0.0),
        heading: float = 0.0,
    ) -> "Road":
        """``lanes`` equal lanes; lane 0 is centred on the reference line, lane 1 to its left."""
        check.positive_int("Road.straight lanes", lanes)
        if lanes > MAX_LANES:  # refused before building them
            raise ValueError(f"Road.straight lanes must be at most MAX_LANES = {MAX_LANES}, got {lanes!r}")
        width = check.in_range("Road.straight lane_width", lane_width, MIN_LANE_WIDTH, MAX_LANE_WIDTH)
        check.one_of("Road.straight inner", inner, MARKINGS)
        check.one_of("Road.straight edges", edges, MARKINGS)
        built = []
        for i in range(lanes):
            right = edges if i == 0 else inner
            left = edges if i == lanes - 1 else inner
            built.append(Lane(offset=i * width, width=width, left=left, right=right))
        return cls(lanes=tuple(built), origin=origin, heading=heading)

    def boundaries(self) -> tuple[tuple[float, str], ...]:
        """Lateral offsets and markings of every lane boundary, right to left."""
        first = self.lanes[0]
        out = [(first.offset - first.width / 2, first.right)]
        out += [(lane.offset + lane.width / 2, lane.left) for lane in self.lanes]
        return tuple(out)

    @property
    def reference(self) -> ReferencePath:
        """The reference path the lane offsets are measured from (a straight line unless ``path``)."""
        return self._reference

    @property
    def is_straight(self) -> bool:
        return self._reference.is_straight

    def to_frame(self, x, y):
        """(s, d) road-frame coordinates of world points (arrays broadcast)."""
        return self._reference.to_frame(x, y)

    def from_frame(self, s, l):
        """(x, y) world points of road-frame coordinates (s along, l to the left; arrays broadcast):
        the inverse of :meth:`to_frame`."""
        return self._reference.from_frame(s, l)

    def heading_at(self, x, y):
        """The road's direction [rad] beside world points (its s axis there)."""
        if self._reference.is_straight:
            return self.heading if not np.ndim(x) else np.full(np.shape(x), self.heading)
        return self._reference.heading_along(self.to_frame(x, y)[0])

    def curvature_at(self, x, y):
        """The reference path's curvature [1/m] beside world points (left +)."""
        if self._reference.is_straight:
            return 0.0 if not np.ndim(x) else np.zeros(np.shape(x))
        return self._reference.curvature_along(self.to_frame(x, y)[0])

    def heading_along(self, s):
        """The road's direction [rad] at arc lengths s (its s axis there)."""
        return self._reference.heading_along(s)

    def curvature_along(self, s):
        """The reference path's curvature [1/m] at arc lengths s (left +): the exact
        geometry, which the simulated world moves along (drivers and models read
        :meth:`mean_curvature`)."""
        return self._reference.curvature_along(s)

    @property
    def curvature_window(self) -> float:
        """The window [m] :meth:`mean_curvature` averages over by default (the reference
        path's :attr:`~ReferencePath.smoothing`)."""
        return self._reference.smoothing

    def mean_curvature(self, s, window: float | None = None):
        """The reference path's turn over ``window`` metres centred on arc lengths s, per
        metre [1/m] — by default over the path's own :attr:`~ReferencePath.smoothing`:
        exact on exact lines and arcs, over :data:`react_mpc.lanes.CURVE_WINDOW` on a line
        fitted through map points (:meth:`ReferencePath.mean_curvature`). The one
        curvature the planner, its fallback, the drivers and REACT read (design choice 54)."""
        return self._reference.mean_curvature(s, window)

    def tangent_frames(self, s) -> np.ndarray:
        """(..., 3) frames (x0, y0, heading) tangent to the road at arc lengths s."""
        return self._reference.tangent_frames(s)

    def max_curvature(self) -> float:
        """The largest |κ| of the reference path [1/m] (0 on a straight road)."""
        return self._reference.max_curvature()

    def frame_at(self, x, y) -> tuple[float, float, float]:
        """The frame (x0, y0, heading) tangent to the road beside a world point, in which
        :func:`react_mpc.lanes.frame_lateral` gives the road's d (exact on straight roads)."""
        if self._reference.is_straight:
            return (self.origin[0], self.origin[1], self.heading)
        frame = self._reference.tangent_frames(self.to_frame(x, y)[0])
        return float(frame[0]), float(frame[1]), float(frame[2])

    def direction_at(self, x: float, y: float, heading: float) -> float:
        """The road's direction of travel beside a point nearest ``heading``, unwrapped to it
        (the s axis, or its reverse for a vehicle facing against it)."""
        difference = math.remainder(float(self.heading_at(x, y)) - heading, 2 * math.pi)
        if abs(difference) > math.pi / 2:
            difference = math.remainder(difference + math.pi, 2 * math.pi)
        return heading + difference

    def lane_index(self, x: float, y: float) -> int | None:
        """Index of the lane that holds the point, or None when the point is off the road."""
        _, lateral = self.to_frame(x, y)
        for i, lane in enumerate(self.lanes):
            if abs(float(lateral) - lane.offset) <= lane.width / 2:
                return i
        return None


def participants_tuple(participants: Sequence[Participant] | None) -> tuple[Participant, ...]:
    """Validate a participant collection at the API boundary."""
    if participants is None:
        return ()
    if isinstance(participants, Participant):
        raise ValueError("participants must be a sequence of Participant, got a single Participant")
    out = tuple(participants)
    for i, item in enumerate(out):
        if not isinstance(item, Participant):
            raise ValueError(f"participants[{i}] must be a Participant, got {item!r}")
    return out
