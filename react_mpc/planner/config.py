"""Typed controller parameter sets (``models/controller.toml``).

:class:`ControllerParameters` keeps at its top level what embedders and adapters read
(``dt``, ``prediction``, ``horizon``, …) and the three constraint modes; everything else
sits in small frozen, validated groups by who uses them — the problem's size, the cost
weights (:class:`react_mpc.ocp.instance.CostWeights`), the solver, the plan's
verification (:class:`react_mpc.ocp.verification.Tolerances`), and the supervisor's
level filter, car following, standstill, pass and curve rules.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass
from functools import cache
from typing import Any

from .. import _validate as check
from ..ocp.instance import CostWeights
from ..ocp.verification import Tolerances
from ..params import ParameterGroup, from_table, replace_grouped
from ..resources import load_toml

MODES = ("nominal", "decelerate", "emergency")  # selected by warning level 0, 1, 2
BACKENDS = ("rti", "ipopt")
RISK_MODELS = ("react", "drf")  # what the soft cost and the warning levels come from
QP_SOLVERS = ("hpipm", "osqp")
CODEGEN_MODES = ("off", "load", "build")  # react_mpc.ocp.codegen.MODES
PREDICTIONS = ("constant_velocity", "constant_acceleration", "constant_turn_rate", "lane_following")


@dataclass(frozen=True)
class ModeParameters:
    """Bounds and weight factors of one constraint mode (``[<set>.nominal]``, ``[<set>.decelerate]``,
    ``[<set>.emergency]``)."""

    name: str  # the mode: "nominal", "decelerate" or "emergency" [-]
    target: str  # v_ref: "desired" (the desired speed) or "slower" (speed_factor × min(desired, speed)) [-]
    speed_factor: float  # of the "slower" target [-]
    max_accel: float  # capped by the vehicle's max_accel [m/s^2]
    max_brake: float  # positive deceleration, capped by the vehicle's max_brake [m/s^2]
    max_lateral_accel: float  # on the bicycle's v² sin β / l_r, capped by the vehicle's [m/s^2]
    rear_accel: float  # acceleration allowed when d* points behind (levels 1–2 only) [m/s^2]
    rear_speed_gain: float  # v_ref raised by this when d* points behind (levels 1–2 only) [m/s]
    open_lanes: bool  # lateral room beyond the current lane [true/false]
    lateral_factor: float  # multiplies the weights' lateral (lane-centre tracking) [-]
    risk_factor: float  # multiplies the weights' risk [-]

    def __post_init__(self) -> None:
        where = f"controller mode {self.name}"
        check.one_of(f"{where}.target", self.target, ("desired", "slower"))
        for name in ("speed_factor", "max_accel", "rear_accel", "rear_speed_gain", "lateral_factor", "risk_factor"):
            check.non_negative(f"{where}.{name}", getattr(self, name))
        check.positive(f"{where}.max_brake", self.max_brake)
        check.positive(f"{where}.max_lateral_accel", self.max_lateral_accel)
        check.boolean(f"{where}.open_lanes", self.open_lanes)


@dataclass(frozen=True)
class SizeParameters(ParameterGroup):
    """The compiled problems' size (``[<set>.size]``): what :class:`react_mpc.ocp.problem.ProblemSize` is built from."""

    ego_discs: int  # discs covering the ego body for the collision and road-edge rows [-]
    max_participants: int  # the nearest ones (over the horizon) enter the problem, the rest are left out [-]
    max_lanes: int  # the widest road the compiled problems take (max_lanes + 1 boundaries) [lanes]

    def __post_init__(self) -> None:
        for field in ("ego_discs", "max_participants", "max_lanes"):
            check.positive_int(f"SizeParameters.{field}", getattr(self, field))


