"""The scenario loader and the behaviours at the edges of their input (issue 28): a path
participant moves at the speed it reports, and what cannot be meant — a participant
following itself, a name that is no file name, a lane no vehicle fits, a turn of no
radius, a replay file name the system cannot take — is one ScenarioError naming the file
and the key, before any work."""

import dataclasses
import math

import numpy as np
import pytest

from react_mpc.resources import data_dir
from react_mpc.sim import ScenarioError, load_scenario
from react_mpc.sim.behaviours import World, behaviour_for

CUT_IN = (data_dir("scenarios") / "cut_in.toml").read_text(encoding="utf-8")
LANE_CHANGE = 'type = "lane_change"\nat = 1.0\nduration = 2.5\nlateral = -3.5\ntarget_kmh = 25.0\naccel = 1.5'


def _cut_in(tmp_path, old: str, new: str, name: str = "cut_in.toml"):
    assert old in CUT_IN
    path = tmp_path / name
    path.write_text(CUT_IN.replace(old, new, 1), encoding="utf-8")
    return path


def _drive(spec, road, steps: int) -> np.ndarray:
    """x, y, speed of a participant after each of ``steps`` steps of 0.1 s."""
    agent, state, out = behaviour_for(spec, road), spec.initial, []
    for k in range(steps):
        state = agent.step(state, 0.1 * k, 0.1, World(None, {}))
        out.append((state.x, state.y, state.speed))
    return np.array(out)


def test_a_path_whose_waypoints_repeat_a_point_moves_on_at_its_speed(tmp_path):
    # The trial's reproducer: it froze at (30, 0) after its last waypoint, reporting 5.6 m/s.
    path = _cut_in(tmp_path, LANE_CHANGE,
                   'type = "path"\nwaypoints = [[10.0, 3.5], [10.0, 3.5], [30.0, 0.0], [30.0, 0.0]]')
    scenario = load_scenario(path)
    spec = scenario.participants[0]
    track = _drive(spec, scenario.road.road, 80)  # 8 s at 5.6 m/s: 44 m, past the path's 20.3 m
    moved = np.hypot(*np.diff(track[:, :2], axis=0).T)
    assert np.allclose(track[:, 2], spec.initial.speed)
    assert np.all(moved == pytest.approx(spec.initial.speed * 0.1, rel=1e-6, abs=0.01))  # corners cut a little
    assert track[-1, 0] > 40.0  # straight on along the last leg, not held at (30, 0)
    leg, beyond = np.array([20.0, -3.5]), track[-1, :2] - [30.0, 0.0]
    assert leg[0] * beyond[1] - leg[1] * beyond[0] == pytest.approx(0.0, abs=1e-9)
    # The same path without the repeats gives the same motion.
    plain = load_scenario(_cut_in(tmp_path, LANE_CHANGE, 'type = "path"\nwaypoints = [[10.0, 3.5], [30.0, 0.0]]',
                                    "plain.toml"))
    assert np.allclose(_drive(plain.participants[0], plain.road.road, 80), track)


def test_a_path_of_no_length_is_refused_by_the_loader(tmp_path):
    path = _cut_in(tmp_path, LANE_CHANGE, 'type = "path"\nwaypoints = [[10.0, 3.5], [10.0, 3.5]]')
    with pytest.raises(ScenarioError, match=r"cut_in\.toml: participants\[0\]\.behaviour\.waypoints: the path has "
                                            r"no length.*\(10, 3\.5\)"):
        load_scenario(path)


def test_an_idm_participant_following_itself_is_refused(tmp_path):
    path = _cut_in(tmp_path, "width = 2.0\n", 'width = 2.0\n[participants.behaviour]\ntype = "idm"\n'
                                              'leader = "obstacle"\n')
    with pytest.raises(ScenarioError, match=r"cut_in\.toml: participants\[1\]\.behaviour\.leader: participant "
                                            r"'obstacle' cannot follow itself"):
        load_scenario(path)


