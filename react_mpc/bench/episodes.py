"""The labelled episodes the calibration and the warnings study score: runs of scenes REACT
is shown as a monitor — the shipped scenarios (and their families' variations) driven by the
modelled human without warning, and the NGSIM I-80 chains seen from one of their cars — and
the warnings study's fixed split of them into calibration and test data.

:mod:`react_mpc.bench.calibration` and :mod:`react_mpc.bench.warning_study` both build on
these (and re-export them); neither imports the other.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..scene import EgoState, Participant, Road

#: Chains with a pair the data README calls a reconstruction artefact.
ARTEFACTS = ("124_136_140_146_162_164", "202_210_213_222_234_252", "46_45_53_68_72_81")
CAR_HALF_LENGTH = 2.25  # NGSIM positions are front bumpers of ~4.5 m cars
NGSIM_STRIDE = 3  # assess every 0.3 s of the 10 Hz recordings
NGSIM_BRAKE = 8.0  # S_brake = deceleration / this [m/s²], as the simulator's sedan
#: Variations per family (each split by :func:`split_of`).
VARIATIONS = 10


@dataclass(frozen=True)
class Scene:
    """What REACT is given at one step: the arguments of :func:`assess`."""

    time: float
    ego: EgoState
    participants: tuple[Participant, ...]
    road: Road
    desired_speed: float | None
    braking: float


@dataclass(frozen=True)
class Episode:
    """One labelled run: its scenes, whether a warning is due, and from when (t_f)."""

    name: str
    scenes: tuple[Scene, ...]
    hazardous: bool
    t_f: float | None


class _Recorder:
    """Drives like ``inner`` and keeps every scene it was shown."""

    def __init__(self, inner):
        self.inner, self.name, self.scenes = inner, inner.name, []
        # a modelled driver's braking is REACT's S_brake (eq. 11): the simulator passes it
        # only to a controller that says it has a pedal, so the recorder must say so too
        self.driver_pedal = getattr(inner, "driver_pedal", False)

    def reset(self) -> None:
        self.inner.reset()
        self.scenes = []

    def act(self, t, ego, participants, road, desired_speed, braking):
        self.scenes.append(Scene(t, ego, tuple(participants), road, desired_speed, braking))
        return self.inner.act(t, ego, participants, road, desired_speed, braking)


def human_episode(scenario, name: str) -> Episode:
    """The scenes the modelled human is shown driving ``scenario`` without warning."""
    from ..sim import HumanDriver, simulate

    recorder = _Recorder(HumanDriver(scenario.ego.vehicle))
    simulate(scenario, recorder, monitor=False)  # the recorded scenes are the product, not the simulator's monitor
    notes = scenario.annotations
    return Episode(name, tuple(recorder.scenes), notes.hazardous, notes.t_f)


def study_scenarios() -> list[str]:
    """The shipped scenarios the calibration and the warnings study use: all but the NGSIM
    replay (the chains cover real traffic) and those on curved roads or turning routes,
    which came with issue 13 after REACT was calibrated — kept out so that the studies'
    figures (docs/calibration.md, docs/warnings.md) stay the ones measured, and two curved
    hazards do not move a calibration made on straight roads."""
    from ..sim import list_scenarios, load_scenario

    return [name for name in list_scenarios()
            if name != "ngsim_following" and load_scenario(name).road.road.is_straight]


def ngsim_folder(folder: Path | None = None) -> Path:
    """``folder``, or the NGSIM I-80 chains shipped in the package when it is None."""
    from ..resources import data_dir

    return data_dir("scenarios") / "data" / "ngsim-i80" if folder is None else Path(folder)


def _on_lane(data, vehicle: int, k: int) -> dict:
    """Vehicle ``vehicle``'s state at row k: centre on the lane axis, speed, acceleration."""
    return {"x": data[f"Y{vehicle}"][k] - CAR_HALF_LENGTH, "y": 0.0, "heading": 0.0,
            "speed": max(data[f"v{vehicle}"][k], 0.0), "acceleration": data[f"a{vehicle}"][k]}


