"""``python -m react_mpc.bench {latency, calibration, sweep, fuzz, warnings, commonroad, report}``: see ``--help``
of each."""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import sqlite3
import sys
from pathlib import Path

from .._cli import Parser, Progress, add_verbose, add_version, configure_logging, fail, guard_pipe
from .._files import safe_stem
from .latency import (LOOP_SEARCH, LOOP_VARIATIONS, PARTS, ROADS, assessment_latency, closed_loop_latency,
                      codegen_latency, deadline_study, planner_latency)


def _add_ngsim_and_jobs(command) -> None:
    command.add_argument("--ngsim", type=Path, default=None,
                         help="folder of NGSIM I-80 chain CSV files (default: the chains shipped in the package)")
    command.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes (default: all cores)")


def _seed(text: str) -> int:
    """``--seed``: an integer in [0, 2**63 - 1], the range the results database stores —
    checked as the flags are read, before any work (a larger one failed after the sweep)."""
    from .sweep import MAX_SEED

    try:
        value = int(text)
    except ValueError:  # not a number, or more digits than int() reads
        value = None
    if value is None or not 0 <= value <= MAX_SEED:
        shown = text if len(text) <= 40 else text[:39] + "…"
        raise argparse.ArgumentTypeError(f"must be an integer from 0 to {MAX_SEED} (2**63 - 1), got {shown!r}")
    return value


def _ngsim_and_jobs(parser, args) -> Path:
    """The NGSIM folder the command reads (checked), after checking ``--jobs``."""
    from .calibration import ngsim_folder

    if args.jobs < 1:
        fail(parser, f"--jobs must be >= 1, got {args.jobs}")
    folder = ngsim_folder(args.ngsim)
    if not (folder.is_dir() and any(folder.glob("*.csv"))):
        fail(parser, f"--ngsim {folder}: no folder of .csv chain files")
    return folder


