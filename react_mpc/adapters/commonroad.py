"""The planner on CommonRoad scenarios (Althoff et al., commonroad.in.tum.de).

``python -m react_mpc.adapters.commonroad [SCENARIO.xml] --out solution.xml`` reads a
CommonRoad scenario file, drives the ego of its planning problem with the REACT planner in
closed loop — the other obstacles on their recorded trajectories, which are also the
planner's predictions — and writes the ego's trajectory as a CommonRoad solution file. It
prints the steps, collisions, whether the goal was reached, the smallest gap, the mean
speed and the REACT levels seen. Without a file it runs a scenario shipped in
``scenarios/commonroad/`` (``--list`` names them). Needs the optional extra,
``pip install "react-mpc[commonroad]"`` (commonroad-io 2026.1 or later: its obstacle shapes
and occupancies).

In Python (your own file in place of the shipped one)::

    from react_mpc.adapters.commonroad import run_scenario, shipped_scenarios, write_solution

    run = run_scenario(shipped_scenarios()["ZAM_ReactCurvedCutIn-1_1_T-1"])  # or "my_scenario.xml"
    print(run)                            # goal reached, collision, min gap, mean speed, levels
    write_solution(run, "solution.xml")   # a KS trajectory, vehicle type BMW_320i, cost WX1

:func:`run_scenario` takes a :class:`~react_mpc.planner.Planner` of your own and a
``planning_problem_id`` when the file holds several. The parts are public too:
:func:`route_of` (the lanelets from the ego's start towards its goal),
:func:`road_from_lanelets` (a :class:`~react_mpc.scene.Road` from a route),
:class:`ObstacleTracks` (participants and predictions at a time step), and
:class:`CommonRoadDriver`, the planner as the ego of your own simulation loop.

**Frames.** CommonRoad and this project share the frame: x, y in metres, orientation
counter-clockwise from x — no conversion. An obstacle's position is where its shape is
placed; a participant is the rectangle enclosing its occupancy at that time step in the
obstacle's own frame (for a ``RectObstacleShape`` the rectangle itself, centred on the
position unless ``origin_x_shift`` moves it; a circle its square; a polygon or a truck with
trailer the box around it), so the participant's position is the shape's centre. The ego's
position is its centre of gravity, as in the planner and in CommonRoad's KS solutions.

**Bodies.** The ego is the planner's vehicle (``models/vehicles.toml``, default the sedan,
4.5 m × 1.8 m), driven by the project's kinematic bicycle; its body is that vehicle's or
the solution's CommonRoad vehicle type's (BMW 320i: 4.508 m × 1.610 m), whichever is the
larger in each dimension, so a run free of collisions here is free of them for a checker
using the vehicle type.

**Obstacles.** Dynamic obstacles with a ``TrajectoryPrediction`` exist from their initial
time step to their last recorded one (CommonRoad's semantics: none before, none after);
one without a prediction exists at its initial time step only; static obstacles always.
Kinds come from :data:`OBSTACLE_KINDS`; static obstacles are ``static_obstacle``. A state's
missing speed, orientation, acceleration or yaw rate is taken from the differences of its
neighbours (accelerations and yaw rates clipped to the scene's bounds). Recorded speeds
down to −:data:`REVERSE_TOLERANCE` m/s are standstill; an obstacle reversing faster becomes
a participant facing the other way at the positive speed (the same rectangle and the same
velocity vector). Obstacles further than :data:`SENSOR_RANGE` from the ego are left out of
the planner's scene (never out of the collision check); set-based predictions are refused;
environment and phantom obstacles are left out.

**Predictions.** The planner gets each participant's recorded motion: its centre, heading
and speed at the next N+1 planner steps (N = ``planner.horizon``), continued at constant
velocity beyond the end of its trajectory.

**Roads.** :func:`route_of` finds the lanelet under the ego's initial position (the one
closest to its orientation when several are) and follows successors towards the goal's
lanelets (the goal positions' lanelets when the goal gives only shapes; the first
successor when it has none), then :data:`LOOKAHEAD` metres beyond. The road's reference
path is the route's centre line (:func:`reference_path`: arcs through points evenly spaced
along its centre vertices, within :data:`PATH_TOLERANCE` of them); its lanes are the route's
lanelet and the lanelets beside it driving the same way. A :class:`~react_mpc.scene.Road`
has a constant number of lanes of constant widths, so: the number of lanes beside the route
must not change up to the goal (beyond it the route stops where it changes); a lane's width
is the median over the route, and a lane whose width strays more than
:data:`WIDTH_TOLERANCE` from it, or whose centre line lies more than
:data:`OFFSET_TOLERANCE` from where the widths put it, is refused with a ``ValueError``
naming the lanelet. Markings: CommonRoad's line markings (dashed kinds → dashed, solid kinds
and solid-dashed → solid, curbs → road edge), the most restrictive along the route; where
a file has none, dashed between the lanes, solid where a lane of the opposite direction
lies beyond, else road edge. Lanes of the opposite direction are not part of the road (the
ego does not plan into them; their traffic is among the participants).

**Time.** The planner steps at ``planner.parameters.dt`` (0.1 s); a scenario's time step
must divide it (0.1 s, 0.05 s, …: the plan's first control is held for the steps between
two plans) and other steps are refused. The loop runs from the planning problem's initial
time step until the goal is reached, a collision, or the end of the goal's time interval.
The desired speed is the initial speed if it lies in the middle half of a goal velocity
interval, else the middle of the first such interval, else the initial speed.

**Solution.** :func:`solution_of` turns a run into a ``commonroad.common.solution.Solution``
with one KS trajectory (``position`` the centre of gravity, ``steering_angle`` the angle in
force, ``velocity`` the rear axle's speed v·cos β, ``orientation`` in (−π, π]); the
planner's bicycle is the KS model with its reference point moved to the centre of gravity,
so the states are consistent with the KS model of the planner's wheelbase.
:func:`write_solution` writes it atomically with ``CommonRoadSolutionWriter``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from .._cli import guard_pipe
from .._files import atomic_path
from .._repr import num as _num, plural as _plural, summary as _summary
from ..lanes import ReferencePath
from ..planner import Plan, Planner
from ..resources import data_dir, load_toml
from ..params import vehicle_parameters
from ..scene import MAX_ACCELERATION, MAX_YAW_RATE, MARKINGS, EgoState, Lane, Participant, Road
from ..sim.geometry import corners
from ..vehicle.plant import Plant

#: Recorded speeds down to minus this [m/s] are standstill (measurement noise around zero).
REVERSE_TOLERANCE = 0.5
#: A lane's width may stray this far from its median along the route [m].
WIDTH_TOLERANCE = 0.5
#: A neighbouring lanelet's centre line may lie this far from where the lane widths put it [m].
OFFSET_TOLERANCE = 0.5
#: The route continues this far beyond the goal's lanelet, while its lanes stay the same [m].
LOOKAHEAD = 150.0
#: The reference path's vertex spacings tried, coarsest first [m]: the first whose path passes
#: within :data:`PATH_TOLERANCE` of every centre vertex of the route is taken.
PATH_SPACINGS = (10.0, 5.0, 2.5, 1.25, 0.625)
#: How far the reference path may pass from the route's centre vertices [m].
PATH_TOLERANCE = 0.05
#: Centre vertices closer than this to the one before are dropped (duplicates at lanelet joints) [m].
MIN_VERTEX_GAP = 0.05
#: Obstacles further than this from the ego [m] are left out of the planner's scene.
SENSOR_RANGE = 200.0
#: Routes of more lanelets than this are refused (a loop, or a map rather than a road).
MAX_ROUTE = 500
#: Without goal lanelets the route follows first successors this far [m] (unless told otherwise).
MAX_ROUTE_LENGTH = 2000.0
#: The participant kind (``models/participants.toml``) of each CommonRoad ``ObstacleType``
#: of a dynamic obstacle (a static obstacle is ``static_obstacle`` whatever its type).
OBSTACLE_KINDS = {
    "car": "car", "taxi": "car", "priorityVehicle": "car", "parkedVehicle": "car", "unknown": "car",
    "truck": "truck", "train": "truck", "bus": "bus", "motorcycle": "motorcycle", "bicycle": "cyclist",
    "pedestrian": "pedestrian", "constructionZone": "static_obstacle", "roadBoundary": "static_obstacle",
    "building": "static_obstacle", "pillar": "static_obstacle", "median_strip": "static_obstacle",
}
#: CommonRoad line markings → this project's (``None``: not given, inferred from the lanes).
LINE_MARKINGS = {
    "dashed": "dashed", "broad_dashed": "dashed", "dashed_dashed": "dashed",
    "solid": "solid", "broad_solid": "solid", "solid_solid": "solid", "solid_dashed": "solid", "dashed_solid": "solid",
    "curb": "road_edge", "lowered_curb": "road_edge", "unknown": None, "no_marking": None,
}
#: The solution's defaults: CommonRoad's vehicle type nearest the sedan, and a cost function.
VEHICLE_TYPE = "BMW_320i"
COST_FUNCTION = "WX1"

_INSTALL = 'needs the commonroad extra: pip install "react-mpc[commonroad]"'


def _require():
    import importlib.util

    try:
        found = importlib.util.find_spec("commonroad") is not None
    except (ImportError, ValueError):
        found = False
    if not found:
        raise ImportError(f"react_mpc.adapters.commonroad {_INSTALL}")
    if importlib.util.find_spec("commonroad.geometry.obstacle_shapes") is None:  # the shapes of 2026.1
        from importlib.metadata import version

        raise ImportError(f"react_mpc.adapters.commonroad needs commonroad-io >= 2026.1 (its obstacle shapes and "
                          f"occupancies), found {version('commonroad-io')}: pip install -U commonroad-io")


# --- reading ------------------------------------------------------------------------------

def shipped_scenarios() -> dict[str, Path]:
    """The scenarios shipped in ``scenarios/commonroad/``: benchmark id → file."""
    folder = data_dir("scenarios") / "commonroad"
    return {path.stem: path for path in sorted(folder.glob("*.xml"))}


def load(path: str | Path):
    """``(scenario, planning_problem_set)`` of a CommonRoad XML file (``CommonRoadFileReader``)."""
    _require()
    from commonroad.common.file_reader import CommonRoadFileReader

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such CommonRoad file")
    try:
        return CommonRoadFileReader(str(path)).open()
    except Exception as error:  # lxml, assertion and key errors of a malformed file
        raise ValueError(f"{path}: not a readable CommonRoad scenario ({type(error).__name__}: {error})") from None


def _exact(value, where: str) -> float:
    """A state value that must be an exact number (not an interval or a shape)."""
    if isinstance(value, (int, float, np.integer, np.floating)) and math.isfinite(float(value)):
        return float(value)
    raise ValueError(f"{where} must be an exact finite number, got {value!r} (uncertain states are not supported)")


def _field(state, name: str, where: str) -> float | None:
    if name not in state.attributes or getattr(state, name) is None:
        return None
    return _exact(getattr(state, name), f"{where}.{name}")


def _position(state, where: str) -> np.ndarray:
    position = getattr(state, "position", None)
    array = np.asarray(position, float) if isinstance(position, (np.ndarray, list, tuple)) else None
    if array is None or array.shape != (2,) or not np.all(np.isfinite(array)):
        raise ValueError(f"{where}.position must be an exact point (x, y), got {position!r}")
    return array


def _kinematics(state, where: str) -> tuple[np.ndarray, float | None, float | None, float | None, float | None]:
    """(position, orientation, signed speed, acceleration, yaw rate) of a state; None where it
    does not say. A point-mass state's velocity and velocity_y are world components."""
    position = _position(state, where)
    velocity, velocity_y = _field(state, "velocity", where), _field(state, "velocity_y", where)
    if "orientation" not in state.attributes and velocity is not None and velocity_y is not None:
        speed = math.hypot(velocity, velocity_y)
        orientation = math.atan2(velocity_y, velocity) if speed > 1e-9 else None
    else:
        orientation = _field(state, "orientation", where)
        speed = velocity if velocity_y is None or velocity is None else math.copysign(math.hypot(velocity, velocity_y),
                                                                                      velocity)
    return position, orientation, speed, _field(state, "acceleration", where), _field(state, "yaw_rate", where)


