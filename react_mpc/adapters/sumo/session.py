"""The SUMO session: the API to talk to (libsumo, TraCI or a connection), SUMO's programs,
and starting SUMO headless."""

from __future__ import annotations

import contextlib
import io
import os
import shutil
from pathlib import Path
from typing import Sequence


def _constants():
    import traci.constants  # a dependency of libsumo

    return traci.constants


def connection(sumo=None):
    """The SUMO API to talk to: ``sumo`` if given (the ``libsumo`` or ``traci`` module, or a
    ``traci.Connection``), else libsumo's simulation if one is loaded, else TraCI's."""
    if sumo is not None:
        if not all(hasattr(sumo, name) for name in ("vehicle", "lane", "simulation")):
            raise ValueError(f"sumo must be the libsumo or traci module or a traci connection, got {sumo!r}")
        return sumo
    try:
        import libsumo

        if libsumo.simulation.isLoaded():
            return libsumo
    except ImportError:
        pass
    try:
        import traci

        if traci.isLoaded():
            return traci
    except ImportError:
        raise ValueError('needs the sumo extra: pip install "react-mpc[sumo]"') from None
    raise ValueError("no SUMO simulation is running: start one with libsumo.start([...]) or traci.start([...]), "
                     "or pass sumo=")


def _present(sumo, vehicle_id: str) -> None:
    """Raise a ValueError naming ``vehicle_id`` unless it is in the simulation (asked of the
    vehicle itself, not of the list of every vehicle: one call, however big the network)."""
    if not isinstance(vehicle_id, str) or not vehicle_id:
        raise ValueError(f"vehicle_id must be a SUMO vehicle id, got {vehicle_id!r}")
    try:
        sumo.vehicle.getLength(vehicle_id)
    except Exception as error:  # libsumo's and traci's TraCIException ("Vehicle 'x' is not known")
        if type(error).__name__ != "TraCIException":
            raise
        raise ValueError(f"vehicle {vehicle_id!r} is not in the simulation at t = {sumo.simulation.getTime():g} s "
                         "(not departed yet, arrived or removed)") from None


def binary(name: str) -> str:
    """The path of a SUMO program (``sumo``, ``netconvert``): eclipse-sumo's, else
    ``$SUMO_HOME/bin``'s, else the one on the PATH."""
    homes = []
    try:
        import sumo

        homes.append(sumo.SUMO_HOME)
    except (ImportError, AttributeError):
        pass
    if os.environ.get("SUMO_HOME"):
        homes.append(os.environ["SUMO_HOME"])
    for home in homes:
        for candidate in (Path(home) / "bin" / name, Path(home) / "bin" / f"{name}.exe"):
            if candidate.is_file():
                return str(candidate)
    found = shutil.which(name)
    if found is None:
        raise ValueError(f"SUMO's {name} was not found: pip install \"react-mpc[sumo]\" (eclipse-sumo), or set "
                         "SUMO_HOME")
    return found


def start(arguments: Sequence[str]):
    """Start SUMO headless with ``arguments`` (without the program): libsumo if it can be
    imported, else TraCI with eclipse-sumo's ``sumo``. Returns (api, close)."""
    try:
        import libsumo

        if libsumo.simulation.isLoaded():
            raise ValueError("a libsumo simulation is already loaded in this process: close it first")
        libsumo.start(["sumo", *arguments])
        return libsumo, libsumo.close
    except ImportError:
        import subprocess

        import traci

        label = f"react_mpc-{os.getpid()}-{id(arguments)}"
        with contextlib.redirect_stdout(io.StringIO()):  # traci prints "Retrying in 1 seconds" while SUMO starts
            traci.start([binary("sumo"), *arguments], label=label, stdout=subprocess.DEVNULL)
        connection = traci.getConnection(label)
        return connection, connection.close
