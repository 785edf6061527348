"""The CommonRoad adapter: roads from lanelets, obstacles and their predictions, a closed
loop on a shipped scenario, the solution file read back by commonroad-io, and the runner."""

import math

import numpy as np
import pytest

pytest.importorskip("commonroad", reason='the CommonRoad adapter needs the commonroad extra: '
                                         'pip install "react-mpc[commonroad]"')

from commonroad.common.common_lanelet import LineMarking  # noqa: E402
from commonroad.common.solution import CommonRoadSolutionReader  # noqa: E402
from commonroad.geometry.obstacle_shapes.circle_obstacle_shape import CircleObstacleShape  # noqa: E402
from commonroad.geometry.obstacle_shapes.rect_obstacle_shape import RectObstacleShape  # noqa: E402
from commonroad.prediction.prediction import TrajectoryPrediction  # noqa: E402
from commonroad.scenario.lanelet import Lanelet, LaneletNetwork  # noqa: E402
from commonroad.scenario.obstacle import DynamicObstacle, ObstacleType  # noqa: E402
from commonroad.scenario.state import CustomState, InitialState, PMState  # noqa: E402
from commonroad.scenario.trajectory import Trajectory  # noqa: E402

from react_mpc import Planner  # noqa: E402
from react_mpc.adapters import commonroad as adapter  # noqa: E402

CURVED = "ZAM_ReactCurvedCutIn-1_1_T-1"
STOPPED = "ZAM_ReactStoppedCar-1_1_T-1"


@pytest.fixture(scope="module")
def planner():
    return Planner()


@pytest.fixture(scope="module")
def curved():
    return adapter.load(adapter.shipped_scenarios()[CURVED])


@pytest.fixture(scope="module")
def run(curved, planner):
    return adapter.run_scenario(curved, planner)


def _problem(pair):
    return next(iter(pair[1].planning_problem_dict.values()))


# --- the shipped files ----------------------------------------------------------------------

def test_the_shipped_scenarios_are_small_commonroad_files_at_the_planners_step():
    shipped = adapter.shipped_scenarios()
    assert set(shipped) == {CURVED, STOPPED}
    for name, path in shipped.items():
        assert path.stat().st_size < 300_000, name
        scenario, problems = adapter.load(path)
        assert str(scenario.scenario_id) == name and scenario.dt == pytest.approx(0.1)
        assert len(problems.planning_problem_dict) == 1
        assert "make_scenarios.py with commonroad-io" in path.read_text(encoding="utf-8")[:600]  # provenance
    with pytest.raises(FileNotFoundError, match="no such CommonRoad file"):
        adapter.load(path.with_name("missing.xml"))


# --- the road -------------------------------------------------------------------------------

def test_the_road_follows_the_route_and_a_lanelet_to_the_left_is_the_lane_to_the_left(curved):
    scenario, _ = curved
    network = scenario.lanelet_network
    problem = _problem(curved)
    route = adapter.route_of(network, problem.initial_state.position, problem.initial_state.orientation, problem.goal)
    assert route == (101, 102, 103)  # the right lane, towards the goal lanelet 103
    road = adapter.road_from_lanelets(network, route)
    assert len(road.lanes) == 2 and all(lane.width == pytest.approx(3.5, abs=1e-3) for lane in road.lanes)
    assert (road.lanes[0].right, road.lanes[0].left, road.lanes[1].left) == ("solid", "dashed", "solid")
    for lanelet_id, lane in ((102, 0), (202, 1), (103, 0), (203, 1)):  # 2xx lie left of 1xx in the file
        for x, y in network.find_lanelet_by_id(lanelet_id).center_vertices[1:-1:7]:
            assert road.lane_index(x, y) == lane, (lanelet_id, x, y)
    # the curved centre line: on it, with the arc's curvature (1/300 m) and the lanelet's direction
    arc = network.find_lanelet_by_id(102)
    s, d = road.to_frame(*arc.center_vertices.T)
    assert np.max(np.abs(d)) <= adapter.PATH_TOLERANCE  # 2 cm where the straight meets the arc
    inner = s[(s > 72.0) & (s < 248.0)]  # the path's 10 m segments round off the arc's ends
    assert road.curvature_along(inner) == pytest.approx(np.full(inner.shape, 1 / 300), rel=0.02)
    # straight there: a radius above 100 km (the arc chain may round a straight off by millimetres)
    assert road.curvature_along(np.array([20.0, 330.0])) == pytest.approx([0.0, 0.0], abs=1e-5)
    x, y = arc.center_vertices[40]  # 80 m into the arc, which starts 60 m along the road
    assert float(road.heading_at(x, y)) == pytest.approx(80.0 / 300.0, abs=1e-3)
    assert float(road.to_frame(x, y)[0]) == pytest.approx(140.0, abs=0.01)


def _strip(lanelet_id, y_right, width, length=100.0, x0=0.0, **kwargs):
    """A straight lanelet along +x between y_right and y_right + width, from x0."""
    x = np.linspace(x0, x0 + length, 11)
    line = lambda y: np.column_stack([x, np.full_like(x, y)])  # noqa: E731
    return Lanelet(line(y_right + width), line(y_right + width / 2), line(y_right), lanelet_id, **kwargs)