def _differences(values: np.ndarray, dt: float) -> np.ndarray:
    """Per-row rate of change (forward, the last row backward; zeros for one row)."""
    if len(values) < 2:
        return np.zeros_like(values)
    rate = np.diff(values, axis=0) / dt
    return np.concatenate([rate, rate[-1:]])


# --- obstacles ----------------------------------------------------------------------------

#: Columns of a track's rows.
TRACK = ("x", "y", "heading", "speed", "acceleration", "yaw_rate", "length", "width")


@dataclass(frozen=True)
class Track:
    """One obstacle over the time steps it exists: ``rows`` (n, 8) of :data:`TRACK` (the
    enclosing rectangle's centre, heading and size; speed, acceleration and yaw rate) from
    time step ``first``, and its exact occupancy (a shapely geometry) at each."""

    obstacle_id: int
    kind: str
    first: int
    rows: np.ndarray
    shapes: tuple
    static: bool = False

    def index(self, time_step: int) -> int | None:
        """The row of a time step, None when the obstacle does not exist then."""
        if self.static:
            return 0
        k = time_step - self.first
        return k if 0 <= k < len(self.rows) else None

    def participant(self, time_step: int) -> Participant:
        x, y, heading, speed, acceleration, yaw_rate, length, width = self.rows[self.index(time_step)]
        try:
            return Participant(kind=self.kind, x=x, y=y, heading=heading, speed=speed, acceleration=acceleration,
                               yaw_rate=yaw_rate, length=length, width=width, id=self.obstacle_id)
        except ValueError as error:
            raise ValueError(f"obstacle {self.obstacle_id} at time step {time_step}: {error}") from None

    def prediction(self, time_step: int, horizon: int, stride: int, dt: float) -> np.ndarray:
        """(horizon + 1, 4) x, y, heading, speed every ``stride`` time steps from ``time_step``:
        the recorded states, then constant velocity from the last one."""
        wanted = self.index(time_step) + stride * np.arange(horizon + 1)
        if self.static:
            return np.repeat(self.rows[:1, :4], horizon + 1, axis=0)
        last = len(self.rows) - 1
        out = self.rows[np.minimum(wanted, last), :4].copy()
        beyond = np.maximum(wanted - last, 0) * dt
        out[:, 0] += out[:, 3] * np.cos(out[:, 2]) * beyond
        out[:, 1] += out[:, 3] * np.sin(out[:, 2]) * beyond
        return out


