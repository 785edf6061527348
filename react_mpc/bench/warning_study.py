"""The warnings study: REACT and the four baselines of Table 1 as monitors on identical inputs.

``python -m react_mpc.bench warnings``. Every model — REACT (:func:`react_mpc.risk.assess`)
and TTC, THW, RSS, DRF (:mod:`react_mpc.risk.baselines`) — sees the same scenes, and
each scene is scored by every model:

* **labelled hazards**: the shipped hazardous scenarios and variations of their families,
  driven by the modelled human without warning (the paper's "without warning" runs, so the
  hazard unfolds); a warning is due from t_f on;
* **labelled normal driving**: the shipped normal-driving scenarios and their variations:
  any warning there is a false alarm (a warning before t_f in a hazard is counted as early);
* **real crash-free traffic**: every NGSIM I-80 chain shipped in the package, seen from each
  of its five followers with the other five cars around it (the three chains the data
  README names as reconstruction artefacts left out): every warning is a false alarm.

Each model is a *score* per scene that rises with danger, and a warning is "score ≥ θ";
the model's own level-1 threshold is one θ (:data:`MODELS`). Sweeping θ gives each model a
curve — the share of hazards warned in time (at or after t_f, and :data:`REACTION` s or
more before the closest approach of the ego to any participant in the unwarned run, when a
warning still leaves the driver time to act) against the false-alarm events per hour of
real driving — so the models compare at equal false-alarm rates, not at thresholds chosen
one by one.

Calibration and test are separated by a fixed rule (:func:`split_of`): the CRC-32 of an
episode's name, even → calibration, odd → test; a chain's five views share the chain's
split, a family's variations are split one by one, and the shipped nominal scenarios (the
paper's cases, which the README reports) are always test data.

Episodes are stored in the benchmark's SQLite database as they finish (the score series
of every model), so an interrupted study resumes, and the curves are computed from the
database.
"""

from __future__ import annotations

import json
import math
import sqlite3
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import __version__
from ..params import RiskParameters, risk_parameters
from ..risk import assess
from ..risk.baselines import baseline_parameters, drf, rss, thw, ttc
# the episodes, shared with the calibration (ARTEFACTS, human_episode and ngsim_view re-exported from here)
from .episodes import (ARTEFACTS, VARIATIONS, Episode, Scene, build_episode, episode_names,  # noqa: F401
                       human_episode, ngsim_folder, ngsim_view, split_of)

#: A warning counts as in time when it comes at or after t_f and at least this long before
#: the closest approach of the unwarned run (the driver's perception–reaction time) [s].
REACTION = 1.0
#: Bump when the scores or the labels change: rows of another study version are not reused.
STUDY_VERSION = 2
#: Two alarms closer than this are one alarm event [s] (a flickering score is one warning).
MERGE = 1.0
#: Quantiles of the scores among each curve's thresholds.
CURVE_POINTS = 300


@dataclass(frozen=True)
class Model:
    """One monitor: a score per scene (rising with danger) and its own level-1 threshold on it."""

    name: str
    score: str  # what the score is
    warning: float


def _models() -> dict[str, Model]:
    b = baseline_parameters()
    return {
        "REACT": Model("REACT", "max over the preview of ln(1 − R_t) / ln(1 − T1')", 1.0),
        "TTC": Model("TTC", "1/TTC [1/s]", 1.0 / b.ttc.warning),
        "THW": Model("THW", "1/THW [1/s]", 1.0 / b.thw.warning),
        "RSS": Model("RSS", "d_min / gap [-]", 1.0 / b.rss.warning_ratio),
        "DRF": Model("DRF", "perceived risk [m²]", b.drf.warning),
    }


MODELS = _models()


def _inverse(value: float) -> float:
    if not math.isfinite(value):
        return 0.0
    return math.inf if value <= 0.0 else 1.0 / value


#: Largest R_t whose −ln(1 − R_t) is finite in floating point; R_t = 1.0 is scored as this.
_R_MAX = 1.0 - 1e-16


