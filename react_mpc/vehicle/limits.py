"""The vehicle's limits, written once: what its actuators can deliver, how much of the
tyres' grip a motion uses, and whether a sequence of inputs changes faster than the
actuators allow.

Controls are (a, δ): longitudinal acceleration [m/s²], front steering angle [rad]. The
limits are those of :class:`~react_mpc.params.VehicleParameters`: braking ``max_brake``
and acceleration ``max_accel`` [m/s²], steering ``max_steer`` [rad], jerk ``max_jerk``
[m/s³], steering rate ``max_steer_rate`` [rad/s], lateral acceleration
``max_lateral_accel`` [m/s²] and speed ``max_speed`` [m/s].
"""

from __future__ import annotations

import math

import numpy as np

from ..params import VehicleParameters
from .bicycle import lateral_acceleration, lateral_steer_limit


def clamp(value: float, low: float, high: float) -> float:
    """``value`` within [low, high] as a float: ``np.clip`` of one number (NaN stays NaN, high
    wins if low > high), without numpy's per-call overhead — fallback plans clip every input of
    every stage, and they are what the slowest steps roll out."""
    return float(min(max(value, low), high))


def limit_controls(control, applied, vehicle: VehicleParameters, dt: float) -> np.ndarray:
    """The control (a [m/s²], δ [rad]) the actuators can deliver when ``control`` is
    commanded with ``applied`` in force, to be held for ``dt`` [s]: each clipped to its
    magnitude limits, then to what the jerk and steering-rate limits reach from
    ``applied`` within ``dt``."""
    accel = clamp(control[0], -vehicle.max_brake, vehicle.max_accel)
    steer = clamp(control[1], -vehicle.max_steer, vehicle.max_steer)
    # the rate limits last, so the delivered input never jumps, even from an applied one
    # beyond the magnitude limits
    accel = clamp(accel, applied[0] - vehicle.max_jerk * dt, applied[0] + vehicle.max_jerk * dt)
    steer = clamp(steer, applied[1] - vehicle.max_steer_rate * dt, applied[1] + vehicle.max_steer_rate * dt)
    return np.array([accel, steer])


def grip_usage(speed, acceleration, steering, vehicle):
    """The share of the tyres' grip in use: (a / a_brake)² + (a_lat / a_lat,max)², ≤ 1 on
    the friction ellipse of the vehicle's braking and lateral limits (a_lat of the
    kinematic bicycle: v² sin β / l_r, β = atan(l_r / L · tan δ)). CasADi or numpy."""
    lateral = lateral_acceleration(speed, steering, vehicle)
    return (acceleration / vehicle.max_brake) ** 2 + (lateral / vehicle.max_lateral_accel) ** 2


def braking_left(speed: float, steer: float, vehicle: VehicleParameters) -> float:
    """The deceleration [m/s², ≥ 0] the friction ellipse leaves beside ``steer`` [rad] at
    ``speed`` [m/s]."""
    used = min((float(lateral_acceleration(speed, steer, vehicle)) / vehicle.max_lateral_accel) ** 2, 1.0)
    return vehicle.max_brake * math.sqrt(1.0 - used)


def steering_left(speed: float, accel: float, steer: float, previous: float, vehicle: VehicleParameters,
                  dt: float) -> float:
    """``steer`` [rad] within what the ellipse leaves beside ``accel`` [m/s²] over a stage
    of ``dt`` [s] from ``speed`` [m/s], and within the steering rate from ``previous``
    [rad]. Braking releases only at the jerk limit: where it cannot make room, the
    steering gives way — at the stage's highest speed (its end, while still
    accelerating)."""
    room = vehicle.max_lateral_accel * math.sqrt(max(1.0 - (accel / vehicle.max_brake) ** 2, 0.0))
    lock = float(lateral_steer_limit(speed + max(accel, 0.0) * dt, room, vehicle))
    rate = vehicle.max_steer_rate * dt
    return clamp(clamp(steer, -lock, lock), previous - rate, previous + rate)


def rate_exceeded(states, controls, applied, vehicle: VehicleParameters, dt: float,
                  tolerance: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Per stage of a planned motion, whether its input changed faster than the actuators
    allow: ``(jerk, steering_rate)``, boolean arrays (N,).

    ``states`` (N+1, 4) are x, y, ψ, v [m, m, rad, m/s]; ``controls`` (N, 2) the a [m/s²],
    δ [rad] applied over each stage of ``dt`` [s]; ``applied`` the inputs in force before
    the first. A change beyond ``max_jerk · dt`` or ``max_steer_rate · dt`` by more than
    ``tolerance`` is a violation, except a change of acceleration at a stage that ends at
    standstill or at top speed: there the recorded acceleration is the one that took
    effect (braking that stops the car, or acceleration that reaches its top speed,
    within the stage is cut short), which is no jerk of the actuator."""
    states, controls = np.asarray(states), np.asarray(controls)
    previous = np.concatenate([[applied], controls[:-1]])
    cut = (states[1:, 3] <= 1e-6) | (states[1:, 3] >= vehicle.max_speed - 1e-6)
    jerk = (np.abs(controls[:, 0] - previous[:, 0]) > vehicle.max_jerk * dt + tolerance) & ~cut
    steering_rate = np.abs(controls[:, 1] - previous[:, 1]) > vehicle.max_steer_rate * dt + tolerance
    return jerk, steering_rate


__all__ = ["braking_left", "grip_usage", "limit_controls", "rate_exceeded", "steering_left"]
