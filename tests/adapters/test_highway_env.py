"""The highway-env adapter: frames, roads, speeds, actions and a short closed loop."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
pytest.importorskip("highway_env")

from react_mpc.adapters import highway_env as adapter  # noqa: E402


def _environment(env_id: str, seed: int):
    environment = gym.make(env_id, config=adapter.CONFIG)
    environment.reset(seed=seed)
    yield environment
    environment.close()


@pytest.fixture()
def env():
    yield from _environment("highway-fast-v0", 3)


def test_lanes_and_vehicles_keep_their_sides(env):
    u = env.unwrapped
    road = adapter.road_of(u.road.network, u.vehicle.lane_index)
    lanes = u.road.network.graph[u.vehicle.lane_index[0]][u.vehicle.lane_index[1]]
    assert len(road.lanes) == len(lanes) and road.lanes[0].width == pytest.approx(lanes[0].width)
    # highway-env draws striped lines between its lanes and continuous ones at the edges
    assert road.lanes[0].left == "dashed" and road.lanes[0].right == "solid" and road.lanes[-1].left == "solid"
    ego = adapter.ego_state(u.vehicle)
    # highway-env's lane k counts from its left (smallest y); the project's lane 0 is the rightmost
    assert road.lane_index(ego.x, ego.y) == len(lanes) - 1 - u.vehicle.lane_index[2]
    for p, vehicle in zip(adapter.participants(u.road, u.vehicle), [v for v in u.road.vehicles if v is not u.vehicle]):
        left_in_env = vehicle.position[1] < u.vehicle.position[1] - 1.0  # smaller y on screen: the driver's left
        if left_in_env:
            assert p.y > ego.y and road.lane_index(p.x, p.y) > road.lane_index(ego.x, ego.y)
        assert (p.length, p.width) == (vehicle.LENGTH, vehicle.WIDTH)
    assert (ego.length, ego.width) == (u.vehicle.LENGTH, u.vehicle.WIDTH)


def test_a_left_steering_plan_turns_highway_envs_ego_left(env):
    u = env.unwrapped
    plan = SimpleNamespace(controls=np.array([[0.0, 0.05]]))  # steer left in the project's frame
    y0 = u.vehicle.position[1]
    for _ in range(5):
        env.step(adapter.action_of(plan, u.action_type))
    assert u.vehicle.position[1] < y0 - 0.1  # smaller y_env: towards the driver's left
    assert adapter.ego_state(u.vehicle).heading > 0.0


def test_actions_map_the_ranges_and_clip():
    action_type = SimpleNamespace(acceleration_range=(-8.0, 5.0), steering_range=(-math.pi / 4, math.pi / 4))
    plan = SimpleNamespace(controls=np.array([[-8.0, 0.0]]))
    assert adapter.action_of(plan, action_type) == pytest.approx([-1.0, 0.0])
    plan = SimpleNamespace(controls=np.array([[20.0, -math.pi]]))
    assert adapter.action_of(plan, action_type) == pytest.approx([1.0, 1.0])  # clipped; right = positive env steer


def test_small_negative_speeds_are_standstill_and_reversing_is_named():
    vehicle = SimpleNamespace(position=np.array([0.0, 0.0]), heading=0.0, speed=-0.04, LENGTH=5.0, WIDTH=2.0)
    assert adapter.ego_state(vehicle).speed == 0.0
    vehicle.speed = -2.0
    with pytest.raises(ValueError, match="ego: speed -2 m/s"):
        adapter.ego_state(vehicle)


def test_road_of_refuses_an_edge_with_curves():
    environment = gym.make("intersection-v1")
    environment.reset(seed=0)
    u = environment.unwrapped
    curved = next((a, b, i) for a, edges in u.road.network.graph.items() for b, lanes in edges.items()
                  for i, lane in enumerate(lanes) if type(lane).__name__ != "StraightLane")
    with pytest.raises(ValueError, match="only straight lanes"):
        adapter.road_of(u.road.network, curved)
    environment.close()


def test_the_planner_drives_highway_env_without_a_crash(env):
    from react_mpc import Planner

    driver = adapter.ReactDriver(Planner(), desired_speed=25.0)
    statuses = []
    for _ in range(40):
        action = driver.act(env)
        assert np.all(np.isfinite(action)) and np.all(np.abs(action) <= 1.0)
        _, _, terminated, truncated, info = env.step(action)
        statuses.append(driver.last_plan.status)
        if terminated or truncated:
            break
    assert not info["crashed"]
    # fallbacks happen (REACT's emergencies in dense traffic, docs/warnings.md), internal failures must not
    assert "ok" in statuses and not {"error", "non_finite", "defect"} & set(statuses)


def test_a_policy_frequency_the_planner_cannot_serve_is_refused():
    """issue 28: an action held 1 s for a plan whose first control is planned for 0.1 s."""
    from react_mpc import Planner

    environment = gym.make("highway-fast-v0", config={**adapter.CONFIG, "policy_frequency": 1})
    environment.reset(seed=3)
    driver = adapter.ReactDriver(Planner(warm_up=False), desired_speed=25.0)
    with pytest.raises(ValueError, match=r"policy_frequency = 1 Hz holds each action 1 s, but the planner's "
                                         r"ControllerParameters\.dt is 0\.1 s"):
        driver.act(environment)
    environment.close()


def test_the_ego_is_the_planners_vehicle(env):
    from react_mpc import Planner

    driver = adapter.ReactDriver(Planner(vehicle="suv", warm_up=False), desired_speed=25.0)
    driver.act(env)  # the ego an SUV, as the planner: not refused
    assert adapter.ego_state(env.unwrapped.vehicle, vehicle_set="suv").vehicle == "suv"


def test_an_observation_gives_the_same_scene_as_the_simulator_state():
    environment = gym.make("highway-fast-v0", config={**adapter.CONFIG, "observation": adapter.OBSERVATION})
    observation, _ = environment.reset(seed=5)
    u = environment.unwrapped
    ego, others = adapter.from_observation(observation)
    truth = adapter.ego_state(u.vehicle)
    assert (ego.x, ego.y, ego.heading, ego.speed) == pytest.approx((truth.x, truth.y, truth.heading, truth.speed),
                                                                    abs=1e-4)
    by_position = {(round(p.x, 2), round(p.y, 2)) for p in adapter.participants(u.road, u.vehicle)}
    assert others and all((round(p.x, 2), round(p.y, 2)) in by_position for p in others)
    with pytest.raises(ValueError, match="expected rows of the features"):
        adapter.from_observation(observation[:, :3], features=["presence", "x", "y"])
    environment.close()


@pytest.fixture()
def crossing():
    yield from _environment("intersection-v1", 0)


def test_at_the_intersection_the_road_is_the_egos_route_through_the_turn(crossing):
    u = crossing.unwrapped
    network = u.road.network
    lanes = adapter.route_lanes(network, u.vehicle.lane_index, u.config["destination"])
    assert lanes[0] == tuple(u.vehicle.lane_index) and lanes[-1][1] == u.config["destination"]
    road = adapter.route_road(network, u.vehicle.lane_index, u.config["destination"], u.vehicle.position)
    assert not road.is_straight and len(road.lanes) == 1
    # every lane of the route lies on the road's reference path, in the project's frame
    for index in lanes:
        lane = network.get_lane(index)
        points = np.array([lane.position(s, 0.0) for s in np.linspace(0.0, lane.length, 9)])
        _, d = road.to_frame(points[:, 0], -points[:, 1])
        assert np.max(np.abs(d)) < 0.05, index
    # the turn to o1 is a left turn here (highway-env's screen turns right: its y is mirrored)
    start, end = road.heading_along(0.0), road.heading_along(road.reference.length)
    assert math.remainder(end - start, 2 * math.pi) == pytest.approx(math.pi / 2, abs=0.05)
    ego = adapter.ego_state(u.vehicle)
    assert road.lane_index(ego.x, ego.y) == 0


def test_the_route_is_kept_through_the_crossing_where_highway_envs_nearest_lane_jumps(crossing):
    from react_mpc import Planner

    driver = adapter.ReactDriver(Planner(), desired_speed=10.0)
    driver.act(crossing)
    route = driver.road(crossing)
    u = crossing.unwrapped
    u.vehicle.lane_index = ("ir3", "il2", 0)  # a crossing lane, as highway-env may report inside the box
    assert driver.road(crossing) is route  # the ego is still on its route: no new road
    for _ in range(30):
        _, _, terminated, truncated, info = crossing.step(driver.act(crossing))
        if terminated or truncated:
            break
    assert not info["crashed"] and driver.last_plan.status not in ("error", "non_finite", "defect")