def ngsim_view(path: Path, ego_vehicle: int, name: str) -> Episode:
    """One NGSIM chain file seen from its vehicle ``ego_vehicle`` (of 1–6, leader first): the
    other five cars are the participants, every :data:`NGSIM_STRIDE`-th row a scene."""
    if ego_vehicle not in range(1, 7):
        raise ValueError(f"ego_vehicle must be one of 1..6, got {ego_vehicle!r}")
    road = Road.straight(lanes=1, lane_width=3.7)
    try:
        data = np.atleast_1d(np.genfromtxt(path, delimiter=",", names=True))
    except (OSError, ValueError) as error:
        raise ValueError(f"{path}: not an NGSIM chain file ({error})") from None
    needed = ["t1"] + [f"{c}{k}" for k in range(1, 7) for c in ("Y", "v", "a")]
    missing = [c for c in needed if data.dtype.names is None or c not in data.dtype.names]
    if missing or len(data) < 2 or not all(np.all(np.isfinite(data[c])) for c in needed):
        problem = f"no column {', '.join(missing[:4])}" if missing else "fewer than 2 rows or non-finite values"
        raise ValueError(f"{path}: not an NGSIM chain file ({problem})")
    scenes = []
    for k in range(0, len(data), NGSIM_STRIDE):
        ego = EgoState(**_on_lane(data, ego_vehicle, k))
        others = tuple(Participant(kind="car", **_on_lane(data, j, k)) for j in range(1, 7) if j != ego_vehicle)
        braking = float(np.clip(-data[f"a{ego_vehicle}"][k] / NGSIM_BRAKE, 0.0, 0.999))
        scenes.append(Scene(float(data["t1"][k]), ego, others, road, None, braking))
    return Episode(name, tuple(scenes), False, None)


def split_of(name: str) -> str:
    """'calibration' or 'test', by the warnings study's fixed rule (:mod:`react_mpc.bench.warning_study`):
    the CRC-32 of the name, even → calibration, odd → test; a chain's five views share the
    chain's split; the shipped nominal scenarios are always test data."""
    if name.startswith("scenario:"):
        return "test"
    key = name.split("#")[0] if name.startswith("ngsim:") else name
    return "calibration" if zlib.crc32(key.encode()) % 2 == 0 else "test"


def episode_names(variations: int = VARIATIONS, ngsim: Path | None = None) -> list[str]:
    """Every episode of the study, by name: ``scenario:<name>``, ``family:<name>:<i>``,
    ``ngsim:<chain>#<follower>``."""
    from .families import load_family

    names = []
    for scenario in study_scenarios():  # the chains cover real traffic; no curved roads (see there)
        names.append(f"scenario:{scenario}")
        family = load_family(scenario)
        if family.ranges or family.choices:
            names += [f"family:{scenario}:{i}" for i in range(variations)]
    for path in sorted(ngsim_folder(ngsim).glob("*.csv")):
        if path.stem not in ARTEFACTS:
            names += [f"ngsim:{path.stem}#{k}" for k in range(2, 7)]
    return names


def build_episode(name: str, ngsim: Path | None = None, seed: int = 0) -> Episode:
    """The scenes of one episode (a human-driven run, or an NGSIM view)."""
    kind, _, rest = name.partition(":")
    if kind == "ngsim":
        chain, _, follower = rest.partition("#")
        return ngsim_view(ngsim_folder(ngsim) / f"{chain}.csv", int(follower), name)
    from ..sim import load_scenario

    from .families import load_family, variation

    if kind == "scenario":
        scenario = load_scenario(rest)
    else:
        family_name, _, index = rest.partition(":")
        scenario = variation(load_family(family_name), int(index), seed)
    return human_episode(scenario, name)
