"""Scripted motion of the other participants, one step at a time.

Each behaviour of ``scenario.BEHAVIOURS`` is a small class with ``step(state, t, dt,
world) -> state``; ``world`` gives the ego and the other participants by id (for
triggers and car following). Everything is deterministic.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import cache

import numpy as np

from ..lanes import lane_length_ratio
from ..resources import parameter_set
from ..scene import EgoState, Participant
from ..traffic import travels_against
from .geometry import distinct_points
from .scenario import Behaviour, ParticipantSpec


@dataclass(frozen=True)
class IDMParameters:
    time_headway: float
    min_gap: float
    max_accel: float
    comfort_brake: float
    exponent: float
    max_brake: float


@cache
def idm_parameters() -> IDMParameters:
    return IDMParameters(**parameter_set("drivers.toml", "idm"))


def idm_acceleration(speed: float, desired: float, gap: float | None, closing: float, p: IDMParameters) -> float:
    """Intelligent driver model: free-road term and, with a leader at ``gap`` [m] closing
    at ``closing`` [m/s], the interaction term; clipped to the model's braking limit."""
    free = 1.0 - (speed / max(desired, 0.1)) ** p.exponent
    interaction = 0.0
    if gap is not None:
        desired_gap = p.min_gap + max(0.0, speed * p.time_headway + speed * closing / (2 * math.sqrt(p.max_accel * p.comfort_brake)))
        interaction = (desired_gap / max(gap, 0.1)) ** 2
    return float(np.clip(p.max_accel * (free - interaction), -p.max_brake, p.max_accel))


@dataclass
class World:
    ego: EgoState
    others: dict  # id -> Participant at the start of the step


def _move(state: Participant, speed: float, heading: float, dt: float, acceleration: float, yaw_rate: float = 0.0):
    travelled = 0.5 * (state.speed + speed) * dt
    return dataclasses.replace(state, x=state.x + travelled * math.cos(heading), y=state.y + travelled * math.sin(heading),
                               heading=heading, speed=speed, acceleration=acceleration, yaw_rate=yaw_rate)


def _towards(speed: float, target: float, accel: float, dt: float) -> tuple[float, float]:
    """New speed approaching ``target`` at ``accel`` [m/s²], and the acceleration used."""
    change = float(np.clip(target - speed, -accel * dt, accel * dt))
    return speed + change, change / dt


class Constant:
    def __init__(self, spec: ParticipantSpec):
        pass

    def step(self, state, t, dt, world):
        return _move(state, state.speed, state.heading, dt, 0.0)


class SpeedChange:
    """Change speed to a target at a time or once the ego comes within a gap."""

    def __init__(self, spec: ParticipantSpec):
        self.p = spec.behaviour.params
        self.started = False

    def step(self, state, t, dt, world):
        p = self.p
        if not self.started:
            if p["at"] is not None:
                self.started = t >= p["at"] - 1e-9
            else:
                self.started = math.hypot(world.ego.x - state.x, world.ego.y - state.y) <= p["trigger_gap"]
        if not self.started:
            return _move(state, state.speed, state.heading, dt, 0.0)
        speed, accel = _towards(state.speed, p["target"], p["accel"], dt)
        return _move(state, speed, state.heading, dt, accel)


