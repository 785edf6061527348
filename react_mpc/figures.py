"""Figures of a closed-loop run: the risk heat map at the first warning, the trajectories,
the speed and risk profiles, and an animated GIF. Used by the demo; written atomically.

matplotlib is imported inside the functions (with the headless Agg backend) so that
importing the package does not import matplotlib.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ._files import atomic_path
from .risk import assess
from .risk.riskmap import predicted
from .scene import EgoState, Participant
from .sim.geometry import corners

COLOURS = {"react": "tab:red", "human": "tab:blue", "cruise": "tab:green"}


def _atomic_save(fig, path: Path, **kwargs) -> None:
    with atomic_path(path) as temporary:
        fig.savefig(temporary, **kwargs)


def _draw_roads(ax, scenario) -> None:
    for road in (scenario.road.road, scenario.road.crossing):
        if road is None:
            continue
        (low, _), (high, _) = road.boundaries()[0], road.boundaries()[-1]
        c, s = np.cos(road.heading), np.sin(road.heading)
        length = 400.0
        for offset, marking in road.boundaries():
            x0 = road.origin[0] - s * offset - c * length / 2
            y0 = road.origin[1] + c * offset - s * length / 2
            ax.plot([x0, x0 + c * length], [y0, y0 + s * length], color="0.55",
                    ls="--" if marking == "dashed" else "-", lw=0.8, zorder=1)
        band = corners(road.origin[0] - s * (low + high) / 2, road.origin[1] + c * (low + high) / 2, road.heading,
                       length, high - low)
        ax.fill(band[:, 0], band[:, 1], color="0.92", zorder=0)


def _box(ax, x, y, heading, length, width, colour, label=None, alpha=0.9):
    body = corners(x, y, heading, length, width)
    ax.fill(body[:, 0], body[:, 1], facecolor=colour, edgecolor="k", lw=0.6, alpha=alpha, zorder=4, label=label)


def write_figures(runs: dict, out: Path) -> list[Path]:
    """The demo's three figures (with the comparison runs drawn in), written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    main = runs["react"]
    scenario, log = main.scenario, main.log
    written = []
    warned = np.flatnonzero(log.level >= 1)
    k = int(warned[0]) if warned.size else int(np.argmax(log.risk))
    ego = EgoState(x=log.ego[k, 0], y=log.ego[k, 1], heading=log.ego[k, 2], speed=log.ego[k, 3],
                   vehicle=scenario.ego.vehicle)
    others = [Participant(kind=s.initial.kind, x=p[0], y=p[1], heading=p[2], speed=p[3], length=s.initial.length,
                          width=s.initial.width, id=s.initial.id)
              for s, p in zip(scenario.participants, log.participants[k])]
    assessment = main.plans[k].assessment if main.plans[k] is not None else assess(ego, others, scenario.road.road)
    grid = assessment.map

    # 1. Heat map at the first warning (cf. paper Fig. 2, 7–10).
    fig, ax = plt.subplots(figsize=(8, 5))
    _draw_roads(ax, scenario)
    values = np.where(grid.reachable, grid.total, np.nan) / 1e3
    mesh = ax.pcolormesh(grid.world_x, grid.world_y, values, shading="nearest", cmap="inferno", zorder=2, alpha=0.9)
    fig.colorbar(mesh, ax=ax, label="cell risk U_a [kJ]")
    _box(ax, ego.x, ego.y, ego.heading, ego.length, ego.width, COLOURS["react"], "ego")
    for other in others:
        _box(ax, other.x, other.y, other.heading, other.length, other.width, "tab:blue")
        ax.annotate(other.label, (other.x, other.y), fontsize=7, ha="center", va="bottom", zorder=6)
    if assessment.lookahead > 0:  # the warning is for the predicted scene: draw where everyone will be
        tau = assessment.lookahead
        ahead, moved = predicted(ego, tuple(others), scenario.road.road, tau)
        for i, body in enumerate([ahead, *moved]):
            outline = corners(body.x, body.y, body.heading, body.length, body.width)
            ax.plot(*np.vstack([outline, outline[:1]]).T, color="w", ls="--", lw=1.0, zorder=6,
                    label=f"predicted in {tau:.1f} s (risk map)" if i == 0 else None)
    if not np.all(np.isnan(log.plan[k])):
        ax.plot(log.plan[k][:, 0], log.plan[k][:, 1], color="cyan", lw=2, zorder=5, label="planned trajectory")
    reach = max(30.0, 3 * ego.speed + 10)
    ax.set(xlim=(ego.x - reach / 2, ego.x + reach), ylim=(ego.y - reach / 3, ego.y + reach / 3), aspect="equal",
           xlabel="x [m]", ylabel="y [m]",
           title=f"{scenario.name}, t = {log.time[k]:.1f} s: {assessment.message}")
    ax.title.set_fontsize(9)
    ax.legend(loc="upper left", fontsize=8)
    written.append(out / f"{scenario.name}-heatmap.png")
    _atomic_save(fig, written[-1], dpi=110)
    plt.close(fig)

    # 2. Trajectories in the plane.
    fig, ax = plt.subplots(figsize=(9, 4.5))
    _draw_roads(ax, scenario)
    for name, run in runs.items():
        ax.plot(run.log.ego[:, 0], run.log.ego[:, 1], color=COLOURS[name], lw=2, label=f"ego ({name})", zorder=3)
        if run.log.collision >= 0:
            ax.plot(*run.log.ego[-1, :2], "kx", ms=10, mew=2, zorder=6)
    for j, spec in enumerate(scenario.participants):
        ax.plot(log.participants[:, j, 0], log.participants[:, j, 1], color="0.3", lw=1, ls=":", zorder=3)
        _box(ax, *log.participants[-1, j, :3], spec.initial.length, spec.initial.width, "tab:blue", alpha=0.6)
    xs = np.r_[log.ego[:, 0], log.participants[:, :, 0].ravel()]
    ys = np.r_[log.ego[:, 1], log.participants[:, :, 1].ravel()]
    ax.set(xlim=(xs.min() - 5, xs.max() + 5), ylim=(ys.min() - 8, ys.max() + 8), aspect="equal",
           xlabel="x [m]", ylabel="y [m]", title=f"{scenario.name}: trajectories (x: collision)")
    ax.legend(loc="best", fontsize=8)
    written.append(out / f"{scenario.name}-trajectories.png")
    _atomic_save(fig, written[-1], dpi=110)
    plt.close(fig)

    # 3. Speed profiles with t_f and t_w; 4. the runtime-risk curve with thresholds and levels.
    fig, (speed_ax, risk_ax) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for name, run in runs.items():
        speed_ax.plot(run.log.time, run.log.ego[:, 3] * 3.6, color=COLOURS[name], label=f"ego ({name})")
    for j, spec in enumerate(scenario.participants):
        speed_ax.plot(log.time, log.participants[:, j, 3] * 3.6, color="0.4", ls=":", label=spec.initial.id)
    t_f = scenario.annotations.t_f
    t_w = log.time[warned[0]] if warned.size else None
    for ax_ in (speed_ax, risk_ax):
        if t_f is not None:
            ax_.axvline(t_f, color="k", ls="--", lw=0.8)
        if t_w is not None:
            ax_.axvline(t_w, color="tab:orange", lw=1.2)
    speed_ax.set(ylabel="speed [km/h]", title="speeds (dashed: t_f, orange: first warning t_w)")
    speed_ax.legend(fontsize=7, ncol=3)
    risk_ax.plot(log.time, log.risk, color="k", label="R_t")
    for level, colour in ((1, "#ffe08a"), (2, "#ff9c8a")):
        risk_ax.fill_between(log.time, 0, 1.05, where=log.level == level, step="post", color=colour, alpha=0.6,
                             label=f"level {level}")
    t1, t2 = assessment.thresholds
    risk_ax.axhline(t1, color="grey", ls="--", lw=0.8, label="T1', T2'")
    risk_ax.axhline(t2, color="grey", ls="--", lw=0.8)
    risk_ax.set(xlabel="time [s]", ylabel="normalised runtime risk", ylim=(0, 1.05))
    risk_ax.legend(fontsize=7, loc="upper left")
    written.append(out / f"{scenario.name}-profiles.png")
    fig.tight_layout()
    _atomic_save(fig, written[-1], dpi=110)
    plt.close(fig)
    return written


