"""The SUMO adapter: frames, roads from lane shapes (straight and curved), participants,
commands, a short closed loop in SUMO's traffic, TraCI as well as libsumo, and the runner."""

import math
import subprocess
import sys
from contextlib import contextmanager
from types import SimpleNamespace

import numpy as np
import pytest

libsumo = pytest.importorskip("libsumo", reason='the sumo extra is not installed (pip install "react-mpc[sumo]")')
traci = pytest.importorskip("traci", reason='the sumo extra is not installed (pip install "react-mpc[sumo]")')

from react_mpc import Planner  # noqa: E402
from react_mpc.adapters import sumo as adapter  # noqa: E402

try:
    NETCONVERT = adapter.binary("netconvert")
except ValueError:
    pytest.skip('SUMO\'s netconvert is missing (eclipse-sumo, part of the sumo extra: pip install "react-mpc[sumo]")',
                allow_module_level=True)


@pytest.fixture(scope="module")
def planner():
    return Planner()


@contextmanager
def simulation(net, routes, *extra, step=0.1):
    libsumo.start(["sumo", "-n", str(net), "-r", str(routes), "--step-length", f"{step:g}", "--seed", "1",
                   "--no-step-log", "true", "--no-warnings", "true", "--collision.action", "warn",
                   "--collision.mingap-factor", "0", *extra])
    try:
        yield libsumo
    finally:
        libsumo.close()


def write(folder, name, text):
    path = folder / name
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def highway_net(tmp_path_factory):
    return adapter.highway(tmp_path_factory.mktemp("highway"), lanes=3, length=2000.0)


SCENE = """<routes>
    <vType id="ego" length="4.5" width="1.8"/>
    <vType id="truck" vClass="truck" length="12" width="2.5"/>
    <vType id="moto" vClass="motorcycle" length="2.2" width="0.9"/>
    <vType id="bike" vClass="bicycle" length="1.7" width="0.65"/>
    <route id="r" edges="e0 e1"/>
    <vehicle id="truck" type="truck" route="r" depart="0" departLane="2" departPos="130" departSpeed="20"/>
    <vehicle id="ego" type="ego" route="r" depart="0" departLane="1" departPos="100" departSpeed="20"/>
    <vehicle id="moto" type="moto" route="r" depart="0" departLane="0" departPos="80" departSpeed="20"/>
    <vehicle id="bike" type="bike" route="r" depart="0" departLane="0" departPos="160" departSpeed="5"/>
    <vehicle id="far" type="ego" route="r" depart="0" departLane="0" departPos="600" departSpeed="20"/>
</routes>
"""


@pytest.fixture()
def scene(highway_net, tmp_path):
    with simulation(highway_net, write(tmp_path, "scene.rou.xml", SCENE)) as sumo:
        sumo.simulationStep()
        yield sumo


# --- frames -------------------------------------------------------------------------------

def test_sumo_angles_are_clockwise_from_north():
    assert adapter.heading_of(90.0) == pytest.approx(0.0)  # east
    assert adapter.heading_of(0.0) == pytest.approx(math.pi / 2)  # north
    assert adapter.heading_of(180.0) == pytest.approx(-math.pi / 2)  # south
    assert abs(adapter.heading_of(270.0)) == pytest.approx(math.pi)  # west
    assert adapter.heading_of(45.0) == pytest.approx(math.pi / 4)  # north-east
    for angle in (0.0, 12.5, 90.0, 181.0, 359.0):
        assert adapter.angle_of(adapter.heading_of(angle)) == pytest.approx(angle)
    assert adapter.angle_of(-math.pi / 2) == pytest.approx(180.0)
    with pytest.raises(ValueError, match="SUMO angle must be finite"):
        adapter.heading_of(math.nan)


def test_sumo_positions_are_front_bumpers_and_the_centre_lies_half_a_length_behind():
    assert adapter.centre_of((10.0, 2.0), adapter.heading_of(90.0), 4.0) == pytest.approx((8.0, 2.0))
    assert adapter.centre_of((10.0, 2.0), adapter.heading_of(0.0), 4.0) == pytest.approx((10.0, 0.0))
    assert adapter.front_of((8.0, 2.0), 0.0, 4.0) == pytest.approx((10.0, 2.0))
    with pytest.raises(ValueError, match="length must be > 0, got -1"):
        adapter.centre_of((0.0, 0.0), 0.0, -1.0)


