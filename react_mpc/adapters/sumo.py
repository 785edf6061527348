"""The planner inside SUMO (Eclipse SUMO, eclipse.dev/sumo), through libsumo or TraCI.

``python -m react_mpc.adapters.sumo --seconds 120 --seed 1`` generates a straight 3-lane
highway, fills it with SUMO's own traffic (cars, slow cars, trucks, coaches and motorcycles
that change lanes) and drives one vehicle in it headless: first with the REACT planner,
then, on the same traffic, with SUMO's own Krauss driver. It prints, per driver, the
collisions and the emergency braking SUMO reports, the ego's mean speed and distance.
Needs the optional extra: ``pip install "react-mpc[sumo]"`` (libsumo, with a fallback to
TraCI and the ``sumo`` binary of eclipse-sumo when libsumo cannot be imported).

**Your own simulation.** :class:`ReactDriver` drives a vehicle of a simulation you started
(libsumo or TraCI; a ``traci.Connection`` too): call :meth:`ReactDriver.step` once before
each ``simulationStep``. Each step it reads the vehicle, the lanes of its road (from SUMO's
lane shapes) and the vehicles and persons within ``radius``, plans, and moves the vehicle
to the plan's pose one SUMO step ahead::

    import libsumo
    from react_mpc import Planner
    from react_mpc.adapters.sumo import ReactDriver

    libsumo.start(["sumo", "-c", "my.sumocfg", "--step-length", "0.1"])
    libsumo.simulationStep()                    # ... until "ego" has departed
    driver = ReactDriver(Planner(), "ego", desired_speed=30.0)
    for _ in range(600):
        plan = driver.step()                    # plan, then move "ego" to the plan's next pose
        libsumo.simulationStep()
    driver.release()                            # SUMO drives "ego" again
    libsumo.close()

**Frames.** SUMO's network x points east and y north, as here, but a vehicle's angle is in
degrees *clockwise from north*: ``heading = radians(90 − angle)`` (:func:`heading_of`; an
angle of 90° is heading 0, east; 0° is heading π/2, north), and back ``angle = 90 −
degrees(heading)`` (:func:`angle_of`). SUMO's position of a vehicle is the centre of its
*front bumper*; this project's reference is the body's centre, ``length / 2`` behind it
along the heading (:func:`centre_of`, :func:`front_of`). A person's position is taken as
its centre (its body is a fraction of a metre).

**Roads.** SUMO numbers the lanes of an edge from the right (index 0 is the rightmost), as
this project orders a :class:`~react_mpc.scene.Road`. The road is built from SUMO's lane
geometry: its reference path is :meth:`ReferencePath.through <react_mpc.lanes.ReferencePath.through>`
the shape of the rightmost lane the vehicle may use, stitched across the vehicle's route
(``behind`` metres back, ``ahead`` metres on) over edges with the same lanes, so curved
roads are curved paths. The lanes are the edge's contiguous lanes that allow the vehicle's
class, at the offsets their widths give; a line between two lanes is dashed when SUMO lets
the vehicle's class change across it both ways (``lane.getChangePermissions``), solid
otherwise; the outer lines are solid. Where the lane count changes (a ramp, a lane drop)
the road ends and runs straight on its last tangent until the vehicle is on the next edge.

**Commands.** The planner steers as well as it accelerates, so the vehicle is moved to the
plan's pose one SUMO step ahead (``plan.states`` interpolated at the step length; a step of
0.1 s is ``plan.states[1]``) with ``vehicle.moveToXY(..., keepRoute=2)``, which keeps the
exact position (a lateral offset within the lane too: ``keepRoute=1`` snaps the vehicle onto
the lane's centre line), and its speed is set to the plan's (``vehicle.setSpeed``), so that
SUMO's reported speed and acceleration, which its followers and its emergency-braking
check read, are the plan's. The vehicle then follows the planner's bicycle model exactly;
commanding speed and lane instead would leave the lateral motion to SUMO's lane-change
model and drop the plan's steering. On taking over, the driver switches off SUMO's speed
checks and lane changes for the vehicle (``setSpeedMode(0)``, ``setLaneChangeMode(0)``);
:meth:`ReactDriver.release` restores them and hands the vehicle back to SUMO.

**Speeds.** SUMO reports no negative speeds for road vehicles; speeds down to
−:data:`REVERSE_TOLERANCE` m/s are read as standstill all the same, faster reversing is a
``ValueError`` naming the vehicle (neither the risk model nor the planner models reversing).
A participant's speed includes its lateral speed while it changes lanes.

**Emergency braking.** SUMO warns "Vehicle '…' performs emergency braking" when a vehicle
brakes harder than its ``decel`` with a severity of at least
``--emergencydecel.warning-threshold`` (1 by default: braking at its ``emergencyDecel``,
9 m/s² for a passenger car), and counts them in ``--statistic-output`` (``<safety
emergencyBraking=…>``). ``simulation.getEmergencyStoppingVehiclesNumber`` is something
else: vehicles stopping hard at the end of a lane or at a planned stop. The check applies
to the driven vehicle too (its speed is the plan's, set with the speed checks off), so the
REACT ego is flagged whenever it brakes at 9 m/s² or more. The runner reads the warnings
from SUMO's ``--error-log`` (the time they give is the start of their step) to tell the
ego's from those of the vehicles near it and of the rest.

**Collisions.** The runner registers physical contact only (``--collision.mingap-factor
0``; SUMO's default counts a gap below the follower's ``minGap``, 2.5 m, as a collision)
and lets the vehicles drive on (``--collision.action warn``). SUMO checks vehicles on the
same lane, lateral overlap included; without its sublane model (``--lateral-resolution``)
a vehicle is on one lane at a time, so the driven vehicle's body reaching over a lane line
is seen on the next lane only once its centre has crossed. With the sublane model SUMO's
drivers see its lateral position all along; the driver works with either.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import re
import shutil
import tempfile
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from .. import _validate as check
from .._cli import Parser, Progress, add_version, fail, guard_pipe
from ..lanes import ReferencePath
from ..planner import Plan, Planner
from ..scene import MAX_ACCELERATION, EgoState, Lane, Participant, Road

#: Reported speeds down to minus this [m/s] are standstill.
REVERSE_TOLERANCE = 0.5
#: Vehicles and persons within this distance of the ego are its participants [m].
RADIUS = 150.0
#: The road reaches this far along the route ahead of the ego [m] ...
AHEAD = 300.0
#: ... and this far behind it [m].
BEHIND = 100.0
#: The widest circle :class:`ReactDriver` accepts for ``radius`` [m].
MAX_RADIUS = 2000.0

#: SUMO's vehicle classes as the project's participant kinds (``models/participants.toml``).
#: Any class not listed is a car; ships, aircraft and drones do not share the road and are
#: left out (:data:`OFF_ROAD`).
VCLASS_KINDS = {
    "passenger": "car", "private": "car", "taxi": "car", "hov": "car", "evehicle": "car", "emergency": "car",
    "authority": "car", "army": "car", "vip": "car", "delivery": "car", "custom1": "car", "custom2": "car",
    "truck": "truck", "trailer": "truck",
    "bus": "bus", "coach": "bus", "tram": "bus", "rail_urban": "bus", "rail": "bus", "rail_electric": "bus",
    "rail_fast": "bus", "subway": "bus", "cable_car": "bus",
    "motorcycle": "motorcycle", "moped": "motorcycle",
    "bicycle": "cyclist", "scooter": "cyclist",
    "pedestrian": "pedestrian", "wheelchair": "pedestrian",
}
OFF_ROAD = frozenset({"ship", "container", "aircraft", "drone"})


# --- frames -------------------------------------------------------------------------------

def heading_of(angle: float) -> float:
    """This project's heading [rad, counter-clockwise from east, in [−π, π]] of SUMO's
    angle [deg, clockwise from north]."""
    angle = check.finite("SUMO angle", angle)
    return math.remainder(math.radians(90.0 - angle), 2 * math.pi)


def angle_of(heading: float) -> float:
    """SUMO's angle [deg, clockwise from north, in [0, 360)] of a heading [rad]."""
    heading = check.finite("heading", heading)
    return (90.0 - math.degrees(heading)) % 360.0


