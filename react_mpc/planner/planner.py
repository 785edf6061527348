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

import contextlib
import dataclasses
import math
import logging
import threading
import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .. import _validate as check
from .._frozen import FrozenDict
from .._repr import summary as _summary
from ..ocp.instance import ConstraintMode, Instance, StepScene, instantiate, slot_counts, slots_for
from ..ocp.problem import COST_GROUPS, AvoidanceProblem, ProblemSize, cached_problem
from ..ocp.solvers import BACKENDS, SolverResult
from ..ocp.verification import verified
from ..params import RiskParameters, VehicleParameters, risk_parameters, vehicle_parameters
from ..risk import Assessment, assess
from ..risk.assess import reference_energy
from ..risk.baselines import baseline_parameters, drf
from ..risk.inputs import resolve_scene
from ..risk.riskmap import SECTORS
from ..scene import EgoState, Participant, Road
from ..traffic import Traffic
from ..vehicle.bicycle import KinematicBicycle
from . import fallback
from .config import CODEGEN_MODES, ControllerParameters, controller_parameters
from .curves import CurveProfile, curve_profile, curve_speed
from .fallback import lane_plan, shifted_controls
from .inputs import check_on_road, check_speed, check_vehicle, vehicle_sets
from .manoeuvres import lane_changes
from .modes import for_the_road, select_mode
from .plan import LazyCost, Plan
from .prediction import predict
from .supervisor import Decision, Supervisor

_log = logging.getLogger(__name__)

#: On curves: a plan more than this far along the road from the guess its frames were taken
#: at [m] is solved again about itself (the tangent frames' error grows as δ²/(2R)) …
_FRAME_SHIFT = 1.0
#: … at most this many times per solve.
_RELINEARISATIONS = 2

__all__ = ["Planner", "slot_counts"]


@dataclass(eq=False)
class _Step:
    """What one :meth:`Planner.step` knows, passed along its pipeline instead of kept on
    the planner: the scene, the assessment and decision, and the solves' running totals."""

    scene: StepScene
    traffic: Traffic
    assessment: Assessment
    decision: Decision
    start: float  # the step's start on the wall clock (perf_counter) [s]
    deadline: float | None  # its absolute wall-clock deadline, or None
    ignored: int  # participants beyond max_participants
    solver_times: list = field(default_factory=lambda: [0.0, 0.0])  # linearisation, QP [s], over the step's solves
    late: tuple[np.ndarray, np.ndarray] | None = None  # a solution that came too late: the next warm start
    solves: int = 0  # optimiser calls so far (what makes a step slow: bench latency's closed loop reports it)
    iterations_left: int | None = None  # SQP iterations the step's further solves may still spend (None: no budget)

    def allowance(self, wanted: int) -> int:
        """The SQP iterations the next solve may take of the ``wanted``: all of them for the
        step's first solve, else at most what is left (0: the budget is spent)."""
        return wanted if self.iterations_left is None or self.solves == 0 else min(wanted, self.iterations_left)

    def spend(self, iterations: int) -> None:
        """Count a solve's iterations: the first solve's are its own, every later one's
        (at least one: its linearisation) come off the budget."""
        if self.iterations_left is not None and self.solves > 1:
            self.iterations_left = max(self.iterations_left - max(iterations, 1), 0)


