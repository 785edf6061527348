"""Generated code (react_mpc.ocp.codegen): the cache's place and key, atomic and concurrent
writes, the virtual machine as the fallback with one notice, nothing compiled or loaded in
``step``, and plans identical to the virtual machine's over a closed loop.

Tests that compile need a C compiler and are skipped without one: nothing else depends on
the compiled path. They compile small problems (horizon 10, one lane, at most two
participants) into a temporary cache, a few seconds."""

import logging
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from react_mpc import Planner, Road, controller_parameters
from react_mpc.ocp import codegen
from react_mpc.ocp import problem as problem_module
from react_mpc.vehicle.bicycle import KinematicBicycle
from tests.helpers import car, ego_at

needs_compiler = pytest.mark.skipif(codegen.compiler() is None, reason="no C compiler")
ROAD = Road.straight(lanes=1)
ALL = set(problem_module.GENERATED)


def small(horizon: int = 10):
    """A controller set of few, small problems (the horizon keeps their cache entries apart)."""
    return controller_parameters().replace(max_participants=2, max_lanes=1, horizon=horizon)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv(codegen.CACHE_VARIABLE, str(tmp_path / "cache"))
    monkeypatch.setattr(codegen, "_noticed", set())
    return tmp_path / "cache"


@pytest.fixture(scope="module")
def compiled(tmp_path_factory):
    """A planner on generated code and its cache (built once for the module)."""
    if codegen.compiler() is None:
        pytest.skip("no C compiler")
    folder = tmp_path_factory.mktemp("codegen")
    before = os.environ.get(codegen.CACHE_VARIABLE)
    os.environ[codegen.CACHE_VARIABLE] = str(folder)
    try:
        planner = Planner(small(), codegen="build")
    finally:
        if before is None:
            del os.environ[codegen.CACHE_VARIABLE]
        else:
            os.environ[codegen.CACHE_VARIABLE] = before
    return planner, folder


def closed_loop(planner: Planner, steps: int = 25) -> list:
    """A slow car ahead in the ego's lane, closed through the planner's own model: the
    warning rises from level 1 to 2 (decelerate, then emergency); from step 10 a second car
    follows behind, so the loop plans in both problems (one and two participant slots)."""
    state, plans = np.array([0.0, 0.0, 0.0, 15.0]), []
    for k in range(steps):
        ego = ego_at(float(state[3]), x=float(state[0]), y=float(state[1]), heading=float(state[2]))
        others = [car(47.0 + 5.0 * 0.1 * k, 0.0, 5.0)] + ([car(-30.0 + 1.5 * (k - 10), 0.0, 15.0)] if k >= 10 else [])
        plan = planner.step(ego, others, ROAD, desired_speed=15.0)
        plans.append(plan)
        state = planner.model.step(state, plan.controls[0])
    return plans


