"""Reading CommonRoad files: the shipped scenarios, the file reader, and the exact numbers of
a state (the ``commonroad`` extra is asked for here)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ...resources import data_dir

#: Recorded speeds down to minus this [m/s] are standstill (measurement noise around zero).
REVERSE_TOLERANCE = 0.5

_INSTALL = 'needs the commonroad extra: pip install "react-mpc[commonroad]"'


def _require():
    import importlib.util

    try:
        found = importlib.util.find_spec("commonroad") is not None
    except (ImportError, ValueError):
        found = False
    if not found:
        raise ImportError(f"react_mpc.adapters.commonroad {_INSTALL}")
    if importlib.util.find_spec("commonroad.geometry.obstacle_shapes") is None:  # the shapes of 2026.1
        from importlib.metadata import version

        raise ImportError(f"react_mpc.adapters.commonroad needs commonroad-io >= 2026.1 (its obstacle shapes and "
                          f"occupancies), found {version('commonroad-io')}: pip install -U commonroad-io")


def shipped_scenarios() -> dict[str, Path]:
    """The scenarios shipped in ``scenarios/commonroad/``: benchmark id → file."""
    folder = data_dir("scenarios") / "commonroad"
    return {path.stem: path for path in sorted(folder.glob("*.xml"))}


def published_scenarios() -> dict[str, Path]:
    """The suite of files others published, shipped in ``scenarios/commonroad/published/``
    (gzip-compressed; provenance and licences in its README): benchmark id → file."""
    folder = data_dir("scenarios") / "commonroad" / "published"
    return {path.name[:-len(".xml.gz")]: path for path in sorted(folder.glob("*.xml.gz"))}


def load(path: str | Path):
    """``(scenario, planning_problem_set)`` of a CommonRoad XML file (``CommonRoadFileReader``),
    or of one compressed with gzip (``.xml.gz``, read through a temporary copy: the reader
    takes a file name)."""
    _require()
    import gzip
    import shutil
    import tempfile

    from commonroad.common.file_reader import CommonRoadFileReader

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such CommonRoad file")
    try:
        if path.suffix != ".gz":
            return CommonRoadFileReader(str(path)).open()
        with tempfile.TemporaryDirectory() as folder:
            plain = Path(folder) / path.name[:-3]
            with gzip.open(path, "rb") as source, plain.open("wb") as target:
                shutil.copyfileobj(source, target)
            return CommonRoadFileReader(str(plain)).open()
    except Exception as error:  # lxml, gzip, assertion and key errors of a malformed file
        raise ValueError(f"{path}: not a readable CommonRoad scenario ({type(error).__name__}: {error})") from None


def _exact(value, where: str) -> float:
    """A state value that must be an exact number (not an interval or a shape)."""
    if isinstance(value, (int, float, np.integer, np.floating)) and math.isfinite(float(value)):
        return float(value)
    raise ValueError(f"{where} must be an exact finite number, got {value!r} (uncertain states are not supported)")


def _field(state, name: str, where: str) -> float | None:
    if name not in state.attributes or getattr(state, name) is None:
        return None
    return _exact(getattr(state, name), f"{where}.{name}")


def _position(state, where: str) -> np.ndarray:
    position = getattr(state, "position", None)
    array = np.asarray(position, float) if isinstance(position, (np.ndarray, list, tuple)) else None
    if array is None or array.shape != (2,) or not np.all(np.isfinite(array)):
        raise ValueError(f"{where}.position must be an exact point (x, y), got {position!r}")
    return array


def _kinematics(state, where: str) -> tuple[np.ndarray, float | None, float | None, float | None, float | None]:
    """(position, orientation, signed speed, acceleration, yaw rate) of a state; None where it
    does not say. A point-mass state's velocity and velocity_y are world components."""
    position = _position(state, where)
    velocity, velocity_y = _field(state, "velocity", where), _field(state, "velocity_y", where)
    if "orientation" not in state.attributes and velocity is not None and velocity_y is not None:
        speed = math.hypot(velocity, velocity_y)
        orientation = math.atan2(velocity_y, velocity) if speed > 1e-9 else None
    else:
        orientation = _field(state, "orientation", where)
        speed = velocity if velocity_y is None or velocity is None else math.copysign(math.hypot(velocity, velocity_y),
                                                                                      velocity)
    return position, orientation, speed, _field(state, "acceleration", where), _field(state, "yaw_rate", where)


def _differences(values: np.ndarray, dt: float) -> np.ndarray:
    """Per-row rate of change (forward, the last row backward; zeros for one row)."""
    if len(values) < 2:
        return np.zeros_like(values)
    rate = np.diff(values, axis=0) / dt
    return np.concatenate([rate, rate[-1:]])