def test_the_ego_driving_east_has_heading_zero_and_its_centre_behind_the_front(scene):
    ego = adapter.ego_state(scene, "ego")
    front_x, front_y = scene.vehicle.getPosition("ego")
    assert scene.vehicle.getAngle("ego") == pytest.approx(90.0)
    assert ego.heading == pytest.approx(0.0, abs=1e-9)
    assert (ego.x, ego.y) == pytest.approx((front_x - 2.25, front_y))
    assert (ego.length, ego.width) == (4.5, 1.8)
    assert ego.speed == pytest.approx(scene.vehicle.getSpeed("ego"))
    with pytest.raises(ValueError, match="vehicle 'nobody' is not in the simulation"):
        adapter.ego_state(scene, "nobody")


class FakeVehicles:
    """The few TraCI calls ego_state makes, for speeds SUMO does not produce."""

    def __init__(self, speed):
        self.speed = speed

    def getIDList(self):
        return ("ego",)

    def getLength(self, _):
        return 4.5

    def getWidth(self, _):
        return 1.8

    def getAngle(self, _):
        return 90.0

    def getPosition(self, _):
        return (10.0, 0.0)

    def getSpeed(self, _):
        return self.speed


def test_small_negative_speeds_are_standstill_and_reversing_is_named():
    sumo = SimpleNamespace(vehicle=FakeVehicles(-0.04), lane=None, simulation=SimpleNamespace(getTime=lambda: 0.0))
    assert adapter.ego_state(sumo, "ego").speed == 0.0
    sumo.vehicle.speed = -2.0
    with pytest.raises(ValueError, match="vehicle 'ego': speed -2 m/s is reversing"):
        adapter.ego_state(sumo, "ego")


def test_the_drivers_ego_is_the_vehicle_its_planner_plans_for(scene):
    """Planner.step refuses an ego of another vehicle set (issue 28): the driver names the planner's."""
    from react_mpc import Planner

    driver = adapter.ReactDriver(Planner(vehicle="suv", warm_up=False), "ego", scene, desired_speed=25.0)
    assert driver.scene()[0].vehicle == "suv"
    assert adapter.ego_state(scene, "ego").vehicle == "sedan"


def test_vehicle_classes_become_participant_kinds():
    assert [adapter.kind_of(c) for c in ("passenger", "truck", "coach", "motorcycle", "bicycle", "pedestrian")] == \
        ["car", "truck", "bus", "motorcycle", "cyclist", "pedestrian"]
    assert adapter.kind_of("custom1") == "car" and adapter.kind_of("ship") is None


# --- the road -----------------------------------------------------------------------------

def test_the_road_has_sumos_lanes_right_to_left_and_a_left_lane_is_to_the_left(scene):
    road = adapter.road_of(scene, "ego")
    assert len(road.lanes) == 3 and all(lane.width == pytest.approx(3.5) for lane in road.lanes)
    assert [lane.offset for lane in road.lanes] == pytest.approx([0.0, 3.5, 7.0])
    assert road.boundaries()[0][1] == "solid" and road.boundaries()[-1][1] == "solid"
    assert [marking for _, marking in road.boundaries()[1:-1]] == ["dashed", "dashed"]
    assert road.is_straight
    stitched = adapter.road_along(scene, adapter.road_edges(scene, "ego", ahead=1500.0), "passenger")
    assert stitched.is_straight and stitched.reference.length == pytest.approx(2000.0, abs=0.5)  # across a junction
    for i in range(3):  # SUMO's lane i is the road's lane i: index 0 the rightmost
        shape = np.array(scene.lane.getShape(f"e0_{i}"))
        _, d = road.to_frame(shape[:, 0], shape[:, 1])
        assert d == pytest.approx(np.full(len(shape), road.lanes[i].offset), abs=1e-6)
    ego = adapter.ego_state(scene, "ego")
    assert road.lane_index(ego.x, ego.y) == scene.vehicle.getLaneIndex("ego") == 1
    truck = next(p for p in adapter.participants(scene, "ego") if p.id == "truck")
    assert truck.y > ego.y and road.lane_index(truck.x, truck.y) == 2  # SUMO's left lane: the ego's left


