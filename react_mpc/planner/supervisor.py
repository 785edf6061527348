"""The mode supervisor: REACT's warning, step by step, turned into a driving decision.

REACT is stateless: every step it grades the scene afresh. Fed straight into the
constraint modes, that made the planner drive like no passenger would accept — braking
in front of a car closing from behind, braking to a stop for a cut-in car already
pulling away, creeping up to a stopped car, and switching modes a dozen times in a
hazard. The supervisor is the small state machine between the warning and the mode.

A step is: the **level filter** (:class:`LevelFilter`: the car being passed ignored,
receding threats resolved, the required-deceleration backstop, hysteresis) → the pass
moved on (:mod:`react_mpc.planner.passing`) → the standstill timer (which may start a
pass from HOLD) → the **state** (:func:`next_state`, the table below) → the state's
**entry action** on a change → the state's **target rule** → a :class:`Decision`, the only thing :func:`react_mpc.planner.modes.select_mode` turns
into bounds. The state follows from the filtered level and the scene whatever the state
was; memory lives in the filter (the held level), the pass, the standstill timer and the
latched targets. The table (generated from :data:`TRANSITIONS`, checked by a test):

.. code-block:: text

    state       when (the first row that holds, from any state)
    PASS        level 0, a pass in progress (started in HOLD after pass_wait, a lane beside clear)
    HOLD        level 0, stopped behind a participant stopped in (or entering) the lane
    NOMINAL     level 0 otherwise
    REAR        level ≥ 1, d* behind (also over the line in a pass, at level 2)
    EMERGENCY   level 2, d* ahead or beside (ends a pass)
    DECELERATE  level 1, d* ahead or beside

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
  in its first lane (near its centre, drifting across it slower than ``passing.SETTLED_DRIFT``).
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
import enum
import math
from dataclasses import dataclass
from typing import Callable, NamedTuple

from ..risk.riskmap import AHEAD_SECTORS, REAR_SECTORS
from ..params import VehicleParameters, vehicle_parameters
from ..scene import EgoState, Participant
from ..traffic import Lead, Traffic, along_speed, closing_speed, find_again, same
from .config import ControllerParameters
from .following import following_speed, required_deceleration, undertaking_speed
from .passing import PASSABLE, Pass, Phase, advance as advance_pass, start as start_pass

#: A lead decelerating harder than this [m/s²] is braking: its gap will not open by itself.
_BRAKING = 0.5
#: Braking "will do" when it stops this short of the lead [m] (an emergency's swerve test).
_CONTACT_MARGIN = 1.0


class State(enum.StrEnum):
    """The supervisor's states; the value is the plan's mode name."""

    NOMINAL = "nominal"
    DECELERATE = "decelerate"
    EMERGENCY = "emergency"
    REAR = "rear"
    HOLD = "hold"
    PASS = "pass"


#: The states, in the order of the table (names as the plans report them).
STATES = tuple(state.value for state in State)


class Situation(NamedTuple):
    """What the state is chosen from: the filtered level and the scene's standing facts."""

    level: int  # the warning level after the level filter (0, 1, 2)
    behind: bool  # d* points behind (B, RL, RR)
    passing: bool  # a pass is in progress (or starts now, from HOLD)
    held: bool  # stopped behind a participant stopped in the lane, or on its way into it


class Transition(NamedTuple):
    state: State
    when: str  # the condition, as the table shows it
    holds: Callable[[Situation], bool]


#: The state machine: the first row whose condition holds gives the state, from any state.
TRANSITIONS = (
    Transition(State.PASS, "level 0, a pass in progress (started in HOLD after pass_wait, a lane beside clear)", lambda s: s.level == 0 and s.passing),
    Transition(State.HOLD, "level 0, stopped behind a participant stopped in (or entering) the lane",
               lambda s: s.level == 0 and s.held),
    Transition(State.NOMINAL, "level 0 otherwise", lambda s: s.level == 0),
    Transition(State.REAR, "level ≥ 1, d* behind (also over the line in a pass, at level 2)",
               lambda s: s.behind),
    Transition(State.EMERGENCY, "level 2, d* ahead or beside (ends a pass)", lambda s: s.level == 2),
    Transition(State.DECELERATE, "level 1, d* ahead or beside", lambda s: True),
)


