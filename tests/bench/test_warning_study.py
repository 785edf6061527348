"""The warnings study: five monitors on identical scenes, held-out split, curves, NHTSA check."""

import json
import math
import zlib

import numpy as np
import pytest

from react_mpc import EgoState, Participant, Road
from react_mpc.bench import warning_study as w
from react_mpc.bench.calibration import Scene
from react_mpc.params import risk_parameters

ROAD = Road.straight(lanes=2)
NAMES = ["scenario:ccr_stationary", "scenario:steady_following", "ngsim:213_222_234_252_253_254#5"]


def scene(gap: float | None, ego_speed: float = 13.9, lead_speed: float = 0.0) -> Scene:
    others = () if gap is None else (Participant(kind="car", x=gap, y=0.0, heading=0.0, speed=lead_speed),)
    return Scene(0.0, EgoState(x=0.0, y=0.0, heading=0.0, speed=ego_speed), others, ROAD, ego_speed, 0.0)


def test_every_model_scores_the_same_scene_and_rises_with_danger():
    params = risk_parameters()
    empty = w.scores(scene(None), params)
    near = w.scores(scene(15.0), params)
    far = w.scores(scene(120.0), params)
    assert set(empty) == set(w.MODELS) == {"REACT", "TTC", "THW", "RSS", "DRF"}
    for model in w.MODELS:
        assert empty[model][1] == 0 and empty[model][0] <= far[model][0] + 1e-12
        assert empty[model][0] < w.MODELS[model].warning
        assert near[model][0] > far[model][0]
        # A stopped car 15 m ahead at 50 km/h (TTC 1.1 s) is above every model's own warning threshold.
        assert near[model][0] >= w.MODELS[model].warning and near[model][1] >= 1


def test_the_split_is_a_fixed_rule_that_keeps_a_chain_together():
    names = w.episode_names(variations=4)
    splits = {n: w.split_of(n) for n in names}
    assert all(s == "test" for n, s in splits.items() if n.startswith("scenario:"))
    chains = {}
    for n, s in splits.items():
        if n.startswith("ngsim:"):
            chains.setdefault(n.split("#")[0], set()).add(s)
    assert len(chains) == 72 and all(len(s) == 1 for s in chains.values())
    both = {s for n, s in splits.items() if not n.startswith("scenario:")}
    assert both == {"calibration", "test"}
    # The rule is CRC-32 parity of the name (a chain's), pinned here on names of each kind:
    assert [w.split_of(n) for n in ("family:cut_in:0", "family:cut_in:1", "ngsim:1_11_24_44_55_54#3",
                                    "ngsim:213_222_234_252_253_254#6")] == [
        "calibration" if zlib.crc32(k.encode()) % 2 == 0 else "test"
        for k in ("family:cut_in:0", "family:cut_in:1", "ngsim:1_11_24_44_55_54", "ngsim:213_222_234_252_253_254")]


def _row(kind, scores, t_f=None, dt=0.5, t_crit=None):
    times = list(np.arange(len(scores)) * dt)
    return {"name": f"x{len(scores)}{kind}", "kind": kind, "split": "test", "t_f": t_f, "t_crit": t_crit,
            "times": times,
            "duration": len(scores) * dt, "scores": {"TTC": scores}, "levels": {"TTC": [0] * len(scores)}}


def test_an_operating_point_counts_warnings_in_time_early_missed_and_alarm_events():
    rows = [
        _row("hazard", [0, 0, 0, 0, 5, 5], t_f=1.5, t_crit=3.0),  # at 2.0 s, 1 s before the closest approach
        _row("hazard", [5, 0, 0, 0, 5, 5], t_f=1.5, t_crit=3.0),  # warned before t_f: early
        _row("hazard", [0] * 12 + [5], t_f=1.0, t_crit=6.0),  # at 6.0 s, at the closest approach: missed
        _row("normal", [0, 5, 0]),
        # real traffic, 1 hour at 0.3 s steps: alarms 0.6 s apart are one event, 1.2 s apart two
        {**_row("real", [0, 5, 0, 5, 0, 0, 0, 5] + [0] * 11992, dt=0.3), "duration": 3600.0},
    ]
    p = w.operating_point(rows, "TTC", 1.0)
    assert (p["hazards"], p["in_time"], p["early"], p["missed"]) == (3, 1, 1, 1)
    assert p["median_delay"] == pytest.approx(0.5)
    assert p["real_events_per_hour"] == pytest.approx(2.0) and p["normal_false_alarms"] == 1
    quiet = w.operating_point(rows, "TTC", 10.0)
    assert quiet["in_time"] == 0 and quiet["real_events_per_hour"] == 0.0 and quiet["missed"] == 3


