"""The risk-aware avoidance planner: REACT's warning turned into a trajectory.

One :meth:`Planner.step` = predict the participants, assess the scene with REACT
(Algorithm 1), pick the constraint mode from the warning level and d*, and solve the
OCP of :mod:`react_mpc.ocp.problem` from the shifted previous solution. Any solver
failure becomes a flagged fallback plan; ``step`` raises only for invalid input.

Deterministic by default: the work of a step is bounded by iteration counts (SQP and QP
iterations, ``models/controller.toml``), never by the clock, so a simulation, a benchmark
and a test give the same plans on any machine and under any load. A wall-clock
``deadline`` is the user's explicit choice for a real-time target (see :class:`Planner`).
Every problem the planner can need is built when it is constructed (or by
:meth:`Planner.warm_up`), never inside ``step``.
"""

from __future__ import annotations

import dataclasses
import math
import logging
import time
from types import MappingProxyType
from typing import Sequence

import numpy as np

from .. import _validate as check
from .._repr import summary as _summary
from ..lanes import half_extent, lane_curvature
from ..ocp.problem import (COST_GROUPS, WEIGHTS, AvoidanceProblem, ProblemSize, cached_problem, disc_geometry,
                           grip_usage)
from ..ocp.solvers import BACKENDS, SolverResult
from ..params import RiskParameters, VehicleParameters, risk_parameters, vehicle_parameters
from ..risk import Assessment, assess
from ..risk.assess import reference_energy
from ..risk.baselines import baseline_parameters, drf
from ..risk.field import N_ROW, boundary_weights, padded_boundaries
from ..risk.riskmap import SECTORS
from ..risk.inputs import resolve_scene
from ..scene import EgoState, Participant, Road
from ..vehicle.bicycle import KinematicBicycle, lateral_acceleration, lateral_steer_limit, steer_for_curvature
from .config import ControllerParameters, controller_parameters
from .fallback import braking_with_steering, lane_plan, shifted_controls
from .modes import ConstraintMode, current_lane, recovery_lateral_accel, select_mode
from .supervisor import Supervisor
from .plan import LazyCost, Plan
from .prediction import predict

_log = logging.getLogger(__name__)

#: The share of the friction circle the OCP may plan with; verification allows all of it.
_GRIP_MARGIN = 0.9

#: Where unused participant slots are parked (relative to the ego) [m]; their mass and
#: severity are zero, so they carry no risk, and their collision rows are switched off.
_PARKED = 1e3


def _slots_for(n: int, cap: int) -> int:
    """Compiled slot count: the next power of two ≥ n (≥ 1), so few problem sizes exist,
    but never more than ``cap``."""
    slots = 1
    while slots < min(n, cap):
        slots *= 2
    return min(slots, cap)


def slot_counts(cap: int) -> tuple[int, ...]:
    """Every slot count :func:`_slots_for` can return for a cap: 1, 2, 4, …, cap."""
    return tuple(sorted({_slots_for(n, cap) for n in range(cap + 1)}))


#: The curvature a curve's speed and steering feed-forward are taken from: the path's turn
#: over this many metres [m] (ReferencePath.mean_curvature; map data's short arcs are noisy).
_CURVE_WINDOW = 10.0
#: On curves: a plan more than this far along the road from the guess its frames were taken
#: at [m] is solved again about itself (the tangent frames' error grows as δ²/(2R)) …
_FRAME_SHIFT = 1.0
#: … at most this many times per solve.
_RELINEARISATIONS = 2