def _network(*lanelets):
    network = LaneletNetwork()
    for lanelet in lanelets:
        network.add_lanelet(lanelet)
    return network


def test_lanes_beside_the_route_keep_their_widths_and_sides_and_markings_are_inferred():
    # three lanes of 3.0, 3.5 and 3.75 m; the route in the middle one; an oncoming lane left of them
    network = _network(
        _strip(1, -4.75, 3.0, adjacent_left=2, adjacent_left_same_direction=True),
        _strip(2, -1.75, 3.5, adjacent_right=1, adjacent_right_same_direction=True, adjacent_left=3,
               adjacent_left_same_direction=True),
        _strip(3, 1.75, 3.75, adjacent_right=2, adjacent_right_same_direction=True, adjacent_left=4,
               adjacent_left_same_direction=False, line_marking_left_vertices=LineMarking.SOLID_SOLID),
        _strip(4, 5.5, 3.5, adjacent_left=3, adjacent_left_same_direction=False))
    road = adapter.road_from_lanelets(network, [2])
    assert road.is_straight
    assert [lane.width for lane in road.lanes] == pytest.approx([3.0, 3.5, 3.75])
    assert [lane.offset for lane in road.lanes] == pytest.approx([-3.25, 0.0, 3.625])
    assert road.lane_index(50.0, -3.25) == 0 and road.lane_index(50.0, 3.6) == 2 and road.lane_index(50.0, 7.0) is None
    # no marking in the file: dashed between the lanes, road edge on the right; the double line on the left
    assert [m for _, m in road.boundaries()] == ["road_edge", "dashed", "dashed", "solid"]


def test_what_a_road_cannot_represent_is_refused_naming_the_lanelet():
    with pytest.raises(ValueError, match="lanelet 12: 0 lane.* right and 0 left of the route, but 0 and 1"):
        adapter.road_from_lanelets(_network(
            _strip(11, 0.0, 3.5, successor=[12], adjacent_left=21, adjacent_left_same_direction=True),
            _strip(21, 3.5, 3.5, adjacent_right=11, adjacent_right_same_direction=True),
            _strip(12, 0.0, 3.5, x0=100.0, predecessor=[11])), [11, 12])
    # a lane is as wide as it is narrowest along the route (the planner keeps within it) …
    narrowing = Lanelet(np.array([[0.0, 3.5], [50.0, 3.5], [100.0, 2.5]]), np.array([[0.0, 1.75], [50.0, 1.75],
                        [100.0, 1.25]]), np.zeros((3, 2)) + [[0.0, 0.0], [50.0, 0.0], [100.0, 0.0]], 5)
    assert [lane.width for lane in adapter.road_from_lanelets(_network(narrowing), [5]).lanes] == [2.5]
    widening = _network(_strip(40, 0.0, 3.5, successor=[41]), _strip(41, -0.3, 4.1, x0=100.0, predecessor=[40],
                                                                      successor=[42]),
                        _strip(42, -1.25, 6.0, x0=200.0, predecessor=[41]))  # a junction's wide lanelet, one centre
    assert [lane.width for lane in adapter.road_from_lanelets(widening, [40, 41, 42]).lanes] == [3.5]
    # … and a lane that ends along it (narrower than any lane) is refused, naming the lanelet
    ending = Lanelet(np.array([[0.0, 3.5], [50.0, 3.5], [100.0, 0.5]]), np.array([[0.0, 1.75], [50.0, 1.75],
                     [100.0, 0.25]]), np.zeros((3, 2)) + [[0.0, 0.0], [50.0, 0.0], [100.0, 0.0]], 6)
    with pytest.raises(ValueError, match="lanelet 6: width 0.50 m, narrower than a lane can be"):
        adapter.road_from_lanelets(_network(ending), [6])
    with pytest.raises(ValueError, match="lanelet 31 is not a successor of lanelet 30"):
        adapter.road_from_lanelets(_network(_strip(30, 0.0, 3.5), _strip(31, 0.0, 3.5, x0=100.0)), [30, 31])
    with pytest.raises(ValueError, match="lanelet 7: not in the lanelet network"):
        adapter.road_from_lanelets(_network(_strip(30, 0.0, 3.5)), [7])
    with pytest.raises(ValueError, match=r"initial position \(0, 50\) is on no lanelet"):
        adapter.route_of(_network(_strip(30, 0.0, 3.5)), np.array([0.0, 50.0]), 0.0)


def test_unevenly_spaced_vertices_keep_the_curve_s_curvature():
    # ReferencePath.through alone takes its tangents from the neighbours' chords: exact only
    # for evenly spaced points; map vertices are not (here 1 to 6 m apart on a 300 m circle)
    s = np.cumsum(np.r_[0.0, np.random.default_rng(0).uniform(1.0, 6.0, 60)])
    points = np.column_stack([300.0 * np.sin(s / 300.0), 300.0 * (1 - np.cos(s / 300.0))])
    path = adapter.reference_path(points)
    inside = np.linspace(10.0, path.length - 10.0, 50)
    assert path.curvature_along(inside) == pytest.approx(np.full(inside.shape, 1 / 300), rel=0.05)
    assert np.max(np.abs(path.to_frame(*points.T)[1])) <= adapter.PATH_TOLERANCE
    assert len(path.segments) < len(points) / 2  # coarser than the vertices: the planner's queries are faster


