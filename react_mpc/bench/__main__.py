"""``python -m react_mpc.bench latency [--json] [--repeats N]``."""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys

from .latency import assessment_latency, planner_latency


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m react_mpc.bench", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    latency = sub.add_parser("latency", help="median / p99 / max wall time of one assessment and one planner step")
    latency.add_argument("--json", action="store_true", help="print a machine-readable result")
    latency.add_argument("--repeats", type=int, default=2000, help="timed assessments per case (default 2000)")
    latency.add_argument("--plan-repeats", type=int, default=200,
                         help="timed planner steps per case for the real-time backend, a tenth for IPOPT (default 200)")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error(f"--repeats must be >= 1, got {args.repeats}")

    rows = assessment_latency(repeats=args.repeats)
    plans = planner_latency(repeats=args.plan_repeats)
    if args.json:
        machine = {"python": platform.python_version(), "machine": platform.machine(), "cpus": os.cpu_count()}
        json.dump({"machine": machine, "results": rows + plans}, sys.stdout, indent=2)
        print()
        return 0
    print(f"{'case':<10}{'agents':>7}{'cells':>7}{'median ms':>11}{'p99 ms':>9}{'max ms':>9}{'µs/(agent·cell)':>17}")
    for row in rows:
        print(f"{row['name']:<10}{row['participants']:>7}{row['cells']:>7}{row['median_ms']:>11.3f}"
              f"{row['p99_ms']:>9.3f}{row['max_ms']:>9.3f}{row['us_per_participant_cell']:>17.4f}")
    print()
    print(f"{'planner step':<18}{'agents':>7}{'median ms':>11}{'p99 ms':>9}{'max ms':>9}{'IPOPT/this':>12}"
          f"{'fallbacks':>11}{'levels':>8}")
    for row in plans:
        print(f"{row['name'][5:]:<18}{row['participants']:>7}{row['median_ms']:>11.2f}{row['p99_ms']:>9.2f}"
              f"{row['max_ms']:>9.2f}{row['ipopt_over_this']:>12.1f}{row['fallbacks']:>11}{row['levels']:>8}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
