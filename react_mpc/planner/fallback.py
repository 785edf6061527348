"""Safe plans for when the optimiser cannot be trusted, and the mitigation of a
collision no plan avoids.

The control loop must always get a finite, applicable plan. Two candidates, in order
(:func:`candidates`):

1. the previous plan shifted by one stage and re-simulated from the current state, if
   it still satisfies the collision constraints for the current predictions;
2. maximum braking along the current lane, steering with the lane-keeping law of
   ``vehicle/lane_keeping.py``
   (:func:`lane_plan`, which also gives the planner its cold-start guesses).

A failed solve takes the first that is collision-free and drivable
(:func:`fallback_choice`); an optimiser's plan that fails verification takes the first
that verifies, else the one reaching first contact at the lowest speed
(:func:`mitigation`).
"""

from __future__ import annotations

import math

import numpy as np

from ..lanes import frame_lateral
from ..ocp.instance import Instance
from ..ocp.verification import Tolerances, collision_free, contact_speed, verified, within_limits
from ..scene import Road
from ..traffic import travels_against
from ..vehicle.bicycle import KinematicBicycle, lateral_steer_limit
from ..vehicle.limits import braking_left, clamp, steering_left
from ..vehicle.lane_keeping import curve_feedforward_along, lane_keeping_steer


def shifted_controls(controls: np.ndarray) -> np.ndarray:
    """The controls one stage later, the last one held."""
    return np.vstack([controls[1:], controls[-1:]])