def centre_of(front: Sequence[float], heading: float, length: float) -> tuple[float, float]:
    """The body's centre of a vehicle whose front bumper's centre (SUMO's position) is ``front``."""
    length = check.positive("length", length)
    return (float(front[0]) - 0.5 * length * math.cos(heading), float(front[1]) - 0.5 * length * math.sin(heading))


def front_of(centre: Sequence[float], heading: float, length: float) -> tuple[float, float]:
    """The front bumper's centre (SUMO's position) of a body centred at ``centre``."""
    length = check.positive("length", length)
    return (float(centre[0]) + 0.5 * length * math.cos(heading), float(centre[1]) + 0.5 * length * math.sin(heading))


def kind_of(vclass: str) -> str | None:
    """The participant kind of a SUMO vehicle class (``None``: not a road user)."""
    if not isinstance(vclass, str):
        raise ValueError(f"vehicle class must be a SUMO class name, got {vclass!r}")
    return None if vclass in OFF_ROAD else VCLASS_KINDS.get(vclass, "car")


def _speed(speed: float, who: str) -> float:
    speed = check.finite(f"{who}: speed", speed)
    if speed < -REVERSE_TOLERANCE:
        raise ValueError(f"{who}: speed {speed:g} m/s is reversing, which the planner does not model")
    return max(speed, 0.0)


# --- the connection -----------------------------------------------------------------------

def _constants():
    import traci.constants  # a dependency of libsumo

    return traci.constants


def connection(sumo=None):
    """The SUMO API to talk to: ``sumo`` if given (the ``libsumo`` or ``traci`` module, or a
    ``traci.Connection``), else libsumo's simulation if one is loaded, else TraCI's."""
    if sumo is not None:
        if not all(hasattr(sumo, name) for name in ("vehicle", "lane", "simulation")):
            raise ValueError(f"sumo must be the libsumo or traci module or a traci connection, got {sumo!r}")
        return sumo
    try:
        import libsumo

        if libsumo.simulation.isLoaded():
            return libsumo
    except ImportError:
        pass
    try:
        import traci

        if traci.isLoaded():
            return traci
    except ImportError:
        raise ValueError('needs the sumo extra: pip install "react-mpc[sumo]"') from None
    raise ValueError("no SUMO simulation is running: start one with libsumo.start([...]) or traci.start([...]), "
                     "or pass sumo=")


