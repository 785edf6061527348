"""``python -m react_mpc.adapters.sumo``: the command line of :mod:`react_mpc.adapters.sumo.cli`."""

from .cli import main

if __name__ == "__main__":
    raise SystemExit(main())
