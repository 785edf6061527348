"""A CommonRoad scenario's obstacles as tracks: the participants, the planner's predictions
and the exact occupancies at a time step."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...scene import MAX_ACCELERATION, MAX_YAW_RATE, Participant
from .reading import REVERSE_TOLERANCE, _differences, _exact, _kinematics, _require

#: The participant kind (``models/participants.toml``) of each CommonRoad ``ObstacleType``
#: of a dynamic obstacle (a static obstacle is ``static_obstacle`` whatever its type).
OBSTACLE_KINDS = {
    "car": "car", "taxi": "car", "priorityVehicle": "car", "parkedVehicle": "car", "unknown": "car",
    "truck": "truck", "train": "truck", "bus": "bus", "motorcycle": "motorcycle", "bicycle": "cyclist",
    "pedestrian": "pedestrian", "constructionZone": "static_obstacle", "roadBoundary": "static_obstacle",
    "building": "static_obstacle", "pillar": "static_obstacle", "median_strip": "static_obstacle",
}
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

    def exists(self, time_step: float) -> bool:
        """Whether the obstacle exists at a (possibly fractional) time step: between its first
        and its last recorded one."""
        return self.static or 0.0 <= time_step - self.first <= len(self.rows) - 1 + 1e-9

    def _between(self, offsets: np.ndarray) -> np.ndarray:
        """Rows at (possibly fractional) offsets from ``first``, clipped to the recorded ones:
        linear in time between the two recorded around each (headings are unwrapped)."""
        last = len(self.rows) - 1
        inside = np.clip(offsets, 0.0, last)
        low = np.minimum(np.floor(inside + 1e-9).astype(int), last)
        w = np.clip(inside - low, 0.0, 1.0)[:, None]
        return (1.0 - w) * self.rows[low] + w * self.rows[np.minimum(low + 1, last)]

    def row(self, time_step: float) -> np.ndarray:
        """The track's row at a (possibly fractional) time step the obstacle exists at: the
        recorded one, or linear in time between the two recorded around it."""
        return self.rows[0] if self.static else self._between(np.array([time_step - self.first]))[0]

    def participant(self, time_step: float) -> Participant:
        x, y, heading, speed, acceleration, yaw_rate, length, width = self.row(time_step)
        try:
            return Participant(kind=self.kind, x=x, y=y, heading=heading, speed=speed, acceleration=acceleration,
                               yaw_rate=yaw_rate, length=length, width=width, id=self.obstacle_id)
        except ValueError as error:
            raise ValueError(f"obstacle {self.obstacle_id} at time step {time_step:g}: {error}") from None

    def prediction(self, time_step: float, horizon: int, stride: float, dt: float) -> np.ndarray:
        """(horizon + 1, 4) x, y, heading, speed every ``stride`` time steps (a whole or a
        fractional number: the planner's step over the scenario's) from ``time_step``: the
        recorded states (linear in time between two), then constant velocity from the last one."""
        if self.static:
            return np.repeat(self.rows[:1, :4], horizon + 1, axis=0)
        wanted = time_step - self.first + stride * np.arange(horizon + 1)
        out = self._between(wanted)[:, :4]
        beyond = np.maximum(wanted - (len(self.rows) - 1), 0.0) * dt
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
    """The :class:`Track` of a CommonRoad static or dynamic obstacle (see the package docstring)."""
    from commonroad.prediction.prediction import SetBasedPrediction, TrajectoryPrediction
    from commonroad.scenario.obstacle import ObstacleRole

    oid = obstacle.obstacle_id
    static = obstacle.obstacle_role == ObstacleRole.STATIC
    if obstacle.obstacle_role not in (ObstacleRole.STATIC, ObstacleRole.DYNAMIC):
        raise ValueError(f"obstacle {oid}: role {obstacle.obstacle_role.value!r} is not supported")
    prediction = getattr(obstacle, "prediction", None)
    set_based = isinstance(prediction, SetBasedPrediction)
    if prediction is not None and not (set_based or isinstance(prediction, TrajectoryPrediction)):
        raise ValueError(f"obstacle {oid}: {type(prediction).__name__} is not supported (only TrajectoryPrediction "
                         "and SetBasedPrediction)")
    first = int(obstacle.initial_state.time_step)
    last = first if static or prediction is None else int(prediction.final_time_step)
    kind = "static_obstacle" if static else OBSTACLE_KINDS.get(obstacle.obstacle_type.value)
    if kind is None:
        raise ValueError(f"obstacle {oid}: type {obstacle.obstacle_type.value!r} has no participant kind "
                         f"(OBSTACLE_KINDS)")
    positions, headings, speeds, accelerations, yaw_rates, shapes = [], [], [], [], [], []
    for k in range(first, last + 1):
        where = f"obstacle {oid} at time step {k}"
        occupancy = obstacle.occupancy_at_time(k)
        # a set-based prediction has occupancies only: its centre, and the motion from its centres
        state = obstacle.state_at_time(k) if not (set_based and k > first) else None
        if occupancy is None or (state is None and not set_based):
            raise ValueError(f"{where}: no recorded state (trajectories must be contiguous)")
        if state is None:
            centre = _area(occupancy).centroid
            position = np.array([centre.x, centre.y])
            orientation = speed = acceleration = yaw_rate = None
        else:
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
    if set_based:  # a participant has one body: the largest the set grows to, so that it covers every occupancy
        rows[:, 6], rows[:, 7] = rows[:, 6].max(), rows[:, 7].max()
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

    def without(self, obstacle_ids) -> "ObstacleTracks":
        """These tracks less the obstacles of ``obstacle_ids``."""
        out = object.__new__(ObstacleTracks)
        out.dt, out.tracks = self.dt, tuple(t for t in self.tracks if t.obstacle_id not in set(obstacle_ids))
        return out

    def present(self, time_step: float, near: tuple[float, float] | None = None,
                within: float = math.inf) -> list[Track]:
        """The tracks existing at a (possibly fractional) time step (their centre within
        ``within`` of ``near``)."""
        out = []
        for track in self.tracks:
            if not track.exists(time_step):
                continue
            if near is not None:
                row = track.row(time_step)
                if math.hypot(row[0] - near[0], row[1] - near[1]) > within:
                    continue
            out.append(track)
        return out

    def participants(self, time_step: float, near: tuple[float, float] | None = None,
                     within: float = math.inf) -> list[Participant]:
        """The obstacles at a time step as participants (id: the obstacle id); between two
        recorded time steps, linear in time."""
        return [track.participant(time_step) for track in self.present(time_step, near, within)]

    def predictions(self, time_step: float, horizon: int, stride: float = 1, near: tuple[float, float] | None = None,
                    within: float = math.inf) -> list[np.ndarray]:
        """Per participant of :meth:`participants` (same arguments, same order), its recorded
        motion as the planner's prediction: (horizon + 1, 4) every ``stride`` time steps."""
        return [track.prediction(time_step, horizon, stride, self.dt)
                for track in self.present(time_step, near, within)]

    def occupancies(self, time_step: int) -> list[tuple[int, object]]:
        """(obstacle id, shapely geometry) of every obstacle existing at a time step."""
        return [(track.obstacle_id, track.shapes[track.index(time_step)]) for track in self.present(time_step)]