def _present(sumo, vehicle_id: str) -> None:
    """Raise a ValueError naming ``vehicle_id`` unless it is in the simulation (asked of the
    vehicle itself, not of the list of every vehicle: one call, however big the network)."""
    if not isinstance(vehicle_id, str) or not vehicle_id:
        raise ValueError(f"vehicle_id must be a SUMO vehicle id, got {vehicle_id!r}")
    try:
        sumo.vehicle.getLength(vehicle_id)
    except Exception as error:  # libsumo's and traci's TraCIException ("Vehicle 'x' is not known")
        if type(error).__name__ != "TraCIException":
            raise
        raise ValueError(f"vehicle {vehicle_id!r} is not in the simulation at t = {sumo.simulation.getTime():g} s "
                         "(not departed yet, arrived or removed)") from None


# --- the scene ----------------------------------------------------------------------------

def ego_state(sumo, vehicle_id: str, applied: tuple[float, float] | None = None,
              near: float | None = None) -> EgoState:
    """The planner's ego from SUMO's vehicle ``vehicle_id`` (frames: module docstring).
    ``applied`` is the (acceleration, steering) in force, e.g. the last command; ``near``
    a heading [rad] the ego's is unwrapped to (the last one, so it never jumps by 2π)."""
    _present(sumo, vehicle_id)
    v = sumo.vehicle
    length, width = float(v.getLength(vehicle_id)), float(v.getWidth(vehicle_id))
    heading = heading_of(v.getAngle(vehicle_id))
    if near is not None:
        heading = near + math.remainder(heading - near, 2 * math.pi)
    x, y = centre_of(v.getPosition(vehicle_id), heading, length)
    acceleration, steering = (None, None) if applied is None else applied
    return EgoState(x=x, y=y, heading=heading, speed=_speed(v.getSpeed(vehicle_id), f"vehicle {vehicle_id!r}"),
                    acceleration=acceleration, steering=steering, length=length, width=width)


_VEHICLE_VARIABLES = ("VAR_POSITION", "VAR_ANGLE", "VAR_SPEED", "VAR_SPEED_LAT", "VAR_ACCELERATION", "VAR_LENGTH",
                      "VAR_WIDTH", "VAR_VEHICLECLASS")


def subscribe(sumo, vehicle_id: str, radius: float = RADIUS) -> None:
    """Subscribe to the vehicles within ``radius`` of ``vehicle_id`` (a context subscription:
    SUMO sends them with every step; one of your own on the same vehicle is replaced)."""
    tc = _constants()
    sumo.vehicle.subscribeContext(vehicle_id, tc.CMD_GET_VEHICLE_VARIABLE, radius,
                                  [getattr(tc, name) for name in _VEHICLE_VARIABLES])


def unsubscribe(sumo, vehicle_id: str) -> None:
    sumo.vehicle.unsubscribeContext(vehicle_id, _constants().CMD_GET_VEHICLE_VARIABLE, 0.0)


def _participant(values: dict, kind: str, who: str, speed: float, acceleration: float,
                 front: bool = True) -> Participant:
    heading = heading_of(values["angle"])
    length, width = float(values["length"]), float(values["width"])
    x, y = centre_of(values["position"], heading, length) if front else values["position"]
    # SUMO reports the acceleration a TraCI move implies, which can exceed any tyre's grip
    acceleration = max(-MAX_ACCELERATION, min(MAX_ACCELERATION, float(acceleration)))
    return Participant(kind=kind, x=float(x), y=float(y), heading=heading, speed=speed, acceleration=acceleration,
                       length=length, width=width, id=who)


def participants(sumo, vehicle_id: str, radius: float = RADIUS, subscribed: bool = False) -> list[Participant]:
    """The vehicles (kind from their class, :data:`VCLASS_KINDS`) and the persons on foot
    within ``radius`` of ``vehicle_id``, as participants with SUMO's ids. ``subscribed``:
    read the context subscription :func:`subscribe` made (else one is made for the call)."""
    radius = check.in_range("radius", radius, 0.0, MAX_RADIUS)
    _present(sumo, vehicle_id)
    tc = _constants()
    if not subscribed:
        subscribe(sumo, vehicle_id, radius)
    try:
        results = sumo.vehicle.getContextSubscriptionResults(vehicle_id) or {}
    finally:
        if not subscribed:
            unsubscribe(sumo, vehicle_id)
    out = []
    for other in sorted(results):
        if other == vehicle_id:
            continue
        r = results[other]
        kind = kind_of(r[tc.VAR_VEHICLECLASS])
        if kind is None:
            continue
        who = f"vehicle {other!r}"
        speed = math.hypot(_speed(r[tc.VAR_SPEED], who), float(r[tc.VAR_SPEED_LAT]))
        values = {"angle": r[tc.VAR_ANGLE], "length": r[tc.VAR_LENGTH], "width": r[tc.VAR_WIDTH],
                  "position": r[tc.VAR_POSITION]}
        out.append(_participant(values, kind, other, speed, r[tc.VAR_ACCELERATION]))
    person = getattr(sumo, "person", None)
    if person is not None:
        ex, ey = sumo.vehicle.getPosition(vehicle_id)
        for other in person.getIDList():
            if person.getVehicle(other):  # riding: the vehicle is the participant
                continue
            position = person.getPosition(other)
            if math.hypot(position[0] - ex, position[1] - ey) > radius:
                continue
            values = {"angle": person.getAngle(other), "length": person.getLength(other),
                      "width": person.getWidth(other), "position": position}
            out.append(_participant(values, "pedestrian", other, _speed(person.getSpeed(other), f"person {other!r}"),
                                    0.0, front=False))
    return out