def _area(occupancy):
    """The shapely geometry of a CommonRoad occupancy. A circle's is built here from its
    radius: commonroad-io 2026.1's ``CircleOccupancy.shapely_object`` is a disc of half the
    radius (its own ``contains_point`` and ``enclosing_axis_aligned_rect`` use the radius)."""
    import shapely
    from commonroad.geometry.occupancy.circle_occupancy import CircleOccupancy
    from commonroad.geometry.occupancy.occupancy_group import OccupancyGroup

    if isinstance(occupancy, CircleOccupancy):
        return occupancy.circle_center.buffer(float(occupancy.radius))
    if isinstance(occupancy, OccupancyGroup):
        return shapely.union_all([_area(part) for part in occupancy.occupancies])
    return occupancy.shapely_object


def _body(geometry, position: np.ndarray, heading: float) -> tuple[float, float, float, float]:
    """(centre x, centre y, length, width) of the rectangle along ``heading`` enclosing a
    shapely geometry."""
    import shapely

    points = shapely.get_coordinates(geometry)
    c, s = math.cos(heading), math.sin(heading)
    local = (points - position) @ np.array([[c, -s], [s, c]])  # into the obstacle's frame
    low, high = local.min(axis=0), local.max(axis=0)
    mid = (low + high) / 2
    centre = position + np.array([c * mid[0] - s * mid[1], s * mid[0] + c * mid[1]])
    return float(centre[0]), float(centre[1]), float(high[0] - low[0]), float(high[1] - low[1])


def track_of(obstacle, dt: float) -> Track:
    """The :class:`Track` of a CommonRoad static or dynamic obstacle (see the module docstring)."""
    from commonroad.prediction.prediction import TrajectoryPrediction
    from commonroad.scenario.obstacle import ObstacleRole

    oid = obstacle.obstacle_id
    static = obstacle.obstacle_role == ObstacleRole.STATIC
    if obstacle.obstacle_role not in (ObstacleRole.STATIC, ObstacleRole.DYNAMIC):
        raise ValueError(f"obstacle {oid}: role {obstacle.obstacle_role.value!r} is not supported")
    prediction = getattr(obstacle, "prediction", None)
    if prediction is not None and not isinstance(prediction, TrajectoryPrediction):
        raise ValueError(f"obstacle {oid}: {type(prediction).__name__} is not supported (only TrajectoryPrediction)")
    first = int(obstacle.initial_state.time_step)
    last = first if static or prediction is None else int(prediction.final_time_step)
    kind = "static_obstacle" if static else OBSTACLE_KINDS.get(obstacle.obstacle_type.value)
    if kind is None:
        raise ValueError(f"obstacle {oid}: type {obstacle.obstacle_type.value!r} has no participant kind "
                         f"(OBSTACLE_KINDS)")
    positions, headings, speeds, accelerations, yaw_rates, shapes = [], [], [], [], [], []
    for k in range(first, last + 1):
        where = f"obstacle {oid} at time step {k}"
        state = obstacle.state_at_time(k)
        occupancy = obstacle.occupancy_at_time(k)
        if state is None or occupancy is None:
            raise ValueError(f"{where}: no recorded state (trajectories must be contiguous)")
        position, orientation, speed, acceleration, yaw_rate = _kinematics(state, where)
        positions.append(position)
        headings.append(np.nan if orientation is None else orientation)
        speeds.append(np.nan if speed is None else (0.0 if static else speed))
        accelerations.append(np.nan if acceleration is None else acceleration)
        yaw_rates.append(np.nan if yaw_rate is None else yaw_rate)
        shapes.append(_area(occupancy))
    positions = np.array(positions)
    headings, speeds = np.array(headings), np.array(speeds)
    motion = _differences(positions, dt)  # the velocity from the positions
    travel = np.hypot(motion[:, 0], motion[:, 1])
    if np.isnan(speeds).any():
        speeds = np.where(np.isnan(speeds), travel, speeds)
    if np.isnan(headings).any():  # the direction of motion; standing still, the previous (or next) one
        direction = np.where(travel > 1e-3, np.arctan2(motion[:, 1], motion[:, 0]), np.nan)
        headings = np.where(np.isnan(headings), direction, headings)
        for order in (slice(None), slice(None, None, -1)):
            view = headings[order]
            for i in range(1, len(view)):
                if np.isnan(view[i]):
                    view[i] = view[i - 1]
        headings = np.nan_to_num(headings, nan=0.0)
    headings = np.unwrap(headings)
    accelerations = np.array(accelerations)
    accelerations = np.where(np.isnan(accelerations), _differences(speeds, dt), accelerations)
    yaw_rates = np.array(yaw_rates)
    yaw_rates = np.where(np.isnan(yaw_rates), _differences(headings, dt), yaw_rates)
    reversing = speeds < -REVERSE_TOLERANCE  # the same rectangle facing the other way, moving forward
    headings = np.where(reversing, headings + math.pi, headings)
    accelerations = np.where(reversing, -accelerations, accelerations)
    speeds = np.where(reversing, -speeds, np.maximum(speeds, 0.0))
    rows = np.empty((len(positions), len(TRACK)))
    for i, (position, heading, shape) in enumerate(zip(positions, headings, shapes)):
        rows[i, 0], rows[i, 1], rows[i, 6], rows[i, 7] = _body(shape, position, heading)
    rows[:, 2], rows[:, 3] = np.unwrap(headings), speeds
    rows[:, 4] = np.clip(accelerations, -MAX_ACCELERATION, MAX_ACCELERATION)
    rows[:, 5] = np.clip(yaw_rates, -MAX_YAW_RATE, MAX_YAW_RATE)
    rows.flags.writeable = False
    return Track(oid, kind, first, rows, tuple(shapes), static)


