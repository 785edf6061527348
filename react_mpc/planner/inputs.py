"""What :meth:`Planner.step <react_mpc.planner.Planner.step>` refuses beyond the scene
objects' own checks: a scene that is valid on its own but contradicts the planner — an ego
of another vehicle, faster than its vehicle can go, or too far off the road to plan on it.

Each is a ``ValueError`` naming the field and the value, raised before the step changes
anything (docs/robustness.md, "What the planner refuses", and its design choices).
"""

from __future__ import annotations

from ..params import VehicleParameters, vehicle_parameters
from ..resources import load_toml
from ..scene import EgoState
from ..traffic import Traffic

#: An ego speed up to this fraction above its vehicle's ``max_speed`` is planned (braked
#: back to it); faster is refused. Room for what a real ego reports near its top speed: a
#: speed sensor's noise, the plant's own overshoot (an acceleration released at the jerk
#: limit carries it a²/2j, 0.3 m/s for the sedan, past it), a downhill road.
SPEED_TOLERANCE = 0.1

#: An ego whose centre lies farther beyond the road's edge than this many widths of the
#: edge's lane is refused: the road is not the ego's. Within it the planner brings the ego
#: back onto the road (a hard shoulder, a lay-by, a map offset; measured up to 10 m beyond
#: a 3.5 m lane's edge: on the road within 6 s); 50 m off it stopped beside the road after
#: 36 failed solves.
OFF_ROAD_LANES = 3.0


def vehicle_sets(vehicle: VehicleParameters) -> tuple[str, ...]:
    """The ``models/vehicles.toml`` sets whose parameters are ``vehicle``'s (none for a
    vehicle of the user's own parameters)."""
    return tuple(name for name in load_toml("models", "vehicles.toml") if vehicle_parameters(name) == vehicle)


def check_vehicle(ego: EgoState, sets: tuple[str, ...]) -> None:
    """``ego.vehicle`` must be the planner's vehicle set (``sets``: :func:`vehicle_sets`
    of the planner's vehicle; empty, the planner's own parameters, takes any)."""
    if sets and ego.vehicle not in sets:
        raise ValueError(f"ego.vehicle is {ego.vehicle!r} but this planner plans for the {sets[0]!r} "
                         f"(Planner(vehicle={sets[0]!r})): its model, limits and top speed are another "
                         f"vehicle's; build the planner with Planner(vehicle={ego.vehicle!r})")


def check_speed(ego: EgoState, vehicle: VehicleParameters) -> None:
    """``ego.speed`` at most :data:`SPEED_TOLERANCE` above the vehicle's top speed."""
    limit = vehicle.max_speed * (1.0 + SPEED_TOLERANCE)
    if ego.speed > limit:
        raise ValueError(f"ego.speed {ego.speed:g} m/s is faster than the vehicle can go: its max_speed is "
                         f"{vehicle.max_speed:g} m/s (Planner.vehicle), and up to {limit:g} m/s "
                         f"(SPEED_TOLERANCE = {SPEED_TOLERANCE:.0%} above it) is planned")


def check_on_road(traffic: Traffic) -> None:
    """The ego's centre no farther beyond the road's edge than :data:`OFF_ROAD_LANES`
    widths of the edge's lane."""
    road, d = traffic.road, traffic.me.d
    edges = road.boundaries()
    right, left = edges[0][0], edges[-1][0]
    beyond, lane, side = (d - left, road.lanes[-1], "left") if d > left else (right - d, road.lanes[0], "right")
    bound = OFF_ROAD_LANES * lane.width
    if beyond > bound:
        ego = traffic.ego
        raise ValueError(f"ego (x, y) = ({ego.x:.10g}, {ego.y:.10g}) lies {beyond:.4g} m beyond the road's "
                         f"{side} edge (d = {d:.4g} m from its reference path): more than OFF_ROAD_LANES = "
                         f"{OFF_ROAD_LANES:g} widths of the edge's lane ({bound:g} m), so the road is not the "
                         "ego's; pass the road the ego is on")


__all__ = ["OFF_ROAD_LANES", "SPEED_TOLERANCE", "check_on_road", "check_speed", "check_vehicle",
           "vehicle_sets"]
