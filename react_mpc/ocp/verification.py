"""Is a trajectory what it claims? Pure checks of a plan against the instance it was
solved in (:class:`react_mpc.ocp.instance.Instance`) and the vehicle's limits.

The solver's own "ok" is not taken on trust: one real-time iteration satisfies the
constraints only to first order, and the slacks may be in use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import _validate as check
from ..params import ParameterGroup, VehicleParameters
from ..risk.field import N_ROW
from ..vehicle.bicycle import lateral_acceleration
from ..vehicle.limits import grip_usage, rate_exceeded
from .instance import Instance


@dataclass(frozen=True)
class Tolerances(ParameterGroup):
    """How far a verified plan may be from its rows (``[<set>.verification]`` of
    ``models/controller.toml``, :class:`react_mpc.planner.config.ControllerParameters`'s
    ``verification``)."""

    defect_tolerance: float  # the largest accepted dynamics residual of a solution [m, rad, m/s]
    escalation_slack: float  # below the collision ellipse's 1; a plan needing more slack escalates [-]
    road_tolerance: float  # beyond the road's edge [m]

    def __post_init__(self) -> None:
        for field in ("defect_tolerance", "escalation_slack", "road_tolerance"):
            check.positive(f"Tolerances.{field}", getattr(self, field))


def _values(instance: Instance, states: np.ndarray, controls: np.ndarray) -> np.ndarray:
    return instance.problem.constraint_values(instance.problem.assemble(states, controls, instance.applied),
                                              instance.p)


def collision_free(instance: Instance, states: np.ndarray, controls: np.ndarray) -> bool:
    """Does the trajectory keep every active collision row, with no slack?"""
    g = _values(instance, states, controls)
    rows = instance.problem.collision_rows
    return bool(np.all(np.isfinite(g)) and np.all(g[rows] >= instance.bounds[2][rows] - 1e-6))


def verified(instance: Instance, states: np.ndarray, controls: np.ndarray, vehicle: VehicleParameters,
             tolerances: Tolerances) -> bool:
    """Does the trajectory keep its collision rows (with no slack, within
    ``tolerances.escalation_slack`` of the ellipse) against this step's predictions, its body on
    the road (within ``tolerances.road_tolerance``), and the vehicle's limits — acceleration,
    steering, speed, lateral acceleration and the friction circle at the plan's own
    speeds — at every stage?"""
    problem = instance.problem
    g = _values(instance, states, controls)
    collision = problem.collision_rows
    # The road, not the mode's lane band: a lane change in progress is not a violation.
    low, high = instance.road_edges
    return bool(np.all(np.isfinite(g)) and within_limits(instance, states, controls, vehicle)
                and last_stage_clear(instance, states)
                and np.all(g[collision] >= instance.bounds[2][collision] - tolerances.escalation_slack)
                and np.all(g[problem.road_lo_rows] >= low - tolerances.road_tolerance)
                and np.all(g[problem.road_hi_rows] <= high + tolerances.road_tolerance))


def within_limits(instance: Instance, states: np.ndarray, controls: np.ndarray, vehicle: VehicleParameters) -> bool:
    """The vehicle's own limits at every stage (the mode's comfort box may be out of
    reach of the rate limits for the first stages after a mode change), the jerk and
    steering-rate limits from the inputs in force included (an acceleration cut short by
    standstill or top speed is the plant's, not a jerk)."""
    v = vehicle
    jerk, steering_rate = rate_exceeded(states, controls, np.asarray(instance.applied, float), v,
                                        instance.problem.vehicle.dt)
    if np.any(jerk) or np.any(steering_rate):
        return False
    fastest = np.maximum(states[:-1, 3], states[1:, 3])
    lateral = lateral_acceleration(fastest, controls[:, 1], v)
    grip = grip_usage(fastest, controls[:, 0], controls[:, 1], v)
    return bool(np.all(np.abs(lateral) <= v.max_lateral_accel * 1.01) and np.all(grip <= instance.grip_limit + 1e-3)
                and np.all(controls[:, 0] >= -v.max_brake - 1e-6) and np.all(controls[:, 0] <= v.max_accel + 1e-6)
                and np.all(np.abs(controls[:, 1]) <= v.max_steer + 1e-9)
                and np.all(states[:, 3] >= -1e-9) and np.all(states[1:, 3] <= instance.speed_limit + 1e-6))


def last_stage_clear(instance: Instance, states: np.ndarray) -> bool:
    """The last stage has no collision rows in the OCP (their slack would have no stage
    input to live in), so its pose is checked here, against the same ellipses, with no
    tolerance: a plan ending inside a participant is not ok."""
    problem = instance.problem
    rows = problem.collision_rows[-problem.size.slots * problem.size.discs:]  # stage N−1's: same activity
    g = problem.final_collision_values(states[-1], instance.p)
    # + 1e-9: the row is √(r̃² + 1e-9), so this is r̃² ≥ 1 (+ 1e-9), no looser
    return bool(np.all(np.isfinite(g)) and np.all(g >= instance.bounds[2][rows] + 1e-9))


def contact_speed(instance: Instance, states: np.ndarray, controls: np.ndarray) -> float:
    """The speed [m/s] at which the ego and a participant meet at the first stage whose
    collision rows are broken (no slack, no tolerance) — the norm of their relative
    velocity, the largest over the participants met there — or 0 if none is: the harm
    a plan predicts. Relative, not the ego's own: braking for a car closing from behind
    raises it."""
    problem, p, bounds = instance.problem, instance.p, instance.bounds
    S, N, D = problem.size.slots, problem.size.horizon, problem.size.discs
    g = _values(instance, states, controls)
    rows = problem.collision_rows.reshape(N - 1, S, D)  # stages 1..N−1, slot-major
    broken = np.any(~(g[rows] >= bounds[2][rows] - 1e-6), axis=2)
    last = problem.final_collision_values(states[-1], p).reshape(S, D)
    broken = np.vstack([broken, np.any(~(last >= bounds[2][rows[-1]] - 1e-6), axis=1)])  # (N, S)
    if not broken.any():
        return 0.0
    k = int(np.argmax(broken.any(axis=1)))  # stage k + 1
    agents = p[problem.parameter_slices["agents"]].reshape(N_ROW, S * N, order="F")[:, k * S:(k + 1) * S]
    _, _, psi, v = states[k + 1]
    relative = np.hypot(v * math.cos(psi) - agents[3] * np.cos(agents[2]),
                        v * math.sin(psi) - agents[3] * np.sin(agents[2]))
    return float(np.max(relative[broken[k]]))
