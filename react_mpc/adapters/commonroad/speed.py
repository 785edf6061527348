"""The ego's desired speed on its route, step by step: the lanelets' speed limits, the
traffic around, and the goal's position, time window and velocity interval.

The planner takes one desired speed per step and follows slower traffic itself, so this is
what a driver would set the cruise control to: the speed limit (or, where the map has none,
the faster of its own speed and the traffic's), fast enough to reach the goal before its time
window closes, slow enough not to pass it before the window opens, and within the goal's
velocity interval once the goal is near. The rules in full are in :class:`DesiredSpeed`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ...scene import EgoState, Participant, Road
from .obstacles import _area
from .reading import _field

#: Within this distance along the road [m], ahead of or behind the ego, moving participants
#: heading the road's way are "the traffic around".
TRAFFIC_RANGE = 60.0
#: Participants heading within this angle of the road [rad] drive its way.
TRAFFIC_HEADING = math.radians(30.0)
#: The acceleration a driver takes to change speed for a limit or the goal ahead [m/s²]:
#: a lower limit counts from the distance this needs, and the goal's velocity interval from
#: the distance it needs to bring the speed into the interval (plus a second of travel).
SPEED_CHANGE = 1.5
#: The goal's time window is aimed at this far inside its end [share of the time left]: to
#: arrive by the end, the ego drives the remaining distance in this share less time.
ARRIVAL_MARGIN = 0.15
#: Speeds are aimed this far inside the goal's velocity interval [share of its width].
INTERVAL_MARGIN = 0.1


@dataclass(frozen=True)
class Goal:
    """What the desired speed reads of a planning problem's goal. ``entry``/``exit``: where
    along the road [m] its positions begin and end (None: the goal has no position);
    ``start``/``end``: its time window [time steps]; ``velocity``: its velocity interval
    [m/s], clipped at standstill (None: any). Several goal states (alternatives) are taken
    together: the positions' and the intervals' hulls."""

    entry: float | None
    exit: float | None
    start: float
    end: float
    velocity: tuple[float, float] | None


def _interval(value) -> tuple[float, float] | None:
    if value is None:
        return None
    if hasattr(value, "start") and hasattr(value, "end"):
        return float(value.start), float(value.end)
    return float(value), float(value)


def goal_of(planning_problem, road: Road, network) -> Goal:
    """The :class:`Goal` of a planning problem along ``road`` (its position shapes, or its
    lanelets' polygons, projected onto the road)."""
    states = list(planning_problem.goal.state_list)
    times = [_interval(getattr(s, "time_step", None)) for s in states]
    times = [t for t in times if t is not None]
    start = min((t[0] for t in times), default=-math.inf)
    end = max((t[1] for t in times), default=math.inf)
    velocities = [_interval(getattr(s, "velocity", None)) for s in states]
    if velocities and all(v is not None for v in velocities):
        low, high = max(min(v[0] for v in velocities), 0.0), max(max(v[1] for v in velocities), 0.0)
        velocity = (low, high)
    else:
        velocity = None  # one alternative without an interval takes any speed
    lanelets = getattr(planning_problem.goal, "lanelets_of_goal_position", None) or {}
    stations = []
    for i, state in enumerate(states):
        shape = getattr(state, "position", None)
        points = []
        if shape is not None and hasattr(shape, "shapely_object"):
            import shapely

            points.append(shapely.get_coordinates(_area(shape)))
        for lanelet_id in lanelets.get(i, ()):
            lanelet = network.find_lanelet_by_id(int(lanelet_id))
            if lanelet is not None:
                points.append(np.asarray(lanelet.center_vertices, float))
        if points:
            xy = np.concatenate(points)
            s, _ = road.to_frame(xy[:, 0], xy[:, 1])
            stations.append((float(np.min(s)), float(np.max(s))))
    if len(stations) < len(states) or not stations:
        return Goal(None, None, start, end, velocity)  # an alternative anywhere: no position to reach
    return Goal(min(a for a, _ in stations), max(b for _, b in stations), start, end, velocity)


def _country(scenario):
    from commonroad.scenario.traffic_sign import SupportedTrafficSignCountry

    code = str(getattr(scenario.scenario_id, "country_id", "") or "ZAM").split("-")[-1]
    try:
        return SupportedTrafficSignCountry(code)
    except ValueError:
        return SupportedTrafficSignCountry.ZAMUNDA


def speed_limits(scenario, route: Sequence[int], road: Road) -> tuple[tuple[float, float, float], ...]:
    """(s from, s to, limit [m/s]) of each lanelet of the route that has a speed limit — its
    own, or a lanelet's beside it driving the same way (the lowest) — by commonroad-io's
    ``TrafficSignInterpreter`` (the MAX_SPEED signs of the scenario's country)."""
    from commonroad.scenario.traffic_sign_interpreter import TrafficSignInterpreter

    network = scenario.lanelet_network
    interpreter = TrafficSignInterpreter(_country(scenario), network)
    out = []
    for lanelet_id in route:
        lanelet = network.find_lanelet_by_id(int(lanelet_id))
        section = {int(lanelet_id)}
        for side in ("left", "right"):
            here = lanelet
            while here is not None and getattr(here, f"adj_{side}") is not None \
                    and getattr(here, f"adj_{side}_same_direction"):
                neighbour = getattr(here, f"adj_{side}")
                if neighbour in section:
                    break
                here = network.find_lanelet_by_id(neighbour)  # None: a neighbour the file does not hold
                if here is not None:
                    section.add(int(neighbour))
        limit = interpreter.speed_limit(frozenset(section))
        if limit is not None and math.isfinite(limit) and limit > 0.0:
            centre = np.asarray(lanelet.center_vertices, float)
            s, _ = road.to_frame(centre[[0, -1], 0], centre[[0, -1], 1])
            out.append((float(min(s)), float(max(s)), float(limit)))
    return tuple(out)


class DesiredSpeed:
    """The desired speed of a planning problem on its route, at each step.

    1. The cruise speed: the lowest speed limit of the route's lanelets from the ego to where
       it could slow to that limit at :data:`SPEED_CHANGE` (plus a second of travel); where
       the map has no limit, the faster of the initial speed and the traffic around (the
       median speed of the participants moving the road's way within :data:`TRAFFIC_RANGE`).
    2. A goal with a position and a time window: at least the speed that covers the distance
       to the goal's positions in (1 − :data:`ARRIVAL_MARGIN`) of the time left before the
       window closes; at most the speed that reaches the far end of the positions when the
       window opens (so the ego is still in them then).
    3. The goal's velocity interval (:data:`INTERVAL_MARGIN` inside it) once the goal is
       within the distance the speed change takes at :data:`SPEED_CHANGE` plus a second of
       travel — from the start when the goal has no position.
    4. Never above the speed limit — unless the goal's velocity interval lies above it: a
       task that asks for more than the limit lifts it to the interval's top (less the
       margin) — nor the vehicle's top speed; never below 0.
    """

    def __init__(self, scenario, planning_problem, route: Sequence[int], road: Road, max_speed: float):
        where = f"planning problem {planning_problem.planning_problem_id}: initial state"
        self.initial = max(_field(planning_problem.initial_state, "velocity", where) or 0.0, 0.0)
        self.goal = goal_of(planning_problem, road, scenario.lanelet_network)
        self.limits = speed_limits(scenario, route, road)
        self.road = road
        self.max_speed = float(max_speed)
        self.dt = float(scenario.dt)

    def limit(self, s: float, speed: float) -> float | None:
        """The lowest speed limit from station ``s`` over the distance a driver at ``speed``
        needs to slow to it; None where the map has none."""
        found = None
        for start, end, limit in self.limits:
            reach = speed + max(speed ** 2 - limit ** 2, 0.0) / (2.0 * SPEED_CHANGE)
            if start <= s + reach and end >= s:
                found = limit if found is None else min(found, limit)
        return found

    def traffic(self, s: float, participants: Sequence[Participant]) -> float | None:
        """The median speed of the participants moving the road's way within
        :data:`TRAFFIC_RANGE` of station ``s``; None when there are none."""
        speeds = []
        for p in participants:
            if p.kind in ("static_obstacle", "pedestrian") or p.speed < 0.5:
                continue
            ps, d = self.road.to_frame(p.x, p.y)
            ps, d = float(ps), float(d)
            if abs(ps - s) > TRAFFIC_RANGE or self.road.lane_index(p.x, p.y) is None:
                continue
            along = float(self.road.heading_at(p.x, p.y))
            if abs(math.remainder(p.heading - along, 2 * math.pi)) <= TRAFFIC_HEADING:
                speeds.append(p.speed)
        return float(np.median(speeds)) if speeds else None

    def __call__(self, ego: EgoState, time_step: float, participants: Sequence[Participant] = ()) -> float:
        """The desired speed [m/s] for ``ego`` at ``time_step`` among ``participants``."""
        s = float(self.road.to_frame(ego.x, ego.y)[0])
        v = ego.speed
        limit = self.limit(s, v)
        if limit is not None:
            speed = limit
        else:
            around = self.traffic(s, participants)
            speed = max(self.initial, around if around is not None else 0.0)
        goal = self.goal
        if goal.entry is not None:
            before_end = (goal.end - time_step) * self.dt
            before_start = (goal.start - time_step) * self.dt
            to_entry, to_exit = goal.entry - s, goal.exit - s
            if to_entry > 0.0 and before_end > 0.0:
                speed = max(speed, to_entry / ((1.0 - ARRIVAL_MARGIN) * before_end))
            if before_start > 0.0 and to_exit > 0.0:
                speed = min(speed, to_exit / before_start)
        if goal.velocity is not None:
            low, high = goal.velocity
            margin = INTERVAL_MARGIN * (high - low)
            aim = min(max(speed, low + margin), high - margin)
            change = abs(v ** 2 - aim ** 2) / (2.0 * SPEED_CHANGE) + max(v, aim)
            if goal.entry is None or goal.entry - s <= change:
                speed = aim
        if limit is not None:
            ceiling = limit
            if goal.velocity is not None and goal.velocity[0] > limit:  # a task above the limit (highD's are)
                ceiling = goal.velocity[1] - INTERVAL_MARGIN * (goal.velocity[1] - goal.velocity[0])
            speed = min(speed, ceiling)
        return float(min(max(speed, 0.0), self.max_speed))


__all__ = ["ARRIVAL_MARGIN", "DesiredSpeed", "Goal", "INTERVAL_MARGIN", "SPEED_CHANGE", "TRAFFIC_HEADING",
           "TRAFFIC_RANGE", "goal_of", "speed_limits"]