class LaneChange:
    """A lateral move of ``lateral`` metres over ``duration`` seconds from ``at`` (a quintic
    profile, zero lateral speed and acceleration at both ends), optionally with a speed change."""

    def __init__(self, spec: ParticipantSpec):
        self.p = spec.behaviour.params
        start = spec.initial
        self.origin, self.axis = (start.x, start.y), start.heading
        self.along, self.lateral = 0.0, 0.0

    def _offset(self, t: float) -> float:
        tau = float(np.clip((t - self.p["at"]) / self.p["duration"], 0.0, 1.0))
        return self.p["lateral"] * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)

    def step(self, state, t, dt, world):
        p = self.p
        speed, accel = state.speed, 0.0
        if p["target"] is not None and t >= p["at"] - 1e-9:
            speed, accel = _towards(state.speed, p["target"], p["accel"], dt)
        self.along += 0.5 * (state.speed + speed) * dt
        lateral = self._offset(t + dt)
        rate = (lateral - self.lateral) / dt
        self.lateral = lateral
        c, s = math.cos(self.axis), math.sin(self.axis)
        heading = self.axis + math.atan2(rate, max(speed, 0.1))
        x = self.origin[0] + c * self.along - s * lateral
        y = self.origin[1] + s * self.along + c * lateral
        return dataclasses.replace(state, x=x, y=y, heading=heading, speed=speed, acceleration=accel)


#: The lane behaviour's initial heading offset fades out over this long [s].
_SKEW_FADE = 1.0


class LaneFollow:
    """Along the ego's road in its lane frame (``react_mpc/lanes.py``): on curves too, at
    the participant's offset d, with an optional lane change of ``lateral`` metres over
    ``duration`` seconds from ``at`` (the quintic profile of :class:`LaneChange`) and an
    optional speed change to ``target`` from ``at``. The participant drives in the road's
    direction it faces; its speed is its own lane's (ds/dt = v / (1 − κ·d))."""

    def __init__(self, spec: ParticipantSpec, road):
        if road is None:
            raise ValueError("the lane behaviour needs the scenario's road")
        self.p, self.road = spec.behaviour.params, road
        start = spec.initial
        s, d = road.to_frame(start.x, start.y)
        self.s, self.d0 = float(s), float(d)
        lane_heading = float(road.heading_at(start.x, start.y))
        self.sign = -1.0 if travels_against(start.heading, lane_heading) else 1.0
        # Its heading off the lane's at the start (≤ 30°, checked on loading) fades out over
        # a second instead of snapping to the lane's in one step.
        self.skew = math.remainder(start.heading - lane_heading, math.pi)
        self.offset = 0.0

    def _offset(self, t: float) -> float:
        p = self.p
        tau = float(np.clip((t - p["at"]) / p["duration"], 0.0, 1.0))
        return p["lateral"] * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)

    def step(self, state, t, dt, world):
        p = self.p
        speed, accel = state.speed, 0.0
        if p["target"] is not None and t >= p["at"] - 1e-9:
            speed, accel = _towards(state.speed, p["target"], p["accel"], dt)
        d = self.d0 + self.sign * self.offset
        kappa = float(self.road.curvature_along(self.s))  # the world moves along the exact geometry
        self.s += self.sign * 0.5 * (state.speed + speed) * dt / lane_length_ratio(kappa, d)
        offset = self._offset(t + dt)
        rate = (offset - self.offset) / dt
        self.offset = offset
        d = self.d0 + self.sign * offset
        along = float(self.road.heading_along(self.s)) + (0.0 if self.sign > 0 else math.pi)
        heading = along + math.atan2(rate, max(speed, 0.1)) + self.skew * max(1.0 - (t + dt) / _SKEW_FADE, 0.0)
        x, y = self.road.from_frame(self.s, d)
        yaw_rate = math.remainder(heading - state.heading, 2 * math.pi) / dt
        return dataclasses.replace(state, x=float(x), y=float(y), heading=heading, speed=speed, acceleration=accel,
                                   yaw_rate=yaw_rate)


