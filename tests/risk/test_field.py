"""The REACT field (eq. 1–12): behaviour, one definition for both backends, exact gradient."""

import math

import casadi as ca
import numpy as np
import pytest

from react_mpc import EgoState, Participant, Road, risk_parameters
from react_mpc.risk.field import CASADI, NUMPY, boundary_weights, padded_boundaries, participant_field, road_field
from react_mpc.risk.force import field_and_force
from react_mpc.risk.riskmap import build_risk_map, participant_rows

DEFAULT = risk_parameters("default")


def field_at(point, ego_velocity, participant, params=DEFAULT, ego=None):
    ego = ego or EgoState(x=0, y=0, heading=0, speed=0)
    row = participant_rows((participant,))[0]
    return float(participant_field(point[0], point[1], ego_velocity, (ego.length, ego.width), row, params.field,
                                   NUMPY))


def reference_field(px, py, evx, evy, p: Participant, params, ego_length=4.5, ego_width=1.8):
    """Eq. 1–5 transcribed independently, one point at a time, with this project's documented choices
    (``params``: the field's, ``RiskParameters.field``)."""
    vj = np.array([p.speed * math.cos(p.heading), p.speed * math.sin(p.heading)])
    r = np.array([px - p.x, py - p.y])
    rotation = np.array([[math.cos(p.heading), math.sin(p.heading)], [-math.sin(p.heading), math.cos(p.heading)]])
    along, across = rotation @ r
    a = max(params.k_long * p.speed, (p.length + ego_length) / 2)
    b = max(params.lateral_scale, (p.width + ego_width) / 2)
    v_rel = vj - np.array([evx, evy])
    rel_norm = math.sqrt(v_rel @ v_rel + params.epsilon)
    dist = math.sqrt(r @ r + params.distance_eps)
    cos_theta = (r @ v_rel) / (dist * rel_norm)  # closing => positive
    energy = max(p.speed**2 + params.beta * cos_theta * rel_norm**2, 0.0)
    return 0.5 * p.severity * p.mass * energy * math.exp(-(along**2) / a**2 - across**2 / b**2)


def circular(params=DEFAULT):
    """A parameter set whose ellipse is a circle for a 10 m/s participant, isolating the directional term."""
    return params.replace(stationary_fix=False, k_long=0.2, lateral_scale=2.0)


def test_closing_participant_is_riskier_than_lateral_which_is_riskier_than_receding():
    params = circular()
    point = (0.0, 0.0)
    closing = field_at(point, (0, 0), Participant(kind="car", x=1.5, y=0, heading=math.pi, speed=10), params)
    lateral = field_at(point, (0, 0), Participant(kind="car", x=1.5, y=0, heading=math.pi / 2, speed=10), params)
    receding = field_at(point, (0, 0), Participant(kind="car", x=1.5, y=0, heading=0.0, speed=10), params)
    assert closing > lateral > receding


def test_closing_is_amplified_with_default_parameters_too():
    ego = EgoState(x=0, y=0, heading=0, speed=10)
    towards = Participant(kind="car", x=8, y=0, heading=0, speed=2)  # ego closes on it at 8 m/s
    away = Participant(kind="car", x=8, y=0, heading=0, speed=18)  # it pulls away at 8 m/s
    assert field_at((0, 0), ego.velocity, towards) > 3 * field_at((0, 0), ego.velocity, away)


def test_paper_literal_cosine_attenuates_an_approaching_participant():
    """Eq. 3 as printed has the opposite sign: kept selectable, and shown to contradict the text."""
    literal = circular().replace(cos_convention="paper")
    approaching = Participant(kind="car", x=1.5, y=0, heading=math.pi, speed=10)
    receding = Participant(kind="car", x=1.5, y=0, heading=0.0, speed=10)
    assert field_at((0, 0), (0, 0), approaching, literal) < field_at((0, 0), (0, 0), receding, literal)