class ObstacleTracks:
    """Every obstacle of a CommonRoad scenario as a :class:`Track`: the participants and the
    planner's predictions at a time step, and the exact occupancies for collision checks."""

    def __init__(self, scenario):
        _require()
        dt = _exact(scenario.dt, "scenario.dt")
        if dt <= 0.0:
            raise ValueError(f"scenario.dt must be > 0, got {dt!r}")
        self.dt = dt
        self.tracks = tuple(track_of(o, dt) for o in [*scenario.static_obstacles, *scenario.dynamic_obstacles])

    def present(self, time_step: int, near: tuple[float, float] | None = None,
                within: float = math.inf) -> list[Track]:
        """The tracks existing at a time step (their centre within ``within`` of ``near``)."""
        out = []
        for track in self.tracks:
            i = track.index(time_step)
            if i is None:
                continue
            if near is not None and math.hypot(track.rows[i, 0] - near[0], track.rows[i, 1] - near[1]) > within:
                continue
            out.append(track)
        return out

    def participants(self, time_step: int, near: tuple[float, float] | None = None,
                     within: float = math.inf) -> list[Participant]:
        """The obstacles at a time step as participants (id: the obstacle id)."""
        return [track.participant(time_step) for track in self.present(time_step, near, within)]

    def predictions(self, time_step: int, horizon: int, stride: int = 1, near: tuple[float, float] | None = None,
                    within: float = math.inf) -> list[np.ndarray]:
        """Per participant of :meth:`participants` (same arguments, same order), its recorded
        motion as the planner's prediction: (horizon + 1, 4) every ``stride`` time steps."""
        return [track.prediction(time_step, horizon, stride, self.dt)
                for track in self.present(time_step, near, within)]

    def occupancies(self, time_step: int) -> list[tuple[int, object]]:
        """(obstacle id, shapely geometry) of every obstacle existing at a time step."""
        return [(track.obstacle_id, track.shapes[track.index(time_step)]) for track in self.present(time_step)]


# --- the road -----------------------------------------------------------------------------

def _lanelet(network, lanelet_id: int):
    found = network.find_lanelet_by_id(lanelet_id)
    if found is None:
        raise ValueError(f"lanelet {lanelet_id}: not in the lanelet network")
    return found


def _beside(network, lanelet, side: str) -> list:
    """The lanelets driving the same way beside ``lanelet`` on ``side`` ("left"/"right"), nearest first."""
    out, here, seen = [], lanelet, {lanelet.lanelet_id}
    while True:
        neighbour = getattr(here, f"adj_{side}")
        if neighbour is None or not getattr(here, f"adj_{side}_same_direction") or neighbour in seen:
            return out
        here = _lanelet(network, neighbour)
        seen.add(neighbour)
        out.append(here)


def _layout(network, lanelet) -> tuple[int, int]:
    return len(_beside(network, lanelet, "right")), len(_beside(network, lanelet, "left"))


def _length(lanelet) -> float:
    return float(np.sum(np.hypot(*np.diff(lanelet.center_vertices, axis=0).T)))


def _start_lanelet(network, position, heading: float) -> int:
    candidates = network.find_lanelet_by_position([np.asarray(position, float)])[0]
    if not candidates:
        raise ValueError(f"initial position ({position[0]:g}, {position[1]:g}) is on no lanelet")

    def misalignment(lanelet_id):
        orientation = _lanelet(network, lanelet_id).orientation_by_position(np.asarray(position, float))
        return abs(math.remainder(orientation - heading, 2 * math.pi))

    return int(min(candidates, key=misalignment))


def _goal_lanelets(network, goal) -> set[int]:
    """The goal's lanelets: as given, or those under the centres of its position shapes."""
    if goal is None:
        return set()
    given = getattr(goal, "lanelets_of_goal_position", None) or {}
    ids = {int(i) for ids in given.values() for i in ids}
    if ids:
        return ids
    for state in goal.state_list:
        position = getattr(state, "position", None)
        if position is not None and hasattr(position, "shapely_object"):
            centre = position.shapely_object.centroid
            ids.update(int(i) for i in network.find_lanelet_by_position([np.array([centre.x, centre.y])])[0])
    return ids


def route_of(network, position, heading: float, goal=None, length: float = MAX_ROUTE_LENGTH) -> tuple[int, ...]:
    """Lanelet ids from the one under ``position`` along successors: the shortest chain to a
    lanelet of the goal (or beside one, same direction) when the goal has lanelets, then up to
    :data:`LOOKAHEAD` m further; else first successors for ``length`` metres — in both cases
    only as long as the lanes beside stay the same."""
    _require()
    start = _start_lanelet(network, position, heading)
    targets = _goal_lanelets(network, goal)
    layout = _layout(network, _lanelet(network, start))
    if targets:
        def reached(lanelet_id):
            lanelet = _lanelet(network, lanelet_id)
            beside = {n.lanelet_id for side in ("left", "right") for n in _beside(network, lanelet, side)}
            return lanelet_id in targets or bool(beside & targets)

        parents, queue, found = {start: None}, [start], None
        while queue and found is None:  # breadth first: the chain of fewest lanelets
            here = queue.pop(0)
            if reached(here):
                found = here
                break
            for successor in _lanelet(network, here).successor:
                if successor not in parents and len(parents) < 100 * MAX_ROUTE:
                    parents[successor] = here
                    queue.append(successor)
        if found is None:
            raise ValueError(f"no chain of successors leads from lanelet {start} (the ego's start) to the goal's "
                             f"lanelets {sorted(targets)}")
        route = [found]
        while parents[route[-1]] is not None:
            route.append(parents[route[-1]])
        route.reverse()
        if len(route) > MAX_ROUTE:
            raise ValueError(f"the route from lanelet {start} to the goal holds {len(route)} lanelets, more than "
                             f"MAX_ROUTE = {MAX_ROUTE}")
        extra, budget = 0.0, LOOKAHEAD
    else:
        route, extra, budget = [start], 0.0, float(length) - _length(_lanelet(network, start))
    while extra < budget and len(route) < MAX_ROUTE:
        successors = [s for s in _lanelet(network, route[-1]).successor if s not in route]
        fitting = [s for s in successors if _layout(network, _lanelet(network, s)) == layout]
        if not fitting:
            break
        route.append(fitting[0])
        extra += _length(_lanelet(network, fitting[0]))
    return tuple(route)


def _marking(lanelet, side: str) -> str | None:
    marking = getattr(lanelet, f"line_marking_{side}_vertices")
    return LINE_MARKINGS.get(getattr(marking, "value", marking))


_STRICTNESS = {"dashed": 0, "solid": 1, "road_edge": 2}


def _strictest(markings, default: str) -> str:
    known = [m for m in markings if m is not None]
    return max(known, key=_STRICTNESS.__getitem__) if known else default