def scores(scene: Scene, params: RiskParameters) -> dict[str, tuple[float, int]]:
    """(score, own level) of every model on one scene.

    No model is told the driver's pedal: REACT's T2' = T2 (1 − S_brake) of eq. 11 would
    otherwise raise an emergency *because* the modelled human brakes hard (with the pedal at
    0.98, T2' is 0.014), which no baseline can do and which is not a warning of anything.
    REACT's score is −ln(1 − R_t) = Ū / E_ref, which does not saturate where R_t rounds to 1,
    taken at the riskiest scene of the preview (the level is the maximum over the preview)
    and divided by −ln(1 − T1'): it is ≥ 1 exactly when REACT's level is ≥ 1.
    """
    a = assess(scene.ego, scene.participants, scene.road, braking=0.0, desired_speed=scene.desired_speed,
               parameters=params)
    threshold = min(a.thresholds)  # level 1 from T1', or straight to 2 where T2' lies below it
    peak = max(-math.log1p(-min(r, _R_MAX)) for _, r in a.preview)
    score = 0.0 if threshold >= 1.0 else (math.inf if threshold <= 0.0 else peak / -math.log1p(-threshold))
    out = {"REACT": (score, a.level)}
    for name, model in (("TTC", ttc), ("THW", thw), ("RSS", rss)):
        result = model(scene.ego, scene.participants, scene.road)
        out[name] = (_inverse(result.value), result.level)
    result = drf(scene.ego, scene.participants, scene.road)
    out["DRF"] = (float(result.value), result.level)
    return out


# --- episodes ---------------------------------------------------------------------------
def score_episode(name: str, params_name: str = "default", ngsim: Path | None = None, seed: int = 0) -> dict:
    """One database row: the episode's labels and every model's score and level series."""
    episode = build_episode(name, ngsim, seed)
    params = risk_parameters(params_name)
    series = {m: ([], []) for m in MODELS}
    for scene in episode.scenes:
        for model, (value, level) in scores(scene, params).items():
            series[model][0].append(value if math.isfinite(value) else 1e9)
            series[model][1].append(int(level))
    times = [s.time for s in episode.scenes]
    kind = "real" if name.startswith("ngsim:") else ("hazard" if episode.hazardous else "normal")
    return {"name": name, "kind": kind, "split": split_of(name), "t_f": episode.t_f, "times": times,
            "t_crit": closest_approach(episode) if kind == "hazard" else None,
            "duration": (times[-1] - times[0] + (times[1] - times[0] if len(times) > 1 else 0.0)) if times else 0.0,
            "scores": {m: v for m, (v, _) in series.items()}, "levels": {m: lv for m, (_, lv) in series.items()}}


def closest_approach(episode: Episode) -> float:
    """Time of the smallest clearance between the ego's body and any participant's in an
    episode (the first contact when there is one): when a warning comes too late to help."""
    from ..sim.geometry import clearance, corners

    best, when = math.inf, episode.scenes[-1].time
    for scene in episode.scenes:
        ego = corners(scene.ego.x, scene.ego.y, scene.ego.heading, scene.ego.length, scene.ego.width)
        for p in scene.participants:
            gap = clearance(ego, corners(p.x, p.y, p.heading, p.length, p.width))
            if gap < best - 1e-9:
                best, when = gap, scene.time
        if best <= 0.0:
            break
    return float(when)


def config_key(risk_set: str, ngsim: Path | None = None) -> str:
    """What the stored rows depend on besides the episode: the risk parameters' values (not
    only the set's name; flat, by their own names, so the key did not change when they were
    grouped), the NGSIM files and :data:`STUDY_VERSION`."""
    import hashlib

    files = sorted((p.name, p.stat().st_size) for p in ngsim_folder(ngsim).glob("*.csv"))
    blob = json.dumps([risk_parameters(risk_set).flat(), files, STUDY_VERSION], sort_keys=True)
    return f"{risk_set}:{hashlib.sha256(blob.encode()).hexdigest()[:12]}"


# --- the database ---------------------------------------------------------------------------
SCHEMA = """
CREATE TABLE IF NOT EXISTS warning_episodes (
    name TEXT NOT NULL, risk_set TEXT NOT NULL, seed INTEGER NOT NULL, version TEXT NOT NULL,
    kind TEXT NOT NULL, split TEXT NOT NULL, t_f REAL, duration REAL NOT NULL, data TEXT NOT NULL,
    PRIMARY KEY (name, risk_set, seed, version)
)
"""