class Path:
    """Along a polyline of waypoints at constant speed (turning or crossing), then straight on.

    A waypoint that repeats the point before it (the first one the participant's own
    position, often) is dropped: the zero-length leg it makes has no direction, and the
    participant — stepped past the path's end along its last leg — stood still there
    while it reported its speed. A path of no length at all is straight on along the
    initial heading (the loader refuses one)."""

    def __init__(self, spec: ParticipantSpec):
        start = spec.initial
        points = distinct_points([(start.x, start.y), *spec.behaviour.params["waypoints"]])
        if len(points) < 2:
            points = np.array([(start.x, start.y), (start.x + math.cos(start.heading),
                                                    start.y + math.sin(start.heading))])
        self.points = points
        self.lengths = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))]
        self.travelled = 0.0

    def step(self, state, t, dt, world):
        self.travelled += state.speed * dt
        d, points, lengths = self.travelled, self.points, self.lengths
        i = min(int(np.searchsorted(lengths, d, side="right")) - 1, len(points) - 2)
        direction = points[i + 1] - points[i]
        heading = math.atan2(direction[1], direction[0])
        position = points[i] + direction / np.linalg.norm(direction) * (d - lengths[i])
        yaw_rate = math.remainder(heading - state.heading, 2 * math.pi) / dt
        return dataclasses.replace(state, x=float(position[0]), y=float(position[1]), heading=heading,
                                   yaw_rate=yaw_rate, acceleration=0.0)


class IDM:
    """Car following (intelligent driver model) behind ``leader`` (a participant id or "ego")."""

    def __init__(self, spec: ParticipantSpec):
        self.leader = spec.behaviour.params["leader"]
        # The loader refuses this too; a spec built through the API would see no one ahead
        # (its own position is no gap) and drive through whatever is.
        if self.leader == spec.initial.id:
            raise ValueError(f"participant {spec.initial.id!r}: behaviour.leader {self.leader!r} is itself "
                             "(a participant cannot follow itself; give another id or 'ego')")
        desired = spec.behaviour.params["desired"]
        self.desired = spec.initial.speed if desired is None else desired
        self.params = idm_parameters()

    def step(self, state, t, dt, world):
        leader = world.ego if self.leader == "ego" else world.others[self.leader]
        c, s = math.cos(state.heading), math.sin(state.heading)
        ahead = c * (leader.x - state.x) + s * (leader.y - state.y)
        gap = ahead - 0.5 * (state.length + leader.length) if ahead > 0 else None
        leader_speed = leader.speed * math.cos(leader.heading - state.heading)
        accel = idm_acceleration(state.speed, self.desired, gap, state.speed - leader_speed, self.params)
        speed = max(state.speed + accel * dt, 0.0)
        return _move(state, speed, state.heading, dt, (speed - state.speed) / dt)


class Replay:
    """A recorded longitudinal trajectory along the participant's initial heading, the
    recorded positions taken relative to the first one (the file's origin is irrelevant)."""

    def __init__(self, spec: ParticipantSpec):
        data = spec.behaviour.params["trajectory"]
        self.time = data["time"] - data["time"][0]
        self.position = data["position"]
        self.speed, self.accel = data["speed"], data.get("accel")
        start = spec.initial
        self.origin, self.axis, self.s0 = (start.x, start.y), start.heading, self.position[0]

    def step(self, state, t, dt, world):
        t_next = t + dt
        s = float(np.interp(t_next, self.time, self.position)) - self.s0
        speed = max(float(np.interp(t_next, self.time, self.speed)), 0.0)
        accel = 0.0 if self.accel is None else float(np.interp(t_next, self.time, self.accel))
        c, si = math.cos(self.axis), math.sin(self.axis)
        return dataclasses.replace(state, x=self.origin[0] + c * s, y=self.origin[1] + si * s,
                                   speed=speed, acceleration=accel)


BEHAVIOUR_CLASSES = {"constant": Constant, "speed_change": SpeedChange, "lane_change": LaneChange,
                     "path": Path, "idm": IDM, "replay": Replay, "lane": LaneFollow}


def behaviour_for(spec: ParticipantSpec, road=None):
    """The behaviour of a participant; ``road`` is the ego's road (the lane behaviour follows it)."""
    if spec.behaviour.type == "lane":
        return LaneFollow(spec, road)
    return BEHAVIOUR_CLASSES[spec.behaviour.type](spec)


__all__ = ["Behaviour", "World", "behaviour_for", "idm_acceleration", "idm_parameters"]
