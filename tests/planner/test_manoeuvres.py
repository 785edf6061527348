"""More than one way out (issue 26, item 1): a parked car ahead at 20 m/s, too close to
stop for, with the next lane free — the planner swerves round it on straight, curved and
sampled roads, lanes of 3.5 and 4 m. Before the manoeuvre classes it braked into the car
on the sampled road (the optimiser started from its own braking plan every step)."""

import numpy as np
import pytest

from react_mpc import Participant, Planner, Road, vehicle_parameters
from react_mpc.lanes import ReferencePath
from react_mpc.ocp.instance import ConstraintMode
from react_mpc.planner.config import controller_parameters
from react_mpc.planner.fallback import lane_plan
from react_mpc.planner.manoeuvres import lane_changes, target_lanes
from react_mpc.scene import Lane
from react_mpc.vehicle.bicycle import KinematicBicycle
from tests.helpers import ego_at
from tests.planner_loop import overlaps, run, sqp_iterations

SPEED = 20.0  # [m/s]
GAP = 20.0  # from the ego's centre to the parked car's rear [m]
RADIUS = 250.0  # of the curved and sampled roads [m]


def two_lanes(kind: str, width: float) -> Road:
    lanes = (Lane(0.0, width, left="dashed", right="solid"), Lane(width, width, left="solid", right="dashed"))
    if kind == "straight":
        return Road(lanes=lanes)
    if kind == "curved":
        return Road(lanes=lanes, path=ReferencePath.from_pieces((0.0, 0.0), 0.0, [(400.0, 1 / RADIUS)]))
    # a centre line sampled every 2.5 m with 2 cm of noise, as map data gives it
    s = np.arange(0.0, 400.0, 2.5)
    points = np.c_[RADIUS * np.sin(s / RADIUS), RADIUS * (1 - np.cos(s / RADIUS))]
    points += np.random.default_rng(1).normal(0.0, 0.02, points.shape)
    return Road(lanes=lanes, path=ReferencePath.through(points))


def parked_car(road: Road) -> Participant:
    s = GAP + 4.5 / 2
    x, y = road.from_frame(s, 0.0)
    return Participant(kind="car", x=float(x), y=float(y), heading=float(road.heading_along(s)), speed=0.0)


def drive(planner: Planner, road: Road, car: Participant, steps: int = 30):
    """The planner tests' closed loop (tests/planner_loop.py) from 20 m/s at the road's
    start; (collided, plans)."""
    plans, egos = run(planner, ego_at(SPEED), [car], road, steps, desired_speed=SPEED)
    return any(overlaps(ego, car) for ego in egos), plans


@pytest.fixture(scope="module")
def planner():
    return Planner()


def test_full_braking_alone_cannot_stop_short_of_the_parked_car():
    # the scene's premise, so the swerve test below is not won by braking
    road = two_lanes("straight", 3.5)
    model = KinematicBicycle(vehicle_parameters(), 0.1)
    states, _ = lane_plan(model, np.array([0.0, 0.0, 0.0, SPEED]), 60, -model.parameters.max_brake, road, 0.0, 0.0)
    stopped = float(states[-1, 0])
    assert states[-1, 3] == pytest.approx(0.0, abs=1e-9)
    assert stopped + 4.5 / 2 > GAP  # the front bumper passes the car's rear


@pytest.mark.parametrize("width", [3.5, 4.0])
@pytest.mark.parametrize("kind", ["straight", "curved", "sampled"])
def test_a_parked_car_too_close_to_stop_for_is_passed_in_the_free_lane(planner, kind, width):
    planner.reset()
    road = two_lanes(kind, width)
    collided, plans = drive(planner, road, parked_car(road))
    assert not collided
    s, d = road.to_frame(*plans[-1].states[0, :2])
    assert float(s) > GAP + 4.5 and float(d) == pytest.approx(width, abs=0.5)  # past the car, in the free lane
    assert all(np.all(np.isfinite(plan.controls)) for plan in plans)