# --- the road -----------------------------------------------------------------------------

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
    """The :class:`Road` ``vehicle_id`` drives on (module docstring: Roads)."""
    edges = road_edges(sumo, vehicle_id, ahead, behind)
    lane = sumo.vehicle.getLaneID(vehicle_id)
    return road_along(sumo, edges, sumo.vehicle.getVehicleClass(vehicle_id), lane)


# --- commands -----------------------------------------------------------------------------

def state_at(plan: Plan, t: float) -> np.ndarray:
    """The plan's (x, y, heading, speed) at time ``t`` [s] after its start (linear between
    its stages; ``t`` of one stage is ``plan.states[1]``)."""
    t = check.finite("t", t)
    states, dt = np.asarray(plan.states, float), float(plan.dt)
    if not 0.0 <= t <= dt * (len(states) - 1) + 1e-9:
        raise ValueError(f"t must lie within the plan's horizon [0, {dt * (len(states) - 1):g}] s, got {t!r}")
    k = min(int(t / dt + 1e-9), len(states) - 2)
    w = t / dt - k
    if abs(w) < 1e-9:
        return states[k].copy()
    return (1.0 - w) * states[k] + w * states[k + 1]


def command(sumo, vehicle_id: str, state: Sequence[float], length: float) -> None:
    """Move ``vehicle_id`` to the pose (x, y, heading) of a body of ``length`` centred at
    (x, y), and set its speed, at the next simulation step (module docstring: Commands).
    With SUMO's default speed mode the speed set is capped by the vehicle's ``decel`` and
    ``accel``; :class:`ReactDriver` switches the checks off (speed mode 0)."""
    x, y, heading, speed = (check.finite(f"state[{i}]", value) for i, value in enumerate(state[:4]))
    fx, fy = front_of((x, y), heading, length)
    sumo.vehicle.moveToXY(vehicle_id, "", -1, fx, fy, angle=angle_of(heading), keepRoute=2)
    sumo.vehicle.setSpeed(vehicle_id, max(speed, 0.0))


@dataclass
class ReactDriver:
    """The planner as the driver of vehicle ``vehicle_id`` in a running SUMO simulation
    (example: module docstring). Call :meth:`step` once before each ``simulationStep``.

    ``sumo`` is the libsumo or traci module or a ``traci.Connection`` (default: the loaded
    libsumo simulation, else TraCI's). ``desired_speed`` [m/s] defaults to the speed SUMO
    allows the vehicle (the lane's limit times its speed factor, capped by its maximum
    speed). ``radius`` [m]: the participants' circle; ``ahead`` and ``behind`` [m]: the road's
    reach along the route (:func:`road_edges`). The driver takes the vehicle over at its first
    step (SUMO's speed checks and lane changes off, a context subscription for the
    neighbours) and hands it back at :meth:`release`.
    """

    planner: Planner
    vehicle_id: str = "ego"
    sumo: object = None
    desired_speed: float | None = None
    radius: float = RADIUS
    ahead: float = AHEAD
    behind: float = BEHIND

    def __post_init__(self) -> None:
        if not isinstance(self.planner, Planner):
            raise ValueError(f"ReactDriver.planner must be a Planner, got {self.planner!r}")
        if not isinstance(self.vehicle_id, str) or not self.vehicle_id:
            raise ValueError(f"ReactDriver.vehicle_id must be a SUMO vehicle id, got {self.vehicle_id!r}")
        if self.desired_speed is not None:
            self.desired_speed = check.non_negative("ReactDriver.desired_speed", self.desired_speed)
        self.radius = check.in_range("ReactDriver.radius", self.radius, 0.0, MAX_RADIUS)
        self.ahead = check.non_negative("ReactDriver.ahead", self.ahead)
        self.behind = check.non_negative("ReactDriver.behind", self.behind)
        self.sumo = connection(self.sumo)
        self.last_plan: Plan | None = None
        self._modes: tuple[int, int] | None = None  # the speed and lane-change modes before taking over
        self._applied: tuple[float, float] | None = None
        self._heading: float | None = None
        self._roads: dict[tuple, Road] = {}
        self._blocks: dict[tuple[str, str], list[list[str]]] = {}

    @property
    def in_control(self) -> bool:
        return self._modes is not None

    def take_over(self) -> None:
        """Take the vehicle from SUMO (the first :meth:`step` does it)."""
        if self.in_control:
            return
        _present(self.sumo, self.vehicle_id)
        step = float(self.sumo.simulation.getDeltaT())
        horizon = self.planner.parameters.dt * self.planner.horizon
        if not 0.0 < step <= horizon:
            raise ValueError(f"SUMO's step length {step:g} s must lie within the planner's horizon "
                             f"(0, {horizon:g}] s")
        v = self.sumo.vehicle
        self._modes = (int(v.getSpeedMode(self.vehicle_id)), int(v.getLaneChangeMode(self.vehicle_id)))
        v.setSpeedMode(self.vehicle_id, 0)
        v.setLaneChangeMode(self.vehicle_id, 0)
        subscribe(self.sumo, self.vehicle_id, self.radius)

    def release(self) -> None:
        """Hand the vehicle back to SUMO: its speed and lane-change modes as they were, its
        speed SUMO's again, the subscription dropped (nothing to do if it has left)."""
        if not self.in_control:
            return
        modes, self._modes = self._modes, None
        if self.vehicle_id in self.sumo.vehicle.getIDList():
            v = self.sumo.vehicle
            v.setSpeed(self.vehicle_id, -1.0)
            v.setSpeedMode(self.vehicle_id, modes[0])
            v.setLaneChangeMode(self.vehicle_id, modes[1])
            unsubscribe(self.sumo, self.vehicle_id)

    def reset(self) -> None:
        """A new episode: the planner reset and the vehicle released."""
        self.release()
        self.planner.reset()
        self.last_plan, self._applied, self._heading = None, None, None
        self._roads.clear()
        self._blocks.clear()

    def road(self) -> Road:
        """The vehicle's road now (cached per stretch of edges)."""
        edges = road_edges(self.sumo, self.vehicle_id, self.ahead, self.behind)
        vclass = self.sumo.vehicle.getVehicleClass(self.vehicle_id)
        lane = self.sumo.vehicle.getLaneID(self.vehicle_id)
        if (edges[0], vclass) not in self._blocks:
            self._blocks[edges[0], vclass] = _blocks(self.sumo, edges[0], vclass)
        blocks = self._blocks[edges[0], vclass]
        key = (edges, vclass, lane if len(blocks) > 1 else None)
        if key not in self._roads:
            self._roads[key] = road_along(self.sumo, edges, vclass, lane)
        return self._roads[key]

    def scene(self) -> tuple[EgoState, list[Participant], Road]:
        """What the planner sees now: the ego, the participants and the road."""
        ego = ego_state(self.sumo, self.vehicle_id, self._applied, self._heading)
        others = participants(self.sumo, self.vehicle_id, self.radius, subscribed=self.in_control)
        return ego, others, self.road()

    def desired(self) -> float:
        """The speed [m/s] the planner is asked for: ``desired_speed``, else SUMO's allowed one."""
        if self.desired_speed is not None:
            return self.desired_speed
        v = self.sumo.vehicle
        return min(float(v.getAllowedSpeed(self.vehicle_id)), float(v.getMaxSpeed(self.vehicle_id)))

    def step(self) -> Plan:
        """Plan from SUMO's scene and command the plan's pose one SUMO step ahead."""
        self.take_over()
        ego, others, road = self.scene()
        plan = self.planner.step(ego, others, road, desired_speed=self.desired())
        step = float(self.sumo.simulation.getDeltaT())
        state = state_at(plan, step)
        command(self.sumo, self.vehicle_id, state, ego.length)
        self.last_plan = plan
        last = min(max(math.ceil(step / plan.dt - 1e-9) - 1, 0), len(plan.controls) - 1)  # in force at the step's end
        self._applied = (float(plan.controls[last][0]), float(plan.controls[last][1]))
        self._heading = float(state[2])
        return plan


