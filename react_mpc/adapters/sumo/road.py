"""The road a SUMO vehicle drives on, from SUMO's lanes along its route."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ... import _validate as check
from ...lanes import ReferencePath
from ...scene import Lane, Road
from .session import _present

#: The road reaches this far along the route ahead of the ego [m] ...
AHEAD = 300.0
#: ... and this far behind it [m].
BEHIND = 100.0


def _allows(sumo, lane: str, vclass: str) -> bool:
    allowed, disallowed = sumo.lane.getAllowed(lane), sumo.lane.getDisallowed(lane)
    return (not allowed or vclass in allowed) and vclass not in disallowed


def _blocks(sumo, edge: str, vclass: str) -> list[list[str]]:
    """The edge's runs of adjacent lanes that allow ``vclass``, right to left."""
    blocks, run = [], []
    for i in range(sumo.edge.getLaneNumber(edge)):
        lane = f"{edge}_{i}"
        if _allows(sumo, lane, vclass):
            run.append(lane)
        elif run:
            blocks.append(run)
            run = []
    if run:
        blocks.append(run)
    return blocks


def _widths(sumo, block: Sequence[str]) -> tuple[float, ...]:
    return tuple(round(float(sumo.lane.getWidth(lane)), 3) for lane in block)


def _link(sumo, lane: str, to_lane: str) -> str | None:
    """The internal lane from ``lane`` to ``to_lane`` ('' when they touch), or None if not linked."""
    for link in sumo.lane.getLinks(lane):
        if link[0] == to_lane:
            return link[4] or ""
    return None


def _continuing(sumo, block: Sequence[str], edge: str, vclass: str, forward: bool):
    """The block of ``edge`` that continues ``block`` with the same lanes (linked rightmost
    lanes, equal widths), and the internal lane between their rightmost lanes; or None."""
    for other in _blocks(sumo, edge, vclass):
        if len(other) != len(block) or _widths(sumo, other) != _widths(sumo, block):
            continue
        via = _link(sumo, block[0], other[0]) if forward else _link(sumo, other[0], block[0])
        if via is not None:
            return other, via
    return None


def road_edges(sumo, vehicle_id: str, ahead: float = AHEAD, behind: float = BEHIND) -> tuple[str, ...]:
    """The edges of ``vehicle_id``'s route the road of :func:`road_of` runs along: its edge
    and the neighbours with the same lanes, ``behind`` metres back and ``ahead`` on."""
    ahead = check.non_negative("ahead", ahead)
    behind = check.non_negative("behind", behind)
    _present(sumo, vehicle_id)
    v = sumo.vehicle
    route, index = tuple(v.getRoute(vehicle_id)), int(v.getRouteIndex(vehicle_id))
    edge = v.getRoadID(vehicle_id)
    if not edge or edge.startswith(":"):  # off the network, or on a junction: the route's edge
        if not 0 <= index < len(route):
            raise ValueError(f"vehicle {vehicle_id!r} is on no edge of its route (road {edge!r})")
        edge = route[index]
    elif edge not in route[max(index, 0):max(index, 0) + 1]:
        route, index = (edge,), 0  # off its route (moved elsewhere): the edge alone
    on_edge = v.getRoadID(vehicle_id) == edge
    position = float(v.getLanePosition(vehicle_id)) if on_edge else None  # None: past the edge's end
    lane = v.getLaneID(vehicle_id) if on_edge else None
    return _chain(sumo, route, index, v.getVehicleClass(vehicle_id), position, ahead, behind, lane)


def _block(sumo, edge: str, vclass: str, lane: str | None = None) -> list[str]:
    """The edge's block of lanes for ``vclass``: the one holding ``lane``, else the widest."""
    blocks = _blocks(sumo, edge, vclass)
    if not blocks:
        raise ValueError(f"edge {edge!r} has no lane that allows vehicle class {vclass!r}")
    holding = [block for block in blocks if lane in block]
    return holding[0] if holding else max(blocks, key=len)


