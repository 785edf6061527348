"""What the planner sees of a SUMO simulation: the ego and the participants around it."""

from __future__ import annotations

import math

from ... import _validate as check
from ...scene import MAX_ACCELERATION, EgoState, Participant
from .frames import _speed, centre_of, heading_of, kind_of
from .session import _constants, _present

#: Vehicles and persons within this distance of the ego are its participants [m].
RADIUS = 150.0
#: The widest circle :class:`ReactDriver` accepts for ``radius`` [m].
MAX_RADIUS = 2000.0


def ego_state(sumo, vehicle_id: str, applied: tuple[float, float] | None = None,
              near: float | None = None, *, vehicle_set: str = "sedan") -> EgoState:
    """The planner's ego from SUMO's vehicle ``vehicle_id`` (frames: package docstring).
    ``applied`` is the (acceleration, steering) in force, e.g. the last command; ``near``
    a heading [rad] the ego's is unwrapped to (the last one, so it never jumps by 2π);
    ``vehicle_set`` the ``models/vehicles.toml`` set the planner plans for
    (:attr:`Planner.vehicle_name <react_mpc.planner.Planner.vehicle_name>`)."""
    _present(sumo, vehicle_id)
    v = sumo.vehicle
    length, width = float(v.getLength(vehicle_id)), float(v.getWidth(vehicle_id))
    heading = heading_of(v.getAngle(vehicle_id))
    if near is not None:
        heading = near + math.remainder(heading - near, 2 * math.pi)
    x, y = centre_of(v.getPosition(vehicle_id), heading, length)
    acceleration, steering = (None, None) if applied is None else applied
    return EgoState(x=x, y=y, heading=heading, speed=_speed(v.getSpeed(vehicle_id), f"vehicle {vehicle_id!r}"),
                    acceleration=acceleration, steering=steering, vehicle=vehicle_set, length=length, width=width)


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
