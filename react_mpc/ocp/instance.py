"""The optimal-control problem's numbers for one step: parameters, bounds and road stages.

:mod:`react_mpc.ocp.problem` states the problem once, symbolically; this module fills it
for a step — acados' per-stage "set" of numbers: the participants in their slots, the
references and weights, the road's tangent frame at each stage, and the bounds of the
constraint mode. An :class:`Instance` is one such filling, a frozen value: a plan is
verified against the instance it was solved in (:mod:`react_mpc.ocp.verification`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .. import _validate as check
from ..lanes import lane_curvature
from ..params import ParameterGroup, VehicleParameters
from ..risk.field import N_ROW, boundary_weights, padded_boundaries
from ..scene import EgoState, Participant, Road
from ..traffic import travels_against
from ..vehicle.bicycle import lateral_steer_limit, steer_for_curvature
from ..vehicle.limits import grip_usage
from .problem import WEIGHTS, AvoidanceProblem, StageLimits, disc_geometry

#: Where unused participant slots are parked (relative to the ego) [m]; their mass and
#: severity are zero, so they carry no risk, and their collision rows are switched off.
PARKED = 1e3

#: The share of the friction circle the OCP may plan with; verification allows all of it.
GRIP_MARGIN = 0.9


def slots_for(n: int, cap: int) -> int:
    """Compiled slot count: the next power of two ≥ n (≥ 1), so few problem sizes exist,
    but never more than ``cap``."""
    slots = 1
    while slots < min(n, cap):
        slots *= 2
    return min(slots, cap)


def slot_counts(cap: int) -> tuple[int, ...]:
    """Every slot count :func:`slots_for` can return for a cap: 1, 2, 4, …, cap."""
    return tuple(sorted({slots_for(n, cap) for n in range(cap + 1)}))


@dataclass(frozen=True)
class ConstraintMode:
    """The bounds and weights one planning step uses (``react_mpc/planner/modes.py``
    chooses them): a mode is only numbers for the one compiled problem."""

    name: str  # the supervisor's state that chose it (planner/supervisor.py STATES); an escalated plan's: "emergency"
    level: int  # the warning level that selected it
    min_accel: float  # [m/s²], negative: the braking bound
    max_accel: float  # [m/s²]
    max_lateral_accel: float  # [m/s²] on v² sin β / l_r (vehicle.bicycle.lateral_acceleration)
    target_speed: float  # v_ref [m/s]
    lane: int  # index of the lane being tracked
    lateral_band: tuple[float, float]  # road-frame band the body must stay in [m]
    opened: tuple[str, ...]  # sides opened beyond the current lane ("left", "right" of the ego)
    lateral_weight: float
    risk_weight: float


@dataclass(frozen=True)
class CostWeights(ParameterGroup):
    """The weights of the OCP's residuals and slacks (``[<set>.weights]`` of
    ``models/controller.toml``, :class:`react_mpc.planner.config.ControllerParameters`'s
    ``weights``): every term ½·weight·residual², summed over the stages. ``lateral`` and
    ``risk`` are the bases a constraint mode multiplies (its ``lateral_factor`` and
    ``risk_factor``, :attr:`ConstraintMode.lateral_weight` and ``risk_weight``); the others
    no mode changes."""

    lateral: float  # on (l − l_ref)², the lane-centre tracking, before the mode's factor [1/m^2]
    heading: float  # on (ψ − ψ_ref)² [1/rad^2]
    speed: float  # on (v − v_ref)² [s^2/m^2]
    accel: float  # on a² [s^4/m^2]
    steer: float  # on δ² [1/rad^2]
    accel_rate: float  # on (Δa)², Δ per step [s^4/m^2]
    steer_rate: float  # on (Δδ)², Δ per step [1/rad^2]
    terminal: float  # the last stage's factor on its tracking residuals [-]
    risk: float  # on U_a / E_ref (REACT's field over its reference energy; DRF's over its level), before the mode's factor [-]
    slack_linear: float  # the exact L1 penalty on the slacks [1/slack: - collision (ellipse-normalised), 1/m road]
    slack_quadratic: float  # on ½·s² [1/slack^2: - collision, 1/m^2 road]

    def __post_init__(self) -> None:
        check.positive("CostWeights.terminal", self.terminal)
        for field in ("lateral", "heading", "speed", "accel", "steer", "accel_rate", "steer_rate", "risk",
                      "slack_linear", "slack_quadratic"):
            check.non_negative(f"CostWeights.{field}", getattr(self, field))


@dataclass(frozen=True, eq=False)
class StepScene:
    """What one step's problems are filled from, beside the mode and the guess."""

    ego: EgoState
    others: tuple[Participant, ...]
    predicted: np.ndarray  # (P, N+1, ≥2): x, y[, heading, speed] of each participant at t_k
    road: Road
    x0: np.ndarray  # (x, y, ψ, v) now
    heading_ref: float  # the road's direction of travel at the ego, unwrapped to its heading [rad]
    applied: np.ndarray  # the acceleration and steering in force now
    curve: object | None  # the curve speed profile (``speed_at(s)``), None on a straight road
    risk_scale: float  # what the risk term is normalised by (REACT's reference energy, or DRF's emergency level)