@pytest.mark.parametrize("quantity", ["speed", "mass"])
def test_risk_grows_with_speed_and_mass(quantity):
    values = []
    for scale in (1.0, 1.5, 2.0):
        kwargs = dict(kind="car", x=3, y=0.5, heading=math.pi, speed=8.0, mass=1500.0)
        kwargs[quantity] *= scale
        values.append(field_at((0, 0), (0, 0), Participant(**kwargs)))
    assert values[0] < values[1] < values[2]


def test_severity_orders_truck_above_car_above_pedestrian_at_equal_body():
    body = dict(x=3, y=0, heading=math.pi, speed=5.0, mass=1000.0, length=2.0, width=1.0)
    risks = {kind: field_at((0, 0), (0, 0), Participant(kind=kind, **body)) for kind in ("truck", "car", "pedestrian")}
    assert risks["truck"] > risks["car"] > risks["pedestrian"]
    assert risks["truck"] / risks["car"] == pytest.approx(1.5)  # λ_truck = 1.5 (paper)
    assert risks["pedestrian"] / risks["car"] == pytest.approx(0.8)  # λ_pedestrian = 0.8 (paper)


def test_field_decays_with_distance_and_is_elongated_along_the_heading():
    fast = Participant(kind="car", x=0, y=0, heading=math.pi / 2, speed=30.0)  # a = 6 m along +y, b = 2 m
    ahead = [field_at((0, d), (0, 0), fast) for d in (1.0, 3.0, 6.0)]
    assert ahead[0] > ahead[1] > ahead[2] > 0
    assert field_at((0, 4.0), (0, 0), fast) > 10 * field_at((4.0, 0), (0, 0), fast)


def test_stationary_obstacle_ahead_of_a_moving_ego_is_a_strong_hazard():
    ego = EgoState(x=0, y=0, heading=0, speed=14.0)
    obstacle = Participant(kind="static_obstacle", x=6.0, y=0, heading=0, speed=0.0)
    stopped_risk = field_at((0, 0), ego.velocity, obstacle, ego=ego)
    moving_lead = Participant(kind="car", x=6.0, y=0, heading=0, speed=14.0)
    assert stopped_risk > 5 * field_at((0, 0), ego.velocity, moving_lead, ego=ego)
    literal = risk_parameters("paper")
    assert field_at((0, 0), ego.velocity, obstacle, literal, ego=ego) == 0.0  # the degeneracy the fix removes


def test_grid_matches_an_independent_transcription_and_the_symbolic_backend():
    ego = EgoState(x=2.0, y=0.4, heading=0.05, speed=9.0)
    others = (Participant(kind="car", x=14, y=0.3, heading=0.02, speed=4.0),
              Participant(kind="truck", x=-9, y=3.4, heading=-0.1, speed=12.0),
              Participant(kind="pedestrian", x=6, y=-2.0, heading=1.6, speed=1.4))
    grid = build_risk_map(ego, others, Road.straight(lanes=2), DEFAULT)
    rng = np.random.default_rng(0)
    rows = participant_rows(others)
    for _ in range(20):
        i, k = rng.integers(grid.world_x.shape[0]), rng.integers(grid.world_x.shape[1])
        px, py = grid.world_x[i, k], grid.world_y[i, k]
        for j, p in enumerate(others):
            expected = reference_field(px, py, *ego.velocity, p, DEFAULT.field)
            assert grid.participant_risk[j, i, k] == pytest.approx(expected, rel=1e-10, abs=1e-9)
            symbolic = participant_field(ca.DM(px), ca.DM(py), ego.velocity, (ego.length, ego.width),
                                         [ca.DM(v) for v in rows[j]], DEFAULT.field, CASADI)
            assert float(symbolic) == pytest.approx(expected, rel=1e-10, abs=1e-9)


