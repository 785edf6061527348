"""SUMO's frames and this project's: headings and angles, front bumpers and body centres,
vehicle classes and participant kinds."""

from __future__ import annotations

import math
from typing import Sequence

from ... import _validate as check

#: Reported speeds down to minus this [m/s] are standstill.
REVERSE_TOLERANCE = 0.5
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
