"""More than one way out: the manoeuvre classes a step solves from when its plan fails
(design choice 70).

The OCP is solved by a local method from the shifted previous plan. Once that plan
brakes in the lane, every later solve starts in the braking basin: with a parked car
ahead and the next lane free, the planner braked into the car step after step although a
swerve within the vehicle's limits existed (issue 26; the same scene with a sampled
centre line, ``tests/planner/test_manoeuvres.py``). A plan that fails verification is
therefore solved again from one initial guess per *manoeuvre class* — a lane change into
each other lane the mode's lateral band holds — and the first of them that verifies
replaces it before the mitigation is tried.

A class is only numbers, like a mode: the mode with its tracked lane moved to the target
lane (so the lane-centre cost pulls towards the lane the guess drives into, not back into
the obstacle) and a guess that drives there at the speed in hand within the tyres' and
actuators' limits (:func:`react_mpc.planner.fallback.lane_plan`). The classes share the
compiled problem; their solves draw on ``SolverParameters.manoeuvre_iterations`` more SQP
iterations, added to what the step's budget has left, so the work stays bounded by counts,
never the clock. The class tried first is the one whose guess keeps farthest clear of the
predictions (the collision rows at the guess), the one most likely to verify.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..ocp.instance import ConstraintMode
from ..scene import Road
from ..vehicle.bicycle import KinematicBicycle
from .fallback import lane_plan


@dataclass(frozen=True, eq=False)
class Manoeuvre:
    """One manoeuvre class of a step: its ``name`` (for the plan's detail), the ``mode``
    it is solved in and the initial ``guess`` (states (N+1, 4), controls (N, 2))."""

    name: str
    mode: ConstraintMode
    guess: tuple[np.ndarray, np.ndarray]


def target_lanes(mode: ConstraintMode, road: Road) -> list[int]:
    """The lanes other than the tracked one that lie wholly inside the mode's lateral
    band, nearest first (the mode opened them: a lane behind a solid line never is)."""
    low, high = mode.lateral_band
    inside = [i for i, lane in enumerate(road.lanes)
              if i != mode.lane and lane.offset - lane.width / 2 >= low - 1e-9
              and lane.offset + lane.width / 2 <= high + 1e-9]
    return sorted(inside, key=lambda i: (abs(i - mode.lane), i))


def lane_changes(model: KinematicBicycle, x0: np.ndarray, horizon: int, mode: ConstraintMode, road: Road,
                 heading_reference: float, applied: np.ndarray) -> list[Manoeuvre]:
    """The lane-change classes of ``mode``: one per target lane (:func:`target_lanes`),
    its guess driving into that lane at the speed in hand (zero acceleration, within the
    mode's bounds): a swerve needs the tyres for steering, and the optimiser adds what
    braking the cost and the predictions ask for."""
    acceleration = min(max(0.0, mode.min_accel), mode.max_accel)
    classes = []
    for lane in target_lanes(mode, road):
        guess = lane_plan(model, x0, horizon, acceleration, road, road.lanes[lane].offset, heading_reference,
                          applied)
        classes.append(Manoeuvre(f"lane change to lane {lane}", dataclasses.replace(mode, lane=lane), guess))
    return classes
