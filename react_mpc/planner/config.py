"""Typed controller parameter sets (``models/controller.toml``)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import cache
from typing import Any

from .. import _validate as check
from ..params import from_table
from ..resources import load_toml

MODES = ("nominal", "decelerate", "emergency")  # selected by warning level 0, 1, 2
BACKENDS = ("rti", "ipopt")
RISK_MODELS = ("react", "drf")  # what the soft cost and the warning levels come from
QP_SOLVERS = ("hpipm", "osqp")
PREDICTIONS = ("constant_velocity", "constant_acceleration", "constant_turn_rate", "lane_following")


@dataclass(frozen=True)
class ModeParameters:
    """Bounds and weight factors of one constraint mode (units as in the TOML file)."""

    name: str
    target: str  # "desired" or "slower"
    speed_factor: float
    max_accel: float
    max_brake: float
    max_lateral_accel: float
    rear_accel: float
    rear_speed_gain: float
    open_lanes: bool
    lateral_factor: float
    risk_factor: float

    def __post_init__(self) -> None:
        where = f"controller mode {self.name}"
        check.one_of(f"{where}.target", self.target, ("desired", "slower"))
        for name in ("speed_factor", "max_accel", "rear_accel", "rear_speed_gain", "lateral_factor", "risk_factor"):
            check.non_negative(f"{where}.{name}", getattr(self, name))
        check.positive(f"{where}.max_brake", self.max_brake)
        check.positive(f"{where}.max_lateral_accel", self.max_lateral_accel)
        check.boolean(f"{where}.open_lanes", self.open_lanes)


@dataclass(frozen=True)
class ControllerParameters:
    """One MPC configuration: horizon, weights, solver settings and the three modes."""

    mode_selection: bool
    risk_model: str
    backend: str
    horizon: int
    dt: float
    prediction: str
    ego_discs: int
    max_participants: int
    max_lanes: int
    lateral: float
    heading: float
    speed: float
    accel: float
    steer: float
    accel_rate: float
    steer_rate: float
    terminal: float
    risk: float
    slack_linear: float
    slack_quadratic: float
    qp_solver: str
    max_iterations: int
    cold_iterations: int
    tolerance: float
    qp_max_iterations: int
    deadline: float
    osqp_eps: float
    osqp_max_iter: int
    ipopt_max_iterations: int
    ipopt_tolerance: float
    defect_tolerance: float
    escalation_slack: float
    road_tolerance: float
    level_hold: float
    receding_speed: float
    standstill_speed: float
    hold_distance: float
    target_ramp: float
    follow_decel: float
    follow_time: float
    undertake_speed: float
    traffic_side: str
    gap_ramp: float
    watch_time: float
    warning_margin: float
    emergency_decel: float
    evade_decel: float
    standstill_gap: float
    cut_in_time: float
    follower_time: float
    move_off_time: float
    curve_lateral_accel: float
    curve_decel: float
    recovery_margin: float
    pass_wait: float
    pass_speed: float
    pass_gap_time: float
    pass_clearance: float
    pass_lateral_accel: float
    nominal: ModeParameters
    decelerate: ModeParameters
    emergency: ModeParameters

    def __post_init__(self) -> None:
        name = "ControllerParameters"
        check.boolean(f"{name}.mode_selection", self.mode_selection)
        check.one_of(f"{name}.backend", self.backend, BACKENDS)
        check.one_of(f"{name}.risk_model", self.risk_model, RISK_MODELS)
        check.one_of(f"{name}.prediction", self.prediction, PREDICTIONS)
        check.one_of(f"{name}.qp_solver", self.qp_solver, QP_SOLVERS)
        check.one_of(f"{name}.traffic_side", self.traffic_side, ("right", "left"))
        check.positive(f"{name}.gap_ramp", self.gap_ramp)
        check.in_range(f"{name}.warning_margin", self.warning_margin, 0.0, 0.99)
        if self.undertake_speed != math.inf:  # inf: passing slower traffic on either side is not limited
            check.non_negative(f"{name}.undertake_speed", self.undertake_speed)
        if self.pass_wait != math.inf:  # inf: never pull out round a stopped car
            check.non_negative(f"{name}.pass_wait", self.pass_wait)
        for field in ("horizon", "ego_discs", "max_participants", "max_lanes", "max_iterations", "cold_iterations",
                      "qp_max_iterations", "osqp_max_iter", "ipopt_max_iterations"):
            check.positive_int(f"{name}.{field}", getattr(self, field))
        for field in ("dt", "pass_speed", "tolerance", "osqp_eps", "ipopt_tolerance", "defect_tolerance", "terminal",
                      "escalation_slack", "road_tolerance", "curve_lateral_accel", "curve_decel",
                      "pass_lateral_accel"):
            check.positive(f"{name}.{field}", getattr(self, field))
        for field in ("lateral", "heading", "speed", "accel", "steer", "accel_rate", "steer_rate", "risk",
                      "slack_linear", "slack_quadratic", "level_hold", "deadline", "receding_speed",
                      "standstill_speed", "hold_distance", "target_ramp", "follow_decel", "follow_time", "watch_time",
                      "emergency_decel", "evade_decel",
                      "standstill_gap", "cut_in_time", "follower_time", "move_off_time", "recovery_margin",
                      "pass_gap_time", "pass_clearance"):
            check.non_negative(f"{name}.{field}", getattr(self, field))
        for mode in MODES:
            if not isinstance(getattr(self, mode), ModeParameters):
                raise ValueError(f"{name}.{mode} must be ModeParameters, got {getattr(self, mode)!r}")

    def mode(self, level: int) -> ModeParameters:
        """The constraint mode of warning level 0, 1 or 2."""
        return getattr(self, MODES[level])

    def replace(self, **changes: Any) -> "ControllerParameters":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


def _merged(sets: dict[str, Any], name: str, seen: tuple[str, ...] = ()) -> dict[str, Any]:
    """Resolve ``extends`` chains: a set's own keys override its base's, mode tables key by key."""
    if name not in sets:
        raise ValueError(f"unknown parameter set {name!r} in models/controller.toml; known: {', '.join(sorted(sets))}")
    if name in seen:
        raise ValueError(f"models/controller.toml: 'extends' cycle through {' -> '.join(seen + (name,))}")
    table = dict(sets[name])
    base = table.pop("extends", None)
    if base is None:
        return table
    merged = _merged(sets, base, seen + (name,))
    for key, value in table.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = {**merged[key], **value}
        else:
            merged[key] = value
    return merged


@cache
def controller_parameters(name: str = "default") -> ControllerParameters:
    """Load the controller parameter set ``name`` from ``models/controller.toml``."""
    table = _merged(load_toml("models", "controller.toml"), name)
    source = f"models/controller.toml [{name}]"
    for mode in MODES:
        if not isinstance(table.get(mode), dict):
            raise ValueError(f"{source}: missing table [{name}.{mode}]")
        table[mode] = from_table(ModeParameters, {"name": mode, **table[mode]}, f"{source} [{mode}]")
    return from_table(ControllerParameters, table, source)