@dataclass(frozen=True)
class SolverParameters(ParameterGroup):
    """The OCP's solvers (``[<set>.solver]``, :mod:`react_mpc.ocp.solvers`): the real-time
    iteration's QP solver and iteration counts, IPOPT's for the reference backend, and the
    optional wall-clock deadline."""

    qp_solver: str  # rti: "hpipm" or "osqp" [-]
    max_iterations: int  # rti: SQP iterations per step from the shifted solution [iterations]
    cold_iterations: int  # rti: SQP iterations on a cold start [iterations]
    extra_iterations: int  # rti: SQP iterations of a step after its first solve, every further solve's [iterations]
    manoeuvre_iterations: int  # SQP iterations a failed plan's manoeuvre classes may add; 0: none, on either backend [iterations]
    tolerance: float  # rti: stop iterating when max |Δz| falls below this [units of z: m, rad, m/s, m/s^2]
    qp_max_iterations: int  # rti + hpipm: interior-point iterations per QP [iterations]
    deadline: float  # wall-clock deadline per step, 0 = none [s]
    osqp_eps: float  # OSQP's absolute and relative tolerances [units of the QP's rows]
    osqp_max_iter: int  # OSQP's ADMM iterations per QP [iterations]
    ipopt_max_iterations: int  # ipopt: iterations per step [iterations]
    ipopt_tolerance: float  # ipopt: its convergence tolerance [-]
    codegen: str = "off"  # the problems' evaluation: "off" (CasADi's VM), "load" or "build" generated code (react_mpc.ocp.codegen) [-]

    def __post_init__(self) -> None:
        name = "SolverParameters"
        check.one_of(f"{name}.qp_solver", self.qp_solver, QP_SOLVERS)
        check.one_of(f"{name}.codegen", self.codegen, CODEGEN_MODES)
        for field in ("max_iterations", "cold_iterations", "extra_iterations", "qp_max_iterations", "osqp_max_iter",
                      "ipopt_max_iterations"):
            check.positive_int(f"{name}.{field}", getattr(self, field))
        check.non_negative_int(f"{name}.manoeuvre_iterations", self.manoeuvre_iterations)  # 0: no classes
        for field in ("tolerance", "osqp_eps", "ipopt_tolerance"):
            check.positive(f"{name}.{field}", getattr(self, field))
        check.non_negative(f"{name}.deadline", self.deadline)


@dataclass(frozen=True)
class LevelParameters(ParameterGroup):
    """The supervisor's level filter (``[<set>.levels]``, :class:`react_mpc.planner.supervisor.LevelFilter`):
    hysteresis, receding threats, the backstop's cut-in leads, and how near a warning
    nominal stops closing on a lead."""

    level_hold: float  # a warning level is held this long after it was last raised [s]
    receding_speed: float  # a threat whose range opens faster than this is resolved at once [m/s]
    cut_in_time: float  # a participant entering the ego's lane within this is a lead for the backstop [s]
    warning_margin: float  # nominal stops closing on a lead while R_t is within this fraction of T1' [-]

    def __post_init__(self) -> None:
        name = "LevelParameters"
        for field in ("level_hold", "receding_speed", "cut_in_time"):
            check.non_negative(f"{name}.{field}", getattr(self, field))
        check.in_range(f"{name}.warning_margin", self.warning_margin, 0.0, 0.99)


@dataclass(frozen=True)
class FollowingParameters(ParameterGroup):
    """Car following and the warning states' targets (``[<set>.following]``,
    :mod:`react_mpc.planner.following` and the supervisor's target rules): Gipps' safe
    speed behind a lead, the gap restored after a state change, passing slower traffic on
    the side one does not overtake on, the emergency's braking and swerving, the watched
    threat and the follower after a rear escape."""

    follow_decel: float  # nominal: no faster than a lead can be followed braking at this [m/s^2]
    follow_time: float  # ... after reacting this late (Gipps' τ; the steady time gap) [s]
    standstill_gap: float  # following ends this far behind the lead [m]
    gap_ramp: float  # after a state change, a time gap too short is restored braking about this [m/s^2]
    target_ramp: float  # the nominal target comes down to the desired speed at this rate [m/s^2]
    undertake_speed: float  # passing slower traffic on the non-overtaking side at most this much faster (inf: no limit) [m/s]
    traffic_side: str  # "right" (overtaking on the left) or "left" [-]
    emergency_decel: float  # emergency, threat ahead in the lane: the target of braking in good time [m/s^2]
    evade_decel: float  # emergency: the adjacent lanes open only when the lead needs more braking than this [m/s^2]
    watch_time: float  # after a warning, no acceleration until its threat is passed, or for at most this long [s]
    follower_time: float  # after a rear escape, at least the follower's speed while it is within this time gap [s]

    def __post_init__(self) -> None:
        name = "FollowingParameters"
        check.one_of(f"{name}.traffic_side", self.traffic_side, ("right", "left"))
        check.positive(f"{name}.gap_ramp", self.gap_ramp)
        if self.undertake_speed != math.inf:  # inf: passing slower traffic on either side is not limited
            check.non_negative(f"{name}.undertake_speed", self.undertake_speed)
        for field in ("follow_decel", "follow_time", "standstill_gap", "target_ramp", "emergency_decel", "evade_decel",
                      "watch_time", "follower_time"):
            check.non_negative(f"{name}.{field}", getattr(self, field))


