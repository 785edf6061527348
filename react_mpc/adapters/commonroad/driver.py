"""The ego of a planning problem: its initial state, body and desired speed, and
:class:`CommonRoadDriver`, the planner as the ego of a loop."""

from __future__ import annotations

import logging
import math

import numpy as np

from ...planner import Plan, Planner
from ...scene import EgoState
from .obstacles import ObstacleTracks
from .reading import REVERSE_TOLERANCE, _field, _position, _require
from .road import LOOKAHEAD, road_from_lanelets, route_of
from .speed import DesiredSpeed

_log = logging.getLogger(__name__)

#: Obstacles further than this from the ego [m] are left out of the planner's scene.
SENSOR_RANGE = 200.0
#: An obstacle whose occupancy at the start covers more than this share of the ego's body, facing
#: within :data:`OWN_RECORDING_HEADING` of the ego's heading, is the ego's own recording (files of
#: criticality data sets keep it among the obstacles) and is left out.
OWN_RECORDING_SHARE = 0.5
OWN_RECORDING_HEADING = math.radians(30.0)
#: Without a goal state the ego drives the route at least this long [s] (or while obstacles are recorded).
NO_GOAL_DURATION = 20.0
#: The solution's CommonRoad vehicle type by default: the one nearest the sedan.
VEHICLE_TYPE = "BMW_320i"


def _vehicle_type(name: str):
    from commonroad.common.solution import VehicleType

    if isinstance(name, VehicleType):
        return name
    try:
        return VehicleType[name]
    except KeyError:
        raise ValueError(f"vehicle_type must be one of {', '.join(t.name for t in VehicleType)}, "
                         f"got {name!r}") from None


def _body_of(planner: Planner, vehicle_type) -> tuple[float, float]:
    from commonroad.common.solution import vehicle_parameters as cr_parameters

    cr = cr_parameters[_vehicle_type(vehicle_type)]
    return max(planner.vehicle.length, float(cr.l)), max(planner.vehicle.width, float(cr.w))


def initial_ego(planning_problem, planner: Planner, vehicle_type=VEHICLE_TYPE) -> EgoState:
    """The planner's ego at a planning problem's initial state: its acceleration (if given,
    within the vehicle's range) and zero steering in force; the body as in the package docstring."""
    state = planning_problem.initial_state
    where = f"planning problem {planning_problem.planning_problem_id}: initial state"
    position = _position(state, where)
    orientation, speed = _field(state, "orientation", where), _field(state, "velocity", where)
    if orientation is None or speed is None:
        raise ValueError(f"{where} needs an orientation and a velocity, got {state!r}")
    if speed < -REVERSE_TOLERANCE:
        raise ValueError(f"{where}: velocity {speed:g} m/s is reversing, which the planner does not model")
    length, width = _body_of(planner, vehicle_type)
    v = planner.vehicle
    acceleration = float(np.clip(_field(state, "acceleration", where) or 0.0, -v.max_brake, v.max_accel))
    try:
        return EgoState(x=float(position[0]), y=float(position[1]), heading=orientation, speed=max(speed, 0.0),
                        acceleration=acceleration, steering=0.0, vehicle=planner.vehicle_name or "sedan", length=length,
                        width=width)
    except ValueError as error:
        raise ValueError(f"{where}: {error}") from None


def own_recordings(traffic: ObstacleTracks, ego: EgoState, time_step: int) -> tuple[int, ...]:
    """The obstacles that are the ego itself at ``time_step``: present then, covering more than
    :data:`OWN_RECORDING_SHARE` of its body and heading its way (no other road user can, short
    of a collision before the start)."""
    import shapely

    from ...sim.geometry import corners

    body = shapely.Polygon(corners(ego.x, ego.y, ego.heading, ego.length, ego.width))
    found = []
    for track in traffic.present(time_step):
        heading = track.row(time_step)[2]
        shape = track.shapes[track.index(time_step)]
        if abs(math.remainder(heading - ego.heading, 2 * math.pi)) <= OWN_RECORDING_HEADING and \
                body.intersection(shape).area > OWN_RECORDING_SHARE * body.area:
            found.append(track.obstacle_id)
    return tuple(found)


def _goal_end(planning_problem, traffic: ObstacleTracks) -> int:
    """The last time step a run may reach: the end of the goal's time interval; without a goal
    state (drive the route), the last recorded obstacle state or :data:`NO_GOAL_DURATION`
    after the start, whichever is later."""
    ends = [s.time_step.end if hasattr(s.time_step, "end") else s.time_step for s in planning_problem.goal.state_list
            if getattr(s, "time_step", None) is not None]
    if ends:
        return int(max(ends))
    first = int(planning_problem.initial_state.time_step)
    recorded = [track.first + len(track.rows) - 1 for track in traffic.tracks if not track.static]
    return max([first + math.ceil(NO_GOAL_DURATION / traffic.dt - 1e-9), *recorded])