# --- obstacles and predictions ----------------------------------------------------------------

def test_obstacles_are_participants_with_their_recorded_pose_and_size(curved):
    scenario, _ = curved
    traffic = adapter.ObstacleTracks(scenario)
    for k in (0, 40, 150):
        others = {p.id: p for p in traffic.participants(k)}
        assert set(others) == {1001, 1002}
        for obstacle in scenario.dynamic_obstacles:
            state, p = obstacle.state_at_time(k), others[obstacle.obstacle_id]
            assert (p.kind, p.length, p.width) == ("car", pytest.approx(4.5), pytest.approx(1.8))
            assert (p.x, p.y) == pytest.approx(tuple(state.position), abs=1e-9)  # the rectangle's centre
            assert p.heading == pytest.approx(state.orientation, abs=1e-9)
            assert p.speed == pytest.approx(state.velocity, abs=1e-9)
    assert traffic.participants(151) == []  # the trajectories end at 150: the obstacles are gone
    assert {p.id for p in traffic.participants(0, near=(10.0, 0.0), within=30.0)} == {1002}  # 10 m ahead, not 60
    scenario, _ = adapter.load(adapter.shipped_scenarios()[STOPPED])
    parked = [p for p in adapter.ObstacleTracks(scenario).participants(200) if p.id == 2001]
    assert len(parked) == 1 and (parked[0].kind, parked[0].speed, parked[0].x) == ("static_obstacle", 0.0, 120.0)


def test_predictions_are_the_recorded_motion_then_constant_velocity(curved):
    scenario, _ = curved
    traffic = adapter.ObstacleTracks(scenario)
    cutter = scenario.obstacle_by_id(1002)
    order = [p.id for p in traffic.participants(20)]
    predicted = dict(zip(order, traffic.predictions(20, horizon=30, stride=1)))[1002]
    assert predicted.shape == (31, 4)
    for j in (0, 12, 30):  # mid lane change: the recorded positions, headings and speeds
        state = cutter.state_at_time(20 + j)
        assert predicted[j] == pytest.approx([*state.position, state.orientation, state.velocity], abs=1e-9)
    late = dict(zip([p.id for p in traffic.participants(140)], traffic.predictions(140, horizon=30, stride=2)))[1002]
    end = cutter.state_at_time(150)
    assert late[5, :2] == pytest.approx(end.position)  # 140 + 2·5 = 150, the last recorded state
    step = end.velocity * 0.2 * np.array([math.cos(end.orientation), math.sin(end.orientation)])
    assert np.diff(late[5:, :2], axis=0) == pytest.approx(np.tile(step, (25, 1)))  # then straight on
    assert late[5:, 3] == pytest.approx(np.full(26, end.velocity))


def _obstacle(shape, states, obstacle_type=ObstacleType.CAR):
    initial = InitialState(time_step=0, yaw_rate=0.0, slip_angle=0.0, acceleration=0.0, **states[0])
    trajectory = Trajectory(1, [CustomState(time_step=k, **s) for k, s in enumerate(states[1:], 1)])
    return DynamicObstacle(7, obstacle_type, shape, initial, TrajectoryPrediction(trajectory, shape))


def test_the_participant_is_the_shapes_centre_and_reversing_faces_the_other_way():
    # origin on the rear axle, 1.5 m behind the rectangle's centre
    heading = 0.5
    states = [dict(position=np.array([10.0, 2.0]) + k * np.array([math.cos(heading), math.sin(heading)]),
                   orientation=heading, velocity=10.0) for k in range(3)]
    track = adapter.track_of(_obstacle(RectObstacleShape(length=5.0, width=2.0, origin_x_shift=-1.5), states), 0.1)
    x, y, h, speed, _, _, length, width = track.rows[0]
    assert (x, y) == pytest.approx((10.0 + 1.5 * math.cos(heading), 2.0 + 1.5 * math.sin(heading)))
    assert (h, speed, length, width) == pytest.approx((heading, 10.0, 5.0, 2.0))
    # a cyclist, a circle: the square around it; reversing at 2 m/s: facing back at +2 m/s
    states = [dict(position=np.array([-0.2 * k, 0.0]), orientation=0.0, velocity=-2.0) for k in range(3)]
    track = adapter.track_of(_obstacle(CircleObstacleShape(radius=0.4), states, ObstacleType.BICYCLE), 0.1)
    p = track.participant(1)
    assert (p.kind, p.length, p.width, p.speed) == pytest.approx(("cyclist", 0.8, 0.8, 2.0), abs=1e-6)
    assert math.cos(p.heading) == pytest.approx(-1.0) and p.velocity == pytest.approx([-2.0, 0.0])
    # measurement noise just below zero is standstill, heading kept
    states = [dict(position=np.array([0.0, 0.0]), orientation=0.3, velocity=-0.2) for _ in range(2)]
    p = adapter.track_of(_obstacle(RectObstacleShape(length=4.0, width=1.8), states), 0.1).participant(0)
    assert (p.speed, p.heading) == (0.0, pytest.approx(0.3))


