"""The command lines: bad input is one line on standard error naming the flag, file or
key and the value, with exit status 2 (never a traceback); ``--version``; the console
script; progress lines when standard error is not a terminal."""

import io
import subprocess
import sys
from pathlib import Path

import pytest

from react_mpc import __version__
from react_mpc._cli import Progress
from react_mpc.bench.__main__ import main as bench
from react_mpc.cli import main as react_mpc
from react_mpc.demo import main as demo
from react_mpc.resources import data_dir

SHIPPED = data_dir("scenarios") / "cut_in.toml"


def _edited(tmp_path: Path, old: str, new: str, name: str = "edited.toml") -> Path:
    text = SHIPPED.read_text(encoding="utf-8")
    assert old in text
    path = tmp_path / name
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return path


def _usage_error(capsys, command, argv) -> str:
    """Run ``command(argv)``; it must exit with status 2 and one line on stderr."""
    with pytest.raises(SystemExit) as exit_:
        command(argv)
    err = capsys.readouterr().err
    assert exit_.value.code == 2, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_scenario_values_are_named_by_their_key_in_the_file(tmp_path, capsys):
    fast = _edited(tmp_path, "speed_kmh = 20.0\ndesired_kmh", "speed_kmh = 1e6\ndesired_kmh")
    line = _usage_error(capsys, demo, [str(fast), "--no-figures", "--out", str(tmp_path)])
    assert "edited.toml" in line and "ego.speed_kmh" in line and "1000000" in line
    long = _edited(tmp_path, "duration = 10.0", "duration = 1e7")
    line = _usage_error(capsys, demo, [str(long), "--no-figures", "--out", str(tmp_path)])
    assert "duration" in line and "10000000" in line
    text = _edited(tmp_path, "x = 10.0", 'x = "5"')
    line = _usage_error(capsys, demo, [str(text), "--no-figures", "--out", str(tmp_path)])
    assert "participants[0].x" in line and "'5'" in line


def test_scenario_files_that_are_not_scenarios(tmp_path, capsys):
    other = tmp_path / "notes.txt"
    other.write_text("speed = 5\n")
    assert ".toml" in _usage_error(capsys, demo, [str(other)])
    assert "no such scenario file" in _usage_error(capsys, demo, ["roundabout"])


def test_demo_output_folder_that_is_a_file_is_refused_before_simulating(tmp_path, capsys):
    blocker = tmp_path / "results"
    blocker.write_text("")
    line = _usage_error(capsys, demo, ["cut_in", "--out", str(blocker)])
    assert "--out" in line and str(blocker) in line
    assert not list(tmp_path.glob("*.npz"))


def test_database_flags(tmp_path, capsys):
    garbage = tmp_path / "garbage.db"
    garbage.write_text("this is not SQLite\n" * 20)
    line = _usage_error(capsys, bench, ["report", "--db", str(garbage)])
    assert "--db" in line and str(garbage) in line
    line = _usage_error(capsys, bench, ["report", "--db", str(tmp_path / "missing.sqlite")])
    assert "--db" in line and "missing.sqlite" in line
    line = _usage_error(capsys, bench, ["sweep", "--controllers", "cruise", "--scenarios", "free_driving",
                                        "--variations", "1", "--db", str(garbage), "--quiet"])
    assert "--db" in line and str(garbage) in line


@pytest.mark.parametrize("argv, flag, value", [
    (["latency", "--plan-repeats", "0"], "--plan-repeats", "0"),
    (["latency", "--repeats", "-3"], "--repeats", "-3"),
    (["latency", "--deadline", "nan"], "--deadline", "nan"),
    (["latency", "--loop-variations", "21"], "--loop-variations", "21"),
    (["latency", "--seed", "-1"], "--seed", "-1"),
    (["sweep", "--time-limit", "-1"], "--time-limit", "-1"),
    (["sweep", "--time-limit", "nan"], "--time-limit", "nan"),
    (["sweep", "--jobs", "0"], "--jobs", "0"),
    (["sweep", "--variations", "0"], "--variations", "0"),
    (["sweep", "--controllers", "warp-drive"], "--controllers", "warp-drive"),
    (["sweep", "--scenarios", "roundabout"], "--scenarios", "roundabout"),
    (["calibration", "--ngsim", "no/such/folder"], "--ngsim", "no/such/folder"),
    (["calibration", "--jobs", "0"], "--jobs", "0"),
    (["calibration", "--scenarios", "roundabout", "--jobs", "1"], "--scenarios", "roundabout"),
    (["fuzz", "--steps", "0"], "--steps", "0"),
])
def test_bench_flags(capsys, tmp_path, argv, flag, value):
    if argv[0] == "sweep":
        argv = [*argv, "--db", str(tmp_path / "bench.sqlite")]
    line = _usage_error(capsys, bench, argv)
    assert flag in line and value in line


