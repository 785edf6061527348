"""The planner's thread contract (docs/robustness.md, "Threads and processes"): planners
built in one thread and stepped from several plan bit for bit as they do one after the
other; one planner entered from two threads at once refuses the second."""

import sys
import threading

import numpy as np
import pytest

from react_mpc import EgoState, Participant, Planner, Road
from tests.planner_loop import run

ROAD = Road.straight(lanes=2)
STEPS = 12


def _scene(i: int):
    """A different scene per planner: a slow car ahead at its own gap, a faster one behind
    in the next lane (warnings, mode changes, lane-change pressure in a few steps)."""
    ego = EgoState(x=0.0, y=0.0, heading=0.0, speed=13.9)
    return ego, [Participant(kind="car", x=26.0 + 4.0 * i, y=0.0, heading=0.0, speed=2.0),
                 Participant(kind="car", x=-12.0, y=3.5, heading=0.0, speed=16.0)]


def _episode(planner: Planner, i: int, steps: int = STEPS):
    planner.reset()
    plans, _ = run(planner, *_scene(i), ROAD, steps, desired_speed=13.9)
    return [(plan.states, plan.controls, plan.status, plan.mode, plan.level, plan.iterations, plan.detail,
             plan.safe) for plan in plans]


def _assert_identical(expected, got, label):
    assert len(expected) == len(got), label
    for k, (a, b) in enumerate(zip(expected, got)):
        np.testing.assert_array_equal(a[0], b[0], err_msg=f"{label}, step {k}: states")
        np.testing.assert_array_equal(a[1], b[1], err_msg=f"{label}, step {k}: controls")
        assert a[2:] == b[2:], f"{label}, step {k}"


@pytest.mark.parametrize("backend, count, trials, steps", [("rti", 3, 6, STEPS), ("ipopt", 2, 1, 4)])
def test_planners_built_in_one_thread_plan_alike_stepped_from_several(backend, count, trials, steps):
    # Built, and their problems compiled (the first, serial episode), in this thread.
    planners = [Planner(backend=backend, warm_up=False) for _ in range(count)]
    serial = [_episode(planner, i, steps) for i, planner in enumerate(planners)]
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-5)  # switch threads often, so the steps interleave finely
    try:
        _threaded(planners, serial, trials, steps)
    finally:
        sys.setswitchinterval(interval)


def _threaded(planners, serial, trials, steps):
    count = len(planners)
    for trial in range(trials):
        threaded, errors = [None] * count, []
        start = threading.Barrier(count)

        def drive(i):
            start.wait()  # all at once: the steps overlap
            try:
                threaded[i] = _episode(planners[i], i, steps)
            except Exception as error:
                errors.append(f"planner {i}: {error!r}")

        threads = [threading.Thread(target=drive, args=(i,)) for i in range(count)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        assert not errors, f"trial {trial}: {errors}"
        for i in range(count):
            _assert_identical(serial[i], threaded[i], f"trial {trial}, planner {i}")


def _held_inside_step(planner: Planner):
    """Start a step of ``planner`` in another thread and hold it inside the step (at its
    solve) until the returned event is set; returns (thread, release, results)."""
    inside, release, results = threading.Event(), threading.Event(), []
    solve = planner._planned

    def held(*args):
        inside.set()
        release.wait(10.0)
        return solve(*args)

    planner._planned = held

    def stepping():
        results.append(planner.step(*_scene(0), ROAD, desired_speed=13.9))

    thread = threading.Thread(target=stepping, name="first-stepper")
    thread.start()
    assert inside.wait(10.0)
    return thread, release, results


def test_one_planner_entered_from_two_threads_refuses_the_second_clearly():
    planner = Planner(warm_up=False)
    alone = planner.step(*_scene(0), ROAD, desired_speed=13.9)
    planner.reset()
    thread, release, results = _held_inside_step(planner)
    try:
        for enter in (lambda: planner.step(*_scene(1), ROAD), planner.reset, planner.warm_up):
            with pytest.raises(RuntimeError, match=r"while thread 'first-stepper' is inside this planner: "
                                                   r"a Planner serves one thread at a time"):
                enter()
    finally:
        release.set()
        thread.join()
    del planner._planned
    # The refused calls changed nothing: the held step planned as a step alone does, and
    # the planner is free again.
    np.testing.assert_array_equal(results[0].controls, alone.controls)
    assert np.all(np.isfinite(planner.step(*_scene(0), ROAD, desired_speed=13.9).controls))


def test_a_step_that_raises_for_bad_input_leaves_the_planner_free():
    planner = Planner(warm_up=False)
    with pytest.raises(ValueError, match="braking"):
        planner.step(*_scene(0), ROAD, braking=2.0)
    assert np.all(np.isfinite(planner.step(*_scene(0), ROAD).controls))