def test_an_idm_leader_a_scenario_built_through_the_api_cannot_serve_is_refused_before_the_run():
    # The loader's checks bypassed: following itself it drove through the van ahead; an
    # unknown leader was a KeyError at the first step.
    from react_mpc.sim import CruiseController, simulate
    from react_mpc.sim.scenario import Behaviour

    scenario = load_scenario("cut_in")
    obstacle = scenario.participants[1]
    assert obstacle.initial.id == "obstacle"
    for leader, match in (("obstacle", r"participant 'obstacle': behaviour\.leader 'obstacle' is itself"),
                          ("van", r"participant 'obstacle': behaviour\.leader 'van' is no participant")):
        spec = dataclasses.replace(obstacle, behaviour=Behaviour("idm", {"leader": leader, "desired": None}))
        edited = dataclasses.replace(scenario, participants=(scenario.participants[0], spec))
        with pytest.raises(ValueError, match=match):
            simulate(edited, CruiseController())


@pytest.mark.parametrize("name, reason", [
    ("../../x", r"must not hold '/'"),
    ("cut/in", r"must not hold '/'"),
    ("cut\\\\in", r"must not hold '\\\\'"),
    ("", r"must not be empty"),
    ("..", r"must not start with '\.'"),
    ("a\\u0000b", r"must not hold '\\x00'"),
    ("line\\nbreak", r"must not hold '\\n'"),
    ("x" * 300, r"must hold at most 100 characters \(it holds 300\)"),
    (" cut_in", r"must not start or end with white space"),
    ("aux", r"must not be a device name of Windows \('aux'"),
])
def test_a_name_that_cannot_be_a_file_name_is_refused(tmp_path, name, reason):
    path = _cut_in(tmp_path, 'name = "cut_in"', f'name = "{name}"')
    with pytest.raises(ScenarioError, match=r"cut_in\.toml: name: names the output files, so it " + reason):
        load_scenario(path)


def test_names_that_are_file_names_load(tmp_path):
    for name in ("cut_in", "cut in, variant 2", "Überholen-3", "é" * 100):
        path = _cut_in(tmp_path, 'name = "cut_in"', f'name = "{name}"')
        assert load_scenario(path).name == name


def test_a_byte_order_mark_is_read_past(tmp_path):
    path = tmp_path / "cut_in.toml"
    path.write_bytes(b"\xef\xbb\xbf" + CUT_IN.encode("utf-8"))
    assert load_scenario(path) == dataclasses.replace(load_scenario("cut_in"), file=str(path))


@pytest.mark.parametrize("width, ok", [(0.01, False), (0.99, False), (1.0, True), (3.0, True)])
def test_lanes_narrower_than_the_one_floor_are_refused(tmp_path, width, ok):
    path = _cut_in(tmp_path, "lanes = 2\n", f"lanes = 2\nlane_width = {width}\n")
    if ok:
        assert load_scenario(path).road.road.lanes[0].width == width
    else:
        with pytest.raises(ScenarioError, match=rf"cut_in\.toml: road\.lane_width: must be >= 1\.0, got {width}"):
            load_scenario(path)


@pytest.mark.parametrize("radius, match", [
    ("1e-300", r"road\.turn_radius: must be >= 1\.0, got 1e-300"),
    ("0.5", r"road\.turn_radius: must be >= 1\.0, got 0\.5"),
    ("2.0", r"road\.turn_radius: 2 m gives no route: .*too tight"),
])
def test_a_turn_radius_is_reported_under_its_own_key(radius, match, tmp_path):
    text = (data_dir("scenarios") / "left_turn.toml").read_text(encoding="utf-8")
    assert "turn_radius = 10.0" in text
    path = tmp_path / "left_turn.toml"
    path.write_text(text.replace("turn_radius = 10.0", f"turn_radius = {radius}"), encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"left_turn\.toml: " + match) as error:
        load_scenario(path)
    assert "Segment" not in str(error.value)


@pytest.mark.parametrize("csv, match", [
    ("a" * 10_000, r"cannot read 'aaaa.*…'"),
    ("track\\u0000.csv", r"no such file"),
])
def test_a_replay_file_name_the_system_cannot_take_is_a_clear_error(tmp_path, csv, match):
    replay = f'type = "replay"\ncsv = "{csv}"\ncolumns = {{ time = "t", position = "s", speed = "v" }}'
    path = _cut_in(tmp_path, LANE_CHANGE, replay)
    with pytest.raises(ScenarioError, match=r"cut_in\.toml: participants\[0\]\.behaviour\.csv: " + match) as error:
        load_scenario(path)
    assert len(str(error.value)) < 400