def test_the_road_runs_on_across_the_edges_of_the_route(highway_net, tmp_path):
    routes = write(tmp_path, "r.rou.xml", SCENE.replace('departPos="100"', 'departPos="900"'))
    with simulation(highway_net, routes) as sumo:
        sumo.simulationStep()
        assert adapter.road_edges(sumo, "ego", ahead=300.0, behind=100.0) == ("e0", "e1")
        assert adapter.road_edges(sumo, "ego", ahead=50.0, behind=100.0) == ("e0",)
        road = adapter.road_of(sumo, "ego")
        assert road.reference.length == pytest.approx(2000.0, abs=0.5)


CURVE_RADIUS = 100.0


@pytest.fixture(scope="module")
def curve_net(tmp_path_factory):
    """100 m east, a left turn of radius 100 m through 90°, 100 m north: a sidewalk (lane 0)
    and three lanes, the first of which passenger cars may not leave to the left."""
    folder = tmp_path_factory.mktemp("curve")
    points = [(0.0, 0.0), (50.0, 0.0)]
    points += [(100.0 + CURVE_RADIUS * math.sin(t), CURVE_RADIUS * (1 - math.cos(t)))
               for t in np.linspace(0.0, math.pi / 2, 31)]
    points += [(100.0 + CURVE_RADIUS, CURVE_RADIUS + 50.0), (100.0 + CURVE_RADIUS, CURVE_RADIUS + 100.0)]
    shape = " ".join(f"{x:.3f},{y:.3f}" for x, y in points)
    end = points[-1]
    write(folder, "c.nod.xml", f'<nodes><node id="A" x="0" y="0"/><node id="B" x="{end[0]:.3f}" y="{end[1]:.3f}"/>'
                               '</nodes>')
    write(folder, "c.edg.xml", f'<edges><edge id="c" from="A" to="B" numLanes="4" speed="20" width="3.5" '
                               f'shape="{shape}"><lane index="0" allow="pedestrian" width="2.0"/>'
                               '<lane index="1" changeLeft="bus"/></edge></edges>')
    net = folder / "c.net.xml"
    subprocess.run([NETCONVERT, "-n", str(folder / "c.nod.xml"), "-e", str(folder / "c.edg.xml"), "-o", str(net)],
                   check=True, capture_output=True)
    return net


CURVE_ROUTES = """<routes>
    <vType id="ego" length="4.5" width="1.8"/>
    <route id="r" edges="c"/>
    <vehicle id="ego" type="ego" route="r" depart="0" departLane="2" departPos="20" departSpeed="10"/>
    <vehicle id="left" type="ego" route="r" depart="0" departLane="3" departPos="45" departSpeed="10"/>
    <person id="walker" depart="0" departPos="40"><walk edges="c" arrivalPos="200"/></person>
</routes>
"""