def reference_road(lateral, speed, mass=1500.0, half=0.9, params=DEFAULT.field, lane_width=3.5, lanes=2):
    """Band road field transcribed by hand for a straight road with lane 0 on y = 0."""
    edges = (-lane_width / 2, -lane_width / 2 + lanes * lane_width)
    springs = 0.0
    springs += params.lambda_edge * (max(edges[0] + half - lateral, 0) / params.y_max) ** 2
    springs += params.lambda_edge * (max(lateral + half - edges[1], 0) / params.y_max) ** 2
    for i in range(1, lanes):
        line = -lane_width / 2 + i * lane_width
        springs += params.lambda_dashed * (max(half - abs(lateral - line), 0) / params.y_max) ** 2
    return 0.5 * mass * speed**2 * params.k_lane * springs


@pytest.mark.parametrize("lateral", [0.0, 0.7, 1.2, 1.75, 2.4, 3.5, 5.0, 5.6, -1.2, -2.5])
def test_road_field_is_zero_inside_the_lane_and_a_spring_outside(lateral):
    road = Road.straight(lanes=2)
    offsets, markings = zip(*road.boundaries())
    value = float(road_field(np.array(lateral), 10.0, 1500.0, 1.8, offsets,
                             boundary_weights(markings, DEFAULT.field), DEFAULT.field, NUMPY))
    # |l − line| is smoothed as √((l − line)² + 1e-9) so the bump is differentiable at the line.
    assert value == pytest.approx(reference_road(lateral, 10.0), rel=1e-4, abs=1e-3)
    if abs(lateral) <= 0.85 or abs(lateral - 3.5) <= 0.85:
        assert value == 0.0


@pytest.mark.parametrize("parameters", ["default", "paper"])
@pytest.mark.parametrize("lanes", [1, 2, 3, 5])
def test_padded_boundaries_leave_the_road_field_unchanged_everywhere(parameters, lanes):
    # One compiled planner problem serves every road up to max_lanes: its extra
    # boundaries must add nothing, on the road and off it.
    params = risk_parameters(parameters).field
    offsets, markings = zip(*Road.straight(lanes=lanes, lane_width=3.5, origin=(0.0, -1.75)).boundaries())
    weights = boundary_weights(markings, params)
    lateral = np.linspace(offsets[0] - 4.0, offsets[-1] + 4.0, 997)
    padded = padded_boundaries(offsets, weights, 7, params)
    if parameters == "paper" and lanes == 1:
        assert padded == (offsets, weights)  # eq. 7's open single lane cannot be padded
        return
    assert len(padded[0]) == len(padded[1]) == 7
    expected = road_field(lateral, 12.0, 1500.0, 1.8, offsets, weights, params, NUMPY)
    np.testing.assert_array_equal(road_field(lateral, 12.0, 1500.0, 1.8, *padded, params, NUMPY), expected)
    assert np.all(expected >= 0.0) and expected.max() > 0.0
    with pytest.raises(ValueError, match="does not fit"):
        padded_boundaries(offsets, weights, len(offsets) - 1, params)


def test_road_field_solid_line_is_stiffer_than_dashed_and_the_paper_form_is_not_zero_at_the_centre():
    dashed, solid = Road.straight(lanes=2, inner="dashed"), Road.straight(lanes=2, inner="solid")

    def at(road, lateral, params=DEFAULT.field):
        offsets, markings = zip(*road.boundaries())
        return float(road_field(np.array(lateral), 10.0, 1500.0, 1.8, offsets,
                                boundary_weights(markings, params), params, NUMPY))

    assert at(solid, 1.75) == pytest.approx(1.5 * at(dashed, 1.75))
    literal = risk_parameters("paper").field
    # eq. 7 as printed, at the centre of lane 0 (solid edge on the right, dashed line on the left):
    # ½ m v² k_lane (λ_r + λ_l) · (1.75 / y_max)², far from the zero the text asks for.
    expected = 0.5 * 1500.0 * 10.0**2 * literal.k_lane * (literal.lambda_solid + literal.lambda_dashed)
    assert at(dashed, 0.0, literal) == pytest.approx(expected)
    # ... which is the lowest point of the lane's parabola: higher towards either marking.
    assert at(dashed, 0.0, literal) < min(at(dashed, -1.0, literal), at(dashed, 1.0, literal))


