"""Make the CommonRoad scenarios shipped with react-mpc, with commonroad-io itself.

    python scenarios/commonroad/make_scenarios.py [--out FOLDER]

writes, with ``CommonRoadFileWriter`` (CommonRoad XML, format 2020a, time step 0.1 s):

* ``ZAM_ReactCurvedCutIn-1_1_T-1.xml`` — a two-lane road (3.5 m lanes) that runs straight
  for 60 m, bends left on a 300 m radius for 200 m and runs straight again for 140 m. The ego
  starts in the right lane at 25 m/s; a car 60 m ahead in its lane drives at a steady 20 m/s,
  and a car starting 10 m ahead in the left lane at 27 m/s changes into the ego's lane on the
  curve (t = 2.5 … 5 s) while braking at 3 m/s² to 21 m/s (t = 3 … 5 s). Goal: the right
  lane's last lanelet (103) at 15 … 30 m/s within 14 s.
* ``ZAM_ReactStoppedCar-1_1_T-1.xml`` — a straight two-lane road of 300 m. A broken-down car
  (a static obstacle, ``parkedVehicle``) stands in the right lane 110 m ahead of the ego, which
  starts at 20 m/s; a car in the left lane comes up from 35 m behind at 25 m/s and passes the
  ego about when it reaches the broken-down car. Goal: either lane's last lanelet (103 or
  203) within 25 s.

Everything is made from closed-form geometry (straight lines and circular arcs, a cosine
lane-change profile, piecewise-constant accelerations), so the files are reproducible with
only numpy and commonroad-io; the obstacles' orientation, speed and acceleration are the
derivatives of their recorded positions. Coordinates: metres, the road starting at the
origin along +x; orientations counter-clockwise from x; obstacle positions are the centres
of their rectangles. CommonRoad stamps each file with the date it was written, so two runs
on different days differ in that attribute only (the script runs itself with
PYTHONHASHSEED=0: CommonRoad writes the scenario tags in the order of a set).
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import numpy as np
from commonroad.common.common_lanelet import LaneletType, LineMarking, RoadUser
from commonroad.common.file_writer import CommonRoadFileWriter, OverwriteExistingFile
from commonroad.common.util import FileFormat, Interval
from commonroad.geometry.obstacle_shapes.rect_obstacle_shape import RectObstacleShape
from commonroad.planning.goal import GoalRegion
from commonroad.planning.planning_problem import PlanningProblem, PlanningProblemSet
from commonroad.prediction.prediction import TrajectoryPrediction
from commonroad.scenario.lanelet import Lanelet, LaneletNetwork
from commonroad.scenario.obstacle import DynamicObstacle, ObstacleType, StaticObstacle
from commonroad.scenario.scenario import Scenario, ScenarioID, Tag
from commonroad.scenario.state import CustomState, InitialState
from commonroad.scenario.trajectory import Trajectory

DT = 0.1  # [s], the planner's step
LANE_WIDTH = 3.5  # [m]
SPACING = 2.0  # [m] between the vertices of a lanelet
CAR = (4.5, 1.8)  # length, width [m]
AUTHOR = "react-mpc contributors"
AFFILIATION = "react-mpc (Apache-2.0)"


class CentreLine:
    """A road's centre line of straight and circular pieces ``(length [m], curvature [1/m])``
    from the origin along +x; ``pose(s, d)`` is the point d to the left of arc length s."""

    def __init__(self, pieces):
        self.pieces = [(float(length), float(kappa)) for length, kappa in pieces]
        starts, poses = [0.0], [(0.0, 0.0, 0.0)]
        for length, kappa in self.pieces:
            poses.append(self._along(*poses[-1], kappa, length))
            starts.append(starts[-1] + length)
        self.starts, self.poses = starts, poses
        self.length = starts[-1]

    @staticmethod
    def _along(x, y, h, kappa, u):
        if abs(kappa) < 1e-12:
            return x + u * math.cos(h), y + u * math.sin(h), h
        return (x + (math.sin(h + kappa * u) - math.sin(h)) / kappa,
                y - (math.cos(h + kappa * u) - math.cos(h)) / kappa, h + kappa * u)

    def pose(self, s: float, d: float = 0.0) -> tuple[float, float, float]:
        """(x, y, heading) at arc length s (beyond the ends: along the end tangents), offset d."""
        i = max(0, min(len(self.pieces) - 1, int(np.searchsorted(self.starts, s, side="right")) - 1))
        length, kappa = self.pieces[i]
        u = s - self.starts[i]
        inside = min(max(u, 0.0), length)
        x, y, h = self._along(*self.poses[i], kappa, inside)
        x, y = x + (u - inside) * math.cos(h), y + (u - inside) * math.sin(h)
        return x - d * math.sin(h), y + d * math.cos(h), h


def lanelet(road: CentreLine, lanelet_id: int, s_from: float, s_to: float, d: float, *, left: LineMarking,
            right: LineMarking, **relations) -> Lanelet:
    """The lanelet of the lane centred d to the left of the centre line, from s_from to s_to."""
    count = max(2, math.ceil((s_to - s_from) / SPACING) + 1)
    stations = np.linspace(s_from, s_to, count)

    def line(offset):
        return np.array([road.pose(s, offset)[:2] for s in stations])

    return Lanelet(line(d + LANE_WIDTH / 2), line(d), line(d - LANE_WIDTH / 2), lanelet_id,
                   line_marking_left_vertices=left, line_marking_right_vertices=right,
                   lanelet_type={LaneletType.HIGHWAY}, user_one_way={RoadUser.VEHICLE}, **relations)


def two_lane_network(road: CentreLine, sections: list[float]) -> LaneletNetwork:
    """Right lane (centred on the centre line) 101, 102, …; left lane 201, 202, …, one
    lanelet per section [sections[i], sections[i + 1]]; dashed between the lanes, solid edges."""
    network = LaneletNetwork()
    count = len(sections) - 1
    for i in range(count):
        right_id, left_id = 101 + i, 201 + i
        chain = dict(predecessor=[right_id - 1] if i else None, successor=[right_id + 1] if i + 1 < count else None)
        network.add_lanelet(lanelet(road, right_id, sections[i], sections[i + 1], 0.0, left=LineMarking.DASHED,
                                    right=LineMarking.SOLID, adjacent_left=left_id,
                                    adjacent_left_same_direction=True, **chain))
        chain = dict(predecessor=[left_id - 1] if i else None, successor=[left_id + 1] if i + 1 < count else None)
        network.add_lanelet(lanelet(road, left_id, sections[i], sections[i + 1], LANE_WIDTH, left=LineMarking.SOLID,
                                    right=LineMarking.DASHED, adjacent_right=right_id,
                                    adjacent_right_same_direction=True, **chain))
    return network


def station(t: float, s0: float, v0: float, phases=()) -> float:
    """Arc length at time t from s0 at speed v0 under ``phases`` (t_from, t_to, acceleration)."""
    s, v, now = s0, v0, 0.0
    for t_from, t_to, accel in phases:
        if t <= t_from:
            break
        s, now = s + v * (t_from - now), t_from
        span = min(t, t_to) - t_from
        s, v, now = s + v * span + 0.5 * accel * span**2, v + accel * span, t_from + span
    return s + v * (t - now)


def lateral(t: float, d0: float, d1: float = None, t_from: float = 0.0, t_to: float = 0.0) -> float:
    """Offset at time t: d0, moving to d1 between t_from and t_to on a half cosine."""
    if d1 is None or t <= t_from:
        return d0
    u = min(1.0, (t - t_from) / (t_to - t_from))
    return d0 + (d1 - d0) * 0.5 * (1.0 - math.cos(math.pi * u))


def car(road: CentreLine, obstacle_id: int, steps: int, s_of_t, d_of_t) -> DynamicObstacle:
    """A car driving (s(t), d(t)) along the road for ``steps`` time steps after step 0; its
    orientation, speed and acceleration (and its initial yaw rate) are the derivatives of its
    positions."""
    eps = 1e-3

    def point(t):
        x, y, _ = road.pose(s_of_t(t), d_of_t(t))
        return np.array([x, y])

    def state(k):
        t = k * DT
        velocity = (point(t + eps) - point(t - eps)) / (2 * eps)
        speed = float(np.hypot(*velocity))
        ahead = float(np.hypot(*(point(t + 2 * eps) - point(t)))) / (2 * eps)
        behind = float(np.hypot(*(point(t) - point(t - 2 * eps)))) / (2 * eps)
        # rounded here to the file's 4 decimals (the writer truncates: 19.99999… would read 19.9999)
        return dict(position=np.round(point(t), 4) + 0.0, orientation=round(math.atan2(velocity[1], velocity[0]), 4),
                    velocity=round(speed, 4), acceleration=round((ahead - behind) / (2 * eps), 4) + 0.0, time_step=k)

    def heading(t):
        velocity = (point(t + eps) - point(t - eps)) / (2 * eps)
        return math.atan2(velocity[1], velocity[0])

    yaw_rate = round(math.remainder(heading(eps) - heading(-eps), 2 * math.pi) / (2 * eps), 4) + 0.0
    initial = InitialState(**state(0), yaw_rate=yaw_rate, slip_angle=0.0)
    trajectory = Trajectory(1, [CustomState(**state(k)) for k in range(1, steps + 1)])
    shape = RectObstacleShape(length=CAR[0], width=CAR[1])
    return DynamicObstacle(obstacle_id, ObstacleType.CAR, shape, initial, TrajectoryPrediction(trajectory, shape))


def ego_problem(road: CentreLine, network: LaneletNetwork, s0: float, speed: float, goal_lanelets: list[int],
                goal_steps: int, goal_speed: tuple[float, float] | None = None) -> PlanningProblemSet:
    x, y, heading = road.pose(s0)
    initial = InitialState(position=np.array([x, y]), orientation=heading, velocity=speed, acceleration=0.0,
                           yaw_rate=0.0, slip_angle=0.0, time_step=0)
    states, lanelets = [], {}
    for target in goal_lanelets:  # one goal state per lanelet: any of them reached is the goal
        fields = dict(time_step=Interval(0, goal_steps), position=network.find_lanelet_by_id(target).polygon)
        if goal_speed is not None:
            fields["velocity"] = Interval(*goal_speed)
        lanelets[len(states)] = [target]
        states.append(CustomState(**fields))
    return PlanningProblemSet([PlanningProblem(1, initial, GoalRegion(states, lanelets))])


def curved_cut_in() -> tuple[Scenario, PlanningProblemSet, set]:
    road = CentreLine([(60.0, 0.0), (200.0, 1 / 300.0), (140.0, 0.0)])
    scenario = Scenario(DT, ScenarioID(country_id="ZAM", map_name="ReactCurvedCutIn", map_id=1, configuration_id=1,
                                       obstacle_behavior="T", prediction_id=1))
    network = two_lane_network(road, [0.0, 60.0, 260.0, 400.0])
    scenario.add_objects(network)
    steps = 150
    scenario.add_objects(car(road, 1001, steps, lambda t: station(t, 70.0, 20.0), lambda t: 0.0))
    scenario.add_objects(car(road, 1002, steps, lambda t: station(t, 20.0, 27.0, [(3.0, 5.0, -3.0)]),
                             lambda t: lateral(t, LANE_WIDTH, 0.0, 2.5, 5.0)))
    problems = ego_problem(road, network, 10.0, 25.0, [103], 140, (15.0, 30.0))
    return scenario, problems, {Tag.HIGHWAY, Tag.MULTI_LANE, Tag.TWO_LANE, Tag.CUT_IN, Tag.SIMULATED}


def stopped_car() -> tuple[Scenario, PlanningProblemSet, set]:
    road = CentreLine([(300.0, 0.0)])
    scenario = Scenario(DT, ScenarioID(country_id="ZAM", map_name="ReactStoppedCar", map_id=1, configuration_id=1,
                                       obstacle_behavior="T", prediction_id=1))
    network = two_lane_network(road, [0.0, 100.0, 200.0, 300.0])
    scenario.add_objects(network)
    x, y, heading = road.pose(120.0)
    broken_down = StaticObstacle(2001, ObstacleType.PARKED_VEHICLE, RectObstacleShape(length=CAR[0], width=CAR[1]),
                                 InitialState(position=np.array([x, y]), orientation=heading, velocity=0.0,
                                              acceleration=0.0, yaw_rate=0.0, slip_angle=0.0, time_step=0))
    scenario.add_objects(broken_down)
    scenario.add_objects(car(road, 1001, 260, lambda t: station(t, -25.0, 25.0), lambda t: LANE_WIDTH))
    problems = ego_problem(road, network, 10.0, 20.0, [103, 203], 250)
    return scenario, problems, {Tag.RURAL, Tag.MULTI_LANE, Tag.TWO_LANE, Tag.LANE_CHANGE, Tag.SIMULATED}


SCENARIOS = (curved_cut_in, stopped_car)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Write the CommonRoad scenarios shipped with react-mpc.")
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent,
                        help="folder to write them to (default: beside this script)")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    source = f"generated by scenarios/commonroad/make_scenarios.py with commonroad-io {version('commonroad-io')}"
    for make in SCENARIOS:
        scenario, problems, tags = make()
        path = args.out / f"{scenario.scenario_id}.xml"
        writer = CommonRoadFileWriter(scenario, problems, author=AUTHOR, affiliation=AFFILIATION, source=source,
                                      tags=tags, file_format=FileFormat.XML)
        writer.write_to_file(str(path), OverwriteExistingFile.ALWAYS, check_validity=True)
        print(f"{path} ({path.stat().st_size / 1024:.0f} KB)")
    return 0


if __name__ == "__main__":
    if os.environ.get("PYTHONHASHSEED") != "0":  # CommonRoad writes the tags in set order: fix the hash seed
        raise SystemExit(subprocess.run([sys.executable, __file__, *sys.argv[1:]],
                                        env={**os.environ, "PYTHONHASHSEED": "0"}).returncode)
    raise SystemExit(main())
