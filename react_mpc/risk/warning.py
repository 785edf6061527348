"""Graded warnings (paper §3.2.1, eq. 11, Table 2, Algorithm 1 lines 16–20).

Choices where the paper is ambiguous:

* **Δv (eq. 11)** is the desired speed minus the current speed, in **km/h** (the
  divisor 30 and all the paper's speeds are in km/h). The text says a positive Δv
  needs *earlier* warnings yet the formula *raises* T1'; we keep the formula, whose
  effect is sensible in its own right: an ego below its desired speed is not nagged,
  an ego above it (Δv < 0) is warned earlier. T1' is kept within [T1/2, T2'].
* **S_brake = 1** gives level 0 (Table 2, first row: the driver is already braking
  fully). For 0 < S_brake < 1, T2' = T2(1 − S_brake) may fall below T1'; the level is
  then 2 as soon as R_t ≥ T2' (emergency detected earlier while braking, as the text
  says), and 0 only while R_t < min(T1', T2').
"""

from __future__ import annotations

import math

from ..params import WarningParameters
from ..scene import EgoState, Participant

#: Human-readable names of the sectors.
DIRECTION_NAMES = {
    "F": "front",
    "FL": "front-left",
    "L": "left",
    "RL": "rear-left",
    "B": "rear",
    "RR": "rear-right",
    "R": "right",
    "FR": "front-right",
}

_FULL_BRAKING = 1.0 - 1e-9


def thresholds(params: WarningParameters, braking: float, delta_v_kmh: float) -> tuple[float, float]:
    """Dynamic thresholds (T1', T2') of eq. 11."""
    t2 = params.T2 * (1.0 - braking)
    t1 = params.T1 * (1.0 + delta_v_kmh / params.dv_scale)
    t1 = min(max(t1, 0.5 * params.T1), max(t2, 0.5 * params.T1))
    return t1, t2


def level_of(risk: float, t1: float, t2: float, braking: float) -> int:
    """Warning level of Table 2. A risk that is not a number (it cannot be, for inputs
    within the documented limits) is the highest level, never 0: NaN compares false with
    every threshold, and the paper set reported level 0 for it."""
    if not math.isfinite(risk):
        return 2
    if braking >= _FULL_BRAKING:
        return 0
    if risk >= t2:
        return 2
    if risk >= t1:
        return 1
    return 0


def describe_motion(source: Participant, ego: EgoState) -> str:
    """How the dominant participant moves relative to the ego, in words."""
    c, s = math.cos(ego.heading), math.sin(ego.heading)
    dx, dy = source.x - ego.x, source.y - ego.y
    along, across = c * dx + s * dy, -s * dx + c * dy
    rel = source.velocity - ego.velocity
    rel_along, rel_across = c * rel[0] + s * rel[1], -s * rel[0] + c * rel[1]
    distance = math.hypot(along, across) or 1e-9
    closing_speed = -(along * rel_along + across * rel_across) / distance
    heading_gap = abs((source.heading - ego.heading + math.pi) % (2 * math.pi) - math.pi)
    if source.speed < 0.5:
        return "stopped"
    if math.pi / 4 < heading_gap < 3 * math.pi / 4:
        return "crossing"
    if abs(across) > 1.0 and across * rel_across < -0.3 and along > -source.length:
        return "cutting in"
    if closing_speed > 3.0:
        return "approaching fast"
    if closing_speed > 0.5:
        return "approaching"
    return "close"


def recommended_action(level: int, direction: str) -> str:
    """The recommended response; the emergency action points away from d* (Algorithm 1, line 20)."""
    if level == 0:
        return "proceed safely"
    if level == 1:
        return "keep lane, watch the gap" if direction in ("B", "RL", "RR") else "decelerate"
    return {
        "F": "emergency braking",
        "FL": "emergency braking, steer right if free",
        "L": "brake, steer right if free",
        "FR": "emergency braking, steer left if free",
        "R": "brake, steer left if free",
        "B": "keep lane, accelerate",
        "RL": "keep lane, accelerate",
        "RR": "keep lane, accelerate",
    }[direction]


def message(level: int, direction: str, source: Participant | None, ego: EgoState, lookahead: float = 0.0) -> str:
    """The human-readable warning of Table 2 / Algorithm 1; ``lookahead`` > 0 says the risk is predicted."""
    if level == 0:
        return "Normal driving"
    where = DIRECTION_NAMES[direction]
    if lookahead > 0:
        where = f"{where} in {lookahead:.1f} s"
    if source is None:
        what = f"Road boundary close on the {where}"
    else:
        label = source.label
        what = f"{label[0].upper()}{label[1:]} {describe_motion(source, ego)} from the {where}"
    return f"{what}: {recommended_action(level, direction)}"
