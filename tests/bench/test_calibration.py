"""The calibration study: REACT as a monitor on labelled scenes, and its command line."""

import json
from pathlib import Path

import pytest

from react_mpc.bench.__main__ import main
from react_mpc.bench.calibration import calibration, evaluate, ngsim_episodes, parse_grid, scenario_episodes
from react_mpc.params import risk_parameters

SHIPPED = Path(__file__).resolve().parents[2] / "scenarios" / "data" / "ngsim-i80"
SCENARIOS = ["car_following_braking", "steady_following"]


@pytest.fixture(scope="module")
def NGSIM(tmp_path_factory):  # noqa: N802 - one chain of the shipped ones keeps the study quick
    folder = tmp_path_factory.mktemp("ngsim")
    chain = "213_222_234_252_253_254.csv"
    (folder / chain).write_bytes((SHIPPED / chain).read_bytes())
    return folder


@pytest.fixture(scope="module")
def episodes(NGSIM):  # noqa: N803
    return scenario_episodes(SCENARIOS) + ngsim_episodes(NGSIM)


def test_the_episodes_carry_their_labels(episodes, NGSIM):  # noqa: N803
    by_name = {e.name: e for e in episodes}
    braking = by_name["car_following_braking"]
    assert braking.hazardous and braking.t_f > 0
    assert not by_name["steady_following"].hazardous
    chains = [e for e in episodes if e.name.startswith("ngsim:")]
    assert len(chains) == 1 and not chains[0].hazardous
    # Every 0.3 s of the 10 Hz recording, the fifth car amid the other five: four ahead, one behind.
    scenes = chains[0].scenes
    assert scenes[1].time - scenes[0].time == pytest.approx(0.3)
    assert all([p.x > s.ego.x for p in s.participants] == [True] * 4 + [False] for s in scenes)
    with pytest.raises(ValueError, match="ego_vehicle"):
        ngsim_episodes(NGSIM, ego_vehicle=7)


def test_an_oversensitive_set_false_alarms_and_a_deaf_one_misses(episodes):
    default = evaluate(risk_parameters(), episodes)
    assert default["episodes"]["steady_following"] == "quiet"
    assert isinstance(default["episodes"]["car_following_braking"], float)  # a lead time, not FA or miss

    touchy = evaluate(risk_parameters().replace(reference_fraction=1e-3), episodes)
    assert touchy["episodes"]["steady_following"] == "FA"
    assert touchy["ngsim_warned"] == 1 and touchy["false_alarms"] >= 1

    deaf = evaluate(risk_parameters().replace(reference_fraction=1e6), episodes)
    assert deaf["episodes"]["car_following_braking"] == "miss"
    assert deaf["misses"] == 1 and deaf["ngsim_warned"] == 0 and deaf["false_alarms"] == 0


def test_candidates_are_ranked_false_alarms_first(NGSIM):  # noqa: N803
    kappa = risk_parameters().normalisation.reference_fraction
    rows = calibration(NGSIM, {"reference_fraction": (1e-3, kappa)}, scenarios=SCENARIOS)
    ranked = [(r["name"], r["changes"].get("reference_fraction")) for r in rows]
    assert ranked.index((None, kappa)) < ranked.index((None, 1e-3))
    counts = [(r["result"]["false_alarms"], r["result"]["misses"]) for r in rows]
    assert counts == sorted(counts)
    # The candidate equal to the shipped default gives the default's outcome.
    by_set = {r["name"]: r["result"] for r in rows}
    same = next(r["result"] for r in rows if r["changes"] == {"reference_fraction": kappa})
    assert same == by_set["default"]


def test_the_shipped_chains_are_the_default_data_without_the_artefacts():
    from react_mpc.bench.calibration import ARTEFACTS
    from react_mpc.resources import data_dir

    folder = data_dir("scenarios") / "data" / "ngsim-i80"
    files = sorted(folder.glob("*.csv"))
    assert len(files) == 75 and all((folder / f"{name}.csv").is_file() for name in ARTEFACTS)
    assert len(ngsim_episodes(folder)) == 75 - len(ARTEFACTS)


def test_the_command_line_prints_json_and_rejects_a_bad_grid(capsys, NGSIM):  # noqa: N803
    code = main(["calibration", "--ngsim", str(NGSIM), "--jobs", "1", "--scenarios", "steady_following",
                 "--grid", "beta=64,128", "--json"])
    rows = json.loads(capsys.readouterr().out)
    assert code == 0
    assert sorted(r["changes"].get("beta") for r in rows if r["name"] is None) == [64.0, 128.0]
    assert {r["name"] for r in rows} == {None, "default", "paper"}
    with pytest.raises(SystemExit) as exit_:
        main(["calibration", "--ngsim", str(NGSIM), "--grid", "kappa=1"])
    assert exit_.value.code == 2 and "kappa" in capsys.readouterr().err
    with pytest.raises(ValueError, match="numbers"):
        parse_grid(["beta=fast"])


def test_recorded_human_runs_carry_the_drivers_pedal():
    # The human brakes in car-following braking: the recorded scenes must show it as S_brake,
    # as the simulator's own monitor of the human does (eq. 11's T2' = T2 (1 − S_brake)).
    braking = scenario_episodes(["car_following_braking"])[0]
    assert max(s.braking for s in braking.scenes) > 0.3


def test_held_out_calibration_sees_only_the_calibration_split(monkeypatch):
    from react_mpc.bench import calibration as c, warning_study as w

    seen = []
    original = c.build_episode  # the warnings study's episodes (bench/episodes.py), as the calibration uses them

    def recording(name, ngsim=None, seed=0):
        seen.append(name)
        return original(name, ngsim, seed)

    monkeypatch.setattr(c, "build_episode", recording)
    monkeypatch.setattr(c, "episode_names", lambda variations=10, ngsim=None: [
        "scenario:car_following_braking", "family:car_following_braking:0", "family:car_following_braking:1",
        "family:car_following_braking:2", "ngsim:213_222_234_252_253_254#5", "ngsim:1_11_24_44_55_54#5"])
    rows = calibration(SHIPPED, {"beta": (128.0,)}, held_out=True)
    assert seen and all(w.split_of(n) == "calibration" for n in seen)
    assert "scenario:car_following_braking" not in seen  # the paper's cases are test data
    assert {r["name"] for r in rows} == {None, "default", "paper"}