class RoadStages(NamedTuple):
    """The road per stage 1..N, linearised about a guess."""

    frames: np.ndarray  # (N, 3) tangent frames beside the planned positions
    heading_refs: np.ndarray  # (N,) the direction of travel to hold there [rad]
    steer_refs: np.ndarray  # (N,) the steering of the lane's curvature [rad]
    s: np.ndarray | None  # (N,) the stages' road positions (None on a straight road)


@dataclass(frozen=True, eq=False)
class Instance:
    """One filling of the problem: what a solve takes and a plan is verified against."""

    problem: AvoidanceProblem
    p: np.ndarray  # the parameter vector
    bounds: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]  # (lbz, ubz, lbg, ubg)
    x0: np.ndarray  # (x, y, ψ, v) now
    applied: np.ndarray  # the inputs in force now
    speed_limit: np.ndarray  # (N,) the highest speed at stages 1..N (v_max, or above it while the jerk limit keeps accelerating)
    grip_limit: np.ndarray  # (N,) the friction circle's bound at stages 1..N (above 1 where the rates cannot reach inside it yet)
    road_edges: tuple[float, float]  # the band the ego's disc centres keep on the road [m]


def road_stages(road: Road, states: np.ndarray, heading_ref: float, lane_offset: float,
                vehicle: VehicleParameters) -> RoadStages:
    """The road's tangent frame beside each planned position of ``states`` (N+1, ≥2), the
    direction of travel to hold there, the steering of the curvature of the lane at
    ``lane_offset`` [m] and the stage's road position (``react_mpc/lanes.py``). The
    positions are the guess's: the frames are the road's linearisation about the plan
    being improved; on a straight road every stage has the same."""
    N = len(states) - 1
    if road.is_straight:
        return RoadStages(np.tile([road.origin[0], road.origin[1], road.heading], (N, 1)), np.full(N, heading_ref),
                          np.zeros(N), None)
    x, y = states[1:, 0], states[1:, 1]
    s, _ = road.to_frame(np.r_[states[0, 0], x], np.r_[states[0, 1], y])
    frames = road.tangent_frames(s[1:])
    headings = np.unwrap(road.heading_along(s))
    heading_refs = heading_ref + (headings[1:] - headings[0])
    against = travels_against(heading_ref, headings[0])
    kappa = road.mean_curvature(s[1:])
    lane = lane_curvature(kappa, lane_offset)
    return RoadStages(frames, heading_refs, steer_for_curvature(-lane if against else lane, vehicle), s[1:])


def instantiate(problem: AvoidanceProblem, scene: StepScene, mode: ConstraintMode, states: np.ndarray,
                weights: CostWeights, vehicle: VehicleParameters) -> Instance:
    """The problem filled for ``scene`` under ``mode``, its road linearised about the
    guess ``states`` (N+1, 4)."""
    stages = road_stages(scene.road, states, scene.heading_ref, scene.road.lanes[mode.lane].offset, vehicle)
    caps = None if scene.curve is None else scene.curve.speed_at(stages.s)
    p, active = _parameters(problem, scene, mode, stages, caps, weights)
    bounds, speed_limit, grip_limit = _bounds(problem, scene, mode, active, caps, vehicle)
    _, radius = disc_geometry(scene.ego.length, scene.ego.width, problem.size.discs)
    edges = scene.road.boundaries()
    return Instance(problem, p, bounds, scene.x0, scene.applied, speed_limit, grip_limit,
                    (edges[0][0] + radius, edges[-1][0] - radius))


