import pytest

from react_mpc.bench.latency import PARTS, assessment_latency, deadline_study, planner_latency


def test_latency_benchmark_reports_every_backend_with_ratios_shares_and_startup():
    assert {r["participants"] for r in assessment_latency(counts=(1, 8), repeats=3)} == {1, 8}
    rows = planner_latency(counts=(2,), repeats=3)
    assert [r["name"] for r in rows] == ["plan rti+hpipm", "plan rti+osqp", "plan ipopt"]
    for row in rows:  # figures are reported, not asserted: they depend on the machine
        assert row["median_ms"] > 0 and row["p99_ms"] >= row["median_ms"] and row["startup_s"] > 0
        assert set(row["shares"]) == set(PARTS) and all(0.0 <= v <= 1.0 for v in row["shares"].values())
        assert row["fallbacks"] == 0  # no deadline: no fallback, whatever the load
    ipopt = rows[-1]["median_ms"]
    assert all(r["ipopt_over_this"] == ipopt / r["median_ms"] for r in rows)  # the ratio is of this run
    assert rows[-1]["shares"]["linearisation"] == 0.0 and rows[0]["shares"]["linearisation"] > 0.0


def test_the_deadline_study_counts_misses_and_the_longest_fallback_run():
    study = deadline_study(deadline=1e-6, load=0, scenario="cut_in")  # no step can meet it
    assert study["steps"] > 10 and study["fallbacks"] == study["longest_fallback_run"] == study["steps"]
    assert study["deadline_misses"] > study["steps"] // 2


def test_the_curved_scenes_are_the_straight_ones_laid_along_the_curve():
    import math

    import numpy as np

    from react_mpc.bench.latency import CURVE_RADIUS, traffic_scene

    ego, others, straight = traffic_scene(8, np.random.default_rng(3))
    ego_c, others_c, curved = traffic_scene(8, np.random.default_rng(3), "curved")
    assert straight.is_straight and not curved.is_straight
    assert curved.reference.max_curvature() == 1.0 / CURVE_RADIUS
    assert curved.lane_index(ego_c.x, ego_c.y) == straight.lane_index(ego.x, ego.y) == 1
    for p, q in zip(others, others_c):  # the same lanes, the same distances along the road, heading with it
        assert curved.lane_index(q.x, q.y) == straight.lane_index(p.x, p.y)
        s_ego, _ = curved.to_frame(ego_c.x, ego_c.y)
        s, _ = curved.to_frame(q.x, q.y)
        assert float(s - s_ego) == pytest.approx(p.x - ego.x, abs=1e-6)
        assert math.remainder(q.heading - float(curved.heading_at(q.x, q.y)), 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


def test_the_closed_loop_times_every_step_of_the_nominal_and_hazardous_runs():
    from react_mpc.bench.latency import SLOWEST, closed_loop_latency, loop_cases

    cases = loop_cases(variations=1, scenarios=["cut_in", "left_turn"])
    assert [(family, label) for family, label, _ in cases][0] == ("cut_in", "nominal")
    assert [label for family, label, _ in cases].count("nominal") == 2
    assert all(s.annotations.hazardous for _, label, s in cases if label != "nominal")
    assert len(cases) == 4  # each family has a hazardous variation among its first ones

    loop = closed_loop_latency(variations=1, scenarios=["cut_in", "left_turn"], commonroad=False)
    expected = {}
    for family, _, scenario in cases:
        expected[family] = expected.get(family, 0) + round(scenario.duration / scenario.dt)
    assert {f["family"]: f["steps"] for f in loop["families"]} == expected  # no collision ends a run early
    assert set(loop["roads"]) == {"straight", "junction"}
    assert loop["overall"]["steps"] == sum(expected.values())
    for stats in [loop["overall"], *loop["roads"].values(), *loop["families"]]:
        assert stats["median_ms"] <= stats["p99_ms"] <= stats["max_ms"]
        assert sum(stats["status"].values()) == pytest.approx(1.0) and sum(stats["mode"].values()) == pytest.approx(1.0)
        assert stats["mean_solves"] >= 1.0  # every step solves at least once
    slowest = [r["step_ms"] for r in loop["slowest"]]
    assert len(slowest) == SLOWEST and slowest == sorted(slowest, reverse=True)
    assert slowest[0] == loop["overall"]["max_ms"]
    assert {"emergency", "nominal"} <= set(loop["roads"]["junction"]["mode"])  # the left turn's emergency is in it


def test_the_loop_summary_judges_each_road_type_by_its_own_targets():
    from react_mpc.bench.latency import LOOP_TARGETS, loop_summary

    def row(road, ms, status="ok"):
        return {"family": road, "case": "nominal", "road": road, "t": 0.0, "step_ms": ms, "status": status,
                "mode": "nominal", "level": 0, "solves": 1, "iterations": 1, "participants": 1,
                "timing_ms": {}, "detail": ""}

    rows = [row("straight", 1.0)] * 99 + [row("straight", 12.0, "unsafe")]  # one step beyond the 10 ms max
    rows += [row("curved", 2.5)] * 100
    summary = loop_summary(rows)
    straight, curved = summary["roads"]["straight"], summary["roads"]["curved"]
    assert straight["median_ms"] == 1.0 and straight["max_ms"] == 12.0 and straight["status"] == {"ok": 0.99,
                                                                                                    "unsafe": 0.01}
    assert straight["targets_ms"]["max_ms"] == LOOP_TARGETS["straight"][2] and not straight["within_targets"]
    assert "max_ms" not in curved["targets_ms"] and curved["within_targets"]  # 2.5 ms median, p99 within 8
    with pytest.raises(ValueError, match="no planner step"):
        loop_summary([])