class Planner:
    """Risk-aware MPC, configured once from parameter sets and stepped in the loop.

    ``parameters`` names a set of ``models/controller.toml`` (or is a
    :class:`ControllerParameters`); ``backend`` overrides its solver ("rti" or "ipopt");
    ``vehicle`` and ``risk`` name sets of ``models/vehicles.toml`` and ``models/risk.toml``.

    ``deadline`` [s] overrides the set's wall-clock deadline per step (0 or None in the set:
    none). Without one, a step does its configured iterations however long they take, and
    its plan depends only on its inputs. With one, an SQP iteration is started only if it
    is expected to end in time; a step whose solve still ends late returns the fallback
    plan with status ``"deadline"`` (the previous plan shifted, if still collision-free,
    else braking in lane), and the late solution becomes the next step's warm start, so
    one miss does not become a chain of cold starts. The assessment and the bookkeeping
    count against the deadline too.

    ``warm_up`` (default) builds, at construction, the problem for every participant-slot
    count up to ``max_participants`` and every road up to ``max_lanes`` lanes — about a
    second per parameter set on a quiet machine, once per process and thread (planners
    with the same vehicle, time step and risk parameters share them). With
    ``warm_up=False`` call :meth:`warm_up` before the loop; otherwise a missing problem is
    built inside ``step``. A scene with more participants than ``max_participants`` plans
    against the nearest ones (``plan.ignored`` counts the rest).
    """

    def __init__(self, parameters: ControllerParameters | str = "default", *, backend: str | None = None,
                 vehicle: VehicleParameters | str = "sedan", risk: RiskParameters | str = "default",
                 deadline: float | None = None, warm_up: bool = True):
        self.parameters = controller_parameters(parameters) if isinstance(parameters, str) else parameters
        if not isinstance(self.parameters, ControllerParameters):
            raise ValueError(f"parameters must be ControllerParameters or a set name, got {parameters!r}")
        self.backend = check.one_of("Planner.backend", backend or self.parameters.backend, tuple(BACKENDS))
        self.vehicle = vehicle_parameters(vehicle) if isinstance(vehicle, str) else vehicle
        if not isinstance(self.vehicle, VehicleParameters):
            raise ValueError(f"vehicle must be VehicleParameters or a set name, got {vehicle!r}")
        self.risk = risk_parameters(risk) if isinstance(risk, str) else risk
        if not isinstance(self.risk, RiskParameters):
            raise ValueError(f"risk must be RiskParameters or a set name, got {risk!r}")
        self.baselines = baseline_parameters()  # the DRF of the ablation
        self.model = KinematicBicycle(self.vehicle, self.parameters.dt)
        self.supervisor = Supervisor(self.parameters)
        self.horizon = self.parameters.horizon
        seconds = self.parameters.deadline if deadline is None else check.non_negative("Planner.deadline", deadline)
        self.deadline: float | None = seconds if seconds > 0.0 else None
        self._problems: dict[tuple[int, int], tuple[AvoidanceProblem, object]] = {}
        self.reset()
        if check.boolean("Planner.warm_up", warm_up):
            self.warm_up()

    def warm_up(self) -> None:
        """Build every problem and solver ``step`` can need (idempotent)."""
        boundaries = {self.parameters.max_lanes + 1}
        if self.risk.field.road_field == "paper":
            boundaries.add(2)  # eq. 7's one-lane road cannot be padded (risk/field.py)
        for slots in slot_counts(self.parameters.max_participants):
            for count in sorted(boundaries):
                self._problem(slots, count)

    # --- public API ---------------------------------------------------------------------
    @_summary
    def __repr__(self) -> str:
        p = self.parameters
        solver = f"{self.backend}+{p.qp_solver}" if self.backend == "rti" else self.backend
        deadline = "none" if self.deadline is None else f"{1e3 * self.deadline:g} ms"
        return (f"Planner({solver}, horizon {p.horizon} × {p.dt:g} s, prediction {p.prediction!r}, "
                f"risk model {p.risk_model!r}, mode selection {'on' if p.mode_selection else 'off'}, "
                f"vehicle {self.vehicle.length:g} m × {self.vehicle.width:g} m, deadline {deadline}, "
                f"{len(self._problems)} problem(s) built)")

    def reset(self) -> None:
        """Start a new episode: forget the warm start and the previous plan."""
        self._previous: Plan | None = None
        self.supervisor.reset()
        self._guess: tuple[np.ndarray, np.ndarray] | None = None
        self._warm = False
        self._late: tuple[np.ndarray, np.ndarray] | None = None  # this step's too-late solution
        self._commanded = np.zeros(2)  # the first control of the last plan: the actuators' state if not given
        self._curve = None  # this step's curve speed profile (_curve_profile), None on a straight road
        self._curve_caps = None  # … at the stages of the problem in hand (N,)
        for _, solver in self._problems.values():
            solver.reset()

    def step(
        self,
        ego: EgoState,
        participants: Sequence[Participant] = (),
        road: Road | None = None,
        *,
        braking: float = 0.0,
        desired_speed: float | None = None,
        predictions: Sequence | None = None,
    ) -> Plan:
        """Plan from the current scene.

        ``braking`` is the brake-pedal state S_brake ∈ [0, 1] of eq. 11; ``desired_speed``
        [m/s] defaults to the current speed; ``predictions`` optionally gives, per
        participant, an (N+1, 2..4) array of predicted x, y[, heading[, speed]] at
        t_k = k·dt (``None`` entries use the configured motion model).
        """
        start = time.perf_counter()
        deadline = None if self.deadline is None else start + self.deadline
        ego, others, road, _ = resolve_scene(ego, participants, road, self.risk)
        if len(road.lanes) > self.parameters.max_lanes:
            raise ValueError(f"road has {len(road.lanes)} lanes; this planner's problems take at most "
                             f"ControllerParameters.max_lanes = {self.parameters.max_lanes}")
        braking = check.in_range("braking", braking, 0.0, 1.0)
        # A desired speed above the vehicle's top speed is capped by the mode, not refused.
        desired = ego.speed if desired_speed is None else check.non_negative("desired_speed", desired_speed)
        self._curve = None if road.is_straight else self._curve_profile(road, ego)
        curve_speed = math.inf if self._curve is None else float(self._curve[3][0])
        desired = min(desired, curve_speed)
        predicted = predict(others, self.horizon, self.parameters.dt, self.parameters.prediction, predictions,
                            road)
        predicted_at = time.perf_counter()
        assessment = assess(ego, others, road, braking=braking, desired_speed=desired, parameters=self.risk)
        assessed_at = time.perf_counter()
        self._solver_times = [0.0, 0.0]  # linearisation, QP: summed over this step's solves
        decision = self.supervisor.decide(*self._warning(assessment, ego, others, road), ego, others, road, desired,
                                          self._nearness(assessment))
        direction = decision.direction
        self._step_level = decision.warning  # the warning level of the step in progress, for its Plan
        self._step_ignored = max(len(others) - self.parameters.max_participants, 0)
        lane = current_lane(road, ego.x, ego.y) if decision.lane is None else decision.lane
        heading_ref = road.direction_at(ego.x, ego.y, ego.heading)
        against = abs(math.remainder(heading_ref - float(road.heading_at(ego.x, ego.y)), 2 * math.pi)) > math.pi / 2
        mode = select_mode(decision.level, direction, ego.speed, desired, lane, road, self.parameters, self.vehicle,
                           against, target=decision.target_speed, max_accel=decision.max_accel,
                           name=decision.state, open_lanes=decision.open_lanes, min_accel=decision.min_accel,
                           via=decision.via, max_lateral_accel=decision.max_lateral_accel)
        if mode.target_speed > curve_speed:  # whatever the state (a rear escape too): no faster than the curve allows
            mode = dataclasses.replace(mode, target_speed=curve_speed)
        if self._curve is not None and float(np.min(self._curve[3])) < ego.speed:
            # ... and a curve ahead slower than the ego may be braked for even where the state
            # allows no braking (the rear state): it kept 22 m/s into a curve capped at 13
            mode = dataclasses.replace(mode, min_accel=min(mode.min_accel, -self.parameters.curve_decel))
        mode = self._recovering(mode, ego, road)
        x0 = np.array([ego.x, ego.y, ego.heading, ego.speed])
        try:
            plan = self._optimise(ego, others, predicted, road, mode, assessment, x0, heading_ref, start, deadline)
            if self._needs_escalation(plan) or (not decision.open_lanes and not plan.fallback
                                                and plan.max_collision_slack > self.parameters.escalation_slack):
                # The mode REACT's level chose cannot keep the plan collision-free (the
                # collision slacks are in use): plan again with the emergency bounds, from
                # this solution, in the same step.
                # The emergency of d*: full braking (to the threat's speed when the
                # supervisor is already in its emergency), or forward for a threat behind.
                # (an emergency braking in its lane that needs collision slack opens the lanes)
                target = decision.target_speed if decision.state in ("emergency", "rear") else None
                emergency = select_mode(2, direction, ego.speed, desired, lane, road, self.parameters,
                                        self.vehicle, against, target=target, via=decision.via)
                escalated = self._optimise(ego, others, predicted, road, emergency, assessment, x0, heading_ref,
                                           start, deadline, guess=(plan.states, plan.controls))
                if not escalated.fallback:  # else keep this step's own (slack-using) plan
                    plan = dataclasses.replace(escalated, detail=f"escalated from {mode.name}: {escalated.detail}")
            if plan.status == "ok" and not plan.safe:
                # One real-time iteration meets the nonlinear constraints only to first
                # order: continue from this plan under the same bounds (the cold-start
                # iterations, deterministic), and only then judge it.
                refined = self._optimise(ego, others, predicted, road, plan.limits, assessment, x0, heading_ref,
                                         start, deadline, guess=(plan.states, plan.controls))
                if refined.status == "ok":
                    plan = dataclasses.replace(refined, detail=f"refined: {refined.detail}")
            if plan.status == "ok" and not plan.safe:
                plan = self._replace_unsafe(plan)
        except Exception as error:  # the loop must go on: any internal failure becomes a fallback
            # from the actuator state in force, so that the fallback keeps the rate limits
            _log.warning("planner step failed internally, fallback plan: %s: %s", type(error).__name__, error,
                         exc_info=_log.isEnabledFor(logging.DEBUG))
            plan = self._fallback(SolverResult(np.zeros(0), "error", f"{type(error).__name__}: {error}", 0, 0.0),
                                  (None, None, None, self._applied(ego)), None, x0, road, mode, assessment,
                                  heading_ref, start)
        if plan.status != "ok":
            _log.debug("plan status %s (level %d, mode %s, fallback %s): %s", plan.status, plan.level, plan.mode,
                       plan.fallback, plan.detail)
        self._previous = plan
        late = self._late
        if plan.status == "deadline" and late is not None:
            # The solution that came too late is the best guess there is: the next step
            # continues from it with its warm iterations, instead of a cold start that
            # would miss the deadline again.
            self._guess, self._warm = late, True
        else:
            self._guess = (plan.states, plan.controls)  # a fallback plan is a better guess than coasting,
            self._warm = not plan.fallback  # but after a failure the solver iterates as from a cold start
        self._late = None
        self._commanded = np.array(plan.controls[0], float)
        step_time = time.perf_counter() - start
        linearisation, qp = self._solver_times
        timing = {"prediction": predicted_at - start, "assessment": assessed_at - predicted_at,
                  "linearisation": linearisation, "qp": qp}
        timing["other"] = max(step_time - sum(timing.values()), 0.0)
        return dataclasses.replace(plan, step_time=step_time, timing=MappingProxyType(timing))

    # --- internals ----------------------------------------------------------------------
    def _warning(self, assessment: Assessment, ego: EgoState, others, road: Road):
        """The level, direction and threat (participant, or None for the road) that select
        the mode: REACT's, or the DRF ablation's (its level, and the participant it rates
        riskiest with its sector)."""
        if self.parameters.risk_model == "react":
            return assessment.level, assessment.direction, assessment.dominant
        result = drf(ego, others, road, parameters=self.baselines)
        if result.source is None:
            return result.level, "F", None
        other = others[result.source]
        bearing = math.atan2(other.y - ego.y, other.x - ego.x) - ego.heading
        return result.level, SECTORS[int(round(math.remainder(bearing, 2 * math.pi) / (math.pi / 4))) % 8], other

    def _recovering(self, mode: ConstraintMode, ego: EgoState, road: Road) -> ConstraintMode:
        """``mode`` with its lateral-acceleration limit raised, up to the vehicle's, where
        the ego's own motion needs more to stay in the mode's band (``recovery_margin`` ×
        :func:`recovery_lateral_accel`). A comfort limit is for the manoeuvres a mode
        starts, not a reason to leave the lane: back in nominal after an emergency swerve,
        the ego still crossing its lane at 2 m/s could not stop within 3 m/s², and the plan
        that had to cross the line sped up at +1.5 m/s² towards the cut-in car it had just
        braked for, to spend fewer stages over it, into a second warning (curved cut-in)."""
        margin = self.parameters.recovery_margin
        if margin <= 0.0:
            return mode
        s, lateral = (float(v) for v in road.to_frame(ego.x, ego.y))
        relative = math.remainder(ego.heading - float(road.reference.heading_at(s)), 2 * math.pi)
        kappa = float(lane_curvature(road.reference.mean_curvature(s, _CURVE_WINDOW), road.lanes[mode.lane].offset)) \
            if not road.is_straight else 0.0
        half = half_extent(ego.width, ego.length, relative)
        need = margin * recovery_lateral_accel(ego.speed, relative, lateral, half, mode.lateral_band, kappa)
        if need <= mode.max_lateral_accel:
            return mode
        return dataclasses.replace(mode, max_lateral_accel=min(need, self.vehicle.max_lateral_accel))

    def _nearness(self, assessment: Assessment) -> float:
        """How near REACT is to a warning: its largest preview R_t over T1' (0 in the DRF
        ablation, whose levels are its own)."""
        if self.parameters.risk_model != "react":
            return 0.0
        return max(risk for _, risk in assessment.preview) / assessment.thresholds[0]

    def _applied(self, ego: EgoState) -> np.ndarray:
        """The acceleration and steering in force now: the caller's, or else what this
        planner last commanded. Taking an omitted actuator state as zero would let the
        jerk limit keep the first control above −1.5 m/s² step after step: a planner
        embedded without it could never brake hard."""
        applied = np.array([self._commanded[0] if ego.acceleration is None else ego.acceleration,
                            self._commanded[1] if ego.steering is None else ego.steering])
        # A measured acceleration beyond the vehicle's limits (a slope, a knock, sensor
        # noise) is taken at the limit: the rate limits from an unreachable state left
        # no feasible first control, and the fallback ramped from −20 m/s² on.
        v = self.vehicle
        return np.array([min(max(applied[0], -v.max_brake), v.max_accel),
                         min(max(applied[1], -v.max_steer), v.max_steer)])

    def _needs_escalation(self, plan: Plan) -> bool:
        return (self.parameters.mode_selection and plan.limits.level < 2 and not plan.fallback
                and plan.max_collision_slack > self.parameters.escalation_slack)

    def _curve_profile(self, road: Road, ego: EgoState):
        """The curve speed along the ego's lane ahead: (s0, sign, ahead (M,), v (M,)) — the
        ego's road position, its direction of travel along s (±1), distances ahead on a 1 m
        grid and v there, the highest speed from which the lane beyond can be driven within
        ``curve_lateral_accel``, braking for its tighter parts at ``curve_decel``: v(a) =
        min over a' ≥ a of √(a_lat / |κ_lane(a')| + 2·b·(a' − a)) [m/s]."""
        c = self.parameters
        s0, _ = (float(v) for v in road.to_frame(ego.x, ego.y))
        lane = road.lanes[current_lane(road, ego.x, ego.y)].offset
        sign = 1.0 if math.cos(ego.heading - float(road.reference.heading_at(s0))) >= 0.0 else -1.0
        travel = max(ego.speed, self.vehicle.max_speed * 0.5) * self.horizon * self.parameters.dt
        reach = travel + self.vehicle.max_speed**2 / (2 * c.curve_decel)
        ahead = np.arange(0.0, reach + 1.0, 1.0)
        kappa = road.reference.mean_curvature(s0 + sign * ahead, _CURVE_WINDOW)
        lane_kappa = np.abs(lane_curvature(kappa, lane))
        # The mean turn rounds a curve's start off over the window: its largest within half
        # a window either side keeps the full curvature from where the arc begins.
        half = int(_CURVE_WINDOW / 2)
        padded = np.pad(lane_kappa, half, mode="edge")
        lane_kappa = np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1).max(axis=1)
        with np.errstate(divide="ignore"):
            squared = np.where(lane_kappa > 1e-9, c.curve_lateral_accel / np.maximum(lane_kappa, 1e-9), np.inf)
        # Braking for what comes: v(s)² = min over s' ≥ s of v_c(s')² + 2b(s' − s).
        squared = np.minimum.accumulate((squared + 2 * c.curve_decel * ahead)[::-1])[::-1] - 2 * c.curve_decel * ahead
        return s0, sign, ahead, np.sqrt(np.maximum(squared, 0.0))

    def _road_stages(self, road: Road, states: np.ndarray, heading_ref: float, lane_offset: float):
        """Per stage 1..N: the road's tangent frame beside the planned position (N, 3), the
        direction of travel to hold there (N,), the steering of the lane's curvature (N,)
        and the stage's road position s (N,; None on a straight road, where the rest is
        constant; ``react_mpc/lanes.py``). The positions are the guess's: the frames are the
        road's linearisation about the plan being improved."""
        N = self.horizon
        if road.is_straight:
            return (np.tile([road.origin[0], road.origin[1], road.heading], (N, 1)), np.full(N, heading_ref),
                    np.zeros(N), None)
        x, y = states[1:, 0], states[1:, 1]
        s, _ = road.to_frame(np.r_[states[0, 0], x], np.r_[states[0, 1], y])
        reference = road.reference
        frames = reference.tangent_frames(s[1:])
        headings = np.unwrap(reference.heading_at(s))
        heading_refs = heading_ref + (headings[1:] - headings[0])
        against = math.cos(heading_ref - headings[0]) < 0.0
        kappa = reference.mean_curvature(s[1:], _CURVE_WINDOW)
        lane = lane_curvature(kappa, lane_offset)
        return frames, heading_refs, steer_for_curvature(-lane if against else lane, self.vehicle), s[1:]

    def _boundaries(self, road: Road) -> int:
        """The boundary count of the problem for ``road`` (see :func:`padded_boundaries`)."""
        if self.risk.field.road_field == "paper" and len(road.lanes) == 1:
            return 2
        return self.parameters.max_lanes + 1

    def _problem(self, slots: int, boundaries: int):
        key = (slots, boundaries)
        if key not in self._problems:
            size = ProblemSize(self.horizon, slots, boundaries, self.parameters.ego_discs, self.parameters.risk_model)
            problem = cached_problem(self.model, self.risk.field, size, self.baselines.drf)
            p = self.parameters
            if self.backend == "rti":
                solver = BACKENDS["rti"](problem, qp_solver=p.qp_solver, tolerance=p.tolerance, eps=p.osqp_eps,
                                         max_qp_iterations=p.osqp_max_iter, hpipm_iterations=p.qp_max_iterations)
            else:
                solver = BACKENDS["ipopt"](problem, max_iterations=p.ipopt_max_iterations, tolerance=p.ipopt_tolerance,
                                           deadline=self.deadline)
            self._problems[key] = (problem, solver)
        return self._problems[key]

    def _initial_guess(self, x0: np.ndarray, applied: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The previous solution shifted one stage, or coasting with the inputs in force."""
        N = self.horizon
        if self._guess is None:
            controls = np.tile(applied, (N, 1))
            controls[:, 0] = 0.0
            return self.model.rollout(x0, controls), controls
        states, controls = self._guess
        controls = shifted_controls(controls)
        shifted = np.vstack([states[1:], self.model.step(states[-1], controls[-1])[None, :]])
        shifted[0] = x0
        shifted[:, 3] = np.maximum(shifted[:, 3], 0.0)
        return shifted, controls

    def _safer_guess(self, problem, p, states, controls, applied, x0, road, mode, heading_ref):
        """On a cold start, the in-lane guess that keeps clear of the participants longest.

        A guess through a participant's centre is a saddle of the collision constraint
        (its gradient vanishes there): from coasting, both backends converged to plans that
        drive through a parked car, or brake in front of a car closing from behind. So full
        braking and, where the mode allows it, full acceleration are tried too.
        """
        def clearance(candidate):
            g = problem.constraint_values(problem.assemble(*candidate, applied), p)[problem.collision_rows]
            return float(g.min()) if g.size else np.inf

        best, best_clearance = (states, controls), clearance((states, controls))
        if best_clearance >= 1.0:
            return best
        lane = road.lanes[mode.lane]
        for acceleration in (-self.vehicle.max_brake, mode.max_accel):
            if acceleration == 0.0:
                continue
            candidate = lane_plan(self.model, x0, self.horizon, acceleration, road, lane.offset, heading_ref, applied)
            value = clearance(candidate)
            if value > best_clearance:
                best, best_clearance = candidate, value
        return best

    def _parameters(self, problem: AvoidanceProblem, ego: EgoState, predicted: np.ndarray, others, road: Road,
                    mode: ConstraintMode, stages, slots: int) -> tuple[np.ndarray, np.ndarray]:
        """The parameter vector and the (N, slots) mask of real participants; ``stages`` are
        the road's per-stage frames and references (:meth:`_road_stages`)."""
        c = self.parameters
        N = self.horizon
        agents = np.zeros((N_ROW, slots, N))
        agents[0], agents[1] = ego.x + _PARKED, ego.y + _PARKED
        agents[6] = agents[7] = 1.0
        active = np.zeros((N, slots), bool)
        if len(others):
            # The nearest participants over the horizon (to the coasting ego) take the slots.
            coast = ego.x + ego.speed * np.cos(ego.heading) * self.parameters.dt * np.arange(N + 1)
            coast_y = ego.y + ego.speed * np.sin(ego.heading) * self.parameters.dt * np.arange(N + 1)
            gaps = np.hypot(predicted[:, :, 0] - coast, predicted[:, :, 1] - coast_y).min(axis=1)
            chosen = np.argsort(gaps, kind="stable")[:slots]
            for slot, index in enumerate(chosen):
                other = others[index]
                pose = predicted[index, 1:]  # stages 1..N
                agents[0:4, slot, :] = pose.T
                agents[4:8, slot, :] = np.array([other.severity, other.mass, other.length, other.width])[:, None]
                active[:, slot] = True
        offsets, markings = zip(*road.boundaries())
        offsets, lambdas = padded_boundaries(offsets, boundary_weights(markings, self.risk.field),
                                             problem.size.boundaries, self.risk.field)
        frames, heading_refs, steer_refs, stage_s = stages
        speed_refs = np.full(N, mode.target_speed)
        self._curve_caps = None
        if self._curve is not None:  # no faster at a stage than the curve speed where it is planned to be
            s0, sign, ahead, cap = self._curve
            self._curve_caps = np.interp(sign * (stage_s - s0), ahead, cap)
            speed_refs = np.minimum(speed_refs, self._curve_caps)
        weights = dict(lateral=mode.lateral_weight, heading=c.heading, speed=c.speed, accel=c.accel,
                       steer=c.steer, accel_rate=c.accel_rate, steer_rate=c.steer_rate,
                       risk=mode.risk_weight / (reference_energy(ego.speed, ego.mass, self.risk.normalisation)
                                                if self.parameters.risk_model == "react" else self.baselines.drf.emergency),
                       terminal=c.terminal)
        p = problem.pack(
            reference=[road.lanes[mode.lane].offset], speed_ref=speed_refs,
            weights=[weights[name] for name in WEIGHTS], slack=[c.slack_linear, c.slack_quadratic],
            body=[ego.length, ego.width, ego.mass], road=frames, heading_ref=heading_refs, steer_ref=steer_refs,
            offsets=offsets,
            lambdas=lambdas, agents=agents.reshape(N_ROW, slots * N, order="F"),
        )
        return p, active

    def _bounds(self, problem: AvoidanceProblem, ego: EgoState, mode: ConstraintMode, guess_states: np.ndarray,
                x0: np.ndarray, applied: np.ndarray, active: np.ndarray):
        v = self.vehicle
        N, dt = self.horizon, self.parameters.dt
        lower = np.full(N, mode.min_accel)
        upper = np.full(N, mode.max_accel)
        # The inputs move from the ones in force at the actuators' rates; where a new mode's
        # box is out of reach for the first stages, those stages get as close as they can.
        rate = np.array([v.max_jerk, v.max_steer_rate])
        reach = dt * np.arange(1, N + 1)[:, None] * rate
        lowest, highest = applied - reach, applied + reach
        speed_bounds = self._speed_bounds(x0[3], applied[0])
        self._speed_limit = speed_bounds[1]  # v_max, or above it while the jerk limit keeps accelerating
        if self._curve_caps is not None:
            # The curve speed as a bound, not only a reference: no stage faster than its lane's
            # curvature allows — or than braking gently from now reaches, so the bound never
            # asks for more braking than the mode's half (the QP stays feasible).
            # (faster than the curve allows already, e.g. handed over mid-curve: the mode's full braking)
            gentle = mode.min_accel if x0[3] > self._curve_caps[0] else 0.5 * mode.min_accel
            ramp = np.maximum(applied[0] - v.max_jerk * dt * np.arange(1, N + 1), gentle)
            floor = x0[3] + dt * np.cumsum(ramp)
            speed_bounds = (speed_bounds[0], np.minimum(speed_bounds[1], np.maximum(self._curve_caps, floor)))
        lower = np.minimum(np.maximum(lower, lowest[:, 0]), highest[:, 0])
        upper = np.maximum(np.minimum(upper, highest[:, 0]), lowest[:, 0])
        ceiling = self._speed_ceiling(x0[3], upper, speed_bounds[1])
        steer = lateral_steer_limit(ceiling, mode.max_lateral_accel, v)
        lower = np.column_stack([lower, np.minimum(np.maximum(-steer, lowest[:, 1]), highest[:, 1])])
        upper = np.column_stack([upper, np.maximum(np.minimum(steer, highest[:, 1]), lowest[:, 1])])
        # The friction circle, where the rate limits cannot reach inside it yet (braking
        # hard in a curve now): no worse than the least grip use the rates allow.
        nearest = np.sign(applied) * np.maximum(np.abs(applied) - reach, 0.0)  # inputs closest to 0 at stage k
        self._grip_limit = np.maximum(1.0, 1.001 * grip_usage(ceiling, nearest[:, 0], nearest[:, 1], v))
        # Planned with a margin: one real-time iteration meets the row only to first order
        # (cold starts overshot it by up to 6 %), and the plan is verified against the limit.
        return problem.bounds(x0, applied, lower, upper, v.max_speed, mode.lateral_band[0], mode.lateral_band[1],
                              active, (v.max_jerk, v.max_steer_rate), (ego.length, ego.width), speed_bounds,
                              _GRIP_MARGIN * self._grip_limit)

    def _speed_ceiling(self, speed: float, max_accel: np.ndarray, speed_limit: np.ndarray) -> np.ndarray:
        """The highest speed any admissible plan can have by the end of each stage (N,):
        the steering bound of a stage is taken at it, so the lateral-acceleration limit
        holds at the plan's own speeds, whatever they turn out to be (the guess's speeds,
        used before, let ok plans reach 9–34 m/s² where 7 was the limit)."""
        return np.minimum(speed + self.parameters.dt * np.cumsum(np.maximum(max_accel, 0.0)), speed_limit)

    def _speed_bounds(self, speed: float, acceleration: float) -> tuple[np.ndarray, np.ndarray]:
        """0 ≤ v ≤ v_max at stages 1..N, widened where the jerk limit makes them unreachable.

        Stopped with the brakes applied (v = 0, a = −5 m/s²), or at top speed while
        accelerating, the acceleration can only move back at the jerk limit, so the model's
        speed passes 0 (or v_max) before it can stop: a hard bound there made the QP
        infeasible and the planner fall back. The bound follows the extreme speed the
        model reaches when the acceleration moves to 0 as fast as it can; the plan is then
        re-simulated with the plant's standstill (:meth:`_physical`).
        """
        v = self.vehicle
        dt, N = self.parameters.dt, self.horizon
        ramp = v.max_jerk * dt * np.arange(1, N + 1)
        lowest = speed + dt * np.cumsum(np.minimum(acceleration + ramp, 0.0))
        highest = speed + dt * np.cumsum(np.maximum(acceleration - ramp, 0.0))
        return np.minimum(lowest, 0.0), np.maximum(highest, v.max_speed)

    def _physical(self, x0: np.ndarray, states: np.ndarray, controls: np.ndarray):
        """The plan as the vehicle drives it: a planned speed below zero (allowed by
        :meth:`_speed_bounds`) becomes a stop."""
        return (states, controls) if states[:, 3].min() >= 0.0 else self._driven(x0, controls)

    def _driven(self, x0: np.ndarray, controls: np.ndarray):
        """States and controls of ``controls`` driven by the plant from ``x0``: the braking
        that takes effect ends at standstill."""
        controls = np.array(controls)
        states = self.model.rollout(x0, controls)
        controls[:, 0] = np.diff(states[:, 3]) / self.model.dt
        return states, controls

    def _optimise(self, ego, others, predicted, road, mode, assessment, x0, heading_ref, start, deadline,
                  guess: tuple[np.ndarray, np.ndarray] | None = None) -> Plan:
        """Solve with ``mode``; ``guess`` (this step's states and controls) replaces the
        shifted previous solution as the starting point; ``deadline`` is the step's
        absolute wall-clock deadline, or None."""
        slots = _slots_for(len(others), self.parameters.max_participants)
        problem, solver = self._problem(slots, self._boundaries(road))
        applied = self._applied(ego)
        guess_states, guess_controls = self._initial_guess(x0, applied) if guess is None else guess
        lane_offset = road.lanes[mode.lane].offset
        stages = self._road_stages(road, guess_states, heading_ref, lane_offset)
        p, active = self._parameters(problem, ego, predicted, others, road, mode, stages, slots)
        if guess is None and not self._warm:
            guess_states, guess_controls = self._safer_guess(problem, p, guess_states, guess_controls, applied,
                                                             x0, road, mode, heading_ref)
            if not road.is_straight:  # the road linearised about the guess actually taken
                stages = self._road_stages(road, guess_states, heading_ref, lane_offset)
                p, active = self._parameters(problem, ego, predicted, others, road, mode, stages, slots)
        bounds = self._bounds(problem, ego, mode, guess_states, x0, applied, active)
        # A cold start, and an escalation (the same step under far wider bounds), get the
        # cold iterations; a warm step continues from the shifted solution.
        iterations = self.parameters.max_iterations if (self._warm and guess is None) else \
            self.parameters.cold_iterations
        try:
            result = solver.solve(problem.assemble(guess_states, guess_controls, applied), p, bounds, iterations,
                                  deadline)
            for _ in range(_RELINEARISATIONS if not road.is_straight else 0):
                # On a curve the road's frames are tangent where the guess was; a plan that
                # ends far from it along the road (a cold start coasting where the plan
                # brakes) is solved again about itself, so the lane and road rows hold it
                # within δ²/(2R) of the curved lanes.
                if not (result.ok and np.all(np.isfinite(result.z))):
                    break
                planned = problem.states(np.clip(result.z, bounds[0], bounds[1]))
                moved = np.abs(road.to_frame(planned[1:, 0], planned[1:, 1])[0]
                               - road.to_frame(guess_states[1:, 0], guess_states[1:, 1])[0])
                if moved.max() <= _FRAME_SHIFT:
                    break
                stages = self._road_stages(road, planned, heading_ref, lane_offset)
                p_new, active_new = self._parameters(problem, ego, predicted, others, road, mode, stages, slots)
                bounds_new = self._bounds(problem, ego, mode, planned, x0, applied, active_new)
                again = solver.solve(np.clip(result.z, bounds_new[0], bounds_new[1]), p_new, bounds_new,
                                     self.parameters.cold_iterations, deadline)
                if not again.ok:  # keep the plan in hand, about its own frames
                    stages = self._road_stages(road, guess_states, heading_ref, lane_offset)
                    p, active = self._parameters(problem, ego, predicted, others, road, mode, stages, slots)
                    bounds = self._bounds(problem, ego, mode, guess_states, x0, applied, active)
                    break
                guess_states, p, active, bounds, result = planned, p_new, active_new, bounds_new, again
        except Exception as error:  # a crashing solver: fall back with the problem at hand
            result = SolverResult(np.zeros(problem.nz), "error", f"{type(error).__name__}: {error}", 0, 0.0)
        timings = (result.solve_time, result.linearisation_time, result.qp_time)
        if not all(isinstance(t, (int, float)) and math.isfinite(t) and t >= 0.0 for t in timings):
            # a backend that cannot say how long it took cannot be trusted on the rest
            result = dataclasses.replace(result, status="non_finite", detail=f"timing {timings!r} after {result.detail}",
                                         solve_time=0.0, linearisation_time=0.0, qp_time=0.0)
        self._solver_times[0] += result.linearisation_time
        self._solver_times[1] += result.qp_time
        context = (problem, p, bounds, applied)
        self._context = (problem, p, bounds, applied, x0, road, mode, heading_ref, start)
        _, radius = disc_geometry(ego.length, ego.width, problem.size.discs)
        edges = road.boundaries()
        self._road_edges = (edges[0][0] + radius, edges[-1][0] - radius)  # disc centres' road band
        if result.ok and not np.all(np.isfinite(result.z)):
            result = dataclasses.replace(result, status="non_finite", detail=f"non-finite solution after {result.detail}")
        if result.status == "deadline" and np.all(np.isfinite(result.z)):
            late = np.clip(result.z, bounds[0], bounds[1])
            self._late = (problem.states(late), problem.controls(late))
        if not result.ok:
            return self._fallback(result, context, solver, x0, road, mode, assessment, heading_ref, start,
                                  keep_warm=result.status == "deadline")
        lbz, ubz = bounds[0], bounds[1]
        z = np.clip(result.z, lbz, ubz)  # solver tolerances may overshoot a bound by ~eps
        states, controls = self._physical(x0, problem.states(z), problem.controls(z))
        defect = problem.dynamics_defect(states, controls)
        if defect > self.parameters.defect_tolerance:
            failed = dataclasses.replace(result, status="defect",
                                         detail=f"dynamics residual {defect:.3g} after {result.detail}")
            return self._fallback(failed, context, solver, x0, road, mode, assessment, heading_ref, start)
        return self._plan(states, controls, mode, assessment, result, problem, p, start, applied, slacks=z,
                          defect=defect)

    def _plan(self, states, controls, mode, assessment, result, problem, p, start, applied, slacks=None,
              defect=None) -> Plan:
        """``slacks``: the solver's decision vector, whose slacks enter the cost breakdown
        (a fallback plan is costed with zero slack)."""
        if problem is None:  # an internal error before the problem existed
            cost = LazyCost(lambda: dict.fromkeys(COST_GROUPS, 0.0))
            defect = 0.0
        else:
            z = problem.assemble(states, controls, applied)
            if slacks is not None:
                z[problem.ix_slack_collision] = slacks[problem.ix_slack_collision]
                z[problem.ix_slack_road] = slacks[problem.ix_slack_road]
            cost = LazyCost(lambda: dict(zip(COST_GROUPS, problem.cost_terms(z, p))))
            if defect is None:
                defect = problem.dynamics_defect(states, controls)
        states, controls = np.array(states, float), np.array(controls, float)
        states.flags.writeable = controls.flags.writeable = False
        max_slack = 0.0 if (slacks is None or problem is None) else float(
            np.max(slacks[problem.ix_slack_collision], initial=0.0))
        _, _, bounds, *_ = self._context if problem is not None else (None,) * 3
        safe = problem is not None and self._verified(problem, p, bounds, states, controls, applied)
        return Plan(states=states, controls=controls, dt=self.parameters.dt, level=self._step_level, mode=mode.name,
                    status=result.status, detail=result.detail, backend=self.backend, iterations=result.iterations,
                    solve_time=result.solve_time, step_time=time.perf_counter() - start,
                    cost=cost, defect=defect, limits=mode, assessment=assessment, max_collision_slack=max_slack,
                    ignored=self._step_ignored, safe=safe)

    def _collision_free(self, problem: AvoidanceProblem, p: np.ndarray, bounds, states, controls, applied) -> bool:
        g = problem.constraint_values(problem.assemble(states, controls, applied), p)
        rows = problem.collision_rows
        return bool(np.all(np.isfinite(g)) and np.all(g[rows] >= bounds[2][rows] - 1e-6))

    def _verified(self, problem: AvoidanceProblem, p: np.ndarray, bounds, states, controls, applied) -> bool:
        """Does the trajectory keep its collision rows (with no slack, within
        ``escalation_slack`` of the ellipse) against this step's predictions, its body on
        the road (within ``road_tolerance``), and the vehicle's limits — acceleration,
        steering, speed, lateral acceleration and the friction circle at the plan's own
        speeds — at every stage? The solver's own "ok" is not
        taken on trust: one real-time iteration satisfies the constraints only to first
        order, and the slacks may be in use."""
        g = problem.constraint_values(problem.assemble(states, controls, applied), p)
        collision = problem.collision_rows
        tolerance = self.parameters.road_tolerance
        # The road, not the mode's lane band: a lane change in progress is not a violation.
        low, high = self._road_edges
        return bool(np.all(np.isfinite(g)) and self._within_limits(states, controls, applied)
                    and self._last_stage_clear(problem, p, bounds, states)
                    and np.all(g[collision] >= bounds[2][collision] - self.parameters.escalation_slack)
                    and np.all(g[problem.road_lo_rows] >= low - tolerance)
                    and np.all(g[problem.road_hi_rows] <= high + tolerance))

    def _within_limits(self, states, controls, applied) -> bool:
        """The vehicle's own limits at every stage (the mode's comfort box may be out of
        reach of the rate limits for the first stages after a mode change), the jerk and
        steering-rate limits from the inputs in force ``applied`` included (an acceleration
        cut short by standstill or top speed is the plant's, not a jerk)."""
        v = self.vehicle
        dt = self.parameters.dt
        previous = np.vstack([np.asarray(self._commanded if applied is None else applied, float), controls[:-1]])
        cut = (states[1:, 3] <= 1e-6) | (states[1:, 3] >= v.max_speed - 1e-6)
        if np.any((np.abs(controls[:, 0] - previous[:, 0]) > v.max_jerk * dt + 1e-6) & ~cut) or \
                np.any(np.abs(controls[:, 1] - previous[:, 1]) > v.max_steer_rate * dt + 1e-6):
            return False
        fastest = np.maximum(states[:-1, 3], states[1:, 3])
        lateral = lateral_acceleration(fastest, controls[:, 1], v)
        grip = grip_usage(fastest, controls[:, 0], controls[:, 1], v)
        return bool(np.all(np.abs(lateral) <= v.max_lateral_accel * 1.01) and np.all(grip <= self._grip_limit + 1e-3)
                    and np.all(controls[:, 0] >= -v.max_brake - 1e-6) and np.all(controls[:, 0] <= v.max_accel + 1e-6)
                    and np.all(np.abs(controls[:, 1]) <= v.max_steer + 1e-9)
                    and np.all(states[:, 3] >= -1e-9) and np.all(states[1:, 3] <= self._speed_limit + 1e-6))

    def _last_stage_clear(self, problem: AvoidanceProblem, p: np.ndarray, bounds, states) -> bool:
        """The last stage has no collision rows in the OCP (their slack would have no stage
        input to live in), so its pose is checked here, against the same ellipses, with no
        tolerance: a plan ending inside a participant is not ok."""
        rows = problem.collision_rows[-problem.size.slots * problem.size.discs:]  # stage N−1's: same activity
        g = problem.final_collision_values(states[-1], p)
        # + 1e-9: the row is √(r̃² + 1e-9), so this is r̃² ≥ 1 (+ 1e-9), no looser
        return bool(np.all(np.isfinite(g)) and np.all(g >= bounds[2][rows] + 1e-9))

    def _replace_unsafe(self, plan: Plan) -> Plan:
        """The optimiser's plan failed verification: a verified fallback replaces it
        (status "constraint_violation"). If none verifies, a collision is predicted
        whatever the ego does, and the plan returned (status "unsafe") is the one that
        mitigates it: of the optimiser's plan, its steering under full braking, and full
        braking in the lane, the one reaching the first contact at the lowest speed.

        The optimiser alone does not mitigate: its exact penalty weighs how deep the
        ellipses overlap, not how fast, and it chose to coast past a slow car cutting in
        (contact at 14 m/s) over braking behind it."""
        problem, p, bounds, applied, x0, road, mode, heading_ref, start = self._context
        failed = SolverResult(np.zeros(0), "constraint_violation",
                              f"plan violates its constraints (collision slack {plan.max_collision_slack:.2f})",
                              plan.iterations, plan.solve_time)
        candidates = list(self._fallback_candidates(x0, road, mode, heading_ref, applied))
        for states, controls, what in candidates:
            if self._verified(problem, p, bounds, states, controls, applied):
                return self._plan(states, controls, mode, plan.assessment, _with(failed, f"{what} ({failed.detail})"),
                                  problem, p, start, applied)
        braking_states, braking_controls, braking = candidates[-1]
        # the optimiser's steering is within the steering and rate limits already
        options = [(plan.states, plan.controls, None),
                   (*braking_with_steering(self.model, x0, plan.controls[:, 1], applied),
                    "the optimiser's steering under full braking"),
                   (braking_states, braking_controls, braking)]
        # Only plans the tyres can drive: one real-time iteration may leave the optimiser's
        # plan beyond the friction ellipse, which the linearised rows kept only to first order.
        feasible = [option for option in options if self._within_limits(option[0], option[1], applied)]
        options = feasible or options
        speeds = [self._contact_speed(problem, p, bounds, states, controls, applied) for states, controls, _ in options]
        best = int(np.argmin(speeds))  # the first of equals: the optimiser's plan
        states, controls, what = options[best]
        detail = f"no collision-free plan found: {plan.detail}; contact at {speeds[best]:.1f} m/s"
        if what is None:
            return dataclasses.replace(plan, status="unsafe", detail=detail)
        mitigated = SolverResult(np.zeros(0), "unsafe", f"mitigation: {what} ({detail})", plan.iterations,
                                 plan.solve_time)
        return self._plan(states, controls, mode, plan.assessment, mitigated, problem, p, start, applied)

    def _contact_speed(self, problem: AvoidanceProblem, p: np.ndarray, bounds, states, controls, applied) -> float:
        """The speed at which the ego and a participant meet at the first stage whose
        collision rows are broken (no slack, no tolerance) — the norm of their relative
        velocity, the largest over the participants met there — or 0 if none is: the harm
        a plan predicts. Relative, not the ego's own: braking for a car closing from behind
        raises it."""
        S, N, D = problem.size.slots, problem.size.horizon, problem.size.discs
        g = problem.constraint_values(problem.assemble(states, controls, applied), p)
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

    def _fallback_candidates(self, x0, road, mode, heading_ref, applied):
        """The previous plan shifted one stage and re-simulated (if it was the optimiser's),
        then full braking in the mode's lane."""
        previous = self._previous
        if previous is not None and not previous.fallback:
            yield (*self._driven(x0, shifted_controls(np.asarray(previous.controls))), "shifted previous plan")
        lane = road.lanes[mode.lane]
        states, controls = lane_plan(self.model, x0, self.horizon, -self.vehicle.max_brake, road, lane.offset,
                                     heading_ref, self._commanded if applied is None else applied)
        yield states, controls, f"full braking in lane {mode.lane}"

    def _fallback(self, result: SolverResult, context, solver, x0, road, mode: ConstraintMode,
                  assessment: Assessment, heading_ref: float, start: float, keep_warm: bool = False) -> Plan:
        """A safe plan in place of a failed solve; after a failure (not a late but sound
        solve, ``keep_warm``) the solver starts afresh next step."""
        if solver is not None and not keep_warm:
            solver.reset()
        problem, p, bounds, applied = context if context is not None else (None, None, None, None)
        candidates = list(self._fallback_candidates(x0, road, mode, heading_ref, applied))
        if problem is not None and len(candidates) == 2:
            states, controls, what = candidates[0]
            # the previous plan from the state now: collision-free, and still drivable
            if self._collision_free(problem, p, bounds, states, controls, applied) and \
                    self._within_limits(states, controls, applied):
                return self._plan(states, controls, mode, assessment, _with(result, f"{what} ({result.detail})"),
                                  problem, p, start, applied)
        states, controls, what = candidates[-1]
        return self._plan(states, controls, mode, assessment, _with(result, f"{what} ({result.detail})"), problem, p,
                          start, applied)


def _with(result: SolverResult, detail: str) -> SolverResult:
    return dataclasses.replace(result, detail=detail)