def _parameters(problem: AvoidanceProblem, scene: StepScene, mode: ConstraintMode, stages: RoadStages,
                caps: np.ndarray | None, weights: CostWeights) -> tuple[np.ndarray, np.ndarray]:
    """The parameter vector and the (N, slots) mask of real participants."""
    ego, road, predicted = scene.ego, scene.road, scene.predicted
    N, slots, dt = problem.size.horizon, problem.size.slots, problem.vehicle.dt
    agents = np.zeros((N_ROW, slots, N))
    agents[0], agents[1] = ego.x + PARKED, ego.y + PARKED
    agents[6] = agents[7] = 1.0
    active = np.zeros((N, slots), bool)
    if len(scene.others):
        # The nearest participants over the horizon (to the coasting ego) take the slots.
        coast = ego.x + ego.speed * np.cos(ego.heading) * dt * np.arange(N + 1)
        coast_y = ego.y + ego.speed * np.sin(ego.heading) * dt * np.arange(N + 1)
        gaps = np.hypot(predicted[:, :, 0] - coast, predicted[:, :, 1] - coast_y).min(axis=1)
        chosen = np.argsort(gaps, kind="stable")[:slots]
        for slot, index in enumerate(chosen):
            other = scene.others[index]
            pose = predicted[index, 1:]  # stages 1..N
            agents[0:4, slot, :] = pose.T
            agents[4:8, slot, :] = np.array([other.severity, other.mass, other.length, other.width])[:, None]
            active[:, slot] = True
    offsets, markings = zip(*road.boundaries())
    offsets, lambdas = padded_boundaries(offsets, boundary_weights(markings, problem.risk),
                                         problem.size.boundaries, problem.risk)
    speed_refs = np.full(N, mode.target_speed)
    if caps is not None:  # no faster at a stage than the curve speed where it is planned to be
        speed_refs = np.minimum(speed_refs, caps)
    values = dict(lateral=mode.lateral_weight, heading=weights.heading, speed=weights.speed, accel=weights.accel,
                  steer=weights.steer, accel_rate=weights.accel_rate, steer_rate=weights.steer_rate,
                  risk=mode.risk_weight / scene.risk_scale, terminal=weights.terminal)
    p = problem.pack(
        reference=[road.lanes[mode.lane].offset], speed_ref=speed_refs,
        weights=[values[name] for name in WEIGHTS], slack=[weights.slack_linear, weights.slack_quadratic],
        body=[ego.length, ego.width, ego.mass], road=stages.frames, heading_ref=stages.heading_refs,
        steer_ref=stages.steer_refs, offsets=offsets,
        lambdas=lambdas, agents=agents.reshape(N_ROW, slots * N, order="F"),
    )
    return p, active


def _bounds(problem: AvoidanceProblem, scene: StepScene, mode: ConstraintMode, active: np.ndarray,
            caps: np.ndarray | None, vehicle: VehicleParameters):
    """(lbz, ubz, lbg, ubg), the speed limit and the grip limit at stages 1..N."""
    v = vehicle
    x0, applied = scene.x0, scene.applied
    N, dt = problem.size.horizon, problem.vehicle.dt
    lower = np.full(N, mode.min_accel)
    upper = np.full(N, mode.max_accel)
    # The inputs move from the ones in force at the actuators' rates; where a new mode's
    # box is out of reach for the first stages, those stages get as close as they can.
    rate = np.array([v.max_jerk, v.max_steer_rate])
    reach = dt * np.arange(1, N + 1)[:, None] * rate
    lowest, highest = applied - reach, applied + reach
    speed_bounds = speed_envelope(x0[3], applied[0], v, dt, N)
    speed_limit = speed_bounds[1]  # v_max, or above it while the jerk limit keeps accelerating
    lower = np.minimum(np.maximum(lower, lowest[:, 0]), highest[:, 0])
    upper = np.maximum(np.minimum(upper, highest[:, 0]), lowest[:, 0])
    nearest = np.sign(applied) * np.maximum(np.abs(applied) - reach, 0.0)  # inputs closest to 0 at stage k
    if caps is not None:
        speed_bounds = (speed_bounds[0], np.minimum(speed_bounds[1], np.maximum(caps, _curve_floor(
            x0[3], applied[0], mode.min_accel, x0[3] > caps[0], speed_ceiling(x0[3], upper, speed_limit, dt),
            nearest[:, 1], v, dt))))
    ceiling = speed_ceiling(x0[3], upper, speed_bounds[1], dt)
    steer = lateral_steer_limit(ceiling, mode.max_lateral_accel, v)
    lower = np.column_stack([lower, np.minimum(np.maximum(-steer, lowest[:, 1]), highest[:, 1])])
    upper = np.column_stack([upper, np.maximum(np.minimum(steer, highest[:, 1]), lowest[:, 1])])
    # The friction circle, where the rate limits cannot reach inside it yet (braking
    # hard in a curve now): no worse than the least grip use the rates allow.
    least = grip_usage(ceiling, nearest[:, 0], nearest[:, 1], v)
    grip_limit = np.maximum(1.0, 1.001 * least)
    # Planned with a margin: one real-time iteration meets the row only to first order
    # (cold starts overshot it by up to 6 %), and the plan is verified against the limit.
    # The margin is taken off the vehicle's circle, never off the least use the rates
    # allow: 0.9 × that bound was below what any plan could reach (HPIPM's "minimum
    # step" on a QP with no feasible point; design choice 67).
    planned_grip = np.maximum(GRIP_MARGIN, np.minimum(grip_limit, 1.05 * least))
    limits = StageLimits(controls=(lower, upper), speeds=speed_bounds, band=mode.lateral_band,
                         rates=(v.max_jerk, v.max_steer_rate), grip=planned_grip)
    bounds = problem.bounds(x0, applied, active, limits, (scene.ego.length, scene.ego.width))
    return bounds, speed_limit, grip_limit


