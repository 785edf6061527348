"""Safe plans for when the optimiser cannot be trusted.

The control loop must always get a finite, applicable plan. Two candidates, in order:

1. the previous plan shifted by one stage and re-simulated from the current state, if
   it still satisfies the collision constraints for the current predictions;
2. maximum braking along the current lane, steering with the lane-keeping law of
   ``vehicle/lane_keeping.py``
   (:func:`lane_plan`, which also gives the planner its cold-start guesses).
"""

from __future__ import annotations

import math

import numpy as np

from ..vehicle.bicycle import KinematicBicycle
from ..vehicle.lane_keeping import lane_keeping_steer



def shifted_controls(controls: np.ndarray) -> np.ndarray:
    """The controls one stage later, the last one held."""
    return np.vstack([controls[1:], controls[-1:]])


def lane_plan(model: KinematicBicycle, x0: np.ndarray, horizon: int, acceleration: float,
              road_frame: tuple[float, float, float], lateral_reference: float,
              heading_reference: float, applied: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """States (N+1, 4) and controls (N, 2) that reach a constant acceleration (negative:
    braking) and hold the lane centre. From the inputs in force ``applied`` (a, δ) the
    acceleration and the steering move at most at the vehicle's jerk and steering-rate
    limits — the limits the OCP respects — so a fallback is a plan the actuators can
    follow. The recorded accelerations are the ones that take effect: braking ends at
    standstill, acceleration at the vehicle's top speed."""
    x_road, y_road, road_heading = road_frame
    vehicle = model.parameters
    jerk, steer_rate = vehicle.max_jerk * model.dt, vehicle.max_steer_rate * model.dt
    previous = np.zeros(2) if applied is None else np.asarray(applied, float)
    states = [np.asarray(x0, float)]
    controls = []
    for _ in range(horizon):
        x, y, psi, v = states[-1]
        lateral = -math.sin(road_heading) * (x - x_road) + math.cos(road_heading) * (y - y_road)
        steer = lane_keeping_steer(psi - heading_reference, lateral - lateral_reference, v, vehicle.max_steer)
        steer = float(np.clip(steer, previous[1] - steer_rate, previous[1] + steer_rate))
        accel = float(np.clip(acceleration, previous[0] - jerk, previous[0] + jerk))
        accel = max(accel, -v / model.dt) if accel < 0 else min(accel, (vehicle.max_speed - v) / model.dt)
        control = np.array([accel, steer])
        controls.append(control)
        previous = control
        states.append(model.step(states[-1], control))
    return np.array(states), np.array(controls)
