import pytest

from react_mpc.sim import ScenarioError, list_scenarios, load_scenario

PAPER = ("car_following_braking", "cut_in", "rear_approaching", "intersection")
HIGHWAY = ("highway_cut_in", "highway_chain_braking")
NORMAL = ("free_driving", "steady_following", "overtaken", "adjacent_close", "ngsim_following")
PROTOCOLS = ("ccr_stationary", "ccr_moving", "ccr_braking", "r157_cut_in", "r157_cut_out", "r157_deceleration")
CURVES = ("curved_cut_in", "left_turn")  # curved lanes and a turn across traffic (issue 13)
ESCAPES = ("parked_car_free_lane",)  # only a swerve avoids (issue 26)


def test_every_shipped_scenario_loads_and_is_annotated():
    names = list_scenarios()
    assert set(PAPER + HIGHWAY + NORMAL + PROTOCOLS + CURVES + ESCAPES) <= set(names)
    for name in names:
        scenario = load_scenario(name)
        assert scenario.name == name and scenario.steps > 0
        assert scenario.annotations.hazardous == (name in PAPER + HIGHWAY + PROTOCOLS + CURVES + ESCAPES)


def test_paper_numbers_are_kept():
    cf = load_scenario("car_following_braking")
    assert cf.ego.speed == pytest.approx(19 / 3.6) and cf.participants[0].initial.speed == pytest.approx(18 / 3.6)
    lead = cf.participants[0].initial
    assert lead.x - lead.length / 2 - (cf.ego.x + cf.ego.length / 2) == pytest.approx(15.0)
    ic = load_scenario("intersection")
    assert ic.ego.x == -40.0 and ic.participants[0].initial.y == -40.0


BASE = """
name = "t"
duration = 5.0
[road]
type = "straight"
lanes = 2
[ego]
x = 0.0
y = 0.0
speed_kmh = 30.0
[[participants]]
id = "a"
kind = "car"
x = 20.0
y = 0.0
speed_kmh = 20.0
{behaviour}
[annotations]
hazardous = false
"""


@pytest.mark.parametrize(
    "text, match",
    [
        (BASE.format(behaviour="").replace("duration = 5.0\n", ""), r"bad\.toml: duration: missing"),
        (BASE.format(behaviour="").replace("speed_kmh = 30.0", 'speed_kmh = "fast"'),
         r"bad\.toml: ego\.speed_kmh: must be a finite number, got 'fast'"),
        (BASE.format(behaviour='[participants.behaviour]\ntype = "teleport"'),
         r"bad\.toml: participants\[0\]\.behaviour\.type: must be one of"),
        (BASE.format(behaviour="length = -4.0"), r"bad\.toml: participants\[0\]\.length: must be > 0, got -4.0"),
        (BASE.format(behaviour="").replace("x = 20.0", "x = 2.0"),
         r"bad\.toml: participants\[0\]: initial position overlaps ego"),
        (BASE.format(behaviour="colour = 'red'"), r"bad\.toml: participants\[0\]\.colour: unknown key"),
        (BASE.format(behaviour='[participants.behaviour]\ntype = "idm"\nleader = "z"'),
         r"bad\.toml: participants\[0\]\.behaviour\.leader: no participant with id 'z'"),
        (BASE.format(behaviour="").replace("hazardous = false", "hazardous = true"),
         r"bad\.toml: annotations\.t_f: a hazardous scenario needs"),
        ("name = [", r"bad\.toml: not valid TOML"),
        # the API's bounds on a body (react_mpc/scene.py MIN_MASS, MAX_MASS), one constant for both
        (BASE.format(behaviour="mass = 0.5"), r"bad\.toml: participants\[0\]\.mass: must be >= 1\.0, got 0\.5"),
        (BASE.format(behaviour="mass = 1e308"), r"bad\.toml: participants\[0\]\.mass: must be <= 1e\+06"),
        # issue 28: a lane of 0.01 m was loaded; the floor is the API's (scene.MIN_LANE_WIDTH)
        (BASE.format(behaviour="").replace("lanes = 2", "lanes = 2\nlane_width = 0.01"),
         r"bad\.toml: road\.lane_width: must be >= 1\.0, got 0\.01"),
    ],
)
def test_malformed_files_name_the_file_and_the_key(tmp_path, text, match):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError, match=match):
        load_scenario(path)


def test_unknown_scenario_names_the_shipped_ones():
    with pytest.raises(ScenarioError, match="roundabout: no such scenario file .*intersection"):
        load_scenario("roundabout")


FAMILY = "\n[family]\nvariations = {variations}\n[family.ranges]\n\"ego.speed_kmh\" = [20.0, 30.0]\n"


