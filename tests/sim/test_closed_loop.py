"""The REACT planner in the paper's scenarios (issue: behaviour that tests must show).

Measured Δt_wf = t_w − t_f are reported in the README next to the paper's Table 4.
A known shortfall would be a strict expected failure with the measured reason, so that it
turns into a failure the day it is fixed; there is none at present.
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


EARLY = list(HAZARDOUS)


@pytest.mark.parametrize("name", EARLY)
def test_react_warns_before_t_f_plus_3_s(name):
    scenario = load_scenario(name)
    _, m = run(name)
    assert m["first_warning_time"] is not None
    assert m["first_warning_time"] < scenario.annotations.t_f + 3.0
    assert not m["false_alarm"]


MONITORED = list(HAZARDOUS)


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
    "rear_approaching",  # the modelled human watches ahead and never brakes for it: t_d = ∞
])
def test_the_human_reacts_later_than_react_warns(name):
    react, m = run(name)
    human, _ = run(name, "human")
    braking = np.flatnonzero(human.log.note == "human: braking")
    t_d = human.log.time[braking[0]] if braking.size else np.inf
    assert m["first_warning_time"] is not None and m["first_warning_time"] < t_d