def test_every_entry_point_tells_its_version(capsys):
    for command, argv in ((demo, ["--version"]), (bench, ["--version"]), (react_mpc, ["--version"])):
        with pytest.raises(SystemExit) as exit_:
            command(argv)
        assert exit_.value.code == 0
        assert capsys.readouterr().out.split()[-1] == __version__


def test_console_script_dispatches_to_demo_and_bench(capsys):
    assert react_mpc(["demo", "--list"]) == 0
    assert "intersection" in capsys.readouterr().out
    line = _usage_error(capsys, react_mpc, ["bench", "latency", "--plan-repeats", "0"])
    assert line.startswith("react-mpc bench: error:") and "--plan-repeats" in line
    # installed as a console script by pip (the test environment installs the project)
    script = Path(sys.executable).with_name("react-mpc")
    if script.exists():
        result = subprocess.run([str(script), "--version"], capture_output=True, text=True, check=True)
        assert result.stdout.strip() == f"react-mpc {__version__}"


def test_help_texts_carry_no_rest_markup(capsys):
    helps = [(demo, ["--help"]), (bench, ["--help"]), (react_mpc, ["--help"]), (react_mpc, ["build", "--help"])]
    helps += [(bench, [name, "--help"]) for name in ("latency", "calibration", "sweep", "fuzz", "report")]
    for command, argv in helps:
        with pytest.raises(SystemExit):
            command(argv)
        assert "`" not in capsys.readouterr().out


def test_progress_off_a_terminal_is_a_line_per_tenth_and_quiet_is_silent():
    stream = io.StringIO()
    with Progress("sweep", 200, unit="runs", stream=stream) as progress:
        for done in range(1, 201):
            progress(done, 200)
    lines = stream.getvalue().splitlines()
    assert lines[0] == "[sweep] 20/200 runs (10 %)" and lines[-1] == "[sweep] 200/200 runs (100 %)"
    assert len(lines) == 10
    stream = io.StringIO()
    with Progress("sweep", 200, quiet=True, stream=stream) as progress:
        progress(200, 200)
        progress.note("done")
    assert stream.getvalue() == ""


def test_demo_progress_reaches_a_log_file(tmp_path):
    result = subprocess.run([sys.executable, "-m", "react_mpc.demo", "free_driving", "--no-figures", "--out",
                             str(tmp_path)], capture_output=True, text=True, check=True)
    progress = [line for line in result.stderr.splitlines() if line.startswith("[free_driving: react]")]
    assert progress and progress[-1].endswith("(100 %)")
    quiet = subprocess.run([sys.executable, "-m", "react_mpc.demo", "free_driving", "--no-figures", "--quiet",
                            "--out", str(tmp_path)], capture_output=True, text=True, check=True)
    assert "[free_driving" not in quiet.stderr


def _family_file(tmp_path: Path, extra: str) -> Path:
    text = SHIPPED.read_text(encoding="utf-8")
    head, _, _ = text.partition("[family]")
    path = tmp_path / "cut_in.toml"
    path.write_text(head + "[family]\nvariations = 4\n" + extra, encoding="utf-8")
    return path