def test_a_set_based_prediction_is_a_participant_covering_every_occupancy_of_its_set(planner):
    import shapely
    from commonroad.geometry.occupancy.rect_occupancy import RectOccupancy
    from commonroad.prediction.prediction import SetBasedPrediction

    # a car 40 m ahead at 10 m/s whose predicted set grows 0.1 m longer and wider each step
    shape = RectObstacleShape(length=4.5, width=1.8)
    initial = InitialState(time_step=0, position=np.array([50.0, 0.0]), orientation=0.0, velocity=10.0,
                           acceleration=0.0, yaw_rate=0.0, slip_angle=0.0)
    sets = {k: RectOccupancy(shapely.Point(50.0 + k, 0.0), width=1.8 + 0.1 * k, length=4.5 + 0.1 * k, orientation=0.0)
            for k in range(1, 41)}  # time step → the set occupied then
    obstacle = DynamicObstacle(12, ObstacleType.CAR, shape, initial, SetBasedPrediction(1, sets))
    track = adapter.track_of(obstacle, 0.1)
    p = track.participant(20)
    assert (p.x, p.y, p.speed, p.heading) == pytest.approx((70.0, 0.0, 10.0, 0.0), abs=1e-6)
    assert (p.length, p.width) == pytest.approx((8.5, 5.8))  # the last, largest occupancy's
    assert len(track.rows) == 41 and track.shapes[40].area == pytest.approx(8.5 * 5.8)  # the exact set
    # in the closed loop: the ego (20 m/s, 40 m behind the set's start) keeps clear of the growing set
    scenario, problems = adapter.load(adapter.shipped_scenarios()[STOPPED])
    scenario.add_objects(obstacle)
    run = adapter.run_scenario((scenario, problems), planner, max_steps=40)
    assert run.collision is None and run.min_gap > 0.5


def test_a_point_mass_trajectory_gets_its_heading_from_its_velocity():
    shape = RectObstacleShape(length=4.0, width=1.8)
    initial = InitialState(time_step=0, position=np.array([0.0, 0.0]), orientation=math.pi / 4, velocity=math.sqrt(2),
                           acceleration=0.0, yaw_rate=0.0, slip_angle=0.0)
    states = [PMState(time_step=k, position=np.array([0.1 * k, 0.1 * k]), velocity=1.0, velocity_y=1.0)
              for k in range(1, 4)]
    obstacle = DynamicObstacle(8, ObstacleType.CAR, shape, initial, TrajectoryPrediction(Trajectory(1, states), shape))
    p = adapter.track_of(obstacle, 0.1).participant(2)
    assert (p.heading, p.speed) == pytest.approx((math.pi / 4, math.sqrt(2)))


# --- the closed loop and the solution ---------------------------------------------------------

def test_the_planner_drives_the_curved_cut_in_to_its_goal_without_a_collision(run):
    assert run.collision is None and run.min_gap > 2.0
    assert run.goal_reached and run.goal_time_step == run.time_steps[-1] <= run.end_time_step
    # the ego makes room for car 1002 cutting in on the curve: never closer than 5 m to it
    assert run.min_gap > 5.0
    assert not {"error", "non_finite", "defect"} & {plan.status for plan in run.plans}
    assert run.desired_speed == 25.0 and set(run.desired_speeds) == {25.0}
    assert 15.0 <= run.states[-1, 3] <= 30.0  # the goal's velocity interval
    _, d = run.road.to_frame(run.states[:, 0], run.states[:, 1])
    assert np.max(np.abs(d)) < 0.5  # kept its lane round the curve
    assert len(run.states) == len(run.steering) == run.steps + 1 == len(run.controls) + 1 == len(run.plans) + 1
    assert "goal reached at time step" in repr(run) and "no collision" in repr(run)


def test_the_solution_file_reads_back_with_commonroad_io(run, curved, tmp_path):
    path = adapter.write_solution(run, tmp_path / "solution.xml")
    assert [p.name for p in tmp_path.iterdir()] == ["solution.xml"]  # written atomically: no temporary left
    solution = CommonRoadSolutionReader.open(str(path))
    assert solution.benchmark_id == f"KS2:WX1:{CURVED}:2020a"
    trajectory = solution.planning_problem_solutions[0].trajectory
    assert [s.time_step for s in trajectory.state_list] == list(run.time_steps)
    assert np.array([s.position for s in trajectory.state_list]) == pytest.approx(run.states[:, :2])
    assert [s.steering_angle for s in trajectory.state_list] == pytest.approx(run.steering)
    beta = np.arctan(run.lr / run.wheelbase * np.tan(run.steering))
    assert [s.velocity for s in trajectory.state_list] == pytest.approx(run.states[:, 3] * np.cos(beta))
    assert _problem(curved).goal_reached(trajectory)[0]  # commonroad-io's own goal check
    other = adapter.solution_of(run, vehicle_type="FORD_ESCORT", cost_function="SM1")
    assert other.benchmark_id == f"KS1:SM1:{CURVED}:2020a"
    with pytest.raises(ValueError, match="cost_function must be one of .* got 'XX9'"):
        adapter.solution_of(run, cost_function="XX9")
    with pytest.raises(ValueError, match="vehicle_type must be one of"):
        adapter.solution_of(run, vehicle_type="BICYCLE")


