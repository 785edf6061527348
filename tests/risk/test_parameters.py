"""REACT's parameters in four groups: layout, replace by flat name, the TOML tables (and the
deprecated flat ones), and one compiled problem for sets that differ outside the field."""

import dataclasses
import warnings

import pytest

from react_mpc import Planner, RiskParameters, risk_parameters
from react_mpc.ocp import problem as problem_module
from react_mpc.params import (RISK_GROUPS, FieldParameters, GridParameters, NormalisationParameters,
                              WarningParameters, risk_from_table)
from react_mpc.resources import data_dir, load_toml
from react_mpc.vehicle import KinematicBicycle

SETS = ("default", "paper", "relative")


def flattened(table: dict) -> dict:
    """A set's grouped TOML table in the deprecated flat layout."""
    return {key: value for group in table.values() for key, value in group.items()}


def test_the_groups_hold_every_parameter_once_and_their_fields_by_who_uses_them():
    params = risk_parameters()
    assert [f.name for f in dataclasses.fields(RiskParameters)] == list(RISK_GROUPS)
    assert isinstance(params.field, FieldParameters) and isinstance(params.grid, GridParameters)
    assert isinstance(params.normalisation, NormalisationParameters) and isinstance(params.warning, WarningParameters)
    names = [f.name for cls in RISK_GROUPS.values() for f in dataclasses.fields(cls)]
    assert len(names) == len(set(names)) == 30 == len(params.flat())
    assert {f.name for f in dataclasses.fields(WarningParameters)} == {"T1", "T2", "dv_scale"}
    assert {f.name for f in dataclasses.fields(NormalisationParameters)} == {"speed_floor", "reference_fraction"}
    assert {"preview_time", "preview_step", "n_long", "half_width"} <= {f.name for f in dataclasses.fields(GridParameters)}
    assert {"beta", "road_field", "lambda_edge", "distance_eps"} <= {f.name for f in dataclasses.fields(FieldParameters)}
    assert not hasattr(params, "T1") and not hasattr(params, "beta")  # read by the group: params.warning.T1
    with pytest.raises(dataclasses.FrozenInstanceError):
        params.warning.T1 = 0.2


def test_every_field_of_every_group_names_its_unit():
    import inspect

    from react_mpc import params as module

    source = inspect.getsource(module)
    for cls in RISK_GROUPS.values():
        for field in dataclasses.fields(cls):
            line = next(line for line in source.splitlines() if line.strip().startswith(f"{field.name}: "))
            assert "[" in line.partition("#")[2], f"{cls.__name__}.{field.name} has no unit"
    for name in SETS:
        for group, table in load_toml("models", "risk.toml")[name].items():
            assert set(table) == {f.name for f in dataclasses.fields(RISK_GROUPS[group])}
    for line in (data_dir("models") / "risk.toml").read_text(encoding="utf-8").splitlines():
        if "=" in line and not line.startswith("#"):
            assert "[" in line.partition("#")[2], f"no unit: {line}"


def test_replace_routes_each_flat_name_to_its_group():
    params = risk_parameters()
    changed = params.replace(T1=0.2, beta=64.0, preview_time=1.0, reference_fraction=2.0)
    assert (changed.warning.T1, changed.field.beta, changed.grid.preview_time,
            changed.normalisation.reference_fraction) == (0.2, 64.0, 1.0, 2.0)
    assert changed.warning.T2 == params.warning.T2 and changed.field.k_long == params.field.k_long
    assert params.replace(T1=0.2) == dataclasses.replace(params, warning=params.warning.replace(T1=0.2))
    assert params.replace(T1=0.8, T2=0.9).warning.T1 == 0.8  # one group's changes are validated together
    assert params.replace(warning=changed.warning) == params.replace(T1=0.2)
    assert params.replace() == params and hash(params.replace()) == hash(params)
    with pytest.raises(ValueError, match="RiskParameters has no parameter 'T3'"):
        params.replace(T3=0.5)
    with pytest.raises(ValueError, match="T1 given both alone and in a whole group"):
        params.replace(T1=0.2, warning=changed.warning)
    with pytest.raises(ValueError, match="RiskParameters.warning must be WarningParameters"):
        params.replace(warning=params.field)
    with pytest.raises(ValueError, match="WarningParameters has no field 'beta'"):
        params.warning.replace(beta=1.0)
    with pytest.raises(ValueError, match="GridParameters.preview_step must be > 0"):
        params.grid.replace(preview_step=0.0)


