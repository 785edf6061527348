"""Summary of a results database per controller and scenario family."""

from __future__ import annotations

import csv
import json
import math
import sqlite3
from pathlib import Path

import numpy as np

from .. import __version__
from .._files import atomic_path
from .sweep import connect_readonly


def wilson(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a proportion."""
    if n == 0:
        return (math.nan, math.nan)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def _rows(connection: sqlite3.Connection) -> list[dict]:
    connection.row_factory = sqlite3.Row
    # this package version's runs only: another version's rows are other results
    return [dict(r) for r in connection.execute("SELECT * FROM runs WHERE version = ? ORDER BY controller, scenario, "
                                                "variation, seed", (__version__,))]


def _finite(values) -> list[float]:
    return [v for v in values if v is not None and math.isfinite(v)]


def summarise(rows: list[dict]) -> list[dict]:
    """One summary per (controller, scenario family), from the database rows."""
    groups: dict = {}
    # A scenario file edited between sweeps is another scenario: its rows carry another
    # content hash, and the report names such versions apart (name@hash).
    versions: dict = {}
    for row in rows:
        versions.setdefault(row["scenario"], set()).add(row.get("scenario_hash") or "")
    for row in rows:
        name = row["scenario"]
        if len(versions[name]) > 1:
            name = f"{name}@{(row.get('scenario_hash') or '')[:8]}"
        groups.setdefault((row["controller"], name), []).append(row)
    out = []
    for (controller, scenario), group in sorted(groups.items()):
        ok = [r for r in group if r["status"] == "ok"]
        n = len(ok)
        collisions = sum(bool(r["collision"]) for r in ok)
        avoidable = [r for r in ok if r["avoidable"]]
        hazardous = bool(ok and ok[0]["hazardous"])
        leads = _finite(r["lead_time"] for r in ok)
        responses = _finite(r["response_lead_time"] for r in ok)
        gaps, ttcs = _finite(r["min_gap"] for r in ok), _finite(r["min_ttc"] for r in ok)
        out.append({
            "controller": controller, "scenario": scenario, "hazardous": hazardous, "runs": len(group), "ok": n,
            "failed": len(group) - n,
            "collision_rate": collisions / n if n else math.nan, "collision_ci": wilson(collisions, n),
            "avoidable": len(avoidable),
            "avoidable_collisions": sum(bool(r["collision"]) for r in avoidable),
            # avoidable by UN R157's competent and careful driver (perception and reaction time)
            "preventable": sum(bool(r.get("preventable")) for r in ok),
            "preventable_collisions": sum(bool(r["collision"]) for r in ok if r.get("preventable")),
            "mean_impact_speed": _mean(r["impact_speed"] for r in ok if r["collision"]),
            "false_alarm_rate": sum(bool(r["false_alarm"]) for r in ok) / n if n else math.nan,
            "miss_rate": (sum(bool(r["miss"]) for r in ok) / n if n else math.nan) if hazardous else None,
            "lead_time_mean": float(np.mean(leads)) if leads else None,
            "lead_time_min": float(np.min(leads)) if leads else None,
            # The controller's own reaction (AEB braking, the human braking, REACT's level ≥ 1).
            "response_false_alarm_rate": sum(bool(r["response_false_alarm"]) for r in ok) / n if n else math.nan,
            "response_miss_rate": (sum(bool(r["response_miss"]) for r in ok) / n if n else math.nan)
            if hazardous else None,
            "response_lead_mean": float(np.mean(responses)) if responses else None,
            "min_gap": float(np.min(gaps)) if gaps else None,
            "min_ttc": float(np.min(ttcs)) if ttcs else None,
            "peak_deceleration": max((r["peak_deceleration"] for r in ok), default=None),
            "peak_jerk": max((r["peak_jerk"] for r in ok), default=None),
            "latency_median_ms": float(np.median([r["latency_median_ms"] for r in ok])) if ok else None,
            "latency_p99_ms": float(np.max([r["latency_p99_ms"] for r in ok])) if ok else None,
            # driving quality: means per run, and the share of runs with any needless stop,
            # creep or braking for a threat behind
            **{f"{key}_mean": _mean(r[key] for r in ok)
               for key in ("level_changes", "quick_reversals", "rms_jerk", "time_hard_braking", "progress")},
            # the most level changes one hazard caused (in the stored metrics of newer rows)
            "level_changes_per_hazard_max": max((_stored(r, "level_changes_per_hazard") for r in ok
                                                 if _stored(r, "level_changes_per_hazard") is not None), default=None),
            **{f"{key}_rate": (sum(bool(r[key] and r[key] > _EPS.get(key, 0.0)) for r in ok) / n if n else math.nan)
               for key in ("needless_stop_time", "creep", "rear_braking_time")},
        })
    return out


#: Below these a driving-quality figure counts as none (a planner step, a tenth of a metre).
_EPS = {"needless_stop_time": 0.5 + 1e-9, "creep": 0.1}


def _stored(row: dict, key: str):
    """A metric from a row's stored metrics JSON (None: not stored, an older row)."""
    try:
        return json.loads(row.get("metrics") or "{}").get(key)
    except (TypeError, ValueError):
        return None


def _mean(values) -> float | None:
    finite = _finite(values)
    return float(np.mean(finite)) if finite else None


def report(database: Path) -> list[dict]:
    connection = connect_readonly(database)
    try:
        return summarise(_rows(connection))
    finally:
        connection.close()


def _fmt(value, spec=".2f") -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "—"
    return format(value, spec)


def table(summary: list[dict]) -> str:
    head = (f"{'controller':<13}{'scenario':<23}{'runs':>5}{'fail':>5}{'collision [95% CI]':>22}{'avoid.':>8}{'prev.':>7}{'impact':>7}"
            f"{'FA':>6}{'miss':>6}{'lead mean/min s':>17}{'rFA':>6}{'rmiss':>6}{'rlead':>7}"
            f"{'gap m':>7}{'TTC s':>7}{'decel':>7}{'lat ms':>8}")
    lines = [head, "-" * len(head)]
    for s in summary:
        ci = s["collision_ci"]
        collision = f"{_fmt(s['collision_rate'])} [{_fmt(ci[0])}, {_fmt(ci[1])}]"
        avoid = f"{s['avoidable_collisions']}/{s['avoidable']}" if s["hazardous"] else "—"
        prevent = f"{s['preventable_collisions']}/{s['preventable']}" if s["hazardous"] else "—"
        lead = f"{_fmt(s['lead_time_mean'], '.1f')}/{_fmt(s['lead_time_min'], '.1f')}"
        lines.append(f"{s['controller']:<13}{s['scenario']:<23}{s['runs']:>5}{s['failed']:>5}{collision:>22}{avoid:>8}"
                     f"{prevent:>7}{_fmt(s['mean_impact_speed'], '.1f'):>7}{_fmt(s['false_alarm_rate']):>6}{_fmt(s['miss_rate']):>6}{lead:>17}"
                     f"{_fmt(s['response_false_alarm_rate']):>6}{_fmt(s['response_miss_rate']):>6}"
                     f"{_fmt(s['response_lead_mean'], '+.1f'):>7}{_fmt(s['min_gap'], '.1f'):>7}"
                     f"{_fmt(s['min_ttc'], '.1f'):>7}{_fmt(s['peak_deceleration'], '.1f'):>7}"
                     f"{_fmt(s['latency_median_ms'], '.1f'):>8}")
    lines.append("avoid.: collisions / runs that full braking or acceleration from t_f avoids; prev.: the same for "
                 "runs UN R157's competent and careful driver avoids (perception, 0.75 s reaction, 0.774 g); "
                 "impact: mean impact speed of the collisions [m/s]")
    lines.append("FA, miss, lead: the logged warning level (REACT's as a monitor; the planner's own for react*, drf); "
                 "rFA, rmiss, rlead: the controller's own response (AEB or human braking, planner level >= 1)")
    return "\n".join(lines)


def quality_table(summary: list[dict]) -> str:
    """Driving quality per controller and family (means per run; rates: share of runs)."""
    head = (f"{'controller':<13}{'scenario':<23}{'level chg':>10}{'max/haz':>8}{'reversals':>10}{'RMS jerk':>9}"
            f"{'hard brk s':>11}{'progress':>9}{'stop':>6}{'creep':>6}{'rear brk':>9}")
    lines = [head, "-" * len(head)]
    for s in summary:
        lines.append(f"{s['controller']:<13}{s['scenario']:<23}{_fmt(s['level_changes_mean'], '.1f'):>10}"
                     f"{_fmt(s.get('level_changes_per_hazard_max'), 'd'):>8}{_fmt(s['quick_reversals_mean'], '.2f'):>10}{_fmt(s['rms_jerk_mean'], '.2f'):>9}"
                     f"{_fmt(s['time_hard_braking_mean'], '.2f'):>11}{_fmt(s['progress_mean'], '.2f'):>9}"
                     f"{_fmt(s['needless_stop_time_rate']):>6}{_fmt(s['creep_rate']):>6}"
                     f"{_fmt(s['rear_braking_time_rate']):>9}")
    lines.append("level chg: mean per run; max/haz: the most one hazard caused in any run (a warning episode belongs "
                 "to the participant most often dominant in it); "
                 "reversals: acceleration sign changes within 1 s of the previous; stop, creep, rear brk: share of runs "
                 "with a needless stop (> 0.5 s), creep behind a stopped car (> 0.1 m), braking for a threat behind")
    return "\n".join(lines)


def export_csv(database: Path, path: Path) -> Path:
    """All rows as CSV, written atomically."""
    connection = connect_readonly(database)
    try:
        rows = _rows(connection)
    finally:
        connection.close()
    with atomic_path(path) as temporary, open(temporary, "w", newline="", encoding="utf-8") as handle:
        if rows:
            writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    return path


_RATES = (("collision_rate", "collision rate"), ("response_false_alarm_rate", "response false-alarm rate"),
          ("response_miss_rate", "response miss rate"))


def _rates_figure(summary: list[dict]):
    """The figure of :func:`plot`: one panel per rate, a group of bars per family, one bar per
    controller; a rate of 0 is a dot on the baseline, a rate that does not apply (the miss rate of a
    family without a hazard) "n/a"."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    controllers = sorted({s["controller"] for s in summary})
    scenarios = sorted({s["scenario"] for s in summary})
    index = {(s["controller"], s["scenario"]): s for s in summary}
    colours = {c: plt.get_cmap("tab10")(i % 10) for i, c in enumerate(controllers)}
    fig, axes = plt.subplots(3, 1, figsize=(11, 8.5), sharex=True, layout="constrained")
    width = 0.8 / max(len(controllers), 1)
    centres = np.arange(len(scenarios))
    for ax, (key, label) in zip(axes, _RATES):
        for g in range(0, len(scenarios), 2):  # every other family shaded: which bars belong together
            ax.axvspan(g - 0.5, g + 0.5, color="0.95", zorder=0, lw=0)
        for i, controller in enumerate(controllers):
            xs = centres - 0.4 + (i + 0.5) * width
            values = np.array([np.nan if index.get((controller, s), {}).get(key) is None
                               else float(index[(controller, s)][key]) for s in scenarios])
            ax.bar(xs, values, width, color=colours[controller], label=controller, zorder=2)
            zero = np.isfinite(values) & (values == 0)
            if zero.any():
                ax.plot(xs[zero], np.zeros(zero.sum()), ls="none", marker="o", ms=min(6.0, 120 * width),
                        mfc=colours[controller], mec="k", mew=0.5, clip_on=False, zorder=4, gid=f"zero:{controller}")
        for g, scenario in enumerate(scenarios):
            present = [index[(c, scenario)] for c in controllers if (c, scenario) in index]
            if present and all(s.get(key) is None or (isinstance(s.get(key), float) and math.isnan(s[key]))
                               for s in present):
                ax.text(g, 0.06, "n/a", ha="center", va="bottom", fontsize=7, color="0.4", zorder=3)
        ax.set(ylabel=label, ylim=(0, 1.05), xlim=(-0.5, len(scenarios) - 0.5))
        ax.grid(axis="y", alpha=0.3, zorder=1)
    axes[-1].set_xticks(centres, scenarios, rotation=30, ha="right", fontsize=8)
    handles = [Patch(fc=colours[c], label=c) for c in controllers]
    handles.append(Line2D([], [], ls="none", marker="o", ms=5, mfc="0.6", mec="k", mew=0.5,
                          label="dot on the baseline: rate 0"))
    axes[0].legend(handles=handles, fontsize=8, ncol=len(handles), loc="lower left", bbox_to_anchor=(0.0, 1.01),
                   frameon=False)
    axes[-1].set_xlabel('scenario family ("n/a": no hazard, so no miss rate)', fontsize=8)
    return fig


def plot(summary: list[dict], out: Path) -> list[Path]:
    """Collision rate and the controller's own response false-alarm and miss rates per controller and family."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = _rates_figure(summary)
    path = out / "bench-rates.png"
    with atomic_path(path) as temporary:
        fig.savefig(temporary, dpi=110)
    plt.close(fig)
    return [path]
