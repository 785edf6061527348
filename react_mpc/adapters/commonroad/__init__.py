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
the planner's scene (never out of the collision check). An obstacle with a set-based
prediction is a participant at the centre of its occupied set, moving as the centres do,
with the body of the largest set it grows to (so it covers every occupancy); the collision
check uses the sets themselves;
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
must not change up to the goal (beyond it the route stops where it changes); a lane is as
wide as it is narrowest along the route (the :data:`WIDTH_QUANTILE` of its vertex widths —
the planner keeps within that where the lanelet widens, at a junction), and a lane narrower
than a lane can be (a lane that ends), or whose centre line lies more than
:data:`OFFSET_TOLERANCE` from where the widths put it, is refused with a ``ValueError``
naming the lanelet. Markings: CommonRoad's line markings (dashed kinds → dashed, solid kinds
and solid-dashed → solid, curbs → road edge), the most restrictive along the route; where
a file has none, dashed between the lanes, solid where a lane of the opposite direction
lies beyond, else road edge. Lanes of the opposite direction are not part of the road (the
ego does not plan into them; their traffic is among the participants).

**Time.** The planner steps at ``planner.parameters.dt`` (0.1 s); a scenario may have any
time step. The ego moves in sub-steps no longer than the planner's step (one per time step
of 0.1 s or less, three per time step of 0.25 s) and is planned for at the first sub-step at
or after each of the planner's instants — every time step at 0.1 s, every second one at
0.05 s, 0.08 and 0.12 s apart at 0.04 s — holding the plan's first control until the next
plan; between two of the file's time steps the obstacles are linear in time, and the
predictions are sampled a planner step apart. States, collisions and the goal are checked
at the file's time steps. The loop runs from the planning problem's initial time step until
the goal is reached, a collision, or the end of the goal's time interval; a planning problem
without a goal state drives the route until the last recorded obstacle state, at least
:data:`NO_GOAL_DURATION`. The desired speed follows the route and the goal at each step
(:class:`DesiredSpeed`): the lanelets' speed limits (commonroad-io's
``TrafficSignInterpreter``), else the faster of the initial speed and the traffic around;
fast enough to reach the goal's positions before its time window closes and slow enough to
be in them when it opens; within the goal's velocity interval once the goal is near.

**The ego's own recording.** Files of criticality data sets keep the ego among the
obstacles. An obstacle whose occupancy at the initial time step covers more than
:data:`OWN_RECORDING_SHARE` of the ego's body, heading within :data:`OWN_RECORDING_HEADING`
of the ego, is the ego itself (no other road user can be there short of a collision before
the start): it is left out of the scene and of the collision check, with a warning, and
named in ``run.left_out`` and by the runner.

**Collisions.** A collision is an overlap of the ego's rectangle with an obstacle's exact
occupancy at a time step, and ends the run; ``run.rear_ended`` says the obstacle ran into
the ego from behind (behind it, overlapping sideways, heading its way and faster): recorded
obstacles do not react, so an ego slower than the recording's can be struck.

**Solution.** :func:`solution_of` turns a run into a ``commonroad.common.solution.Solution``
with one KS trajectory (``position`` the centre of gravity, ``steering_angle`` the angle in
force, ``velocity`` the rear axle's speed v·cos β, ``orientation`` in (−π, π]); the
planner's bicycle is the KS model with its reference point moved to the centre of gravity,
so the states are consistent with the KS model of the planner's wheelbase.
:func:`write_solution` writes it atomically with ``CommonRoadSolutionWriter``.

**Modules.** ``reading`` (the shipped scenarios, the file reader), ``obstacles``
(:class:`ObstacleTracks`), ``road`` (:func:`route_of`, :func:`road_from_lanelets`),
``driver`` (the ego, :class:`CommonRoadDriver`), ``speed`` (:class:`DesiredSpeed`), ``run`` (:func:`run_scenario`),
``solution`` (:func:`solution_of`, :func:`write_solution`) and ``cli`` (the command line);
every public name is imported from the package itself.
"""

from .cli import DEFAULT_SCENARIO, main
from .driver import (NO_GOAL_DURATION, OWN_RECORDING_HEADING, OWN_RECORDING_SHARE, SENSOR_RANGE, VEHICLE_TYPE,
                     CommonRoadDriver, initial_ego, own_recordings)
from .speed import DesiredSpeed, Goal, goal_of, speed_limits
from .obstacles import OBSTACLE_KINDS, TRACK, ObstacleTracks, Track, track_of
from .reading import REVERSE_TOLERANCE, load, published_scenarios, shipped_scenarios
from .road import (LINE_MARKINGS, LOOKAHEAD, MAX_ROUTE, MAX_ROUTE_LENGTH, MIN_VERTEX_GAP, OFFSET_TOLERANCE, PATH_SPACINGS,
                   PATH_TOLERANCE, WIDTH_QUANTILE, reference_path, road_from_lanelets, route_of)
from .run import CommonRoadRun, run_scenario
from .solution import COST_FUNCTION, solution_of, write_solution

__all__ = ["COST_FUNCTION", "CommonRoadDriver", "CommonRoadRun", "DEFAULT_SCENARIO", "DesiredSpeed", "Goal",
           "LINE_MARKINGS", "LOOKAHEAD", "MAX_ROUTE", "MAX_ROUTE_LENGTH", "MIN_VERTEX_GAP", "NO_GOAL_DURATION",
           "OBSTACLE_KINDS", "OFFSET_TOLERANCE", "OWN_RECORDING_HEADING", "OWN_RECORDING_SHARE", "ObstacleTracks",
           "PATH_SPACINGS", "PATH_TOLERANCE", "REVERSE_TOLERANCE", "SENSOR_RANGE", "TRACK", "Track", "VEHICLE_TYPE",
           "WIDTH_QUANTILE", "goal_of", "initial_ego", "load", "main", "own_recordings", "published_scenarios",
           "reference_path", "road_from_lanelets", "route_of", "run_scenario", "shipped_scenarios", "solution_of",
           "speed_limits", "track_of", "write_solution"]