@dataclass(frozen=True, eq=False)
class _Attempt:
    """A plan and the instance it was planned (and is verified) in (None: no problem)."""

    plan: Plan
    instance: Instance | None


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
    second per parameter set on a quiet machine, once per process (planners with the same
    vehicle, time step and risk parameters share them, in any thread). With
    ``warm_up=False`` call :meth:`warm_up` before the loop; otherwise a missing problem is
    built inside ``step``. A scene with more participants than ``max_participants`` plans
    against the nearest ones (``plan.ignored`` counts the rest).

    ``codegen`` overrides the set's ``solver.codegen``: "off" evaluates the problems in
    CasADi's virtual machine; "load" through generated C code where the user's cache holds
    it (``react-mpc build`` compiles it); "build" compiles what the cache lacks first — at
    construction or :meth:`warm_up`, never in ``step`` (minutes once per machine and
    parameter set; later constructions load it in milliseconds). Without a compiler, or
    where compiling fails, one logged line says so and the virtual machine takes over: the
    plans are the same either way (:mod:`react_mpc.ocp.codegen`).

    Threads: a planner owns everything a step changes (its warm start, supervisor, solvers
    and evaluation buffers; the compiled problems it shares are never changed), so planners
    built in one thread and stepped from several plan exactly as they would one after the
    other. One planner is one episode and serves one thread at a time: ``step``,
    :meth:`reset` or :meth:`warm_up` called while another thread is inside one of them on
    the same planner raises ``RuntimeError`` instead of mixing two episodes' warm starts.
    """

    def __init__(self, parameters: ControllerParameters | str = "default", *, backend: str | None = None,
                 vehicle: VehicleParameters | str = "sedan", risk: RiskParameters | str = "default",
                 deadline: float | None = None, warm_up: bool = True, codegen: str | None = None):
        self.parameters = controller_parameters(parameters) if isinstance(parameters, str) else parameters
        if not isinstance(self.parameters, ControllerParameters):
            raise ValueError(f"parameters must be ControllerParameters or a set name, got {parameters!r}")
        self.backend = check.one_of("Planner.backend", backend or self.parameters.backend, tuple(BACKENDS))
        self.vehicle = vehicle_parameters(vehicle) if isinstance(vehicle, str) else vehicle
        if not isinstance(self.vehicle, VehicleParameters):
            raise ValueError(f"vehicle must be VehicleParameters or a set name, got {vehicle!r}")
        self._vehicle_sets = vehicle_sets(self.vehicle)
        self.risk = risk_parameters(risk) if isinstance(risk, str) else risk
        if not isinstance(self.risk, RiskParameters):
            raise ValueError(f"risk must be RiskParameters or a set name, got {risk!r}")
        self.baselines = baseline_parameters()  # the DRF of the ablation
        self.model = KinematicBicycle(self.vehicle, self.parameters.dt)
        self.supervisor = Supervisor(self.parameters, self.vehicle)
        self.horizon = self.parameters.horizon
        seconds = self.parameters.solver.deadline if deadline is None else \
            check.non_negative("Planner.deadline", deadline)
        self.deadline: float | None = seconds if seconds > 0.0 else None
        self.codegen = check.one_of("Planner.codegen", codegen or self.parameters.solver.codegen, CODEGEN_MODES)
        self._problems: dict[tuple[int, int], tuple[AvoidanceProblem, object]] = {}
        self._busy = threading.Lock()  # held by the thread inside step, reset or warm_up (see _inside)
        self._holder = ""
        self.reset()
        if check.boolean("Planner.warm_up", warm_up):
            self.warm_up()

    def warm_up(self) -> None:
        """Build every problem and solver ``step`` can need (idempotent)."""
        with self._inside("warm_up"):
            boundaries = {self.parameters.size.max_lanes + 1}
            if self.risk.field.road_field == "paper":
                boundaries.add(2)  # eq. 7's one-lane road cannot be padded (risk/field.py)
            for slots in slot_counts(self.parameters.size.max_participants):
                for count in sorted(boundaries):
                    self._problem(slots, count, self.codegen)

    def generated_code(self) -> dict[tuple[int, int], tuple[str, ...]]:
        """Per built problem (participant slots, road boundaries), the functions it
        evaluates through generated code (none: the virtual machine evaluates them all)."""
        return {key: problem.generated_functions() for key, (problem, _) in sorted(self._problems.items())}

    @contextlib.contextmanager
    def _inside(self, method: str):
        """Hold the planner for this thread while ``method`` runs, or refuse: two threads in
        one planner would interleave their warm starts and supervisor states (plans off by
        up to 8 m/s², no error). Never waits: a second caller is a bug in the caller, not a
        queue."""
        if not self._busy.acquire(blocking=False):
            raise RuntimeError(
                f"Planner.{method} called from thread {threading.current_thread().name!r} while thread "
                f"{self._holder!r} is inside this planner: a Planner serves one thread at a time (it "
                f"holds one episode's warm start); give each thread a Planner of its own")
        self._holder = threading.current_thread().name
        try:
            yield
        finally:
            self._busy.release()

    def __getstate__(self) -> dict:
        if self._problems:
            # Its compiled problems and solvers (CasADi, HPIPM, IPOPT objects) live in this
            # process; a copy without them would plan differently from the original's warm solver.
            raise TypeError("a Planner that has built its problems (warm_up, or a step) does not pickle or copy: "
                            "build a Planner in each process or thread instead (the compiled problems are cached "
                            "per process, so another of the same parameters starts in about 0.1 s)")
        state = self.__dict__.copy()
        del state["_busy"]  # a lock does not travel; a copy starts free
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._busy = threading.Lock()

    # --- public API ---------------------------------------------------------------------
    @property
    def vehicle_name(self) -> str | None:
        """The ``models/vehicles.toml`` set of this planner's vehicle, the ``EgoState.vehicle``
        it plans for (None: parameters of the user's own, which take any)."""
        return self._vehicle_sets[0] if self._vehicle_sets else None

    @_summary
    def __repr__(self) -> str:
        p = self.parameters
        solver = f"{self.backend}+{p.solver.qp_solver}" if self.backend == "rti" else self.backend
        deadline = "none" if self.deadline is None else f"{1e3 * self.deadline:g} ms"
        return (f"Planner({solver}, horizon {p.horizon} × {p.dt:g} s, prediction {p.prediction!r}, "
                f"risk model {p.risk_model!r}, mode selection {'on' if p.mode_selection else 'off'}, "
                f"vehicle {self.vehicle.length:g} m × {self.vehicle.width:g} m, deadline {deadline}, "
                f"{len(self._problems)} problem(s) built)")

    def reset(self) -> None:
        """Start a new episode: forget the warm start and the previous plan."""
        with self._inside("reset"):
            self._previous: Plan | None = None
            self.supervisor.reset()
            self._guess: tuple[np.ndarray, np.ndarray] | None = None
            self._warm = False
            self._commanded = np.zeros(2)  # the first control of the last plan: the actuators' state if not given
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

        Raises ``RuntimeError`` if another thread is inside this planner (see :class:`Planner`).

        Call it once every ``parameters.dt``: a plan holds each control for one stage, and
        the supervisor's timers count steps. Besides what the scene objects refuse, a
        ``ValueError`` names an ego of another vehicle set than the planner's, one faster
        than its vehicle's ``max_speed`` by more than ``SPEED_TOLERANCE``, and one
        farther beyond the road's edge than ``OFF_ROAD_LANES`` widths of the edge's lane
        (:mod:`react_mpc.planner.inputs`).
        """
        with self._inside("step"):
            return self._step(ego, participants, road, braking, desired_speed, predictions)

    # --- the pipeline ---------------------------------------------------------------------
    def _step(self, ego, participants, road, braking, desired_speed, predictions) -> Plan:
        start = time.perf_counter()
        ego, others, road, braking, desired = self._resolved(ego, participants, road, braking, desired_speed)
        traffic = Traffic(ego, others, road)  # every body projected onto the road once
        check_on_road(traffic)
        curve = self._curve(traffic)
        desired = min(desired, curve_speed(curve))
        predicted = predict(others, self.horizon, self.parameters.dt, self.parameters.prediction, predictions, road,
                            traffic)
        predicted_at = time.perf_counter()
        assessment = assess(ego, others, road, braking=braking, desired_speed=desired, parameters=self.risk)
        assessed_at = time.perf_counter()
        decision = self.supervisor.decide(*self._warning(assessment, traffic), traffic, desired,
                                          self._nearness(assessment))
        mode = self._mode(decision, traffic, curve)
        step = self._context(traffic, predicted, curve, assessment, decision, start)
        plan = self._planned(step, mode, desired)
        step_time = time.perf_counter() - start
        linearisation, qp = step.solver_times
        timing = {"prediction": predicted_at - start, "assessment": assessed_at - predicted_at,
                  "linearisation": linearisation, "qp": qp}
        timing["other"] = max(step_time - sum(timing.values()), 0.0)
        plan = dataclasses.replace(plan, step_time=step_time, timing=FrozenDict(timing), solves=step.solves)
        self._remember(plan, step)  # the plan returned, its timing and solves with it
        return plan

    def _resolved(self, ego, participants, road, braking, desired_speed):
        """The step's inputs checked at the boundary: (ego, others, road, braking, desired)."""
        ego, others, road, _ = resolve_scene(ego, participants, road, self.risk)
        check_vehicle(ego, self._vehicle_sets)
        check_speed(ego, self.vehicle)
        if len(road.lanes) > self.parameters.size.max_lanes:
            raise ValueError(f"road has {len(road.lanes)} lanes; this planner's problems take at most "
                             f"ControllerParameters.size.max_lanes = {self.parameters.size.max_lanes}")
        braking = check.in_range("braking", braking, 0.0, 1.0)
        # A desired speed above the vehicle's top speed is capped by the mode, not refused.
        desired = ego.speed if desired_speed is None else check.non_negative("desired_speed", desired_speed)
        return ego, others, road, braking, desired

    def _curve(self, traffic: Traffic) -> CurveProfile | None:
        """The curve speed along the ego's lane ahead, as far as the horizon and braking
        from top speed reach (None on a straight road)."""
        road, ego = traffic.road, traffic.ego
        if road.is_straight:
            return None
        curves = self.parameters.curves
        travel = max(ego.speed, self.vehicle.max_speed * 0.5) * self.horizon * self.parameters.dt
        reach = travel + self.vehicle.max_speed**2 / (2 * curves.curve_decel)
        lane = road.lanes[traffic.nearest_lane()].offset
        return curve_profile(traffic, lane, reach, curves.curve_lateral_accel, curves.curve_decel)

    def _mode(self, decision: Decision, traffic: Traffic, curve: CurveProfile | None) -> ConstraintMode:
        """The constraint mode of ``decision``, fitted to the road (:func:`for_the_road`)."""
        lane = traffic.nearest_lane() if decision.lane is None else decision.lane
        mode = select_mode(decision, lane, traffic.road, self.parameters, self.vehicle, traffic.against)
        return for_the_road(mode, traffic, curve, self.parameters, self.vehicle)

    def _context(self, traffic: Traffic, predicted: np.ndarray, curve, assessment: Assessment, decision: Decision,
                 start: float) -> _Step:
        ego, road = traffic.ego, traffic.road
        react = self.parameters.risk_model == "react"
        risk_scale = reference_energy(ego.speed, ego.mass, self.risk.normalisation) if react \
            else self.baselines.drf.emergency
        scene = StepScene(ego=ego, others=traffic.others, predicted=predicted, road=road,
                          x0=np.array([ego.x, ego.y, ego.heading, ego.speed]),
                          heading_ref=road.direction_at(ego.x, ego.y, ego.heading), applied=self._applied(ego),
                          curve=curve, risk_scale=risk_scale)
        # The real-time iteration's work per step is bounded by a count, not the clock: after
        # the first solve, re-linearisations, escalation and refinement share one budget.
        budget = self.parameters.solver.extra_iterations if self.backend == "rti" else None
        return _Step(scene, traffic, assessment, decision, start, None if self.deadline is None else start + self.deadline,
                     max(len(traffic.others) - self.parameters.size.max_participants, 0), iterations_left=budget)

    def _planned(self, step: _Step, mode: ConstraintMode, desired: float) -> Plan:
        """Solve → escalate → refine → verify → the manoeuvre classes (design choice 70) →
        mitigate; any internal failure becomes a fallback plan."""
        try:
            attempt = self._optimise(step, mode)
            decision = step.decision
            plan = attempt.plan
            slack = self.parameters.verification.escalation_slack
            if step.allowance(1) and (self._needs_escalation(plan) or (
                    not decision.open_lanes and not plan.fallback and plan.max_collision_slack > slack)):
                # The mode REACT's level chose cannot keep the plan collision-free (the
                # collision slacks are in use): plan again with the emergency the
                # supervisor names, from this solution, in the same step (an emergency
                # braking in its lane that needs collision slack opens the lanes).
                emergency = self._mode(self.supervisor.escalated(decision, step.scene.ego, desired), step.traffic,
                                       step.scene.curve)
                escalated = self._optimise(step, emergency, guess=(plan.states, plan.controls))
                if not escalated.plan.fallback:  # else keep this step's own (slack-using) plan
                    attempt = _Attempt(dataclasses.replace(
                        escalated.plan, detail=f"escalated from {mode.name}: {escalated.plan.detail}"),
                        escalated.instance)
            if attempt.plan.status == "ok" and not attempt.plan.safe and step.allowance(1):
                # One real-time iteration meets the nonlinear constraints only to first
                # order: continue from this plan under the same bounds (the cold-start
                # iterations, deterministic), and only then judge it.
                plan = attempt.plan
                refined = self._optimise(step, plan.limits, guess=(plan.states, plan.controls))
                if refined.plan.status == "ok":
                    attempt = _Attempt(dataclasses.replace(refined.plan, detail=f"refined: {refined.plan.detail}"),
                                       refined.instance)
            if attempt.plan.status == "ok" and not attempt.plan.safe:
                return self._manoeuvred(step, attempt) or self._mitigated(step, attempt)
            return attempt.plan
        except Exception as error:  # the loop must go on: any internal failure becomes a fallback
            _log.warning("planner step failed internally, fallback plan: %s: %s", type(error).__name__, error,
                         exc_info=_log.isEnabledFor(logging.DEBUG))
            failed = SolverResult(np.zeros(0), "error", f"{type(error).__name__}: {error}", 0, 0.0)
            return self._fallback(step, failed, None, mode).plan

    def _remember(self, plan: Plan, step: _Step) -> None:
        """What the next step starts from: the warm start and the actuators' state."""
        if plan.status != "ok":
            _log.debug("plan status %s (level %d, mode %s, fallback %s): %s", plan.status, plan.level, plan.mode,
                       plan.fallback, plan.detail)
        self._previous = plan
        if plan.status == "deadline" and step.late is not None:
            # The solution that came too late is the best guess there is: the next step
            # continues from it with its warm iterations, instead of a cold start that
            # would miss the deadline again.
            self._guess, self._warm = step.late, True
        else:
            self._guess = (plan.states, plan.controls)  # a fallback plan is a better guess than coasting,
            self._warm = not plan.fallback  # but after a failure the solver iterates as from a cold start
        self._commanded = np.array(plan.controls[0], float)

    # --- the warning ------------------------------------------------------------------------
    def _warning(self, assessment: Assessment, traffic: Traffic):
        """The level, direction and threat (participant, or None for the road) that select
        the mode: REACT's, or the DRF ablation's (its level, and the participant it rates
        riskiest with its sector)."""
        if self.parameters.risk_model == "react":
            return assessment.level, assessment.direction, assessment.dominant
        ego, others = traffic.ego, traffic.others
        result = drf(ego, others, traffic.road, parameters=self.baselines)
        if result.source is None:
            return result.level, "F", None
        other = others[result.source]
        bearing = math.atan2(other.y - ego.y, other.x - ego.x) - ego.heading
        return result.level, SECTORS[int(round(math.remainder(bearing, 2 * math.pi) / (math.pi / 4))) % 8], other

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
                and plan.max_collision_slack > self.parameters.verification.escalation_slack)

    # --- problems and solves ------------------------------------------------------------------
    def _boundaries(self, road: Road) -> int:
        """The boundary count of the problem for ``road`` (see :func:`padded_boundaries`)."""
        if self.risk.field.road_field == "paper" and len(road.lanes) == 1:
            return 2
        return self.parameters.size.max_lanes + 1

    def _problem(self, slots: int, boundaries: int, codegen: str = "off"):
        """The problem and solver of this size. Generated code enters only here from
        :meth:`warm_up` (``codegen``): a problem ``step`` has to build itself is evaluated by
        the virtual machine, so a step never compiles, loads or hashes a library."""
        key = (slots, boundaries)
        # A problem step built on the virtual machine gets its generated code at the next warm_up.
        if key not in self._problems or (codegen != "off" and self._problems[key][0].codegen == "off"):
            size = ProblemSize(self.horizon, slots, boundaries, self.parameters.size.ego_discs,
                               self.parameters.risk_model)
            # The compiled problem is shared; the buffers it is evaluated through are this planner's.
            problem = cached_problem(self.model, self.risk.field, size, self.baselines.drf).owned(codegen)
            p = self.parameters.solver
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

    def _safer_guess(self, instance: Instance, scene: StepScene, mode: ConstraintMode, states, controls):
        """On a cold start, the in-lane guess that keeps clear of the participants longest.

        A guess through a participant's centre is a saddle of the collision constraint
        (its gradient vanishes there): from coasting, both backends converged to plans that
        drive through a parked car, or brake in front of a car closing from behind. So full
        braking and, where the mode allows it, full acceleration are tried too.
        """
        def clearance(candidate):
            return self._clearance(instance, scene, candidate)

        best, best_clearance = (states, controls), clearance((states, controls))
        if best_clearance >= 1.0:
            return best
        lane = scene.road.lanes[mode.lane]
        for acceleration in (-self.vehicle.max_brake, mode.max_accel):
            if acceleration == 0.0:
                continue
            candidate = lane_plan(self.model, scene.x0, self.horizon, acceleration, scene.road, lane.offset,
                                  scene.heading_ref, scene.applied)
            value = clearance(candidate)
            if value > best_clearance:
                best, best_clearance = candidate, value
        return best

    def _clearance(self, instance: Instance, scene: StepScene, candidate) -> float:
        """The smallest collision row of ``candidate`` (states, controls) in ``instance``
        (inf without participants): how far the guess keeps clear of the predictions."""
        problem = instance.problem
        g = problem.constraint_values(problem.assemble(*candidate, scene.applied), instance.p)
        g = g[problem.collision_rows]
        return float(g.min()) if g.size else np.inf

    def _manoeuvred(self, step: _Step, attempt: _Attempt) -> Plan | None:
        """The optimiser's plan failed verification: solve again from each manoeuvre class
        (:mod:`react_mpc.planner.manoeuvres`, design choice 70), the guess clearest of the
        predictions first, and return the first plan that verifies (None: none does, or the
        budget is spent). ``SolverParameters.manoeuvre_iterations`` is added to what the
        step's budget has left (rti; on ipopt, where no count bounds a solve, 0 turns the
        classes off and any other value solves each to IPOPT's own limit). A class is
        solved through ``_optimise`` like any other solve: one that fails resets the solver
        (a cold start next step with OSQP; HPIPM keeps no warm start) and is dropped."""
        scene, plan = step.scene, attempt.plan
        budget = self.parameters.solver.manoeuvre_iterations
        if budget == 0 or attempt.instance is None:
            return None
        classes = lane_changes(self.model, scene.x0, self.horizon, plan.limits, scene.road, scene.heading_ref,
                               scene.applied)
        if not classes:
            return None
        ranked = sorted(classes, key=lambda c: -self._clearance(attempt.instance, scene, c.guess))  # stable on ties
        if step.iterations_left is not None:
            step.iterations_left += budget
        for manoeuvre in ranked:
            if not step.allowance(1):
                break
            tried = self._optimise(step, manoeuvre.mode, guess=manoeuvre.guess).plan
            if tried.status == "ok" and not tried.safe and step.allowance(1):
                again = self._optimise(step, manoeuvre.mode, guess=(tried.states, tried.controls)).plan
                tried = again if again.status == "ok" else tried
            if tried.status == "ok" and tried.safe:
                return dataclasses.replace(tried, detail=f"{manoeuvre.name}: {tried.detail}")
        return None

    def _physical(self, x0: np.ndarray, states: np.ndarray, controls: np.ndarray):
        """The plan as the vehicle drives it: a planned speed below zero (allowed by the
        widened speed bounds of :func:`react_mpc.ocp.instance.speed_envelope`) becomes a stop."""
        return (states, controls) if states[:, 3].min() >= 0.0 else fallback.driven(self.model, x0, controls)

    def _optimise(self, step: _Step, mode: ConstraintMode, guess: tuple[np.ndarray, np.ndarray] | None = None
                  ) -> _Attempt:
        """Solve with ``mode``; ``guess`` (this step's states and controls) replaces the
        shifted previous solution as the starting point."""
        scene = step.scene
        problem, solver = self._problem(slots_for(len(scene.others), self.parameters.size.max_participants),
                                        self._boundaries(scene.road))
        guess_states, guess_controls = self._initial_guess(scene.x0, scene.applied) if guess is None else guess
        instance = instantiate(problem, scene, mode, guess_states, self.parameters.weights, self.vehicle)
        if guess is None and not self._warm:
            guess_states, guess_controls = self._safer_guess(instance, scene, mode, guess_states, guess_controls)
            if not scene.road.is_straight:  # the road linearised about the guess actually taken
                instance = instantiate(problem, scene, mode, guess_states, self.parameters.weights, self.vehicle)
        # A cold start, and an escalation (the same step under far wider bounds), get the
        # cold iterations; a warm step continues from the shifted solution.
        iterations = step.allowance(self.parameters.solver.max_iterations if (self._warm and guess is None) else
                                    self.parameters.solver.cold_iterations)
        try:
            step.solves += 1
            result = solver.solve(problem.assemble(guess_states, guess_controls, scene.applied), instance.p,
                                  instance.bounds, iterations, step.deadline)
            step.spend(result.iterations)
            result, instance = self._relinearised(step, mode, solver, result, instance, guess_states)
        except Exception as error:  # a crashing solver: fall back with the problem at hand
            result = SolverResult(np.zeros(problem.nz), "error", f"{type(error).__name__}: {error}", 0, 0.0)
        timings = (result.solve_time, result.linearisation_time, result.qp_time)
        if not all(isinstance(t, (int, float)) and math.isfinite(t) and t >= 0.0 for t in timings):
            # a backend that cannot say how long it took cannot be trusted on the rest
            result = dataclasses.replace(result, status="non_finite", detail=f"timing {timings!r} after {result.detail}",
                                         solve_time=0.0, linearisation_time=0.0, qp_time=0.0)
        step.solver_times[0] += result.linearisation_time
        step.solver_times[1] += result.qp_time
        if result.ok and not np.all(np.isfinite(result.z)):
            result = dataclasses.replace(result, status="non_finite", detail=f"non-finite solution after {result.detail}")
        lbz, ubz = instance.bounds[0], instance.bounds[1]
        if result.status == "deadline" and np.all(np.isfinite(result.z)):
            late = np.clip(result.z, lbz, ubz)
            step.late = (problem.states(late), problem.controls(late))
        if not result.ok:
            if result.status != "deadline":  # after a failure the solver starts afresh next step
                solver.reset()
            return self._fallback(step, result, instance, mode)
        z = np.clip(result.z, lbz, ubz)  # solver tolerances may overshoot a bound by ~eps
        states, controls = self._physical(scene.x0, problem.states(z), problem.controls(z))
        defect = problem.dynamics_defect(states, controls)
        if defect > self.parameters.verification.defect_tolerance:
            failed = dataclasses.replace(result, status="defect",
                                         detail=f"dynamics residual {defect:.3g} after {result.detail}")
            solver.reset()
            return self._fallback(step, failed, instance, mode)
        return _Attempt(self._plan(step, instance, states, controls, mode, result, slacks=z, defect=defect), instance)

    def _relinearised(self, step: _Step, mode: ConstraintMode, solver, result: SolverResult, instance: Instance,
                      guess_states: np.ndarray) -> tuple[SolverResult, Instance]:
        """On a curve the road's frames are tangent where the guess was; a plan that ends
        far from it along the road (a cold start coasting where the plan brakes) is solved
        again about itself, so the lane and road rows hold it within δ²/(2R) of the curved
        lanes. A failed re-solve keeps the plan in hand, about its own frames."""
        scene, problem = step.scene, instance.problem
        for _ in range(_RELINEARISATIONS if not scene.road.is_straight else 0):
            if not (result.ok and np.all(np.isfinite(result.z))) or not step.allowance(1):
                break
            planned = problem.states(np.clip(result.z, instance.bounds[0], instance.bounds[1]))
            moved = np.abs(scene.road.to_frame(planned[1:, 0], planned[1:, 1])[0]
                           - scene.road.to_frame(guess_states[1:, 0], guess_states[1:, 1])[0])
            if moved.max() <= _FRAME_SHIFT:
                break
            again_instance = instantiate(problem, scene, mode, planned, self.parameters.weights, self.vehicle)
            step.solves += 1
            again = solver.solve(np.clip(result.z, again_instance.bounds[0], again_instance.bounds[1]),
                                 again_instance.p, again_instance.bounds,
                                 step.allowance(self.parameters.solver.cold_iterations), step.deadline)
            step.spend(again.iterations)
            if not again.ok:
                break
            guess_states, instance, result = planned, again_instance, again
        return result, instance

    # --- plans ---------------------------------------------------------------------------------
    def _plan(self, step: _Step, instance: Instance | None, states, controls, mode: ConstraintMode,
              result: SolverResult, slacks=None, defect=None) -> Plan:
        """A :class:`Plan` of ``states`` and ``controls`` solved (or chosen) in ``instance``
        (None: an internal error before the problem existed); ``slacks``: the solver's
        decision vector, whose slacks enter the cost breakdown (a fallback plan is costed
        with zero slack)."""
        if instance is None:
            cost = LazyCost.evaluated(dict.fromkeys(COST_GROUPS, 0.0))
            defect = 0.0
        else:
            problem, p = instance.problem, instance.p
            z = problem.assemble(states, controls, instance.applied)
            if slacks is not None:
                z[problem.ix_slack_collision] = slacks[problem.ix_slack_collision]
                z[problem.ix_slack_road] = slacks[problem.ix_slack_road]
            cost = LazyCost(lambda: dict(zip(COST_GROUPS, problem.cost_terms(z, p))))
            if defect is None:
                defect = problem.dynamics_defect(states, controls)
        states, controls = np.array(states, float), np.array(controls, float)
        states.flags.writeable = controls.flags.writeable = False
        max_slack = 0.0 if (slacks is None or instance is None) else float(
            np.max(slacks[instance.problem.ix_slack_collision], initial=0.0))
        safe = instance is not None and verified(instance, states, controls, self.vehicle, self.parameters.verification)
        return Plan(states=states, controls=controls, dt=self.parameters.dt, level=step.decision.warning,
                    mode=mode.name, status=result.status, detail=result.detail, backend=self.backend,
                    iterations=result.iterations, solve_time=result.solve_time,
                    step_time=time.perf_counter() - step.start, cost=cost, defect=defect, limits=mode,
                    assessment=step.assessment, max_collision_slack=max_slack, ignored=step.ignored, safe=safe)

    def _options(self, step: _Step, mode: ConstraintMode) -> list:
        """The fallback candidates of this step (:func:`fallback.candidates`)."""
        previous = self._previous
        scene = step.scene
        shifted = None if previous is None or previous.fallback else previous.controls
        return list(fallback.candidates(self.model, scene.x0, shifted, scene.road, mode.lane, scene.heading_ref,
                                        scene.applied, self.horizon))

    def _mitigated(self, step: _Step, attempt: _Attempt) -> Plan:
        """The optimiser's plan failed verification: a verified fallback replaces it
        (status "constraint_violation"). If none verifies, a collision is predicted
        whatever the ego does, and the plan returned (status "unsafe") is the one that
        mitigates it (:func:`fallback.mitigation`)."""
        plan, instance, mode = attempt.plan, attempt.instance, attempt.plan.limits
        failed = SolverResult(np.zeros(0), "constraint_violation",
                              f"plan violates its constraints (collision slack {plan.max_collision_slack:.2f})",
                              plan.iterations, plan.solve_time)
        states, controls, what, ok, speed = fallback.mitigation(instance, plan.states, plan.controls,
                                                                self._options(step, mode), self.model,
                                                                self.parameters.verification)
        if ok:
            return self._plan(step, instance, states, controls, mode, _with(failed, f"{what} ({failed.detail})"))
        detail = f"no collision-free plan found: {plan.detail}; contact at {speed:.1f} m/s"
        if what is None:
            return dataclasses.replace(plan, status="unsafe", detail=detail)
        mitigated = SolverResult(np.zeros(0), "unsafe", f"mitigation: {what} ({detail})", plan.iterations,
                                 plan.solve_time)
        return self._plan(step, instance, states, controls, mode, mitigated)

    def _fallback(self, step: _Step, result: SolverResult, instance: Instance | None,
                  mode: ConstraintMode) -> _Attempt:
        """A safe plan in place of a failed solve (:func:`fallback.fallback_choice`)."""
        states, controls, what = fallback.fallback_choice(instance, self._options(step, mode), self.vehicle)
        return _Attempt(self._plan(step, instance, states, controls, mode, _with(result, f"{what} ({result.detail})")),
                        instance)


def _with(result: SolverResult, detail: str) -> SolverResult:
    return dataclasses.replace(result, detail=detail)
