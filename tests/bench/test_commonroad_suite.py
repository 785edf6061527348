"""``python -m react_mpc.bench commonroad``: the shipped suite of published CommonRoad files,
their provenance, a run scored and stored, and the rerun that resumes from the database."""

import gzip
import json
import re

import pytest

pytest.importorskip("commonroad", reason='the CommonRoad suite needs the commonroad extra: '
                                         'pip install "react-mpc[commonroad]"')

from react_mpc.adapters import commonroad as adapter  # noqa: E402
from react_mpc.bench import commonroad as bench  # noqa: E402
from react_mpc.bench.__main__ import main  # noqa: E402

QUICK = ("ZAM_Tutorial-1_1_T-1", "ZAM_Zip-1_6_T-1")  # 3.5 s of highway; a merge the road cannot represent


def test_the_suite_holds_published_files_each_with_its_source_and_licence():
    files = adapter.published_scenarios()
    assert len(files) >= 25
    readme = (next(iter(files.values())).parent / "README.md").read_text()
    for name, path in files.items():
        row = next(line for line in readme.splitlines() if line.startswith(f"| `{name}.xml.gz`"))
        assert re.search(r"\| CommonRoad/[\w-]+ \| `[^`]+\.xml` \|", row), row  # repository and path
        assert "crime" not in row and "reactive-planner" not in row  # kept for an independent evaluation
        with gzip.open(path) as handle:  # the source file itself, compressed
            assert b"<commonRoad" in handle.read(4096)
    assert "BSD 3-Clause" in readme and "OpenStreetMap contributors" in readme
    scenario, _ = adapter.load(files["ZAM_Tutorial-1_1_T-1"])  # read through gzip
    assert str(scenario.scenario_id) == "ZAM_Tutorial-1_1_T-1"


def test_the_suite_scores_each_file_and_a_rerun_resumes(tmp_path, capsys):
    files = [str(adapter.published_scenarios()[name]) for name in QUICK]
    database = tmp_path / "bench.sqlite"
    assert main(["commonroad", "--db", str(database), "--json", *files]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["ran"] == 2 and result["summary"]["driven"] == 1 and result["summary"]["refused"] == 1
    row = result["rows"]["ZAM_Tutorial-1_1_T-1"]
    assert row["goal_reached"] and row["collision"] is None and row["steps"] == 35
    # the ego among traffic at 22.5 m/s keeps up with it
    assert row["traffic_speed"] == pytest.approx(22.5, abs=0.5) and abs(row["mean_speed"] - 22.5) < 0.2 * 22.5
    assert row["off_road_time"] == 0.0 and 0.0 < row["peak_lateral"] < 5.0 and row["step_median_ms"] > 0.0
    # the rerun reads both from the database and prints the same figures
    assert main(["commonroad", "--db", str(database), "--quiet", *files]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith(f"2 files (0 run now, 2 from {database}): 1 driven, 1 refused, 0 errors; goal reached in 1, "
                             "0 collisions")
    tutorial = next(line for line in out if line.startswith("ZAM_Tutorial-1_1_T-1")).split()
    assert tutorial[1:4] == ["yes", "none", f"{row['min_gap']:.2f}"]
    assert re.search(r"^ZAM_Zip-1_6_T-1 +refused: lanelet 28: .* a Road keeps one number of lanes$", "\n".join(out), re.M)


def test_the_suite_names_what_it_cannot_read(tmp_path, capsys):
    for argv, named in ((["commonroad", str(tmp_path / "nowhere.xml")], "nowhere.xml: no such CommonRoad file"),
                        (["commonroad", str(tmp_path)], "no CommonRoad files (.xml, .xml.gz) in")):
        with pytest.raises(SystemExit) as exit_:
            main(argv)
        assert exit_.value.code == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and named in err, err
    broken = tmp_path / "broken.xml.gz"
    broken.write_bytes(gzip.compress(b"<commonRoad>not a scenario"))
    row = bench.evaluate(broken, None)
    assert row["outcome"] == "refused" and "not a readable CommonRoad scenario" in row["reason"]