def _centre_line(lanelets) -> np.ndarray:
    """The route's centre vertices, joints' duplicates dropped."""
    points = np.concatenate([np.asarray(lanelet.center_vertices, float) for lanelet in lanelets])
    kept = [points[0]]
    for point in points[1:]:
        if math.hypot(*(point - kept[-1])) >= MIN_VERTEX_GAP:
            kept.append(point)
    return np.array(kept)


def reference_path(points) -> ReferencePath:
    """A smooth :class:`~react_mpc.lanes.ReferencePath` along a sampled centre line (M, 2).

    :meth:`~react_mpc.lanes.ReferencePath.through` keeps a circle's curvature only from evenly
    spaced points (its tangents are the chords of the neighbours), and map vertices seldom
    are: the line through the vertices gives the positions, and the path through points
    evenly spaced along it, at the coarsest of :data:`PATH_SPACINGS` passing within
    :data:`PATH_TOLERANCE` of every vertex, gives the curvature (and few segments: the
    planner's frame queries take a time proportional to them)."""
    points = np.asarray(points, float)
    line = ReferencePath.through(points[[0, -1]])
    if len(points) == 2 or float(np.max(np.abs(line.to_frame(points[:, 0], points[:, 1])[1]))) <= PATH_TOLERANCE:
        return line  # a straight road: one segment, the planner's exact straight-road frame
    dense = ReferencePath.through(points)
    for spacing in PATH_SPACINGS:
        s = np.linspace(0.0, dense.length, max(3, math.ceil(dense.length / spacing) + 1))
        x, y = dense.from_frame(s, np.zeros_like(s))
        path = ReferencePath.through(np.column_stack([x, y]))
        _, d = path.to_frame(points[:, 0], points[:, 1])
        if float(np.max(np.abs(d))) <= PATH_TOLERANCE:
            break
    return path


def road_from_lanelets(network, route: Sequence[int]) -> Road:
    """The :class:`~react_mpc.scene.Road` along a route of lanelet ids (each the successor of
    the one before): the route's centre line as the reference path, the route's lane and the
    same-direction lanes beside it (see the module docstring for the simplifications and
    what is refused)."""
    _require()
    if isinstance(route, (str, bytes)) or not len(route):
        raise ValueError(f"route must be a non-empty sequence of lanelet ids, got {route!r}")
    lanelets = [_lanelet(network, int(i)) for i in route]
    for before, after in zip(lanelets, lanelets[1:]):
        if after.lanelet_id not in before.successor:
            raise ValueError(f"route: lanelet {after.lanelet_id} is not a successor of lanelet {before.lanelet_id}")
    columns = []  # per route lanelet: its lanes right to left
    layout = None
    for lanelet in lanelets:
        right, left = _beside(network, lanelet, "right"), _beside(network, lanelet, "left")
        if layout is None:
            layout = (len(right), len(left))
        elif (len(right), len(left)) != layout:
            raise ValueError(f"lanelet {lanelet.lanelet_id}: {len(right)} lane(s) right and {len(left)} left of the "
                             f"route, but {layout[0]} and {layout[1]} at lanelet {lanelets[0].lanelet_id}: a Road "
                             "keeps one number of lanes")
        columns.append([*reversed(right), lanelet, *left])
    n_right = layout[0]
    count = len(columns[0])
    widths = []
    for j in range(count):
        samples = np.concatenate([np.hypot(*(np.asarray(c[j].left_vertices) - np.asarray(c[j].right_vertices)).T)
                                  for c in columns])
        median = float(np.median(samples))
        worst = int(np.argmax(np.abs(samples - median)))
        if abs(samples[worst] - median) > WIDTH_TOLERANCE:
            offender = next(c[j].lanelet_id for c in columns
                            if np.any(np.abs(np.hypot(*(np.asarray(c[j].left_vertices)
                                                        - np.asarray(c[j].right_vertices)).T) - median)
                                      > WIDTH_TOLERANCE))
            raise ValueError(f"lanelet {offender}: width {samples[worst]:.2f} m strays more than WIDTH_TOLERANCE = "
                             f"{WIDTH_TOLERANCE} m from its lane's median {median:.2f} m along the route")
        widths.append(median)
    try:
        path = reference_path(_centre_line(lanelets))
    except ValueError as error:
        raise ValueError(f"route {list(route)}: its centre line is no path ({error})") from None
    offsets = np.zeros(count)
    for j in range(n_right - 1, -1, -1):
        offsets[j] = offsets[j + 1] - (widths[j] + widths[j + 1]) / 2
    for j in range(n_right + 1, count):
        offsets[j] = offsets[j - 1] + (widths[j - 1] + widths[j]) / 2
    for j in range(count):  # the lanes must lie where their widths put them
        if j == n_right:
            continue
        for column in columns:
            _, d = path.to_frame(*np.asarray(column[j].center_vertices, float).T)
            measured = float(np.median(d))
            if abs(measured - offsets[j]) > OFFSET_TOLERANCE:
                raise ValueError(f"lanelet {column[j].lanelet_id}: its centre line is {measured:.2f} m from the "
                                 f"route's, the lane widths put it at {offsets[j]:.2f} m (OFFSET_TOLERANCE = "
                                 f"{OFFSET_TOLERANCE} m): lanes that do not adjoin cannot be represented")
    inner = [_strictest([m for c in columns for m in (_marking(c[j], "left"), _marking(c[j + 1], "right"))],
                        "dashed") for j in range(count - 1)]
    inner = ["solid" if m == "road_edge" else m for m in inner]  # lanes of one road part: a line, not a curb

    def edge(side: str, lanes) -> str:
        beyond = any(getattr(lane, f"adj_{side}") is not None for lane in lanes)  # the opposite direction
        marking = _strictest([_marking(lane, side) for lane in lanes], "solid" if beyond else "road_edge")
        return "solid" if marking == "dashed" else marking  # no lane of this road lies beyond

    right_edge, left_edge = edge("right", [c[0] for c in columns]), edge("left", [c[-1] for c in columns])
    boundaries = [right_edge, *inner, left_edge]
    assert all(m in MARKINGS for m in boundaries)
    lanes = tuple(Lane(offset=float(offsets[j]), width=widths[j], left=boundaries[j + 1], right=boundaries[j])
                  for j in range(count))
    try:
        return Road(lanes=lanes, path=path)
    except ValueError as error:
        raise ValueError(f"route {list(route)}: {error}") from None


# --- the ego ------------------------------------------------------------------------------

def _vehicle_name(planner: Planner) -> str:
    """The ``models/vehicles.toml`` set of the planner's vehicle ("sedan" for one of its own)."""
    for name in load_toml("models", "vehicles.toml"):
        if vehicle_parameters(name) == planner.vehicle:
            return name
    return "sedan"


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
    within the vehicle's range) and zero steering in force; the body as in the module docstring."""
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
                        acceleration=acceleration, steering=0.0, vehicle=_vehicle_name(planner), length=length,
                        width=width)
    except ValueError as error:
        raise ValueError(f"{where}: {error}") from None