@guard_pipe
def main(argv: list[str] | None = None, prog: str = "python -m react_mpc.bench") -> int:
    parser = Parser(prog=prog, description="Benchmarks of REACT and its planner: latency, "
                                     "calibration, controller sweeps, fuzzing and reports.")
    add_version(parser)
    common = Parser(add_help=False)
    add_verbose(common)
    add_version(common)
    sub = parser.add_subparsers(dest="command", required=True)
    latency = sub.add_parser("latency", parents=[common],
                          help="median / p99 / max wall time of one assessment and one planner step")
    latency.add_argument("--json", action="store_true", help="print a machine-readable result")
    latency.add_argument("--repeats", type=int, default=2000, help="timed assessments per case (default 2000)")
    latency.add_argument("--plan-repeats", type=int, default=200,
                         help="timed planner steps per case for rti+hpipm, a tenth for OSQP and IPOPT (default 200)")
    latency.add_argument("--deadline", type=float, default=0.05,
                         help="the deadline study's wall-clock deadline per step [s] (default 0.05; 0 skips the study)")
    latency.add_argument("--load", type=int, default=2,
                         help="busy processes competing with the deadline study (default 2)")
    latency.add_argument("--road", choices=ROADS, default="straight",
                         help="the scenes' road: straight (default) or curved (three lanes round a 300 m-radius curve)")
    latency.add_argument("--codegen", action="store_true",
                         help="instead: the planner step on CasADi's virtual machine against generated C code, "
                              "interleaved, on both roads, and the construction times (builds what the cache lacks "
                              "first: minutes with an empty cache)")
    latency.add_argument("--loop-variations", type=int, default=LOOP_VARIATIONS,
                         help="the closed loop: hazardous variations of each family besides its nominal scenario "
                              f"(default {LOOP_VARIATIONS}; -1 skips the closed loop)")
    latency.add_argument("--seed", type=_seed, default=0, help="the closed loop's variations' seed (default 0)")
    latency.add_argument("--quiet", action="store_true", help="no progress display")
    latency.add_argument("--peers", action="store_true",
                         help="instead: the reference OCP of issue 27 solved by CasADi+IPOPT, a plain RTI (OSQP) and "
                              "do-mpc (the 'peers' extra) beside the project's planner, their closed loops interleaved")
    calib = sub.add_parser("calibration", parents=[common],
                        help="REACT's free parameters against labelled hazards and real traffic")
    _add_ngsim_and_jobs(calib)
    calib.add_argument("--grid", action="append", default=[], metavar="FIELD=V1,V2",
                       help="search these values of a risk parameter (repeatable; default: the built-in grid)")
    calib.add_argument("--scenarios", default=None, help="comma-separated shipped scenarios (default: all)")
    calib.add_argument("--top", type=int, default=15, help="candidates printed, best first (default 15)")
    calib.add_argument("--json", action="store_true", help="print every candidate, machine-readable")
    calib.add_argument("--quiet", action="store_true", help="no progress display")
    calib.add_argument("--held-out", action="store_true",
                       help="calibrate on the warnings study's calibration split only (family variations and NGSIM "
                            "views), leaving its test split unseen")
    run = sub.add_parser("sweep", parents=[common],
                      help="controllers × scenario families × variations into a results database")
    run.add_argument("--controllers", default="react,aeb,human",
                     help="comma-separated: registered names (react, react-ipopt, react-osqp, react-lane, no-risk, "
                          "drf, cruise, acc, aeb, human, human-mirror) or module:attribute (default react,aeb,human)")
    run.add_argument("--scenarios", "--families", dest="scenarios", default="all",
                     help="comma-separated shipped scenario names, scenario files and folders of them, or 'all' "
                          "(default: every shipped scenario); each is a family of variations")
    run.add_argument("--variations", type=int, default=None, help="per family (default: each family's own)")
    run.add_argument("--seed", type=_seed, default=0, help="seed of the families' variations (default 0)")
    run.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes (default: all cores)")
    run.add_argument("--time-limit", type=float, default=120.0, help="per run [s] (default 120)")
    run.add_argument("--db", type=Path, default=Path("results/bench.sqlite"), help="results database")
    run.add_argument("--out", type=Path, default=Path("results"), help="folder for the report's plots")
    run.add_argument("--retry-failed", action="store_true",
                     help="run again the runs stored as error, timeout or crashed (default: keep them)")
    run.add_argument("--scheduler", default=None,
                     help="a Dask scheduler address: run on that cluster (needs the 'dask' extra)")
    run.add_argument("--quiet", action="store_true", help="no progress display")
    fz = sub.add_parser("fuzz", parents=[common],
                     help="random valid scenes, injected solver faults and mutated scenario files")
    fz.add_argument("--steps", type=int, default=3000, help="planner steps in all (default 3000; docs/robustness.md: 100000)")
    fz.add_argument("--seed", type=_seed, default=0, help="seed of the random scenes (default 0)")
    fz.add_argument("--backend", default="rti", choices=("rti", "ipopt"))
    fz.add_argument("--qp-solver", default="hpipm", choices=("hpipm", "osqp"), help="the rti backend's QP solver")
    fz.add_argument("--loop-steps", type=int, default=5, help="closed-loop steps after each isolated one (default 5)")
    fz.add_argument("--fault-scenes", type=int, default=50, help="scenes per injected fault (default 50; 0 skips)")
    fz.add_argument("--mutations", type=int, default=1000, help="mutated scenario files (default 1000; 0 skips)")
    fz.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes (default: all cores)")
    fz.add_argument("--json", action="store_true", help="print the whole tally, machine-readable")
    fz.add_argument("--quiet", action="store_true", help="no progress lines")
    warn = sub.add_parser("warnings", parents=[common],
                          help="REACT, TTC, THW, RSS and DRF as monitors: warning / false-alarm curves")
    warn.add_argument("--db", type=Path, default=Path("results/bench.sqlite"), help="results database (resumable)")
    warn.add_argument("--risk", default="default", help="REACT's risk parameter set (default, paper, ...)")
    warn.add_argument("--variations", type=int, default=10, help="variations per scenario family (default 10)")
    warn.add_argument("--split", default="test", choices=("test", "calibration", "all"),
                      help="the episodes the tables and curves report (default: the held-out test split)")
    _add_ngsim_and_jobs(warn)
    warn.add_argument("--out", type=Path, default=Path("results"), help="folder for the curves' plot")
    warn.add_argument("--json", action="store_true", help="print the whole summary, machine-readable")
    warn.add_argument("--quiet", action="store_true", help="no progress display")
    cr = sub.add_parser("commonroad", parents=[common],
                        help="the planner on the CommonRoad files others published (needs the commonroad extra)")
    cr.add_argument("files", nargs="*", type=Path,
                    help="CommonRoad files (.xml, .xml.gz) or folders of them (default: the shipped published suite)")
    cr.add_argument("--db", type=Path, default=Path("results/bench.sqlite"), help="results database (resumable)")
    cr.add_argument("--json", action="store_true", help="print every row and the summary, machine-readable")
    cr.add_argument("--quiet", action="store_true", help="no progress display")
    rep = sub.add_parser("report", parents=[common],
                      help="summary of a results database")
    rep.add_argument("--db", type=Path, default=Path("results/bench.sqlite"), help="results database")
    rep.add_argument("--json", action="store_true", help="print the summary, machine-readable")
    rep.add_argument("--csv", type=Path, help="also export every row to this CSV file")
    rep.add_argument("--out", type=Path, default=Path("results"), help="folder for plots")
    args = parser.parse_args(argv)
    configure_logging(args.verbose)
    if args.command == "calibration":
        return _calibration(args, parser)
    if args.command == "sweep":
        return _sweep(args, parser)
    if args.command == "report":
        return _report(args, parser)
    if args.command == "fuzz":
        return _fuzz(args, parser)
    if args.command == "warnings":
        return _warnings(args, parser)
    if args.command == "commonroad":
        return _commonroad(args, parser)
    for flag, value in (("--repeats", args.repeats), ("--plan-repeats", args.plan_repeats)):
        if value < 1:
            fail(parser, f"{flag} must be >= 1, got {value}")
    if not -1 <= args.loop_variations <= LOOP_SEARCH:
        fail(parser, f"--loop-variations must lie in [-1, {LOOP_SEARCH}], got {args.loop_variations}")
    for flag, value in (("--deadline", args.deadline), ("--load", args.load)):
        if not value >= 0:  # also NaN
            fail(parser, f"{flag} must be >= 0, got {value}")

    if args.peers:
        return _peers(args)
    if args.codegen:
        return _codegen(args, parser)
    with Progress("latency", unit="cases", quiet=args.quiet) as progress:
        progress.note("assessment")
        rows = assessment_latency(repeats=args.repeats, road=args.road)
        plans = planner_latency(repeats=args.plan_repeats, progress=progress, road=args.road)
        study = None
        if args.deadline > 0:
            progress.note(f"deadline study: {1e3 * args.deadline:g} ms deadline, {args.load} busy process(es)")
            study = deadline_study(args.deadline, args.load)
        loop = None
        if args.loop_variations >= 0:
            progress.note(f"closed loop: every family's nominal scenario and {args.loop_variations} hazardous "
                          "variation(s), the CommonRoad scenarios")
            loop = closed_loop_latency(args.loop_variations, args.seed, progress=progress)
    if args.json:
        machine = {"python": platform.python_version(), "machine": platform.machine(), "cpus": os.cpu_count()}
        json.dump({"machine": machine, "results": rows + plans, "deadline_study": study, "closed_loop": loop},
                  sys.stdout, indent=2)
        print()
        return 0
    print(f"{'case':<10}{'agents':>7}{'cells':>7}{'median ms':>11}{'p99 ms':>9}{'max ms':>9}{'µs/(agent·cell)':>17}")
    for row in rows:
        print(f"{row['name']:<10}{row['participants']:>7}{row['cells']:>7}{row['median_ms']:>11.3f}"
              f"{row['p99_ms']:>9.3f}{row['max_ms']:>9.3f}{row['us_per_participant_cell']:>17.4f}")
    print()
    shares = "".join(f"{part[:6]:>8}" for part in PARTS)
    print(f"{'planner step':<14}{'agents':>7}{'median ms':>10}{'p99 ms':>8}{'max ms':>8}{'IPOPT/this':>11}"
          f"{'fallback':>9}{'levels':>7}{'start s':>8}   share of the step:{shares}")
    for row in plans:
        print(f"{row['name'][5:]:<14}{row['participants']:>7}{row['median_ms']:>10.2f}{row['p99_ms']:>8.2f}"
              f"{row['max_ms']:>8.2f}{row['ipopt_over_this']:>11.1f}{row['fallbacks']:>9}{row['levels']:>7}"
              f"{row['startup_s']:>8.2f}{'':>21}" + "".join(f"{row['shares'][p]:>8.0%}" for p in PARTS))
    if study is not None:
        print()
        print(f"deadline study ({study['scenario']}, {study['deadline_ms']:g} ms deadline, {study['load_processes']} "
              f"busy processes on {study['cpus']} cores): {study['steps']} steps, {study['deadline_misses']} missed, "
              f"longest run of fallbacks {study['longest_fallback_run']}, step median {study['step_ms']['median_ms']:.1f}"
              f" ms, max {study['step_ms']['max_ms']:.1f} ms, collision: {'yes' if study['collision'] else 'no'}")
    if loop is not None:
        _print_loop(loop)
    return 0


