from react_mpc.bench.latency import assessment_latency, planner_latency


def test_latency_benchmark_reports_every_backend_with_ratios():
    assert {r["participants"] for r in assessment_latency(counts=(1, 8), repeats=3)} == {1, 8}
    rows = planner_latency(counts=(2,), repeats=3)
    assert [r["name"] for r in rows] == ["plan rti+hpipm", "plan rti+osqp", "plan ipopt"]
    for row in rows:  # (fallbacks depend on the machine's load: reported, not asserted)
        assert row["median_ms"] > 0 and row["p99_ms"] >= row["median_ms"] and "fallbacks" in row
    ipopt = rows[-1]["median_ms"]
    assert all(r["ipopt_over_this"] == ipopt / r["median_ms"] for r in rows)  # the ratio is of this run
