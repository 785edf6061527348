"""Calibrating REACT's free parameters on labelled scenes: hazards it must warn of, real traffic it must not.

``python -m react_mpc.bench calibration [--ngsim DIR]``. REACT runs as a *monitor* — it
assesses, it does not drive — on three labelled sets:

* the shipped hazardous scenarios, driven by the modelled human without warning (the
  paper's "without warning" condition, Fig. 7–10 (a)/(c)): a warning must come at or
  after t_f (earlier is a false alarm) and its lead time Δt_wf = t_w − t_f is reported;
* the shipped normal-driving scenarios, driven the same way: any warning is a false alarm;
* the NGSIM I-80 chains in DIR (by default the 75 shipped in the package; real,
  collision-free stop-and-go traffic; the three chains with pairs the data README names
  as reconstruction artefacts are left out), seen from the fifth of each chain's six
  cars — four cars ahead of it and one behind: a chain with any warning counts as a
  false alarm.

Each candidate parameter set is ``models/risk.toml [default]`` with some of κ
(``reference_fraction``), β, Ω's length ahead and the preview changed; the table ranks them
by false alarms, then misses, then late warnings (Δt_wf ≥ 3 s), then NGSIM chains warned.
The paper gives none of these four values; its thresholds T1, T2 and k = 0.2 s are kept.
"""

from __future__ import annotations

import itertools
from concurrent.futures import ProcessPoolExecutor
from collections.abc import Callable
from pathlib import Path

from ..params import RiskParameters, risk_parameters
from ..risk import assess
# the episodes, shared with the warnings study (several re-exported from here, where they were defined)
from .episodes import (ARTEFACTS, CAR_HALF_LENGTH, NGSIM_BRAKE, NGSIM_STRIDE, Episode, Scene,  # noqa: F401
                       build_episode, episode_names, human_episode, ngsim_folder, ngsim_view, split_of,
                       study_scenarios)

LATE = 3.0  # a warning later than t_f + this is late [s]

#: The default grid: every combination is one candidate.
GRID = {
    "reference_fraction": (1.0, 2.0, 3.0),
    "beta": (64.0, 128.0, 256.0),
    "ahead_min": (10.0, 12.0, 15.0),
    "preview_time": (0.0, 3.0),
}


def scenario_episodes(names=None) -> list[Episode]:
    """The study's scenarios (:func:`study_scenarios`, or ``names``) under the human driver."""
    from ..sim import load_scenario

    return [human_episode(load_scenario(name), name) for name in names or study_scenarios()
            if name != "ngsim_following"]


def ngsim_episodes(folder: Path, ego_vehicle: int = 5) -> list[Episode]:
    """Each chain's vehicle ``ego_vehicle`` (of 1–6, leader first) as the ego, the other five as the participants.

    The default, vehicle 5, drives amid traffic: four cars ahead and the recorded follower
    behind, so real rear approaches are scored too, not only real leads."""
    if ego_vehicle not in range(1, 7):
        raise ValueError(f"ego_vehicle must be one of 1..6, got {ego_vehicle!r}")
    return [ngsim_view(path, ego_vehicle, f"ngsim:{path.stem}") for path in sorted(Path(folder).glob("*.csv"))
            if path.stem not in ARTEFACTS]


def first_warning(episode: Episode, params: RiskParameters) -> float | None:
    """Time of REACT's first level ≥ 1 in the episode, None if it never warns."""
    for s in episode.scenes:
        if assess(s.ego, s.participants, s.road, braking=s.braking, desired_speed=s.desired_speed,
                  parameters=params).level >= 1:
            return s.time
    return None


def evaluate(params: RiskParameters, episodes: list[Episode]) -> dict:
    """Per-episode outcome and the counts the ranking uses."""
    outcome, false_alarms, misses, late, ngsim_warned, ngsim = {}, 0, 0, 0, 0, 0
    for episode in episodes:
        t_w = first_warning(episode, params)
        if episode.name.startswith("ngsim:"):
            ngsim += 1
            ngsim_warned += t_w is not None
            continue
        if not episode.hazardous:
            outcome[episode.name] = "FA" if t_w is not None else "quiet"
            false_alarms += t_w is not None
        elif t_w is None:
            outcome[episode.name] = "miss"
            misses += 1
        elif t_w < episode.t_f - 1e-9:
            outcome[episode.name] = "FA"
            false_alarms += 1
        else:
            outcome[episode.name] = round(t_w - episode.t_f, 2)
            late += t_w - episode.t_f >= LATE
    return {"false_alarms": false_alarms, "misses": misses, "late": late, "ngsim_warned": ngsim_warned,
            "ngsim_chains": ngsim, "episodes": outcome}


