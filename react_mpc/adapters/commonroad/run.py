"""The closed loop: the planner driving a planning problem among the recorded obstacles."""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..._repr import num as _num, plural as _plural, summary as _summary
from ...planner import Planner
from ...scene import Road
from ...sim.geometry import corners
from ...vehicle.plant import Plant
from .driver import SENSOR_RANGE, VEHICLE_TYPE, CommonRoadDriver, _goal_end, initial_ego
from .reading import _require, load


@dataclass(frozen=True)
class CommonRoadRun:
    """One closed-loop run of a planning problem. ``time_steps`` (T,) and ``states`` (T, 4):
    x, y, heading, speed of the ego's centre of gravity at each (row 0 the initial state);
    ``steering`` (T,) the steering angle in force at each; ``controls`` (T − 1, 2) the
    acceleration and steering applied over each step; ``plans`` the planner's plans."""

    scenario_id: str
    scenario_version: str
    planning_problem_id: int
    dt: float
    time_steps: np.ndarray
    states: np.ndarray
    steering: np.ndarray
    controls: np.ndarray
    plans: tuple
    route: tuple[int, ...]
    road: Road
    desired_speed: float  # at the first plan (DesiredSpeed: it follows the route's limits and the goal)
    goal_reached: bool
    goal_time_step: int | None
    collision: int | None  # the obstacle id hit
    collision_time_step: int | None
    min_gap: float  # smallest distance between the ego's body and an obstacle's occupancy [m] (inf: none)
    end_time_step: int  # the end of the goal's time interval (the last time step the run may reach)
    ego_size: tuple[float, float]
    wheelbase: float
    lr: float
    computation_time: float  # the planner's time over the run [s]
    has_goal: bool = True  # False: the planning problem has no goal state (the ego drove the route)
    left_out: tuple[int, ...] = ()  # obstacles left out as the ego's own recording
    desired_speeds: tuple[float, ...] = ()  # the desired speed of each plan [m/s]
    rear_ended: bool = False  # the collision: the obstacle ran into the ego from behind (a replay does not react)

    @property
    def steps(self) -> int:
        return len(self.time_steps) - 1

    @property
    def mean_speed(self) -> float:
        return float(np.mean(self.states[:, 3]))

    @property
    def levels(self) -> tuple[int, ...]:
        """The REACT warning level of each plan."""
        return tuple(int(plan.level) for plan in self.plans)

    @_summary
    def __repr__(self) -> str:
        goal = f"goal reached at time step {self.goal_time_step}" if self.goal_reached else \
            "goal not reached" if self.has_goal else "no goal state (drove the route)"
        hit = "no collision" if self.collision is None else \
            f"collision with obstacle {self.collision} at time step {self.collision_time_step}" + \
            (" (from behind)" if self.rear_ended else "")
        return (f"CommonRoadRun({self.scenario_id!r}, planning problem {self.planning_problem_id}, "
                f"{_plural(self.steps, 'step')} × {_num(self.dt, 'g')} s,\n  {goal}, {hit}, min gap "
                f"{_num(self.min_gap, '.2f')} m, mean speed {_num(self.mean_speed, '.1f')} m/s, levels "
                f"{_level_changes(self.levels)})")


def _level_changes(levels: Sequence[int]) -> str:
    """"0→1→0": the levels with repeats removed."""
    changes = [level for i, level in enumerate(levels) if i == 0 or level != levels[i - 1]]
    shown = "→".join(str(level) for level in changes[:16])
    return (shown + f"→… ({len(changes) - 16} more)" if len(changes) > 16 else shown) or "none"


def _planning_problem(problems, planning_problem_id: int | None):
    found = problems.planning_problem_dict
    if planning_problem_id is not None:
        if planning_problem_id not in found:
            raise ValueError(f"planning_problem_id {planning_problem_id!r}: not in the file (it has "
                             f"{sorted(found) or 'none'})")
        return found[planning_problem_id]
    if len(found) != 1:
        raise ValueError(f"the file has {len(found)} planning problems {sorted(found)}: choose one with "
                         "planning_problem_id" if found else "the file has no planning problem")
    return next(iter(found.values()))


#: A rear-end's contact lies within this depth of the ego's rear bumper [m].
REAR_CONTACT_DEPTH = 1.0


def _from_behind(track, time_step: int, state, length: float, width: float) -> bool:
    """Whether an obstacle that overlaps the ego at ``time_step`` ran into it from behind:
    its front within :data:`REAR_CONTACT_DEPTH` past the ego's rear bumper, its centre within
    the ego's width, heading within 45° of the ego's and faster — a rear-end, which a recorded
    obstacle that does not react inflicts on an ego slower than the recording's (a side-swipe,
    as when the ego changes lanes into a car, is not one)."""
    x, y, heading, speed, _, _, other_length, _ = track.row(time_step)
    c, s = math.cos(state[2]), math.sin(state[2])
    ahead, aside = c * (x - state[0]) + s * (y - state[1]), -s * (x - state[0]) + c * (y - state[1])
    front = ahead + other_length / 2  # of the obstacle, in the ego's frame
    return bool(front < -length / 2 + REAR_CONTACT_DEPTH and abs(aside) < width / 2
                and abs(math.remainder(heading - state[2], 2 * math.pi)) < math.pi / 4 and speed > state[3])


def _ks_state(time_step: int, state, steering: float, lr: float, wheelbase: float):
    """CommonRoad's KS state of the bicycle's (x, y, heading, speed) at its centre of gravity
    with ``steering`` in force: the position as it is, the rear axle's speed v·cos β."""
    from commonroad.scenario.state import KSState

    beta = math.atan(lr / wheelbase * math.tan(steering))
    return KSState(time_step=int(time_step), position=np.array([float(state[0]), float(state[1])]),
                   steering_angle=float(steering), velocity=float(state[3] * math.cos(beta)),
                   orientation=float(math.remainder(float(state[2]), 2 * math.pi)))