def test_the_cache_folder_is_the_users_or_the_variables(monkeypatch, tmp_path):
    monkeypatch.delenv(codegen.CACHE_VARIABLE, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert codegen.cache_dir() == tmp_path / "xdg" / "react-mpc"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert codegen.cache_dir() == tmp_path / "home" / ".cache" / "react-mpc"
    monkeypatch.setenv(codegen.CACHE_VARIABLE, str(tmp_path / "own"))
    assert codegen.cache_dir() == tmp_path / "own"


def test_the_key_is_the_function_the_compiler_and_the_flags(monkeypatch):
    compiler = ("/usr/bin/cc", "cc 1.0")
    sedan, suv = KinematicBicycle("sedan").discrete, KinematicBicycle("suv").discrete
    assert codegen.key(sedan, compiler) == codegen.key(KinematicBicycle("sedan").discrete, compiler)
    assert codegen.key(sedan, compiler) != codegen.key(suv, compiler)  # other parameters, same name
    assert codegen.key(sedan, compiler) != codegen.key(sedan, ("/usr/bin/cc", "cc 2.0"))
    first = codegen.key(sedan, compiler)
    monkeypatch.setattr(codegen, "FLAGS", (*codegen.FLAGS, "-ffast-math"))
    assert codegen.key(sedan, compiler) != first


def test_a_bad_mode_is_refused_by_name():
    with pytest.raises(ValueError, match="Planner.codegen must be one of .*got 'fast'"):
        Planner(codegen="fast", warm_up=False)
    with pytest.raises(ValueError, match="SolverParameters.codegen must be one of"):
        controller_parameters().replace(codegen="always")


def test_the_shipped_sets_use_the_virtual_machine():
    # Opt-in (docs/design-choices.md): constructing a planner never starts a compiler unasked.
    assert controller_parameters().solver.codegen == "off"
    assert Planner(warm_up=False).codegen == "off"


@needs_compiler
def test_a_library_is_renamed_into_place_whole(cache, monkeypatch):
    renames = []
    replace = os.replace

    def watched(source, target):
        renames.append((Path(source), Path(target), Path(target).exists()))
        replace(source, target)

    monkeypatch.setattr(codegen.os, "replace", watched)
    function = KinematicBicycle("sedan", 0.05).discrete
    loaded = codegen.generated(function, "build")
    assert loaded is not None
    [(source, target, existed)] = renames
    assert source.parent == target.parent == cache and source.name.endswith(".tmp") and not existed
    assert sorted(p.suffix for p in cache.iterdir() if not p.name.startswith(".")) == [".so"]
    assert not [p for p in cache.iterdir() if p.name.endswith(".tmp")]  # no temporary file left
    x, u = np.array([1.0, 2.0, 0.3, 10.0]), np.array([0.5, 0.02])
    np.testing.assert_array_equal(np.asarray(loaded(x, u)), np.asarray(function(x, u)))


@needs_compiler
def test_two_processes_building_one_library_at_once(cache):
    script = textwrap.dedent("""
        import sys
        from react_mpc.ocp import codegen
        from react_mpc.vehicle.bicycle import KinematicBicycle
        loaded = codegen.generated(KinematicBicycle("sedan", 0.07).discrete.map(7), "build")
        print(loaded is not None, codegen.counts()["compiled"])
    """)
    environment = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    runs = [subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True, env=environment)
            for _ in range(2)]
    outputs = [run.communicate(timeout=300)[0].split() for run in runs]
    assert all(run.returncode == 0 for run in runs)
    assert all(out[0] == "True" for out in outputs)
    assert sorted(int(out[1]) for out in outputs) == [0, 1]  # the lock: one compiled, the other waited and loaded
    assert len([p for p in cache.iterdir() if p.suffix == ".so"]) == 1
    assert not [p for p in cache.iterdir() if p.name.endswith(".tmp")]


def test_without_a_compiler_the_virtual_machine_plans_after_one_notice(cache, monkeypatch, caplog):
    monkeypatch.setenv("CC", str(cache / "no-such-compiler"))
    with caplog.at_level(logging.WARNING, logger="react_mpc"):
        planner = Planner(small(horizon=8), codegen="build")
    notices = [r.getMessage() for r in caplog.records if r.name == codegen.__name__]
    assert len(notices) == 1 and "no C compiler" in notices[0]
    assert all(names == () for names in planner.generated_code().values())
    reference = closed_loop(Planner(small(horizon=8)), steps=5)
    for a, b in zip(closed_loop(planner, steps=5), reference):
        np.testing.assert_array_equal(a.controls, b.controls)


def test_a_failing_compiler_leaves_the_virtual_machine_and_the_cache_clean(cache, monkeypatch, tmp_path, caplog):
    broken = tmp_path / "broken-cc"
    broken.write_text('#!/bin/sh\nif [ "$1" = --version ]; then echo "broken-cc 1.0"; exit 0; fi\n'
                      'echo "broken-cc: error: out of luck" >&2\nexit 1\n')
    broken.chmod(0o755)
    monkeypatch.setenv("CC", str(broken))
    with caplog.at_level(logging.WARNING, logger="react_mpc"):
        planner = Planner(small(horizon=9), codegen="build")
    notices = [r.getMessage() for r in caplog.records if r.name == codegen.__name__]
    assert len(notices) == 1 and "failed" in notices[0] and "out of luck" in notices[0]  # one line, not one per function
    assert all(names == () for names in planner.generated_code().values())
    assert not [p for p in cache.iterdir() if p.suffix in (".so", ".tmp")]
    assert np.all(np.isfinite(planner.step(ego_at(12.0), [car(30.0, 0.0, 5.0)], ROAD).controls))


