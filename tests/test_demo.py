"""The main job: ``python -m react_mpc.demo intersection`` (headless)."""

import json
import subprocess
import sys

from react_mpc.demo import main


def test_demo_runs_the_closed_loop_and_writes_its_figures(tmp_path, capsys):
    assert main(["intersection", "--out", str(tmp_path), "--compare"]) == 0
    out = capsys.readouterr().out
    assert "Car B crossing from the front" in out and "[human]" in out and "collision: no" in out
    for suffix in ("heatmap.png", "trajectories.png", "profiles.png"):
        assert (tmp_path / f"intersection-{suffix}").stat().st_size > 10_000
    assert (tmp_path / "intersection-react.npz").exists() and (tmp_path / "intersection-human.npz").exists()


def test_demo_json_parses_with_the_documented_keys(tmp_path):
    result = subprocess.run([sys.executable, "-m", "react_mpc.demo", "car_following_braking", "--json",
                             "--no-figures", "--out", str(tmp_path)], capture_output=True, text=True, check=True)
    data = json.loads(result.stdout)
    for key in ("scenario", "collision", "first_warning_time", "lead_time", "false_alarm", "miss", "min_gap"):
        assert key in data
    assert set(data["latency_ms"]) >= {"median", "p99"}
    assert data["scenario"] == "car_following_braking" and data["collision"] is False


def test_demo_lists_and_animates(tmp_path, capsys):
    assert main(["--list"]) == 0
    assert "ngsim_following" in capsys.readouterr().out
    assert main(["cut_in", "--animate", "--no-figures", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "cut_in.gif").stat().st_size > 10_000


def test_demo_rejects_unknown_scenarios():
    result = subprocess.run([sys.executable, "-m", "react_mpc.demo", "roundabout"], capture_output=True, text=True)
    assert result.returncode == 2 and "no such scenario file" in result.stderr


def test_demo_names_a_dt_the_planner_cannot_serve_in_one_line(tmp_path, capsys):
    """issue 28: a scenario of dt = 1 s ran the planner's 0.1 s controls held for a second."""
    from react_mpc.resources import data_dir

    text = (data_dir("scenarios") / "cut_in.toml").read_text(encoding="utf-8")
    path = tmp_path / "cut_in.toml"
    path.write_text(text.replace("duration = 10.0", "duration = 10.0\ndt = 1.0", 1), encoding="utf-8")
    try:
        main([str(path), "--no-figures", "--out", str(tmp_path / "out")])
    except SystemExit as exit:
        assert exit.code == 2
    else:
        raise AssertionError("the demo ran a dt the planner cannot serve")
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and "scenario.dt = 1 s but the controller 'react' must be stepped every 0.1 s" in error[0]
    assert not (tmp_path / "out").exists()  # refused before any output: no empty folder left behind
