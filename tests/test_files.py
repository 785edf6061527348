"""File names made from user text (issue 28): one rule for what can be a file's stem, and
one helper that makes any text into a stem that stays inside its folder."""

import dataclasses

import pytest

from react_mpc._files import MAX_STEM, safe_stem, stem_problem


@pytest.mark.parametrize("text", ["cut_in", "cut in, v2", "Überholen-3", "r157 (50 kmh)", "é" * 100, "x" * MAX_STEM,
                                  "console", "COM10", "aux_road"])
def test_a_file_name_is_its_own_stem(text):
    assert stem_problem(text) is None
    assert safe_stem(text) == text


@pytest.mark.parametrize("text, reason, stem", [
    ("", "empty", "unnamed"),
    ("../../x", "'/'", "_.._x"),
    ("cut/in", "'/'", "cut_in"),
    ("cut\\in", "'\\\\'", "cut_in"),
    ("a:b", "':'", "a_b"),
    ("a\x00b", "'\\x00'", "a_b"),
    ("two\nlines", "'\\n'", "two_lines"),
    ("..", "start with '.'", "unnamed"),
    (".hidden", "start with '.'", "hidden"),
    (" padded ", "white space", "padded"),
    ("dot.", "end with '.'", "dot"),
    ("x" * 300, "at most 100 characters", "x" * 100),
    ("€" * 90, "at most 200 bytes", "€" * 66),
    ("\ud800", "'\\ud800'", "_"),
    ("CON", "device name of Windows ('CON'", "CON_"),  # CON.gif is the console on Windows
    ("nul.v2", "device name of Windows ('nul'", "nul_.v2"),
    ("Com1", "device name of Windows ('Com1'", "Com1_"),
])
def test_text_that_is_no_file_name_is_named_and_made_one(text, reason, stem):
    assert reason in stem_problem(text)
    assert safe_stem(text) == stem
    assert stem_problem(safe_stem(text)) is None


def test_the_figures_of_a_scenario_named_outside_the_folder_stay_inside_it(tmp_path):
    from react_mpc.figures import write_figures
    from react_mpc.sim import CruiseController, load_scenario, simulate

    # Built through the API, the loader's check bypassed: the writer must not follow the name out.
    scenario = dataclasses.replace(load_scenario("cut_in"), name="../escaped", duration=0.3)
    out = tmp_path / "a" / "out"
    out.mkdir(parents=True)
    written = write_figures({"react": simulate(scenario, CruiseController())}, out)
    assert all(path.parent == out for path in written)
    assert sorted(p.name for p in out.iterdir()) == sorted(f"_escaped-{kind}.png"
                                                           for kind in ("heatmap", "profiles", "trajectories"))
    assert sorted(p.name for p in tmp_path.rglob("*") if p.is_file()) == sorted(p.name for p in written)
