"""Driving quality across the scenario families, not only their nominal cases.

A seeded slice — the first two variations of every hazardous family (seed 0), the same
slice whatever the code does — driven by the REACT planner and held to the bounds that
``test_closed_loop.py`` sets for the nominal files. The full families are the benchmark's
(``python -m react_mpc.bench sweep``); its figures are in docs/benchmark.md.
"""

import pytest

from react_mpc.bench.families import load_family, variation
from react_mpc.bench.sweep import avoidable
from react_mpc.sim import ReactController, list_scenarios, load_scenario, metrics, simulate

HAZARDOUS = [name for name in list_scenarios() if load_scenario(name).annotations.hazardous]
SLICE = [(name, index) for name in HAZARDOUS for index in range(2)]


@pytest.mark.parametrize("name, index", SLICE)
def test_a_family_variation_keeps_the_driving_quality_bounds(name, index):
    scenario = variation(load_family(name), index, seed=0)
    m = metrics(scenario, simulate(scenario, ReactController()).log)
    if avoidable(scenario):
        assert not m["collision"], m["impact_speed"]
    assert m["level_changes"] <= 4
    assert m["quick_reversals"] <= 1
    assert m["needless_stop_time"] <= 0.5 + 1e-9
    assert m["creep"] < 0.1
    assert m["rear_braking_time"] == 0.0