def _peers(args) -> int:
    """``latency --peers``: the side-by-side comparison of :mod:`react_mpc.bench.peers`."""
    from .peers import peers_latency, print_peers

    with Progress("peers", unit="steps", quiet=args.quiet or args.json) as progress:
        progress.note("building the controllers (the project's planners, CasADi+IPOPT, the plain RTI, do-mpc)")
        result = peers_latency(progress=progress)
    if args.json:
        machine = {"python": platform.python_version(), "machine": platform.machine(), "cpus": os.cpu_count()}
        json.dump({"machine": machine, "peers": result}, sys.stdout, indent=2)
        print()
        return 0
    print_peers(result)
    return 0


def _codegen(args, parser) -> int:
    from ..ocp import codegen

    if codegen.compiler() is None:
        fail(parser, "--codegen: no C compiler found (gcc or cc on the PATH, or $CC)")
    with Progress("latency --codegen", unit="cases", quiet=args.quiet) as progress:
        progress.note(f"constructions (cache {codegen.cache_dir()})")
        result = codegen_latency(repeats=args.plan_repeats, progress=progress)
    if args.json:
        machine = {"python": platform.python_version(), "machine": platform.machine(), "cpus": os.cpu_count()}
        json.dump({"machine": machine, **result}, sys.stdout, indent=2)
        print()
        return 0
    print(f"cache {codegen.cache_dir()}, flags {' '.join(codegen.FLAGS)}, load average "
          f"{' / '.join(f'{x:.2f}' for x in result['load_average'])} on {os.cpu_count()} cores")
    for c in result["constructions"]:
        print(f"construction codegen={c['mode']:<6} {c['construct_s']:8.2f} s (of which generated code "
              f"{c['codegen_s']:.3f} s; import {c['import_s']:.2f} s): "
              f"{c['compiled']} libraries compiled, {c['loaded']} loaded, {c['generated']} of {c['problems']} "
              f"problems on generated code")
    print()
    print(f"{'road':<9}{'agents':>7}{'VM median':>10}{'p99':>8}{'gen median':>11}{'p99':>8}{'ratio':>7}"
          f"{'p99 ratio':>10}{'lin VM':>8}{'lin gen':>8}{'ratio':>7}{'identical':>10}")
    for r in result["rows"]:
        vm, gen = r["vm"], r["generated"]
        print(f"{r['road']:<9}{r['participants']:>7}{vm['median_ms']:>10.2f}{vm['p99_ms']:>8.2f}{gen['median_ms']:>11.2f}"
              f"{gen['p99_ms']:>8.2f}{r['median_ratio']:>7.2f}{r['p99_ratio']:>10.2f}{vm['linearisation_ms']:>8.2f}"
              f"{gen['linearisation_ms']:>8.2f}{r['linearisation_ratio']:>7.2f}{'yes' if r['identical'] else 'NO':>10}")
    return 0