# --- the generated highway and its traffic -------------------------------------------------

def binary(name: str) -> str:
    """The path of a SUMO program (``sumo``, ``netconvert``): eclipse-sumo's, else
    ``$SUMO_HOME/bin``'s, else the one on the PATH."""
    homes = []
    try:
        import sumo

        homes.append(sumo.SUMO_HOME)
    except (ImportError, AttributeError):
        pass
    if os.environ.get("SUMO_HOME"):
        homes.append(os.environ["SUMO_HOME"])
    for home in homes:
        for candidate in (Path(home) / "bin" / name, Path(home) / "bin" / f"{name}.exe"):
            if candidate.is_file():
                return str(candidate)
    found = shutil.which(name)
    if found is None:
        raise ValueError(f"SUMO's {name} was not found: pip install \"react-mpc[sumo]\" (eclipse-sumo), or set "
                         "SUMO_HOME")
    return found


#: Edges of the generated highway are this long [m] (a route of several edges, as in a real network).
EDGE_LENGTH = 1000.0


def highway(folder, lanes: int = 3, length: float = 3000.0, lane_width: float = 3.5,
            speed_limit: float = 33.33) -> Path:
    """Write a straight highway heading east from (0, 0) — ``lanes`` lanes of ``lane_width``
    [m], ``length`` [m] in edges of :data:`EDGE_LENGTH`, limit ``speed_limit`` [m/s] — as
    ``highway.nod.xml`` and ``highway.edg.xml`` in ``folder`` and build ``highway.net.xml``
    with netconvert. Returns the network's path; its edges are ``e0``, ``e1``, ..."""
    import subprocess

    lanes = check.positive_int("lanes", lanes)
    if lanes > 6:
        raise ValueError(f"lanes must be at most 6 (the planner's max_lanes), got {lanes}")
    length = check.in_range("length", length, 100.0, 100_000.0)
    lane_width = check.in_range("lane_width", lane_width, 2.0, 6.0)
    speed_limit = check.in_range("speed_limit", speed_limit, 1.0, 70.0)
    folder = Path(folder)
    count = max(1, math.ceil(length / EDGE_LENGTH - 1e-9))
    xs = np.linspace(0.0, length, count + 1)
    nodes = "\n".join(f'    <node id="n{i}" x="{x:.3f}" y="0.0"/>' for i, x in enumerate(xs))
    edges = "\n".join(f'    <edge id="e{i}" from="n{i}" to="n{i + 1}" numLanes="{lanes}" speed="{speed_limit:.3f}" '
                      f'width="{lane_width:.3f}"/>' for i in range(count))
    (folder / "highway.nod.xml").write_text(f"<nodes>\n{nodes}\n</nodes>\n", encoding="utf-8")
    (folder / "highway.edg.xml").write_text(f"<edges>\n{edges}\n</edges>\n", encoding="utf-8")
    net = folder / "highway.net.xml"
    result = subprocess.run([binary("netconvert"), "--node-files", str(folder / "highway.nod.xml"),
                             "--edge-files", str(folder / "highway.edg.xml"), "--output-file", str(net),
                             "--no-turnarounds", "true", "--offset.disable-normalization", "true"],
                            capture_output=True, text=True)
    if result.returncode != 0 or not net.is_file():
        raise RuntimeError(f"netconvert failed: {result.stderr.strip() or result.stdout.strip()}")
    return net


