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

import dataclasses
import math

import numpy as np

from ..lanes import half_extent, lane_curvature
from ..ocp.instance import ConstraintMode
from ..params import VehicleParameters
from ..risk.riskmap import REAR_SECTORS
from ..scene import Road
from ..traffic import Traffic
from .config import ControllerParameters
from .supervisor import Decision

#: Sides the emergency mode may open for each dominant direction: away from the threat.
#: A threat straight ahead may be passed on either side; one straight behind is escaped
#: forward, not sideways.
SAFE_SIDES = {"F": ("left", "right"), "FL": ("right",), "L": ("right",), "RL": ("right",),
              "B": (), "RR": ("left",), "R": ("left",), "FR": ("left",)}


def select_mode(decision: Decision, lane: int, road: Road, controller: ControllerParameters,
                vehicle: VehicleParameters, against: bool = False) -> ConstraintMode:
    """The constraint mode of the supervisor's ``decision`` (``planner/supervisor.py``),
    the one source of the mode: its level picks the bounds and weights of
    ``models/controller.toml``, its d* opens the lanes on the side away from the threat,
    its target, acceleration and lateral limits tighten them.

    ``lane`` is the lane tracked (the decision's, else the ego's); ``against``: the ego
    drives against the road's s axis, so its left is the road's right. The decision's
    ``max_accel``, ``min_accel`` and ``max_lateral_accel`` [m/s²] only tighten the mode's
    (the planner reaches the longitudinal ones at the jerk limit); ``open_lanes=False``
    keeps the ego in its lane whatever the level; ``via`` is the lane the ego moves over
    from into ``lane`` (a pass): both are in the band.
    """
    level = decision.level if controller.mode_selection else 0
    direction = decision.direction
    mode = controller.mode(level)
    rear_threat = level > 0 and direction in REAR_SECTORS and mode.rear_accel > 0.0
    max_accel = min(mode.rear_accel if rear_threat else mode.max_accel, vehicle.max_accel)
    if decision.max_accel is not None:
        max_accel = min(max_accel, decision.max_accel)
    target = min(decision.target_speed, vehicle.max_speed)

    lanes = road.lanes
    here = lanes[lane]
    low, high = here.offset - here.width / 2, here.offset + here.width / 2
    if decision.via is not None:
        other = lanes[decision.via]
        low, high = min(low, other.offset - other.width / 2), max(high, other.offset + other.width / 2)
    opened = []
    if mode.open_lanes and decision.open_lanes:
        for side in SAFE_SIDES[direction]:  # the ego's sides, in its own frame
            road_left = (side == "left") != against
            if road_left and here.left == "dashed" and lane + 1 < len(lanes):
                high = lanes[lane + 1].offset + lanes[lane + 1].width / 2
                opened.append(side)
            elif not road_left and here.right == "dashed" and lane > 0:
                low = lanes[lane - 1].offset - lanes[lane - 1].width / 2
                opened.append(side)
    if opened and decision.swerve_speed is not None:  # the swerve is the avoidance (design choice 71)
        target = min(decision.swerve_speed, vehicle.max_speed)
    tighter = math.inf if decision.max_lateral_accel is None else decision.max_lateral_accel
    return ConstraintMode(
        name=decision.state.value,
        level=level,
        min_accel=max(-min(mode.max_brake, vehicle.max_brake),
                      -math.inf if decision.min_accel is None else decision.min_accel),
        max_accel=max_accel,
        max_lateral_accel=min(mode.max_lateral_accel, vehicle.max_lateral_accel, tighter),
        target_speed=target,
        lane=lane,
        lateral_band=(low, high),
        opened=tuple(opened),
        lateral_weight=controller.weights.lateral * mode.lateral_factor,
        risk_weight=controller.weights.risk * mode.risk_factor,
    )


def for_the_road(mode: ConstraintMode, traffic: Traffic, curve, controller: ControllerParameters,
                 vehicle: VehicleParameters) -> ConstraintMode:
    """``mode`` fitted to the road ahead, whatever the state chose — the one adjustment
    after :func:`select_mode`: no faster than the ``curve`` allows (:class:`CurveProfile`,
    None on a straight road; a rear escape too), braking allowed for a curve ahead slower
    than the ego even where the state allows none (the rear state kept 22 m/s into a curve
    capped at 13), and the lateral limit raised where the ego's own drift needs more to
    stay in the band (:func:`recovery_lateral_accel`, design choice 50)."""
    changes = {}
    if curve is not None:
        if mode.target_speed > curve.speed[0]:
            changes["target_speed"] = float(curve.speed[0])
        if float(np.min(curve.speed)) < traffic.ego.speed:
            changes["min_accel"] = min(mode.min_accel, -controller.curves.curve_decel)
    if changes:
        mode = dataclasses.replace(mode, **changes)
    return _recovering(mode, traffic, controller.curves.recovery_margin, vehicle)


def _recovering(mode: ConstraintMode, traffic: Traffic, margin: float, vehicle: VehicleParameters) -> ConstraintMode:
    """``mode`` with its lateral-acceleration limit raised, up to the vehicle's, where
    the ego's own motion needs more to stay in the mode's band (``recovery_margin`` ×
    :func:`recovery_lateral_accel`). A comfort limit is for the manoeuvres a mode
    starts, not a reason to leave the lane: back in nominal after an emergency swerve,
    the ego still crossing its lane at 2 m/s could not stop within 3 m/s², and the plan
    that had to cross the line sped up at +1.5 m/s² towards the cut-in car it had just
    braked for, to spend fewer stages over it, into a second warning (curved cut-in)."""
    if margin <= 0.0:
        return mode
    ego, road, me = traffic.ego, traffic.road, traffic.me
    s, lateral = me.s, me.d
    relative = math.remainder(ego.heading - me.road_heading, 2 * math.pi)
    kappa = float(lane_curvature(road.mean_curvature(s), road.lanes[mode.lane].offset)) \
        if not road.is_straight else 0.0
    half = half_extent(ego.width, ego.length, relative)
    need = margin * recovery_lateral_accel(ego.speed, relative, lateral, half, mode.lateral_band, kappa)
    if need <= mode.max_lateral_accel:
        return mode
    return dataclasses.replace(mode, max_lateral_accel=min(need, vehicle.max_lateral_accel))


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
