"""A minimal closed loop for the planner tests: constant-acceleration participants,
the ego driven by the planner through the bicycle plant. (The full simulator with
behaviours and logs lives in react_mpc.sim.)"""

from __future__ import annotations

import contextlib
import dataclasses
import math

import numpy as np

from react_mpc import EgoState, Participant, Planner, Road
from react_mpc.sim.geometry import corners, overlap


def advance(p: Participant, dt: float) -> Participant:
    speed = max(p.speed + p.acceleration * dt, 0.0)
    travelled = 0.5 * (p.speed + speed) * dt
    heading = p.heading + p.yaw_rate * dt
    return dataclasses.replace(p, x=p.x + travelled * math.cos(heading), y=p.y + travelled * math.sin(heading),
                               heading=heading, speed=speed)


def run(planner: Planner, ego: EgoState, participants, road: Road, steps: int, desired_speed=None):
    """Plans and ego states of a closed-loop run."""
    plans, egos = [], [ego]
    others = list(participants)
    for _ in range(steps):
        plan = planner.step(ego, others, road, desired_speed=desired_speed)
        plans.append(plan)
        state = planner.model.step(np.array([ego.x, ego.y, ego.heading, ego.speed]), plan.controls[0])
        ego = dataclasses.replace(ego, x=state[0], y=state[1], heading=state[2], speed=state[3],
                                  acceleration=float(plan.controls[0][0]), steering=float(plan.controls[0][1]))
        egos.append(ego)
        others = [advance(p, planner.parameters.dt) for p in others]
    return plans, egos


@contextlib.contextmanager
def sqp_iterations(planner: Planner):
    """While inside: per call of ``planner.step``, the SQP iterations of each of its
    real-time-iteration solves in call order and the plan it returned, appended to the
    list yielded (the iteration budget's tests count at the solver, not at the plan)."""
    from react_mpc.ocp import solvers

    counted, per_step = [], []
    solve, step = solvers.RTISolver.solve, planner.step

    def counting_solve(self, *args, **kwargs):
        result = solve(self, *args, **kwargs)
        counted.append(result.iterations)
        return result

    def counting_step(*args, **kwargs):
        counted.clear()
        plan = step(*args, **kwargs)
        per_step.append((list(counted), plan))
        return plan

    solvers.RTISolver.solve, planner.step = counting_solve, counting_step
    try:
        yield per_step
    finally:
        solvers.RTISolver.solve = solve
        del planner.step  # the class's method again


def overlaps(ego: EgoState, other: Participant) -> bool:
    """Exact oriented-rectangle overlap, the simulator's own test."""
    return overlap(corners(ego.x, ego.y, ego.heading, ego.length, ego.width),
                   corners(other.x, other.y, other.heading, other.length, other.width))