def _connect(database: Path) -> sqlite3.Connection:
    from .sweep import open_table

    return open_table(database, SCHEMA)


def _stored(connection, key: str, seed: int) -> set[str]:
    rows = connection.execute("SELECT name FROM warning_episodes WHERE risk_set = ? AND seed = ? AND version = ?",
                              (key, seed, __version__))
    return {r[0] for r in rows}


def _store(connection, row: dict, key: str, seed: int) -> None:
    data = {k: row[k] for k in ("times", "scores", "levels", "t_crit")}
    with connection:  # one transaction per finished episode
        connection.execute("INSERT OR REPLACE INTO warning_episodes VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                           (row["name"], key, seed, __version__, row["kind"], row["split"], row["t_f"],
                            row["duration"], json.dumps(data)))


def load_episodes(database: Path, risk_set: str = "default", seed: int = 0, *, ngsim: Path | None = None,
                  names=None) -> list[dict]:
    """The stored rows of a study with this configuration (:func:`config_key`), as
    :func:`score_episode` returns them; only the episodes in ``names`` when given."""
    connection = _connect(database)
    try:
        rows = connection.execute("SELECT name, kind, split, t_f, duration, data FROM warning_episodes WHERE "
                                  "risk_set = ? AND seed = ? AND version = ? ORDER BY name",
                                  (config_key(risk_set, ngsim), seed, __version__)).fetchall()
    finally:
        connection.close()
    wanted = None if names is None else set(names)
    return [{"name": n, "kind": k, "split": s, "t_f": t, "duration": d, **json.loads(data)}
            for n, k, s, t, d, data in rows if wanted is None or n in wanted]


def _score_task(task):
    name, risk_set, ngsim, seed = task
    return score_episode(name, risk_set, ngsim, seed)


def study(database: Path, *, risk_set: str = "default", variations: int = VARIATIONS, ngsim: Path | None = None,
          seed: int = 0, jobs: int = 1, progress: Callable[[int, int], None] | None = None) -> dict:
    """Score every episode not yet in ``database``; returns counts (stored now, skipped)."""
    key = config_key(risk_set, ngsim)  # an unknown set fails here, before any work
    connection = _connect(database)
    try:
        names = episode_names(variations, ngsim)
        done = _stored(connection, key, seed)
        todo = [n for n in names if n not in done]
        tasks = [(n, risk_set, None if ngsim is None else str(ngsim), seed) for n in todo]
        pool = ProcessPoolExecutor(jobs) if jobs > 1 and len(tasks) > 1 else None
        try:
            rows = pool.map(_score_task, tasks, chunksize=4) if pool is not None else map(_score_task, tasks)
            for finished, row in enumerate(rows, 1):
                _store(connection, row, key, seed)
                if progress is not None:
                    progress(finished, len(tasks))
        finally:
            if pool is not None:
                pool.shutdown()
    finally:
        connection.close()
    return {"episodes": len(names), "scored": len(todo), "skipped": len(names) - len(todo)}


# --- curves -----------------------------------------------------------------------------------
def _events(times: np.ndarray, alarm: np.ndarray) -> int:
    """Alarm events: runs of alarmed scenes, two runs less than :data:`MERGE` apart being one."""
    starts = np.flatnonzero(alarm & ~np.r_[False, alarm[:-1]])
    ends = np.flatnonzero(alarm & ~np.r_[alarm[1:], False])
    if starts.size == 0:
        return 0
    gaps = times[starts[1:]] - times[ends[:-1]]
    return int(1 + np.sum(gaps >= MERGE))


def _due(row: dict) -> float:
    """The last moment a warning of a hazard still helps: :data:`REACTION` before the closest
    approach of the unwarned run, and never before the hazard begins."""
    return max(row["t_f"], row["t_crit"] - REACTION)


