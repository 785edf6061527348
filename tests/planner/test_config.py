import pytest

from react_mpc import ControllerParameters, controller_parameters
from react_mpc.planner import config


def test_default_set_loads_with_its_three_modes():
    params = controller_parameters()
    assert isinstance(params, ControllerParameters)
    assert [params.mode(level).name for level in (0, 1, 2)] == ["nominal", "decelerate", "emergency"]


def test_a_set_extends_another_and_overrides_keys():
    base, derived = controller_parameters("default"), controller_parameters("no_risk")
    assert derived.risk == 0.0 and not derived.mode_selection
    assert derived.horizon == base.horizon and derived.emergency == base.emergency


def test_unknown_set_and_bad_values_are_named():
    with pytest.raises(ValueError, match="unknown parameter set 'nope'"):
        controller_parameters("nope")
    with pytest.raises(ValueError, match="ControllerParameters.horizon must be a positive integer, got 0"):
        controller_parameters().replace(horizon=0)
    with pytest.raises(ValueError, match="ControllerParameters.backend must be one of"):
        controller_parameters().replace(backend="fast")


def test_extends_cycles_are_reported():
    sets = {"a": {"extends": "b"}, "b": {"extends": "a"}}
    with pytest.raises(ValueError, match="'extends' cycle"):
        config._merged(sets, "a")