@dataclass(frozen=True)
class StandstillParameters(ParameterGroup):
    """Stopped behind a stopped participant (``[<set>.standstill]``, the supervisor's HOLD)."""

    standstill_speed: float  # below this the ego is stopped, and so is a participant [m/s]
    hold_distance: float  # stopped behind a stopped participant in the lane within this, the ego holds [m]
    move_off_time: float  # ... and while a participant within it is predicted to enter the lane this soon [s]

    def __post_init__(self) -> None:
        for field in ("standstill_speed", "hold_distance", "move_off_time"):
            check.non_negative(f"StandstillParameters.{field}", getattr(self, field))


@dataclass(frozen=True)
class PassingParameters(ParameterGroup):
    """Pulling out round a stopped vehicle (``[<set>.passing]``, :mod:`react_mpc.planner.passing`)."""

    pass_wait: float  # held this long behind a lone stopped participant, the ego pulls out round it (inf: never) [s]
    pass_speed: float  # ... at up to this [m/s]
    pass_gap_time: float  # ... when nobody in the lane beside reaches the ego or the pass within this [s]
    pass_clearance: float  # ... and nobody is in it up to this far past the stopped participant; back in after it [m]
    pass_lateral_accel: float  # ... moving over out and back with at most this lateral acceleration [m/s^2]

    def __post_init__(self) -> None:
        name = "PassingParameters"
        if self.pass_wait != math.inf:  # inf: never pull out round a stopped car
            check.non_negative(f"{name}.pass_wait", self.pass_wait)
        check.positive(f"{name}.pass_speed", self.pass_speed)
        check.positive(f"{name}.pass_lateral_accel", self.pass_lateral_accel)
        check.non_negative(f"{name}.pass_gap_time", self.pass_gap_time)
        check.non_negative(f"{name}.pass_clearance", self.pass_clearance)


@dataclass(frozen=True)
class CurveParameters(ParameterGroup):
    """The road's adjustment of every mode (``[<set>.curves]``, :func:`react_mpc.planner.modes.for_the_road`):
    the curve speed (:mod:`react_mpc.planner.curves`) and the lateral-acceleration recovery rule."""

    curve_lateral_accel: float  # the desired speed is capped so the lane's curvature needs at most this [m/s^2]
    curve_decel: float  # ... braking for a curve ahead at most this [m/s^2]
    recovery_margin: float  # a mode's lateral limit rises to this × what the ego's drift needs (0: never) [-]

    def __post_init__(self) -> None:
        check.positive("CurveParameters.curve_lateral_accel", self.curve_lateral_accel)
        check.positive("CurveParameters.curve_decel", self.curve_decel)
        check.non_negative("CurveParameters.recovery_margin", self.recovery_margin)


#: The groups of :class:`ControllerParameters`, by attribute name, in the order of ``models/controller.toml``.
CONTROLLER_GROUPS: dict[str, type] = {
    "size": SizeParameters, "weights": CostWeights, "solver": SolverParameters, "verification": Tolerances,
    "levels": LevelParameters, "following": FollowingParameters, "standstill": StandstillParameters,
    "passing": PassingParameters, "curves": CurveParameters,
}

#: Each grouped controller parameter's group, by the parameter's (flat) name.
_GROUP_OF = {f.name: group for group, cls in CONTROLLER_GROUPS.items() for f in dataclasses.fields(cls)}

#: The parameters kept at the top level (read by embedders and adapters), modes aside.
TOP_LEVEL = ("mode_selection", "risk_model", "backend", "horizon", "dt", "prediction")


