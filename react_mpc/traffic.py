"""Who is where on the road: one road-frame snapshot per step and the lane queries on it.

Every decision that asks "who is my lead?", "who is behind me?", "is anyone on the way
into my lane?" asks it here. A :class:`Traffic` snapshot projects the ego and each
participant onto the road once — arc length ``s``, offset ``d``, lane, the road's
direction beside it, the half extent of its body across the road and its lateral speed
— and answers the queries from those numbers (the supervisor's decision used to project
seven bodies 37 times). highway-env's ``Road.neighbour_vehicles`` plays the same part
for IDM, MOBIL and prediction alike.

Distances between the ego and the others are measured along the ego's heading, from
centre to centre (``ahead``); a gap is that minus half of both lengths (bumper to
bumper). :meth:`Traffic.lead_by_road` is the one other definition, the baselines' (TTC,
THW, RSS): highD's ``precedingId`` — the lane holding the centre, positions and gaps
along the road's s.

Participants are matched by object identity within a step; :func:`same` and
:func:`find_again` match them across steps (by ``id``, else by position).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterator, NamedTuple, Sequence

import numpy as np

from .lanes import half_extent
from .scene import EgoState, Participant, Road

__all__ = ["Body", "Follower", "LANE_ALIGNED", "Lead", "Traffic", "along_speed", "closing_speed", "find_again",
           "project", "same", "travels_against"]

#: A participant within this of either road direction [rad] drives along the road (the
#: lane-following prediction, entering a lane and passing on the right); more is crossing.
LANE_ALIGNED = math.radians(30.0)


def travels_against(heading: float, road_heading: float) -> bool:
    """Does a body at ``heading`` [rad] drive against the road's s axis (``road_heading``)?
    The one travel-direction test: then its left is the road's right, the lane index
    to its left is one lower."""
    return math.cos(heading - road_heading) < 0.0


@dataclass(frozen=True)
class Body:
    """One body (the ego or a participant) in the road frame, projected once."""

    s: float  # arc length of its centre along the road [m]
    d: float  # offset of its centre from the reference path, left + [m]
    lane: int | None  # the lane holding its centre (None: off the road)
    road_heading: float  # the road's s direction beside it [rad]
    relative_heading: float  # its heading minus the road's [rad] (not wrapped)
    half: float  # half the extent of its body across the road, at its heading [m]
    lateral_speed: float  # its speed across the road, left + [m/s]


def project(road: Road, body: EgoState | Participant) -> Body:
    """``body`` in the road frame: the one projection each query reads."""
    s, d = road.to_frame(body.x, body.y)
    s, d = float(s), float(d)
    lane = next((i for i, here in enumerate(road.lanes) if abs(d - here.offset) <= here.width / 2), None)
    road_heading = road.heading if road.is_straight else float(road.heading_along(s))
    relative = body.heading - road_heading
    return Body(s=s, d=d, lane=lane, road_heading=road_heading, relative_heading=relative,
                half=half_extent(body.width, body.length, relative), lateral_speed=body.speed * math.sin(relative))


class Lead(NamedTuple):
    """The participant a follower keeps its gap to."""

    participant: Participant
    gap: float  # bumper to bumper, along the ego's heading [m]
    speed: float  # its speed along the ego's heading [m/s]
    acceleration: float  # [m/s²]

    @property
    def motion(self) -> tuple[float, float, float]:
        """(gap, speed, acceleration): what the car-following laws take."""
        return self.gap, self.speed, self.acceleration


class Follower(NamedTuple):
    """The participant behind the ego in its lane."""

    participant: Participant
    gap: float  # bumper to bumper [m]
    speed: float  # its speed along the ego's heading [m/s]


def same(a: Participant, b: Participant) -> bool:
    """The same participant in one step's list (REACT's dominant and the supervisor's lead
    may be distinct objects for one car): the same object, id or position."""
    return a is b or (a.id is not None and a.id == b.id) or (a.x == b.x and a.y == b.y)


def find_again(last: Participant, others: Sequence[Participant], dt: float) -> Participant | None:
    """``last`` one step of ``dt`` [s] later among ``others``: by ``id`` when it has one,
    else the participant of its kind nearest to where it was heading, within 2 m."""
    if last.id is not None:
        return next((other for other in others if other.id == last.id), None)
    x = last.x + last.speed * dt * math.cos(last.heading)
    y = last.y + last.speed * dt * math.sin(last.heading)
    near = [(math.hypot(other.x - x, other.y - y), i) for i, other in enumerate(others) if other.kind == last.kind]
    if not near or min(near)[0] > 2.0:
        return None
    return others[min(near)[1]]


def along_speed(ego: EgoState, other: Participant) -> float:
    """``other``'s speed along the ego's heading [m/s]."""
    return float(other.velocity[0] * math.cos(ego.heading) + other.velocity[1] * math.sin(ego.heading))


def closing_speed(ego: EgoState, other: Participant) -> float:
    """Rate at which the range to ``other`` shrinks [m/s] (negative: it opens)."""
    dx, dy = other.x - ego.x, other.y - ego.y
    distance = math.hypot(dx, dy) or 1e-9
    rel = other.velocity - ego.velocity
    return -(dx * rel[0] + dy * rel[1]) / distance


class Traffic:
    """One step's scene in the road frame and the lane queries on it.

    Built once per step from the ego, the participants and the road; every body is
    projected on first use and kept (a participant not in ``others`` — a threat
    remembered from an earlier step — is projected when asked about).
    """

    def __init__(self, ego: EgoState, others: Sequence[Participant], road: Road):
        self.ego, self.others, self.road = ego, tuple(others), road
        self._bodies: dict[int, tuple[object, Body]] = {}
        self._c, self._s = math.cos(ego.heading), math.sin(ego.heading)
        self.me = self.body(ego)
        #: The ego drives against the road's s axis (its left is the road's right).
        self.against = travels_against(ego.heading, self.me.road_heading)

    # --- the snapshot -------------------------------------------------------------------
    def body(self, who: EgoState | Participant) -> Body:
        """``who`` in the road frame (projected once per step)."""
        kept = self._bodies.get(id(who))
        if kept is None or kept[0] is not who:
            kept = self._bodies[id(who)] = (who, project(self.road, who))
        return kept[1]

    def ahead(self, other: Participant) -> float:
        """How far ``other``'s centre is ahead of the ego's, along the ego's heading [m]
        (negative: behind)."""
        return self._c * (other.x - self.ego.x) + self._s * (other.y - self.ego.y)

    def is_ahead(self, other: Participant) -> bool:
        """Is ``other``'s centre ahead of the ego's front bumper?"""
        return self.ahead(other) > 0.5 * self.ego.length

    def gap(self, other: Participant, ahead: float) -> float:
        """Bumper to bumper [m], for a centre ``ahead`` [m] ahead (negative: behind)."""
        return ahead - 0.5 * (self.ego.length + other.length)

    def left_step(self) -> int:
        """The lane-index step to the ego's left (lanes are numbered along the road's left)."""
        return -1 if self.against else 1

    # --- lanes --------------------------------------------------------------------------
    def in_lane_ahead(self, lane: int | None = None,
                      among: Sequence[Participant] | None = None) -> Iterator[tuple[Participant, float]]:
        """(participant, ahead [m]) of every participant ahead of the ego's centre whose
        centre is in ``lane`` (default: the ego's; none when the ego is off the road)."""
        lane = self.me.lane if lane is None else lane
        if lane is None:
            return
        for other in self.others if among is None else among:
            ahead = self.ahead(other)
            if ahead > 0.0 and self.body(other).lane == lane:
                yield other, ahead

    def reaching_into(self, lane: int | None = None) -> Iterator[tuple[Participant, float]]:
        """(participant, ahead [m]) of every participant with any part of its body in
        ``lane`` (default: the ego's; none when the ego is off the road) and any part of it
        beside or ahead of the ego's body (its front beyond the ego's rear): what the ego
        has to keep clear of in its lane, a car cutting in alongside included."""
        lane = self.me.lane if lane is None else lane
        if lane is None:
            return
        for other in self.others:
            ahead = self.ahead(other)
            if ahead > -0.5 * (self.ego.length + other.length) and (
                    self.body(other).lane == lane or self.reaches_into(other, lane)):
                yield other, ahead

    def entering(self, within: float, crossing: bool = False,
                 among: Sequence[Participant] | None = None) -> Iterator[tuple[Participant, float]]:
        """(participant, ahead [m]) of every participant ahead of the ego whose centre is
        outside the ego's lane and whose body is over the lane's edge already or, moving
        at its current lateral speed, crosses it within ``within`` [s]: a car cutting in
        is a lead before it is in the lane. Crossing traffic (more than
        :data:`LANE_ALIGNED` off the road's direction) counts only with ``crossing``."""
        lane = self.me.lane if within > 0.0 else None
        if lane is None:
            return
        here = self.road.lanes[lane]
        low, high = here.offset - here.width / 2, here.offset + here.width / 2
        for other in self.others if among is None else among:
            ahead = self.ahead(other)
            body = self.body(other)
            if ahead <= 0.0 or (not crossing and math.cos(body.relative_heading) < math.cos(LANE_ALIGNED)):
                continue
            outside = body.d - body.half - high if body.d > high else low - body.d - body.half
            toward = -body.lateral_speed if body.d > high else body.lateral_speed
            if toward > 0.0 and body.lane != lane and (outside <= 0.0 or outside <= toward * within):
                yield other, ahead  # over the line already, or soon

    def lead(self, cut_in_time: float = 0.0, lane: int | None = None,
             among: Sequence[Participant] | None = None) -> Lead | None:
        """The nearest participant ahead in ``lane`` (default: the ego's) — or, with
        ``cut_in_time`` [s] > 0, entering the ego's lane within it — or None. Cut-ins are
        the ego's own lane's: with a ``lane`` given, ``cut_in_time`` must be 0.
        ``among`` restricts the candidates (default: every participant)."""
        if lane is not None and cut_in_time > 0.0:
            raise ValueError(f"Traffic.lead: cut_in_time applies to the ego's lane only, got lane={lane!r} "
                             f"and cut_in_time={cut_in_time!r}")
        best = None
        candidates = list(self.in_lane_ahead(lane, among))
        if lane is None:
            candidates += self.entering(cut_in_time, among=among)
        for other, ahead in candidates:
            gap = self.gap(other, ahead)
            if best is None or gap < best.gap:
                best = Lead(other, gap, along_speed(self.ego, other), other.acceleration)
        return best

    def follower(self) -> Follower | None:
        """The nearest participant behind the ego's centre in its lane, or None."""
        lane = self.me.lane
        if lane is None:
            return None
        best = None
        for other in self.others:
            behind = -self.ahead(other)
            if behind > 0.0 and self.body(other).lane == lane:
                gap = behind - 0.5 * (self.ego.length + other.length)
                if best is None or gap < best.gap:
                    best = Follower(other, gap, along_speed(self.ego, other))
        return best

    def reaches_into(self, other: Participant, lane: int) -> bool:
        """Is any part of ``other``'s body in ``lane``?"""
        body, here = self.body(other), self.road.lanes[lane]
        return abs(body.d - here.offset) < 0.5 * here.width + body.half

    def over(self, lane: int) -> bool:
        """Is any part of the ego's body outside ``lane``?"""
        here = self.road.lanes[lane]
        return abs(self.me.d - here.offset) + self.me.half > 0.5 * here.width

    def nearest_lane(self) -> int:
        """The lane holding the ego's centre, or the nearest one when it is off the road."""
        if self.me.lane is not None:
            return self.me.lane
        lanes = self.road.lanes
        return min(range(len(lanes)), key=lambda i: abs(self.me.d - lanes[i].offset))

    def off_centre(self) -> float:
        """The ego's distance from the centre of the lane it is in [m] (0 off the road)."""
        if self.me.lane is None:
            return 0.0
        return abs(self.me.d - self.road.lanes[self.me.lane].offset)

    def stopped_ahead(self, within: float, standstill_speed: float, move_off_time: float) -> bool:
        """Is a participant within ``within`` [m] ahead stopped (below ``standstill_speed``)
        in the ego's lane, or on its way into it (over its edge, or crossing it within
        ``move_off_time`` [s])? One already in the lane and crossing it is clearing the way."""
        ego = self.ego
        near = [other for other in self.others
                if math.hypot(other.x - ego.x, other.y - ego.y) <= within + 0.5 * (ego.length + other.length)]
        in_lane = any(other.speed < standstill_speed
                      for other, ahead in self.in_lane_ahead(among=near) if ahead <= within)
        return in_lane or any(True for _ in self.entering(move_off_time, crossing=True, among=near))

    def queued(self, stopped: Participant, within: float) -> bool:
        """Is someone ahead of ``stopped`` in its lane within ``within`` [m] (bumper to
        bumper)? Then it is in a queue."""
        lane = self.body(stopped).lane
        c, s = math.cos(stopped.heading), math.sin(stopped.heading)
        for other in self.others:
            if other is stopped or same(other, stopped):
                continue
            ahead = c * (other.x - stopped.x) + s * (other.y - stopped.y)
            if 0.0 < ahead <= within + 0.5 * (stopped.length + other.length) and self.body(other).lane == lane:
                return True
        return False

    def lanes_beside(self, lane: int | None, traffic_side: str) -> Iterator[int]:
        """The lanes beside ``lane`` behind a dashed marking, on the road: the overtaking
        side first (the ego's left in ``traffic_side = "right"``-hand traffic)."""
        if lane is None:
            return
        left = self.left_step()
        here = self.road.lanes[lane]
        for step in ((left, -left) if traffic_side == "right" else (-left, left)):
            target = lane + step
            marking = here.left if step == 1 else here.right
            if 0 <= target < len(self.road.lanes) and marking == "dashed":
                yield target

    # --- the baselines' lead ------------------------------------------------------------
    def lead_by_road(self) -> tuple[int, float] | None:
        """(index into ``others``, gap [m]) of the nearest participant ahead by road
        position in the ego's lane, or None — the baselines' definition (TTC, THW, RSS):
        a participant belongs to the lane that holds its centre, as highD's
        ``precedingId`` does; ahead means its centre's s beyond the ego's, and the gap is
        from the ego's front to its rear along s (footprint corners, floored at 0)."""
        lane = self.me.lane
        if lane is None:  # the ego is off the road: it has no lane, hence no lead
            return None
        _, ego_front = _footprint_s(self.road, self.ego)
        best = None
        for i, other in enumerate(self.others):
            body = self.body(other)
            if body.lane != lane or body.s <= self.me.s:
                continue
            rear, _ = _footprint_s(self.road, other)
            gap = max(float(rear - ego_front), 0.0)
            if best is None or gap < best[1]:
                best = (i, gap)
        return best


def _footprint_s(road: Road, body: EgoState | Participant) -> tuple[float, float]:
    """(s_min, s_max) of a body's rectangle along the road."""
    c, s = math.cos(body.heading), math.sin(body.heading)
    du = np.array([1, 1, -1, -1]) * body.length / 2
    dv = np.array([1, -1, 1, -1]) * body.width / 2
    along, _ = road.to_frame(body.x + c * du - s * dv, body.y + s * du + c * dv)
    return along.min(), along.max()
