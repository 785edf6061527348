"""The data folders ship inside the wheel and are found from an installed copy."""

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def build(tmp_path_factory) -> tuple[Path, str]:
    """The wheel, and everything the build printed."""
    out = tmp_path_factory.mktemp("wheel")
    result = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-v", "-w", str(out), str(ROOT)],
        check=True, capture_output=True, text=True,
    )
    return next(out.glob("react_mpc-*.whl")), result.stdout + result.stderr


@pytest.fixture(scope="module")
def wheel(build) -> Path:
    return build[0]


def test_the_build_prints_no_setuptools_warning(build):
    log = build[1]
    for warning in ("SetuptoolsDeprecationWarning", "_Warning", "is absent from the `packages`", "Package would be ignored"):
        assert warning not in log


def test_the_wheel_is_typed_versioned_and_has_its_console_script(wheel):
    import react_mpc

    archive = zipfile.ZipFile(wheel)
    names = set(archive.namelist())
    assert "react_mpc/py.typed" in names
    assert wheel.name.startswith(f"react_mpc-{react_mpc.__version__}-")
    entry_points = next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
    assert "react-mpc = react_mpc.cli:main" in archive.read(entry_points).decode()
    metadata = archive.read(next(n for n in names if n.endswith(".dist-info/METADATA"))).decode()
    assert "License-Expression: Apache-2.0" in metadata


def test_wheel_contains_every_model_file(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for data in (ROOT / "models").glob("*.toml"):
        assert f"react_mpc/models/{data.name}" in names
    assert "react_mpc/risk/field.py" in names


def test_installed_wheel_finds_its_models_away_from_the_checkout(wheel, tmp_path):
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target), str(wheel)],
                   check=True)
    script = (
        "import react_mpc, react_mpc.resources as r;"
        "from react_mpc import EgoState, Participant, Road, assess;"
        "a = assess(EgoState(x=0, y=0, heading=0, speed=5), [Participant(kind='truck', x=9, y=0, heading=0, speed=0)], Road.straight());"
        "print(r.data_dir('models'), a.level)"
    )
    env = {**os.environ, "PYTHONPATH": str(target)}
    result = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True,
                            check=True)
    models_dir, level = result.stdout.split()
    assert Path(models_dir).is_relative_to(target)
    assert level == "2"


def test_installed_wheel_ships_and_loads_every_scenario(wheel, tmp_path):
    names = set(zipfile.ZipFile(wheel).namelist())
    for data in list((ROOT / "scenarios").glob("*.toml")) + list((ROOT / "scenarios" / "data").glob("*/*.csv")) + \
            list((ROOT / "scenarios" / "commonroad" / "published").glob("*")):
        assert f"react_mpc/{data.relative_to(ROOT).as_posix()}" in names
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target), str(wheel)],
                   check=True)
    script = ("from react_mpc.sim import list_scenarios, load_scenario;"
              "print(len([load_scenario(n) for n in list_scenarios()]))")
    env = {**os.environ, "PYTHONPATH": str(target)}
    result = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True,
                            check=True)
    assert int(result.stdout) == len(list((ROOT / "scenarios").glob("*.toml")))


def test_citation_and_changelog_name_this_version():
    import re

    import react_mpc

    citation = (ROOT / "CITATION.cff").read_text(encoding="utf-8")
    assert re.search(rf"^version: {re.escape(react_mpc.__version__)}$", citation, re.M)
    assert "REACT: Runtime-Enabled Active Collision-avoidance Technique" in citation
    assert react_mpc.__version__ in (ROOT / "CHANGELOG.md").read_text(encoding="utf-8").split("\n## ")[1].splitlines()[0]


def test_the_test_extra_pins_every_part_of_sumo_to_one_release():
    import tomllib

    from packaging.requirements import Requirement

    extra = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["optional-dependencies"]
    pins = {}
    for text in extra["test"]:
        requirement = Requirement(text)
        if requirement.name in ("eclipse-sumo", "libsumo", "sumo-data"):
            (spec,) = requirement.specifier  # one exact version each: ranges resolved to 1.29 beside libsumo's 1.28
            assert spec.operator == "==", text
            pins[requirement.name] = spec.version
    assert set(pins) == {"eclipse-sumo", "libsumo", "sumo-data"} and len(set(pins.values())) == 1, pins
