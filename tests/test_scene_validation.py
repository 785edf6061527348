"""Bad input is refused at the boundary with the field and the value named."""

import math

import pytest

from react_mpc import EgoState, Lane, Participant, Road, assess, risk_parameters, vehicle_parameters


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(x=math.nan), "EgoState.x"),
        (dict(speed=-1.0), "EgoState.speed"),
        (dict(heading=math.inf), "EgoState.heading"),
        (dict(length=0.0), "EgoState.length"),
        (dict(mass=-5.0), "EgoState.mass"),
        (dict(y="north"), "EgoState.y"),
        (dict(speed=1e200), "EgoState.speed"),
        (dict(steering=1.6), "EgoState.steering"),
        (dict(vehicle=["sedan"]), "EgoState.vehicle"),
        (dict(x="1.5"), r"EgoState\.x must be a finite number, got '1\.5' \(str\)"),
        (dict(speed="5"), "EgoState.speed"),
        (dict(x=1e9), r"EgoState\.x must lie in \[-1e\+08, 1e\+08\]"),
        (dict(acceleration=25.0), r"EgoState\.acceleration must lie in \[-20, 20\]"),
        (dict(steering=0.6), r"EgoState\.steering must lie in \[-0\.5, 0\.5\]"),  # the sedan's lock
        (dict(heading=True), "EgoState.heading"),
        # issue 28: the scenario loader's bounds (scene.MIN_MASS, MAX_MASS, MAX_BODY_SIZE)
        (dict(mass=1e308), r"EgoState\.mass must lie in \[1\.0, 1000000\.0\], got 1e\+308"),
        (dict(mass=1e-300), r"EgoState\.mass must lie in \[1\.0, 1000000\.0\], got 1e-300"),
        (dict(length=1e300), r"EgoState\.length must lie in \[0\.0, 50\.0\], got 1e\+300"),
        (dict(width=60.0), r"EgoState\.width must lie in \[0\.0, 50\.0\], got 60\.0"),
    ],
)
def test_bad_ego_state_names_the_field(kwargs, field):
    base = dict(x=0.0, y=0.0, heading=0.0, speed=5.0)
    with pytest.raises(ValueError, match=field):
        EgoState(**{**base, **kwargs})


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(kind="spaceship"), "Participant.kind"),
        (dict(x=math.nan), "Participant.x"),
        (dict(speed=math.inf), "Participant.speed"),
        (dict(width=-1.8), "Participant.width"),
        (dict(mass=0.0), "Participant.mass"),
        (dict(acceleration=None), "Participant.acceleration"),
        (dict(speed=1e200), "Participant.speed"),
        (dict(y="0"), "Participant.y"),
        (dict(x=-2e8), "Participant.x"),
        (dict(acceleration=-50.0), "Participant.acceleration"),
        (dict(yaw_rate=20.0), "Participant.yaw_rate"),
        (dict(mass=1e308), r"Participant\.mass must lie in \[1\.0, 1000000\.0\], got 1e\+308"),
        (dict(mass=0.5), r"Participant\.mass must lie in \[1\.0, 1000000\.0\], got 0\.5"),
        (dict(length=1e300), r"Participant\.length must lie in \[0\.0, 50\.0\]"),
    ],
)
def test_bad_participant_names_the_field(kwargs, field):
    base = dict(kind="car", x=10.0, y=0.0, heading=0.0, speed=5.0)
    with pytest.raises(ValueError, match=field):
        Participant(**{**base, **kwargs})


def test_participant_defaults_come_from_the_participant_models():
    truck = Participant(kind="truck", x=0, y=0, heading=0, speed=0)
    assert (truck.length, truck.width, truck.mass, truck.severity) == (10.0, 2.5, 12000.0, 1.5)


