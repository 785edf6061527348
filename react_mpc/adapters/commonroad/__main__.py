"""``python -m react_mpc.adapters.commonroad``: the command line of :mod:`react_mpc.adapters.commonroad.cli`."""

from .cli import main

if __name__ == "__main__":
    raise SystemExit(main())