def _stride(planner: Planner, dt: float) -> float:
    """The planner's step in the scenario's time steps: whole (0.1 s over 0.1 s, 0.05 s) or
    not (0.04 s: 2.5; 0.25 s: 0.4) — the loop plans at the first time it reaches at or after
    each of the planner's instants, and the predictions are sampled at the planner's step
    (package docstring, **Time**)."""
    ratio = planner.parameters.dt / dt
    whole = round(ratio)
    return float(whole) if whole >= 1 and abs(ratio - whole) <= 1e-6 else float(ratio)


class _Held:
    """A desired speed given by the caller, held at every step (a class, not a lambda: the
    driver pickles)."""

    def __init__(self, speed: float):
        self.speed = speed

    def __call__(self, ego, time_step, participants=()) -> float:
        return self.speed


class CommonRoadDriver:
    """The planner as the ego of a CommonRoad planning problem, for your own loop::

        driver = CommonRoadDriver(Planner(), scenario, planning_problem)
        acceleration, steering = driver.act(ego, time_step)   # ego: an EgoState

    It builds the road once (:func:`route_of`, :func:`road_from_lanelets`) and, at each
    call, the participants and their recorded motion at ``time_step`` (:class:`ObstacleTracks`).
    ``last_plan`` is the plan of the last call."""

    def __init__(self, planner: Planner, scenario, planning_problem, *, desired_speed: float | None = None,
                 sensor_range: float = SENSOR_RANGE, vehicle_type=VEHICLE_TYPE):
        _require()
        if not isinstance(planner, Planner):
            raise ValueError(f"planner must be a Planner, got {planner!r}")
        self.planner = planner
        traffic = ObstacleTracks(scenario)
        start = int(planning_problem.initial_state.time_step)
        self.left_out = own_recordings(traffic, initial_ego(planning_problem, planner, vehicle_type), start)
        if self.left_out:
            _log.warning("obstacle%s %s left out: the ego's own recording (covers the ego at time step %d)",
                         "s" if len(self.left_out) > 1 else "", ", ".join(map(str, self.left_out)), start)
        self.traffic = traffic.without(self.left_out)
        self.stride = _stride(planner, self.traffic.dt)
        state = planning_problem.initial_state
        where = f"planning problem {planning_problem.planning_problem_id}: initial state"
        heading = _field(state, "orientation", where)
        speed = max(_field(state, "velocity", where) or 0.0, 0.0)
        # how far the ego can get without a goal lanelet
        reach = LOOKAHEAD + max(speed, planner.vehicle.max_speed / 2) * self.traffic.dt * max(
            _goal_end(planning_problem, self.traffic) - int(state.time_step), 0)
        self.route = route_of(scenario.lanelet_network, _position(state, where), heading or 0.0, planning_problem.goal,
                              length=reach)
        self.road = road_from_lanelets(scenario.lanelet_network, self.route)
        number = (int, float, np.integer, np.floating)
        if desired_speed is not None and (isinstance(desired_speed, bool) or not isinstance(desired_speed, number)
                                          or not 0.0 <= desired_speed < math.inf):
            raise ValueError(f"desired_speed must be a finite speed >= 0 [m/s], got {desired_speed!r}")
        #: the desired speed at each step: the given one, or the route's and the goal's (DesiredSpeed)
        self.desired = DesiredSpeed(scenario, planning_problem, self.route, self.road, planner.vehicle.max_speed) \
            if desired_speed is None else _Held(float(desired_speed))
        #: the last plan's desired speed (before the first, the start's)
        self.desired_speed = self.desired(initial_ego(planning_problem, planner, vehicle_type), start, [])
        if isinstance(sensor_range, bool) or not isinstance(sensor_range, number) or not sensor_range > 0.0:
            raise ValueError(f"sensor_range must be > 0 [m] (inf: every obstacle), got {sensor_range!r}")
        self.sensor_range = float(sensor_range)
        self.last_plan: Plan | None = None

    def reset(self) -> None:
        self.planner.reset()
        self.last_plan = None

    def act(self, ego: EgoState, time_step: float) -> tuple[float, float]:
        """The plan's first control (acceleration [m/s²], steering angle [rad]) at a time step
        (fractional between two of the scenario's: the obstacles linear in time between them)."""
        near = (ego.x, ego.y)
        others = self.traffic.participants(time_step, near, self.sensor_range)
        predictions = self.traffic.predictions(time_step, self.planner.horizon, self.stride, near, self.sensor_range)
        self.desired_speed = self.desired(ego, time_step, others)
        plan = self.planner.step(ego, others, self.road, desired_speed=self.desired_speed, predictions=predictions)
        self.last_plan = plan
        return float(plan.controls[0][0]), float(plan.controls[0][1])