def test_a_curved_road_follows_sumos_lane_shapes(curve_net, tmp_path):
    with simulation(curve_net, write(tmp_path, "c.rou.xml", CURVE_ROUTES)) as sumo:
        sumo.simulationStep()
        road = adapter.road_of(sumo, "ego")
        assert not road.is_straight
        # the sidewalk is no lane of a car's road; SUMO's lanes 1..3 are its lanes 0..2
        assert [lane.offset for lane in road.lanes] == pytest.approx([0.0, 3.5, 7.0])
        assert [marking for _, marking in road.boundaries()] == ["solid", "solid", "dashed", "solid"]
        for i in range(3):
            shape = np.array(sumo.lane.getShape(f"c_{i + 1}"))
            s, d = road.to_frame(shape[:, 0], shape[:, 1])
            assert np.all(np.diff(s) > 0.0)
            assert np.max(np.abs(d - road.lanes[i].offset)) < 0.03  # SUMO's shapes are rounded to 1 cm
        # in the turn the path bends left with the radius of SUMO's lane 1 (which SUMO's
        # rounding of its shapes to 1 cm makes wobble by a few per cent from arc to arc)
        inner = np.array(sumo.lane.getShape("c_1"))
        turn = inner[4:-4]
        radius = np.mean(np.hypot(turn[:, 0] - 100.0, turn[:, 1] - CURVE_RADIUS))
        kappa = road.curvature_at(turn[:, 0], turn[:, 1])
        assert np.mean(kappa) == pytest.approx(1.0 / radius, rel=0.01)
        assert np.all(np.abs(kappa * radius - 1.0) < 0.1)
        assert road.curvature_at(25.0, -8.75) == 0.0 and road.heading_at(*inner[-1]) == pytest.approx(math.pi / 2)
        ego = adapter.ego_state(sumo, "ego")
        assert road.lane_index(ego.x, ego.y) == sumo.vehicle.getLaneIndex("ego") - 1 == 1
        others = {p.id: p for p in adapter.participants(sumo, "ego")}
        assert road.lane_index(others["left"].x, others["left"].y) == 2
        walker = others["walker"]
        assert walker.kind == "pedestrian" and road.lane_index(walker.x, walker.y) is None  # on the sidewalk
        assert road.to_frame(walker.x, walker.y)[1] < 0.0  # to the right of the road


def test_the_planner_drives_round_the_curve_in_its_lane(curve_net, tmp_path, planner):
    with simulation(curve_net, write(tmp_path, "c.rou.xml", CURVE_ROUTES)) as sumo:
        sumo.simulationStep()
        planner.reset()
        driver = adapter.ReactDriver(planner, "ego", sumo, desired_speed=12.0)
        errors, turning, headings = [], [], []
        for _ in range(240):  # 24 s: the turn (about 21 s in) and onto the straight beyond
            plan = driver.step()
            assert plan.status == "ok"
            sumo.simulationStep()
            ego, _, road = driver.scene()
            errors.append(float(road.to_frame(ego.x, ego.y)[1]) - road.lanes[1].offset)
            turning.append(road.curvature_at(ego.x, ego.y) > 0.0)
            headings.append(ego.heading)
        errors = np.abs(errors)
        assert sum(turning) > 100 and np.max(errors[turning]) < 0.1  # on the centre of its lane through the turn
        assert np.max(errors) < 0.2
        assert headings[-1] == pytest.approx(math.pi / 2, abs=0.1)  # heading north now
        assert not sumo.simulation.getCollisions()


# --- participants and commands ------------------------------------------------------------

def test_participants_carry_sumos_kinds_bodies_and_centres(scene):
    others = {p.id: p for p in adapter.participants(scene, "ego", radius=150.0)}
    assert set(others) == {"truck", "moto", "bike"}  # "far" is 500 m ahead, the ego is no participant
    for vid, kind in (("truck", "truck"), ("moto", "motorcycle"), ("bike", "cyclist")):
        p, v = others[vid], scene.vehicle
        assert p.kind == kind
        assert (p.length, p.width) == (v.getLength(vid), v.getWidth(vid))
        front = v.getPosition(vid)
        assert (p.x, p.y) == pytest.approx((front[0] - v.getLength(vid) / 2, front[1]))
        assert p.heading == pytest.approx(0.0, abs=1e-9)
        assert p.speed == pytest.approx(v.getSpeed(vid))
    scene.simulationStep()
    assert not scene.vehicle.getContextSubscriptionResults("ego")  # the call's subscription is gone
    with pytest.raises(ValueError, match="radius must lie in"):
        adapter.participants(scene, "ego", radius=-1.0)


def test_the_driver_moves_the_vehicle_to_the_plans_next_pose_and_hands_it_back(scene, planner):
    planner.reset()
    speed_mode, lane_mode = scene.vehicle.getSpeedMode("ego"), scene.vehicle.getLaneChangeMode("ego")
    driver = adapter.ReactDriver(planner, "ego", scene, desired_speed=25.0)
    for _ in range(5):
        plan = driver.step()
        scene.simulationStep()
        ego = adapter.ego_state(scene, "ego")
        x, y, heading, speed = plan.states[1]
        assert (ego.x, ego.y) == pytest.approx((x, y), abs=1e-3)
        assert ego.heading == pytest.approx(heading, abs=1e-4)
        assert ego.speed == pytest.approx(speed, abs=1e-6)  # SUMO reports the plan's speed
    assert (scene.vehicle.getSpeedMode("ego"), scene.vehicle.getLaneChangeMode("ego")) == (0, 0)
    assert driver.in_control
    driver.release()
    assert not driver.in_control
    assert (scene.vehicle.getSpeedMode("ego"), scene.vehicle.getLaneChangeMode("ego")) == (speed_mode, lane_mode)