def exact_and_finite_difference(ego, others, road, params=DEFAULT, h=1e-5):
    _, force = field_and_force(ego, others, road, parameters=params)
    numeric = []
    for dx, dy in ((h, 0), (0, h)):
        plus = EgoState(x=ego.x + dx, y=ego.y + dy, heading=ego.heading, speed=ego.speed)
        minus = EgoState(x=ego.x - dx, y=ego.y - dy, heading=ego.heading, speed=ego.speed)
        numeric.append((field_and_force(plus, others, road, parameters=params)[0]
                        - field_and_force(minus, others, road, parameters=params)[0]) / (2 * h))
    return -force, np.array(numeric)


def test_exact_gradient_matches_finite_differences_at_random_points():
    rng = np.random.default_rng(42)
    road = Road.straight(lanes=3)
    for _ in range(15):
        ego = EgoState(x=rng.uniform(-5, 5), y=rng.uniform(-1, 8), heading=rng.uniform(-0.3, 0.3),
                       speed=rng.uniform(1, 20))
        others = [Participant(kind=str(rng.choice(["car", "truck", "cyclist"])), x=rng.uniform(-12, 12),
                              y=rng.uniform(-1, 8), heading=rng.uniform(-math.pi, math.pi), speed=rng.uniform(0.5, 20))
                  for _ in range(3)]
        exact, numeric = exact_and_finite_difference(ego, others, road)
        scale = max(np.abs(exact).max(), 1.0)
        assert np.abs(exact - numeric).max() / scale < 1e-5


def paper_eq10_11(ego, p, params):
    """The paper's eq. 10–11 (axis-aligned ellipse, directional term treated as a constant)."""
    vj = p.velocity
    r = np.array([ego.x - p.x, ego.y - p.y])
    a = max(params.k_long * p.speed, (p.length + ego.length) / 2)
    b = max(params.lateral_scale, (p.width + ego.width) / 2)
    v_rel = vj - ego.velocity
    rel_sq = v_rel @ v_rel + params.epsilon
    cos_theta = (r @ v_rel) / (math.sqrt(r @ r + params.distance_eps) * math.sqrt(rel_sq))
    directional = max(p.speed**2 + params.beta * cos_theta * rel_sq, 0.0)
    gauss = math.exp(-r[0] ** 2 / a**2 - r[1] ** 2 / b**2)
    common = -p.severity * p.mass * directional * gauss
    return np.array([common * r[0] / a**2, common * r[1] / b**2])


def test_paper_approximate_gradient_is_exact_only_without_the_directional_term():
    """Eq. 10–11 drop ∂cosθ/∂p: exact when β = 0, off by far more than round-off when β > 0."""
    road = Road.straight(lanes=3)
    ego = EgoState(x=0, y=0.5, heading=0, speed=12.0)
    lead = Participant(kind="car", x=5.0, y=1.5, heading=0.0, speed=4.0)
    no_direction = DEFAULT.replace(beta=0.0, k_lane=0.0)
    exact, _ = exact_and_finite_difference(ego, [lead], road, no_direction)
    assert np.allclose(paper_eq10_11(ego, lead, no_direction.field), exact, rtol=1e-9)
    with_direction = DEFAULT.replace(k_lane=0.0)
    exact, numeric = exact_and_finite_difference(ego, [lead], road, with_direction)
    assert np.allclose(exact, numeric, rtol=1e-5)
    error = np.linalg.norm(paper_eq10_11(ego, lead, with_direction.field) - exact) / np.linalg.norm(exact)
    assert error > 1e-2  # three orders above the finite-difference agreement


