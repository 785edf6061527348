"""Typed, validated parameter sets loaded by name from ``models/``.

Nothing in the package hard-codes a physical parameter: the risk model, the vehicle
model and the planner take one of these immutable objects, built from the TOML data
with :func:`risk_parameters`, :func:`vehicle_parameters` and :func:`participant_type`.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass
from functools import cache
from collections.abc import Mapping
from typing import Any

from . import _validate as check
from .resources import load_toml, parameter_set

PARTICIPANT_KINDS = ("car", "truck", "bus", "motorcycle", "cyclist", "pedestrian", "static_obstacle")


def from_table(cls, table: dict[str, Any], source: str):
    """Build the dataclass ``cls`` from a TOML table, naming unknown and missing keys."""
    fields = {f.name for f in dataclasses.fields(cls)}
    unknown = set(table) - fields
    if unknown:
        raise ValueError(f"{source}: unknown key(s) {', '.join(sorted(unknown))}")
    missing = fields - set(table)
    if missing:
        raise ValueError(f"{source}: missing key(s) {', '.join(sorted(missing))}")
    return cls(**table)


@dataclass(frozen=True)
class ParticipantType:
    """Defaults of one participant type (``models/participants.toml``)."""

    kind: str
    severity: float  # λ_j of eq. 4–5 [-]
    mass: float  # [kg]
    length: float  # [m]
    width: float  # [m]

    def __post_init__(self) -> None:
        check.positive(f"{self.kind}.lambda", self.severity)
        check.positive(f"{self.kind}.mass", self.mass)
        check.positive(f"{self.kind}.length", self.length)
        check.positive(f"{self.kind}.width", self.width)


@cache
def participant_type(kind: str) -> ParticipantType:
    """Return the defaults for ``kind`` (one of :data:`PARTICIPANT_KINDS`)."""
    check.one_of("Participant.kind", kind, PARTICIPANT_KINDS)
    table = load_toml("models", "participants.toml")
    if kind not in table:
        raise ValueError(f"models/participants.toml has no entry for kind {kind!r}")
    entry = dict(table[kind])
    try:
        return ParticipantType(kind=kind, severity=entry.pop("lambda"), **entry)
    except (KeyError, TypeError) as error:
        raise ValueError(f"models/participants.toml [{kind}]: {error}") from None


@dataclass(frozen=True)
class VehicleParameters:
    """Ego geometry and physical actuator limits (``models/vehicles.toml``), SI units."""

    mass: float  # [kg]
    length: float  # [m]
    width: float  # [m]
    wheelbase: float  # [m]
    lr: float  # centre of gravity to rear axle [m]
    max_steer: float  # [rad]
    max_steer_rate: float  # [rad/s]
    max_accel: float  # [m/s^2]
    max_brake: float  # positive deceleration [m/s^2]
    max_jerk: float  # [m/s^3]
    max_speed: float  # [m/s]
    max_lateral_accel: float  # tyre limit on the bicycle's v² sin β / l_r, β = atan(l_r/L · tan δ) [m/s^2]

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            check.positive(f"VehicleParameters.{field.name}", getattr(self, field.name))
        if self.lr >= self.wheelbase:
            raise ValueError(f"VehicleParameters.lr must be < wheelbase, got {self.lr!r}")


@cache
def vehicle_parameters(name: str = "sedan") -> VehicleParameters:
    """Load the vehicle parameter set ``name`` ("sedan", ...) from ``models/vehicles.toml``."""
    return from_table(VehicleParameters, parameter_set("vehicles.toml", name), f"models/vehicles.toml [{name}]")


def _replace(parameters, changes: dict[str, Any]):
    """``dataclasses.replace`` that names an unknown field in a ``ValueError`` (not a TypeError)."""
    cls = type(parameters)
    known = [f.name for f in dataclasses.fields(cls)]
    unknown = [name for name in changes if name not in known]
    if unknown:
        raise ValueError(f"{cls.__name__} has no field {', '.join(map(repr, unknown))}; its fields: {', '.join(known)}")
    return dataclasses.replace(parameters, **changes)


class ParameterGroup:
    """A frozen dataclass of parameters used together (a risk or controller group, the
    OCP's weights and tolerances): :meth:`replace` is the copy with some fields changed."""

    def replace(self, **changes: Any):
        """A copy with some fields changed (validated again); an unknown name is a ``ValueError``."""
        return _replace(self, changes)


def replace_grouped(owner: str, parameters, changes: dict[str, Any], groups: Mapping[str, type],
                    group_of: Mapping[str, str], whole: tuple[str, ...], described: str):
    """``parameters`` (a dataclass of :class:`ParameterGroup` s) with ``changes`` applied, each
    by its own name — one of ``whole`` (a whole group or a field of ``parameters`` itself,
    replaced as given) or a grouped parameter (``group_of`` names its group; a group's
    changes are applied together, so values valid only together, such as T1 and T2, may
    change at once). An unknown name (``described`` lists the known ones), or one given
    both alone and in its whole group, is a ``ValueError`` naming ``owner``."""
    unknown = [name for name in changes if name not in group_of and name not in whole]
    if unknown:
        raise ValueError(f"{owner} has no parameter {', '.join(map(repr, unknown))}; {described}")
    direct = {name: value for name, value in changes.items() if name in whole}
    both = sorted(name for name in changes if group_of.get(name) in direct)
    if both:
        raise ValueError(f"{owner}.replace: {', '.join(both)} given both alone and in a whole group")
    for group in groups:
        own = {name: value for name, value in changes.items() if group_of.get(name) == group}
        if own:
            direct[group] = _replace(getattr(parameters, group), own)
    return dataclasses.replace(parameters, **direct)


@dataclass(frozen=True)
class FieldParameters(ParameterGroup):
    """The REACT field U_a of eq. 1–8 (:mod:`react_mpc.risk.field`), ``[<set>.field]`` of ``models/risk.toml``.

    Everything the field's formula reads, and so everything compiled into the planner's
    CasADi risk cost: the compiled problems are keyed on this group alone
    (:func:`react_mpc.ocp.problem.cached_problem`). The λ_lane weights enter the compiled
    problem as run-time parameters, but they are eq. 6's and belong with the field (a set
    that differs only in them builds a problem of its own: one too many, never a wrong one).

    ``axis_speed`` and ``energy`` choose the speed in eq. 3's ellipse axis and in eq. 4's
    kinetic energy (the paper: the participant's own; "relative": relative to the ego,
    see :mod:`react_mpc.risk.field`).
    """

    beta: float  # direction gain β of eq. 5 [-]
    epsilon: float  # ε of eq. 5, also under the √ of |v_ij| in cos θ [m^2/s^2]
    k_long: float  # k of the ellipse axis a = k·|v_j| (eq. 3) [s]
    lateral_scale: float  # the ellipse axis b of eq. 3 [m]
    stationary_fix: bool  # axes floored at half the summed footprints, eq. 5 expanded [true/false]
    cos_convention: str  # sign of cos θ (eq. 3): "closing" or "paper" [-]
    axis_speed: str  # speed in eq. 3's axis: "participant" or "relative" [-]
    energy: str  # speed in eq. 4's energy: "absolute" or "relative" [-]
    road_field: str  # form of eq. 6–7: "band" or "paper" [-]
    k_lane: float  # k_lane of eq. 6–7 [-]
    lambda_dashed: float  # λ_lane of a dashed marking (eq. 6) [-]
    lambda_solid: float  # λ_lane of a solid marking (eq. 6) [-]
    lambda_edge: float  # λ_lane of the road edge (not in the paper) [-]
    y_max: float  # y_max of eq. 6–7, the lane half-width of the normalisation [m]
    distance_eps: float  # regularisation of |r| in cos θ [m^2]
    energy_smoothing: float  # half-width of the band over which eq. 4's clamp of the energy at 0 is rounded [m^2/s^2]

    def __post_init__(self) -> None:
        name = "FieldParameters"
        check.non_negative(f"{name}.beta", self.beta)
        for field in ("epsilon", "k_long", "lateral_scale", "y_max", "distance_eps", "energy_smoothing"):
            check.positive(f"{name}.{field}", getattr(self, field))
        for field in ("k_lane", "lambda_dashed", "lambda_solid", "lambda_edge"):
            check.non_negative(f"{name}.{field}", getattr(self, field))
        check.boolean(f"{name}.stationary_fix", self.stationary_fix)
        check.one_of(f"{name}.cos_convention", self.cos_convention, ("closing", "paper"))
        check.one_of(f"{name}.axis_speed", self.axis_speed, ("participant", "relative"))
        check.one_of(f"{name}.energy", self.energy, ("absolute", "relative"))
        check.one_of(f"{name}.road_field", self.road_field, ("band", "paper"))


@dataclass(frozen=True)
class GridParameters(ParameterGroup):
    """Where and when the field is sampled (:mod:`react_mpc.risk.riskmap`), ``[<set>.grid]``.

    Ω — the box around the ego, ``max(min, v·time)`` ahead and behind and ``half_width``
    to each side — its ``n_long × n_lat`` cells, and the preview: the scenes predicted
    τ = Δτ, 2Δτ, … ≤ ``preview_time`` ahead that are assessed on the same cells. The
    preview is here, not with the warning: it decides which scenes' risks are computed
    (Ω's reach in time, as ``ahead_time`` is its reach with speed; the default set's Ω has
    a fixed length and the preview in its place, ``docs/design-choices.md``, choice 5),
    whereas the warning's parameters only grade a risk once it is computed.
    """

    ahead_time: float  # Ω reaches v·ahead_time ahead of the ego [s]
    ahead_min: float  # ... but at least this far [m]
    behind_time: float  # Ω reaches v·behind_time behind the ego [s]
    behind_min: float  # ... but at least this far [m]
    half_width: float  # Ω's half-width [m]
    n_long: int  # cells along the ego's road (m of §3.1.2) [-]
    n_lat: int  # cells across (n of §3.1.2) [-]
    preview_time: float  # the scene is also assessed as predicted up to this far ahead [s]
    preview_step: float  # ... every this often [s]

    def __post_init__(self) -> None:
        name = "GridParameters"
        for field in ("ahead_min", "behind_min", "half_width", "preview_step"):
            check.positive(f"{name}.{field}", getattr(self, field))
        for field in ("ahead_time", "behind_time", "preview_time"):
            check.non_negative(f"{name}.{field}", getattr(self, field))
        check.positive_int(f"{name}.n_long", self.n_long)
        check.positive_int(f"{name}.n_lat", self.n_lat)


@dataclass(frozen=True)
class NormalisationParameters(ParameterGroup):
    """The runtime risk R_t = 1 − exp(−Ū / (κ·½·m_ego·max(v, v_floor)²)) (:func:`react_mpc.risk.normalise`),
    ``[<set>.normalisation]``; the planner divides its REACT cost by the same reference energy."""

    speed_floor: float  # v_floor, the ego speed floor of the reference energy [m/s]
    reference_fraction: float  # κ, the share of ½·m·v² that R_t maps to 1 − 1/e [-]

    def __post_init__(self) -> None:
        check.positive("NormalisationParameters.speed_floor", self.speed_floor)
        check.positive("NormalisationParameters.reference_fraction", self.reference_fraction)


@dataclass(frozen=True)
class WarningParameters(ParameterGroup):
    """The graded warning of eq. 11 and Table 2 (:mod:`react_mpc.risk.warning`), ``[<set>.warning]``."""

    T1: float  # Table 2's lower threshold on R_t [-]
    T2: float  # Table 2's upper threshold on R_t [-]
    dv_scale: float  # eq. 11's divisor of Δv [km/h]

    def __post_init__(self) -> None:
        name = "WarningParameters"
        check.positive(f"{name}.dv_scale", self.dv_scale)
        check.in_range(f"{name}.T1", self.T1, 0.0, 1.0)
        check.in_range(f"{name}.T2", self.T2, 0.0, 1.0)
        if self.T1 >= self.T2:
            raise ValueError(f"{name}.T1 must be < T2, got T1={self.T1!r}, T2={self.T2!r}")


#: The groups of :class:`RiskParameters`, by attribute name, in the order of ``models/risk.toml``.
RISK_GROUPS: dict[str, type] = {"field": FieldParameters, "grid": GridParameters,
                                "normalisation": NormalisationParameters, "warning": WarningParameters}

#: Each risk parameter's group, by the parameter's (flat) name.
_GROUP_OF = {f.name: group for group, cls in RISK_GROUPS.items() for f in dataclasses.fields(cls)}


@dataclass(frozen=True)
class RiskParameters:
    """REACT's parameters (``models/risk.toml``), in four groups by who uses them.

    ``field`` (:class:`FieldParameters`): the field of eq. 1–8, compiled into the planner;
    ``grid`` (:class:`GridParameters`): Ω, its cells and the preview; ``normalisation``
    (:class:`NormalisationParameters`): R_t; ``warning`` (:class:`WarningParameters`): the
    thresholds of eq. 11 and Table 2. Every parameter has one name across the groups, so
    ``replace(T1=0.2)`` needs no group; read a value by its group (``params.warning.T1``).
    """

    field: FieldParameters
    grid: GridParameters
    normalisation: NormalisationParameters
    warning: WarningParameters

    def __post_init__(self) -> None:
        for group, cls in RISK_GROUPS.items():
            if not isinstance(getattr(self, group), cls):
                raise ValueError(f"RiskParameters.{group} must be {cls.__name__}, got {getattr(self, group)!r}")

    def replace(self, **changes: Any) -> "RiskParameters":
        """A copy with some parameters changed (validated again), each by its own name
        (``replace(T1=0.2, beta=64.0)``) or a whole group (``replace(warning=...)``); an
        unknown name is a ``ValueError`` naming it."""
        return replace_grouped("RiskParameters", self, changes, RISK_GROUPS, _GROUP_OF, tuple(RISK_GROUPS),
                               f"its groups: {', '.join(RISK_GROUPS)}; its parameters: {', '.join(_GROUP_OF)}")

    def flat(self) -> dict[str, Any]:
        """Every parameter by its own name (the names :meth:`replace` takes), group by group."""
        return {name: getattr(getattr(self, group), name) for name, group in _GROUP_OF.items()}


def risk_from_table(table: dict[str, Any], name: str, source: str = "models/risk.toml") -> RiskParameters:
    """Build the set ``name`` from its TOML table: one sub-table per group (``[name.field]``,
    ``[name.grid]``, ``[name.normalisation]``, ``[name.warning]``), naming an unknown or
    missing table or key.

    A flat table (every parameter directly under ``[name]``, the layout before the groups)
    is still read, with a ``DeprecationWarning``; it will be refused after the next release.
    """
    where = f"{source} [{name}]"
    nested = [key for key, value in table.items() if isinstance(value, dict)]
    plain = sorted(key for key, value in table.items() if not isinstance(value, dict))
    if nested and plain:
        raise ValueError(f"{where}: key(s) {', '.join(plain)} outside the group tables "
                         f"({', '.join(f'[{name}.{g}]' for g in RISK_GROUPS)})")
    if nested:
        unknown = sorted(set(table) - set(RISK_GROUPS))
        if unknown:
            raise ValueError(f"{where}: unknown table(s) {', '.join(f'[{name}.{g}]' for g in unknown)}; "
                             f"the groups are {', '.join(RISK_GROUPS)}")
        missing = [g for g in RISK_GROUPS if g not in table]
        if missing:
            raise ValueError(f"{where}: missing table(s) {', '.join(f'[{name}.{g}]' for g in missing)}")
        return RiskParameters(**{group: from_table(cls, table[group], f"{source} [{name}.{group}]")
                                 for group, cls in RISK_GROUPS.items()})
    warnings.warn(f"{where} is a flat table of risk parameters, a deprecated layout read for one more release: "
                  f"split it into the tables {', '.join(f'[{name}.{g}]' for g in RISK_GROUPS)}, each parameter "
                  f"under its group (react_mpc.params.RISK_GROUPS; the shipped sets of models/risk.toml show "
                  f"the layout)", DeprecationWarning, stacklevel=3)
    unknown = sorted(set(table) - set(_GROUP_OF))
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {', '.join(unknown)}")
    missing = sorted(set(_GROUP_OF) - set(table))
    if missing:
        raise ValueError(f"{where}: missing key(s) {', '.join(missing)}")
    return RiskParameters(**{group: cls(**{key: table[key] for key in table if _GROUP_OF[key] == group})
                             for group, cls in RISK_GROUPS.items()})


@cache
def risk_parameters(name: str = "default") -> RiskParameters:
    """Load the risk parameter set ``name`` ("default", "paper" or "relative") from ``models/risk.toml``."""
    return risk_from_table(parameter_set("risk.toml", name), name)
