"""The lane-keeping steering law shared by the planner's braking fallback and the
simulator's cruise, ACC and human controllers:

    δ = clip(−k_ψ·e_ψ − k_l·e_l / max(v, v_min), ±δ_max)

with the gains of ``models/drivers.toml [lane_keeping]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np

from ..params import from_table
from ..resources import parameter_set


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
                       gains: LaneKeepingGains | None = None) -> float:
    """Steering angle [rad] from the heading error [rad] and the lateral error [m] (left +)."""
    g = gains or lane_keeping_gains()
    steer = -g.heading_gain * heading_error - g.lateral_gain * lateral_error / max(speed, g.min_speed)
    return float(np.clip(steer, -max_steer, max_steer))