def operating_point(rows: list[dict], model: str, threshold: float) -> dict:
    """One model at one threshold: hazards warned in time, delays, false alarms."""
    hazards = in_time = early = missed = 0
    delays, real_events, real_hours, normal_fa, normal = [], 0, 0.0, 0, 0
    for row in rows:
        times = np.asarray(row["times"])
        alarm = np.asarray(row["scores"][model]) >= threshold
        if row["kind"] == "real":
            real_events += _events(times, alarm)
            real_hours += row["duration"] / 3600.0
        elif row["kind"] == "normal":
            normal += 1
            normal_fa += bool(alarm.any())
        else:
            hazards += 1
            t_f = row["t_f"]
            if alarm[times < t_f - 1e-9].any():
                early += 1
                continue
            after = times[alarm & (times >= t_f - 1e-9)]
            if after.size and after[0] <= _due(row) + 1e-9:
                in_time += 1
                delays.append(float(after[0] - t_f))
            else:
                missed += 1
    return {"threshold": float(threshold), "hazards": hazards, "in_time": in_time,
            "in_time_rate": in_time / hazards if hazards else math.nan, "early": early, "missed": missed,
            "median_delay": float(np.median(delays)) if delays else None,
            "real_hours": real_hours, "real_events_per_hour": real_events / real_hours if real_hours else math.nan,
            "normal": normal, "normal_false_alarms": normal_fa}


def curve(rows: list[dict], model: str, points: int = CURVE_POINTS) -> list[dict]:
    """The model's operating points over its thresholds: the thresholds where a hazard starts
    or stops being warned in time (each hazard's peak score in its window, and just above
    its peak before t_f), and quantiles of every score for the false alarms in between."""
    values = np.concatenate([np.asarray(r["scores"][model], float) for r in rows]) if rows else np.zeros(0)
    values = values[np.isfinite(values) & (values > 0) & (values < 1e9)]
    if values.size == 0:
        return []
    candidates = [np.quantile(values, np.linspace(0.0, 1.0, points)), [MODELS[model].warning]]
    for row in rows:
        if row["kind"] != "hazard":
            continue
        times, score = np.asarray(row["times"]), np.asarray(row["scores"][model], float)
        before = score[times < row["t_f"] - 1e-9]
        window = score[(times >= row["t_f"] - 1e-9) & (times <= _due(row) + 1e-9)]
        if window.size:
            candidates.append([window.max()])
        if before.size:
            candidates.append([np.nextafter(before.max(), np.inf)])
    thresholds = np.unique(np.concatenate(candidates))
    thresholds = thresholds[np.isfinite(thresholds) & (thresholds > 0)]
    return [operating_point(rows, model, t) for t in thresholds]


def in_time_at(points: list[dict], events_per_hour: float) -> float:
    """The best share of hazards warned in time among the points with at most this many
    false-alarm events per hour of real driving (0 when none qualifies)."""
    rates = [p["in_time_rate"] for p in points if p["real_events_per_hour"] <= events_per_hour + 1e-12]
    return max(rates, default=0.0)


def native_levels(rows: list[dict]) -> dict[str, dict]:
    """Each model at its own levels: level-1 and level-2 steps and events per hour of real
    driving, false alarms and warnings in time on the labelled sets."""
    out = {}
    real = [r for r in rows if r["kind"] == "real"]
    hours = sum(r["duration"] for r in real) / 3600.0
    for model in MODELS:
        level1 = operating_point([{**r, "scores": {model: np.asarray(r["levels"][model]) >= 1}} for r in rows],
                                 model, 0.5)
        steps = {lv: sum(int(np.sum(np.asarray(r["levels"][model]) >= lv)) for r in real) for lv in (1, 2)}
        events2 = sum(_events(np.asarray(r["times"]), np.asarray(r["levels"][model]) >= 2) for r in real)
        out[model] = {**level1, "level1_steps_per_hour": steps[1] / hours if hours else math.nan,
                      "level2_steps_per_hour": steps[2] / hours if hours else math.nan,
                      "level2_events_per_hour": events2 / hours if hours else math.nan}
    return out


# --- NHTSA's forward-collision-warning test criteria ------------------------------------------
#: NHTSA FCW confirmation test (73 FR 40033, 2008): the warning must come at or before these
#: TTCs to the lead [s], per test scenario: lead stopped, lead decelerating, lead slower.
NHTSA_TTC = {"ccr_stationary": 2.1, "ccr_braking": 2.4, "ccr_moving": 2.0}