def next_state(situation: Situation) -> State:
    """The state for ``situation``: the first row of :data:`TRANSITIONS` that holds."""
    return next(row.state for row in TRANSITIONS if row.holds(situation))


def transition_table() -> str:
    """:data:`TRANSITIONS` as the text table of the module docstring."""
    width = max(len(row.state) for row in TRANSITIONS)
    lines = [f"    {'state':<{width}}  when (the first row that holds, from any state)"]
    lines += [f"    {row.state.value.upper():<{width}}  {row.when}" for row in TRANSITIONS]
    return "\n".join(lines)


@dataclass(frozen=True)
class Decision:
    """What the planner does this step: the one source of its constraint mode."""

    state: State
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
    swerve_speed: float | None = None  # the target instead of target_speed wherever the mode opens a lane (choice 71) [m/s]

    def __post_init__(self) -> None:
        if self.state not in STATES:  # a State, or its name
            raise ValueError(f"Decision.state must be one of {', '.join(STATES)}, got {self.state!r}")
        object.__setattr__(self, "state", State(self.state))


class Filtered(NamedTuple):
    """REACT's warning after the level filter."""

    level: int
    direction: str
    threat: Participant | None  # the participant behind d* (None: the road)
    lead: Lead | None  # the backstop's lead (in the lane or cutting in; not the car being passed)


class LevelFilter:
    """REACT's level made fit to drive by (the module docstring's first rules): a warning
    about the car being passed is the pass itself; one about a receding threat is
    resolved; the backstop raises the level for a lead that needs more braking than the
    mode has; and a lower level is taken only after ``level_hold``."""

    def __init__(self, params: ControllerParameters):
        self.params = params
        self.reset()

    def reset(self) -> None:
        self._level, self._direction = 0, "F"  # the held level and its d*
        self._lower_for = 0  # steps REACT has been below the held level
        self._receding = False
        self._forced = 0  # the level the backstop raised

    @property
    def direction(self) -> str:
        """The held level's d*."""
        return self._direction

    def __call__(self, level: int, direction: str, threat: Participant | None, traffic: Traffic,
                 current: Pass | None) -> Filtered:
        p, ego = self.params, traffic.ego
        # Receding with hysteresis: it starts when the range opens faster than
        # receding_speed and ends only when it closes faster than that (a cut-in car
        # settling in front hovers around zero).
        closing = 0.0 if threat is None else closing_speed(ego, threat)
        if threat is None or closing > p.levels.receding_speed:
            self._receding = False
        elif closing < -p.levels.receding_speed:
            self._receding = True
        receding = self._receding
        if current is not None and current.concerns(threat):
            # A warning about the stopped car being passed is the pass itself (at most
            # pass_speed, the collision rows keeping clear of it), not a new hazard: slowing
            # for it on the way out made two more level changes for the same car (CCRs), and
            # REACT's level 2 at 1.2 m/s beside it ended the pass (R157 cut-out).
            level = 0
        if receding and (level == 1 or (direction in REAR_SECTORS and along_speed(ego, threat) < 0.0)):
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
        found = traffic.lead(p.levels.cut_in_time)
        if current is not None and found is not None and current.concerns(found.participant):
            found = None  # the car being passed is kept clear of by the collision rows, not braked for
        forced = 0
        if found is not None:
            need = required_deceleration(ego.speed, *found.motion, p.following.standstill_gap)
            limits = (p.nominal.max_brake, p.decelerate.max_brake)
            forced = 2 if need > limits[1] else 1 if need > limits[0] else 0
            if self._forced and need > 0.5 * limits[self._forced - 1]:
                forced = max(forced, self._forced)
            if forced:  # a lead that needs braking outranks a threat behind: it cannot be escaped forward
                level, direction, threat = max(level, forced), "F", found.participant
        self._forced = forced
        # A lead still closed on is a threat not yet resolved: decelerate is not left for
        # nominal while it lasts (its ending and starting again made 5 level changes in
        # one smooth approach to a slower car).
        pressing = found is not None and ego.speed - found.speed > p.levels.receding_speed
        level, direction = self._held(level, direction, receding, pressing)
        return Filtered(level, direction, threat, found)

    def _held(self, level: int, direction: str, receding: bool, pressing: bool) -> tuple[int, str]:
        """REACT's level with hysteresis: a higher level is taken at once, a lower one after
        ``level_hold`` — or at once when the threat recedes and the held level is ≤ 1; a
        held level 1 is not left for 0 while a lead is ``pressing`` (still closed on)."""
        if level >= self._level:
            self._level, self._direction, self._lower_for = level, direction, 0
            return level, direction
        self._lower_for += 1
        hold_steps = int(round(self.params.levels.level_hold / self.params.dt))
        expired = self._lower_for > hold_steps and not (pressing and self._level == 1 and level == 0)
        if expired or (receding and self._level <= 1):
            self._level, self._direction, self._lower_for = level, direction, 0
            return level, direction
        # Held: the level stays, d* is REACT's current one while it still warns.
        return self._level, direction if level >= 1 else self._direction