def test_on_the_sampled_road_a_lane_change_class_is_what_gets_the_ego_round_the_car(planner):
    # the cold start falls to the wrong side there; the first step's plan is a class's
    planner.reset()
    road = two_lanes("sampled", 3.5)
    collided, plans = drive(planner, road, parked_car(road), steps=3)
    assert not collided
    assert plans[0].detail.startswith("lane change to lane 1") and plans[0].safe
    assert plans[0].solves >= 3  # the first solve, its refinement, a class


def test_without_the_manoeuvre_classes_the_sampled_road_case_hits_the_car():
    # The behaviour before (design choice 70): braking in the lane from the previous braking
    # plan. This records the failure the classes fix; should the optimiser alone ever get
    # round the car here, replace the scene rather than the assertion.
    parameters = controller_parameters().replace(manoeuvre_iterations=0)
    road = two_lanes("sampled", 3.5)
    collided, plans = drive(Planner(parameters), road, parked_car(road))
    assert collided
    assert any(plan.status == "unsafe" for plan in plans)


def test_a_lane_change_is_offered_only_into_lanes_the_mode_opened():
    road = Road.straight(lanes=3)
    mode = ConstraintMode(name="emergency", level=2, min_accel=-8.0, max_accel=0.0, max_lateral_accel=7.0,
                          target_speed=0.0, lane=1, lateral_band=(-1.75, 5.25), opened=("right",),
                          lateral_weight=1.0, risk_weight=1.0)
    assert target_lanes(mode, road) == [0]
    both = ConstraintMode(**{**mode.__dict__, "lateral_band": (-1.75, 8.75), "opened": ("left", "right")})
    assert target_lanes(both, road) == [0, 2]
    only = ConstraintMode(**{**mode.__dict__, "lateral_band": (1.75, 5.25), "opened": ()})
    assert target_lanes(only, road) == []
    model = KinematicBicycle(vehicle_parameters(), 0.1)
    classes = lane_changes(model, np.array([0.0, 3.5, 0.0, 20.0]), 30, both, road, 0.0, np.zeros(2))
    assert [c.mode.lane for c in classes] == [0, 2]
    # each guess drives over half the way into its lane within the horizon, within the steering rate
    for manoeuvre in classes:
        states, controls = manoeuvre.guess
        target = road.lanes[manoeuvre.mode.lane].offset
        assert abs(states[-1, 1] - target) < abs(3.5 - target) / 2
        assert np.all(np.abs(np.diff(np.r_[0.0, controls[:, 1]])) <= model.parameters.max_steer_rate * 0.1 + 1e-9)


def test_the_manoeuvre_budget_is_a_non_negative_count():
    with pytest.raises(ValueError, match=r"SolverParameters\.manoeuvre_iterations must be a non-negative integer"):
        controller_parameters().replace(manoeuvre_iterations=-1)


def test_the_classes_spend_at_most_their_budget_beyond_the_steps_own():
    # the SQP iterations after a step's first solve, counted at the solver: at most
    # extra_iterations + manoeuvre_iterations, and a step whose plan is a class's used some of it
    parameters = controller_parameters()
    extra, classes = parameters.solver.extra_iterations, parameters.solver.manoeuvre_iterations
    road = two_lanes("sampled", 3.5)
    planner = Planner(parameters)
    with sqp_iterations(planner) as per_step:
        drive(planner, road, parked_car(road), steps=12)
    assert all(sum(max(i, 1) for i in solves[1:]) <= extra + classes for solves, _ in per_step)
    lane_changes_taken = [(solves, plan) for solves, plan in per_step if plan.detail.startswith("lane change")]
    assert lane_changes_taken and all(sum(s[1:]) > extra // 2 for s, _ in lane_changes_taken)
    assert all(len(solves) == plan.solves for solves, plan in per_step)
