"""Real-time behaviour without the clock: no build inside ``step``, iteration-bounded work
by default, and an explicit deadline whose miss does not chain (checked on a fake clock,
so the tests do not depend on how fast or busy the machine is)."""

import types

import numpy as np
import pytest

from react_mpc import Planner, Road, controller_parameters
from react_mpc.ocp import codegen
from react_mpc.ocp import problem as problem_module
from react_mpc.ocp import solvers
from react_mpc.planner import planner as planner_module
from tests.helpers import car, ego_at


def test_the_default_planner_has_no_wall_clock_deadline():
    assert controller_parameters().solver.deadline == 0.0
    assert Planner().deadline is None
    assert Planner(deadline=0.05).deadline == 0.05
    with pytest.raises(ValueError, match="Planner.deadline must be >= 0, got -1"):
        Planner(deadline=-1)


def test_no_problem_is_built_inside_step_for_any_participant_count_or_road():
    planner = Planner()
    built, compiled, generated = problem_module.build_count(), dict(planner._problems), codegen.counts()
    rng = np.random.default_rng(3)
    for lanes in range(1, planner.parameters.size.max_lanes + 1):
        road = Road.straight(lanes=lanes)
        for n in (0, 1, 2, 3, 5, 8, 9, 17, 31, 33, 40):
            others = [car(float(x), float(y), 10.0) for x, y in
                      zip(rng.uniform(20, 200, n), rng.uniform(0, 3.5 * lanes - 3.5, n))]
            plan = planner.step(ego_at(12.0), others, road, desired_speed=12.0)
            assert np.all(np.isfinite(plan.controls))
            assert plan.ignored == max(n - planner.parameters.size.max_participants, 0)
    assert problem_module.build_count() == built
    assert codegen.counts() == generated  # no library compiled or loaded either (tests/planner/test_codegen.py)
    assert planner._problems.keys() == compiled.keys()
    assert all(planner._problems[k][1] is compiled[k][1] for k in compiled)  # no solver rebuilt either


def test_a_second_planner_of_the_same_parameters_builds_nothing():
    Planner()
    built = problem_module.build_count()
    Planner(controller_parameters().replace(level_hold=0.0, risk=5.0))  # weights are run-time parameters
    assert problem_module.build_count() == built


def test_a_road_wider_than_the_problems_is_refused_by_name():
    with pytest.raises(ValueError, match="road has 7 lanes.*max_lanes = 6"):
        Planner().step(ego_at(10.0), [], Road.straight(lanes=7))


class _FakeClock:
    """perf_counter for the planner and the solvers: it advances only when the solver
    linearises (``cost`` seconds, or ``stall`` once)."""

    def __init__(self, cost: float):
        self.now, self.cost, self.stall = 0.0, cost, None

    def perf_counter(self) -> float:
        return self.now

    def evaluated(self) -> None:
        self.now += self.cost if self.stall is None else self.stall
        self.stall = None


@pytest.fixture
def clock(monkeypatch):
    fake = _FakeClock(cost=0.020)
    module = types.SimpleNamespace(perf_counter=fake.perf_counter)
    monkeypatch.setattr(solvers, "time", module)
    monkeypatch.setattr(planner_module, "time", module)
    evaluate = solvers.RTISolver._evaluate

    def timed(self, z, p):
        fake.evaluated()
        return evaluate(self, z, p)

    monkeypatch.setattr(solvers.RTISolver, "_evaluate", timed)
    return fake


def test_the_deadline_caps_the_cold_start_instead_of_failing_it(clock, two_lane_road):
    # 20 ms per SQP iteration, 50 ms deadline: the cold start's 5 iterations become 2.
    planner = Planner(deadline=0.050)
    plan = planner.step(ego_at(13.9), [car(40.0, 0.0, 5.0)], two_lane_road, desired_speed=13.9)
    assert plan.status == "ok" and plan.iterations == 2 and "stopped after 2 of 5" in plan.detail
    warm = planner.step(ego_at(13.9, x=1.4), [car(40.5, 0.0, 5.0)], two_lane_road, desired_speed=13.9)
    assert warm.status == "ok" and warm.iterations == 1


def test_a_missed_deadline_does_not_chain(clock, two_lane_road):
    planner = Planner(deadline=0.050)
    statuses = []
    for k in range(6):
        if k == 3:
            clock.stall = 0.200  # the machine stalls once, in one iteration
        ego = ego_at(13.9, x=1.39 * k)
        plan = planner.step(ego, [car(40.0 + 0.5 * k, 0.0, 5.0)], two_lane_road, desired_speed=13.9)
        statuses.append((plan.status, plan.iterations))
        assert np.all(np.isfinite(plan.controls))
    assert statuses[3][0] == "deadline"
    # The step after the miss is a warm one from the late solution: one iteration, on time.
    assert statuses[4] == ("ok", 1) and statuses[5] == ("ok", 1)
    assert [s for s, _ in statuses].count("deadline") == 1


def test_without_a_deadline_the_same_stall_changes_nothing(clock, two_lane_road):
    def run(stall):
        planner = Planner()
        plans = []
        for k in range(5):
            clock.stall = stall if k == 2 else None
            plans.append(planner.step(ego_at(13.9, x=1.39 * k), [car(40.0 + 0.5 * k, 0.0, 5.0)], two_lane_road,
                                      desired_speed=13.9))
        return plans

    quiet, stalled = run(None), run(5.0)
    for a, b in zip(quiet, stalled):
        assert a.status == b.status == "ok"
        np.testing.assert_array_equal(a.states, b.states)
        np.testing.assert_array_equal(a.controls, b.controls)
