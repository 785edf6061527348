"""From REACT's warning to the MPC's constraint mode (the paper's Table 2, made actionable).

The paper ends at "emergency action toward opposite of d*". Here the warning level picks
one of three modes of ``models/controller.toml`` and the dominant risk direction d*
shapes it:

* level 0 ``nominal`` — comfortable limits, the current lane, the desired speed;
* level 1 ``decelerate`` — no acceleration, a lower target speed, stronger braking, the lane;
* level 2 ``emergency`` — full braking; lateral room opened toward the side opposite d*
  when a lane exists there behind a dashed marking (never past a solid line or the road
  edge); for d* behind (B, RL, RR), forward acceleration and a higher target speed.

A mode is only numbers — bounds and weight factors for the one compiled problem.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..params import VehicleParameters
from ..scene import Road
from .config import ControllerParameters

#: Sides the emergency mode may open for each dominant direction: away from the threat.
#: A threat straight ahead may be passed on either side; one straight behind is escaped
#: forward, not sideways.
SAFE_SIDES = {"F": ("left", "right"), "FL": ("right",), "L": ("right",), "RL": ("right",),
              "B": (), "RR": ("left",), "R": ("left",), "FR": ("left",)}
REAR = ("B", "RL", "RR")


@dataclass(frozen=True)
class ConstraintMode:
    """The bounds and weights one planning step uses."""

    name: str  # the supervisor's state that chose it (planner/supervisor.py STATES); an escalated plan's: "emergency"
    level: int  # the warning level that selected it
    min_accel: float  # [m/s²], negative: the braking bound
    max_accel: float  # [m/s²]
    max_lateral_accel: float  # [m/s²] on v² tan δ / L
    target_speed: float  # v_ref [m/s]
    lane: int  # index of the lane being tracked
    lateral_band: tuple[float, float]  # road-frame band the body must stay in [m]
    opened: tuple[str, ...]  # sides opened beyond the current lane ("left", "right" of the ego)
    lateral_weight: float
    risk_weight: float


def current_lane(road: Road, x: float, y: float) -> int:
    """The lane holding the point, or the nearest one when it is off the road."""
    index = road.lane_index(x, y)
    if index is not None:
        return index
    _, lateral = road.to_frame(x, y)
    return min(range(len(road.lanes)), key=lambda i: abs(float(lateral) - road.lanes[i].offset))


def select_mode(
    level: int,
    direction: str,
    speed: float,
    desired_speed: float,
    lane: int,
    road: Road,
    controller: ControllerParameters,
    vehicle: VehicleParameters,
    against: bool = False,
    *,
    target: float | None = None,
    max_accel: float | None = None,
    name: str | None = None,
    open_lanes: bool = True,
    min_accel: float | None = None,
    via: int | None = None,
    max_lateral_accel: float | None = None,
) -> ConstraintMode:
    """The constraint mode for a warning ``level`` and dominant direction ``direction``.

    ``against``: the ego drives against the road's s axis, so its left is the road's right.
    ``target`` [m/s], ``max_accel``, ``min_accel`` and ``max_lateral_accel`` [m/s²]
    (tighter bounds; the planner reaches the longitudinal ones at the jerk limit) and
    ``name`` override the level's own — the supervisor's latched targets and its pass's
    lane-change limit (``planner/supervisor.py``);
    ``open_lanes=False`` keeps the ego in its lane whatever the level (the supervisor's
    emergency braking for a lead that braking alone keeps clear of); ``via`` is the lane the
    ego moves over from into ``lane`` (the supervisor's pass): both are in the band.
    """
    if not controller.mode_selection:
        level = 0
    target_override, accel_override = target, max_accel
    mode = controller.mode(level)
    rear_threat = level > 0 and direction in REAR and mode.rear_accel > 0.0
    max_accel = min(mode.rear_accel if rear_threat else mode.max_accel, vehicle.max_accel)
    if mode.target == "desired":
        target = desired_speed
    else:
        target = mode.speed_factor * min(desired_speed, speed)
    if rear_threat:
        target = speed + mode.rear_speed_gain
    if target_override is not None:
        target = target_override
    if accel_override is not None:
        max_accel = min(max_accel, accel_override)
    target = min(target, vehicle.max_speed)

    lanes = road.lanes
    here = lanes[lane]
    low, high = here.offset - here.width / 2, here.offset + here.width / 2
    if via is not None:
        other = lanes[via]
        low, high = min(low, other.offset - other.width / 2), max(high, other.offset + other.width / 2)
    opened = []
    if mode.open_lanes and open_lanes:
        for side in SAFE_SIDES[direction]:  # the ego's sides, in its own frame
            road_left = (side == "left") != against
            if road_left and here.left == "dashed" and lane + 1 < len(lanes):
                high = lanes[lane + 1].offset + lanes[lane + 1].width / 2
                opened.append(side)
            elif not road_left and here.right == "dashed" and lane > 0:
                low = lanes[lane - 1].offset - lanes[lane - 1].width / 2
                opened.append(side)
    return ConstraintMode(
        name=name or mode.name,
        level=level,
        min_accel=max(-min(mode.max_brake, vehicle.max_brake), -math.inf if min_accel is None else min_accel),
        max_accel=max_accel,
        max_lateral_accel=min(mode.max_lateral_accel, vehicle.max_lateral_accel,
                              math.inf if max_lateral_accel is None else max_lateral_accel),
        target_speed=target,
        lane=lane,
        lateral_band=(low, high),
        opened=tuple(opened),
        lateral_weight=controller.lateral * mode.lateral_factor,
        risk_weight=controller.risk * mode.risk_factor,
    )


def recovery_lateral_accel(speed: float, relative_heading: float, lateral: float, half_width: float,
                           band: tuple[float, float], curvature: float) -> float:
    """The lateral acceleration [m/s²] the ego needs to stay in its ``band``: the lane's
    own, v²·|κ|, plus what stops its drift across the road, v_d = v·sin(ψ − ψ_road) towards
    the band edge it drifts to, within the room left there: v_d² / (2·room) (a body already
    at or over either edge needs the most there is: ``inf``).

    ``relative_heading`` is the ego's heading minus the road's s direction, ``lateral`` its
    road-frame offset (left +) and ``half_width`` half its body's extent across the road
    at that heading [m]."""
    drift = speed * math.sin(relative_heading)
    left, right = band[1] - (lateral + half_width), (lateral - half_width) - band[0]
    if min(left, right) <= 0.0:
        return math.inf
    return speed**2 * abs(curvature) + drift**2 / (2.0 * (left if drift >= 0.0 else right))
