"""The generated highway (SUMO's network, built with netconvert) and SUMO's traffic on it."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np

from ... import _validate as check
from .session import binary

#: Edges of the generated highway are this long [m] (a route of several edges, as in a real network).
EDGE_LENGTH = 1000.0


def highway(folder, lanes: int = 3, length: float = 3000.0, lane_width: float = 3.5,
            speed_limit: float = 33.33) -> Path:
    """Write a straight highway heading east from (0, 0) — ``lanes`` lanes of ``lane_width``
    [m], ``length`` [m] in edges of :data:`EDGE_LENGTH`, limit ``speed_limit`` [m/s] — as
    ``highway.nod.xml`` and ``highway.edg.xml`` in ``folder`` and build ``highway.net.xml``
    with netconvert. Returns the network's path; its edges are ``e0``, ``e1``, ..."""
    import subprocess

    lanes = check.positive_int("lanes", lanes)
    if lanes > 6:
        raise ValueError(f"lanes must be at most 6 (the planner's max_lanes), got {lanes}")
    length = check.in_range("length", length, 100.0, 100_000.0)
    lane_width = check.in_range("lane_width", lane_width, 2.0, 6.0)
    speed_limit = check.in_range("speed_limit", speed_limit, 1.0, 70.0)
    folder = Path(folder)
    count = max(1, math.ceil(length / EDGE_LENGTH - 1e-9))
    xs = np.linspace(0.0, length, count + 1)
    nodes = "\n".join(f'    <node id="n{i}" x="{x:.3f}" y="0.0"/>' for i, x in enumerate(xs))
    edges = "\n".join(f'    <edge id="e{i}" from="n{i}" to="n{i + 1}" numLanes="{lanes}" speed="{speed_limit:.3f}" '
                      f'width="{lane_width:.3f}"/>' for i in range(count))
    (folder / "highway.nod.xml").write_text(f"<nodes>\n{nodes}\n</nodes>\n", encoding="utf-8")
    (folder / "highway.edg.xml").write_text(f"<edges>\n{edges}\n</edges>\n", encoding="utf-8")
    net = folder / "highway.net.xml"
    result = subprocess.run([binary("netconvert"), "--node-files", str(folder / "highway.nod.xml"),
                             "--edge-files", str(folder / "highway.edg.xml"), "--output-file", str(net),
                             "--no-turnarounds", "true", "--offset.disable-normalization", "true"],
                            capture_output=True, text=True)
    if result.returncode != 0 or not net.is_file():
        raise RuntimeError(f"netconvert failed: {result.stderr.strip() or result.stdout.strip()}")
    return net


#: SUMO's traffic on the generated highway: vehicle types (SUMO's attributes) and their shares.
TRAFFIC_TYPES = (
    ("car", 0.62, 'vClass="passenger" length="4.6" width="1.8" speedFactor="normc(1.05,0.1,0.8,1.3)"'),
    ("slow_car", 0.15, 'vClass="passenger" length="4.4" width="1.75" speedFactor="normc(0.8,0.05,0.65,0.95)"'),
    ("truck", 0.15, 'vClass="truck" length="12.0" width="2.5" maxSpeed="25.0" accel="1.0" decel="4.0" '
                    'speedFactor="normc(1.0,0.05,0.9,1.1)"'),
    ("coach", 0.03, 'vClass="coach" length="13.0" width="2.55" maxSpeed="27.8" accel="1.2" decel="4.0"'),
    ("motorcycle", 0.05, 'vClass="motorcycle" length="2.2" width="0.9" speedFactor="normc(1.1,0.1,0.9,1.4)"'),
)


def routes(folder, net_edges: Sequence[str], *, end: float, ego_depart: float, traffic: float = 3600.0,
           ego_speed: float = 30.0, ego_lane: int = 1, ego_size: tuple[float, float] = (4.5, 1.8)) -> Path:
    """Write ``highway.rou.xml``: SUMO's traffic (:data:`TRAFFIC_TYPES`, ``traffic`` vehicles
    an hour arriving at random on random lanes at their desired speeds, until ``end`` [s])
    and the ego ``"ego"`` (SUMO's default Krauss driver, wanting ``ego_speed``), departing at
    ``ego_depart`` [s] on lane ``ego_lane``, its body ``ego_size`` = (length, width) [m]."""
    traffic = check.in_range("traffic", traffic, 1.0, 20_000.0)
    end = check.positive("end", end)
    ego_depart = check.non_negative("ego_depart", ego_depart)
    ego_speed = check.in_range("ego_speed", ego_speed, 1.0, 40.0)
    ego_length = check.in_range("ego_size[0] (length)", ego_size[0], 0.5, 30.0)
    ego_width = check.in_range("ego_size[1] (width)", ego_size[1], 0.3, 5.0)
    if isinstance(ego_lane, bool) or not isinstance(ego_lane, int) or ego_lane < 0:
        raise ValueError(f"ego_lane must be a lane index >= 0, got {ego_lane!r}")
    if isinstance(net_edges, str) or not net_edges:
        raise ValueError(f"net_edges must be a non-empty sequence of edge ids, got {net_edges!r}")
    types = "\n".join(f'    <vType id="{name}" {attributes}/>' for name, _, attributes in TRAFFIC_TYPES)
    names = " ".join(name for name, _, _ in TRAFFIC_TYPES)
    shares = " ".join(f"{share:g}" for _, share, _ in TRAFFIC_TYPES)
    text = f"""<routes>
{types}
    <vTypeDistribution id="traffic" vTypes="{names}" probabilities="{shares}"/>
    <vType id="ego" vClass="passenger" length="{ego_length:g}" width="{ego_width:g}" maxSpeed="{ego_speed:g}"
           speedFactor="1" speedDev="0" color="1,0,0"/>
    <route id="highway" edges="{' '.join(net_edges)}"/>
    <flow id="traffic" type="traffic" route="highway" begin="0" end="{end:g}" period="exp({traffic / 3600.0:.6g})"
          departLane="random" departSpeed="desired" departPos="base"/>
    <vehicle id="ego" type="ego" route="highway" depart="{ego_depart:g}" departLane="{int(ego_lane)}"
             departSpeed="desired" departPos="base"/>
</routes>
"""
    path = Path(folder) / "highway.rou.xml"
    path.write_text(text, encoding="utf-8")
    return path
