"""The REACT planner in the paper's scenarios (issue: behaviour that tests must show).

Measured Δt_wf = t_w − t_f are reported in the README next to the paper's Table 4.
Known shortfalls are strict expected failures with the measured reason, so they turn
into failures the day they are fixed.
"""

import numpy as np
import pytest

from react_mpc.sim import HumanDriver, ReactController, load_scenario, metrics, simulate

HAZARDOUS = ("car_following_braking", "cut_in", "rear_approaching", "intersection",
             "highway_cut_in", "highway_chain_braking")
NORMAL = ("free_driving", "steady_following", "overtaken", "adjacent_close", "ngsim_following")

_RUNS: dict = {}


def run(name: str, controller: str = "react"):
    if (name, controller) not in _RUNS:
        scenario = load_scenario(name)
        driver = ReactController() if controller == "react" else HumanDriver()
        result = simulate(scenario, driver)
        _RUNS[name, controller] = (result, metrics(scenario, result.log))
    return _RUNS[name, controller]


@pytest.mark.parametrize("name", HAZARDOUS)
def test_react_planner_avoids_every_collision(name):
    _, m = run(name)
    assert not m["collision"], m


EARLY = [pytest.param(n) for n in ("car_following_braking", "cut_in", "intersection", "highway_cut_in",
                                    "highway_chain_braking")]
EARLY += [
    pytest.param("rear_approaching", marks=pytest.mark.xfail(strict=True, reason=(
        "REACT never warns: the planner's risk cost already speeds the ego up at level 0, so the car "
        "behind (closing at 1.4 m/s) never comes close; as a monitor of the human-driven run REACT warns "
        "9 s after t_f. Warning within 3 s would mean flagging a 1.4 m/s closing at 16 m, which happens "
        "in 60 of 72 NGSIM chains (README)"))),
]


@pytest.mark.parametrize("name", EARLY)
def test_react_warns_before_t_f_plus_3_s(name):
    scenario = load_scenario(name)
    _, m = run(name)
    assert m["first_warning_time"] is not None
    assert m["first_warning_time"] < scenario.annotations.t_f + 3.0
    assert not m["false_alarm"]


@pytest.mark.parametrize("name", NORMAL)
def test_no_false_alarm_in_normal_driving(name):
    _, m = run(name)
    assert not m["false_alarm"] and not m["collision"], m


@pytest.mark.parametrize("name", [
    "car_following_braking",
    "intersection",
    pytest.param("rear_approaching", marks=pytest.mark.xfail(strict=True, reason="REACT does not warn here (above)")),
])
def test_the_human_reacts_later_than_react_warns(name):
    react, m = run(name)
    human, _ = run(name, "human")
    braking = np.flatnonzero(human.log.note == "human: braking")
    t_d = human.log.time[braking[0]] if braking.size else np.inf
    assert m["first_warning_time"] is not None and m["first_warning_time"] < t_d
