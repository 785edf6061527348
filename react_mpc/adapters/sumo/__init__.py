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

**Modules.** ``frames`` (headings, angles, bumpers and classes), ``session`` (the API to talk
to, SUMO's programs, starting SUMO), ``scene`` (:func:`ego_state`, :func:`participants`),
``road`` (:func:`road_of`), ``driver`` (:func:`command`, :class:`ReactDriver`), ``network``
(:func:`highway`, :func:`routes`), ``runner`` (:func:`run`) and ``cli`` (the command line);
every public name is imported from the package itself.
"""

from .cli import main
from .driver import ReactDriver, command, state_at
from .frames import OFF_ROAD, REVERSE_TOLERANCE, VCLASS_KINDS, angle_of, centre_of, front_of, heading_of, kind_of
from .network import EDGE_LENGTH, TRAFFIC_TYPES, highway, routes
from .road import AHEAD, BEHIND, road_along, road_edges, road_of
from .runner import END_MARGIN, WARM_UP, emergency_braking, run, table
from .scene import MAX_RADIUS, RADIUS, ego_state, participants, subscribe, unsubscribe
from .session import binary, connection, start

__all__ = ["AHEAD", "BEHIND", "EDGE_LENGTH", "END_MARGIN", "MAX_RADIUS", "OFF_ROAD", "RADIUS", "REVERSE_TOLERANCE",
           "ReactDriver", "TRAFFIC_TYPES", "VCLASS_KINDS", "WARM_UP", "angle_of", "binary", "centre_of", "command",
           "connection", "ego_state", "emergency_braking", "front_of", "heading_of", "highway", "kind_of", "main",
           "participants", "road_along", "road_edges", "road_of", "routes", "run", "start", "state_at", "subscribe",
           "table", "unsubscribe"]
