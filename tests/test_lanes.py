"""The lane frame (react_mpc/lanes.py): world ↔ (s, d) on lines and arcs, sampled centre
lines, tangent frames, and the straight road as the special case it was before curves."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from react_mpc.lanes import CURVE_WINDOW, ReferencePath, Segment, frame_lateral, half_extent
from react_mpc.scene import Lane, Road

S_CURVE = ReferencePath.from_pieces((5.0, -3.0), 0.4, [(30.0, 0.0), (40.0, 1 / 25), (20.0, 0.0), (60.0, -1 / 40)])


def _random_frame_points(path, n=2000, seed=0, reach=6.0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-25.0, path.length + 25.0, n), rng.uniform(-reach, reach, n)


def test_world_points_go_to_the_lane_frame_and_back_on_lines_and_arcs_both_ways_and_beyond_the_ends():
    s, d = _random_frame_points(S_CURVE)
    x, y = S_CURVE.from_frame(s, d)
    s2, d2 = S_CURVE.to_frame(x, y)
    assert np.max(np.abs(s2 - s)) < 1e-9 and np.max(np.abs(d2 - d)) < 1e-9


def test_an_arc_is_a_circle_and_d_is_the_offset_towards_its_centre():
    radius = 50.0
    path = ReferencePath.from_pieces((0.0, 0.0), 0.0, [(radius * math.pi / 2, 1 / radius)])  # a left quarter
    assert path.segments[-1].end() == pytest.approx((radius, radius, math.pi / 2), abs=1e-9)
    # the centre of the circle is at (0, R): a point 10 m towards it has d = +10 (left)
    angle = np.linspace(0.0, math.pi / 2, 7)
    x, y = (radius - 10.0) * np.sin(angle), radius - (radius - 10.0) * np.cos(angle)
    s, d = path.to_frame(x, y)
    assert d == pytest.approx(np.full(7, 10.0)) and s == pytest.approx(radius * angle)
    assert path.heading_along(radius * math.pi / 4) == pytest.approx(math.pi / 4)
    assert path.curvature_along(1.0) == pytest.approx(1 / radius) and path.curvature_along(-5.0) == 0.0


def test_a_sampled_centre_line_keeps_its_curvature_not_the_kinks_of_a_polyline():
    radius = 80.0
    t = np.linspace(0.0, 1.2, 25)
    points = np.column_stack([radius * np.sin(t), radius * (1 - np.cos(t))])
    path = ReferencePath.through(points)
    inner = path.curvature_along(np.linspace(5.0, path.length - 5.0, 50))
    assert inner == pytest.approx(np.full(50, 1 / radius), rel=1e-3)
    s, d = path.to_frame(*(points[5] + 2.0 * np.array([-math.sin(t[5]), math.cos(t[5])])))
    assert float(d) == pytest.approx(2.0, abs=1e-3)


def test_a_centre_line_sampled_unevenly_keeps_its_curvature_too():
    radius = 300.0
    rng = np.random.default_rng(3)
    arc = np.cumsum(rng.uniform(1.0, 6.0, 60))  # 1–6 m apart, as map data comes
    t = arc / radius
    path = ReferencePath.through(np.column_stack([radius * np.sin(t), radius * (1 - np.cos(t))]))
    inner = path.curvature_along(np.linspace(10.0, path.length - 10.0, 80))
    assert inner == pytest.approx(np.full(80, 1 / radius), rel=0.02)


def test_the_tangent_frame_gives_d_exactly_on_lines_and_to_second_order_on_arcs():
    s, d = _random_frame_points(S_CURVE, seed=1)
    x, y = S_CURVE.from_frame(s, d)
    frames = S_CURVE.tangent_frames(s)
    assert np.max(np.abs(frame_lateral(frames.T, x, y) - d)) < 1e-9  # at the point's own s: exact
    # A frame taken δ = 4 m before the point: error ≈ δ²/(2R) on the 25 m arc, none on the lines.
    lagged = frame_lateral(S_CURVE.tangent_frames(s - 4.0).T, x, y)
    on_arc = (s > 34.0) & (s < 70.0)
    on_line = ((s > 4.0) & (s < 30.0)) | ((s > 74.0) & (s < 90.0))
    assert np.max(np.abs(lagged - d)[on_line]) < 1e-9
    assert np.max(np.abs(lagged - d)[on_arc]) < 1.2 * 4.0**2 / (2 * 25.0) * (1 + 6.0 / 25.0)


def test_a_straight_road_frame_is_the_plane_rotation_exactly():
    road = Road.straight(3, 3.5, origin=(12.0, -4.0), heading=0.3)
    rng = np.random.default_rng(2)
    x, y = rng.uniform(-500, 500, 100), rng.uniform(-500, 500, 100)
    c, s = math.cos(0.3), math.sin(0.3)
    along, across = road.to_frame(x, y)
    assert np.array_equal(along, c * (x - 12.0) + s * (y + 4.0))
    assert np.array_equal(across, -s * (x - 12.0) + c * (y + 4.0))
    assert road.frame_at(3.0, 4.0) == (12.0, -4.0, 0.3) and road.heading_at(3.0, 4.0) == 0.3
    # the same line as a general path (two collinear segments: the general projection) gives the same frame
    general = Road(lanes=road.lanes, path=ReferencePath.from_pieces((12.0, -4.0), 0.3, [(400.0, 0.0), (400.0, 0.0)]))
    assert not general.is_straight
    g_along, g_across = general.to_frame(x, y)
    assert g_along == pytest.approx(along, abs=1e-9) and g_across == pytest.approx(across, abs=1e-9)


def test_bad_paths_and_roads_are_refused_naming_the_field():
    with pytest.raises(ValueError, match="segments\\[1\\] must start where segment 0 ends"):
        ReferencePath((Segment(0, 0, 0, 10), Segment(11, 0, 0, 10)))
    with pytest.raises(ValueError, match="Segment.length"):
        Segment(0, 0, 0, -1.0)
    with pytest.raises(ValueError, match="Segment.x"):
        Segment(float("nan"), 0, 0, 1.0)
    with pytest.raises(ValueError, match="through points"):
        ReferencePath.through([[0.0, 0.0]])
    tight = ReferencePath.from_pieces((0, 0), 0, [(10.0, 1 / 5.0)])
    with pytest.raises(ValueError, match="too tight"):
        Road(lanes=Road.straight(3, 3.5).lanes, path=tight)
    with pytest.raises(ValueError, match="Road.path must be a ReferencePath"):
        Road(lanes=(Lane(0.0, 3.5, "solid", "solid"),), path="a curve")


def test_road_queries_follow_the_curve():
    road = Road(lanes=Road.straight(2, 3.5).lanes, path=S_CURVE)
    x, y = S_CURVE.from_frame(50.0, 3.5)
    assert road.lane_index(float(x), float(y)) == 1
    assert float(road.heading_at(x, y)) == pytest.approx(0.4 + 20.0 / 25.0)
    assert float(road.curvature_at(x, y)) == pytest.approx(1 / 25.0)
    # facing against the road: the direction of travel is the reverse, unwrapped to the heading
    heading = 0.4 + 20.0 / 25.0 + math.pi + 0.05
    assert road.direction_at(float(x), float(y), heading) == pytest.approx(heading - 0.05)


def test_many_points_on_a_finely_sampled_path_are_projected_in_chunks_exactly_as_all_at_once():
    t = np.linspace(0.0, 2.5, 300)  # a 300-point lane of varying curvature, a risk-map-sized query
    path = ReferencePath.through(np.column_stack([60 * np.sin(t) + 5 * t, 40 * (1 - np.cos(t))]))
    rng = np.random.default_rng(4)
    x, y = path.from_frame(rng.uniform(-10, path.length + 10, 3000), rng.uniform(-8, 8, 3000))
    assert 3000 * len(path.segments) > 20_000  # the chunked branch of to_frame
    s, d = path.to_frame(x.reshape(30, 100), y.reshape(30, 100))
    s_all, d_all = path._nearest(x, y, path._arrays)  # every point against every segment
    assert np.array_equal(s.ravel(), s_all) and np.array_equal(d.ravel(), d_all)


def test_a_long_straight_meeting_a_curve_stays_straight():
    radius = 100.0
    t = np.arange(1, 16) * 10.0 / radius  # map data: the straight in one chord, the curve every 10 m
    points = np.vstack([[0.0, 0.0], [100.0, 0.0], np.column_stack([100 + radius * np.sin(t), radius * (1 - np.cos(t))])])
    path = ReferencePath.through(points)
    _, d = path.to_frame(np.linspace(0.0, 100.0, 21), np.zeros(21))
    assert np.max(np.abs(d)) < 0.02  # was bowed by 1.2 m with the three-point tangent at the joint
    s_arc = 100.0 + radius * np.linspace(0.2, 1.3, 12)
    assert path.curvature_along(s_arc) == pytest.approx(np.full(12, 1 / radius), rel=0.02)


def test_a_near_duplicate_point_makes_no_kink_and_noise_is_no_curve():
    line = np.array([[0.0, 0.0], [10.0, 0.0], [10.00001, 0.0], [20.0, 0.0], [30.0, 0.0]])
    path = ReferencePath.through(line)
    assert path.max_curvature() < 1e-9 and path.length == pytest.approx(30.0)
    rng = np.random.default_rng(5)
    x = np.arange(0.0, 200.0, 1.0)
    noisy = ReferencePath.through(np.column_stack([x, rng.normal(0.0, 0.005, x.size)]))  # 5 mm of map noise
    # short arcs through noisy points bend (|κ| up to 0.02), the road as driven does not
    assert np.max(np.abs(noisy.mean_curvature(np.linspace(10.0, 190.0, 50)))) < 2e-3


def test_the_curvature_window_is_the_paths_own():
    """Exact lines and arcs are felt exactly; a line fitted through map points over
    CURVE_WINDOW (design choice 54)."""
    arc = ReferencePath.from_pieces((0.0, 0.0), 0.0, [(20.0, 0.0), (30.0, 1 / 15.0), (20.0, 0.0)])
    s = np.linspace(0.0, arc.length, 71)
    assert arc.smoothing == 0.0 and arc.mean_curvature(s) == pytest.approx(arc.curvature_along(s))
    assert arc.mean_curvature(21.0) == pytest.approx(1 / 15.0)  # a window would round the arc's start off
    assert arc.mean_curvature(21.0, CURVE_WINDOW) < 0.7 / 15.0
    x = np.arange(0.0, 100.0, 1.0)
    sampled = ReferencePath.through(np.column_stack([x, np.zeros_like(x)]))
    assert sampled.smoothing == CURVE_WINDOW
    noisy = ReferencePath.through(np.column_stack([x, np.random.default_rng(1).normal(0.0, 0.005, x.size)]))
    assert noisy.mean_curvature(s[:40]) == pytest.approx(noisy.mean_curvature(s[:40], CURVE_WINDOW))
    assert Road(Road.straight(lanes=1).lanes, path=noisy).curvature_window == CURVE_WINDOW
    with pytest.raises(ValueError, match="ReferencePath.smoothing"):
        ReferencePath(arc.segments, smoothing=-1.0)


def test_joints_are_checked_in_metres_far_from_the_origin_too():
    with pytest.raises(ValueError, match="must start where segment 0 ends"):
        ReferencePath((Segment(5e6, 5e6, 0.0, 10.0), Segment(5e6 + 10.0, 5e6 + 0.01, 0.0, 10.0)))
    ReferencePath((Segment(5e6, 5e6, 0.0, 10.0), Segment(5e6 + 10.0, 5e6, 0.0, 10.0)))  # float64 is exact enough


def test_lanes_on_the_outside_of_a_tight_curve_are_allowed_inside_ones_are_not():
    right_turn = ReferencePath.from_pieces((0.0, 0.0), 0.0, [(10.0, -1 / 6.0)])  # radius 6 m to the right
    lanes = Road.straight(3, 3.5).lanes  # boundaries at d = -1.75 … 8.75: only -1.75 is inside the turn
    assert Road(lanes=lanes, path=right_turn).lanes == lanes
    with pytest.raises(ValueError, match="inside of the curve"):
        Road(lanes=lanes, path=ReferencePath.from_pieces((0.0, 0.0), 0.0, [(10.0, 1 / 6.0)]))


def test_one_point_at_a_time_gives_what_the_arrays_give():
    s, d = _random_frame_points(S_CURVE, n=300, seed=6, reach=8.0)
    x, y = S_CURVE.from_frame(s, d)
    along, across = S_CURVE.to_frame(x, y)
    one = np.array([S_CURVE.to_frame(float(a), float(b)) for a, b in zip(x, y)])  # the scalar path
    assert one[:, 0] == pytest.approx(along, abs=1e-9) and one[:, 1] == pytest.approx(across, abs=1e-9)
    assert [S_CURVE.heading_along(float(v)) for v in s] == pytest.approx(S_CURVE.heading_along(s), abs=1e-12)
    assert [S_CURVE.curvature_along(float(v)) for v in s] == pytest.approx(S_CURVE.curvature_along(s), abs=1e-12)


def test_the_segment_at_a_time_projection_agrees_with_the_all_segments_one():
    s, d = _random_frame_points(S_CURVE, n=2000, seed=7, reach=10.0)
    x, y = S_CURVE.from_frame(s, d)
    looped = S_CURVE._nearest_looped(x, y, S_CURVE._arrays)
    all_s, all_d, distance = S_CURVE._candidates(x, y, S_CURVE._arrays)
    best = np.argmin(distance, axis=-1)
    assert looped[0] == pytest.approx(all_s[np.arange(len(x)), best], abs=1e-9)
    assert looped[1] == pytest.approx(all_d[np.arange(len(x)), best], abs=1e-9)


def test_half_extent_is_half_the_width_along_the_road_and_half_the_length_across_it():
    assert half_extent(1.8, 4.5, 0.0) == pytest.approx(0.9)
    assert half_extent(1.8, 4.5, math.pi / 2) == pytest.approx(2.25)
    assert half_extent(1.8, 4.5, math.pi) == pytest.approx(0.9)  # driving the other way covers the same
    headings = np.array([0.0, 0.3, -0.3, math.pi / 2])
    assert np.allclose(half_extent(np.full(4, 1.8), np.full(4, 4.5), headings),
                       [half_extent(1.8, 4.5, float(h)) for h in headings])
    assert half_extent(1.8, 4.5, 0.3) == pytest.approx(half_extent(1.8, 4.5, -0.3))
    assert half_extent(1.8, 4.5, 0.3) > 0.9  # a car at an angle covers more of the lane


def test_world_keyed_and_arc_length_keyed_queries_have_different_names():
    road = Road(lanes=Road.straight(lanes=2).lanes, path=S_CURVE)
    s = np.linspace(0.0, S_CURVE.length, 9)
    x, y = road.from_frame(s, np.zeros_like(s))
    assert road.heading_along(s) == pytest.approx(road.heading_at(x, y), abs=1e-9)  # by s, and beside (x, y)
    assert road.curvature_along(45.0) == pytest.approx(1 / 25) and road.max_curvature() == pytest.approx(1 / 25)
    assert road.mean_curvature(s) == pytest.approx(S_CURVE.curvature_along(s))  # exact arcs: exact curvature
    with pytest.warns(DeprecationWarning, match="heading_along"):
        assert S_CURVE.heading_at(45.0) == S_CURVE.heading_along(45.0)  # the old name, for one release
    with pytest.warns(DeprecationWarning, match="curvature_along"):
        assert S_CURVE.curvature_at(45.0) == S_CURVE.curvature_along(45.0)


@pytest.mark.parametrize("points, at, turn", [
    ([(0, 0), (10, 0), (0, 0)], "points[1] = (10.0, 0.0)", "180°"),  # the trial's reproducer: a ZeroDivisionError
    ([(0, 0), (10, 0), (0, 0.5)], "points[1] = (10.0, 0.0)", "177°"),
    ([(0, 0), (5, 0), (5, 0), (10, 0), (2, 1)], "points[3] = (10.0, 0.0)", "173°"),  # the index among the points given
])
def test_a_sampled_line_that_turns_back_on_itself_is_refused_naming_the_point(points, at, turn):
    with pytest.raises(ValueError, match=rf"ReferencePath\.through {re.escape(at)}: the line turns back on itself "
                                         rf"there .*a turn of {turn}, more than 150°"):
        ReferencePath.through(points)


def test_a_sampled_ring_closes_on_itself_as_a_circle():
    ring = [(50.0 * math.cos(t), 50.0 * math.sin(t)) for t in np.linspace(0.0, 2 * math.pi, 16, endpoint=False)]
    path = ReferencePath.through(ring + [ring[0]])  # closing exactly on its first point: was a ZeroDivisionError
    assert path.length == pytest.approx(2 * math.pi * 50.0, rel=1e-9)
    assert path.max_curvature() == pytest.approx(1 / 50.0, rel=1e-9)
    x, y, _ = path.segments[-1].end()
    assert (x, y) == pytest.approx((50.0, 0.0), abs=1e-9)
    # a tight hairpin that does not fold back is kept
    hairpin = [(0.0, -10.0), (10.0, 0.0), (0.0, 10.0)]
    assert ReferencePath.through(hairpin).max_curvature() == pytest.approx(0.1, rel=1e-9)


def test_a_sampled_line_beyond_the_coordinate_bound_is_blamed_on_its_point():
    with pytest.raises(ValueError, match=r"through points\[1\] = \(1e\+300, 0.0\) lies beyond"):
        ReferencePath.through([(0.0, 0.0), (1e300, 0.0), (2e300, 0.0)])