@pytest.mark.parametrize(
    "text, match",
    [  # the reproducers of the fault campaign (issue 15), each a one-line error naming file and key
        (BASE.format(behaviour="").replace("duration = 5.0", "duration = 1e308"),
         r"bad\.toml: duration: must be <= 3600, got 1e\+308"),
        (BASE.format(behaviour="").replace("duration = 5.0", "duration = 0.01"),
         r"bad\.toml: duration: must be between dt and 100000 steps"),
        (BASE.format(behaviour="").replace("lanes = 2", "lanes = 1000000"),
         r"bad\.toml: road\.lanes: must be an integer <= 64, got 1000000"),
        (BASE.format(behaviour='[participants.behaviour]\ntype = "speed_change"\nat = 1.0\ntarget_kmh = 5000\n'
                              'accel = 1.0'),
         r"bad\.toml: participants\[0\]\.behaviour\.target_kmh: must be <= 360, got 5000"),
        (BASE.format(behaviour="").replace("x = 20.0", "x = 1e300"),
         r"bad\.toml: participants\[0\]\.x: must be in \[-1e\+08, 1e\+08\]"),
        (BASE.format(behaviour="").replace("speed_kmh = 30.0", "speed_kmh = '30'"),
         r"bad\.toml: ego\.speed_kmh: must be a finite number, got '30'"),
        (BASE.format(behaviour="") + FAMILY.format(variations="[1]"),
         r"bad\.toml: family\.variations: must be an integer >= 1, got \[1\]"),
        (BASE.format(behaviour="") + FAMILY.format(variations="1e18"),
         r"bad\.toml: family\.variations: must be an integer >= 1, got 1e\+18"),
        (BASE.format(behaviour="") + FAMILY.format(variations="1000000000"),
         r"bad\.toml: family\.variations: must be an integer <= 100000"),
        (BASE.format(behaviour="") + FAMILY.format(variations="3").replace("[20.0, 30.0]", "[30.0]"),
         r"bad\.toml: family\.ranges\.ego\.speed_kmh: must be \[low, high\]"),
        (BASE.format(behaviour="") + FAMILY.format(variations="3").replace('"ego.speed_kmh"', '"ego.speed_kmh.x"'),
         r"bad\.toml: family"),
    ],
)
def test_the_fault_campaign_reproducers_are_clear_errors(tmp_path, text, match):
    from react_mpc.bench.families import load_family

    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError, match=match):
        load_family(path)
    if "[family]" not in text:
        with pytest.raises(ScenarioError, match=match):
            load_scenario(path)


def test_a_binary_file_and_a_file_that_is_not_toml_are_clear_errors(tmp_path):
    binary = tmp_path / "noise.toml"
    binary.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(ScenarioError, match=r"noise\.toml: not valid TOML \(not UTF-8"):
        load_scenario(binary)
    other = tmp_path / "notes.txt"
    other.write_text("name = 'x'")
    with pytest.raises(ScenarioError, match=r"notes\.txt: a scenario file must be a \.toml file"):
        load_scenario(other)


@pytest.mark.parametrize("content, match", [
    ("t,x,v\n", r"needs at least two rows of data"),
    ("t,x,v\n0,1\n1,2\n", r"3 header names but 2 columns"),
    ("t,x,v\n0,a,1\n1,2,3\n", r"not a comma-separated table of numbers"),
])
def test_a_broken_replay_csv_is_a_clear_error(tmp_path, content, match):
    (tmp_path / "track.csv").write_text(content)
    behaviour = ('[participants.behaviour]\ntype = "replay"\ncsv = "track.csv"\n'
                 '[participants.behaviour.columns]\ntime = "t"\nposition = "x"\nspeed = "v"')
    path = tmp_path / "bad.toml"
    path.write_text(BASE.format(behaviour=behaviour))
    with pytest.raises(ScenarioError, match=r"bad\.toml: participants\[0\]\.behaviour\.csv: .*" + match):
        load_scenario(path)


def test_loading_many_participants_is_linear_and_a_one_step_run_has_metrics(tmp_path, monkeypatch):
    from react_mpc.sim import CruiseController, metrics, simulate
    from react_mpc.sim import scenario as module

    head = BASE.format(behaviour="").split("[[participants]]")[0].replace("lanes = 2", "lanes = 3")
    parts = "".join(f'[[participants]]\nid = "p{i}"\nkind = "car"\nx = {20.0 + 8.0 * (i // 3)}\n'
                    f'y = {3.5 * (i % 3)}\nspeed_kmh = 20.0\n' for i in range(999))
    path = tmp_path / "crowd.toml"
    path.write_text(head + parts + "[annotations]\nhazardous = false\n")
    calls = []
    monkeypatch.setattr(module, "overlap", lambda a, b: calls.append(1) or False)
    scenario = load_scenario(path)
    # The all-pairs test made 10⁶ overlap tests here (111 s); the sweep makes a few per body.
    assert len(scenario.participants) == 999 and len(calls) < 10 * 1000
    one = tmp_path / "one.toml"
    one.write_text(BASE.format(behaviour="").replace("duration = 5.0", "duration = 0.1"))
    short = load_scenario(one)
    assert short.steps == 1
    m = metrics(short, simulate(short, CruiseController(), monitor=False).log)
    assert m["collision"] is False