def test_in_time_at_a_budget_takes_the_best_threshold_within_it():
    points = [{"real_events_per_hour": 10.0, "in_time_rate": 0.9}, {"real_events_per_hour": 2.0, "in_time_rate": 0.6},
              {"real_events_per_hour": 0.0, "in_time_rate": 0.3}]
    assert w.in_time_at(points, 0.0) == 0.3 and w.in_time_at(points, 5.0) == 0.6 and w.in_time_at(points, 100) == 0.9


@pytest.fixture(scope="module")
def small_study(tmp_path_factory):
    db = tmp_path_factory.mktemp("warnings") / "bench.sqlite"
    original = w.episode_names
    w.episode_names = lambda variations=10, ngsim=None: NAMES
    try:
        first = w.study(db, jobs=1)
        again = w.study(db, jobs=2)
    finally:
        w.episode_names = original
    return db, first, again


def test_the_study_stores_each_episode_once_and_resumes(small_study):
    db, first, again = small_study
    assert first == {"episodes": 3, "scored": 3, "skipped": 0}
    assert again == {"episodes": 3, "scored": 0, "skipped": 3}
    rows = w.load_episodes(db)
    assert [r["kind"] for r in rows] == ["real", "hazard", "normal"]  # ordered by name
    for row in rows:
        assert set(row["scores"]) == set(w.MODELS) and all(len(v) == len(row["times"]) for v in row["scores"].values())
        assert all(math.isfinite(v) for v in row["scores"]["REACT"])


def test_nhtsa_criterion_reads_each_models_first_warning(small_study):
    db, _, _ = small_study
    check = w.nhtsa_check(w.load_episodes(db))["ccr_stationary"]
    assert check["required_ttc"] == 2.1
    # TTC's own level 1 is TTC < 3 s: at its first warning the TTC is just below 3 s (one 0.1 s step).
    assert 2.7 < check["TTC"]["ttc"] < 3.0 and check["TTC"]["pass"]
    for model in w.MODELS:
        c = check[model]
        assert c["ttc"] is None or c["pass"] == (c["ttc"] >= 2.1)


def test_the_command_prints_tables_and_writes_the_curves(small_study, tmp_path, capsys, monkeypatch):
    from react_mpc.bench.__main__ import main

    db, _, _ = small_study
    monkeypatch.setattr(w, "episode_names", lambda variations=10, ngsim=None: NAMES)
    assert main(["warnings", "--db", str(db), "--split", "all", "--out", str(tmp_path), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "NHTSA FCW criterion" in out and "REACT" in out and "DRF" in out
    assert (tmp_path / "warnings-default-all.png").stat().st_size > 10_000
    assert main(["warnings", "--db", str(db), "--split", "all", "--out", str(tmp_path), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data["curves"]) == set(w.MODELS) and data["episodes"] == {"hazard": 1, "normal": 1, "real": 1}
    with pytest.raises(SystemExit) as exit_:
        main(["warnings", "--risk", "nonsense", "--db", str(db)])
    assert exit_.value.code == 2 and "--risk nonsense" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["scenario:cut_in", "scenario:rear_approaching", "ngsim:427_428_435_449_453_459#2"])
def test_reacts_score_is_one_exactly_where_its_level_turns_one(name):
    row = w.score_episode(name)
    score, level = np.asarray(row["scores"]["REACT"]), np.asarray(row["levels"]["REACT"])
    assert np.array_equal(score >= 1.0, level >= 1)
    assert (level >= 1).any()  # each of these episodes has warnings to compare


def test_the_due_time_is_the_closest_approach_of_the_unwarned_run(small_study):
    db, _, _ = small_study
    row = next(r for r in w.load_episodes(db) if r["name"] == "scenario:ccr_stationary")
    # CCRs: 100 m to a stopped car from t = 0 (t_f = 0); the human stops behind it, so the
    # closest approach comes seconds later and a warning at TTC 3 s is in time.
    assert row["t_f"] == 0.0 and row["t_crit"] > 5.0
    assert w.operating_point([row], "TTC", w.MODELS["TTC"].warning)["in_time"] == 1


def test_stored_rows_belong_to_their_parameters(small_study):
    db, _, _ = small_study
    assert w.config_key("default") != w.config_key("relative")
    assert w.load_episodes(db, "relative") == []  # nothing stored for that set: nothing reused
    assert [r["name"] for r in w.load_episodes(db, names=NAMES[:1])] == NAMES[:1]
