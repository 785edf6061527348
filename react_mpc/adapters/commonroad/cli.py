"""``python -m react_mpc.adapters.commonroad``: run a planning problem, print the outcome,
write the solution file."""

from __future__ import annotations

import logging
import math
from pathlib import Path

from ..._cli import guard_pipe
from ..._files import safe_stem
from ..._repr import plural as _plural
from .driver import VEHICLE_TYPE, _vehicle_type
from .reading import _INSTALL, _require, load, published_scenarios, shipped_scenarios
from .run import CommonRoadRun, _level_changes, run_scenario
from .solution import COST_FUNCTION, solution_of, write_solution

DEFAULT_SCENARIO = "ZAM_ReactCurvedCutIn-1_1_T-1"


def _speeds(speeds) -> str:
    low, high = min(speeds), max(speeds)
    return f"{low:.1f}" if round(low, 1) == round(high, 1) else f"{low:.1f}–{high:.1f}"


def _report(run: CommonRoadRun, path: Path | None, benchmark_id: str | None) -> list[str]:
    """The runner's lines: the road, then one line per outcome."""
    road = run.road
    widths = " / ".join(f"{w:.2f}" for w in sorted({round(lane.width, 2) for lane in road.lanes}))
    shape = "straight" if road.is_straight else f"curved (radius down to {1 / road.max_curvature():.0f} m)"
    statuses: dict[str, int] = {}
    for plan in run.plans:
        statuses[plan.status] = statuses.get(plan.status, 0) + 1
    plans = ", ".join(f"{n} {status}" for status, n in sorted(statuses.items(), key=lambda item: -item[1]))
    first = int(run.time_steps[0])
    if run.goal_reached:
        goal = f"yes, at time step {run.goal_time_step} ({(run.goal_time_step - first) * run.dt:.1f} s)"
    elif not run.has_goal:
        goal = f"— (no goal state: drove the route to time step {int(run.time_steps[-1])})"
    else:
        goal = f"no (by time step {int(run.time_steps[-1])}; the goal's time interval ends at {run.end_time_step})"
    lines = [
        f"{run.scenario_id}, planning problem {run.planning_problem_id}: route {' → '.join(map(str, run.route))}, "
        f"{_plural(len(road.lanes), 'lane')} of {widths} m, {shape}",
        f"steps: {run.steps} × {run.dt:g} s = {run.steps * run.dt:.1f} s, {_plural(len(run.plans), 'plan')} "
        f"({plans or 'none'})",
        "collisions: " + ("none" if run.collision is None else
                          f"obstacle {run.collision} at time step {run.collision_time_step}"
                          + (" (it ran into the ego from behind: recorded obstacles do not react)"
                             if run.rear_ended else "")),
        f"goal reached: {goal}",
        "min gap: " + ("— (no obstacle)" if not math.isfinite(run.min_gap) else f"{run.min_gap:.2f} m"),
        f"mean speed: {run.mean_speed:.1f} m/s (desired {_speeds(run.desired_speeds or (run.desired_speed,))} m/s)",
        f"REACT levels seen: {', '.join(map(str, sorted(set(run.levels)))) or 'none'} "
        f"({_level_changes(run.levels)})",
    ]
    if run.left_out:
        lines.append(f"left out: obstacle{'s' if len(run.left_out) > 1 else ''} "
                     f"{', '.join(map(str, run.left_out))} (the ego's own recording: it covers the ego at the start)")
    if path is not None:
        lines.append(f"solution file written: {path} ({benchmark_id})")
    return lines


@guard_pipe
def main(argv: list[str] | None = None) -> int:
    from ..._cli import Parser, Progress, add_verbose, add_version, configure_logging, fail

    parser = Parser(prog="python -m react_mpc.adapters.commonroad",
                    description="The REACT planner as the ego of a CommonRoad planning problem, in closed loop with "
                                "the recorded obstacles; writes the ego's trajectory as a CommonRoad solution.")
    add_version(parser)
    add_verbose(parser)
    parser.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO,
                        help=f"a CommonRoad XML file, or a shipped scenario (see --list; default {DEFAULT_SCENARIO})")
    parser.add_argument("--list", action="store_true", help="list the shipped scenarios and exit")
    parser.add_argument("--out", type=Path, default=None, metavar="FILE",
                        help="the solution file (default solution_<benchmark id>.xml in the current folder)")
    parser.add_argument("--no-solution", action="store_true", help="write no solution file")
    parser.add_argument("--planning-problem", type=int, default=None, metavar="ID",
                        help="the planning problem's id (needed when the file holds several)")
    parser.add_argument("--vehicle-type", default=VEHICLE_TYPE, metavar="TYPE",
                        help=f"the solution's CommonRoad vehicle type (default {VEHICLE_TYPE})")
    parser.add_argument("--cost-function", default=COST_FUNCTION, metavar="ID",
                        help=f"the solution's cost function (default {COST_FUNCTION})")
    parser.add_argument("--max-steps", type=int, default=None, metavar="N", help="stop after this many time steps")
    parser.add_argument("--quiet", action="store_true", help="no progress display")
    args = parser.parse_args(argv)
    configure_logging(args.verbose)
    try:
        _require()
    except ImportError:
        fail(parser, _INSTALL)
    shipped = {**published_scenarios(), **shipped_scenarios()}
    if not args.verbose:  # commonroad-io's notices of files in older formats (mapped on reading) need -v
        logging.getLogger("commonroad").setLevel(logging.ERROR)
    if args.list:
        for name, path in shipped.items():
            print(f"{name:<32} {path}")
        return 0
    if args.max_steps is not None and args.max_steps < 1:
        fail(parser, f"--max-steps must be >= 1, got {args.max_steps}")
    source = shipped.get(args.scenario, Path(args.scenario))
    if not source.is_file():
        fail(parser, f"{args.scenario}: no such file, nor a shipped scenario (see --list)")
    try:
        _vehicle_type(args.vehicle_type)
        from commonroad.common.solution import CostFunction

        if args.cost_function not in CostFunction.__members__:
            raise ValueError(f"--cost-function must be one of {', '.join(CostFunction.__members__)}, "
                             f"got {args.cost_function!r}")
    except ValueError as error:
        fail(parser, str(error))
    if args.out is not None and args.out.is_dir():
        fail(parser, f"--out {args.out}: is a folder; give the solution file's path")
    try:
        scenario, problems = load(source)
    except ValueError as error:  # names the file
        fail(parser, str(error))
    try:
        with Progress(source.stem, quiet=args.quiet) as progress:
            run = run_scenario((scenario, problems), planning_problem_id=args.planning_problem,
                               max_steps=args.max_steps, vehicle_type=args.vehicle_type, progress=progress)
    except ValueError as error:
        fail(parser, f"{source}: {error}")
    path, benchmark = None, None
    if not args.no_solution:
        solution = solution_of(run, args.vehicle_type, args.cost_function)
        benchmark = solution.benchmark_id
        # CommonRoad's naming, from the file's benchmark id: user text, so made a safe file name
        path = args.out if args.out is not None else Path(safe_stem(f"solution_{benchmark}") + ".xml")
        try:
            write_solution(run, path, args.vehicle_type, args.cost_function)
        except OSError as error:
            fail(parser, f"--out {path}: cannot write ({error.strerror or error})")
    print("\n".join(_report(run, path, benchmark)))
    return 0