@pytest.mark.parametrize("case", ["stationary", "coincident", "zero_relative_speed", "empty", "stopped_ego"])
def test_no_nan_or_inf_in_degenerate_scenes(case):
    ego = EgoState(x=0, y=0, heading=0, speed=0.0 if case == "stopped_ego" else 8.0)
    others = {
        "stationary": [Participant(kind="static_obstacle", x=5, y=0, heading=0, speed=0)],
        "coincident": [Participant(kind="car", x=0, y=0, heading=0, speed=3)],
        "zero_relative_speed": [Participant(kind="car", x=0, y=0, heading=0, speed=8.0)],
        "empty": [],
        "stopped_ego": [Participant(kind="car", x=0, y=0, heading=0, speed=0.0)],
    }[case]
    for params in (DEFAULT, risk_parameters("paper")):
        grid = build_risk_map(ego, tuple(others), Road.straight(lanes=2), params)
        assert np.isfinite(grid.total).all()
        u, force = field_and_force(ego, others, Road.straight(lanes=2), parameters=params)
        assert math.isfinite(u) and np.isfinite(force).all()


RELATIVE = DEFAULT.replace(axis_speed="relative", energy="relative", k_long=2.0, energy_smoothing=0.01)  # as models/risk.toml [relative]


def test_relative_energy_leaves_a_car_moving_with_the_ego_nearly_harmless_at_any_speed():
    for speed in (5.0, 30.0):
        ego = EgoState(x=0.0, y=0.0, heading=0.0, speed=speed)
        alongside = Participant(kind="car", x=8.0, y=0.0, heading=0.0, speed=speed)
        closing = Participant(kind="car", x=8.0, y=0.0, heading=0.0, speed=speed - 5.0)
        same = field_at((0.0, 0.0), ego.velocity, alongside, RELATIVE, ego)
        assert same < 1e-3 * field_at((0.0, 0.0), ego.velocity, closing, RELATIVE, ego)
        assert field_at((0.0, 0.0), ego.velocity, alongside, DEFAULT, ego) > 1e3 * max(same, 1e-9)  # absolute: not


def test_relative_axis_reaches_further_the_faster_a_participant_closes():
    ego = EgoState(x=0.0, y=0.0, heading=0.0, speed=10.0)
    slow = field_at((0.0, 0.0), ego.velocity, Participant(kind="car", x=20.0, y=0.0, heading=0.0, speed=8.0), RELATIVE,
                    ego)
    stopped = field_at((0.0, 0.0), ego.velocity, Participant(kind="car", x=20.0, y=0.0, heading=0.0, speed=0.0),
                       RELATIVE, ego)
    assert stopped > 100 * slow  # closing at 10 m/s: a = 20 m; at 2 m/s: the footprint's 4.5 m


def test_relative_sets_agree_between_the_grid_and_the_symbolic_backend_and_the_far_cut():
    ego = EgoState(x=2.0, y=0.4, heading=0.05, speed=25.0)
    others = (Participant(kind="car", x=60.0, y=0.3, heading=0.0, speed=0.0),  # far, but closing at 25 m/s
              Participant(kind="truck", x=-9, y=3.4, heading=-0.1, speed=12.0))
    grid = build_risk_map(ego, others, Road.straight(lanes=2), RELATIVE)
    rows = participant_rows(others)
    for i, k in ((3, 30), (6, 2), (0, 31)):
        px, py = grid.world_x[i, k], grid.world_y[i, k]
        for j in range(len(others)):
            symbolic = participant_field(ca.DM(px), ca.DM(py), ego.velocity, (ego.length, ego.width),
                                         [ca.DM(v) for v in rows[j]], RELATIVE.field, CASADI)
            assert grid.participant_risk[j, i, k] == pytest.approx(float(symbolic), rel=1e-10, abs=1e-9)
    from react_mpc.risk.riskmap import preview

    batch = preview(ego, others, Road.straight(lanes=2), RELATIVE, np.array([0.0]))
    assert batch.near[0]  # the stopped car 60 m ahead reaches Ω through its relative axis: not cut
