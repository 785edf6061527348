"""Typed, validated parameter sets loaded by name from ``models/``.

Nothing in the package hard-codes a physical parameter: the risk model, the vehicle
model and the planner take one of these immutable objects, built from the TOML data
with :func:`risk_parameters`, :func:`vehicle_parameters` and :func:`participant_type`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import cache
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
    max_lateral_accel: float  # tyre limit on v² tan δ / L [m/s^2]

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            check.positive(f"VehicleParameters.{field.name}", getattr(self, field.name))
        if self.lr >= self.wheelbase:
            raise ValueError(f"VehicleParameters.lr must be < wheelbase, got {self.lr!r}")


@cache
def vehicle_parameters(name: str = "sedan") -> VehicleParameters:
    """Load the vehicle parameter set ``name`` ("sedan", ...) from ``models/vehicles.toml``."""
    return from_table(VehicleParameters, parameter_set("vehicles.toml", name), f"models/vehicles.toml [{name}]")


@dataclass(frozen=True)
class RiskParameters:
    """REACT field, risk-map and warning parameters (``models/risk.toml``).

    ``axis_speed`` and ``energy`` choose the speed in eq. 3's ellipse axis and in eq. 4's
    kinetic energy (the paper: the participant's own; "relative": relative to the ego,
    see :mod:`react_mpc.risk.field`).

    Units: ``k_long`` [s]; lengths [m]; ``epsilon`` [m^2/s^2]; ``distance_eps`` [m^2];
    ``speed_floor`` [m/s]; ``preview_time``, ``preview_step`` [s]; ``dv_scale`` [km/h];
    everything else dimensionless.
    """

    beta: float
    epsilon: float
    k_long: float
    lateral_scale: float
    stationary_fix: bool
    cos_convention: str
    axis_speed: str
    energy: str
    road_field: str
    k_lane: float
    lambda_dashed: float
    lambda_solid: float
    lambda_edge: float
    y_max: float
    distance_eps: float
    ahead_time: float
    ahead_min: float
    behind_time: float
    behind_min: float
    half_width: float
    n_long: int
    n_lat: int
    speed_floor: float
    reference_fraction: float
    preview_time: float
    preview_step: float
    T1: float
    T2: float
    dv_scale: float

    def __post_init__(self) -> None:
        name = "RiskParameters"
        check.non_negative(f"{name}.beta", self.beta)
        for field in ("epsilon", "k_long", "lateral_scale", "y_max", "distance_eps", "ahead_min",
                      "behind_min", "half_width", "speed_floor", "reference_fraction", "dv_scale",
                      "preview_step"):
            check.positive(f"{name}.{field}", getattr(self, field))
        for field in ("k_lane", "lambda_dashed", "lambda_solid", "lambda_edge", "ahead_time", "behind_time",
                      "preview_time"):
            check.non_negative(f"{name}.{field}", getattr(self, field))
        check.boolean(f"{name}.stationary_fix", self.stationary_fix)
        check.one_of(f"{name}.cos_convention", self.cos_convention, ("closing", "paper"))
        check.one_of(f"{name}.axis_speed", self.axis_speed, ("participant", "relative"))
        check.one_of(f"{name}.energy", self.energy, ("absolute", "relative"))
        check.one_of(f"{name}.road_field", self.road_field, ("band", "paper"))
        check.positive_int(f"{name}.n_long", self.n_long)
        check.positive_int(f"{name}.n_lat", self.n_lat)
        check.in_range(f"{name}.T1", self.T1, 0.0, 1.0)
        check.in_range(f"{name}.T2", self.T2, 0.0, 1.0)
        if self.T1 >= self.T2:
            raise ValueError(f"{name}.T1 must be < T2, got T1={self.T1!r}, T2={self.T2!r}")

    def replace(self, **changes: Any) -> "RiskParameters":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


@cache
def risk_parameters(name: str = "default") -> RiskParameters:
    """Load the risk parameter set ``name`` ("default", "paper" or "relative") from ``models/risk.toml``."""
    return from_table(RiskParameters, parameter_set("risk.toml", name), f"models/risk.toml [{name}]")
