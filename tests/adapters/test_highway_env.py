"""The highway-env adapter: frames, roads, speeds, actions and a short closed loop."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
pytest.importorskip("highway_env")

from react_mpc.adapters import highway_env as adapter  # noqa: E402


@pytest.fixture()
def env():
    environment = gym.make("highway-fast-v0", config=adapter.CONFIG)
    environment.reset(seed=3)
    yield environment
    environment.close()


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


def test_a_road_network_with_curves_is_refused():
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