#: SUMO's traffic on the generated highway: vehicle types (SUMO's attributes) and their shares.
TRAFFIC_TYPES = (
    ("car", 0.62, 'vClass="passenger" length="4.6" width="1.8" speedFactor="normc(1.05,0.1,0.8,1.3)"'),
    ("slow_car", 0.15, 'vClass="passenger" length="4.4" width="1.75" speedFactor="normc(0.8,0.05,0.65,0.95)"'),
    ("truck", 0.15, 'vClass="truck" length="12.0" width="2.5" maxSpeed="25.0" accel="1.0" decel="4.0" '
                    'speedFactor="normc(1.0,0.05,0.9,1.1)"'),
    ("coach", 0.03, 'vClass="coach" length="13.0" width="2.55" maxSpeed="27.8" accel="1.2" decel="4.0"'),
    ("motorcycle", 0.05, 'vClass="motorcycle" length="2.2" width="0.9" speedFactor="normc(1.1,0.1,0.9,1.4)"'),
)


def routes(folder, net_edges: Sequence[str], *, end: float, ego_depart: float, traffic: float = 3600.0,
           ego_speed: float = 30.0, ego_lane: int = 1, ego_length: float = 4.5, ego_width: float = 1.8) -> Path:
    """Write ``highway.rou.xml``: SUMO's traffic (:data:`TRAFFIC_TYPES`, ``traffic`` vehicles
    an hour arriving at random on random lanes at their desired speeds, until ``end`` [s])
    and the ego ``"ego"`` (SUMO's default Krauss driver, wanting ``ego_speed``), departing at
    ``ego_depart`` [s] on lane ``ego_lane``."""
    traffic = check.in_range("traffic", traffic, 1.0, 20_000.0)
    end = check.positive("end", end)
    ego_depart = check.non_negative("ego_depart", ego_depart)
    ego_speed = check.in_range("ego_speed", ego_speed, 1.0, 40.0)
    ego_length = check.in_range("ego_length", ego_length, 0.5, 30.0)
    ego_width = check.in_range("ego_width", ego_width, 0.3, 5.0)
    if isinstance(ego_lane, bool) or not isinstance(ego_lane, int) or ego_lane < 0:
        raise ValueError(f"ego_lane must be a lane index >= 0, got {ego_lane!r}")
    if isinstance(net_edges, str) or not net_edges:
        raise ValueError(f"net_edges must be a non-empty sequence of edge ids, got {net_edges!r}")
    types = "\n".join(f'    <vType id="{name}" {attributes}/>' for name, _, attributes in TRAFFIC_TYPES)
    names = " ".join(name for name, _, _ in TRAFFIC_TYPES)
    shares = " ".join(f"{share:g}" for _, share, _ in TRAFFIC_TYPES)
    text = f"""<routes>
{types}
    <vTypeDistribution id="traffic" vTypes="{names}" probabilities="{shares}"/>
    <vType id="ego" vClass="passenger" length="{ego_length:g}" width="{ego_width:g}" maxSpeed="{ego_speed:g}"
           speedFactor="1" speedDev="0" color="1,0,0"/>
    <route id="highway" edges="{' '.join(net_edges)}"/>
    <flow id="traffic" type="traffic" route="highway" begin="0" end="{end:g}" period="exp({traffic / 3600.0:.6g})"
          departLane="random" departSpeed="desired" departPos="base"/>
    <vehicle id="ego" type="ego" route="highway" depart="{ego_depart:g}" departLane="{int(ego_lane)}"
             departSpeed="desired" departPos="base"/>
</routes>
"""
    path = Path(folder) / "highway.rou.xml"
    path.write_text(text, encoding="utf-8")
    return path


def start(arguments: Sequence[str]):
    """Start SUMO headless with ``arguments`` (without the program): libsumo if it can be
    imported, else TraCI with eclipse-sumo's ``sumo``. Returns (api, close)."""
    try:
        import libsumo

        if libsumo.simulation.isLoaded():
            raise ValueError("a libsumo simulation is already loaded in this process: close it first")
        libsumo.start(["sumo", *arguments])
        return libsumo, libsumo.close
    except ImportError:
        import subprocess

        import traci

        label = f"react_mpc-{os.getpid()}-{id(arguments)}"
        with contextlib.redirect_stdout(io.StringIO()):  # traci prints "Retrying in 1 seconds" while SUMO starts
            traci.start([binary("sumo"), *arguments], label=label, stdout=subprocess.DEVNULL)
        connection = traci.getConnection(label)
        return connection, connection.close


_EMERGENCY = re.compile(r"Vehicle '([^']+)' performs emergency braking.*?time=(-?\d+(?:\.\d+)?)")


def emergency_braking(log: str | Path) -> list[tuple[str, float]]:
    """The (vehicle, time [s]) of each emergency braking SUMO's warnings in ``log`` report."""
    text = Path(log).read_text(encoding="utf-8", errors="replace") if Path(log).is_file() else ""
    return [(m.group(1), float(m.group(2))) for m in _EMERGENCY.finditer(text)]


