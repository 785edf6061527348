"""Results that travel: a Plan, an Assessment, a Run and a Log come back from pickle, from
copy.deepcopy and from a process pool with the same fields, arrays, flags and repr."""

import concurrent.futures
import copy
import dataclasses
import multiprocessing
import pickle
from collections.abc import Mapping

import numpy as np
import pytest

from react_mpc import EgoState, Participant, Planner, Road, assess
from react_mpc.lanes import CURVE_WINDOW, ReferencePath
from react_mpc.sim import ReactController, load_scenario, simulate

ROAD = Road.straight(lanes=2)
EGO = EgoState(x=0.0, y=0.0, heading=0.0, speed=13.9)
PARKED = Participant(kind="car", x=24.0, y=0.0, heading=0.0, speed=0.0)


def assert_same(a, b, where="value"):
    """Equal field by field, arrays bit for bit with the same dtype and writeable flag."""
    assert type(a) is type(b), f"{where}: {type(a).__name__} vs {type(b).__name__}"
    if isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.flags.writeable == b.flags.writeable, where
        np.testing.assert_array_equal(a, b, err_msg=where)
    elif dataclasses.is_dataclass(a):
        for field in dataclasses.fields(a):
            assert_same(getattr(a, field.name), getattr(b, field.name), f"{where}.{field.name}")
        assert repr(a) == repr(b), where
    elif isinstance(a, Mapping):
        assert list(a) == list(b), where
        for key in a:
            assert_same(a[key], b[key], f"{where}[{key!r}]")
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, float) and np.isnan(a):
        assert np.isnan(b), where
    else:
        assert a == b, where


def _round_trips(value):
    return {"pickle": pickle.loads(pickle.dumps(value)), "deepcopy": copy.deepcopy(value)}


@pytest.fixture(scope="module")
def planner():
    return Planner(warm_up=False)


@pytest.fixture(scope="module")
def run():
    scenario = dataclasses.replace(load_scenario("cut_in"), duration=0.5)  # five steps
    return simulate(scenario, ReactController(Planner(warm_up=False)))


def test_a_plan_travels_and_its_cost_stays_lazy_until_it_does(planner):
    planner.reset()
    plan = planner.step(EGO, [PARKED], ROAD, desired_speed=13.9)
    assert plan.cost._values is None  # the step did not evaluate the breakdown
    for how, copied in _round_trips(plan).items():
        assert_same(plan, copied, f"{how}: plan")
        assert not copied.states.flags.writeable and not copied.controls.flags.writeable
        assert not copied.assessment.map.participant_risk.flags.writeable
        assert dict(copied.cost) == dict(plan.cost) and set(plan.cost) == {"tracking", "comfort", "risk", "slack"}
        np.testing.assert_array_equal(copied.first_control, plan.first_control)
        assert (copied.fallback, copied.direction, copied.message) == (plan.fallback, plan.direction, plan.message)
        with pytest.raises(TypeError):
            copied.timing["qp"] = 0.0  # still read-only
        with pytest.raises(ValueError, match="read-only"):
            copied.states[0, 0] = 1.0


def test_a_plan_built_by_hand_keeps_its_writeable_arrays_writeable(planner):
    planner.reset()
    plan = planner.step(EGO, [], ROAD)
    mine = dataclasses.replace(plan, states=np.array(plan.states), controls=np.array(plan.controls))
    assert mine.states.flags.writeable
    assert_same(mine, pickle.loads(pickle.dumps(mine)), "plan")


def test_an_assessment_travels():
    assessment = assess(EGO, [PARKED], ROAD, desired_speed=13.9)
    for how, copied in _round_trips(assessment).items():
        assert_same(assessment, copied, f"{how}: assessment")
        with pytest.raises(TypeError):
            copied.sector_risks["F"] = 0.0
        assert not copied.map.participant_risk.flags.writeable
        np.testing.assert_array_equal(copied.map.total, assessment.map.total)


def test_a_run_and_its_log_travel(run):
    assert len(run.plans) == 5
    for how, copied in _round_trips(run).items():
        assert_same(run, copied, f"{how}: run")
        assert copied.scenario == run.scenario
        assert not copied.scenario.road.road._reference._arrays["x"].flags.writeable
    for how, copied in _round_trips(run.log).items():
        assert_same(run.log, copied, f"{how}: log")


# --- a process pool (spawn: nothing inherited, everything pickled) ------------------------
def _echo(value):
    return value


def _planned_in_worker():
    return Planner(warm_up=False).step(EGO, [PARKED], ROAD, desired_speed=13.9)


def test_results_cross_a_process_pool_both_ways(planner, run):
    planner.reset()
    plan = planner.step(EGO, [PARKED], ROAD, desired_speed=13.9)
    assessment = assess(EGO, [PARKED], ROAD)
    with concurrent.futures.ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn")) as pool:
        sent = pool.submit(_echo, (plan, assessment, run, run.log))
        made = pool.submit(_planned_in_worker)
        back, theirs = sent.result(timeout=120), made.result(timeout=120)
    for original, returned, name in zip((plan, assessment, run, run.log), back, ("plan", "assessment", "run", "log")):
        assert_same(original, returned, f"pool: {name}")
    # A plan made in the worker is the plan made here (plans depend on their inputs only);
    # only the measured times differ.
    timed = {"solve_time": 0.0, "step_time": 0.0, "timing": {}}
    assert_same(dataclasses.replace(plan, **timed), dataclasses.replace(theirs, **timed), "worker's plan")


def test_a_sampled_road_travels_with_its_curvature_window():
    # A map's centre line averages its curvature over CURVE_WINDOW; a copy that lost the
    # window would steer for the raw, noisy arcs (design choice 54).
    s = np.linspace(0.0, 60.0, 31)
    road = Road(lanes=Road.straight(lanes=2).lanes,
                path=ReferencePath.through(list(zip(s, 0.002 * s ** 2 + 0.01 * np.sin(3.0 * s)))))
    assert road.curvature_window == CURVE_WINDOW
    for copied in _round_trips(road).values():
        assert copied.curvature_window == CURVE_WINDOW
        np.testing.assert_array_equal(copied.mean_curvature(s), road.mean_curvature(s))


def test_a_planner_with_built_problems_says_why_it_does_not_copy(planner):
    import threading

    fresh = Planner(warm_up=False)
    copied = copy.deepcopy(fresh)  # nothing built yet: a copy is a fresh planner, its lock its own
    assert copied._busy is not fresh._busy and isinstance(copied._busy, type(threading.Lock()))
    planner.step(EgoState(x=0.0, y=0.0, heading=0.0, speed=10.0))
    for attempt in (lambda: pickle.dumps(planner), lambda: copy.deepcopy(planner)):
        with pytest.raises(TypeError, match="build a Planner in each process or thread"):
            attempt()