class Supervisor:
    """The state machine of the module docstring; one per planner, ``reset`` per episode."""

    def __init__(self, params: ControllerParameters, vehicle: VehicleParameters | None = None):
        self.params = params
        # the emergency mode's full braking for this vehicle: what decides a swerve at speed
        vehicle = vehicle_parameters() if vehicle is None else vehicle
        self._full_braking = min(params.emergency.max_brake, vehicle.max_brake)
        self.filter = LevelFilter(params)
        self.reset()

    def reset(self) -> None:
        self.state = State.NOMINAL
        self.filter.reset()
        self.passing: Pass | None = None  # the pass in progress
        self._entered_level = 0  # the level a warning state was entered at
        self._latched = 0.0  # the target latched on entry [m/s]
        self._threat: Participant | None = None  # the participant the current warning state is about
        self._lanes_open = False  # this emergency has opened the adjacent lanes
        self._nominal_target: float | None = None  # nominal's target, ramping down to the desired speed [m/s]
        self._escaped = False  # nominal after a rear escape, the car behind still close
        self._watched: Participant | None = None  # the threat of a warning just ended, still ahead
        self._watched_for = 0  # steps the watched threat has been watched
        self._gap_cap: float | None = None  # after a state change: the time-gap cap ramping down [m/s]
        self._held_for = 0  # steps held behind the same stopped participant
        self._held_behind: Participant | None = None

    def decide(self, level: int, direction: str, threat: Participant | None, traffic: Traffic, desired: float,
               nearness: float = 0.0) -> Decision:
        """The decision for REACT's ``level`` and ``direction`` this step in the scene
        ``traffic`` (the step's snapshot of the ego, the participants and the road);
        ``threat`` is the participant behind d* (None: the road), ``desired`` the desired
        speed [m/s], ``nearness`` how close REACT is to a warning: its largest preview R_t
        over T1' (1: at the threshold)."""
        p, ego = self.params, traffic.ego
        if not p.mode_selection:  # the plain tracking MPC of the ablation: the desired speed, nothing else
            self.state = State.NOMINAL
            return Decision(State.NOMINAL, level, 0, direction, desired)
        level, direction, threat, lead = self.filter(level, direction, threat, traffic, self.passing)
        behind = direction in REAR_SECTORS
        if level == 2 and not (behind and self.passing is not None and traffic.over(self.passing.origin)):
            # An emergency ends a pass, its own lanes d*'s — except one from behind once the
            # ego is over the line: the rear rules answer it in the pass's lanes (its band
            # back to the first lane left the ego braking-free 4.5 m behind the stopped car)
            self.passing = None
        elif self.passing is not None:
            self.passing = advance_pass(self.passing, traffic, p)  # at any level: a lane no longer clear ends it
        held = level == 0 and self._stopped_behind(traffic)
        started = self._pass_after_standstill(traffic, held)
        if started is not None:
            self.passing = started
        state = next_state(Situation(level, behind, self.passing is not None, held))
        if state != self.state or (state is State.REAR and level != self._entered_level):
            self._enter(state, level, ego, desired)
        self.state = state
        if threat is not None and state in (State.DECELERATE, State.EMERGENCY, State.REAR):
            # the participant this warning is about: the latest one (d* may turn to the
            # road for a step while the threat is still there)
            self._threat = threat
        if state is State.NOMINAL:
            decision = self._nominal(traffic, desired, nearness if direction in AHEAD_SECTORS else 0.0)
        elif state is State.HOLD:
            decision = Decision(State.HOLD, 0, 0, direction, 0.0, max_accel=0.0)
        elif state is State.PASS:
            decision = self._pass(traffic, desired, direction)
        elif state is State.REAR:
            decision = self._rear(traffic, level, direction)
        elif state is State.EMERGENCY:
            decision = self._emergency(traffic, direction, threat, lead)
        else:
            decision = self._decelerate(traffic, direction)
        return self._in_pass_lanes(decision)

    def escalated(self, decision: Decision, ego: EgoState, desired: float) -> Decision:
        """The emergency that replaces ``decision`` when its mode cannot keep the plan
        collision-free (the planner's escalation; no memory changes): full braking — to
        the threat's speed when the supervisor is already in its emergency —, or forward
        for a threat behind, with the lanes open and the pass's lanes kept."""
        if decision.state in (State.EMERGENCY, State.REAR):
            target = decision.target_speed
        else:
            mode = self.params.emergency
            target = desired if mode.target == "desired" else mode.speed_factor * min(desired, ego.speed)
            if decision.direction in REAR_SECTORS and mode.rear_accel > 0.0:
                target = ego.speed + mode.rear_speed_gain
        return Decision(State.EMERGENCY, decision.warning, 2, decision.direction, target, lane=decision.lane,
                        via=decision.via, swerve_speed=decision.swerve_speed)

    # --- entry actions ------------------------------------------------------------------
    def _enter(self, state: State, level: int, ego: EgoState, desired: float) -> None:
        """The entry action of ``state`` (from ``self.state``). HOLD has none (the
        standstill timer counts from it); a PASS starts with no time-gap ramp; every other
        state restores a time gap that is too short gently from the speed at entry."""
        p = self.params
        if state is State.HOLD:
            return
        self._gap_cap = None if state is State.PASS else ego.speed + p.following.gap_ramp * p.dt
        if state is State.NOMINAL:
            self._nominal_target = max(ego.speed, desired)
            self._escaped = self.state is State.REAR
            warned = self.state in (State.DECELERATE, State.EMERGENCY) and self._threat is not None
            self._watched, self._watched_for = (self._threat if warned else None), 0
        elif state is not State.PASS:  # a warning state: latch its target
            self._entered_level, self._lanes_open, self._threat = level, False, None
            if state is State.DECELERATE:
                self._latched = p.decelerate.speed_factor * min(desired, ego.speed)
            elif state is State.EMERGENCY:
                self._latched = ego.speed
            else:  # rear: keep the speed (level 1) or gain some (level 2), never less than desired
                gain = p.emergency.rear_speed_gain if level == 2 else 0.0
                self._latched = max(ego.speed + gain, min(desired, ego.speed))

    # --- target rules -------------------------------------------------------------------
    def _nominal(self, traffic: Traffic, desired: float, nearness: float) -> Decision:
        """Nominal: the desired speed, approached from above at ``target_ramp`` (after a
        rear escape the ego comes back down gently instead of braking at the comfort
        limit into the car behind), never above :meth:`_following` behind a lead in the
        lane (without a cap, once REACT calmed down after an emergency the ego sped up
        towards the stopped car again) nor above :func:`undertaking_speed`; no
        acceleration while a warning's threat is watched (:meth:`_watch`)."""
        p, ego = self.params, traffic.ego
        previous = desired if self._nominal_target is None else self._nominal_target
        target = max(desired, previous - p.following.target_ramp * p.dt)
        self._nominal_target = target
        # No speeding up towards the threat a warning has just ended about while it is still
        # ahead and not pulling away: slowing had ended the warning, speeding up brought it
        # back — 7 level changes passing a van parked in the next lane. (Not a lower target:
        # one at the speed the warning ended at left the REACT cost alone to pull the speed,
        # and at 2 m/s it kept braking, to 0.4 m/s beside the van.)
        watching = self._watch(traffic)
        follower = traffic.follower() if self._escaped else None
        if follower is not None and follower.gap < follower.speed * p.following.follower_time:
            # After a rear escape, not slower than the car behind while it stays within
            # ``follower_time``: coming down to the desired speed in front of it brought
            # the same warning back every 9 s (7 level changes in 30 s).
            target = max(target, follower.speed)
        else:
            self._escaped = False
        target = min(target, undertaking_speed(traffic, p.following))
        lead = traffic.lead()
        following = self._following(ego, lead)
        if lead is not None:
            if following < target and ego.speed - lead.speed > p.levels.receding_speed:
                # Closing on a lead that limits the speed: no speeding up towards it. Within
                # the cap alone the ego sped up after each warning and was warned again —
                # 8 level changes approaching a slower car (CCRm).
                following = min(following, ego.speed)
                if nearness >= 1.0 - p.levels.warning_margin:
                    # REACT is near a warning, d* ahead (the caller passes 0 otherwise): stop
                    # closing. Within the time gap REACT still warned about a lead braking
                    # gently in stop-and-go traffic (its preview keeps the ego's speed): the
                    # tailgating it replaced had matched the lead's speed.
                    following = min(following, max(lead.speed, 0.0))
            target = min(target, following)
        return Decision(State.NOMINAL, 0, 0, self.filter.direction, target, max_accel=0.0 if watching else None)

    def _decelerate(self, traffic: Traffic, direction: str) -> Decision:
        """DECELERATE: the target latched at entry, and no faster than following the lead
        allows (latched at 70 % of 14 m/s, the ego closed on a car at 5.6 m/s into an
        emergency: CCRm) nor than passing on the right allows."""
        cap = min(self._latched, self._following(traffic.ego, traffic.lead()),
                  undertaking_speed(traffic, self.params.following))
        return Decision(State.DECELERATE, 1, 1, direction, cap)

    def _rear(self, traffic: Traffic, level: int, direction: str) -> Decision:
        """REAR: keep the speed latched at entry, or gain some at level 2, never braking."""
        p, ego = self.params, traffic.ego
        target = self._latched
        if level == 2:
            target = max(target, ego.speed)  # gaining speed: the latched gain is the floor
        # Escaping forward, but not into the lead: gaining speed up to what following it
        # allows, and never braking (a rear escape at +1.4 m/s² to 1.5 s behind a lead
        # that the ego then braked for again: 5 level changes, chain braking).
        target = min(target, max(self._following(ego, traffic.lead()), ego.speed))
        # and no braking at all: braking still in force for an earlier threat is released
        # at the jerk limit (the optimiser's rate cost let it fade over 0.5 s in front of
        # a car closing from behind)
        # Stopped behind a stopped car there is nowhere forward to escape to: it holds (the
        # escape crept 2.2 m up to a broken-down car while a car passed in the next lane).
        blocked = self._stopped_behind(traffic)
        return Decision(State.REAR, level, level if level == 2 else 0, direction, 0.0 if blocked else target,
                        min_accel=0.0, max_accel=0.0 if blocked else None)

    def _emergency(self, traffic: Traffic, direction: str, threat: Participant | None, lead: Lead | None) -> Decision:
        """EMERGENCY: brake towards the threat's speed, in good time; swerve only when
        braking will not do."""
        p, ego = self.params, traffic.ego
        if threat is None and self._threat is not None:
            # d* on the road for a step in a held emergency: still the participant it
            # is about (braking to 0 for the road put the ego to a full stop 36 m
            # behind a lead at 6.5 m/s, a car closing behind: chain braking)
            threat = self._threat = find_again(self._threat, traffic.others, p.dt)
        target = 0.0 if threat is None else max(along_speed(ego, threat), 0.0)
        if threat is not None and not traffic.is_ahead(threat):
            # a held emergency whose threat is now beside or behind (a cut-in car the
            # ego swerved past): braking to its speed would be braking for it
            target = ego.speed
        ahead = traffic.lead(among=[threat]) if threat is not None else None
        if ahead is not None:  # braking in good time, at the comfort limit, is enough when there is room
            target = following_speed(*ahead.motion, p.following.emergency_decel, p.following.standstill_gap)
        # Swerving is for what braking cannot avoid: a lead (in the lane or cutting in)
        # that braking at evade_decel stops _CONTACT_MARGIN short of is braked for in the
        # lane (with the lanes open, the ego swerved 1.3 m away from a cut-in car it was
        # braking 2.9 m/s² for, then 1.7 m across its lane, and back; judged against the
        # 4 m standstill gap, a cut-in 9 m ahead read as a swerve that braking avoided by
        # 3 m). The lead decides even when d* names the road or another participant
        # ahead for a step; a threat beside or behind keeps the avoidance. Once the ego
        # has left its lane centre through the open lanes (0.5 m) they stay open until
        # the emergency ends: no swerve and back as the need hovers about evade_decel.
        evade = p.following.evade_decel
        braking_will_do = (lead is not None
                           and required_deceleration(ego.speed, *lead.motion, _CONTACT_MARGIN) <= evade
                           and (threat is None or same(threat, lead.participant) or traffic.is_ahead(threat)))
        open_lanes = self._lanes_open or not braking_will_do
        if open_lanes and traffic.off_centre() > 0.5:
            self._lanes_open = True
        # Design choice 71: where a lane opens, the swerve is the avoidance — when even full
        # braking would not stop short of the threat, or once the ego is out of the threat's
        # lane — and a target of stopping behind the car swerved round (or of its speed,
        # beside it) only made the plan brake through the lane change. Where full braking
        # would do, the target stands until then: held at speed from the first need of more
        # than evade_decel, the ego swerved close past a lead braking hard (chain braking).
        # A threat on the road (None) keeps its target. Where no lane opens (select_mode),
        # the target stands.
        if ahead is not None:
            swerving = open_lanes and required_deceleration(ego.speed, *ahead.motion, _CONTACT_MARGIN) > \
                self._full_braking
        else:
            swerving = threat is not None and self._lanes_open
        return Decision(State.EMERGENCY, 2, 2, direction, min(target, self._latched), open_lanes=open_lanes,
                        swerve_speed=min(ego.speed, self._latched) if swerving else None)

    def _pass(self, traffic: Traffic, desired: float, direction: str) -> Decision:
        """PASS: round the stopped vehicle at up to ``pass_speed``, as a planned lane change."""
        p, ego, current = self.params, traffic.ego, self.passing
        back = current.phase is Phase.BACK
        # pass_speed is for going past the stopped car: past it, on the way back, the ego
        # speeds up as it moves over (held to 30 km/h until it had settled in its lane, it
        # braked for the cap and then sped up: an acceleration reversal within 1 s)
        cap = desired if back else min(desired, p.passing.pass_speed)
        target = min(cap, self._following(ego, traffic.lead(lane=current.into)))
        beside = traffic.lead(lane=current.lane) if back and traffic.over(current.origin) else None
        if beside is not None:
            # still partly in the lane beside on the way back: a slower car ahead there is
            # followed too (speeding up towards one at walking pace brought REACT's level 2
            # half-way back, which ended the pass)
            f = p.following
            target = min(target, following_speed(*beside.motion, f.follow_decel, f.standstill_gap, f.follow_time))
        return Decision(State.PASS, 0, 0, direction, target, max_lateral_accel=p.passing.pass_lateral_accel)

    # --- memory -------------------------------------------------------------------------
    def _pass_after_standstill(self, traffic: Traffic, held: bool) -> Pass | None:
        """The standstill timer: counts the steps held behind the same stopped vehicle,
        from entering HOLD (a step not held, or the first held one after another state —
        a pass given up included —, restarts it) and, after ``pass_wait`` behind one with
        nobody ahead of it and nobody on the way into the lane, returns the pass that
        starts through a clear lane beside (else None)."""
        p = self.params
        if not held or self.state is not State.HOLD:
            self._held_for, self._held_behind = 0, None
        if not held:
            return None
        found = traffic.lead()
        stopped = None
        if found is not None and found.gap <= p.standstill.hold_distance and found.participant.kind in PASSABLE:
            stopped = found.participant
        if stopped is None or self._held_behind is None or \
                not same(stopped, find_again(self._held_behind, traffic.others, p.dt) or self._held_behind):
            self._held_for = 0
        self._held_behind = stopped
        self._held_for += 1
        if (stopped is not None and self._held_for * p.dt >= p.passing.pass_wait
                and not traffic.queued(stopped, p.standstill.hold_distance)
                and not any(True for _ in traffic.entering(p.standstill.move_off_time, crossing=True))):
            return start_pass(traffic, stopped, p)
        return None

    def _stopped_behind(self, traffic: Traffic) -> bool:
        """Stopped (below ``standstill_speed``), no pass in progress, behind a participant
        within ``hold_distance`` stopped in the lane or on its way into it."""
        still = self.params.standstill
        return (self.passing is None and traffic.ego.speed < still.standstill_speed
                and traffic.stopped_ahead(still.hold_distance, still.standstill_speed, still.move_off_time))

    def _in_pass_lanes(self, decision: Decision) -> Decision:
        """``decision`` in the lanes of a pass in progress (a warning during it keeps them):
        the lane it moves into, the band spanning both."""
        if self.passing is None:
            return decision
        return dataclasses.replace(decision, lane=self.passing.into, via=self.passing.via)

    def _following(self, ego: EgoState, lead: Lead | None) -> float:
        """The speed cap [m/s] of following ``lead`` (None: no lead, no cap): Gipps' safe
        speed, braking at ``follow_decel`` after ``follow_time`` of reaction, whose steady
        gap is the time gap ``standstill_gap + follow_time × v``. After a state change a
        time gap that is too short is restored gently: that part of the cap comes down
        from the speed at the change at ``gap_ramp``, never above braking at
        ``follow_decel`` from now on (at once, the ego braked 2.5 m/s² after a
        chain-braking emergency, for a gap that needed 0.4, with a car closing behind).
        Too close behind a faster lead that is not braking the gap opens by itself: no
        braking to open it (that lowered REACT's reference energy, raised R_t and brought a
        second emergency: R157 cut-in)."""
        if lead is None:
            self._gap_cap = None
            return math.inf
        f = self.params.following
        cap = following_speed(*lead.motion, f.follow_decel, f.standstill_gap, f.follow_time)
        if self._gap_cap is not None:
            self._gap_cap -= f.gap_ramp * self.params.dt
            if self._gap_cap <= cap:  # caught up with the time gap's own cap: ramp over
                self._gap_cap = None
            else:
                cap = min(self._gap_cap, following_speed(*lead.motion, f.follow_decel, f.standstill_gap))
        faster = lead.speed >= ego.speed and lead.acceleration >= -_BRAKING
        return max(cap, ego.speed) if faster else cap

    def _watch(self, traffic: Traffic) -> bool:
        """Is the watched threat (see :meth:`_nominal`) still ahead and not pulling away?
        Released for good once it is gone, passed (its centre no longer ahead of the ego's
        front), receding, or watched for ``watch_time``."""
        if self._watched is None:
            return False
        p = self.params
        now = find_again(self._watched, traffic.others, p.dt)
        self._watched_for += 1
        if (now is None or not traffic.is_ahead(now) or closing_speed(traffic.ego, now) < -p.levels.receding_speed
                or self._watched_for * p.dt > p.following.watch_time):
            self._watched = None  # ... or watched long enough: a car in the next lane at the ego's speed is never passed
            return False
        self._watched = now
        return True
