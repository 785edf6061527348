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