def test_a_longer_sumo_step_takes_the_plan_further(highway_net, tmp_path, planner):
    with simulation(highway_net, write(tmp_path, "scene.rou.xml", SCENE), step=0.2) as sumo:
        sumo.simulationStep()
        planner.reset()
        driver = adapter.ReactDriver(planner, "ego", sumo, desired_speed=25.0)
        plan = driver.step()
        sumo.simulationStep()
        ego = adapter.ego_state(sumo, "ego")
        assert (ego.x, ego.y, ego.speed) == pytest.approx(tuple(plan.states[2][[0, 1, 3]]), abs=1e-3)


def test_plan_states_between_stages_are_interpolated():
    plan = SimpleNamespace(states=np.array([[0.0, 0.0, 0.0, 10.0], [1.0, 0.0, 0.0, 10.0], [2.0, 0.2, 0.1, 12.0]]),
                           dt=0.1)
    assert adapter.state_at(plan, 0.1) == pytest.approx([1.0, 0.0, 0.0, 10.0])
    assert adapter.state_at(plan, 0.15) == pytest.approx([1.5, 0.1, 0.05, 11.0])
    with pytest.raises(ValueError, match=r"t must lie within the plan's horizon \[0, 0.2\] s, got 0.5"):
        adapter.state_at(plan, 0.5)


def test_driving_west_the_heading_does_not_jump(tmp_path, planner):
    write(tmp_path, "w.nod.xml", '<nodes><node id="A" x="1000" y="0"/><node id="B" x="0" y="0"/></nodes>')
    write(tmp_path, "w.edg.xml", '<edges><edge id="w" from="A" to="B" numLanes="2" speed="20" width="3.5"/></edges>')
    net = tmp_path / "w.net.xml"
    subprocess.run([NETCONVERT, "-n", str(tmp_path / "w.nod.xml"), "-e", str(tmp_path / "w.edg.xml"), "-o", str(net),
                    "--offset.disable-normalization", "true"], check=True, capture_output=True)
    routes = write(tmp_path, "w.rou.xml", '<routes><route id="r" edges="w"/><vehicle id="ego" route="r" depart="0" '
                                          'departLane="0" departPos="50" departSpeed="15"/></routes>')
    with simulation(net, routes) as sumo:
        sumo.simulationStep()
        planner.reset()
        driver = adapter.ReactDriver(planner, "ego", sumo, desired_speed=15.0)
        headings = []
        for _ in range(30):
            assert driver.step().status == "ok"
            sumo.simulationStep()
            headings.append(driver.scene()[0].heading)
        assert np.max(np.abs(np.diff(headings))) < 0.05  # near ±π, unwrapped step to step
        assert abs(abs(headings[-1]) - math.pi) < 0.05
        assert sumo.vehicle.getPosition("ego")[0] < 950.0 - 15.0 * 2.5  # drove west


def test_the_driver_names_a_missing_vehicle_and_bad_settings(scene, planner):
    with pytest.raises(ValueError, match="vehicle 'nobody' is not in the simulation"):
        adapter.ReactDriver(planner, "nobody", scene).step()
    with pytest.raises(ValueError, match="ReactDriver.desired_speed must be >= 0, got -3"):
        adapter.ReactDriver(planner, "ego", scene, desired_speed=-3.0)
    with pytest.raises(ValueError, match="ReactDriver.planner must be a Planner"):
        adapter.ReactDriver("planner", "ego", scene)