def _print_loop(loop: dict) -> None:
    def shares(mapping: dict, top: int = 3) -> str:
        return ", ".join(f"{k} {v:.0%}" for k, v in list(mapping.items())[:top])

    print()
    print("closed loop, every planner step (step wall time, the planner's own clock):")
    print(f"{'road':<11}{'family':<24}{'steps':>6}{'median ms':>10}{'p99 ms':>8}{'max ms':>8}{'solves':>7}"
          "   status; mode")
    for row in loop["families"]:
        print(f"{row['road']:<11}{row['family'][:23]:<24}{row['steps']:>6}{row['median_ms']:>10.2f}"
              f"{row['p99_ms']:>8.2f}{row['max_ms']:>8.2f}{row['mean_solves']:>7.2f}   "
              f"{shares(row['status'], 2)}; {shares(row['mode'])}")
    print()
    print(f"{'road type':<14}{'steps':>6}{'median ms':>10}{'p99 ms':>8}{'max ms':>8}   target (median/p99/max)")
    for road, row in [*loop["roads"].items(), ("all", loop["overall"])]:
        targets = row.get("targets_ms")
        target = "" if targets is None else " / ".join(f"{targets[k]:g}" if k in targets else "—"
                                                        for k in ("median_ms", "p99_ms", "max_ms"))
        verdict = "" if targets is None else ("  met" if row["within_targets"] else "  missed")
        print(f"{road:<14}{row['steps']:>6}{row['median_ms']:>10.2f}{row['p99_ms']:>8.2f}{row['max_ms']:>8.2f}   "
              f"{target}{verdict}")
    if loop.get("commonroad_skipped"):
        print(f"CommonRoad scenarios skipped: {loop['commonroad_skipped']}")
    print()
    print(f"the {len(loop['slowest'])} slowest steps:")
    for r in loop["slowest"]:
        parts = " ".join(f"{k[:5]} {v:.1f}" for k, v in r["timing_ms"].items())
        print(f"  {r['step_ms']:6.1f} ms  {r['family']} ({r['case']}) t={r['t']:g} s: {r['status']}, {r['mode']}, "
              f"level {r['level']}, {r['solves']} solve(s), {r['iterations']} it.; {parts}; {r['detail'][:70]}")