@dataclass(frozen=True)
class ControllerParameters:
    """One MPC configuration (``models/controller.toml``): at the top level what embedders
    and adapters read and the three constraint modes, the rest in groups by who uses them.

    ``size`` (:class:`SizeParameters`), ``weights`` (:class:`~react_mpc.ocp.instance.CostWeights`),
    ``solver`` (:class:`SolverParameters`), ``verification``
    (:class:`~react_mpc.ocp.verification.Tolerances`), and the supervisor's ``levels``
    (:class:`LevelParameters`), ``following`` (:class:`FollowingParameters`),
    ``standstill`` (:class:`StandstillParameters`), ``passing`` (:class:`PassingParameters`)
    and ``curves`` (:class:`CurveParameters`). Every parameter has one name across the
    groups, so ``replace(follow_time=2.0)`` needs no group; read a value by its group
    (``params.following.follow_time``).
    """

    mode_selection: bool  # false: always the nominal mode (a plain tracking MPC) [true/false]
    risk_model: str  # "react" or "drf": the soft cost and the warning levels [-]
    backend: str  # "rti" or "ipopt" [-]
    horizon: int  # N [stages]
    dt: float  # stage length, the planner's step [s]
    prediction: str  # the participants' motion model over the horizon (PREDICTIONS) [-]
    size: SizeParameters
    weights: CostWeights
    solver: SolverParameters
    verification: Tolerances
    levels: LevelParameters
    following: FollowingParameters
    standstill: StandstillParameters
    passing: PassingParameters
    curves: CurveParameters
    nominal: ModeParameters
    decelerate: ModeParameters
    emergency: ModeParameters

    def __post_init__(self) -> None:
        name = "ControllerParameters"
        check.boolean(f"{name}.mode_selection", self.mode_selection)
        check.one_of(f"{name}.backend", self.backend, BACKENDS)
        check.one_of(f"{name}.risk_model", self.risk_model, RISK_MODELS)
        check.one_of(f"{name}.prediction", self.prediction, PREDICTIONS)
        check.positive_int(f"{name}.horizon", self.horizon)
        check.positive(f"{name}.dt", self.dt)
        for group, cls in CONTROLLER_GROUPS.items():
            if not isinstance(getattr(self, group), cls):
                raise ValueError(f"{name}.{group} must be {cls.__name__}, got {getattr(self, group)!r}")
        for mode in MODES:
            if not isinstance(getattr(self, mode), ModeParameters):
                raise ValueError(f"{name}.{mode} must be ModeParameters, got {getattr(self, mode)!r}")

    def mode(self, level: int) -> ModeParameters:
        """The constraint mode of warning level 0, 1 or 2."""
        return getattr(self, MODES[level])

    def replace(self, **changes: Any) -> "ControllerParameters":
        """A copy with some parameters changed (validated again), each by its own name
        (``replace(traffic_side="left", pass_wait=math.inf)``), a top-level one or mode
        (``replace(dt=0.05, nominal=...)``) or a whole group (``replace(following=...)``);
        an unknown name is a ``ValueError`` naming it."""
        return replace_grouped("ControllerParameters", self, changes, CONTROLLER_GROUPS, _GROUP_OF,
                               TOP_LEVEL + MODES + tuple(CONTROLLER_GROUPS),
                               f"its top-level parameters: {', '.join(TOP_LEVEL)}; its modes: {', '.join(MODES)}; "
                               f"its groups: {', '.join(CONTROLLER_GROUPS)}; their parameters: {', '.join(_GROUP_OF)}")

    def flat(self) -> dict[str, Any]:
        """Every grouped parameter by its own name (the names :meth:`replace` takes), group by group."""
        return {name: getattr(getattr(self, group), name) for name, group in _GROUP_OF.items()}


