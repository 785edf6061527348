"""What Planner.step refuses (issue 28, "accepted without a word"): a scene valid on its own
that contradicts the planner — an ego far off the road, faster than its vehicle can go, of
another vehicle — a ValueError naming the field and the value, before the step changes anything."""

import dataclasses

import numpy as np
import pytest

from react_mpc import EgoState, Planner, Road, vehicle_parameters
from react_mpc.bench.fuzz import random_scene
from react_mpc.lanes import ReferencePath
from react_mpc.planner.inputs import OFF_ROAD_LANES, SPEED_TOLERANCE, check_on_road, check_speed, check_vehicle
from react_mpc.traffic import Traffic
from tests.helpers import car


@pytest.fixture(scope="module")
def planner():
    return Planner()


ROAD = Road.straight(lanes=2)  # boundaries at d = -1.75 and 5.25 m


@pytest.mark.parametrize("y, side, beyond", [(500.0, "left", "494.8"), (-500.0, "right", "498.2")])
def test_an_ego_far_beside_the_road_is_refused_naming_where_it_is(planner, y, side, beyond):
    with pytest.raises(ValueError, match=rf"ego \(x, y\) = \(0, {y:g}\) lies {beyond} m beyond the road's {side} "
                                         r"edge .*OFF_ROAD_LANES = 3 widths of the edge's lane \(10.5 m\)"):
        planner.step(EgoState(x=0.0, y=y, heading=0.0, speed=10.0), [car(30.0, 0.0, 5.0)], ROAD)


def test_far_beside_a_curved_road_too(planner):
    road = Road(lanes=ROAD.lanes, path=ReferencePath.through([(0.0, 0.0), (100.0, 0.0), (200.0, 30.0)]))
    with pytest.raises(ValueError, match="beyond the road's left edge"):
        planner.step(EgoState(x=50.0, y=60.0, heading=0.0, speed=10.0), [], road)


def test_a_refused_step_leaves_the_planner_as_it_was(planner):
    ego = EgoState(x=0.0, y=0.0, heading=0.0, speed=10.0)
    planner.reset()
    fresh = planner.step(ego, [car(30.0, 0.0, 5.0)], ROAD)
    planner.reset()
    with pytest.raises(ValueError):
        planner.step(EgoState(x=0.0, y=500.0, heading=0.0, speed=10.0), [car(30.0, 0.0, 5.0)], ROAD)
    again = planner.step(ego, [car(30.0, 0.0, 5.0)], ROAD)
    np.testing.assert_array_equal(again.states, fresh.states)


def test_an_ego_within_the_bound_beside_the_road_is_planned_back_onto_it(planner):
    edge = ROAD.boundaries()[-1][0]
    planner.reset()
    ego = EgoState(x=0.0, y=edge + OFF_ROAD_LANES * 3.5 - 0.5, heading=0.0, speed=15.0)  # a lay-by, 10 m off
    for _ in range(60):
        plan = planner.step(ego, [], ROAD, desired_speed=15.0)
        x, y, heading, speed = planner.model.step(np.array([ego.x, ego.y, ego.heading, ego.speed]), plan.controls[0])
        ego = EgoState(x=x, y=y, heading=heading, speed=speed, acceleration=plan.controls[0][0],
                       steering=plan.controls[0][1])
    assert ROAD.lane_index(ego.x, ego.y) is not None


def test_the_fuzz_campaign_draws_only_egos_the_planner_accepts():
    """bench fuzz draws an ego off the road one time in ten, up to 3 m beyond the edge of
    lanes at least 2.8 m wide: inside OFF_ROAD_LANES lanes, so every scene stays valid, on
    every road type it draws."""
    from react_mpc.bench.fuzz import ROAD_TYPES

    rng = np.random.default_rng(7)
    vehicle = vehicle_parameters("sedan")
    for i in range(800):
        scene = random_scene(rng, vehicle, ROAD_TYPES[i % len(ROAD_TYPES)])
        ego = scene.ego
        check_on_road(Traffic(ego, [], scene.road))
        check_speed(ego, vehicle)
        check_vehicle(ego, ("sedan",))


def test_an_ego_faster_than_its_vehicle_can_go_is_refused(planner):
    with pytest.raises(ValueError, match=r"ego.speed 100 m/s is faster than the vehicle can go: its max_speed is "
                                         r"40 m/s .*up to 44 m/s \(SPEED_TOLERANCE = 10% above it\)"):
        planner.step(EgoState(x=0.0, y=0.0, heading=0.0, speed=100.0), [], ROAD)


def test_an_ego_a_little_above_top_speed_is_braked_back_to_it(planner):
    planner.reset()
    speed = 40.0 * (1 + SPEED_TOLERANCE)
    plan = planner.step(EgoState(x=0.0, y=0.0, heading=0.0, speed=speed), [], ROAD, desired_speed=40.0)
    assert plan.status == "ok" and plan.states[-1, 3] < speed - 1.0


def test_an_ego_of_another_vehicle_is_refused_naming_both(planner):
    assert planner.vehicle_name == "sedan"
    with pytest.raises(ValueError, match=r"ego.vehicle is 'suv' but this planner plans for the 'sedan' "
                                         r".*Planner\(vehicle='suv'\)"):
        planner.step(EgoState(x=0.0, y=0.0, heading=0.0, speed=10.0, vehicle="suv"), [], ROAD)


def test_the_planners_vehicle_set_is_found_from_its_parameters():
    assert Planner(vehicle=vehicle_parameters("suv"), warm_up=False).vehicle_name == "suv"
    own = Planner(vehicle=dataclasses.replace(vehicle_parameters("sedan"), max_speed=50.0), warm_up=False)
    assert own.vehicle_name is None
    check_vehicle(EgoState(x=0.0, y=0.0, heading=0.0, speed=10.0, vehicle="suv"), ())  # own parameters: any