def test_the_ego_brakes_for_the_broken_down_car(planner):
    run = adapter.run_scenario(adapter.shipped_scenarios()[STOPPED], planner, max_steps=60)
    assert run.steps == 60 and run.collision is None
    assert 2 in run.levels and run.states[-1, 3] < run.states[0, 3] - 5.0


def _resampled(pair, dt):
    """The scenario of ``pair`` (recorded every 0.1 s) recorded every ``dt``: each obstacle's
    states linear in time between the recorded ones, the goal's time interval in the new steps."""
    from commonroad.common.util import Interval
    from commonroad.planning.goal import GoalRegion
    from commonroad.planning.planning_problem import PlanningProblem, PlanningProblemSet
    from commonroad.scenario.scenario import Scenario

    scenario, problems = pair
    ratio = scenario.dt / dt
    out = Scenario(dt, scenario.scenario_id)
    out.add_objects(scenario.lanelet_network)
    names = ("position", "orientation", "velocity", "acceleration")
    for obstacle in scenario.dynamic_obstacles:
        recorded = [obstacle.initial_state, *obstacle.prediction.trajectory.state_list]
        table = np.array([[*s.position, s.orientation, s.velocity, s.acceleration] for s in recorded])
        t = np.arange(len(recorded))
        steps = int(math.floor((len(recorded) - 1) * ratio + 1e-9))
        rows = np.column_stack([np.interp(np.arange(steps + 1) / ratio, t, column) for column in table.T])
        state = lambda k: dict(position=rows[k, :2], orientation=rows[k, 2], velocity=rows[k, 3],  # noqa: E731
                               acceleration=rows[k, 4])
        initial = InitialState(time_step=0, yaw_rate=0.0, slip_angle=0.0, **state(0))
        trajectory = Trajectory(1, [CustomState(time_step=k, **state(k)) for k in range(1, steps + 1)])
        out.add_objects(DynamicObstacle(obstacle.obstacle_id, obstacle.obstacle_type, obstacle.obstacle_shape, initial,
                                        TrajectoryPrediction(trajectory, obstacle.obstacle_shape)))
    problem = _problem(pair)
    goal = [CustomState(**{**{n: getattr(g, n) for n in g.attributes},
                           "time_step": Interval(0, int(g.time_step.end * ratio))}) for g in problem.goal.state_list]
    region = GoalRegion(goal, dict(problem.goal.lanelets_of_goal_position))
    return out, PlanningProblemSet([PlanningProblem(problem.planning_problem_id, problem.initial_state, region)])