#: The ego departs after SUMO's traffic has run this long [s] ...
WARM_UP = 30.0
#: ... and its run ends this far before the end of the highway [m].
END_MARGIN = 150.0


def run(seconds: float = 120.0, seed: int = 1, ego: str = "react", *, lanes: int = 3, traffic: float = 3600.0,
        desired_speed: float = 30.0, planner: Planner | None = None, progress=None) -> dict:
    """``seconds`` of the ego on a generated highway (:func:`highway`, long enough for the
    run) in SUMO's traffic (:func:`routes`, seed ``seed``), driven by the REACT planner
    (``ego="react"``) or SUMO's Krauss driver (``ego="krauss"``). Returns the ego's
    collisions (with whom, when), the emergency braking SUMO reported while the ego drove
    (by the ego; by the others within :data:`RADIUS` of it at the time; by any vehicle else),
    its mean speed, distance, lane changes, hardest braking, and for the planner the plans'
    statuses. ``progress(done, total)`` is told each step."""
    check.one_of("ego", ego, ("react", "krauss"))
    seconds = check.in_range("seconds", seconds, 0.1, 3600.0)
    lanes = check.positive_int("lanes", lanes)
    desired_speed = check.in_range("desired_speed", desired_speed, 1.0, 40.0)
    dt = 0.1 if planner is None else planner.parameters.dt
    length = 1000.0 * math.ceil((desired_speed * 1.15 * seconds + 2 * END_MARGIN + 200.0) / 1000.0)
    with tempfile.TemporaryDirectory(prefix="react_mpc-sumo-") as tmp:
        folder = Path(tmp)
        net = highway(folder, lanes, length)
        count = max(1, math.ceil(length / EDGE_LENGTH - 1e-9))
        vehicle = planner.vehicle if planner is not None else None
        body = {} if vehicle is None else {"ego_length": vehicle.length, "ego_width": vehicle.width}
        rou = routes(folder, [f"e{i}" for i in range(count)], end=WARM_UP + seconds + 60.0, ego_depart=WARM_UP,
                     traffic=traffic, ego_speed=desired_speed, ego_lane=min(1, lanes - 1), **body)
        log = folder / "warnings.log"
        sumo, close = start(["-n", str(net), "-r", str(rou), "--step-length", f"{dt:g}", "--seed", str(int(seed)),
                             "--collision.action", "warn", "--collision.mingap-factor", "0",
                             "--collision.check-junctions", "true", "--lanechange.duration", "2",
                             "--no-step-log", "true", "--no-warnings", "true", "--error-log", str(log),
                             "--duration-log.disable", "true"])
        try:
            result = _drive(sumo, ego, seconds, desired_speed, planner, length, progress)
        finally:
            close()
        braking = [(who, t) for who, t in emergency_braking(log) if result["begin"] - 1e-6 <= t < result["end"] - 1e-6]
    near = result.pop("near")

    def close_by(who, t):  # a warning's time is the start of its step; near is recorded at the step's end
        k = round(t / dt)
        return who in near.get(k, ()) or who in near.get(k + 1, ())

    result["emergency_braking_ego"] = sum(who == "ego" for who, _ in braking)
    result["emergency_braking_near"] = sum(who != "ego" and close_by(who, t) for who, t in braking)
    result["emergency_braking_others"] = sum(who != "ego" for who, _ in braking)
    result.update(seed=int(seed), lanes=lanes, traffic=float(traffic), length=length)
    return result


def _drive(sumo, ego: str, seconds: float, desired_speed: float, planner: Planner | None, length: float,
           progress) -> dict:
    v = sumo.vehicle
    dt = float(sumo.simulation.getDeltaT())
    while "ego" not in v.getIDList():
        if sumo.simulation.getTime() > WARM_UP + 120.0:
            raise RuntimeError("SUMO did not insert the ego within 120 s of its departure (the lane stays blocked)")
        sumo.simulationStep()
    driver = None
    if ego == "react":
        driver = ReactDriver(planner if planner is not None else Planner(), "ego", sumo, desired_speed=desired_speed)
    steps = int(round(seconds / dt))
    subscribe(sumo, "ego", RADIUS)  # who is near the ego, step by step (the driver's subscription too)
    near: dict[int, frozenset] = {}
    begin = float(sumo.simulation.getTime())
    heading = heading_of(v.getAngle("ego"))
    centre = np.array(centre_of(v.getPosition("ego"), heading, v.getLength("ego")))
    speeds, distance, hardest, lane_changes = [float(v.getSpeed("ego"))], 0.0, 0.0, 0
    lane = v.getLaneIndex("ego")
    statuses: Counter = Counter()
    collisions, touching = [], set()
    done = 0
    for done in range(1, steps + 1):
        if driver is not None:
            statuses[driver.step().status] += 1
        sumo.simulationStep()
        if "ego" not in v.getIDList():
            break
        now = {(c.collider, c.victim) for c in sumo.simulation.getCollisions() if "ego" in (c.collider, c.victim)}
        for pair in sorted(now - touching):
            collisions.append((pair[1] if pair[0] == "ego" else pair[0], float(sumo.simulation.getTime())))
        touching = now
        near[round(sumo.simulation.getTime() / dt)] = frozenset(v.getContextSubscriptionResults("ego") or ()) - {"ego"}
        heading = heading_of(v.getAngle("ego"))
        point = np.array(centre_of(v.getPosition("ego"), heading, v.getLength("ego")))
        distance += float(np.hypot(*(point - centre)))
        centre = point
        speed = float(v.getSpeed("ego"))
        hardest = max(hardest, (speeds[-1] - speed) / dt)
        speeds.append(speed)
        if not v.getRoadID("ego").startswith(":"):
            index = v.getLaneIndex("ego")
            lane_changes += index != lane
            lane = index
        if progress is not None:
            progress(done, steps)
        if centre[0] > length - END_MARGIN:
            break
    if driver is not None:
        driver.release()
    elif "ego" in v.getIDList():
        unsubscribe(sumo, "ego")
    end = float(sumo.simulation.getTime())
    return {"ego": ego, "begin": begin, "end": end, "seconds": end - begin, "steps": done,
            "collisions": collisions, "mean_speed": float(np.mean(speeds)), "distance": distance,
            "lane_changes": lane_changes, "hardest_braking": hardest, "statuses": dict(statuses),
            "version": sumo.getVersion()[1], "api": getattr(sumo, "__name__", "traci"), "near": near}