def candidates(grid: dict | None = None) -> list[dict]:
    grid = GRID if grid is None else grid
    keys = list(grid)
    return [dict(zip(keys, values)) for values in itertools.product(*(grid[k] for k in keys))]


_EPISODES: list[Episode] = []  # a worker's copy, sent once by the pool's initializer


def _keep(episodes: list[Episode]) -> None:
    _EPISODES[:] = episodes


def _evaluate_candidate(changes: dict):
    return changes, evaluate(risk_parameters().replace(**changes), _EPISODES)


def rank_key(row: dict) -> tuple:
    r = row["result"]
    return (r["false_alarms"], r["misses"], r["late"], r["ngsim_warned"])


def parse_grid(items: list[str]) -> dict:
    """``["beta=64,128", "preview_time=0"]`` → ``{"beta": (64.0, 128.0), "preview_time": (0.0,)}``.

    Keys are :class:`RiskParameters` parameters by their own names (of any group: ``RiskParameters.replace``
    routes each); a key not given keeps the ``default`` set's value."""
    known = set(risk_parameters().flat())
    grid = {}
    for item in items:
        key, sep, values = item.partition("=")
        key = key.strip()
        if not sep or key not in known:
            raise ValueError(f"--grid {item!r}: expected FIELD=V1,V2,... with FIELD a risk parameter")
        try:
            grid[key] = tuple(float(v) for v in values.split(","))
        except ValueError:
            raise ValueError(f"--grid {item!r}: the values must be numbers") from None
        for value in grid[key]:
            try:
                risk_parameters().replace(**{key: value})
            except (TypeError, ValueError) as error:
                raise ValueError(f"--grid {item!r}: {error}") from None
    return grid


def calibration(folder: Path, grid: dict | None = None, jobs: int = 1, scenarios=None,
                progress: Callable[[int, int], None] | None = None, held_out: bool = False) -> list[dict]:
    """Every candidate of ``grid`` (default :data:`GRID`) evaluated on the labelled episodes, best first.

    ``scenarios`` restricts the shipped scenarios used (default: all; an unknown name is a
    ``ValueError``). The shipped ``default`` and ``paper`` sets are evaluated too and
    flagged by ``name``. ``progress(done, total)`` is called after each candidate.

    ``held_out``: calibrate on the warnings study's calibration split only
    (:func:`react_mpc.bench.episodes.split_of`: family variations and NGSIM views whose
    name's CRC-32 is even; ``scenarios`` then restricts the families), leaving its test
    split — on which ``python -m react_mpc.bench warnings`` reports — unseen."""
    from ..sim import list_scenarios

    unknown = sorted(set(scenarios or ()) - set(list_scenarios()))
    if unknown:
        raise ValueError(f"--scenarios: unknown scenarios {', '.join(unknown)} "
                         f"(shipped: {', '.join(list_scenarios())})")
    if held_out:
        names = [n for n in episode_names(ngsim=folder) if split_of(n) == "calibration"
                 and (scenarios is None or n.startswith("ngsim:") or n.split(":")[1] in scenarios)]
        episodes = [build_episode(n, folder) for n in names]
    else:
        episodes = scenario_episodes(scenarios) + ngsim_episodes(folder)
    tasks = candidates(grid)
    results = []
    pool = ProcessPoolExecutor(jobs, initializer=_keep, initargs=(episodes,)) if jobs > 1 else None
    if pool is None:
        _keep(episodes)
    try:
        for result in pool.map(_evaluate_candidate, tasks) if pool is not None else map(_evaluate_candidate, tasks):
            results.append(result)
            if progress is not None:
                progress(len(results), len(tasks))
    finally:
        if pool is not None:
            pool.shutdown()
    rows = [{"name": None, "changes": c, "result": r} for c, r in results]
    for name in ("default", "paper"):
        rows.append({"name": name, "changes": {}, "result": evaluate(risk_parameters(name), episodes)})
    return sorted(rows, key=rank_key)