def _sweep(args, parser) -> int:
    from ..sim import list_scenarios
    from ..sim.scenario import ScenarioError
    from .families import MAX_VARIATIONS
    from .sweep import DatabaseBusy, make_controller, plan_cases, sweep

    controllers = [c.strip() for c in args.controllers.split(",") if c.strip()]
    if not controllers:
        fail(parser, f"--controllers: no controller in {args.controllers!r}")
    for name in controllers:
        try:
            make_controller(name)
        except ValueError as error:
            fail(parser, f"--controllers: {error}")
    items = list_scenarios() if args.scenarios == "all" else [f.strip() for f in args.scenarios.split(",") if f.strip()]
    if not items:
        fail(parser, f"--scenarios: no scenario in {args.scenarios!r}")
    if args.variations is not None and not 1 <= args.variations <= MAX_VARIATIONS:
        fail(parser, f"--variations must be in [1, {MAX_VARIATIONS}], got {args.variations}")
    if args.jobs < 1:
        fail(parser, f"--jobs must be >= 1, got {args.jobs}")
    if not args.time_limit > 0:  # also NaN
        fail(parser, f"--time-limit must be > 0 seconds, got {args.time_limit}")
    if args.db.exists() and not args.db.is_file():
        fail(parser, f"--db {args.db}: is not a file")
    _check_folder(parser, "--out", args.out)
    try:
        cases = plan_cases(controllers, items, args.variations, args.seed)
    except (ScenarioError, ValueError) as error:
        fail(parser, f"--scenarios: {error}")
    try:
        with Progress("sweep", unit="runs", quiet=args.quiet) as progress:
            counts = sweep(cases, args.db, jobs=args.jobs, time_limit=args.time_limit, scheduler=args.scheduler,
                           retry_failed=args.retry_failed, progress=progress)
    except sqlite3.DatabaseError as error:
        fail(parser, f"--db {args.db}: not a results database ({error})")
    except (ValueError, DatabaseBusy) as error:
        fail(parser, str(error))
    except (OSError, TimeoutError) as error:  # a Dask scheduler that cannot be reached
        fail(parser, f"--scheduler {args.scheduler}: {type(error).__name__}: {str(error).splitlines()[0]}")
    print(f"{len(cases)} runs: " + ", ".join(f"{k} {v}" for k, v in counts.items()) + f"; database {args.db}")
    return _report(argparse.Namespace(db=args.db, json=False, csv=None, out=args.out), parser)