def run_scenario(source, planner: Planner | None = None, *, planning_problem_id: int | None = None,
                 desired_speed: float | None = None, max_steps: int | None = None, vehicle_type=VEHICLE_TYPE,
                 sensor_range: float = SENSOR_RANGE,
                 progress: Callable[[int, int], None] | None = None) -> CommonRoadRun:
    """Drive a planning problem of ``source`` (a CommonRoad file, or ``(scenario,
    planning_problem_set)``) with ``planner`` (default ``Planner()``) in closed loop: the
    ego a kinematic bicycle in sub-steps no longer than the planner's step under the plan's
    first control (a plan at each of the planner's instants: package docstring, **Time**),
    the obstacles on their recorded trajectories. Ends when the
    goal is reached, at a collision (exact overlap of the ego's rectangle and an obstacle's
    occupancy), at the end of the goal's time interval or after ``max_steps`` steps."""
    _require()
    import shapely

    scenario, problems = load(source) if isinstance(source, (str, Path)) else source
    problem = _planning_problem(problems, planning_problem_id)
    planner = Planner() if planner is None else planner
    driver = CommonRoadDriver(planner, scenario, problem, desired_speed=desired_speed, sensor_range=sensor_range,
                              vehicle_type=vehicle_type)
    driver.reset()
    ego = initial_ego(problem, planner, vehicle_type)
    traffic, stride, dt = driver.traffic, driver.stride, driver.traffic.dt
    vehicle = planner.vehicle
    if max_steps is not None and (isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer))
                                  or max_steps < 1):
        raise ValueError(f"max_steps must be a whole number >= 1, got {max_steps!r}")
    first = int(problem.initial_state.time_step)
    end = _goal_end(problem, traffic)
    last = end if max_steps is None else min(end, first + int(max_steps))
    total = max(last - first, 0)

    def ks_state(k: int, state, steering: float):
        return _ks_state(k, state, steering, vehicle.lr, vehicle.wheelbase)

    def check(k: int, state) -> tuple[int | None, float]:
        box = shapely.Polygon(corners(state[0], state[1], state[2], ego.length, ego.width))
        hit, gap = None, math.inf
        for obstacle_id, shape in traffic.occupancies(k):
            distance = float(box.distance(shape))
            if hit is None and box.intersects(shape):
                hit, distance = obstacle_id, 0.0
            gap = min(gap, distance)
        return hit, gap

    state = np.array([ego.x, ego.y, ego.heading, ego.speed])
    applied = np.array([ego.acceleration, 0.0])
    # the ego moves in sub-steps no longer than the planner's step, and is planned for at the
    # first sub-step at or after each of the planner's instants (package docstring, **Time**)
    substeps = max(1, math.ceil(dt / planner.parameters.dt - 1e-9))
    plant = Plant(vehicle, dt / substeps, applied)
    times, states, steering, controls, plans, desired = [first], [state], [0.0], [], [], []
    hit, min_gap = check(first, state)
    reached = bool(problem.goal.is_reached(ks_state(first, state, 0.0)))
    goal_step = first if reached else None
    hit_step = first if hit is not None else None
    computing = 0.0
    k, instant = first, 0
    while k < last and hit is None and not reached:
        for j in range(substeps):
            elapsed = (k - first) + j / substeps  # in the scenario's time steps
            if elapsed >= instant * stride - 1e-9:
                instant = math.floor(elapsed / stride + 1e-9) + 1
                now = dataclasses.replace(ego, x=float(state[0]), y=float(state[1]), heading=float(state[2]),
                                          speed=float(state[3]), acceleration=float(applied[0]),
                                          steering=float(applied[1]))
                started = time.perf_counter()
                wanted = driver.act(now, first + elapsed)
                computing += time.perf_counter() - started
                plans.append(driver.last_plan)
                desired.append(driver.desired_speed)
                # held until the next plan: the rate limits reach over the planner's step
                plant.command(wanted, hold=planner.parameters.dt)
            applied = plant.applied
            state = plant.step(state)
        k += 1
        times.append(k)
        states.append(state)
        steering.append(float(applied[1]))
        controls.append(applied.tolist())
        hit, gap = check(k, state)
        min_gap = min(min_gap, gap)
        hit_step = k if hit is not None else None
        if problem.goal.is_reached(ks_state(k, state, applied[1])):
            reached, goal_step = True, k
        if progress is not None:
            progress(k - first, total)
    length, width = ego.length, ego.width
    return CommonRoadRun(scenario_id=str(scenario.scenario_id),
                         scenario_version=str(getattr(scenario.scenario_id, "scenario_version", None) or "2020a"),
                         planning_problem_id=int(problem.planning_problem_id),
                         dt=dt, time_steps=np.array(times), states=np.array(states), steering=np.array(steering),
                         controls=np.array(controls).reshape(-1, 2), plans=tuple(plans), route=driver.route,
                         road=driver.road, goal_reached=reached,
                         desired_speed=desired[0] if desired else driver.desired_speed,
                         goal_time_step=goal_step, collision=hit, collision_time_step=hit_step, min_gap=min_gap,
                         end_time_step=end, ego_size=(length, width), wheelbase=vehicle.wheelbase, lr=vehicle.lr,
                         computation_time=computing, has_goal=bool(problem.goal.state_list),
                         left_out=driver.left_out, desired_speeds=tuple(desired),
                         rear_ended=hit is not None and _from_behind(
                             next(t for t in traffic.tracks if t.obstacle_id == hit), hit_step, state, ego.length,
                             ego.width))