def _curve_floor(speed: float, acceleration: float, min_accel: float, too_fast: bool, fastest: np.ndarray,
                 held_steer: np.ndarray, vehicle: VehicleParameters, dt: float) -> np.ndarray:
    """The speeds [m/s] at stages 1..N below which the curve-speed bound never goes: the
    ego braking from now at the mode's braking (``too_fast``: already faster than the
    curve allows, e.g. handed over mid-curve), else at half of it, reached at half the
    jerk limit — and never harder than half of what the planned friction circle leaves
    beside the steering the rate limit still holds (``held_steer`` [rad] at ``fastest``
    [m/s]). A bound at the jerk limit and the mode's full braking left the QP a single
    admissible speed profile, and one the friction rows forbade (at full braking the
    circle is used up): on curves a third of the fuzzed steps failed so (design
    choice 67)."""
    v = vehicle
    braking = -min_accel if too_fast else -0.5 * min_accel
    held = grip_usage(fastest, 0.0, held_steer, v)  # the share of the circle the held steering uses
    room = v.max_brake * np.sqrt(np.maximum(GRIP_MARGIN - held, 0.0) / 2.0)
    stages = np.arange(1, len(fastest) + 1)
    ramp = np.maximum(acceleration - 0.5 * v.max_jerk * dt * stages, -np.minimum(braking, room))
    return speed + dt * np.cumsum(ramp)


def speed_ceiling(speed: float, max_accel: np.ndarray, speed_limit: np.ndarray, dt: float) -> np.ndarray:
    """The highest speed [m/s] any admissible plan can have by the end of each stage (N,):
    the steering bound of a stage is taken at it, so the lateral-acceleration limit
    holds at the plan's own speeds, whatever they turn out to be (the guess's speeds,
    used before, let ok plans reach 9–34 m/s² where 7 was the limit)."""
    return np.minimum(speed + dt * np.cumsum(np.maximum(max_accel, 0.0)), speed_limit)


def speed_envelope(speed: float, acceleration: float, vehicle: VehicleParameters, dt: float,
                   horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """0 ≤ v ≤ v_max at stages 1..N, widened where the jerk limit makes them unreachable.

    Stopped with the brakes applied (v = 0, a = −5 m/s²), or at top speed while
    accelerating, the acceleration can only move back at the jerk limit, so the model's
    speed passes 0 (or v_max) before it can stop: a hard bound there made the QP
    infeasible and the planner fall back. The bound follows the extreme speed the
    model reaches when the acceleration moves to 0 as fast as it can; the plan is then
    re-simulated with the plant's standstill (the planner's ``_physical``).
    """
    ramp = vehicle.max_jerk * dt * np.arange(1, horizon + 1)
    lowest = speed + dt * np.cumsum(np.minimum(acceleration + ramp, 0.0))
    highest = speed + dt * np.cumsum(np.maximum(acceleration - ramp, 0.0))
    return np.minimum(lowest, 0.0), np.maximum(highest, vehicle.max_speed)