def _fuzz(args, parser) -> int:
    from .fuzz import campaign

    for flag, value in (("--steps", args.steps), ("--jobs", args.jobs)):
        if value < 1:
            fail(parser, f"{flag} must be >= 1, got {value}")
    for flag, value in (("--loop-steps", args.loop_steps), ("--fault-scenes", args.fault_scenes),
                        ("--mutations", args.mutations)):
        if value < 0:
            fail(parser, f"{flag} must be >= 0, got {value}")

    def progress(what: str) -> None:
        if not args.quiet:
            print(f"[fuzz] {what}", file=sys.stderr, flush=True)

    result = campaign(args.steps, args.mutations, args.fault_scenes, seed=args.seed,
                      solver=(args.backend, args.qp_solver), jobs=args.jobs, loop_steps=args.loop_steps,
                      progress=progress)
    if args.json:
        json.dump(result, sys.stdout, indent=2, default=str)
        print()
    else:
        t = result["planner"]
        print(f"planner: {t['steps']} steps ({args.backend}/{args.qp_solver}, seed {args.seed}) in "
              f"{result['planner_wall_s']:.0f} s; statuses " + ", ".join(f"{k} {v}" for k, v in sorted(t["statuses"].items())))
        print(f"  exceptions {sum(t['exceptions'].values())}, non-finite {t['non_finite']}, "
              f"limit violations of ok plans {sum(t['ok_violations'].values())} {t['ok_violations'] or ''}, "
              f"of other plans {sum(t['fallback_violations'].values())} {t['fallback_violations'] or ''}, "
              f"ok plans overlapping a prediction {t['ok_overlaps']}; closed loops ended off the road {t['left_road']}")
        for road, r in t.get("roads", {}).items():
            print(f"  {road:<8} {r['steps']} steps: exceptions {sum(r['exceptions'].values())}, non-finite "
                  f"{r['non_finite']}, limit violations {sum(r['ok_violations'].values())} (ok) "
                  f"{sum(r['fallback_violations'].values())} (other), ok overlaps {r['ok_overlaps']}; solver_failed "
                  f"{100 * r['solver_failure_rate']:.1f} %; statuses "
                  + ", ".join(f"{k} {v}" for k, v in sorted(r["statuses"].items())))
        for fault, f in result["faults"].items():
            print(f"fault {fault:<8} {f['steps']} steps: statuses " + ", ".join(
                f"{k} {v}" for k, v in sorted(f["statuses"].items())) + f"; defects {f['defects']}")
        if result["scenario_files"]:
            print("scenario files: " + ", ".join(f"{k} {v}" for k, v in sorted(result["scenario_files"].items())))
        print(f"defects: {result['defects']}")
        for example in t["examples"][:5]:
            print(f"  e.g. {example}")
    return 0 if result["defects"] == 0 else 1


def _commonroad(args, parser) -> int:
    from ..adapters.commonroad.reading import _INSTALL, _require

    try:
        _require()
    except ImportError:
        fail(parser, _INSTALL)
    from .commonroad import run_suite, suite, summary, table
    if not args.verbose:  # commonroad-io's notices of files in older formats (mapped on reading) need -v
        logging.getLogger("commonroad").setLevel(logging.ERROR)

    if args.db.exists() and not args.db.is_file():
        fail(parser, f"--db {args.db}: is not a file")
    try:
        files = suite(args.files)
    except ValueError as error:
        fail(parser, str(error))
    if not files:
        fail(parser, f"no CommonRoad files (.xml, .xml.gz) in {', '.join(map(str, args.files))}")
    try:
        with Progress("commonroad", unit="files", quiet=args.quiet or args.json) as progress:
            rows, ran = run_suite(files, args.db, progress=progress)
    except sqlite3.DatabaseError as error:
        fail(parser, f"--db {args.db}: not a results database ({error})")
    result = summary(rows)
    if args.json:
        json.dump({"summary": result, "rows": rows, "ran": ran}, sys.stdout, indent=2, default=float)
        print()
        return 0
    print(f"{result['files']} files ({ran} run now, {result['files'] - ran} from {args.db}): {result['driven']} driven, "
          f"{result['refused']} refused, {result['errors']} errors; goal reached in {result['goal_reached']}, "
          f"{result['collisions']} collisions ({result['rear_ended']} a recorded obstacle running into the ego from "
          f"behind), {result['off_road_time']:.1f} s off the road")
    print()
    print("\n".join(table(rows)))
    return 0