def desired_speed_of(planning_problem) -> float:
    """The desired speed (module docstring, **Time**) of a planning problem [m/s]."""
    where = f"planning problem {planning_problem.planning_problem_id}"
    initial = max(_field(planning_problem.initial_state, "velocity", f"{where}: initial state") or 0.0, 0.0)
    intervals = [(float(s.velocity.start), float(s.velocity.end)) for s in planning_problem.goal.state_list
                 if getattr(s, "velocity", None) is not None]
    for low, high in intervals:
        quarter = (high - low) / 4
        if low + quarter <= initial <= high - quarter:
            return initial
    return max((intervals[0][0] + intervals[0][1]) / 2, 0.0) if intervals else initial


def _goal_end(planning_problem) -> int:
    ends = [s.time_step.end if hasattr(s.time_step, "end") else s.time_step for s in planning_problem.goal.state_list]
    return int(max(ends))


def _stride(planner: Planner, dt: float) -> int:
    ratio = planner.parameters.dt / dt
    stride = round(ratio)
    if stride < 1 or abs(ratio - stride) > 1e-6:
        raise ValueError(f"scenario.dt {dt:g} s must divide the planner's step {planner.parameters.dt:g} s "
                         "(resample the scenario, or plan with a step that is a whole number of its steps)")
    return stride


class CommonRoadDriver:
    """The planner as the ego of a CommonRoad planning problem, for your own loop::

        driver = CommonRoadDriver(Planner(), scenario, planning_problem)
        acceleration, steering = driver.act(ego, time_step)   # ego: an EgoState

    It builds the road once (:func:`route_of`, :func:`road_from_lanelets`) and, at each
    call, the participants and their recorded motion at ``time_step`` (:class:`ObstacleTracks`).
    ``last_plan`` is the plan of the last call."""

    def __init__(self, planner: Planner, scenario, planning_problem, *, desired_speed: float | None = None,
                 sensor_range: float = SENSOR_RANGE):
        _require()
        if not isinstance(planner, Planner):
            raise ValueError(f"planner must be a Planner, got {planner!r}")
        self.planner = planner
        self.traffic = ObstacleTracks(scenario)
        self.stride = _stride(planner, self.traffic.dt)
        state = planning_problem.initial_state
        where = f"planning problem {planning_problem.planning_problem_id}: initial state"
        heading = _field(state, "orientation", where)
        speed = max(_field(state, "velocity", where) or 0.0, 0.0)
        reach = LOOKAHEAD + max(speed, planner.vehicle.max_speed / 2) * self.traffic.dt * max(
            _goal_end(planning_problem) - int(state.time_step), 0)  # how far the ego can get without a goal lanelet
        self.route = route_of(scenario.lanelet_network, _position(state, where), heading or 0.0, planning_problem.goal,
                              length=reach)
        self.road = road_from_lanelets(scenario.lanelet_network, self.route)
        self.desired_speed = desired_speed_of(planning_problem) if desired_speed is None else desired_speed
        number = (int, float, np.integer, np.floating)
        if isinstance(self.desired_speed, bool) or not isinstance(self.desired_speed, number) \
                or not 0.0 <= self.desired_speed < math.inf:
            raise ValueError(f"desired_speed must be a finite speed >= 0 [m/s], got {self.desired_speed!r}")
        if isinstance(sensor_range, bool) or not isinstance(sensor_range, number) or not sensor_range > 0.0:
            raise ValueError(f"sensor_range must be > 0 [m] (inf: every obstacle), got {sensor_range!r}")
        self.sensor_range = float(sensor_range)
        self.last_plan: Plan | None = None

    def reset(self) -> None:
        self.planner.reset()
        self.last_plan = None

    def act(self, ego: EgoState, time_step: int) -> tuple[float, float]:
        """The plan's first control (acceleration [m/s²], steering angle [rad]) at a time step."""
        near = (ego.x, ego.y)
        others = self.traffic.participants(time_step, near, self.sensor_range)
        predictions = self.traffic.predictions(time_step, self.planner.horizon, self.stride, near, self.sensor_range)
        plan = self.planner.step(ego, others, self.road, desired_speed=self.desired_speed, predictions=predictions)
        self.last_plan = plan
        return float(plan.controls[0][0]), float(plan.controls[0][1])


# --- the closed loop ----------------------------------------------------------------------

@dataclass(frozen=True)
class CommonRoadRun:
    """One closed-loop run of a planning problem. ``time_steps`` (T,) and ``states`` (T, 4):
    x, y, heading, speed of the ego's centre of gravity at each (row 0 the initial state);
    ``steering`` (T,) the steering angle in force at each; ``controls`` (T − 1, 2) the
    acceleration and steering applied over each step; ``plans`` the planner's plans."""

    scenario_id: str
    scenario_version: str
    planning_problem_id: int
    dt: float
    time_steps: np.ndarray
    states: np.ndarray
    steering: np.ndarray
    controls: np.ndarray
    plans: tuple
    route: tuple[int, ...]
    road: Road
    desired_speed: float
    goal_reached: bool
    goal_time_step: int | None
    collision: int | None  # the obstacle id hit
    collision_time_step: int | None
    min_gap: float  # smallest distance between the ego's body and an obstacle's occupancy [m] (inf: none)
    end_time_step: int  # the end of the goal's time interval (the last time step the run may reach)
    ego_size: tuple[float, float]
    wheelbase: float
    lr: float
    computation_time: float  # the planner's time over the run [s]

    @property
    def steps(self) -> int:
        return len(self.time_steps) - 1

    @property
    def mean_speed(self) -> float:
        return float(np.mean(self.states[:, 3]))

    @property
    def levels(self) -> tuple[int, ...]:
        """The REACT warning level of each plan."""
        return tuple(int(plan.level) for plan in self.plans)

    @_summary
    def __repr__(self) -> str:
        goal = f"goal reached at time step {self.goal_time_step}" if self.goal_reached else "goal not reached"
        hit = "no collision" if self.collision is None else \
            f"collision with obstacle {self.collision} at time step {self.collision_time_step}"
        return (f"CommonRoadRun({self.scenario_id!r}, planning problem {self.planning_problem_id}, "
                f"{_plural(self.steps, 'step')} × {_num(self.dt, 'g')} s,\n  {goal}, {hit}, min gap "
                f"{_num(self.min_gap, '.2f')} m, mean speed {_num(self.mean_speed, '.1f')} m/s, levels "
                f"{_level_changes(self.levels)})")


def _level_changes(levels: Sequence[int]) -> str:
    """"0→1→0": the levels with repeats removed."""
    changes = [level for i, level in enumerate(levels) if i == 0 or level != levels[i - 1]]
    shown = "→".join(str(level) for level in changes[:16])
    return (shown + f"→… ({len(changes) - 16} more)" if len(changes) > 16 else shown) or "none"