def nhtsa_check(rows: list[dict]) -> dict[str, dict]:
    """For the shipped nominal CCR cases: the TTC to the lead at each model's first
    warning (its own level 1), against NHTSA's criterion."""
    by_name = {r["name"]: r for r in rows}
    out = {}
    for scenario, required in NHTSA_TTC.items():
        row = by_name.get(f"scenario:{scenario}")
        if row is None:
            continue
        ttc_series = np.asarray(row["scores"]["TTC"], float)  # 1/TTC
        times = np.asarray(row["times"])
        result = {"required_ttc": required}
        for model in MODELS:
            warned = np.flatnonzero(np.asarray(row["levels"][model]) >= 1)
            if warned.size == 0:
                result[model] = {"t_w": None, "ttc": None, "pass": False}
                continue
            k = int(warned[0])
            inverse = ttc_series[k]
            at = math.inf if inverse <= 0 else 1.0 / inverse
            result[model] = {"t_w": float(times[k]), "ttc": at, "pass": bool(at >= required)}
        out[scenario] = result
    return out


def summary(rows: list[dict], split: str | None = "test") -> dict:
    """Curves, the in-time share at REACT's own false-alarm rate and at fixed rates, the
    models at their own levels and the NHTSA check, on one split (None: every episode)."""
    chosen = [r for r in rows if split is None or r["split"] == split]
    curves = {m: curve(chosen, m) for m in MODELS}
    react_rate = operating_point(chosen, "REACT", MODELS["REACT"].warning)["real_events_per_hour"]
    budgets = sorted({1.0, 5.0, 20.0, 30.0, 100.0} | ({react_rate} if math.isfinite(react_rate) else set()))
    return {"split": split, "episodes": {k: sum(r["kind"] == k for r in chosen) for k in ("hazard", "normal", "real")},
            "real_hours": sum(r["duration"] for r in chosen if r["kind"] == "real") / 3600.0,
            "curves": curves, "react_events_per_hour": react_rate,
            "in_time_at": {m: {f"{b:g}": in_time_at(curves[m], b) for b in budgets} for m in MODELS},
            "native": native_levels(chosen), "nhtsa": nhtsa_check(chosen)}


def plot_curves(result: dict, path: Path) -> Path:
    """The lead-time / false-alarm curves of one split, written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .._files import atomic_path

    fig, ax = plt.subplots(figsize=(7.5, 4.8), layout="constrained")
    colours = {"REACT": "tab:red", "TTC": "tab:blue", "THW": "tab:green", "RSS": "tab:purple", "DRF": "tab:brown"}
    floor = 0.1  # events per hour drawn at this on the log axis when there are none
    for model, points in result["curves"].items():
        if not points:
            continue
        # the frontier: the best share in time any threshold gives within each false-alarm budget
        x = np.unique([p["real_events_per_hour"] for p in points])
        y = [in_time_at(points, budget) for budget in x]
        ax.step(np.maximum(x, floor), y, where="post", color=colours[model], lw=1.8, label=model)
        own = operating_point_of(points, MODELS[model].warning)
        if own is not None:
            ax.plot(max(own["real_events_per_hour"], floor), own["in_time_rate"], "o", color=colours[model], ms=8,
                    mec="k", zorder=5)
    ax.set_xscale("log")
    ax.set(xlabel=f"false-alarm events per hour of real NGSIM I-80 driving (0 drawn at {floor})",
           ylabel=f"hazards warned in time (t_f … closest approach − {REACTION:g} s)", ylim=(-0.02, 1.02),
           title=f"Warnings on the {result['split'] or 'whole'} split: {result['episodes']['hazard']} hazards, "
                 f"{result['real_hours']:.1f} h of real traffic;\nREACT set {result.get('risk_set', 'default')!r}; "
                 f"dots: each model at its own level 1")
    ax.title.set_fontsize(9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="upper left")
    with atomic_path(path) as temporary:
        fig.savefig(temporary, dpi=100)
    plt.close(fig)
    return path


def operating_point_of(points: list[dict], threshold: float) -> dict | None:
    for p in points:
        if math.isclose(p["threshold"], threshold, rel_tol=1e-9):
            return p
    return None
