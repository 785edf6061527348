"""Driving quality across the scenario families, not only their nominal cases.

Every variation of every hazardous family (seed 0, the benchmark's) driven by the REACT
planner and held to the bounds that ``test_closed_loop.py`` sets for the nominal files.
The default run takes the first three variations of each family (the same slice whatever
the code does); all of them — some 590 runs, about 6 minutes on two cores — are the slow
study: ``python -m pytest -m slow tests/sim/test_family_quality.py``. The benchmark sweep
(``python -m react_mpc.bench sweep``) records the same metrics; its figures are in
docs/benchmark.md.
"""

import pytest

from react_mpc.bench.families import load_family, variation
from react_mpc.bench.sweep import avoidable
from react_mpc.sim import ReactController, list_scenarios, load_scenario, metrics, simulate

HAZARDOUS = [name for name in list_scenarios() if load_scenario(name).annotations.hazardous]
SLICE = 3


def _marks(name: str, index: int) -> list:
    return [pytest.mark.slow] if index >= SLICE else []


CASES = [pytest.param(name, index, id=f"{name}-{index}", marks=_marks(name, index))
         for name in HAZARDOUS for index in range(load_family(name).variations)]


@pytest.mark.parametrize("name, index", CASES)
def test_a_family_variation_keeps_the_driving_quality_bounds(name, index):
    scenario = variation(load_family(name), index, seed=0)
    m = metrics(scenario, simulate(scenario, ReactController()).log)
    if avoidable(scenario):
        assert not m["collision"], m["impact_speed"]
    assert m["level_changes_per_hazard"] <= 4, m["level_changes"]
    assert m["quick_reversals"] <= 1
    assert m["needless_stop_time"] <= 0.5 + 1e-9
    assert m["creep"] < 0.1
    assert m["rear_braking_time"] == 0.0