def _warnings(args, parser) -> int:
    from ..resources import parameter_set
    from .families import MAX_VARIATIONS
    from .warning_study import MODELS, episode_names, load_episodes, plot_curves, study, summary

    try:
        parameter_set("risk.toml", args.risk)
    except (KeyError, ValueError) as error:
        fail(parser, f"--risk {args.risk}: {error}")
    if not 0 <= args.variations <= MAX_VARIATIONS:
        fail(parser, f"--variations must be in [0, {MAX_VARIATIONS}], got {args.variations}")
    _ngsim_and_jobs(parser, args)
    if args.db.exists() and not args.db.is_file():
        fail(parser, f"--db {args.db}: is not a file")
    _check_folder(parser, "--out", args.out)
    try:
        with Progress("warnings", unit="episodes", quiet=args.quiet or args.json) as progress:
            counts = study(args.db, risk_set=args.risk, variations=args.variations, ngsim=args.ngsim,
                           jobs=args.jobs, progress=progress)
        rows = load_episodes(args.db, args.risk, ngsim=args.ngsim, names=episode_names(args.variations, args.ngsim))
    except sqlite3.DatabaseError as error:
        fail(parser, f"--db {args.db}: not a results database ({error})")
    except ValueError as error:  # a chain file that is not one
        fail(parser, str(error))
    result = {**summary(rows, None if args.split == "all" else args.split), "risk_set": args.risk}
    plot = plot_curves(result, args.out / (safe_stem(f"warnings-{args.risk}-{args.split}") + ".png"))
    if args.json:
        json.dump({**result, "counts": counts, "plot": str(plot)}, sys.stdout, indent=2, default=float)
        print()
        return 0
    e = result["episodes"]
    print(f"{counts['episodes']} episodes ({counts['scored']} scored now, {counts['skipped']} from {args.db}); "
          f"split {args.split}: {e['hazard']} hazards, {e['normal']} normal-driving runs, "
          f"{result['real_hours']:.2f} h of real traffic in {e['real']} NGSIM views; REACT set {args.risk!r}")
    print()
    print("each model at its own level 1 (level 2 in the last two columns):")
    print(f"{'model':<7}{'in time':>9}{'early':>7}{'missed':>8}{'median delay':>14}{'FA events/h':>13}"
          f"{'normal FA':>11}{'L1 steps/h':>12}{'L2 steps/h':>12}{'L2 events/h':>13}")
    for model, n in result["native"].items():
        delay = "—" if n["median_delay"] is None else f"{n['median_delay']:.2f} s"
        print(f"{model:<7}{n['in_time']:>4}/{n['hazards']:<4}{n['early']:>7}{n['missed']:>8}{delay:>14}"
              f"{n['real_events_per_hour']:>13.1f}{n['normal_false_alarms']:>6}/{n['normal']:<4}"
              f"{n['level1_steps_per_hour']:>12.0f}{n['level2_steps_per_hour']:>12.0f}{n['level2_events_per_hour']:>13.1f}")
    print()
    budgets = list(next(iter(result["in_time_at"].values())))
    print("share of hazards warned in time at a false-alarm budget (events per hour of real driving; the best "
          "threshold of each model):")
    print(f"{'model':<7}" + "".join(f"{'≤ ' + b + '/h':>12}" for b in budgets))
    for model in MODELS:
        print(f"{model:<7}" + "".join(f"{result['in_time_at'][model][b]:>12.0%}" for b in budgets))
    if result["nhtsa"]:
        print()
        print("NHTSA FCW criterion: TTC to the lead at each model's first warning (required in brackets):")
        for scenario, checks in result["nhtsa"].items():
            cells = []
            for model in MODELS:
                c = checks[model]
                cells.append(f"{model} " + ("none" if c["ttc"] is None else
                                            f"{c['ttc']:.1f} s {'ok' if c['pass'] else 'LATE'}"))
            print(f"  {scenario} (≥ {checks['required_ttc']} s): " + ", ".join(cells))
    print(f"\nplot: {plot}")
    return 0


