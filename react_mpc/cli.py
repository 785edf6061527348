"""``react-mpc``: the console script, ``react-mpc demo ...``, ``react-mpc bench ...`` and ``react-mpc build ...``.

The same commands as ``python -m react_mpc.demo``, ``python -m react_mpc.bench`` and ``python -m react_mpc.build``.
"""

from __future__ import annotations

from ._cli import Parser, add_version, guard_pipe

COMMANDS = {"demo": "REACT and its planner in closed loop on a scenario (figures, logs, metrics)",
            "bench": "latency, calibration, controller sweeps, fuzzing and reports",
            "build": "compile the planner's problems into generated C code, cached for later runs"}


@guard_pipe
def main(argv: list[str] | None = None) -> int:
    parser = Parser(
        prog="react-mpc", description="REACT collision-risk assessment and risk-aware MPC avoidance planning.",
        epilog="'react-mpc COMMAND --help' shows the options of a command.")
    add_version(parser)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, text in COMMANDS.items():
        sub.add_parser(name, help=text, add_help=False)
    known, rest = parser.parse_known_args(argv)
    if known.command == "demo":
        from .demo import main as demo

        return demo(rest, prog="react-mpc demo")
    if known.command == "build":
        from .build import main as build

        return build(rest, prog="react-mpc build")
    from .bench.__main__ import main as bench

    return bench(rest, prog="react-mpc bench")


if __name__ == "__main__":
    raise SystemExit(main())