def test_grouped_and_flat_tables_give_equal_sets_and_only_the_flat_one_warns():
    shipped = load_toml("models", "risk.toml")
    for name in SETS:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # the shipped, grouped sets load without a warning
            grouped = risk_from_table(dict(shipped[name]), name)
        assert grouped == risk_parameters(name)
        with pytest.warns(DeprecationWarning, match=rf"\[{name}\] is a flat table.*\[{name}\.field\], "
                                                    rf"\[{name}\.grid\], \[{name}\.normalisation\], "
                                                    rf"\[{name}\.warning\]"):
            flat = risk_from_table(flattened(shipped[name]), name)
        assert flat == grouped and flat.flat() == flattened(shipped[name])


def test_unknown_and_missing_tables_and_keys_are_named():
    table = {group: dict(values) for group, values in load_toml("models", "risk.toml")["default"].items()}
    with pytest.raises(ValueError, match=r"\[x\.warning\]: unknown key\(s\) T3"):
        risk_from_table({**table, "warning": {**table["warning"], "T3": 0.9}}, "x")
    with pytest.raises(ValueError, match=r"\[x\.grid\]: missing key\(s\) n_lat"):
        risk_from_table({**table, "grid": {k: v for k, v in table["grid"].items() if k != "n_lat"}}, "x")
    with pytest.raises(ValueError, match=r"\[x\]: unknown table\(s\) \[x\.warnings\]"):
        risk_from_table({**table, "warnings": {}}, "x")
    with pytest.raises(ValueError, match=r"\[x\]: missing table\(s\) \[x\.normalisation\]"):
        risk_from_table({k: v for k, v in table.items() if k != "normalisation"}, "x")
    with pytest.raises(ValueError, match=r"\[x\]: key\(s\) T1 outside the group tables"):
        risk_from_table({**table, "T1": 0.3}, "x")
    with pytest.raises(ValueError, match="FieldParameters.road_field must be one of band, paper"):
        risk_from_table({**table, "field": {**table["field"], "road_field": "ramp"}}, "x")
    flat = flattened(table)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        with pytest.raises(ValueError, match=r"\[x\]: unknown key\(s\) T3"):
            risk_from_table({**flat, "T3": 0.9}, "x")
        with pytest.raises(ValueError, match=r"\[x\]: missing key\(s\) beta, dv_scale"):
            risk_from_table({k: v for k, v in flat.items() if k not in ("beta", "dv_scale")}, "x")


def test_risk_sets_that_differ_outside_the_field_share_one_compiled_problem():
    vehicle = KinematicBicycle("sedan", 0.1)
    size = problem_module.ProblemSize(horizon=4, slots=1, boundaries=3, discs=1)
    params = risk_parameters()
    first = problem_module.cached_problem(vehicle, params.field, size)
    built = problem_module.build_count()
    for other in (params.replace(T1=0.2), params.replace(T2=0.5, dv_scale=10.0),
                  params.replace(behind_min=6.0, preview_time=0.0, n_long=8),
                  params.replace(reference_fraction=2.0, speed_floor=1.0)):
        assert problem_module.cached_problem(vehicle, other.field, size) is first
    assert problem_module.build_count() == built
    # ... and a change in the field is a new problem.
    assert problem_module.cached_problem(vehicle, params.replace(beta=64.0).field, size) is not first
    assert problem_module.build_count() == built + 1
    with pytest.raises(ValueError, match=r"risk must be FieldParameters \(RiskParameters.field\)"):
        problem_module.AvoidanceProblem(vehicle, params, size)


def test_a_planner_of_other_thresholds_builds_nothing():
    Planner()
    built = problem_module.build_count()
    Planner(risk=risk_parameters().replace(T1=0.98, T2=0.99, preview_time=0.0, reference_fraction=2.0))
    assert problem_module.build_count() == built
