"""The lane-keeping steering law shared by the planner's braking fallback and the
simulator's cruise, ACC and human controllers:

    δ = clip(−k_ψ·e_ψ − k_l·e_l / max(v, v_min), ±δ_max)

with the gains of ``models/drivers.toml [lane_keeping]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np

from ..lanes import lane_curvature
from ..params import VehicleParameters, from_table
from ..resources import parameter_set
from ..scene import Road
from .bicycle import steer_for_curvature
from .limits import clamp


@dataclass(frozen=True)
class LaneKeepingGains:
    heading_gain: float  # k_ψ [-] (rad of steering per rad of heading error)
    lateral_gain: float  # k_l [rad·s^-1] (rad of steering per m/s of lateral error rate)
    min_speed: float  # v_min [m/s]


@cache
def lane_keeping_gains() -> LaneKeepingGains:
    return from_table(LaneKeepingGains, parameter_set("drivers.toml", "lane_keeping"),
                      "models/drivers.toml [lane_keeping]")


def lane_keeping_steer(heading_error: float, lateral_error: float, speed: float, max_steer: float,
                       gains: LaneKeepingGains | None = None, feedforward: float = 0.0) -> float:
    """Steering angle [rad] from the heading error [rad] and the lateral error [m] (left +),
    plus the ``feedforward`` that holds the lane's curvature (:func:`curve_feedforward`)."""
    g = gains or lane_keeping_gains()
    steer = -g.heading_gain * heading_error - g.lateral_gain * lateral_error / max(speed, g.min_speed)
    if feedforward:
        steer = steer + feedforward
    return clamp(steer, -max_steer, max_steer)


def curve_feedforward(road: Road, x: float, y: float, lane_offset: float, vehicle: VehicleParameters,
                      against: bool = False) -> float:
    """The steering [rad] of the steady circle of the lane at offset d = ``lane_offset``
    beside (x, y) (:func:`curve_feedforward_along` at the point's arc length)."""
    if road.is_straight:
        return 0.0
    return curve_feedforward_along(road, float(road.to_frame(x, y)[0]), lane_offset, vehicle, against)


def curve_feedforward_along(road: Road, s: float, lane_offset: float, vehicle: VehicleParameters,
                            against: bool = False) -> float:
    """The steering [rad] of the steady circle of the lane at offset d = ``lane_offset`` at
    arc length ``s``: that lane's curvature κ / (1 − κ·d) (κ the road's turn over its own
    window, :meth:`~react_mpc.scene.Road.mean_curvature`, as the OCP's), mirrored for a
    vehicle driving against the road's direction; 0 on a straight road."""
    if road.is_straight:
        return 0.0
    kappa = float(road.mean_curvature(s))  # the felt curvature (design choice 54)
    if kappa == 0.0:
        return 0.0
    lane = lane_curvature(kappa, lane_offset)
    return float(steer_for_curvature(-lane if against else lane, vehicle))
