"""A run as a CommonRoad solution: one KS trajectory, written with ``CommonRoadSolutionWriter``."""

from __future__ import annotations

from pathlib import Path

from ..._files import atomic_path
from .driver import VEHICLE_TYPE, _vehicle_type
from .reading import _require
from .run import CommonRoadRun, _ks_state

#: The solution's cost function by default.
COST_FUNCTION = "WX1"


def solution_of(run: CommonRoadRun, vehicle_type=VEHICLE_TYPE, cost_function: str = COST_FUNCTION):
    """The run as a CommonRoad ``Solution``: one KS trajectory (package docstring, **Solution**)."""
    _require()
    from datetime import datetime

    from commonroad.common.solution import CostFunction, PlanningProblemSolution, Solution, VehicleModel
    from commonroad.scenario.scenario import ScenarioID
    from commonroad.scenario.trajectory import Trajectory

    if not isinstance(run, CommonRoadRun):
        raise ValueError(f"run must be a CommonRoadRun, got {run!r}")
    try:
        cost = cost_function if isinstance(cost_function, CostFunction) else CostFunction[cost_function]
    except KeyError:
        raise ValueError(f"cost_function must be one of {', '.join(c.name for c in CostFunction)}, "
                         f"got {cost_function!r}") from None
    states = [_ks_state(k, state, delta, run.lr, run.wheelbase)
              for k, state, delta in zip(run.time_steps, run.states, run.steering)]
    trajectory = Trajectory(initial_time_step=int(run.time_steps[0]), state_list=states)
    solution = PlanningProblemSolution(run.planning_problem_id, VehicleModel.KS, _vehicle_type(vehicle_type), cost,
                                       trajectory)
    scenario_id = ScenarioID.from_benchmark_id(run.scenario_id, run.scenario_version)
    return Solution(scenario_id, [solution], date=datetime.now().replace(microsecond=0),
                    computation_time=run.computation_time if run.computation_time > 0 else None)


def write_solution(run: CommonRoadRun, path: str | Path, vehicle_type=VEHICLE_TYPE,
                   cost_function: str = COST_FUNCTION) -> Path:
    """Write the run's :func:`solution_of` to ``path`` (XML, ``CommonRoadSolutionWriter``),
    atomically: the file appears whole or not at all."""
    from commonroad.common.solution import CommonRoadSolutionWriter

    text = CommonRoadSolutionWriter(solution_of(run, vehicle_type, cost_function)).dump(pretty=True)
    path = Path(path)
    with atomic_path(path) as temporary:
        temporary.write_text(text, encoding="utf-8")
    return path