@pytest.mark.parametrize("extra, named", [
    ('[family.choices]\n"participants.0.kind" = ["truck", "tank"]\n', ("family.choices", "participants.0.kind", "tank")),
    ('[family.ranges]\n"participants.5.x" = [1.0, 2.0]\n', ("participants.5.x", "does not exist")),
    ('[family.ranges]\n"participants.0.speed_kmh" = [40.0, 1e6]\n', ("family.ranges", "participants.0.speed_kmh", "at 1000000.0")),
    # issue 28: the source of a follow named under its own key, not a KeyError under the first range's
    ('[family.ranges]\n"ego.speed_kmh" = [16.0, 24.0]\n[family.follow]\n"ego.desired_kmh" = ""\n',
     ("family.follow.ego.desired_kmh", "takes its value from ''", "no key of the scenario")),
    ('[family.follow]\n"ego.desired_kmh" = ["ego.speed", 1.0]\n', ("family.follow.ego.desired_kmh", "'ego.speed'")),
    ('[family.follow]\n"ego.desire" = "ego.speed_kmh"\n', ("family.follow.ego.desire", "no key of the scenario")),
])
def test_a_bad_family_is_refused_before_the_sweep_naming_its_key(tmp_path, capsys, extra, named):
    path = _family_file(tmp_path, extra)
    line = _usage_error(capsys, bench, ["sweep", "--controllers", "cruise", "--scenarios", str(path),
                                        "--db", str(tmp_path / "bench.sqlite"), "--quiet"])
    assert all(part in line for part in named), line
    assert not (tmp_path / "bench.sqlite").exists()


def test_more_bad_flags_of_the_sweep_and_the_report(tmp_path, capsys):
    blocker = tmp_path / "plots"
    blocker.write_text("")
    db = str(tmp_path / "bench.sqlite")
    common = ["sweep", "--controllers", "cruise", "--scenarios", "free_driving", "--variations", "1", "--db", db]
    assert "--seed" in _usage_error(capsys, bench, [*common, "--seed", "-1"])
    assert "--out" in _usage_error(capsys, bench, [*common, "--out", str(blocker)])
    assert not Path(db).exists()  # refused before any run
    line = _usage_error(capsys, bench, ["sweep", "--controllers", "os:path", "--db", db])
    assert "os:path" in line and "not a class or factory" in line
    assert "(see --help)" in _usage_error(capsys, bench, ["sweep", "--no-such-flag"])  # argparse's own, one line
    assert "--grid 'beta=-1'" in _usage_error(capsys, bench, ["calibration", "--grid", "beta=-1"])


def test_subcommands_tell_the_version_and_a_closed_pipe_is_quiet():
    result = subprocess.run([sys.executable, "-m", "react_mpc.bench", "sweep", "--version"], capture_output=True,
                            text=True, check=True)
    assert result.stdout.split()[-1] == __version__
    piped = subprocess.run(f"{sys.executable} -m react_mpc.demo --list | head -1", shell=True, capture_output=True,
                           text=True)
    assert len(piped.stdout.splitlines()) == 1 and "Traceback" not in piped.stderr and "Broken" not in piped.stderr


def test_a_scenario_whose_name_differs_from_its_file_is_logged(tmp_path, caplog):
    from react_mpc.sim import load_scenario

    other = tmp_path / "my_copy.toml"
    other.write_text(SHIPPED.read_text(encoding="utf-8"), encoding="utf-8")
    with caplog.at_level("WARNING", logger="react_mpc"):
        assert load_scenario(other).name == "cut_in"
    assert any("differs from the file name" in r.getMessage() for r in caplog.records)


@pytest.mark.parametrize("seed", ["99999999999999999999999", str(2**63), "-1", "1e3", "9" * 5000])
def test_a_seed_the_database_cannot_store_is_refused_as_the_flags_are_read(tmp_path, capsys, seed):
    db = tmp_path / "bench.sqlite"
    line = _usage_error(capsys, bench, ["sweep", "--controllers", "cruise", "--scenarios", "free_driving",
                                        "--variations", "1", "--db", str(db), "--seed", seed, "--quiet"])
    assert "--seed" in line and "9223372036854775807" in line and seed[:20] in line and len(line) < 300
    assert not db.exists()  # before any run (the run used to end in an OverflowError)
    assert "--seed" in _usage_error(capsys, bench, ["fuzz", "--seed", seed])


def test_the_largest_seed_is_stored(tmp_path):
    from react_mpc.bench.sweep import MAX_SEED, plan_cases

    assert {case.seed for case in plan_cases(["cruise"], ["free_driving"], 1, MAX_SEED)} == {MAX_SEED}
    with pytest.raises(ValueError, match=r"seed must be an integer in \[0, 9223372036854775807\]"):
        plan_cases(["cruise"], ["free_driving"], 1, MAX_SEED + 1)


