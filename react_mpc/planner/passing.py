"""Pulling out round a stopped vehicle: the pass as a value, and the rules that move it on.

A pass starts from HOLD (``planner/supervisor.py``): held ``pass_wait`` behind a vehicle
standing with nobody ahead of it in the lane (a broken-down car, not a queue), the ego
moves over into a clear lane beside (:func:`lane_clear`), goes ``pass_clearance`` past the
car, moves back into its first lane and the pass ends once it has settled there. It is a
second, small machine inside the supervisor's PASS state, with two phases::

    OUT ──(past the car by pass_clearance, or the car moved off / is gone)──▶ BACK ──(settled)──▶ ended
     ├──(the lane beside stops being clear while the ego is still in its own lane)──▶ ended
     └──(the car moves off while the ego is still settled in its lane)──▶ ended

and, in either phase, an emergency ends it unless it comes from behind once the ego is
over the line (the supervisor's rule).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, replace

from ..scene import Participant
from ..traffic import Traffic, along_speed, find_again, same
from .config import ControllerParameters, PassingParameters

#: Back in its first lane, a pass is over once the ego drifts across the road slower than
#: this [m/s]: handed over to nominal at 1.5 m/s sideways, the ego snapped into the lane at
#: nominal's 3 m/s² and overshot its centre (CCRs).
SETTLED_DRIFT = 0.25

#: The participants a pass goes round: vehicles standing in the lane (never a person on foot
#: or on a bicycle, who may move at any moment).
PASSABLE = ("car", "truck", "bus", "motorcycle", "static_obstacle")


class Phase(enum.StrEnum):
    OUT = "out"  # moving over into the lane beside and along the stopped vehicle
    BACK = "back"  # past it (or it moved off): moving back into the first lane


@dataclass(frozen=True)
class Pass:
    """A pass in progress."""

    obstacle: Participant | None  # the stopped vehicle (None once it has moved off or is gone)
    lane: int  # the lane beside, passed through
    origin: int  # the first lane, returned to
    phase: Phase = Phase.OUT

    @property
    def into(self) -> int:
        """The lane the ego is moving into now."""
        return self.origin if self.phase is Phase.BACK else self.lane

    @property
    def via(self) -> int:
        """The lane it moves over from (both are in the band)."""
        return self.lane if self.phase is Phase.BACK else self.origin

    def concerns(self, participant: Participant | None) -> bool:
        """Is ``participant`` the vehicle being passed? (Its warnings are the pass itself.)"""
        return participant is not None and self.obstacle is not None and same(participant, self.obstacle)


def settled(traffic: Traffic, lane: int) -> bool:
    """Is the ego's body in ``lane`` and its drift across the road below :data:`SETTLED_DRIFT`?"""
    return not traffic.over(lane) and abs(traffic.me.lateral_speed) < SETTLED_DRIFT


def lane_clear(traffic: Traffic, lane: int, stopped: Participant, params: PassingParameters,
               standstill_gap: float) -> bool:
    """May the ego move into ``lane`` to pass ``stopped``? Nobody in it beside the ego or
    ahead up to ``pass_clearance`` past the stopped participant; nobody behind in it who
    would reach the ego within ``pass_gap_time`` (at their speed, plus ``standstill_gap``
    [m], the following group's); nobody ahead in it coming the other way within that time."""
    ego = traffic.ego
    beyond = traffic.ahead(stopped) + 0.5 * stopped.length + params.pass_clearance
    for other in traffic.others:
        if other is stopped or same(other, stopped):
            continue
        if traffic.body(other).lane != lane and not traffic.reaches_into(other, lane):
            continue
        along = traffic.ahead(other)
        reach = 0.5 * (ego.length + other.length)
        speed = along_speed(ego, other)
        if along < -reach:  # behind: it must not reach the ego's rear within pass_gap_time
            if -along - reach < standstill_gap + params.pass_gap_time * max(speed, 0.0):
                return False
        elif along - reach <= beyond or -speed * params.pass_gap_time >= along - reach - beyond:
            return False  # beside, within the stretch of the pass, or coming the other way soon
    return True


def start(traffic: Traffic, stopped: Participant, controller: ControllerParameters) -> Pass | None:
    """The pass round ``stopped`` through the first clear lane beside the ego's (the
    overtaking side of ``traffic_side`` first), or None when none is clear."""
    origin = traffic.me.lane
    following = controller.following
    for lane in traffic.lanes_beside(origin, following.traffic_side):
        if lane_clear(traffic, lane, stopped, controller.passing, following.standstill_gap):
            return Pass(stopped, lane, origin)
    return None


def advance(current: Pass, traffic: Traffic, controller: ControllerParameters) -> Pass | None:
    """The pass one step on (None: it has ended): out into the lane beside until
    ``pass_clearance`` past the stopped vehicle, then back into the first lane (at once if
    the vehicle moves off or is gone while the ego is over the line); ended when the ego
    is back and settled, or when the lane beside stops being clear while the ego's body
    is still in its own lane (over the line it goes on: stopping there would leave it
    across the line)."""
    here = traffic.me.lane
    if current.phase is Phase.BACK and here == current.origin and traffic.off_centre() < 0.5 \
            and settled(traffic, current.origin):
        return None  # back in its lane and settled there: nominal there
    now = None if current.obstacle is None else find_again(current.obstacle, traffic.others, controller.dt)
    if now is None or now.speed > controller.standstill.standstill_speed:
        # it moved off (or is gone): an ordinary participant again, and the ego, if it is
        # over the line, moves back (it stayed in the lane beside, the other way's perhaps)
        # — or, still moving across its lane, settles in it first
        return None if settled(traffic, current.origin) else Pass(None, current.lane, current.origin, Phase.BACK)
    phase = current.phase
    if phase is Phase.OUT:
        past = -traffic.ahead(now) - 0.5 * (traffic.ego.length + now.length)
        if here == current.lane and past >= controller.passing.pass_clearance:
            phase = Phase.BACK  # past it: back into the first lane (the lane beside may be the other way's)
        elif not traffic.over(current.origin) and not lane_clear(traffic, current.lane, now, controller.passing,
                                                                 controller.following.standstill_gap):
            return None  # not over the line yet and the lane is no longer clear: wait again
    return replace(current, obstacle=now, phase=phase)