def _grouped(table: dict[str, Any], name: str, source: str) -> dict[str, Any]:
    """A set's own table (before ``extends`` is resolved) in the grouped layout: a flat one —
    every grouped parameter directly under ``[name]``, the layout before the groups — is
    nested into its group tables, with a ``DeprecationWarning``."""
    where = f"{source} [{name}]"
    plain = sorted(key for key in table if key in _GROUP_OF)
    if not plain:
        return table
    tables = [key for key in table if key in CONTROLLER_GROUPS]
    if tables:
        raise ValueError(f"{where}: key(s) {', '.join(plain)} outside their group tables "
                         f"({', '.join(f'[{name}.{_GROUP_OF[key]}]' for key in plain)})")
    nested: dict[str, Any] = {key: value for key, value in table.items() if key not in _GROUP_OF}
    for key in plain:
        nested.setdefault(_GROUP_OF[key], {})[key] = table[key]
    moves = "; ".join(f"[{name}.{group}]: {', '.join(nested[group])}" for group in CONTROLLER_GROUPS if group in nested)
    warnings.warn(f"{where} is a flat table of controller parameters, a deprecated layout read for one more "
                  f"release: move each parameter into its group's table — {moves} "
                  f"({', '.join(TOP_LEVEL)}, 'extends' and the mode tables stay where they are; "
                  f"react_mpc.planner.config.CONTROLLER_GROUPS names the groups, the shipped sets of "
                  f"models/controller.toml show the layout)", DeprecationWarning, stacklevel=4)
    return nested


def _merged(sets: dict[str, Any], name: str, seen: tuple[str, ...] = (),
            source: str = "models/controller.toml") -> dict[str, Any]:
    """Resolve ``extends`` chains: a set's own keys override its base's, group and mode tables key by key."""
    if name not in sets:
        raise ValueError(f"unknown parameter set {name!r} in {source}; known: {', '.join(sorted(sets))}")
    if name in seen:
        raise ValueError(f"{source}: 'extends' cycle through {' -> '.join(seen + (name,))}")
    table = _grouped(dict(sets[name]), name, source)
    base = table.pop("extends", None)
    if base is None:
        return table
    merged = _merged(sets, base, seen + (name,), source)
    for key, value in table.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = {**merged[key], **value}
        else:
            merged[key] = value
    return merged


def controller_from_table(sets: dict[str, Any], name: str, source: str = "models/controller.toml") -> ControllerParameters:
    """Build the set ``name`` of the parameter sets ``sets`` (a parsed ``models/controller.toml``):
    its ``extends`` chain resolved, the top-level parameters directly under ``[name]``, one
    sub-table per group (``[name.size]``, ``[name.weights]``, …, :data:`CONTROLLER_GROUPS`)
    and one per mode (``[name.nominal]``, …), naming an unknown or missing table or key.

    A flat set (every grouped parameter directly under ``[name]``, the layout before the
    groups) is still read, with a ``DeprecationWarning``; it will be refused after the next
    release."""
    table = _merged(sets, name, source=source)
    where = f"{source} [{name}]"
    sections = CONTROLLER_GROUPS | {mode: ModeParameters for mode in MODES}
    unknown = sorted(key for key in table if key not in TOP_LEVEL and key not in sections)
    if unknown:
        tables = [key for key in unknown if isinstance(table[key], dict)]
        if tables:
            raise ValueError(f"{where}: unknown table(s) {', '.join(f'[{name}.{key}]' for key in tables)}; "
                             f"the groups are {', '.join(CONTROLLER_GROUPS)}, the modes {', '.join(MODES)}")
        raise ValueError(f"{where}: unknown key(s) {', '.join(unknown)}")
    missing = [key for key in TOP_LEVEL if key not in table]
    if missing:
        raise ValueError(f"{where}: missing key(s) {', '.join(missing)}")
    missing = [key for key in sections if not isinstance(table.get(key), dict)]
    if missing:
        raise ValueError(f"{where}: missing table(s) {', '.join(f'[{name}.{key}]' for key in missing)}")
    values = {key: table[key] for key in TOP_LEVEL}
    for group, cls in CONTROLLER_GROUPS.items():
        values[group] = from_table(cls, table[group], f"{source} [{name}.{group}]")
    for mode in MODES:
        values[mode] = from_table(ModeParameters, {"name": mode, **table[mode]}, f"{source} [{name}.{mode}]")
    return ControllerParameters(**values)


@cache
def controller_parameters(name: str = "default") -> ControllerParameters:
    """Load the controller parameter set ``name`` from ``models/controller.toml``."""
    return controller_from_table(load_toml("models", "controller.toml"), name)