def test_the_driver_works_through_a_traci_connection(highway_net, tmp_path, planner):
    routes = write(tmp_path, "scene.rou.xml", SCENE)
    label = "react_mpc-test"
    traci.start([adapter.binary("sumo"), "-n", str(highway_net), "-r", str(routes), "--step-length", "0.1",
                 "--no-step-log", "true", "--no-warnings", "true"], label=label, stdout=subprocess.DEVNULL)
    connection = traci.getConnection(label)
    try:
        connection.simulationStep()
        planner.reset()
        driver = adapter.ReactDriver(planner, "ego", connection, desired_speed=25.0)
        for _ in range(10):
            plan = driver.step()
            connection.simulationStep()
        assert {p.id for p in driver.scene()[1]} == {"truck", "moto", "bike"}
        x, y = adapter.centre_of(connection.vehicle.getPosition("ego"), plan.states[1][2], 4.5)
        assert (x, y) == pytest.approx(tuple(plan.states[1][:2]), abs=1e-3)
        driver.release()
    finally:
        connection.close()


# --- closed loop and the runner -----------------------------------------------------------

def test_the_planner_drives_sumo_traffic_without_a_collision(planner):
    planner.reset()
    result = adapter.run(seconds=25.0, seed=3, ego="react", planner=planner)
    assert result["collisions"] == []
    assert result["seconds"] == pytest.approx(25.0, abs=0.11)
    assert 18.0 < result["mean_speed"] <= 30.5  # wanting 30 m/s in traffic
    assert result["distance"] == pytest.approx(result["mean_speed"] * result["seconds"], rel=0.05)
    assert result["emergency_braking_ego"] == 0
    assert "ok" in result["statuses"] and not {"error", "non_finite", "defect"} & set(result["statuses"])


def test_the_runner_prints_both_drivers(capsys):
    assert adapter.main(["--seconds", "5", "--seed", "2", "--quiet"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("SUMO ") and "3-lane highway" in lines[0] and "(seed 2)" in lines[0]
    assert lines[1].startswith("the ego enters at t = ") and lines[2] == ""
    assert lines[3].split() == ["ego", "driven", "collisions", "emergency", "braking", "mean", "speed", "distance",
                                "lane", "changes", "hardest", "braking"]
    react, krauss = lines[4].split(), lines[5].split()
    assert react[:5] == ["react", "5.0", "s", "0", "0"] and krauss[:4] == ["krauss", "5.0", "s", "0"]
    for row in (react, krauss):
        assert row[-1] == "m/s²" and row[10] == "m/s" and row[12] == "m"
    assert lines[6].startswith("(emergency braking: by the ego / by the others within 150 m")
    assert lines[7].startswith("REACT plans: ") and "ok" in lines[7]


def test_the_runner_names_a_bad_flag(capsys):
    with pytest.raises(SystemExit) as exit_info:
        adapter.main(["--lanes", "9"])
    assert exit_info.value.code == 2
    assert "--lanes must lie in [1, 6], got 9" in capsys.readouterr().err


def test_emergency_braking_is_read_from_sumos_warnings(highway_net, tmp_path):
    log = tmp_path / "warnings.log"
    with simulation(highway_net, write(tmp_path, "scene.rou.xml", SCENE), "--error-log", str(log)) as sumo:
        sumo.simulationStep()
        ego = adapter.ego_state(sumo, "ego")
        sumo.vehicle.setSpeedMode("ego", 0)  # as the driver does: else SUMO caps the braking at its decel
        # from 20 to 18 m/s in 0.1 s: 20 m/s², beyond a car's emergency deceleration (9 m/s²)
        adapter.command(sumo, "ego", (ego.x + 1.9, ego.y, 0.0, 18.0), ego.length)
        t = sumo.simulation.getTime()  # SUMO's warnings give the time the step starts at
        sumo.simulationStep()
    assert adapter.emergency_braking(log) == [("ego", pytest.approx(t))]  # SUMO writes its log by closing
    assert adapter.emergency_braking(tmp_path / "no such log") == []


def test_the_runner_falls_back_to_traci_without_libsumo(monkeypatch):
    monkeypatch.setitem(sys.modules, "libsumo", None)  # import libsumo now fails
    result = adapter.run(seconds=3.0, seed=1, ego="krauss")
    assert result["api"] == "traci" and result["version"].startswith("SUMO ")
    assert result["seconds"] == pytest.approx(3.0, abs=0.11) and result["collisions"] == []
