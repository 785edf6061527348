"""``react-mpc build``: compile the generated code of a planner's problems into the cache.

Builds a :class:`~react_mpc.planner.Planner` of the given parameter, vehicle and risk sets
with ``codegen="build"``, which compiles every problem's generated C code the user's cache
folder lacks (:mod:`react_mpc.ocp.codegen`; minutes per parameter set, once per machine),
and says what is there. Planners with ``codegen = "load"`` (or "build") then load it in
milliseconds. ``--cache`` overrides the folder (as ``$REACT_MPC_CACHE`` does).
"""

from __future__ import annotations

import os
import time

from ._cli import Parser, add_verbose, add_version, configure_logging, fail, guard_pipe


@guard_pipe
def main(argv: list[str] | None = None, prog: str = "react-mpc build") -> int:
    parser = Parser(prog=prog, description="Compile the planner's problems into generated C code, cached on disk "
                                           "for later runs (CasADi code generation and the system C compiler).")
    add_version(parser)
    add_verbose(parser)
    parser.add_argument("--parameters", default="default", help="controller set of models/controller.toml")
    parser.add_argument("--vehicle", default="sedan", help="vehicle set of models/vehicles.toml")
    parser.add_argument("--risk", default="default", help="risk set of models/risk.toml")
    parser.add_argument("--backend", choices=("rti", "ipopt"), default=None, help="the solver (default: the set's)")
    parser.add_argument("--cache", default=None, help="cache folder (default: $REACT_MPC_CACHE, else "
                                                      "$XDG_CACHE_HOME/react-mpc or ~/.cache/react-mpc)")
    args = parser.parse_args(argv)
    configure_logging(max(args.verbose, 1))  # the compiler's progress is info: shown by default
    before = os.environ.get("REACT_MPC_CACHE")
    if args.cache is not None:
        os.environ["REACT_MPC_CACHE"] = args.cache
    try:
        return _build(parser, args)
    finally:  # called in-process (tests, scripts), the folder is this command's only
        if before is None:
            os.environ.pop("REACT_MPC_CACHE", None)
        else:
            os.environ["REACT_MPC_CACHE"] = before


def _build(parser, args) -> int:
    from .ocp import codegen
    from .ocp.problem import GENERATED
    from .planner import Planner

    if codegen.compiler() is None:
        fail(parser, "no C compiler found (gcc or cc on the PATH, or $CC): nothing to build")
    started = time.perf_counter()
    try:
        planner = Planner(args.parameters, backend=args.backend, vehicle=args.vehicle, risk=args.risk,
                          codegen="build")
    except (ValueError, KeyError) as error:
        fail(parser, str(error))
    seconds = time.perf_counter() - started
    done = codegen.counts()
    print(f"cache: {codegen.cache_dir()}")
    for (slots, boundaries), names in planner.generated_code().items():
        print(f"  {slots:3d} slot(s), {boundaries} boundaries: {', '.join(names) or 'none (virtual machine)'}")
    print(f"{done['compiled']} librar{'y' if done['compiled'] == 1 else 'ies'} compiled, {done['loaded']} loaded "
          f"in {seconds:.1f} s")
    complete = all(set(names) == set(GENERATED) for names in planner.generated_code().values())
    return 0 if complete else 1  # 1: something stays in the virtual machine (the log says why)


if __name__ == "__main__":
    raise SystemExit(main())