def test_load_mode_never_compiles(cache, caplog):
    before = codegen.counts()
    with caplog.at_level(logging.WARNING, logger="react_mpc"):
        planner = Planner(small(horizon=7), codegen="load")
    assert codegen.counts()["compiled"] == before["compiled"]
    assert all(names == () for names in planner.generated_code().values())
    notices = [r.getMessage() for r in caplog.records if r.name == codegen.__name__]
    assert len(notices) == 1 and "react-mpc build" in notices[0]


@needs_compiler
def test_a_damaged_library_is_not_loaded(cache, caplog):
    function = KinematicBicycle("sedan", 0.03).discrete
    found = codegen.compiler()
    cache.mkdir(parents=True)
    (cache / f"{function.name()}-{codegen.key(function, found)}.so").write_bytes(b"not a library")
    with caplog.at_level(logging.WARNING, logger="react_mpc"):
        assert codegen.generated(function, "load") is None
    assert any("unavailable" in r.getMessage() for r in caplog.records)


def test_compiled_plans_are_the_virtual_machines_over_a_closed_loop(compiled):
    planner, _ = compiled
    assert set(planner.generated_code()) == {(1, 2), (2, 2)}
    assert all(set(names) == ALL for names in planner.generated_code().values())
    machine = Planner(small())
    assert all(names == () for names in machine.generated_code().values())
    planner.reset()
    ours, theirs = closed_loop(planner), closed_loop(machine)
    assert {p.mode for p in ours} == {"decelerate", "emergency"}
    for a, b in zip(ours, theirs):
        assert (a.status, a.mode, a.level, a.iterations) == (b.status, b.mode, b.level, b.iterations)
        np.testing.assert_array_equal(a.states, b.states)  # exactly: the same arithmetic in the same order
        np.testing.assert_array_equal(a.controls, b.controls)


def test_step_compiles_and_loads_nothing(compiled):
    planner, folder = compiled
    before, built = codegen.counts(), problem_module.build_count()
    planner.reset()
    for n in (0, 1, 2, 3):
        others = [car(30.0 + 12.0 * i, 0.0, 8.0) for i in range(n)]
        assert np.all(np.isfinite(planner.step(ego_at(12.0), others, ROAD).controls))
    assert codegen.counts() == before and problem_module.build_count() == built


def test_a_problem_built_inside_step_stays_in_the_virtual_machine(compiled, monkeypatch):
    _, folder = compiled
    monkeypatch.setenv(codegen.CACHE_VARIABLE, str(folder))
    planner = Planner(small(), codegen="build", warm_up=False)
    before = codegen.counts()
    planner.step(ego_at(12.0), [car(30.0, 0.0, 8.0)], ROAD)
    assert codegen.counts() == before
    assert all(names == () for names in planner.generated_code().values())
    planner.warm_up()  # the place generated code enters: loaded from the cache, nothing compiled
    assert codegen.counts()["compiled"] == before["compiled"]
    assert all(set(names) == ALL for names in planner.generated_code().values())


@needs_compiler
def test_a_library_is_found_by_its_recipe_without_hashing_the_function(cache, monkeypatch):
    function = KinematicBicycle("sedan", 0.04).discrete
    assert codegen.generated(function, "build", recipe="sedan at 0.04 s") is not None

    def no_hashing(*_):
        raise AssertionError("serialised and hashed")

    monkeypatch.setattr(codegen, "key", no_hashing)
    assert codegen.generated(function, "load", recipe="sedan at 0.04 s") is not None
    with pytest.raises(AssertionError, match="serialised"):  # another recipe: the full key decides
        codegen.generated(function, "load", recipe="sedan at 0.04 s, changed")
    monkeypatch.setattr(codegen, "_sources_digest", lambda: "other sources")
    with pytest.raises(AssertionError, match="serialised"):  # other sources: the same
        codegen.generated(function, "load", recipe="sedan at 0.04 s")