def _chain(sumo, route, index, vclass, position, ahead, behind, lane=None) -> tuple[str, ...]:
    edge = route[index]
    block = _block(sumo, edge, vclass, lane)
    chain = [edge]
    length = float(sumo.lane.getLength(block[0]))
    position = length if position is None else position
    reach, current, i = length - position, block, index
    while reach < ahead and i + 1 < len(route):
        found = _continuing(sumo, current, route[i + 1], vclass, forward=True)
        if found is None:
            break
        current, i = found[0], i + 1
        chain.append(route[i])
        reach += sumo.lane.getLength(current[0])
    reach, current, i = position, block, index
    while reach < behind and i > 0:
        found = _continuing(sumo, current, route[i - 1], vclass, forward=False)
        if found is None:
            break
        current, i = found[0], i - 1
        chain.insert(0, route[i])
        reach += sumo.lane.getLength(current[0])
    return tuple(chain)


def _may_change(sumo, lane: str, direction: int, vclass: str) -> bool:
    """Whether ``vclass`` may change from ``lane`` to the left (``direction`` 1) or right (−1)."""
    permissions = getattr(sumo.lane, "getChangePermissions", None)
    return True if permissions is None else vclass in permissions(lane, direction)


def _straightened(points: np.ndarray, tolerance: float = 1e-3) -> np.ndarray:
    """The polyline's two end points if every point lies on the line between them (within
    ``tolerance`` [m]: a straight road, whatever its edges and junctions), else the polyline.
    (Dropping only some collinear points would not do: :meth:`ReferencePath.through` takes a
    point's tangent from its neighbours, so a long straight chord next to a curve would bow.)"""
    first, last = points[0], points[-1]
    chord = last - first
    norm = float(np.hypot(*chord))
    if norm < 1e-9:
        return points
    off = np.abs(chord[0] * (points[:, 1] - first[1]) - chord[1] * (points[:, 0] - first[0])) / norm
    along = (points - first) @ chord / norm
    if np.all(off <= tolerance) and np.all(np.diff(along) >= -1e-9):
        return np.array([first, last])
    return points


def road_along(sumo, edges: Sequence[str], vclass: str = "passenger", lane: str | None = None) -> Road:
    """The :class:`Road` along consecutive ``edges`` (each continuing the last with the same
    lanes, as :func:`road_edges` gives them) for a vehicle of class ``vclass``: the lanes
    of the first edge that allow the class and adjoin one another (those holding ``lane``,
    a lane id, if the edge has several such runs; else the widest run)."""
    if isinstance(edges, str) or not edges:
        raise ValueError(f"edges must be a non-empty sequence of SUMO edge ids, got {edges!r}")
    block = _block(sumo, edges[0], vclass, lane)
    shape = [np.asarray(sumo.lane.getShape(block[0]), float)]
    current = block
    for edge in edges[1:]:
        found = _continuing(sumo, current, edge, vclass, forward=True)
        if found is None:
            raise ValueError(f"edge {edge!r} does not continue edge {edges[0]!r}'s lanes {list(current)}")
        nxt, via = found
        if via:
            shape.append(np.asarray(sumo.lane.getShape(via), float))
        shape.append(np.asarray(sumo.lane.getShape(nxt[0]), float))
        current = nxt
    widths = [float(sumo.lane.getWidth(lane)) for lane in block]
    markings = ["solid"]
    for right, left in zip(block, block[1:]):
        markings.append("dashed" if _may_change(sumo, right, 1, vclass) and _may_change(sumo, left, -1, vclass)
                        else "solid")
    markings.append("solid")
    lanes, offset = [], 0.0
    for i, width in enumerate(widths):
        if i:
            offset += 0.5 * (widths[i - 1] + width)
        lanes.append(Lane(offset=offset, width=width, left=markings[i + 1], right=markings[i]))
    try:
        path = ReferencePath.through(_straightened(np.concatenate(shape)))
        return Road(lanes=tuple(lanes), path=path)
    except ValueError as error:
        raise ValueError(f"SUMO edges {list(edges)}: {error}") from error


def road_of(sumo, vehicle_id: str, ahead: float = AHEAD, behind: float = BEHIND) -> Road:
    """The :class:`Road` ``vehicle_id`` drives on (package docstring: Roads)."""
    edges = road_edges(sumo, vehicle_id, ahead, behind)
    lane = sumo.vehicle.getLaneID(vehicle_id)
    return road_along(sumo, edges, sumo.vehicle.getVehicleClass(vehicle_id), lane)