#: The runner's table: (heading, width, the cell of a result).
_COLUMNS = (
    ("ego", -7, lambda r: r["ego"]),
    ("driven", 8, lambda r: f"{r['seconds']:.1f} s"),
    ("collisions", 10, lambda r: f"{len(r['collisions'])}"),
    ("emergency braking", 19, lambda r: f"{r['emergency_braking_ego']} / {r['emergency_braking_near']} / "
                                        f"{r['emergency_braking_others']}"),
    ("mean speed", 10, lambda r: f"{r['mean_speed']:.1f} m/s"),
    ("distance", 8, lambda r: f"{r['distance']:.0f} m"),
    ("lane changes", 12, lambda r: f"{r['lane_changes']}"),
    ("hardest braking", 15, lambda r: f"{r['hardest_braking']:.1f} m/s²"),
)


def table(results: Sequence[dict]) -> list[str]:
    """The runner's lines: one row per driver, then who collided with whom."""
    def row(cells):
        return "  ".join(f"{cell:<{-w}}" if w < 0 else f"{cell:>{w}}" for cell, (_, w, _) in zip(cells, _COLUMNS))

    lines = [row([name for name, _, _ in _COLUMNS]).rstrip()]
    lines += [row([cell(r) for _, _, cell in _COLUMNS]) for r in results]
    lines.append(f"(emergency braking: by the ego / by the others within {RADIUS:g} m of it / by the others "
                 "anywhere, as SUMO warns of it)")
    for r in results:
        for who, t in r["collisions"]:
            lines.append(f"{r['ego']}: collision with {who} at t = {t:.1f} s")
    return lines


@guard_pipe
def main(argv: list[str] | None = None) -> int:
    parser = Parser(prog="python -m react_mpc.adapters.sumo",
                    description="The REACT planner and SUMO's Krauss driver as the ego of a generated SUMO "
                                "highway with SUMO's own traffic: collisions, emergency braking, mean speed.")
    add_version(parser)
    parser.add_argument("--seconds", type=float, default=120.0, help="seconds each ego drives (default 120)")
    parser.add_argument("--seed", type=int, default=1, help="SUMO's seed: the traffic (default 1)")
    parser.add_argument("--lanes", type=int, default=3, help="lanes of the highway, 1 to 6 (default 3)")
    parser.add_argument("--traffic", type=float, default=3600.0,
                        help="SUMO's vehicles an hour entering the highway (default 3600)")
    parser.add_argument("--speed", type=float, default=30.0, help="the ego's desired speed [m/s] (default 30)")
    parser.add_argument("--quiet", action="store_true", help="no progress display")
    args = parser.parse_args(argv)
    if not 0.1 <= args.seconds <= 3600.0:
        fail(parser, f"--seconds must lie in [0.1, 3600], got {args.seconds:g}")
    if not 1 <= args.lanes <= 6:
        fail(parser, f"--lanes must lie in [1, 6], got {args.lanes}")
    if not 1.0 <= args.traffic <= 20_000.0:
        fail(parser, f"--traffic must lie in [1, 20000] vehicles an hour, got {args.traffic:g}")
    if not 1.0 <= args.speed <= 40.0:
        fail(parser, f"--speed must lie in [1, 40] m/s, got {args.speed:g}")
    try:
        import traci  # noqa: F401 - libsumo needs it too
    except ImportError:
        fail(parser, 'needs the sumo extra: pip install "react-mpc[sumo]"')
    results = []
    for ego in ("react", "krauss"):
        with Progress(f"sumo: {ego}", quiet=args.quiet) as progress:
            try:
                results.append(run(args.seconds, args.seed, ego, lanes=args.lanes, traffic=args.traffic,
                                   desired_speed=args.speed, progress=progress))
            except (ValueError, RuntimeError) as error:
                fail(parser, str(error))
    first = results[0]
    print(f"{first['version']} via {first['api']}: a straight {args.lanes}-lane highway of "
          f"{first['length'] / 1000:g} km, {args.traffic:g} vehicles/h of SUMO's traffic (seed {args.seed})")
    print(f"the ego enters at t = {first['begin']:.1f} s wanting {args.speed:g} m/s, driven by REACT, then by "
          "SUMO's Krauss model\n")
    for line in table(results):
        print(line)
    statuses = first["statuses"]
    print("REACT plans: " + ", ".join(f"{count} {status}" for status, count in
                                      sorted(statuses.items(), key=lambda item: (-item[1], item[0]))))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
