"""The road: the route of lanelets from the ego's start towards its goal, and the
:class:`~react_mpc.scene.Road` along it."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ...lanes import ReferencePath
from ...scene import MARKINGS, MIN_LANE_WIDTH, Lane, Road
from .reading import _require

#: A lane's width along the route is this quantile of its widths at the lanelets' vertices:
#: nearly the narrowest (one odd vertex does not decide), which the planner keeps within; a
#: lane narrower than ``MIN_LANE_WIDTH`` at any vertex ends or merges and is refused.
WIDTH_QUANTILE = 0.05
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
#: Routes of more lanelets than this are refused (a loop, or a map rather than a road).
MAX_ROUTE = 500
#: Without goal lanelets the route follows first successors this far [m] (unless told otherwise).
MAX_ROUTE_LENGTH = 2000.0
#: CommonRoad line markings → this project's (``None``: not given, inferred from the lanes).
LINE_MARKINGS = {
    "dashed": "dashed", "broad_dashed": "dashed", "dashed_dashed": "dashed",
    "solid": "solid", "broad_solid": "solid", "solid_solid": "solid", "solid_dashed": "solid", "dashed_solid": "solid",
    "curb": "road_edge", "lowered_curb": "road_edge", "unknown": None, "no_marking": None,
}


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
    same-direction lanes beside it (see the package docstring for the simplifications and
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
    for j in range(count):  # a lane's narrowest width along the route: the planner keeps within it
        per_lanelet = [np.hypot(*(np.asarray(c[j].left_vertices) - np.asarray(c[j].right_vertices)).T)
                       for c in columns]
        samples = np.concatenate(per_lanelet)
        owners = np.concatenate([np.full(len(w), c[j].lanelet_id) for w, c in zip(per_lanelet, columns)])
        narrowest = int(np.argmin(samples))
        if samples[narrowest] < MIN_LANE_WIDTH:  # named: the lanelet of that width
            raise ValueError(f"lanelet {int(owners[narrowest])}: width {samples[narrowest]:.2f} m, narrower than a "
                             f"lane can be ({MIN_LANE_WIDTH} m): a lane that ends or merges along the route")
        widths.append(float(np.quantile(samples, WIDTH_QUANTILE, method="inverted_cdf")))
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
