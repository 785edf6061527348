import pytest

from react_mpc.sim import ScenarioError, list_scenarios, load_scenario

PAPER = ("car_following_braking", "cut_in", "rear_approaching", "intersection")
HIGHWAY = ("highway_cut_in", "highway_chain_braking")
NORMAL = ("free_driving", "steady_following", "overtaken", "adjacent_close", "ngsim_following")
PROTOCOLS = ("ccr_stationary", "ccr_moving", "ccr_braking", "r157_cut_in", "r157_cut_out", "r157_deceleration")


def test_every_shipped_scenario_loads_and_is_annotated():
    names = list_scenarios()
    assert set(PAPER + HIGHWAY + NORMAL + PROTOCOLS) <= set(names)
    for name in names:
        scenario = load_scenario(name)
        assert scenario.name == name and scenario.steps > 0
        assert scenario.annotations.hazardous == (name in PAPER + HIGHWAY + PROTOCOLS)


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
