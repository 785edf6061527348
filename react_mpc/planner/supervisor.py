"""The mode supervisor: REACT's warning, step by step, turned into a driving decision.

REACT is stateless: every step it grades the scene afresh. Fed straight into the
constraint modes, that made the planner drive like no passenger would accept — braking
in front of a car closing from behind, braking to a stop for a cut-in car already
pulling away, creeping up to a stopped car, and switching modes a dozen times in a
hazard. The supervisor is the small state machine between the warning and the mode::

                  level ≥ 1, threat ahead or beside             level 2
     ┌─────────┐ ───────────────────────────────▶ ┌────────────┐ ──────▶ ┌───────────┐
     │ NOMINAL │                                   │ DECELERATE │         │ EMERGENCY │
     └─────────┘ ◀─────────────────────────────── └────────────┘ ◀────── └───────────┘
       │  ▲  ▲     REACT lower for `level_hold`,      (EMERGENCY → NOMINAL the same way)
       │  │  │     or the threat recedes (level ≤ 1)
       │  │  │
       │  │  └──── level ≥ 1, threat behind ──▶ REAR: keep or gain speed, never brake for it
       │  │        (back when REACT is lower for `level_hold`)
       │  └─────── stopped behind a stopped participant ──▶ HOLD: stay stopped
       │           (back when it moves or leaves the lane)      │ held `pass_wait`, nothing ahead of it,
       │                                                        ▼ the next lane clear
       │                                             PASS: pull out round it through the next lane,
       │                                             back `pass_clearance` past it (given up while
       │                                             still in its lane if the next one fills)
       └ the nominal target speed comes down to the desired one at `target_ramp`, not at once

Rules, each a failure seen in closed loop:

* **Targets are latched** when a state is entered: DECELERATE aims at ``speed_factor`` ×
  min(desired, speed at entry) — recomputed from the current speed it ratcheted down to a
  stop. EMERGENCY aims at the threat's own speed along the ego's course (0 for a stopped
  one), never above the speed at entry: a car ahead at 15 m/s is not a reason to stop.
* **A threat behind is never answered by braking** (d* in B, RL, RR): REAR keeps at least
  the speed at entry within the comfortable limits (level 1) or gains speed up to the
  emergency limits (level 2, ``rear_speed_gain``), no faster than following the lead
  allows; its braking bound is 0 (braking in force is released at the jerk limit).
* **Hysteresis**: a state is entered at once when REACT raises the level, and left only
  after REACT has been lower for ``level_hold`` — unless the threat recedes (its range
  opens faster than ``receding_speed``): a level-1 warning about a threat that is
  pulling away is resolved at once (REACT's field is symmetric in time and still rates a
  cut-in car that is faster than the ego). A level-2 warning is always obeyed.
* **Following keeps a time gap**: the nominal and DECELERATE targets never exceed Gipps'
  safe speed behind a lead in the lane — braking gently (``follow_decel``) after
  ``follow_time`` of reaction, to ``standstill_gap`` behind it — whose steady gap is
  ``standstill_gap + follow_time × v``; after a state change a gap that is too short is
  restored at ``gap_ramp``, and too close behind a faster lead that is not braking the
  gap opens by itself. The emergency target for a threat ahead in the lane is the speed
  from which braking at ``emergency_decel`` stops behind it — full braking stays allowed,
  the target no longer demands it 70 m from a stopped car (the collision constraints and
  the backstop below demand more when more is needed).
* **Passing slower traffic on the right** (right-hand ``traffic_side``) at most
  ``undertake_speed`` faster: :func:`undertaking_speed`.
* **Near a warning about the lead** (REACT's largest preview R_t within ``warning_margin``
  of T1', d* ahead), the ego stops closing on it.
* **A warning's threat is watched**: after the warning ends with its participant still
  ahead and not pulling away, no acceleration until it is passed (or for ``watch_time``).
* **Swerving only when braking will not do**: an emergency about a lead that braking at
  ``evade_decel`` keeps clear of brakes in its lane; once the lanes are open in an
  emergency they stay open until it ends.
* **No speeding up towards a lead**: closing on a lead that limits the speed, the
  nominal target does not rise above the current speed (within the cap alone the ego sped
  up after each warning and was warned again: 8 level changes approaching a slower car).
* **After a rear escape**, nominal keeps at least the speed of the car behind while it is
  within ``follower_time`` (coming back down in front of it brought the warning back).
* **Backstop**: a lead that needs more braking than the current mode allows
  (``required_deceleration``) raises the level to the mode that has it, until the need
  falls to half of that mode's braking; while it does, the lead is the threat (d* = F),
  whatever REACT says is behind — a rear escape would drive into it. A lead is in the
  lane, or cutting in: its body over the lane's edge, or crossing it within
  ``cut_in_time`` at its lateral speed.
* **Standstill**: stopped (below ``standstill_speed``), the ego holds (no acceleration)
  while a participant within ``hold_distance`` ahead is stopped in the lane or on its
  way into it (over its edge, or entering within ``move_off_time``) — REACT's field is
  zero between two stopped vehicles, so nothing else stops a creep, and moving off in
  front of a crossing car brought the warning back at once.
* **Pulling out round a stopped car**: held ``pass_wait`` behind a vehicle that stands
  within ``hold_distance`` with nobody ahead of it in the lane within that (a broken-down
  car, not a queue) and nobody on the way into the lane, the ego moves over into a lane
  beside (the overtaking side first, behind a dashed marking) at up to ``pass_speed``,
  moving over as a planned lane change (at most ``pass_lateral_accel``), when that lane
  is clear: nobody in it beside the ego or ahead of it up to ``pass_clearance``
  past the stopped car, nobody behind it who would reach the ego within ``pass_gap_time``,
  nobody ahead coming the other way within that time. ``pass_clearance`` past it, the ego
  moves back into its first lane, no longer held to ``pass_speed`` (but following a slower
  car in the lane beside while it is still over the line) — and so it does when the
  stopped car moves off while it is over the line; the pass ends once the ego has settled
  in its first lane (near its centre, drifting across it slower than ``_SETTLED_DRIFT``).
  The pass is given up (HOLD, or nominal if it is moving) when the lane beside stops
  being clear while the ego's body is still in its own lane — over the line it goes on,
  a warning about a car coming up behind (level 2 too) answered by the REAR rules in the
  pass's lanes; any other emergency ends it. Leaving HOLD restarts
  ``pass_wait``, which counts from entering HOLD (below ``standstill_speed``). REACT's
  warnings about the car being passed do not count during it: the pass is the answer to
  them. (Without it the ego waited behind a stopped car for ever: CommonRoad's stopped
  car, the benchmark's CCRs progress.)

The supervisor knows nothing of the optimiser: it maps (level, d*, threat, scene) to a
:class:`Decision`, and :func:`react_mpc.planner.modes.select_mode` turns that into bounds.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass
from typing import Sequence

from ..lanes import half_extent
from ..scene import EgoState, Participant, Road
from .config import ControllerParameters
from .prediction import LANE_ALIGNED

#: A lead decelerating harder than this [m/s²] is braking: its gap will not open by itself.
_BRAKING = 0.5
#: Braking "will do" when it stops this short of the lead [m] (an emergency's swerve test).
_CONTACT_MARGIN = 1.0

#: Back in its first lane, a pass is over once the ego drifts across the road slower than
#: this [m/s]: handed over to nominal at 1.5 m/s sideways, the ego snapped into the lane at
#: nominal's 3 m/s² and overshot its centre (CCRs).
_SETTLED_DRIFT = 0.25

#: The participants a pass goes round: vehicles standing in the lane (never a person on foot
#: or on a bicycle, who may move at any moment).
_PASSABLE = ("car", "truck", "bus", "motorcycle", "static_obstacle")

#: The supervisor's states, in the order of the diagram.
STATES = ("nominal", "decelerate", "emergency", "rear", "hold", "pass")
REAR = ("B", "RL", "RR")
AHEAD = ("F", "FL", "FR")


@dataclass(frozen=True)
class Decision:
    """What the planner does this step."""

    state: str  # one of STATES
    warning: int  # the warning level after the hysteresis (what the plan reports)
    level: int  # the level whose mode the bounds come from (0, 1, 2)
    direction: str  # d* the mode is shaped by
    target_speed: float  # v_ref [m/s]
    max_accel: float | None = None  # a tighter acceleration bound than the mode's [m/s²], or None
    min_accel: float | None = None  # a tighter braking bound than the mode's [m/s²] (negative: braking), or None
    open_lanes: bool = True  # the mode may open the adjacent lanes (False: brake in the lane)
    lane: int | None = None  # the lane to drive in (None: the one the ego is in) ...
    via: int | None = None  # ... from this one, both in the band while the ego moves over (a pass)
    max_lateral_accel: float | None = None  # a tighter lateral-acceleration bound than the mode's [m/s²], or None


def _ahead_of(ego: EgoState, other: Participant) -> bool:
    """Is ``other``'s centre ahead of the ego's front bumper?"""
    return (math.cos(ego.heading) * (other.x - ego.x) + math.sin(ego.heading) * (other.y - ego.y)
            > 0.5 * ego.length)


def closing_speed(ego: EgoState, other: Participant) -> float:
    """Rate at which the range to ``other`` shrinks [m/s] (negative: it opens)."""
    dx, dy = other.x - ego.x, other.y - ego.y
    distance = math.hypot(dx, dy) or 1e-9
    rel = other.velocity - ego.velocity
    return -(dx * rel[0] + dy * rel[1]) / distance


def along_speed(ego: EgoState, other: Participant) -> float:
    """``other``'s speed along the ego's heading [m/s]."""
    return float(other.velocity[0] * math.cos(ego.heading) + other.velocity[1] * math.sin(ego.heading))


def lead_in_lane(ego: EgoState, others: Sequence[Participant], road: Road) -> tuple[float, float, float] | None:
    """(gap [m] bumper to bumper, speed along the ego's heading, acceleration) of the
    nearest participant ahead of the ego in its lane, or None."""
    found = _lead(ego, others, road)
    return None if found is None else found[1]


def _ahead_in_lane(ego: EgoState, others: Sequence[Participant], road: Road, lane: int | None = None):
    """(participant, distance ahead of the ego's centre [m]) of every participant ahead of
    the ego in ``lane`` (default: its own; none when the ego is off the road)."""
    lane = road.lane_index(ego.x, ego.y) if lane is None else lane
    if lane is None:  # off the road: no lane to share
        return
    c, s = math.cos(ego.heading), math.sin(ego.heading)
    for other in others:
        ahead = c * (other.x - ego.x) + s * (other.y - ego.y)
        if ahead > 0.0 and road.lane_index(other.x, other.y) == lane:
            yield other, ahead


def _entering_lane(ego: EgoState, others: Sequence[Participant], road: Road, within: float,
                   crossing: bool = False):
    """(participant, distance ahead [m]) of every participant ahead of the ego whose centre
    is outside its lane and whose body is over the lane's edge already or, moving at its
    current lateral speed, crosses it within ``within`` seconds: a car cutting in is a
    lead before it is in the lane. Crossing traffic (more than ``LANE_ALIGNED`` off the
    road's direction) counts only with ``crossing``."""
    lane = road.lane_index(ego.x, ego.y) if within > 0.0 else None
    if lane is None:
        return
    here = road.lanes[lane]
    low, high = here.offset - here.width / 2, here.offset + here.width / 2
    c, s = math.cos(ego.heading), math.sin(ego.heading)
    for other in others:
        ahead = c * (other.x - ego.x) + s * (other.y - ego.y)
        relative = other.heading - float(road.heading_at(other.x, other.y))
        if ahead <= 0.0 or (not crossing and math.cos(relative) < math.cos(LANE_ALIGNED)):
            continue
        _, lateral = road.to_frame(other.x, other.y)
        half = half_extent(other.width, other.length, relative)
        across = other.speed * math.sin(relative)  # lateral speed, road frame
        outside = float(lateral) - half - high if float(lateral) > high else low - float(lateral) - half
        toward = -across if float(lateral) > high else across
        if toward > 0.0 and road.lane_index(other.x, other.y) != lane and \
                (outside <= 0.0 or outside <= toward * within):  # over the line already, or soon
            yield other, ahead


def follower_in_lane(ego: EgoState, others: Sequence[Participant], road: Road):
    """(gap [m] bumper to bumper, speed along the ego's heading, participant) of the nearest
    participant behind the ego in its lane, or None."""
    lane = road.lane_index(ego.x, ego.y)
    if lane is None:
        return None
    c, s = math.cos(ego.heading), math.sin(ego.heading)
    best = None
    for other in others:
        behind = -(c * (other.x - ego.x) + s * (other.y - ego.y))
        if behind > 0.0 and road.lane_index(other.x, other.y) == lane:
            gap = behind - 0.5 * (ego.length + other.length)
            if best is None or gap < best[0]:
                best = (gap, along_speed(ego, other), other)
    return best


def _lead(ego: EgoState, others: Sequence[Participant], road: Road, cut_in_time: float = 0.0):
    """The nearest lead and its (gap, speed along, acceleration): in the lane, or entering
    it within ``cut_in_time``."""
    best = None
    candidates = itertools.chain(_ahead_in_lane(ego, others, road), _entering_lane(ego, others, road, cut_in_time))
    for other, ahead in candidates:
        gap = ahead - 0.5 * (ego.length + other.length)
        if best is None or gap < best[1][0]:
            best = (other, (gap, along_speed(ego, other), other.acceleration))
    return best


def _off_centre(ego: EgoState, road: Road) -> float:
    """The ego's distance from the centre of the lane it is in [m] (0 off the road)."""
    lane = road.lane_index(ego.x, ego.y)
    if lane is None:
        return 0.0
    _, lateral = road.to_frame(ego.x, ego.y)
    return abs(float(lateral) - road.lanes[lane].offset)


def _settled(ego: EgoState, road: Road, lane: int) -> bool:
    """Is the ego's body in ``lane`` and its drift across the road below ``_SETTLED_DRIFT``?"""
    drift = ego.speed * math.sin(ego.heading - float(road.heading_at(ego.x, ego.y)))
    return not _over(ego, road, lane) and abs(drift) < _SETTLED_DRIFT


def _same(a: Participant, b: Participant) -> bool:
    """The same participant in one step's list (REACT's dominant and the supervisor's lead
    may be distinct objects for one car): the same object, id or position."""
    return a is b or (a.id is not None and a.id == b.id) or (a.x == b.x and a.y == b.y)


def _same_participant(last: Participant, others: Sequence[Participant], dt: float) -> Participant | None:
    """``last`` one step later among ``others``: by ``id`` when it has one, else the
    participant of its kind nearest to where it was heading, within 2 m."""
    if last.id is not None:
        return next((other for other in others if other.id == last.id), None)
    x = last.x + last.speed * dt * math.cos(last.heading)
    y = last.y + last.speed * dt * math.sin(last.heading)
    near = [(math.hypot(other.x - x, other.y - y), i) for i, other in enumerate(others) if other.kind == last.kind]
    if not near or min(near)[0] > 2.0:
        return None
    return others[min(near)[1]]


def required_deceleration(speed: float, gap: float, lead_speed: float, lead_accel: float, standstill_gap: float) -> float:
    """The constant deceleration [m/s²] that keeps ``standstill_gap`` behind the lead: to
    its speed for a lead keeping it, to a stop behind where it stops for one braking."""
    room = max(gap - standstill_gap, 0.1)
    lead = max(lead_speed, 0.0)
    if lead_accel < 0.0:
        return speed**2 / (2.0 * max(room + lead**2 / (2.0 * -lead_accel), 0.1))
    return max(speed - lead, 0.0) ** 2 / (2.0 * room)


def following_speed(gap: float, lead_speed: float, lead_accel: float, decel: float, standstill_gap: float,
                    reaction: float = 0.0) -> float:
    """The speed from which a driver who reacts after ``reaction`` [s] and then brakes at
    ``decel`` stops ``standstill_gap`` behind where the lead stops if it brakes as hard
    from now — Gipps' safe speed (Gipps 1981): −b·τ + √(b²τ² + v_l² + 2·b·(gap − s₀)); for
    a lead braking harder than that (a_l < −b), no more than −b·τ + √(b²τ² + 2·b·(gap +
    v_l²/(2|a_l|) − s₀)), stopping behind where it stops. With τ > 0 its fixed point is
    the time gap s₀ + τ·v_l: a follower faster than that opens the gap instead of closing
    to s₀."""
    lead = max(lead_speed, 0.0)
    lag = decel * reaction
    stop = gap + lead**2 / (2.0 * max(decel, -lead_accel))  # where the lead stops, braking at least as hard
    return max(-lag + math.sqrt(lag**2 + 2.0 * decel * max(stop - standstill_gap, 0.0)), 0.0)


def undertaking_speed(ego: EgoState, others: Sequence[Participant], road: Road, params: ControllerParameters) -> float:
    """The speed cap of passing slower traffic on the side one does not overtake on — in
    right-hand traffic (``traffic_side``) a participant ahead or alongside in the lane to
    the ego's left: no faster than ``undertake_speed`` above its speed while alongside,
    and before that no faster than following it at that speed would allow (Gipps' speed
    of :func:`following_speed`, the steady time gap ending at its rear bumper) (math.inf:
    nobody to pass). The rule of German traffic law (StVO § 7 (2a):
    passing a slower queue on the right at most 20 km/h faster) and of driver-assistance
    speed limiters built for it; UN R157's cut-in is exactly this case — a much slower
    car beside the ego moving over close ahead, avoidable only by braking within 0.3 s
    of its first lateral motion when approached 25–40 km/h faster."""
    lane = road.lane_index(ego.x, ego.y)
    if lane is None or not math.isfinite(params.undertake_speed):
        return math.inf
    # The lane on the overtaking side, by index (lane indices grow to the road's left; on a
    # curve the ego's own frame puts a car in the lane to its right, far ahead, on its left).
    against = math.cos(ego.heading - float(road.heading_at(ego.x, ego.y))) < 0.0
    left = -1 if against else 1  # the index step to the ego's left
    overtaking_side = lane + (left if params.traffic_side == "right" else -left)
    c, s = math.cos(ego.heading), math.sin(ego.heading)
    cap = math.inf
    for other in others:
        if math.cos(other.heading - ego.heading) < math.cos(LANE_ALIGNED):
            continue
        along = c * (other.x - ego.x) + s * (other.y - ego.y)
        reach = 0.5 * (ego.length + other.length)
        if along < -reach or road.lane_index(other.x, other.y) != overtaking_side:
            continue
        limit = max(along_speed(ego, other), 0.0) + params.undertake_speed
        # followed like a lead at that speed whose steady time gap ends at its rear bumper
        gap = max(along - reach, 0.0) + params.standstill_gap + params.follow_time * limit
        cap = min(cap, following_speed(gap, limit, 0.0, params.follow_decel, params.standstill_gap, params.follow_time))
    return cap


def _lead_in(ego: EgoState, others: Sequence[Participant], road: Road, lane: int):
    """(gap, speed along, acceleration) of the nearest participant ahead in ``lane``, or None."""
    best = None
    for other, ahead in _ahead_in_lane(ego, others, road, lane):
        gap = ahead - 0.5 * (ego.length + other.length)
        if best is None or gap < best[0]:
            best = (gap, along_speed(ego, other), other.acceleration)
    return best


def _queued(stopped: Participant, others: Sequence[Participant], road: Road, params: ControllerParameters) -> bool:
    """Is the stopped participant in a queue: someone ahead of it in its lane within
    ``hold_distance``? (Then it waits like the ego, and is not passed.)"""
    lane = road.lane_index(stopped.x, stopped.y)
    c, s = math.cos(stopped.heading), math.sin(stopped.heading)
    for other in others:
        if other is stopped or _same(other, stopped):
            continue
        ahead = c * (other.x - stopped.x) + s * (other.y - stopped.y)
        if 0.0 < ahead <= params.hold_distance + 0.5 * (stopped.length + other.length) \
                and road.lane_index(other.x, other.y) == lane:
            return True
    return False


def _passing_lanes(ego: EgoState, road: Road, lane: int | None, traffic_side: str):
    """The lanes beside ``lane`` that a pass may use, the overtaking side first: behind a
    dashed marking, on the road."""
    if lane is None:
        return
    against = math.cos(ego.heading - float(road.heading_at(ego.x, ego.y))) < 0.0
    left = -1 if against else 1  # the index step to the ego's left
    here = road.lanes[lane]
    for step in ((left, -left) if traffic_side == "right" else (-left, left)):
        target = lane + step
        marking = here.left if step == 1 else here.right
        if 0 <= target < len(road.lanes) and marking == "dashed":
            yield target


def lane_clear(ego: EgoState, others: Sequence[Participant], road: Road, lane: int, stopped: Participant,
               params: ControllerParameters) -> bool:
    """May the ego move into ``lane`` to pass ``stopped``? Nobody in it beside the ego or
    ahead up to ``pass_clearance`` past the stopped participant; nobody behind in it who
    would reach the ego within ``pass_gap_time`` (at their speed, plus ``standstill_gap``);
    nobody ahead in it coming the other way within that time."""
    c, s = math.cos(ego.heading), math.sin(ego.heading)
    beyond = c * (stopped.x - ego.x) + s * (stopped.y - ego.y) + 0.5 * stopped.length + params.pass_clearance
    for other in others:
        if other is stopped or _same(other, stopped):
            continue
        if road.lane_index(other.x, other.y) != lane and not _over_line(other, road, lane):
            continue
        along = c * (other.x - ego.x) + s * (other.y - ego.y)
        reach = 0.5 * (ego.length + other.length)
        speed = along_speed(ego, other)
        if along < -reach:  # behind: it must not reach the ego's rear within pass_gap_time
            if -along - reach < params.standstill_gap + params.pass_gap_time * max(speed, 0.0):
                return False
        elif along - reach <= beyond or -speed * params.pass_gap_time >= along - reach - beyond:
            return False  # beside, within the stretch of the pass, or coming the other way soon
    return True


def _half_extent(vehicle, road: Road) -> float:
    """Half the lateral extent of a body across the road [m], at its heading."""
    return half_extent(vehicle.width, vehicle.length, vehicle.heading - float(road.heading_at(vehicle.x, vehicle.y)))


def _over_line(other: Participant, road: Road, lane: int) -> bool:
    """Is any part of ``other``'s body in ``lane``?"""
    _, lateral = road.to_frame(other.x, other.y)
    here = road.lanes[lane]
    return abs(float(lateral) - here.offset) < 0.5 * here.width + _half_extent(other, road)


def _over(ego: EgoState, road: Road, lane: int) -> bool:
    """Is any part of the ego's body outside ``lane``?"""
    _, lateral = road.to_frame(ego.x, ego.y)
    here = road.lanes[lane]
    return abs(float(lateral) - here.offset) + _half_extent(ego, road) > 0.5 * here.width


def stopped_ahead(ego: EgoState, others: Sequence[Participant], road: Road, params: ControllerParameters) -> bool:
    """Must a stopped ego stay stopped? A participant ahead within ``hold_distance`` is
    stopped in its lane, or is on its way into the lane (over its edge, or crossing it
    within ``move_off_time``) — one already in the lane and crossing it is clearing the
    way. Moving off while a crossing car was still on its way into the lane brought
    REACT's warning back at once (intersection)."""
    near = [other for other in others if math.hypot(other.x - ego.x, other.y - ego.y) <= params.hold_distance
            + 0.5 * (ego.length + other.length)]
    in_lane = any(other.speed < params.standstill_speed
                  for other, ahead in _ahead_in_lane(ego, near, road) if ahead <= params.hold_distance)
    return in_lane or any(True for _ in _entering_lane(ego, near, road, params.move_off_time, crossing=True))


class Supervisor:
    """The state machine of the module docstring; one per planner, ``reset`` per episode."""

    def __init__(self, params: ControllerParameters):
        self.params = params
        self.reset()

    def reset(self) -> None:
        self.state = "nominal"
        self._level, self._direction = 0, "F"
        self._lower_for = 0  # steps REACT has been below the held level
        self._latched = 0.0  # the target latched on entry [m/s]
        self._entered_level = 0
        self._receding = False
        self._forced = 0  # the level the backstop raised
        self._nominal_target: float | None = None
        self._escaped = False  # nominal after a rear escape, the car behind still close
        self._threat: Participant | None = None  # the participant the current warning state is about
        self._watched: Participant | None = None  # the threat of a warning just ended, still ahead
        self._gap_cap: float | None = None  # back in nominal: the time-gap cap ramping down from the speed then [m/s]
        self._lanes_open = False  # this emergency has opened the adjacent lanes
        self._watched_for = 0  # steps the watched threat has been watched
        self._held_for = 0  # steps held behind the same stopped participant
        self._held_behind: Participant | None = None
        # the pass in progress: (the stopped vehicle — None once it has moved off —, the lane
        # beside, the first lane, moving back)
        self._passing: tuple[Participant | None, int, int, bool] | None = None

    @property
    def _hold_steps(self) -> int:
        return int(round(self.params.level_hold / self.params.dt))

    def decide(self, level: int, direction: str, threat: Participant | None, ego: EgoState,
               others: Sequence[Participant], road: Road, desired: float, nearness: float = 0.0) -> Decision:
        """The decision for REACT's ``level`` and ``direction`` this step; ``threat`` is the
        participant behind d* (None: the road); ``nearness`` how close REACT is to a
        warning: its largest preview R_t over T1' (1: at the threshold)."""
        p = self.params
        if not p.mode_selection:  # the plain tracking MPC of the ablation: the desired speed, nothing else
            self.state = "nominal"
            return Decision("nominal", level, 0, direction, desired)
        # Receding with hysteresis: it starts when the range opens faster than
        # receding_speed and ends only when it closes faster than that (a cut-in car
        # settling in front hovers around zero).
        closing = 0.0 if threat is None else closing_speed(ego, threat)
        if threat is None or closing > p.receding_speed:
            self._receding = False
        elif closing < -p.receding_speed:
            self._receding = True
        receding = self._receding
        if self._passing is not None and threat is not None and self._passing[0] is not None \
                and _same(threat, self._passing[0]):
            # A warning about the stopped car being passed is the pass itself (at most
            # pass_speed, the collision rows keeping clear of it), not a new hazard: slowing
            # for it on the way out made two more level changes for the same car (CCRs), and
            # REACT's level 2 at 1.2 m/s beside it ended the pass (R157 cut-out).
            level = 0
        if receding and (level == 1 or (direction in REAR and along_speed(ego, threat) < 0.0)):
            # A warning about a threat that is already pulling away is resolved; so is one
            # behind driving the other way at any level (an oncoming car gone by): escaping
            # forward from it would only speed the ego up. (A follower the ego has outrun
            # still is one: it stays rear until the escape rules let it go.)
            level = 0
        # The backstop under REACT: a lead in the lane that needs more braking than the
        # mode allows raises the level, whatever REACT's field says yet (a lead braking at
        # 6 m/s² 12 m ahead at 72 km/h was warned of 1.1 s late, and the constant-velocity
        # prediction does not see it brake).
        # It lets go with hysteresis: at half the braking that raised it.
        found = _lead(ego, others, road, p.cut_in_time)
        if self._passing is not None and found is not None and self._passing[0] is not None \
                and _same(found[0], self._passing[0]):
            found = None  # the car being passed is kept clear of by the collision rows, not braked for
        forced = 0
        if found is not None:
            need = required_deceleration(ego.speed, *found[1], p.standstill_gap)
            limits = (p.nominal.max_brake, p.decelerate.max_brake)
            forced = 2 if need > limits[1] else 1 if need > limits[0] else 0
            if self._forced and need > 0.5 * limits[self._forced - 1]:
                forced = max(forced, self._forced)
            if forced:  # a lead that needs braking outranks a threat behind: it cannot be escaped forward
                level, direction, threat = max(level, forced), "F", found[0]
        self._forced = forced
        # A lead still closed on is a threat not yet resolved: decelerate is not left for
        # nominal while it lasts (its ending and starting again made 5 level changes in
        # one smooth approach to a slower car).
        pressing = found is not None and ego.speed - found[1][1] > p.receding_speed
        level, direction = self._held_level(level, direction, receding, pressing)
        if level == 2 and not (direction in REAR and self._passing is not None
                               and _over(ego, road, self._passing[2])):
            # An emergency ends a pass, its own lanes d*'s — except one from behind once the
            # ego is over the line: the rear rules answer it in the pass's lanes (its band
            # back to the first lane left the ego braking-free 4.5 m behind the stopped car)
            self._passing = None
        else:
            self._update_pass(ego, others, road)  # at any level: a lane that stops being clear ends it
        if level == 0:
            if self._passing is not None:
                return self._pass(ego, others, road, desired, direction)
            if ego.speed < p.standstill_speed and stopped_ahead(ego, others, road, p):
                return self._hold(ego, others, road, desired, direction)
            self._held_for, self._held_behind = 0, None
            return self._nominal(ego, desired, 0, others, road, nearness if direction in AHEAD else 0.0)
        rear = direction in REAR
        state = "rear" if rear else ("emergency" if level == 2 else "decelerate")
        if state != self.state or (state == "rear" and level != self._entered_level):
            self._enter(state, level, ego, desired)
            self._threat = None
        self._nominal_target = None
        if threat is not None:
            # the participant this warning is about: the latest one (d* may turn to the
            # road for a step while the threat is still there)
            self._threat = threat
        self._watched = None
        if state == "rear":
            target = self._latched
            if level == 2:
                target = max(target, ego.speed)  # gaining speed: the latched gain is the floor
            # Escaping forward, but not into the lead: gaining speed up to what following it
            # allows, and never braking (a rear escape at +1.4 m/s² to 1.5 s behind a lead
            # that the ego then braked for again: 5 level changes, chain braking).
            target = min(target, max(self._following(ego, lead_in_lane(ego, others, road)), ego.speed))
            # and no braking at all: braking still in force for an earlier threat is released
            # at the jerk limit (the optimiser's rate cost let it fade over 0.5 s in front of
            # a car closing from behind)
            # Stopped behind a stopped car there is nowhere forward to escape to: it holds (the
            # escape crept 2.2 m up to a broken-down car while a car passed in the next lane).
            blocked = (self._passing is None and ego.speed < p.standstill_speed
                       and stopped_ahead(ego, others, road, p))
            return self._passed_lanes(Decision("rear", level, level if level == 2 else 0, direction,
                                               0.0 if blocked else target, min_accel=0.0,
                                               max_accel=0.0 if blocked else None))
        if state == "emergency":
            if threat is None and self._threat is not None:
                # d* on the road for a step in a held emergency: still the participant it
                # is about (braking to 0 for the road put the ego to a full stop 36 m
                # behind a lead at 6.5 m/s, a car closing behind: chain braking)
                threat = self._threat = _same_participant(self._threat, others, p.dt)
            target = 0.0 if threat is None else max(along_speed(ego, threat), 0.0)
            if threat is not None and not _ahead_of(ego, threat):
                # a held emergency whose threat is now beside or behind (a cut-in car the
                # ego swerved past): braking to its speed would be braking for it
                target = ego.speed
            lead = lead_in_lane(ego, [threat], road) if threat is not None else None
            if lead is not None:  # braking in good time, at the comfort limit, is enough when there is room
                target = following_speed(*lead, p.emergency_decel, p.standstill_gap)
            # Swerving is for what braking cannot avoid: a lead (in the lane or cutting in)
            # that braking at evade_decel stops _CONTACT_MARGIN short of is braked for in the
            # lane (with the lanes open, the ego swerved 1.3 m away from a cut-in car it was
            # braking 2.9 m/s² for, then 1.7 m across its lane, and back; judged against the
            # 4 m standstill gap, a cut-in 9 m ahead read as a swerve that braking avoided by
            # 3 m). The lead decides even when d* names the road or another participant
            # ahead for a step; a threat beside or behind keeps the avoidance. Once the ego
            # has left its lane centre through the open lanes (0.5 m) they stay open until
            # the emergency ends: no swerve and back as the need hovers about evade_decel.
            braking_will_do = (found is not None
                               and required_deceleration(ego.speed, *found[1], _CONTACT_MARGIN) <= p.evade_decel
                               and (threat is None or _same(threat, found[0]) or _ahead_of(ego, threat)))
            open_lanes = self._lanes_open or not braking_will_do
            if open_lanes and _off_centre(ego, road) > 0.5:
                self._lanes_open = True
            return Decision("emergency", 2, 2, direction, min(target, self._latched), open_lanes=open_lanes)
        # the latched target, and no faster than following the lead allows (latched at
        # 70 % of 14 m/s, the ego closed on a car at 5.6 m/s into an emergency: CCRm)
        return self._passed_lanes(Decision("decelerate", 1, 1, direction,
                                           min(self._latched, self._following(ego, lead_in_lane(ego, others, road)),
                                               undertaking_speed(ego, others, road, p))))

    # --- internals ----------------------------------------------------------------------
    def _hold(self, ego: EgoState, others: Sequence[Participant], road: Road, desired: float,
              direction: str) -> Decision:
        """HOLD, and after ``pass_wait`` behind the same stopped vehicle with nobody ahead of
        it (and nobody on the way into the lane), the start of a pass when a lane beside is
        clear."""
        p = self.params
        if self.state != "hold":
            self._held_for, self._held_behind = 0, None
        self.state = "hold"
        self._nominal_target = None
        found = _lead(ego, others, road)
        stopped = None
        if found is not None and found[1][0] <= p.hold_distance and found[0].kind in _PASSABLE:
            stopped = found[0]
        if stopped is None or self._held_behind is None or \
                not _same(stopped, _same_participant(self._held_behind, others, p.dt) or self._held_behind):
            self._held_for = 0
        self._held_behind = stopped
        self._held_for += 1
        if (stopped is not None and self._held_for * p.dt >= p.pass_wait and not _queued(stopped, others, road, p)
                and not any(True for _ in _entering_lane(ego, others, road, p.move_off_time, crossing=True))):
            origin = road.lane_index(ego.x, ego.y)
            for lane in _passing_lanes(ego, road, origin, p.traffic_side):
                if lane_clear(ego, others, road, lane, stopped, p):
                    self._passing = (stopped, lane, origin, False)
                    return self._pass(ego, others, road, desired, direction)
        return Decision("hold", 0, 0, direction, 0.0, max_accel=0.0)

    def _update_pass(self, ego: EgoState, others: Sequence[Participant], road: Road) -> None:
        """The pass in progress one step on: out into the lane beside until
        ``pass_clearance`` past the stopped vehicle, then back into the first lane (at once
        if the vehicle moves off or is gone while the ego is over the line); ended when the
        ego is back, or when the lane beside stops being clear while the ego's body is still
        in its own lane (over the line it goes on: stopping there would leave it across the
        line)."""
        if self._passing is None:
            return
        p = self.params
        obstacle, lane, origin, back = self._passing
        here = road.lane_index(ego.x, ego.y)
        if back and here == origin and _off_centre(ego, road) < 0.5 and _settled(ego, road, origin):
            self._passing = None  # back in its lane and settled there: nominal there
            return
        now = None if obstacle is None else _same_participant(obstacle, others, p.dt)
        if now is None or now.speed > p.standstill_speed:
            # it moved off (or is gone): an ordinary participant again, and the ego, if it
            # is over the line, moves back (it stayed in the lane beside, the other way's
            # perhaps) — or, still moving across its lane, settles in it first
            self._passing = None if _settled(ego, road, origin) else (None, lane, origin, True)
            return
        if not back:
            c, s = math.cos(ego.heading), math.sin(ego.heading)
            past = -(c * (now.x - ego.x) + s * (now.y - ego.y)) - 0.5 * (ego.length + now.length)
            if here == lane and past >= p.pass_clearance:
                back = True  # past it: back into the first lane (the lane beside may be the other way's)
            elif not _over(ego, road, origin) and not lane_clear(ego, others, road, lane, now, p):
                self._passing = None  # not over the line yet and the lane is no longer clear: wait again
                return
        self._passing = (now, lane, origin, back)

    def _pass(self, ego: EgoState, others: Sequence[Participant], road: Road, desired: float,
              direction: str) -> Decision:
        """The decision of the pass in progress (:meth:`_update_pass`)."""
        p = self.params
        if self.state != "pass":
            self._nominal_target = None
            self._gap_cap = None
        self.state = "pass"
        _, lane, origin, back = self._passing
        into = origin if back else lane
        # pass_speed is for going past the stopped car: past it, on the way back, the ego
        # speeds up as it moves over (held to 30 km/h until it had settled in its lane, it
        # braked for the cap and then sped up: an acceleration reversal within 1 s)
        cap = desired if back else min(desired, p.pass_speed)
        target = min(cap, self._following(ego, _lead_in(ego, others, road, into)))
        beside = _lead_in(ego, others, road, lane) if back and _over(ego, road, origin) else None
        if beside is not None:
            # still partly in the lane beside on the way back: a slower car ahead there is
            # followed too (speeding up towards one at walking pace brought REACT's level 2
            # half-way back, which ended the pass)
            target = min(target, following_speed(*beside, p.follow_decel, p.standstill_gap, p.follow_time))
        return self._passed_lanes(Decision("pass", 0, 0, direction, target, max_lateral_accel=p.pass_lateral_accel))

    def _passed_lanes(self, decision: Decision) -> Decision:
        """``decision`` in the lanes of a pass in progress (a warning during it keeps them):
        the lane it moves into, the band spanning both."""
        if self._passing is None:
            return decision
        _, lane, origin, back = self._passing
        return dataclasses.replace(decision, lane=origin if back else lane, via=lane if back else origin)

    def _following(self, ego: EgoState, lead: tuple[float, float, float] | None) -> float:
        """The speed cap of following ``lead`` (gap, speed, acceleration; None: no lead, no
        cap): Gipps' safe speed, braking at ``follow_decel`` after ``follow_time`` of
        reaction, whose steady gap is the time gap ``standstill_gap + follow_time × v``.
        After a state change a time gap that is too short is restored gently: that part of
        the cap comes down from the speed at the change at ``gap_ramp``, never above
        braking at ``follow_decel`` from now on (at once, the ego braked 2.5 m/s² after a
        chain-braking emergency, for a gap that needed 0.4, with a car closing behind).
        Too close behind a faster lead that is not braking the gap opens by itself: no
        braking to open it (that lowered REACT's reference energy, raised R_t and brought a
        second emergency: R157 cut-in)."""
        if lead is None:
            self._gap_cap = None
            return math.inf
        p = self.params
        cap = following_speed(*lead, p.follow_decel, p.standstill_gap, p.follow_time)
        if self._gap_cap is not None:
            self._gap_cap -= p.gap_ramp * p.dt
            if self._gap_cap <= cap:  # caught up with the time gap's own cap: ramp over
                self._gap_cap = None
            else:
                cap = min(self._gap_cap, following_speed(*lead, p.follow_decel, p.standstill_gap))
        faster = lead[1] >= ego.speed and lead[2] >= -_BRAKING
        return max(cap, ego.speed) if faster else cap

    def _watch(self, ego: EgoState, others: Sequence[Participant]) -> bool:
        """Is the watched threat (see :meth:`_nominal`) still ahead and not pulling away?
        Released for good once it is gone, passed (its centre no longer ahead of the ego's
        front), receding, or watched for ``watch_time``."""
        if self._watched is None:
            return False
        now = _same_participant(self._watched, others, self.params.dt)
        self._watched_for += 1
        if (now is None or not _ahead_of(ego, now) or closing_speed(ego, now) < -self.params.receding_speed
                or self._watched_for * self.params.dt > self.params.watch_time):
            self._watched = None  # ... or watched long enough: a car in the next lane at the ego's speed is never passed
            return False
        self._watched = now
        return True

    def _held_level(self, level: int, direction: str, receding: bool, pressing: bool = False) -> tuple[int, str]:
        """REACT's level with hysteresis: a higher level is taken at once, a lower one after
        ``level_hold`` — or at once when the threat recedes and the held level is ≤ 1; a
        held level 1 is not left for 0 while a lead is ``pressing`` (still closed on)."""
        if level >= self._level:
            self._level, self._direction, self._lower_for = level, direction, 0
            return level, direction
        self._lower_for += 1
        expired = self._lower_for > self._hold_steps and not (pressing and self._level == 1 and level == 0)
        if expired or (receding and self._level <= 1):
            self._level, self._direction, self._lower_for = level, direction, 0
            return level, direction
        # Held: the level stays, d* is REACT's current one while it still warns.
        return self._level, direction if level >= 1 else self._direction

    def _enter(self, state: str, level: int, ego: EgoState, desired: float) -> None:
        p = self.params
        self.state, self._entered_level = state, level
        self._gap_cap = ego.speed + p.gap_ramp * p.dt  # a time gap too short is restored gently from here
        self._lanes_open = False
        if state == "decelerate":
            self._latched = p.decelerate.speed_factor * min(desired, ego.speed)
        elif state == "emergency":
            self._latched = ego.speed
        else:  # rear: keep the speed (level 1) or gain some (level 2), never less than desired
            gain = p.emergency.rear_speed_gain if level == 2 else 0.0
            self._latched = max(ego.speed + gain, min(desired, ego.speed))

    def _nominal(self, ego: EgoState, desired: float, warning: int, others, road, nearness: float = 0.0) -> Decision:
        """Nominal: the desired speed, approached from above at ``target_ramp`` (after a
        rear escape the ego comes back down gently instead of braking at the comfort
        limit into the car behind), never above :meth:`_following` behind a lead in the
        lane (without a cap, once REACT calmed down after an emergency the ego sped up
        towards the stopped car again) nor above :func:`undertaking_speed`; no
        acceleration while a warning's threat is watched (:meth:`_watch`)."""
        if self.state != "nominal":
            self._nominal_target = max(ego.speed, desired)
            self._escaped = self.state == "rear"
            warned = self.state in ("decelerate", "emergency") and self._threat is not None
            self._watched, self._watched_for = (self._threat if warned else None), 0
            self._gap_cap = ego.speed + self.params.gap_ramp * self.params.dt
        self.state = "nominal"
        previous = desired if self._nominal_target is None else self._nominal_target
        target = max(desired, previous - self.params.target_ramp * self.params.dt)
        self._nominal_target = target
        # No speeding up towards the threat a warning has just ended about while it is still
        # ahead and not pulling away: slowing had ended the warning, speeding up brought it
        # back — 7 level changes passing a van parked in the next lane. (Not a lower target:
        # one at the speed the warning ended at left the REACT cost alone to pull the speed,
        # and at 2 m/s it kept braking, to 0.4 m/s beside the van.)
        watching = self._watch(ego, others)
        follower = follower_in_lane(ego, others, road) if self._escaped else None
        if follower is not None and follower[0] < follower[1] * self.params.follower_time:
            # After a rear escape, not slower than the car behind while it stays within
            # ``follower_time``: coming down to the desired speed in front of it brought
            # the same warning back every 9 s (7 level changes in 30 s).
            target = max(target, follower[1])
        else:
            self._escaped = False
        target = min(target, undertaking_speed(ego, others, road, self.params))
        lead = lead_in_lane(ego, others, road)
        following = self._following(ego, lead)
        if lead is not None:
            if following < target and ego.speed - lead[1] > self.params.receding_speed:
                # Closing on a lead that limits the speed: no speeding up towards it. Within
                # the cap alone the ego sped up after each warning and was warned again —
                # 8 level changes approaching a slower car (CCRm).
                following = min(following, ego.speed)
                if nearness >= 1.0 - self.params.warning_margin:
                    # REACT is near a warning, d* ahead (the caller passes 0 otherwise): stop
                    # closing. Within the time gap REACT still warned about a lead braking
                    # gently in stop-and-go traffic (its preview keeps the ego's speed): the
                    # tailgating it replaced had matched the lead's speed.
                    following = min(following, max(lead[1], 0.0))
            target = min(target, following)
        return Decision("nominal", warning, 0, self._direction, target, max_accel=0.0 if watching else None)