def test_bad_roads_are_refused():
    with pytest.raises(ValueError, match="Road.lanes"):
        Road(lanes=())
    with pytest.raises(ValueError, match="Lane.left"):
        Lane(offset=0.0, width=3.5, left="zigzag", right="solid")
    with pytest.raises(ValueError, match="Lane.width"):
        Lane(offset=0.0, width=-3.5, left="dashed", right="solid")
    with pytest.raises(ValueError, match="adjoin"):
        Road(lanes=(Lane(0.0, 3.5, "dashed", "solid"), Lane(5.0, 3.5, "solid", "dashed")))
    with pytest.raises(ValueError, match="lane_width"):
        Road.straight(lanes=2, lane_width=math.nan)
    with pytest.raises(ValueError, match="Road.lanes"):
        Road(lanes=Lane(0.0, 3.5, "solid", "solid"))
    with pytest.raises(ValueError, match="Road.origin"):
        Road(lanes=(Lane(0.0, 3.5, "solid", "solid"),), origin=5)


@pytest.mark.parametrize("width", [0.001, 0.01, 0.99])
def test_a_lane_narrower_than_any_road_user_is_refused(width):
    with pytest.raises(ValueError, match=rf"Road\.straight lane_width must lie in \[1\.0, 20\.0\], got {width!r}"):
        Road.straight(lanes=2, lane_width=width)
    with pytest.raises(ValueError, match=rf"Lane\.width must lie in \[1\.0, 20\.0\], got {width!r}"):
        Lane(offset=0.0, width=width, left="solid", right="solid")


def test_the_scenario_loader_bounds_bodies_with_the_apis_constants():
    from react_mpc import scene
    from react_mpc.sim.scenario import LIMITS

    assert (LIMITS["mass"], LIMITS["size"]) == (scene.MAX_MASS, scene.MAX_BODY_SIZE)
    Road.straight(lanes=1, lane_width=scene.MIN_LANE_WIDTH)  # the floor itself is a lane
    EgoState(x=0, y=0, heading=0, speed=0, mass=scene.MIN_MASS, length=scene.MAX_BODY_SIZE)


def test_lane_index_is_none_off_the_road():
    road = Road.straight(lanes=2)
    assert road.lane_index(0.0, 0.0) == 0 and road.lane_index(0.0, 4.0) == 1
    assert road.lane_index(0.0, -2.0) is None and road.lane_index(0.0, 100.0) is None


def test_assess_refuses_malformed_calls():
    ego = EgoState(x=0, y=0, heading=0, speed=5)
    lead = Participant(kind="car", x=10, y=0, heading=0, speed=5)
    with pytest.raises(ValueError, match="braking"):
        assess(ego, [lead], braking=1.5)
    with pytest.raises(ValueError, match="desired_speed"):
        assess(ego, [lead], desired_speed=math.nan)
    with pytest.raises(ValueError, match=r"participants\[1\]"):
        assess(ego, [lead, (10, 0)])
    with pytest.raises(ValueError, match="single Participant"):
        assess(ego, lead)
    with pytest.raises(ValueError, match="ego"):
        assess((0, 0, 0, 5), [lead])
    with pytest.raises(ValueError, match="unknown parameter set 'nonsense'"):
        assess(ego, [lead], parameters="nonsense")
    from react_mpc.risk.force import field_and_force

    with pytest.raises(ValueError, match="road must be a Road"):
        field_and_force(ego, [lead], road="two lanes")
    with pytest.raises(ValueError, match="parameters must be"):
        field_and_force(ego, [lead], parameters=3)


def test_parameter_sets_load_by_name_and_validate():
    default, paper = risk_parameters("default"), risk_parameters("paper")
    assert (default.warning.T1, default.warning.T2) == (0.3, 0.7)  # Table 2
    assert (default.field.k_long, default.field.epsilon) == (0.2, 1e-6)  # eq. 3, eq. 5
    assert paper.field.lateral_scale == 5.0 and paper.field.cos_convention == "paper" and not paper.field.stationary_fix
    assert vehicle_parameters("sedan").wheelbase > 0
    with pytest.raises(ValueError, match="WarningParameters.T1"):
        default.replace(T1=0.9)
    with pytest.raises(ValueError, match="FieldParameters.cos_convention"):
        default.replace(cos_convention="sideways")
    with pytest.raises(ValueError, match="GridParameters.n_long"):
        default.replace(n_long=0)