def _planning_problem(problems, planning_problem_id: int | None):
    found = problems.planning_problem_dict
    if planning_problem_id is not None:
        if planning_problem_id not in found:
            raise ValueError(f"planning_problem_id {planning_problem_id!r}: not in the file (it has "
                             f"{sorted(found) or 'none'})")
        return found[planning_problem_id]
    if len(found) != 1:
        raise ValueError(f"the file has {len(found)} planning problems {sorted(found)}: choose one with "
                         "planning_problem_id" if found else "the file has no planning problem")
    return next(iter(found.values()))


def _ks_state(time_step: int, state, steering: float, lr: float, wheelbase: float):
    """CommonRoad's KS state of the bicycle's (x, y, heading, speed) at its centre of gravity
    with ``steering`` in force: the position as it is, the rear axle's speed v·cos β."""
    from commonroad.scenario.state import KSState

    beta = math.atan(lr / wheelbase * math.tan(steering))
    return KSState(time_step=int(time_step), position=np.array([float(state[0]), float(state[1])]),
                   steering_angle=float(steering), velocity=float(state[3] * math.cos(beta)),
                   orientation=float(math.remainder(float(state[2]), 2 * math.pi)))


def run_scenario(source, planner: Planner | None = None, *, planning_problem_id: int | None = None,
                 desired_speed: float | None = None, max_steps: int | None = None, vehicle_type=VEHICLE_TYPE,
                 sensor_range: float = SENSOR_RANGE,
                 progress: Callable[[int, int], None] | None = None) -> CommonRoadRun:
    """Drive a planning problem of ``source`` (a CommonRoad file, or ``(scenario,
    planning_problem_set)``) with ``planner`` (default ``Planner()``) in closed loop: the
    ego a kinematic bicycle stepping every ``scenario.dt`` under the plan's first control
    (a plan every planner step), the obstacles on their recorded trajectories. Ends when the
    goal is reached, at a collision (exact overlap of the ego's rectangle and an obstacle's
    occupancy), at the end of the goal's time interval or after ``max_steps`` steps."""
    _require()
    import shapely

    scenario, problems = load(source) if isinstance(source, (str, Path)) else source
    problem = _planning_problem(problems, planning_problem_id)
    planner = Planner() if planner is None else planner
    driver = CommonRoadDriver(planner, scenario, problem, desired_speed=desired_speed, sensor_range=sensor_range)
    driver.reset()
    ego = initial_ego(problem, planner, vehicle_type)
    traffic, stride, dt = driver.traffic, driver.stride, driver.traffic.dt
    vehicle = planner.vehicle
    if max_steps is not None and (isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer))
                                  or max_steps < 1):
        raise ValueError(f"max_steps must be a whole number >= 1, got {max_steps!r}")
    first = int(problem.initial_state.time_step)
    end = _goal_end(problem)
    last = end if max_steps is None else min(end, first + int(max_steps))
    total = max(last - first, 0)

    def ks_state(k: int, state, steering: float):
        return _ks_state(k, state, steering, vehicle.lr, vehicle.wheelbase)

    def check(k: int, state) -> tuple[int | None, float]:
        box = shapely.Polygon(corners(state[0], state[1], state[2], ego.length, ego.width))
        hit, gap = None, math.inf
        for obstacle_id, shape in traffic.occupancies(k):
            distance = float(box.distance(shape))
            if hit is None and box.intersects(shape):
                hit, distance = obstacle_id, 0.0
            gap = min(gap, distance)
        return hit, gap

    state = np.array([ego.x, ego.y, ego.heading, ego.speed])
    applied = np.array([ego.acceleration, 0.0])
    plant = Plant(vehicle, dt, applied)
    times, states, steering, controls, plans = [first], [state], [0.0], [], []
    hit, min_gap = check(first, state)
    reached = bool(problem.goal.is_reached(ks_state(first, state, 0.0)))
    goal_step = first if reached else None
    hit_step = first if hit is not None else None
    computing = 0.0
    k = first
    while k < last and hit is None and not reached:
        if (k - first) % stride == 0:
            now = dataclasses.replace(ego, x=float(state[0]), y=float(state[1]), heading=float(state[2]),
                                      speed=float(state[3]), acceleration=float(applied[0]),
                                      steering=float(applied[1]))
            started = time.perf_counter()
            wanted = driver.act(now, k)
            computing += time.perf_counter() - started
            plans.append(driver.last_plan)
            # held until the next plan: the rate limits reach over the planner's step
            plant.command(wanted, hold=planner.parameters.dt)
        applied = plant.applied
        state = plant.step(state)
        k += 1
        times.append(k)
        states.append(state)
        steering.append(float(applied[1]))
        controls.append(applied.tolist())
        hit, gap = check(k, state)
        min_gap = min(min_gap, gap)
        hit_step = k if hit is not None else None
        if problem.goal.is_reached(ks_state(k, state, applied[1])):
            reached, goal_step = True, k
        if progress is not None:
            progress(k - first, total)
    length, width = ego.length, ego.width
    return CommonRoadRun(scenario_id=str(scenario.scenario_id),
                         scenario_version=str(getattr(scenario.scenario_id, "scenario_version", None) or "2020a"),
                         planning_problem_id=int(problem.planning_problem_id),
                         dt=dt, time_steps=np.array(times), states=np.array(states), steering=np.array(steering),
                         controls=np.array(controls).reshape(-1, 2), plans=tuple(plans), route=driver.route,
                         road=driver.road, desired_speed=float(driver.desired_speed), goal_reached=reached,
                         goal_time_step=goal_step, collision=hit, collision_time_step=hit_step, min_gap=min_gap,
                         end_time_step=end, ego_size=(length, width), wheelbase=vehicle.wheelbase, lr=vehicle.lr,
                         computation_time=computing)


# --- the solution -------------------------------------------------------------------------

def solution_of(run: CommonRoadRun, vehicle_type=VEHICLE_TYPE, cost_function: str = COST_FUNCTION):
    """The run as a CommonRoad ``Solution``: one KS trajectory (module docstring, **Solution**)."""
    _require()
    from datetime import datetime

    from commonroad.common.solution import CostFunction, PlanningProblemSolution, Solution, VehicleModel
    from commonroad.scenario.scenario import ScenarioID
    from commonroad.scenario.trajectory import Trajectory

    if not isinstance(run, CommonRoadRun):
        raise ValueError(f"run must be a CommonRoadRun, got {run!r}")
    try:
        cost = cost_function if isinstance(cost_function, CostFunction) else CostFunction[cost_function]
    except KeyError:
        raise ValueError(f"cost_function must be one of {', '.join(c.name for c in CostFunction)}, "
                         f"got {cost_function!r}") from None
    states = [_ks_state(k, state, delta, run.lr, run.wheelbase)
              for k, state, delta in zip(run.time_steps, run.states, run.steering)]
    trajectory = Trajectory(initial_time_step=int(run.time_steps[0]), state_list=states)
    solution = PlanningProblemSolution(run.planning_problem_id, VehicleModel.KS, _vehicle_type(vehicle_type), cost,
                                       trajectory)
    scenario_id = ScenarioID.from_benchmark_id(run.scenario_id, run.scenario_version)
    return Solution(scenario_id, [solution], date=datetime.now().replace(microsecond=0),
                    computation_time=run.computation_time if run.computation_time > 0 else None)