def write_animation(run, out: Path) -> Path:
    """A GIF of the run (Pillow, which matplotlib already depends on)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    scenario, log = run.scenario, run.log
    fig, ax = plt.subplots(figsize=(8, 4))

    def frame(k):
        ax.clear()
        _draw_roads(ax, scenario)
        x, y, heading, speed = log.ego[k]
        _box(ax, x, y, heading, *log.ego_size, COLOURS["react"])
        for j in range(log.participants.shape[1]):
            _box(ax, *log.participants[k, j, :3], *log.participant_sizes[j], "tab:blue")
        if not np.all(np.isnan(log.plan[k])):
            ax.plot(log.plan[k][:, 0], log.plan[k][:, 1], color="cyan", lw=2)
        ax.set(xlim=(x - 20, x + 40), ylim=(y - 15, y + 15), aspect="equal",
               title=f"t = {log.time[k]:.1f} s  level {log.level[k]}  {log.message[k]}")
        ax.title.set_fontsize(8)

    animation = FuncAnimation(fig, frame, frames=range(0, len(log.time), 2))
    path = out / f"{scenario.name}.gif"
    with atomic_path(path) as temporary:
        animation.save(temporary, writer=PillowWriter(fps=int(round(0.5 / log.dt))))
    plt.close(fig)
    return path
