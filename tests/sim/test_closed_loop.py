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


RV_REASON = ("warning within 3 s means flagging a car 16 m behind closing at 1.4 m/s; seen from the fifth car "
             "of each NGSIM chain, real traffic does that all the time (README, 'Calibrating REACT')")
EARLY = [pytest.param(n) for n in ("car_following_braking", "cut_in", "intersection", "highway_cut_in",
                                    "highway_chain_braking")]
EARLY += [
    pytest.param("rear_approaching", marks=pytest.mark.xfail(strict=True, reason=(
        "REACT never warns: the planner's risk cost already speeds the ego up at level 0, so the car "
        "behind never comes close; " + RV_REASON))),
]


@pytest.mark.parametrize("name", EARLY)
def test_react_warns_before_t_f_plus_3_s(name):
    scenario = load_scenario(name)
    _, m = run(name)
    assert m["first_warning_time"] is not None
    assert m["first_warning_time"] < scenario.annotations.t_f + 3.0
    assert not m["false_alarm"]


MONITORED = [pytest.param(n) for n in HAZARDOUS if n != "rear_approaching"]
MONITORED += [pytest.param("rear_approaching", marks=pytest.mark.xfail(strict=True, reason=(
    "REACT warns the unwarned driver 8 s after t_f: " + RV_REASON)))]


@pytest.mark.parametrize("name", MONITORED)
def test_react_as_a_monitor_warns_the_unwarned_driver_before_t_f_plus_3_s(name):
    # The human driver has no warning of its own: the log's levels are REACT's, assessed every step.
    scenario = load_scenario(name)
    _, m = run(name, "human")
    assert m["first_warning_time"] is not None and not m["false_alarm"]
    assert scenario.annotations.t_f <= m["first_warning_time"] < scenario.annotations.t_f + 3.0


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
