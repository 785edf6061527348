"""``python -m react_mpc.demo <scenario>``: REACT and its planner in closed loop.

Runs a scenario of ``scenarios/`` (a name, or a path to a scenario file) with the
REACT planner, prints the timeline of warning changes and the run's metrics, and writes
figures to an output folder: the risk heat map at the first warning with the
participants and the planned trajectory, the trajectories in the plane, the speed
profiles with t_f and t_w, and the runtime-risk curve with the thresholds. ``--compare``
also runs the human driver without warning; ``--animate`` writes a GIF; ``--json``
prints the metrics as one JSON object. Works headless.
"""

from __future__ import annotations

import json
from pathlib import Path

from ._cli import Parser, Progress, add_verbose, add_version, configure_logging, fail, guard_pipe
from ._files import safe_stem
from .figures import write_animation, write_figures
from .risk.riskmap import SECTORS
from .sim import HumanDriver, ReactController, list_scenarios, load_scenario, metrics, simulate
from .sim.scenario import ScenarioError


def timeline(log, plans=None) -> list[str]:
    """One line per change of the warning level the controller acts on (the planner holds a
    level for a while after REACT lowers it; REACT's own level is then given beside it)."""
    lines, last = [], None
    for k, level in enumerate(log.level):
        own = None if plans is None or plans[k] is None else plans[k].assessment.level
        if (level, own) != last:
            who = "road" if log.dominant[k] < 0 else log.participant_ids[log.dominant[k]]
            react = "" if own is None or own == level else f" (REACT {own})"
            lines.append(f"  t = {log.time[k]:5.1f} s  level {level}{react:<10} d* = {SECTORS[log.direction[k]]:<2}  "
                         f"dominant: {who:<10} {log.message[k]}")
            last = (level, own)
    return lines


@guard_pipe
def main(argv: list[str] | None = None, prog: str = "python -m react_mpc.demo") -> int:
    parser = Parser(prog=prog, description="REACT and its planner in closed loop on a scenario: the "
                                     "warning timeline, the run's metrics, figures and logs.")
    add_version(parser)
    add_verbose(parser)
    parser.add_argument("scenario", nargs="?", default="intersection", help="a scenario name (see --list) or a file")
    parser.add_argument("--list", action="store_true", help="list the shipped scenarios and exit")
    parser.add_argument("--out", type=Path, default=Path("results"),
                        help="folder for figures and logs (default results/)")
    parser.add_argument("--compare", action="store_true", help="also run the human driver without warning")
    parser.add_argument("--animate", action="store_true", help="also write an animated GIF")
    parser.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    parser.add_argument("--no-figures", action="store_true", help="skip the figures (metrics only)")
    parser.add_argument("--quiet", action="store_true", help="no progress display")
    args = parser.parse_args(argv)
    configure_logging(args.verbose)
    if args.list:
        for name in list_scenarios():
            print(f"{name:<24} {load_scenario(name).description}")
        return 0
    try:
        scenario = load_scenario(args.scenario)
    except ScenarioError as error:
        fail(parser, str(error))
    # Checked before the simulation, which may take a minute, rather than when writing.
    if args.out.exists() and not args.out.is_dir():
        fail(parser, f"--out {args.out}: exists and is not a folder")
    created = not args.out.exists()
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        fail(parser, f"--out {args.out}: cannot create the folder ({error.strerror or error})")

    quiet = args.quiet or args.json
    runs = {}
    for name, controller in (("react", ReactController(vehicle=scenario.ego.vehicle)),
                             ("human", HumanDriver(scenario.ego.vehicle))):
        if name == "human" and not args.compare:
            continue
        try:
            with Progress(f"{scenario.name}: {name}", quiet=quiet) as progress:
                runs[name] = simulate(scenario, controller, progress=progress)
        except ValueError as error:  # input the planner refuses (a dt it cannot serve, an ego off its road)
            if created and not any(args.out.iterdir()):
                args.out.rmdir()  # refused before any output: leave no trace
            fail(parser, f"{args.scenario}: {error}")
    results = {name: metrics(scenario, run.log) for name, run in runs.items()}
    logs = [run.log.save(args.out / f"{safe_stem(scenario.name)}-{name}.npz") for name, run in runs.items()]
    figures = [] if args.no_figures else write_figures(runs, args.out)
    if args.animate:
        with Progress(f"{scenario.name}: animation", unit="frames", quiet=quiet) as progress:
            figures.append(write_animation(runs["react"], args.out, progress=progress))

    if args.json:
        out = dict(results["react"])
        if args.compare:
            out["compare"] = {name: m for name, m in results.items() if name != "react"}
        out["figures"] = [str(p) for p in figures]
        print(json.dumps(out))
        return 0
    print(f"{scenario.name}: {scenario.description}")
    for name, run in runs.items():
        m = results[name]
        print(f"\n[{name}] warning timeline (the level acted on; REACT's message):")
        print("\n".join(timeline(run.log, run.plans)))
        lead = "—" if m["lead_time"] is None else f"{m['lead_time']:+.1f} s"
        t_w = "none" if m["first_warning_time"] is None else f"{m['first_warning_time']:.1f} s"
        gap = "—" if m["min_gap"] is None else f"{m['min_gap']:.2f} m"
        print(f"[{name}] collision: {'yes, at %.1f m/s' % m['impact_speed'] if m['collision'] else 'no'};"
              f" first warning {t_w} (Δt_wf {lead}); min gap {gap}; peak deceleration"
              f" {m['peak_deceleration']:.1f} m/s²; false alarm {'yes' if m['false_alarm'] else 'no'};"
              f" miss {'yes' if m['miss'] else 'no'};"
              f" step latency median {m['latency_ms']['median']:.1f} ms, p99 {m['latency_ms']['p99']:.1f} ms")
        print(f"[{name}] driving: {m['level_changes']} level changes, {m['quick_reversals']} quick reversals of the"
              f" acceleration, RMS jerk {m['rms_jerk']:.1f} m/s³, {m['time_hard_braking']:.1f} s below -3 m/s²,"
              f" needless stop {m['needless_stop_time']:.1f} s, creep {m['creep']:.2f} m, braking for a threat"
              f" behind {m['rear_braking_time']:.1f} s, progress {m['progress']:.0%}")
    written = [p.name for p in figures + logs]
    print(f"\nwritten to {args.out}/: " + ", ".join(written))
    return 0

if __name__ == "__main__":
    raise SystemExit(main())
