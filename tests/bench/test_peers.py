"""``bench latency --peers``: the peers solve the reference scene, and what they report
has the shape the docs describe. Structure and sanity only: no figure is asserted."""

from __future__ import annotations

import json

import numpy as np
import pytest

from react_mpc.bench import peers
from react_mpc.bench.__main__ import main

STEPS = 30  # enough for every controller to brake down behind the car (the benchmark runs 51)


@pytest.fixture(scope="module")
def result():
    ocp = peers.ReferenceOCP()
    controllers = [peers.ProjectPeer("rti"), peers.IpoptPeer(ocp), peers.RTIPeer(ocp)]
    return peers.peers_latency(steps=STEPS, peers=controllers)


def test_every_controller_solves_the_same_scene(result):
    rows = {r["name"]: r for r in result["controllers"]}
    assert set(rows) == {"project rti+hpipm", "casadi+ipopt", "plain rti"}
    for name, row in rows.items():
        assert row["steps"] == STEPS
        assert row["failures"] == 0, (name, row["statuses"])  # no fallback, every peer solve succeeded
        assert row["min_gap_m"] > 0.0, name  # braked behind the car, never into it
        assert abs(row["final_state"]["y"]) < 0.5, name  # stayed in the lane
    # The two CasADi peers solve one NLP: one loop, up to the RTI's one iteration a step.
    ipopt, rti = rows["casadi+ipopt"]["final_state"], rows["plain rti"]["final_state"]
    assert abs(ipopt["x"] - rti["x"]) < 0.5 and abs(ipopt["speed"] - rti["speed"]) < 0.3
    # The project's planner has its own cost on the same scene: it brakes the same way.
    project = rows["project rti+hpipm"]["final_state"]
    assert abs(project["speed"] - ipopt["speed"]) < 2.0 and abs(project["x"] - ipopt["x"]) < 6.0


def test_the_report_has_the_ratios_and_the_solver_part(result):
    rows = {r["name"]: r for r in result["controllers"]}
    for row in rows.values():
        assert row["median_ms"] > 0 and row["p99_ms"] >= row["median_ms"]
        assert row["over_project"] == pytest.approx(row["median_ms"] / rows["project rti+hpipm"]["median_ms"])
    assert "solver" in rows["plain rti"] and "solver" in rows["project rti+hpipm"]
    assert "solver" not in rows["casadi+ipopt"]  # IPOPT's call is all solver: no part to compare
    assert set(result["ratios"]) >= {"project_solver_over_plain_rti", "casadi+ipopt_over_project"}
    assert result["do_mpc_missing"] is None  # not asked for here
    json.dumps(result)  # --json prints it as it is


def test_the_reference_ocp_keeps_the_vehicle_limits():
    ocp = peers.ReferenceOCP()
    x_low, x_high, u_low, u_high = ocp.box()
    v = ocp.vehicle
    assert (x_low[4], x_high[4], x_high[5], u_high[0], u_high[1]) == (-v.max_brake, v.max_accel, v.max_steer,
                                                                       v.max_jerk, v.max_steer_rate)
    assert x_high[1] == pytest.approx(0.5 * 3.5 - 0.5 * v.width)  # the ego body inside its lane


def test_do_mpc_solves_it_too():
    pytest.importorskip("do_mpc")
    ocp = peers.ReferenceOCP()
    result = peers.peers_latency(steps=10, peers=[peers.ProjectPeer("rti"), peers.IpoptPeer(ocp), peers.DoMPCPeer(ocp)])
    rows = {r["name"]: r for r in result["controllers"]}
    assert rows["do-mpc"]["failures"] == 0 and rows["do-mpc"]["min_gap_m"] > 0
    a, b = rows["do-mpc"]["final_state"], rows["casadi+ipopt"]["final_state"]  # one NLP, two IPOPT front ends
    assert np.allclose([a["x"], a["speed"]], [b["x"], b["speed"]], atol=0.1)
    assert "do-mpc_over_project" in result["ratios"]


def test_without_do_mpc_its_row_says_how_to_install_it(monkeypatch):
    import builtins

    real = builtins.__import__

    def no_do_mpc(name, *args, **kwargs):
        if name.startswith("do_mpc"):
            raise ImportError("No module named 'do_mpc'")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_do_mpc)
    controllers, missing = peers.make_peers()
    assert "do-mpc" not in [c.name for c in controllers]
    assert "pip install" in missing and "peers" in missing


def test_the_command_prints_json(monkeypatch, capsys):
    monkeypatch.setattr(peers, "make_peers", lambda do_mpc=True: (
        [peers.ProjectPeer("rti"), peers.RTIPeer(peers.ReferenceOCP())], "do-mpc is not installed: hint"))
    monkeypatch.setattr(peers, "STEPS", 3)
    original = peers.peers_latency
    monkeypatch.setattr(peers, "peers_latency", lambda progress=None: original(steps=3, progress=progress))
    assert main(["latency", "--peers", "--json", "--quiet"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["peers"]["do_mpc_missing"].startswith("do-mpc is not installed")
    assert [r["name"] for r in out["peers"]["controllers"]] == ["project rti+hpipm", "plain rti"]