def _check_folder(parser, flag: str, folder: Path) -> None:
    """An output folder must be a folder, or creatable: checked before the work, not after."""
    if folder.exists() and not folder.is_dir():
        fail(parser, f"{flag} {folder}: exists and is not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        fail(parser, f"{flag} {folder}: cannot create the folder ({error.strerror or error})")


def _report(args, parser) -> int:
    from .report import export_csv, plot, quality_table, report, table

    if not args.db.is_file():
        fail(parser, f"--db {args.db}: no such results database")
    try:
        summary = report(args.db)
    except sqlite3.DatabaseError as error:
        fail(parser, f"--db {args.db}: not a results database ({error})")
    except ValueError as error:
        fail(parser, f"--db {args.db}: {error}")
    if args.csv is not None and args.csv.is_dir():
        fail(parser, f"--csv {args.csv}: is a folder, give a file name")
    _check_folder(parser, "--out", args.out)
    if args.csv:
        print(f"every row written to {export_csv(args.db, args.csv)}", file=sys.stderr)
    if args.json:
        json.dump(summary, sys.stdout, indent=2)
        print()
        return 0
    print(table(summary))
    print()
    print(quality_table(summary))
    if summary:
        print("plots: " + ", ".join(str(p) for p in plot(summary, args.out)))
    return 0


def _calibration(args, parser) -> int:
    from .calibration import calibration, parse_grid

    try:
        grid = parse_grid(args.grid) if args.grid else None
    except ValueError as error:
        fail(parser, str(error))
    scenarios = [n.strip() for n in args.scenarios.split(",") if n.strip()] if args.scenarios else None
    ngsim = _ngsim_and_jobs(parser, args)
    if args.top < 1:
        fail(parser, f"--top must be >= 1, got {args.top}")
    try:
        with Progress("calibration", unit="candidates", quiet=args.quiet or args.json) as progress:
            rows = calibration(ngsim, grid, jobs=args.jobs, scenarios=scenarios, progress=progress,
                               held_out=args.held_out)
    except ValueError as error:  # an unknown scenario, an unreadable chain file
        fail(parser, str(error))
    if args.json:
        json.dump(rows, sys.stdout, indent=2)
        print()
        return 0
    # held out: 100-odd family variations, too many for one column each; their counts remain
    names = [] if args.held_out else list(rows[0]["result"]["episodes"])
    keys = tuple(grid) if grid else ("reference_fraction", "beta", "ahead_min", "preview_time")
    print("REACT as a monitor: Δt_wf = t_w − t_f [s] per hazardous scenario, FA = false alarm, miss = no warning")
    labels = {"reference_fraction": "kappa", "ahead_min": "ahead", "preview_time": "prev"}
    header = " ".join(f"{labels.get(k, k)[:6]:>6}" for k in keys)
    print(f"{'set':>8} {header} {'FA':>3} {'miss':>4} {'late':>4} "
          f"{'NGSIM':>8}  " + " ".join(f"{n[:9]:>9}" for n in names))
    for row in rows[:args.top] + [r for r in rows[args.top:] if r["name"]]:
        r = row["result"]
        params = {k: row["changes"].get(k) for k in keys}
        values = " ".join("     -" if v is None else f"{v:>6g}" for v in params.values())
        cells = " ".join(f"{str(r['episodes'][n]):>9}" for n in names)
        print(f"{row['name'] or '':>8} {values} {r['false_alarms']:>3} {r['misses']:>4} {r['late']:>4} "
              f"{r['ngsim_warned']:>3} / {r['ngsim_chains']:<3} {cells}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