def test_numpy_numbers_are_numbers():
    import numpy as np

    ego = EgoState(x=np.float64(1.5), y=np.float32(2.0), heading=np.array(0.0), speed=np.int64(5))
    assert (ego.x, ego.y, ego.heading, ego.speed) == (1.5, 2.0, 0.0, 5.0)
    assert all(type(v) is float for v in (ego.x, ego.y, ego.heading, ego.speed))


def test_a_road_of_a_million_lanes_is_refused_before_it_is_built():
    with pytest.raises(ValueError, match=r"Road\.straight lanes must be at most MAX_LANES = 64, got 1000000"):
        Road.straight(lanes=10**6)
    with pytest.raises(ValueError, match="lane_width must lie in"):
        Road.straight(lanes=2, lane_width=50.0)


@pytest.mark.parametrize("parameters", ["default", "paper"])
def test_the_assessment_and_the_plan_do_not_depend_on_where_the_road_is(parameters):
    # Map coordinates (UTM northings are ~5e6 m) up to the documented limit: the same scene
    # shifted gives the same level, risks and plan, all finite.
    import numpy as np

    from react_mpc import Planner

    results = []
    for shift in (0.0, 5e6, 9.9e7):
        road = Road.straight(lanes=2, origin=(shift, -shift))
        ego = EgoState(x=shift, y=-shift, heading=0.0, speed=15.0)
        car = Participant(kind="car", x=shift + 25.0, y=-shift + 1.0, heading=0.0, speed=5.0)
        a = assess(ego, [car], road, parameters=risk_parameters(parameters))
        plan = Planner(risk=risk_parameters(parameters)).step(ego, [car], road)
        risks = np.array(list(a.sector_risks.values()))
        assert np.all(np.isfinite(risks)) and np.all(np.isfinite(plan.states))
        results.append((a.level, a.direction, risks, plan.status,
                        plan.states[:, :2] - [shift, -shift], plan.controls))
    for other in results[1:]:
        assert other[0:2] == results[0][0:2] and other[3] == results[0][3]
        np.testing.assert_allclose(other[2], results[0][2], rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(other[4], results[0][4], atol=1e-3)
        np.testing.assert_allclose(other[5], results[0][5], atol=1e-3)


def test_a_risk_that_is_not_a_number_is_never_level_0():
    from react_mpc.risk.warning import level_of

    assert level_of(math.nan, 0.3, 0.7, 0.0) == 2
    assert level_of(math.inf, 0.3, 0.7, 0.0) == 2


def test_a_participant_label_does_not_repeat_its_kind():
    from react_mpc import Participant

    def label(kind, id_):
        return Participant(kind=kind, x=0.0, y=0.0, heading=0.0, speed=0.0, id=id_).label

    assert label("static_obstacle", "obstacle") == "static obstacle" and label("car", "B") == "car B"
    assert label("car", None) == "car" and label("truck", "truck_2") == "truck truck_2"


def test_from_frame_inverts_to_frame_on_a_turned_road():
    import numpy as np

    from react_mpc import Road

    road = Road.straight(lanes=3, origin=(12.0, -4.0), heading=0.7)
    s, l = np.array([-5.0, 0.0, 31.5]), np.array([2.0, -1.75, 6.0])
    x, y = road.from_frame(s, l)
    back = road.to_frame(x, y)
    assert np.allclose(back[0], s) and np.allclose(back[1], l)
    assert road.lane_index(*road.from_frame(10.0, road.lanes[2].offset)) == 2