def lane_plan(model: KinematicBicycle, x0: np.ndarray, horizon: int, acceleration: float,
              road: Road, lateral_reference: float,
              heading_reference: float, applied: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """States (N+1, 4) and controls (N, 2) that reach a constant acceleration (negative:
    braking) and hold the lane centre. From the inputs in force ``applied`` (a, δ) the
    acceleration and the steering move at most at the vehicle's jerk and steering-rate
    limits — the limits the OCP respects — so a fallback is a plan the actuators can
    follow. The recorded accelerations are the ones that take effect: braking ends at
    standstill, acceleration at the vehicle's top speed.

    ``lateral_reference`` is the lane's offset d; ``heading_reference`` the road's direction
    of travel at ``x0`` (unwrapped to its heading). On a curve the frame, the heading to
    hold and the curvature's feed-forward steering follow the road at each state."""
    vehicle = model.parameters
    frame = road.frame_at(x0[0], x0[1])
    road_heading = float(road.heading_at(x0[0], x0[1]))
    against = travels_against(heading_reference, road_heading)
    feedforward = 0.0
    jerk, steer_rate = vehicle.max_jerk * model.dt, vehicle.max_steer_rate * model.dt
    previous = np.zeros(2) if applied is None else np.asarray(applied, float)
    states = [np.asarray(x0, float)]
    controls = []
    for _ in range(horizon):
        x, y, psi, v = states[-1]
        if not road.is_straight:  # one projection of the state: frame, heading and curvature at its s
            s = float(road.to_frame(x, y)[0])
            frame = tuple(float(v) for v in road.tangent_frames(s))
            heading = float(road.heading_along(s))
            heading_reference += math.remainder(heading - road_heading, 2 * math.pi)
            road_heading = heading
            feedforward = curve_feedforward_along(road, s, lateral_reference, vehicle, against)
        lateral = frame_lateral(frame, x, y)
        # Within the tyres: the steering of the lateral limit at this speed, and braking
        # on what the friction ellipse leaves (the fallback broke both at speed) — as far
        # as the rate limits let the inputs in force get there.
        lock = float(lateral_steer_limit(v, vehicle.max_lateral_accel, vehicle))
        steer = lane_keeping_steer(psi - heading_reference, lateral - lateral_reference, v, lock,
                                   feedforward=feedforward)
        steer = clamp(steer, previous[1] - steer_rate, previous[1] + steer_rate)
        accel = clamp(max(acceleration, -braking_left(v, steer, vehicle)), previous[0] - jerk, previous[0] + jerk)
        steer = steering_left(v, accel, steer, previous[1], vehicle, model.dt)
        accel = max(accel, -v / model.dt) if accel < 0 else min(accel, (vehicle.max_speed - v) / model.dt)
        control = np.array([accel, steer])
        controls.append(control)
        previous = control
        states.append(model.step(states[-1], control))
    return np.array(states), np.array(controls)


def braking_with_steering(model: KinematicBicycle, x0: np.ndarray, steering: np.ndarray,
                          applied: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """States and controls of the given steering (N,) under the hardest braking the
    friction ellipse leaves beside it, reached at the jerk limit from ``applied`` — the
    mitigation of a collision no plan avoids (a swerve and full braking at once would
    ask the tyres for more than they have)."""
    vehicle = model.parameters
    jerk = vehicle.max_jerk * model.dt
    previous = np.asarray(applied, float).copy()
    states, controls = [np.asarray(x0, float)], []
    for wanted in np.asarray(steering, float):
        v = states[-1][3]
        accel = clamp(-braking_left(v, wanted, vehicle), previous[0] - jerk, previous[0] + jerk)
        accel = max(accel, -v / model.dt)  # braking ends at standstill
        steer = steering_left(v, accel, wanted, previous[1], vehicle, model.dt)
        controls.append(np.array([accel, steer]))
        previous = controls[-1]
        states.append(model.step(states[-1], controls[-1]))
    return np.array(states), np.array(controls)


def driven(model: KinematicBicycle, x0: np.ndarray, controls: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """States and controls of ``controls`` driven by the plant from ``x0``: the braking
    that takes effect ends at standstill."""
    controls = np.array(controls)
    states = model.rollout(x0, controls)
    controls[:, 0] = np.diff(states[:, 3]) / model.dt
    return states, controls


def candidates(model: KinematicBicycle, x0: np.ndarray, previous_controls: np.ndarray | None, road: Road,
               lane: int, heading_ref: float, applied: np.ndarray, horizon: int):
    """(states, controls, what) of the fallback candidates, in order: the previous plan's
    ``previous_controls`` (None: there is no optimiser's plan to shift) shifted one stage
    and re-simulated, then full braking in ``lane`` from the inputs in force."""
    if previous_controls is not None:
        yield (*driven(model, x0, shifted_controls(np.asarray(previous_controls))), "shifted previous plan")
    states, controls = lane_plan(model, x0, horizon, -model.parameters.max_brake, road, road.lanes[lane].offset,
                                 heading_ref, applied)
    yield states, controls, f"full braking in lane {lane}"


def fallback_choice(instance: Instance | None, options: list, vehicle) -> tuple[np.ndarray, np.ndarray, str]:
    """The fallback for a failed solve: the shifted previous plan if it is collision-free
    and still drivable in ``instance`` (None: no problem to check against), else full
    braking in the lane."""
    if instance is not None and len(options) == 2:
        states, controls, what = options[0]
        if collision_free(instance, states, controls) and within_limits(instance, states, controls, vehicle):
            return options[0]
    return options[-1]


def mitigation(instance: Instance, states: np.ndarray, controls: np.ndarray, options: list, model: KinematicBicycle,
               tolerances: Tolerances):
    """The replacement of an optimiser's plan (``states``, ``controls``) that failed
    verification: (states, controls, what, verified, contact speed [m/s]). The first
    fallback of ``options`` that verifies; if none does, a collision is predicted
    whatever the ego does, and of the optimiser's plan (``what`` None), its steering
    under full braking and full braking in the lane, the one reaching the first contact
    at the lowest speed.

    The optimiser alone does not mitigate: its exact penalty weighs how deep the
    ellipses overlap, not how fast, and it chose to coast past a slow car cutting in
    (contact at 14 m/s) over braking behind it."""
    vehicle = model.parameters
    for option_states, option_controls, what in options:
        if verified(instance, option_states, option_controls, vehicle, tolerances):
            return option_states, option_controls, what, True, 0.0
    braking_states, braking_controls, braking = options[-1]
    # the optimiser's steering is within the steering and rate limits already
    choices = [(states, controls, None),
               (*braking_with_steering(model, instance.x0, controls[:, 1], instance.applied),
                "the optimiser's steering under full braking"),
               (braking_states, braking_controls, braking)]
    # Only plans the tyres can drive: one real-time iteration may leave the optimiser's
    # plan beyond the friction ellipse, which the linearised rows kept only to first order.
    feasible = [choice for choice in choices if within_limits(instance, choice[0], choice[1], vehicle)]
    choices = feasible or choices
    speeds = [contact_speed(instance, s, c) for s, c, _ in choices]
    best = int(np.argmin(speeds))  # the first of equals: the optimiser's plan
    return (*choices[best], False, speeds[best])
