"""Prediction of the other participants over the planning horizon.

A prediction is an array (N+1, 4) of poses (x, y, heading, speed) at t_k = k·dt,
k = 0..N, starting from the participant's current state. Four motion models are built
in; a perception/prediction stack supplies its own trajectories through
:func:`external_prediction`.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ..lanes import lane_length_ratio
from ..scene import Participant, Road
from ..traffic import LANE_ALIGNED, Body, Traffic, project

#: Columns of a prediction.
POSE = ("x", "y", "heading", "speed")

#: Yaw rates below this are treated as straight motion in the turn-rate model [rad/s].
_STRAIGHT_YAW_RATE = 1e-4


def constant_velocity(participant: Participant, times: np.ndarray) -> np.ndarray:
    """Straight line at the current speed and heading."""
    heading = np.full_like(times, participant.heading)
    speed = np.full_like(times, participant.speed)
    return _straight(participant, times, heading, speed, participant.speed * times)


def constant_acceleration(participant: Participant, times: np.ndarray) -> np.ndarray:
    """Straight line with the current longitudinal acceleration; a braking participant
    stops and stays stopped (it does not reverse)."""
    v0, a = participant.speed, participant.acceleration
    if a < 0.0:
        stop = v0 / -a
        t = np.minimum(times, stop)
    else:
        t = times
    speed = np.maximum(v0 + a * t, 0.0)
    return _straight(participant, times, np.full_like(times, participant.heading), speed, v0 * t + 0.5 * a * t**2)


def constant_turn_rate(participant: Participant, times: np.ndarray) -> np.ndarray:
    """Constant turn rate and velocity (CTRV): an arc at the current speed and yaw rate."""
    omega, v, h0 = participant.yaw_rate, participant.speed, participant.heading
    if abs(omega) < _STRAIGHT_YAW_RATE:
        return constant_velocity(participant, times)
    heading = h0 + omega * times
    x = participant.x + v / omega * (np.sin(heading) - np.sin(h0))
    y = participant.y - v / omega * (np.cos(heading) - np.cos(h0))
    return np.column_stack([x, y, heading, np.full_like(times, v)])


#: Lateral speeds below this are no lane change [m/s].
_LATERAL_DEADBAND = 0.1


def lane_following(participant: Participant, times: np.ndarray, road: Road, body: Body | None = None) -> np.ndarray:
    """Constant speed along the road; a lateral motion ends at the next lane centre.

    A participant driving along the road (within :data:`LANE_ALIGNED` of either road
    direction) keeps its lateral speed only until it reaches the centre of the lane it is
    moving into, then follows that lane: a lane change ends in the target lane instead of
    drifting on across the road, as the constant-velocity model has it. Anyone else —
    crossing, turning, off the road — moves at constant velocity. ``body`` is the
    participant in the road frame, if the caller has it (:func:`react_mpc.traffic.project`).
    """
    body = project(road, participant) if body is None else body
    road_heading = body.road_heading  # the lane's beside it, on curves too
    relative = math.remainder(participant.heading - road_heading, 2 * math.pi)
    along, across = participant.speed * math.cos(relative), participant.speed * math.sin(relative)
    s0, l0 = body.s, body.d
    centres = [lane.offset for lane in road.lanes]
    on_road = centres[0] - road.lanes[0].width / 2 <= l0 <= centres[-1] + road.lanes[-1].width / 2
    keeping = abs(across) < _LATERAL_DEADBAND
    if abs(math.cos(relative)) < math.cos(LANE_ALIGNED) or not on_road or (keeping and road.is_straight):
        return constant_velocity(participant, times)
    if keeping:  # on a curve: round it in its lane (a straight line would leave the road)
        lateral, arrive = np.full_like(times, l0), math.inf
    else:
        ahead = [c for c in centres if (c - l0) * across > 0.0]
        target = min(ahead, key=lambda c: abs(c - l0)) if ahead else l0
        arrive = (target - l0) / across
        lateral = l0 + across * np.minimum(times, arrive)
    station = s0 + along * times
    own, settled = participant.heading, road_heading if along >= 0.0 else road_heading + math.pi
    if not road.is_straight:  # round the curve at its own lane's speed, its heading turning with the lane's
        station = s0 + along * times / lane_length_ratio(float(road.mean_curvature(s0)), l0)
        lane_headings = np.unwrap(road.heading_along(np.r_[s0, station]))
        turned = lane_headings[1:] - lane_headings[0]
        own, settled = own + turned, settled + turned
    moving = (times < arrive) | (times <= 0.0)  # row 0 is the current state whatever follows
    heading = np.where(moving, own, settled)
    speed = np.where(moving, participant.speed, abs(along))
    x, y = road.from_frame(station, lateral)
    return np.column_stack([x, y, heading, speed])


def _straight(participant: Participant, times, heading, speed, travelled) -> np.ndarray:
    c, s = np.cos(participant.heading), np.sin(participant.heading)
    return np.column_stack([participant.x + c * travelled, participant.y + s * travelled, heading, speed])


MODELS = {
    "constant_velocity": constant_velocity,
    "constant_acceleration": constant_acceleration,
    "constant_turn_rate": constant_turn_rate,
    "lane_following": lane_following,  # needs the road
}


def external_prediction(trajectory, n_points: int, dt: float, where: str, heading: float = 0.0) -> np.ndarray:
    """Validate a supplied trajectory (n_points, 2..4) and complete it to (n_points, 4).

    Columns are x, y[, heading[, speed]]; missing headings and speeds are taken from
    finite differences of the positions (the last difference repeated; a participant
    standing still keeps its heading).
    """
    try:
        array = np.array(trajectory, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{where} must be an array of shape ({n_points}, 2..4), got {trajectory!r}") from None
    if array.ndim != 2 or array.shape[0] != n_points or not 2 <= array.shape[1] <= 4:
        raise ValueError(f"{where} must have shape ({n_points}, 2..4) (x, y[, heading[, speed]]), got {array.shape}")
    if not np.all(np.isfinite(array)):
        row = int(np.argwhere(~np.isfinite(array))[0][0])
        raise ValueError(f"{where} must be finite, got {array[row].tolist()} at row {row}")
    if array.shape[1] == 4 and np.any(array[:, 3] < 0.0):
        raise ValueError(f"{where} speeds (column 3) must be >= 0, got {array[:, 3].min()!r}")
    steps = np.diff(array[:, :2], axis=0)
    steps = np.vstack([steps, steps[-1:]]) if len(steps) else np.zeros((1, 2))
    out = np.empty((n_points, 4))
    out[:, :2] = array[:, :2]
    if array.shape[1] >= 3:
        out[:, 2] = array[:, 2]
    else:  # heading of each step; where the participant stands still, the last one (from ``heading``)
        moving = np.hypot(steps[:, 0], steps[:, 1]) > 1e-6
        angles = np.where(moving, np.arctan2(steps[:, 1], steps[:, 0]), np.nan)
        angles[0] = angles[0] if moving[0] else heading
        for k in range(1, len(angles)):
            if not moving[k]:
                angles[k] = angles[k - 1]
        out[:, 2] = np.unwrap(angles)
    out[:, 3] = array[:, 3] if array.shape[1] == 4 else np.hypot(steps[:, 0], steps[:, 1]) / dt
    return out


def predict(
    participants: Sequence[Participant], horizon: int, dt: float, model: str = "constant_velocity",
    supplied: Sequence | None = None, road: Road | None = None, traffic: Traffic | None = None,
) -> np.ndarray:
    """Predictions of all participants, shape (n, horizon+1, 4).

    ``supplied`` (optional) is aligned with ``participants``; an entry that is ``None``
    falls back to ``model``. It is checked here, at the API boundary. ``road`` is needed
    by ``lane_following`` only; ``traffic``, the step's snapshot of ``participants`` on
    ``road``, saves projecting them again.
    """
    if model not in MODELS:
        raise ValueError(f"prediction model must be one of {', '.join(MODELS)}; got {model!r}")
    if model == "lane_following" and road is None:
        raise ValueError("prediction model 'lane_following' needs the road, got road=None")
    times = dt * np.arange(horizon + 1)
    if supplied is not None:
        if isinstance(supplied, (str, bytes)) or not hasattr(supplied, "__len__"):
            raise ValueError(f"predictions must be a sequence aligned with the participants, got {supplied!r}")
        if len(supplied) != len(participants):
            raise ValueError(f"predictions must hold one entry per participant ({len(participants)}), got {len(supplied)}")
    out = np.empty((len(participants), horizon + 1, 4))
    if model == "constant_velocity" and participants:  # the common case, all at once
        state = np.array([[p.x, p.y, p.heading, p.speed] for p in participants])
        travelled = state[:, 3:4] * times
        out[:, :, 0] = state[:, 0:1] + np.cos(state[:, 2:3]) * travelled
        out[:, :, 1] = state[:, 1:2] + np.sin(state[:, 2:3]) * travelled
        out[:, :, 2] = state[:, 2:3]
        out[:, :, 3] = state[:, 3:4]
    # On a curved road a straight line is no prediction of anyone driving along it: there the
    # constant-velocity model means constant speed in the lane frame (lane_following, which
    # sends crossing and off-road participants straight on as before).
    along_lanes = model == "lane_following" or (model == "constant_velocity" and road is not None
                                                 and not road.is_straight)
    for i, participant in enumerate(participants):
        given = None if supplied is None else supplied[i]
        if given is not None:
            out[i] = external_prediction(given, horizon + 1, dt, f"predictions[{i}]", participant.heading)
        elif along_lanes:
            body = None if traffic is None else traffic.body(participant)
            out[i] = lane_following(participant, times, road, body)
        elif model != "constant_velocity":
            out[i] = MODELS[model](participant, times)
    return out
