"""The speed a curve allows: the profile along the ego's lane ahead (the road's
:meth:`~react_mpc.scene.Road.mean_curvature`, the one curvature every consumer reads)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..lanes import lane_curvature
from ..traffic import Traffic


@dataclass(frozen=True)
class CurveProfile:
    """The curve speed along the ego's lane ahead of it."""

    s0: float  # the ego's road position [m]
    sign: float  # its direction of travel along s (±1)
    ahead: np.ndarray  # distances ahead on a 1 m grid (M,) [m]
    speed: np.ndarray  # the highest speed there (M,) [m/s]

    def speed_at(self, s: np.ndarray) -> np.ndarray:
        """The curve speed [m/s] at road positions ``s`` [m]."""
        return np.interp(self.sign * (s - self.s0), self.ahead, self.speed)


def curve_profile(traffic: Traffic, lane_offset: float, reach: float, lateral_accel: float,
                  decel: float) -> CurveProfile | None:
    """The curve speed along the lane at ``lane_offset`` [m] ahead of the ego of
    ``traffic`` for ``reach`` [m] (None on a straight road): the highest speed from which
    the lane beyond can be driven within ``lateral_accel`` [m/s²], braking for its tighter
    parts at ``decel`` [m/s²]: v(a) = min over a' ≥ a of √(a_lat / |κ_lane(a')| + 2·b·(a' − a))
    [m/s]."""
    road = traffic.road
    if road.is_straight:
        return None
    s0 = traffic.me.s
    sign = -1.0 if traffic.against else 1.0
    ahead = np.arange(0.0, reach + 1.0, 1.0)
    kappa = road.mean_curvature(s0 + sign * ahead)
    lane_kappa = np.abs(lane_curvature(kappa, lane_offset))
    # The mean turn rounds a curve's start off over the window: its largest within half
    # a window either side keeps the full curvature from where the arc begins.
    half = int(road.curvature_window / 2)
    padded = np.pad(lane_kappa, half, mode="edge")
    lane_kappa = np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1).max(axis=1)
    with np.errstate(divide="ignore"):
        squared = np.where(lane_kappa > 1e-9, lateral_accel / np.maximum(lane_kappa, 1e-9), np.inf)
    # Braking for what comes: v(s)² = min over s' ≥ s of v_c(s')² + 2b(s' − s).
    squared = np.minimum.accumulate((squared + 2 * decel * ahead)[::-1])[::-1] - 2 * decel * ahead
    return CurveProfile(s0, sign, ahead, np.sqrt(np.maximum(squared, 0.0)))


def curve_speed(profile: CurveProfile | None) -> float:
    """The curve speed where the ego is [m/s] (inf on a straight road)."""
    return math.inf if profile is None else float(profile.speed[0])