def write_solution(run: CommonRoadRun, path: str | Path, vehicle_type=VEHICLE_TYPE,
                   cost_function: str = COST_FUNCTION) -> Path:
    """Write the run's :func:`solution_of` to ``path`` (XML, ``CommonRoadSolutionWriter``),
    atomically: the file appears whole or not at all."""
    from commonroad.common.solution import CommonRoadSolutionWriter

    text = CommonRoadSolutionWriter(solution_of(run, vehicle_type, cost_function)).dump(pretty=True)
    path = Path(path)
    with atomic_path(path) as temporary:
        temporary.write_text(text, encoding="utf-8")
    return path


# --- the command line ---------------------------------------------------------------------

DEFAULT_SCENARIO = "ZAM_ReactCurvedCutIn-1_1_T-1"


def _report(run: CommonRoadRun, path: Path | None, benchmark_id: str | None) -> list[str]:
    """The runner's lines: the road, then one line per outcome."""
    road = run.road
    widths = " / ".join(f"{w:.2f}" for w in sorted({round(lane.width, 2) for lane in road.lanes}))
    shape = "straight" if road.is_straight else f"curved (radius down to {1 / road.reference.max_curvature():.0f} m)"
    statuses: dict[str, int] = {}
    for plan in run.plans:
        statuses[plan.status] = statuses.get(plan.status, 0) + 1
    plans = ", ".join(f"{n} {status}" for status, n in sorted(statuses.items(), key=lambda item: -item[1]))
    first = int(run.time_steps[0])
    if run.goal_reached:
        goal = f"yes, at time step {run.goal_time_step} ({(run.goal_time_step - first) * run.dt:.1f} s)"
    else:
        goal = f"no (by time step {int(run.time_steps[-1])}; the goal's time interval ends at {run.end_time_step})"
    lines = [
        f"{run.scenario_id}, planning problem {run.planning_problem_id}: route {' → '.join(map(str, run.route))}, "
        f"{_plural(len(road.lanes), 'lane')} of {widths} m, {shape}",
        f"steps: {run.steps} × {run.dt:g} s = {run.steps * run.dt:.1f} s, {_plural(len(run.plans), 'plan')} "
        f"({plans or 'none'})",
        "collisions: " + ("none" if run.collision is None else
                          f"obstacle {run.collision} at time step {run.collision_time_step}"),
        f"goal reached: {goal}",
        "min gap: " + ("— (no obstacle)" if not math.isfinite(run.min_gap) else f"{run.min_gap:.2f} m"),
        f"mean speed: {run.mean_speed:.1f} m/s (desired {run.desired_speed:.1f} m/s)",
        f"REACT levels seen: {', '.join(map(str, sorted(set(run.levels)))) or 'none'} "
        f"({_level_changes(run.levels)})",
    ]
    if path is not None:
        lines.append(f"solution file written: {path} ({benchmark_id})")
    return lines


@guard_pipe
def main(argv: list[str] | None = None) -> int:
    from .._cli import Parser, Progress, add_verbose, add_version, configure_logging, fail

    parser = Parser(prog="python -m react_mpc.adapters.commonroad",
                    description="The REACT planner as the ego of a CommonRoad planning problem, in closed loop with "
                                "the recorded obstacles; writes the ego's trajectory as a CommonRoad solution.")
    add_version(parser)
    add_verbose(parser)
    parser.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO,
                        help=f"a CommonRoad XML file, or a shipped scenario (see --list; default {DEFAULT_SCENARIO})")
    parser.add_argument("--list", action="store_true", help="list the shipped scenarios and exit")
    parser.add_argument("--out", type=Path, default=None, metavar="FILE",
                        help="the solution file (default solution_<benchmark id>.xml in the current folder)")
    parser.add_argument("--no-solution", action="store_true", help="write no solution file")
    parser.add_argument("--planning-problem", type=int, default=None, metavar="ID",
                        help="the planning problem's id (needed when the file holds several)")
    parser.add_argument("--vehicle-type", default=VEHICLE_TYPE, metavar="TYPE",
                        help=f"the solution's CommonRoad vehicle type (default {VEHICLE_TYPE})")
    parser.add_argument("--cost-function", default=COST_FUNCTION, metavar="ID",
                        help=f"the solution's cost function (default {COST_FUNCTION})")
    parser.add_argument("--max-steps", type=int, default=None, metavar="N", help="stop after this many time steps")
    parser.add_argument("--quiet", action="store_true", help="no progress display")
    args = parser.parse_args(argv)
    configure_logging(args.verbose)
    try:
        _require()
    except ImportError:
        fail(parser, _INSTALL)
    shipped = shipped_scenarios()
    if args.list:
        for name, path in shipped.items():
            print(f"{name:<32} {path}")
        return 0
    if args.max_steps is not None and args.max_steps < 1:
        fail(parser, f"--max-steps must be >= 1, got {args.max_steps}")
    source = shipped.get(args.scenario, Path(args.scenario))
    if not source.is_file():
        fail(parser, f"{args.scenario}: no such file, nor a shipped scenario (see --list)")
    try:
        _vehicle_type(args.vehicle_type)
        from commonroad.common.solution import CostFunction

        if args.cost_function not in CostFunction.__members__:
            raise ValueError(f"--cost-function must be one of {', '.join(CostFunction.__members__)}, "
                             f"got {args.cost_function!r}")
    except ValueError as error:
        fail(parser, str(error))
    if args.out is not None and args.out.is_dir():
        fail(parser, f"--out {args.out}: is a folder; give the solution file's path")
    try:
        scenario, problems = load(source)
    except ValueError as error:  # names the file
        fail(parser, str(error))
    try:
        with Progress(source.stem, quiet=args.quiet) as progress:
            run = run_scenario((scenario, problems), planning_problem_id=args.planning_problem,
                               max_steps=args.max_steps, vehicle_type=args.vehicle_type, progress=progress)
    except ValueError as error:
        fail(parser, f"{source}: {error}")
    path, benchmark = None, None
    if not args.no_solution:
        solution = solution_of(run, args.vehicle_type, args.cost_function)
        benchmark = solution.benchmark_id
        path = args.out if args.out is not None else Path(f"solution_{benchmark}.xml")  # CommonRoad's naming
        try:
            write_solution(run, path, args.vehicle_type, args.cost_function)
        except OSError as error:
            fail(parser, f"--out {path}: cannot write ({error.strerror or error})")
    print("\n".join(_report(run, path, benchmark)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