def test_any_scenario_step_is_driven_and_planned_at_the_planners_step(curved, planner, run):
    # 0.04 s (2.5 time steps a planner step: plans 0.08 and 0.12 s apart) and 0.25 s (the ego moved
    # in three sub-steps, the obstacles linear in time between two of the file's)
    # time step 10 of 0.04 s is 0.4 s: the predictions a planner step apart are the file's states 4 … 8
    traffic = adapter.ObstacleTracks(_resampled(curved, 0.04)[0])
    predicted = dict(zip([p.id for p in traffic.participants(10)], traffic.predictions(10, horizon=4, stride=2.5)))
    car = next(o for o in curved[0].dynamic_obstacles if o.obstacle_id == 1001)
    recorded = [car.state_at_time(k) for k in range(4, 9)]
    assert predicted[1001][:, :2] == pytest.approx(np.array([s.position for s in recorded]), abs=5e-3)
    assert predicted[1001][:, 3] == pytest.approx([s.velocity for s in recorded])
    for dt, common in ((0.04, 5), (0.25, 2)):  # 0.2 s and 0.5 s: instants both runs have
        pair = _resampled(curved, dt)
        assert adapter.CommonRoadDriver(planner, pair[0], _problem(pair)).stride == pytest.approx(0.1 / dt)
        resampled = adapter.run_scenario(pair, planner, max_steps=round(6.0 / dt))  # through the cut-in
        assert resampled.collision is None and resampled.dt == dt and resampled.min_gap > 5.0
        assert len(resampled.plans) == 60  # one at each 0.1 s instant of the 6 s, none twice
        n = min(len(resampled.states) // common, len(run.states) // round(common * dt / 0.1))
        mine = resampled.states[::common][:n]
        reference = run.states[::round(common * dt / 0.1)][:n]
        assert np.max(np.hypot(*(mine[:, :2] - reference[:, :2]).T)) < 1.0
        assert np.max(np.abs(mine[:, 3] - reference[:, 3])) < 0.5
    scenario, problems = adapter.load(adapter.shipped_scenarios()[CURVED])
    scenario.dt = 0.05
    assert adapter.CommonRoadDriver(planner, scenario, _problem((scenario, problems))).stride == 2
    with pytest.raises(ValueError, match="planning_problem_id 9: not in the file"):
        adapter.run_scenario(curved, planner, planning_problem_id=9)
    with pytest.raises(ValueError, match="max_steps must be a whole number >= 1"):
        adapter.run_scenario(curved, planner, max_steps=0)
    with pytest.raises(ValueError, match="desired_speed must be a finite speed >= 0"):
        adapter.run_scenario(curved, planner, desired_speed=-3.0)


def _with(pair, *, goal=True, recording=None):
    """``pair`` with its planning problem's goal states dropped (``goal=False``) and/or a car
    added whose first state is ``recording`` (x, y, heading, speed), driving straight on."""
    from commonroad.planning.goal import GoalRegion
    from commonroad.planning.planning_problem import PlanningProblem, PlanningProblemSet

    scenario, problems = pair
    problem = _problem(pair)
    if recording is not None:
        x, y, heading, speed = recording
        states = [dict(position=np.array([x, y]) + speed * 0.1 * k * np.array([math.cos(heading), math.sin(heading)]),
                       orientation=heading, velocity=speed) for k in range(80)]
        obstacle = _obstacle(RectObstacleShape(length=4.5, width=1.8), states)
        scenario.add_objects(obstacle)
    region = problem.goal if goal else GoalRegion([])
    return scenario, PlanningProblemSet([PlanningProblem(problem.planning_problem_id, problem.initial_state, region)])


def test_a_driver_with_a_held_desired_speed_pickles(planner, curved):
    import pickle

    driver = adapter.CommonRoadDriver(planner, curved[0], _problem(curved), desired_speed=12.0)
    assert driver.desired_speed == 12.0
    copy = pickle.loads(pickle.dumps(driver.desired))
    assert copy(None, 0) == 12.0


def test_a_planning_problem_without_a_goal_state_drives_the_route(planner, capsys):
    pair = _with(adapter.load(adapter.shipped_scenarios()[STOPPED]), goal=False)
    run = adapter.run_scenario(pair, planner, max_steps=15)
    assert not run.has_goal and not run.goal_reached and run.collision is None and run.steps == 15
    assert run.end_time_step == 260  # while the obstacles are recorded (the car passing: to time step 260)
    assert "no goal state (drove the route)" in repr(run)
    assert run.route == (101, 102, 103) and run.states[-1, 0] > run.states[0, 0] + 25.0  # on along the lane


def test_the_ego_s_own_recording_is_left_out_and_any_other_car_on_it_is_a_collision(planner, caplog):
    # criticality data sets keep the ego among the obstacles: a car on the ego's start at its speed
    pair = _with(adapter.load(adapter.shipped_scenarios()[STOPPED]), recording=(10.0, 0.0, 0.0, 20.0))
    with caplog.at_level("WARNING"):
        run = adapter.run_scenario(pair, planner, max_steps=10)
    assert run.left_out == (7,) and run.collision is None and run.steps == 10
    assert "obstacle 7 left out: the ego's own recording" in caplog.text
    assert 7 not in [p.id for p in adapter.CommonRoadDriver(planner, *pair[:1], _problem(pair)).traffic.participants(5)]
    # a car 3 m ahead covers a third of the ego: a car, not the ego — a collision at the start
    pair = _with(adapter.load(adapter.shipped_scenarios()[STOPPED]), recording=(13.0, 0.0, 0.0, 20.0))
    run = adapter.run_scenario(pair, planner, max_steps=10)
    assert run.left_out == () and run.collision == 7 and run.collision_time_step == 0
    # nor is a car on the ego's start facing the other way
    pair = _with(adapter.load(adapter.shipped_scenarios()[STOPPED]), recording=(10.0, 0.0, math.pi, 0.0))
    assert adapter.CommonRoadDriver(planner, pair[0], _problem(pair)).left_out == ()


def test_a_collision_says_when_a_recorded_obstacle_ran_into_the_ego_from_behind(planner):
    # recorded obstacles do not react: a car 10 m behind at 30 m/s runs into the ego (20 m/s)
    pair = _with(adapter.load(adapter.shipped_scenarios()[STOPPED]), recording=(0.0, 0.0, 0.0, 30.0))
    run = adapter.run_scenario(pair, planner, max_steps=20)
    assert run.collision == 7 and run.rear_ended and "(from behind)" in repr(run)
    # the ego running into a car stopped 8 m ahead is no such thing
    pair = _with(adapter.load(adapter.shipped_scenarios()[STOPPED]), recording=(18.0, 0.0, 0.0, 0.0))
    run = adapter.run_scenario(pair, planner, max_steps=20)
    assert run.collision == 7 and not run.rear_ended and "from behind" not in repr(run)


def test_a_rear_end_is_contact_at_the_ego_s_rear_not_a_side_swipe():
    from react_mpc.adapters.commonroad.run import _from_behind

    def car(x, y, speed=25.0, heading=0.0):  # a 4.5 m × 1.8 m car's track row at time step 0
        rows = np.array([[x, y, heading, speed, 0.0, 0.0, 4.5, 1.8]])
        return adapter.Track(9, "car", 0, rows, (None,))

    ego = np.array([0.0, 0.0, 0.0, 20.0])  # the ego, 4.5 m long, 1.8 m wide, at 20 m/s
    assert _from_behind(car(-4.0, 0.2), 0, ego, 4.5, 1.8)  # its front 0.25 m into the ego's rear
    assert not _from_behind(car(-2.0, 1.7), 0, ego, 4.5, 1.8)  # beside: the ego changing lanes into it
    assert not _from_behind(car(-4.0, 0.2, speed=15.0), 0, ego, 4.5, 1.8)  # slower: the ego reversed into it?
    assert not _from_behind(car(-4.0, 0.2, heading=math.pi / 2), 0, ego, 4.5, 1.8)  # across: a side impact


def _speed_scene(*, limit=None, goal=None, start=(10.0, 1.75, 10.0)):
    """A straight lane of three 100 m lanelets (1 → 2 → 3) along +x, a speed limit sign on
    lanelet 2 (``limit`` [m/s]), the ego at ``start`` (x, y, speed) and the goal state
    ``goal`` (CustomState fields); returns the DesiredSpeed and the road."""
    from commonroad.planning.goal import GoalRegion
    from commonroad.planning.planning_problem import PlanningProblem
    from commonroad.scenario.scenario import Scenario, ScenarioID
    from commonroad.scenario.traffic_sign import TrafficSign, TrafficSignElement, TrafficSignIDZamunda

    network = _network(_strip(1, 0.0, 3.5, successor=[2]), _strip(2, 0.0, 3.5, x0=100.0, predecessor=[1], successor=[3]),
                       _strip(3, 0.0, 3.5, x0=200.0, predecessor=[2]))
    if limit is not None:
        sign = TrafficSign(50, [TrafficSignElement(TrafficSignIDZamunda.MAX_SPEED, [str(limit)])], {2},
                           np.array([100.0, -1.0]))
        network.add_traffic_sign(sign, {2})
    scenario = Scenario(0.1, ScenarioID(country_id="ZAM", map_name="Speed", map_id=1))
    scenario.add_objects(network)
    x, y, v = start
    initial = InitialState(time_step=0, position=np.array([x, y]), orientation=0.0, velocity=v, acceleration=0.0,
                           yaw_rate=0.0, slip_angle=0.0)
    problem = PlanningProblem(1, initial, GoalRegion([CustomState(**goal)] if goal else []))
    route = (1, 2, 3)
    road = adapter.road_from_lanelets(network, route)
    return adapter.DesiredSpeed(scenario, problem, route, road, max_speed=40.0), road


def _ego(x, speed):
    from react_mpc import EgoState

    return EgoState(x=x, y=1.75, heading=0.0, speed=speed)


def test_the_desired_speed_keeps_the_limit_ahead_and_keeps_up_with_traffic():
    from react_mpc import Participant

    desired, _ = _speed_scene(limit=13.89)
    assert desired.limits == ((100.0, 200.0, 13.89),)  # commonroad-io's interpreter: the sign on lanelet 2
    assert desired(_ego(10.0, 10.0), 0) == 10.0  # no limit yet (none on lanelet 1): the initial speed
    # at 20 m/s the 13.89 m/s limit counts from 20 + (20² − 13.89²)/3 = 89 m before it: x > 11
    assert desired(_ego(5.0, 20.0), 0) == 10.0 and desired(_ego(15.0, 20.0), 0) == pytest.approx(13.89)
    assert desired(_ego(150.0, 13.0), 0) == pytest.approx(13.89)  # on lanelet 2 at any speed
    # no limit: the faster of the initial speed and the traffic around (moving the road's way)
    desired, _ = _speed_scene()
    traffic = [Participant(kind="car", x=40.0, y=1.75, heading=0.0, speed=15.0),
               Participant(kind="car", x=60.0, y=1.75, heading=0.0, speed=17.0),
               Participant(kind="car", x=50.0, y=1.75, heading=math.pi, speed=30.0),  # the other way
               Participant(kind="car", x=200.0, y=1.75, heading=0.0, speed=30.0)]  # beyond 60 m
    assert desired(_ego(10.0, 10.0), 0, traffic) == pytest.approx(16.0)
    assert desired(_ego(10.0, 10.0), 0, traffic[2:]) == 10.0
    desired, _ = _speed_scene(limit=13.89)
    assert desired(_ego(150.0, 10.0), 0, traffic) == pytest.approx(13.89)  # never above the limit


def test_the_desired_speed_reaches_the_goal_in_its_window_and_velocity_interval():
    from commonroad.common.util import Interval
    import shapely
    from commonroad.geometry.occupancy.rect_occupancy import RectOccupancy

    area = RectOccupancy(shapely.Point(255.0, 1.75), width=3.5, length=10.0, orientation=0.0)  # x 250 … 260 m
    # a window from 10 to 12 s, 240 m ahead: at least 240 / (0.85 · 12 s) = 23.5 m/s at first
    desired, _ = _speed_scene(goal=dict(time_step=Interval(100, 120), position=area))
    assert desired.goal.entry == pytest.approx(250.0) and desired.goal.exit == pytest.approx(260.0)
    assert desired(_ego(10.0, 10.0), 0) == pytest.approx(240.0 / (0.85 * 12.0))
    # … and never so fast that it leaves the area before the window opens: 10 m in 2 s
    assert desired(_ego(245.0, 20.0), 80) == pytest.approx(15.0 / 2.0)  # 15 m to the area's end
    # a velocity interval of [−5, 5] m/s (any speed up to 5) is 0.5 … 4.5 m/s once the goal is near
    desired, _ = _speed_scene(goal=dict(time_step=Interval(0, 300), position=area, velocity=Interval(-5.0, 5.0)))
    assert desired.goal.velocity == (0.0, 5.0)
    assert desired(_ego(10.0, 10.0), 0) == 10.0  # 240 m ahead: on at its speed
    # within (10² − 4.5²)/3 + 10 = 36.6 m of the goal: 4.5 m/s
    assert desired(_ego(200.0, 10.0), 0) == 10.0 and desired(_ego(220.0, 10.0), 0) == pytest.approx(4.5)
    # without a position the interval holds from the start; a symmetric [−40, 40] is 4 … 36 m/s
    desired, _ = _speed_scene(goal=dict(time_step=Interval(0, 300), velocity=Interval(-40.0, 40.0)),
                              start=(10.0, 1.75, 25.0))
    assert desired.goal.entry is None and desired(_ego(10.0, 25.0), 0) == 25.0
    desired, _ = _speed_scene(goal=dict(time_step=Interval(0, 300), velocity=Interval(15.0, 20.0)))
    assert desired(_ego(10.0, 10.0), 0) == pytest.approx(15.5)
    # a goal asking for more than the limit (highD's do): the limit until the goal is near, then the interval
    desired, _ = _speed_scene(limit=13.89, goal=dict(time_step=Interval(0, 300), position=area,
                                                      velocity=Interval(20.0, 25.0)))
    assert desired(_ego(100.0, 13.0), 0) == pytest.approx(13.89)  # 150 m before the goal
    assert desired(_ego(150.0, 13.0), 0) == pytest.approx(20.5)  # within (20.5² − 13²)/3 + 20.5 = 104 m
    # an interval that holds speeds within the limit lifts nothing, however late the ego is
    desired, _ = _speed_scene(limit=13.89, goal=dict(time_step=Interval(0, 60), position=area,
                                                      velocity=Interval(10.0, 30.0)))
    assert desired(_ego(150.0, 13.0), 0) == pytest.approx(13.89)


# --- the runner -------------------------------------------------------------------------------

def test_the_runner_prints_the_outcome_and_writes_the_solution(tmp_path, capsys):
    out = tmp_path / "solution.xml"
    assert adapter.main([STOPPED, "--max-steps", "15", "--out", str(out), "--quiet"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith(f"{STOPPED}, planning problem 1: route 101 → 102 → 103, 2 lanes of 3.50 m, straight")
    assert lines[1].startswith("steps: 15 × 0.1 s = 1.5 s, 15 plans")
    assert lines[2:4] == ["collisions: none", "goal reached: no (by time step 15; the goal's time interval ends at 250)"]
    assert lines[4].startswith("min gap: ") and lines[5].startswith("mean speed: ")
    assert lines[6].startswith("REACT levels seen: ")
    assert lines[7] == f"solution file written: {out} (KS2:WX1:{STOPPED}:2020a)" and out.is_file()
    assert adapter.main(["--list"]) == 0
    listed = capsys.readouterr().out.split()[::2]  # the published suite and the two made here
    assert CURVED in listed and STOPPED in listed and "USA_US101-11_4_T-1" in listed and len(listed) == 30


def test_the_runner_says_when_there_is_no_goal_and_what_it_left_out(tmp_path, capsys):
    from commonroad.common.file_writer import CommonRoadFileWriter, OverwriteExistingFile
    from commonroad.common.util import FileFormat

    scenario, problems = _with(adapter.load(adapter.shipped_scenarios()[STOPPED]), goal=False,
                               recording=(10.0, 0.0, 0.0, 20.0))
    path = tmp_path / "no_goal.xml"
    CommonRoadFileWriter(scenario, problems, "tests", "react-mpc", "tests", set(), file_format=FileFormat.XML).write_to_file(
        str(path), OverwriteExistingFile.ALWAYS)
    assert adapter.main([str(path), "--max-steps", "3", "--no-solution", "--quiet"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert "goal reached: — (no goal state: drove the route to time step 3)" in lines
    assert "left out: obstacle 7 (the ego's own recording: it covers the ego at the start)" in lines


def test_the_runner_names_its_default_solution_file_safely(tmp_path, monkeypatch, capsys):
    # CommonRoad's solution_<benchmark id>.xml, the id's colons (no file name on Windows) as _
    monkeypatch.chdir(tmp_path)
    assert adapter.main([STOPPED, "--max-steps", "2", "--quiet"]) == 0
    assert [p.name for p in tmp_path.iterdir()] == [f"solution_KS2_WX1_{STOPPED}_2020a.xml"]
    assert f"solution file written: solution_KS2_WX1_{STOPPED}_2020a.xml (KS2:WX1:{STOPPED}:2020a)" in \
        capsys.readouterr().out


def test_the_runner_names_bad_input_in_one_line(tmp_path, capsys):
    for argv, named in ((["nowhere.xml"], "nowhere.xml: no such file, nor a shipped scenario"),
                        ([CURVED, "--vehicle-type", "TANK"], "vehicle_type must be one of"),
                        ([CURVED, "--cost-function", "XX9"], "--cost-function must be one of"),
                        ([CURVED, "--max-steps", "0"], "--max-steps must be >= 1, got 0"),
                        ([CURVED, "--out", str(tmp_path)], "is a folder")):
        with pytest.raises(SystemExit) as exit_:
            adapter.main(argv)
        assert exit_.value.code == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and named in err, err
    with pytest.raises(SystemExit) as exit_:
        adapter.main(["--version"])
    assert exit_.value.code == 0
