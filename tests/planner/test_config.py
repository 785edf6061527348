"""The controller's parameter sets: the layout by group, replace by flat name, the TOML
tables (grouped, and the deprecated flat ones), extends chains and the errors."""

import dataclasses
import inspect
import math
import re
import warnings

import pytest

from react_mpc import ControllerParameters, controller_parameters
from react_mpc.ocp.instance import CostWeights
from react_mpc.ocp.verification import Tolerances
from react_mpc.planner import config
from react_mpc.planner.config import (CONTROLLER_GROUPS, MODES, TOP_LEVEL, FollowingParameters, PassingParameters,
                                      controller_from_table)
from react_mpc.resources import data_dir, load_toml

SETS = ("default", "no_risk", "drf")


def flattened(sets: dict) -> dict:
    """The shipped sets in the deprecated flat layout: every group's keys directly under the set."""
    flat = {}
    for name, table in sets.items():
        flat[name] = {key: value for key, value in table.items() if key not in CONTROLLER_GROUPS}
        for group in CONTROLLER_GROUPS:
            flat[name].update(table.get(group, {}))
    return flat


def test_default_set_loads_with_its_three_modes():
    params = controller_parameters()
    assert isinstance(params, ControllerParameters)
    assert [params.mode(level).name for level in (0, 1, 2)] == ["nominal", "decelerate", "emergency"]


def test_the_groups_hold_every_parameter_once_by_who_uses_them():
    params = controller_parameters()
    fields = [f.name for f in dataclasses.fields(ControllerParameters)]
    assert fields == list(TOP_LEVEL) + list(CONTROLLER_GROUPS) + list(MODES)
    names = [f.name for cls in CONTROLLER_GROUPS.values() for f in dataclasses.fields(cls)]
    assert len(names) == len(set(names)) == 56 == len(params.flat())
    assert len(names) + len(TOP_LEVEL) == 62  # with the three modes, the 62 flat fields there were (+ extra_iterations, codegen, manoeuvre_iterations)
    # one definition of the OCP's weights and tolerances: the controller's groups are the ocp's types
    assert CONTROLLER_GROUPS["weights"] is CostWeights and CONTROLLER_GROUPS["verification"] is Tolerances
    assert {f.name for f in dataclasses.fields(CostWeights)} >= {"lateral", "risk", "terminal", "slack_linear"}
    assert {"undertake_speed", "traffic_side", "standstill_gap", "follow_time", "follow_decel"} <= \
        {f.name for f in dataclasses.fields(FollowingParameters)}
    assert {f.name for f in dataclasses.fields(PassingParameters)} == \
        {"pass_wait", "pass_speed", "pass_gap_time", "pass_clearance", "pass_lateral_accel"}
    assert not hasattr(params, "follow_time") and not hasattr(params, "risk")  # read by the group
    assert params.following.follow_time == 1.5 and params.weights.risk == 30.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        params.following.follow_time = 2.0


def test_every_field_of_every_group_names_its_unit():
    for cls in (ControllerParameters, config.ModeParameters, *CONTROLLER_GROUPS.values()):
        source = inspect.getsource(cls)
        for field in dataclasses.fields(cls):
            if field.name in CONTROLLER_GROUPS or field.name in MODES:
                continue
            line = next(line for line in source.splitlines() if line.strip().startswith(f"{field.name}: "))
            assert "[" in line.partition("#")[2], f"{cls.__name__}.{field.name} has no unit"
    lines = (data_dir("models") / "controller.toml").read_text(encoding="utf-8").splitlines()
    for i, line in enumerate(lines):
        if "=" in line and not line.startswith(("#", "extends")):
            comment = [line.partition("#")[2]]  # the value's comment, continued on the lines below it
            for more in lines[i + 1:]:
                if not (more.startswith(" ") and more.strip().startswith("#")):
                    break
                comment.append(more)
            assert "[" in "".join(comment), f"no unit: {line}"


def test_replace_routes_each_flat_name_to_its_group():
    params = controller_parameters()
    changed = params.replace(traffic_side="left", pass_wait=math.inf, risk=5.0, qp_solver="osqp", dt=0.05)
    assert (changed.following.traffic_side, changed.passing.pass_wait, changed.weights.risk,
            changed.solver.qp_solver, changed.dt) == ("left", math.inf, 5.0, "osqp", 0.05)
    assert changed.following.follow_time == params.following.follow_time and changed.size == params.size
    assert params.replace(level_hold=0.0) == dataclasses.replace(params, levels=params.levels.replace(level_hold=0.0))
    assert params.replace(following=changed.following) == params.replace(traffic_side="left")
    assert params.replace(nominal=params.emergency).nominal == params.emergency
    assert params.replace() == params and hash(params.replace()) == hash(params)
    with pytest.raises(ValueError, match="ControllerParameters has no parameter 'follow_tme'"):
        params.replace(follow_tme=2.0)
    with pytest.raises(ValueError, match="traffic_side given both alone and in a whole group"):
        params.replace(traffic_side="left", following=changed.following)
    with pytest.raises(ValueError, match="ControllerParameters.following must be FollowingParameters"):
        params.replace(following=params.passing)
    with pytest.raises(ValueError, match="PassingParameters has no field 'risk'"):
        params.passing.replace(risk=1.0)