def test_the_report_never_writes_to_the_database_it_reads(tmp_path, capsys):
    import hashlib
    import sqlite3

    other = tmp_path / "other.sqlite"
    with sqlite3.connect(other) as connection:
        connection.execute("CREATE TABLE notes (text TEXT)")
        connection.execute("INSERT INTO notes VALUES ('mine')")
    connection.close()
    before = hashlib.sha256(other.read_bytes()).hexdigest()
    line = _usage_error(capsys, bench, ["report", "--db", str(other), "--out", str(tmp_path / "plots")])
    assert "--db" in line and "is not a react-mpc results database" in line and "runs" in line
    assert hashlib.sha256(other.read_bytes()).hexdigest() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["other.sqlite"]  # no journal, no -wal, no plots
    with sqlite3.connect(other) as connection:
        assert connection.execute("PRAGMA journal_mode").fetchone()[0] == "delete"
        assert [r[0] for r in connection.execute("SELECT name FROM sqlite_master")] == ["notes"]
    connection.close()
    missing = tmp_path / "missing.sqlite"
    assert "no such results database" in _usage_error(capsys, bench, ["report", "--db", str(missing)])
    assert not missing.exists()


def test_the_report_leaves_no_side_files_beside_a_foreign_wal_database(tmp_path, capsys):
    import hashlib
    import sqlite3

    other = tmp_path / "wal.sqlite"
    connection = sqlite3.connect(other)
    connection.execute("PRAGMA journal_mode=WAL")
    connection.execute("CREATE TABLE notes (text TEXT)")
    connection.commit()
    connection.close()
    before = hashlib.sha256(other.read_bytes()).hexdigest()
    line = _usage_error(capsys, bench, ["report", "--db", str(other), "--out", str(tmp_path / "plots")])
    assert "is not a react-mpc results database" in line
    assert hashlib.sha256(other.read_bytes()).hexdigest() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["wal.sqlite"]  # no -wal or -shm nobody would remove


def test_a_results_database_is_reported_unchanged(tmp_path, capsys):
    import hashlib

    from react_mpc.bench.sweep import connect

    db = tmp_path / "bench.sqlite"
    connect(db).close()
    before = hashlib.sha256(db.read_bytes()).hexdigest()
    assert bench(["report", "--db", str(db), "--json", "--out", str(tmp_path)]) == 0
    assert capsys.readouterr().out.strip() == "[]"
    assert hashlib.sha256(db.read_bytes()).hexdigest() == before


def test_a_name_that_is_no_file_name_is_refused_before_the_simulation(tmp_path, capsys):
    out = tmp_path / "out"
    for name in ("../../x", "cut/in", ""):
        path = _edited(tmp_path, 'name = "cut_in"', f'name = "{name}"')
        line = _usage_error(capsys, demo, [str(path), "--out", str(out), "--quiet"])
        assert "edited.toml: name:" in line
    assert not out.exists()  # refused before the folder, the runs and the files


def test_the_demo_names_its_files_after_the_scenario_inside_out(tmp_path, capsys):
    path = _edited(tmp_path, 'name = "cut_in"', 'name = "cut in, v2"', "v2.toml")
    path.write_text(path.read_text(encoding="utf-8").replace("duration = 10.0", "duration = 0.3"), encoding="utf-8")
    out = tmp_path / "out"
    assert demo([str(path), "--out", str(out), "--quiet"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["cut in, v2-heatmap.png", "cut in, v2-profiles.png",
                                                     "cut in, v2-react.npz", "cut in, v2-trajectories.png"]
    assert "cut in, v2-react.npz" in capsys.readouterr().out


def test_the_build_command_without_a_compiler_is_one_line(capsys, monkeypatch, tmp_path):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    line = _usage_error(capsys, react_mpc, ["build", "--cache", str(tmp_path / "cache")])
    assert line.startswith("react-mpc build: error:") and "no C compiler" in line
    line = _usage_error(capsys, bench, ["latency", "--codegen"])
    assert "--codegen" in line and "no C compiler" in line
    assert not (tmp_path / "cache").exists()


def test_the_build_command_refuses_an_unknown_set_by_name(capsys, tmp_path):
    from react_mpc.ocp import codegen

    if codegen.compiler() is None:
        pytest.skip("no C compiler")
    line = _usage_error(capsys, react_mpc, ["build", "--parameters", "fastest", "--cache", str(tmp_path)])
    assert "fastest" in line
