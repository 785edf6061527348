"""``python -m react_mpc.adapters.sumo``: the REACT planner and SUMO's Krauss driver on a
generated highway, side by side."""

from __future__ import annotations

from ..._cli import Parser, Progress, add_version, fail, guard_pipe
from .runner import run, table


@guard_pipe
def main(argv: list[str] | None = None) -> int:
    parser = Parser(prog="python -m react_mpc.adapters.sumo",
                    description="The REACT planner and SUMO's Krauss driver as the ego of a generated SUMO "
                                "highway with SUMO's own traffic: collisions, emergency braking, mean speed.")
    add_version(parser)
    parser.add_argument("--seconds", type=float, default=120.0, help="seconds each ego drives (default 120)")
    parser.add_argument("--seed", type=int, default=1, help="SUMO's seed: the traffic (default 1)")
    parser.add_argument("--lanes", type=int, default=3, help="lanes of the highway, 1 to 6 (default 3)")
    parser.add_argument("--traffic", type=float, default=3600.0,
                        help="SUMO's vehicles an hour entering the highway (default 3600)")
    parser.add_argument("--speed", type=float, default=30.0, help="the ego's desired speed [m/s] (default 30)")
    parser.add_argument("--quiet", action="store_true", help="no progress display")
    args = parser.parse_args(argv)
    if not 0.1 <= args.seconds <= 3600.0:
        fail(parser, f"--seconds must lie in [0.1, 3600], got {args.seconds:g}")
    if not 1 <= args.lanes <= 6:
        fail(parser, f"--lanes must lie in [1, 6], got {args.lanes}")
    if not 1.0 <= args.traffic <= 20_000.0:
        fail(parser, f"--traffic must lie in [1, 20000] vehicles an hour, got {args.traffic:g}")
    if not 1.0 <= args.speed <= 40.0:
        fail(parser, f"--speed must lie in [1, 40] m/s, got {args.speed:g}")
    try:
        import traci  # noqa: F401 - libsumo needs it too
    except ImportError:
        fail(parser, 'needs the sumo extra: pip install "react-mpc[sumo]"')
    results = []
    for ego in ("react", "krauss"):
        with Progress(f"sumo: {ego}", quiet=args.quiet) as progress:
            try:
                results.append(run(args.seconds, args.seed, ego, lanes=args.lanes, traffic=args.traffic,
                                   desired_speed=args.speed, progress=progress))
            except (ValueError, RuntimeError) as error:
                fail(parser, str(error))
    first = results[0]
    print(f"{first['version']} via {first['api']}: a straight {args.lanes}-lane highway of "
          f"{first['length'] / 1000:g} km, {args.traffic:g} vehicles/h of SUMO's traffic (seed {args.seed})")
    print(f"the ego enters at t = {first['begin']:.1f} s wanting {args.speed:g} m/s, driven by REACT, then by "
          "SUMO's Krauss model\n")
    for line in table(results):
        print(line)
    statuses = first["statuses"]
    print("REACT plans: " + ", ".join(f"{count} {status}" for status, count in
                                      sorted(statuses.items(), key=lambda item: (-item[1], item[0]))))
    return 0