def test_validation_names_the_group_and_the_field():
    params = controller_parameters()
    cases = {"ControllerParameters.horizon must be a positive integer, got 0": dict(horizon=0),
             "ControllerParameters.backend must be one of": dict(backend="fast"),
             "SizeParameters.max_lanes must be a positive integer": dict(max_lanes=0),
             "CostWeights.terminal must be > 0": dict(terminal=0.0),
             "CostWeights.risk must be >= 0": dict(risk=-1.0),
             "SolverParameters.qp_solver must be one of hpipm, osqp": dict(qp_solver="qpoases"),
             "SolverParameters.deadline must be >= 0": dict(deadline=-0.1),
             "Tolerances.road_tolerance must be > 0": dict(road_tolerance=0.0),
             r"LevelParameters.warning_margin must lie in \[0.0, 0.99\]": dict(warning_margin=1.0),
             "FollowingParameters.traffic_side must be one of right, left": dict(traffic_side="middle"),
             "FollowingParameters.gap_ramp must be > 0": dict(gap_ramp=0.0),
             "FollowingParameters.undertake_speed must be >= 0": dict(undertake_speed=-1.0),
             "StandstillParameters.hold_distance must be >= 0": dict(hold_distance=-1.0),
             "PassingParameters.pass_wait must be >= 0": dict(pass_wait=-1.0),
             "PassingParameters.pass_speed must be > 0": dict(pass_speed=0.0),
             "CurveParameters.curve_decel must be > 0": dict(curve_decel=0.0)}
    for message, change in cases.items():
        with pytest.raises(ValueError, match=message):
            params.replace(**change)
    assert params.replace(undertake_speed=math.inf, pass_wait=math.inf).passing.pass_wait == math.inf


def test_a_set_extends_another_and_overrides_keys_inside_its_group_tables():
    base, derived = controller_parameters("default"), controller_parameters("no_risk")
    assert derived.weights.risk == 0.0 and not derived.mode_selection
    assert derived.weights == base.weights.replace(risk=0.0)  # the rest of [no_risk.weights] is default's
    assert derived.horizon == base.horizon and derived.emergency == base.emergency
    assert controller_parameters("drf").weights == base.weights.replace(risk=10.0)
    sets = {"a": {**load_toml("models", "controller.toml")["default"]},
            "b": {"extends": "a", "following": {"follow_time": 2.0}, "nominal": {"max_accel": 1.0}}}
    b = controller_from_table(sets, "b")
    assert b.following == base.following.replace(follow_time=2.0)
    assert b.nominal == dataclasses.replace(base.nominal, max_accel=1.0)


def test_grouped_and_flat_tables_give_equal_sets_and_only_the_flat_one_warns():
    shipped = load_toml("models", "controller.toml")
    flat = flattened(shipped)
    for name in SETS:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # the shipped, grouped sets load without a warning
            grouped = controller_from_table(shipped, name)
        assert grouped == controller_parameters(name)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            old = controller_from_table(flat, name)
        assert old == grouped
        # one warning per flat set of the chain (no_risk and drf extend default), naming it and its moves
        messages = [str(w.message) for w in caught if issubclass(w.category, DeprecationWarning)]
        assert len(messages) == len(caught) == (1 if name == "default" else 2)
        assert re.search(rf"\[{name}\] is a flat table.*\[{name}\.weights\]: .*risk", messages[0])
    with pytest.warns(DeprecationWarning, match=r"\[default\.following\]: emergency_decel, evade_decel, follow_decel, "
                                                r"follow_time, follower_time, gap_ramp, standstill_gap"):
        controller_from_table(flat, "default")


def test_unknown_and_missing_tables_and_keys_are_named():
    default = load_toml("models", "controller.toml")["default"]

    def build(**changes):
        table = {**default, **changes}
        return controller_from_table({"x": {k: v for k, v in table.items() if v is not None}}, "x")

    with pytest.raises(ValueError, match=r"\[x\.following\]: unknown key\(s\) follow_tme"):
        build(following={**default["following"], "follow_tme": 2.0})
    with pytest.raises(ValueError, match=r"\[x\.passing\]: missing key\(s\) pass_speed"):
        build(passing={k: v for k, v in default["passing"].items() if k != "pass_speed"})
    with pytest.raises(ValueError, match=r"\[x\]: unknown table\(s\) \[x\.follow\]"):
        build(follow={})
    with pytest.raises(ValueError, match=r"\[x\]: missing table\(s\) \[x\.curves\]"):
        build(curves=None)
    with pytest.raises(ValueError, match=r"\[x\]: missing table\(s\) \[x\.emergency\]"):
        build(emergency=None)
    with pytest.raises(ValueError, match=r"\[x\]: missing key\(s\) dt"):
        build(dt=None)
    with pytest.raises(ValueError, match=r"\[x\]: unknown key\(s\) horizn"):
        build(horizn=30)
    with pytest.raises(ValueError, match=r"\[x\]: key\(s\) follow_time outside their group tables "
                                         r"\(\[x\.following\]\)"):
        build(follow_time=2.0)
    with pytest.raises(ValueError, match=r"\[x\.nominal\]: unknown key\(s\) max_jerk"):
        build(nominal={**default["nominal"], "max_jerk": 1.0})
    flat = flattened({"x": default})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        with pytest.raises(ValueError, match=r"\[x\]: unknown key\(s\) follow_tme"):
            controller_from_table({"x": {**flat["x"], "follow_tme": 2.0}}, "x")
        with pytest.raises(ValueError, match=r"\[x\.following\]: missing key\(s\) follow_time"):
            controller_from_table({"x": {k: v for k, v in flat["x"].items() if k != "follow_time"}}, "x")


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
