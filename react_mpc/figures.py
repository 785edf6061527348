"""Figures of a closed-loop run: the risk heat map at the first warning, the trajectories,
the speed and risk profiles, and an animated GIF. Used by the demo; written atomically.

matplotlib is imported inside the functions (with the headless Agg backend) so that
importing the package does not import matplotlib.

The figure builders (:func:`heatmap_figure`, :func:`trajectories_figure`,
:func:`profiles_figure`) return the matplotlib figure, :func:`write_figures` saves and
closes them; :func:`animation_views` is the GIF's view per frame (a pure function).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ._files import atomic_path, safe_stem
from .risk import assess
from .risk.riskmap import predicted
from .scene import EgoState, Participant
from .sim.geometry import corners

#: Line colour of the ego per controller (others: :data:`_SPARE_COLOURS`).
COLOURS = {"react": "tab:red", "human": "tab:blue", "cruise": "tab:green"}
_SPARE_COLOURS = ("tab:green", "tab:orange", "black")
#: Participants, in scenario order: none of them is a controller's colour or the plan's.
PARTICIPANT_COLOURS = ("tab:purple", "tab:brown", "tab:olive", "tab:pink", "tab:gray", "#8c6d31", "#393b79",
                       "#637939")
#: Warning level 0, 1, 2 (the profiles' bands and the GIF's badge).
LEVEL_COLOURS = ("#c7e9c0", "#ffe08a", "#ff9c8a")
PLAN_COLOUR = "#00c0f0"
DPI = 100


def _controller_colour(name: str, i: int) -> str:
    return COLOURS.get(name, _SPARE_COLOURS[i % len(_SPARE_COLOURS)])


def _participant_colour(j: int) -> str:
    return PARTICIPANT_COLOURS[j % len(PARTICIPANT_COLOURS)]


def _atomic_save(fig, path: Path, **kwargs) -> None:
    with atomic_path(path) as temporary:
        fig.savefig(temporary, **kwargs)


def _halo(colour: str = "white", width: float = 3.0):
    from matplotlib import patheffects

    return [patheffects.Stroke(linewidth=width, foreground=colour), patheffects.Normal()]


# --- geometry of the scene ------------------------------------------------------------------------------------------

def _roads(scenario):
    return list(scenario.road.roads)


def _road_points(road, s, l) -> np.ndarray:
    """World points (n, 2) of road-frame coordinates (s along the road, l to its left)."""
    x, y = road.from_frame(*np.broadcast_arrays(np.asarray(s, float), np.asarray(l, float)))
    return np.stack([x, y], axis=-1).reshape(-1, 2)


def _road_section(road, x, y) -> np.ndarray:
    """Both outer edges of ``road`` abreast of the points (x, y): keeps every lane in a view."""
    s, _ = road.to_frame(np.asarray(x, float), np.asarray(y, float))
    low, high = road.boundaries()[0][0], road.boundaries()[-1][0]
    s = np.ravel(s)
    return np.vstack([_road_points(road, s, low), _road_points(road, s, high)])


def _draw_roads(ax, scenario, extent) -> None:
    """The road bands and their markings, long enough to cover ``extent`` (xmin, xmax, ymin, ymax)."""
    xmin, xmax, ymin, ymax = extent
    for road in _roads(scenario):
        s, _ = road.to_frame(np.array([xmin, xmax, xmin, xmax]), np.array([ymin, ymin, ymax, ymax]))
        margin = 0.1 * (s.max() - s.min()) + 10.0
        ends = np.array([s.min() - margin, s.max() + margin])
        if not road.is_straight:  # a curve is drawn through a point per metre
            ends = np.linspace(ends[0], ends[1], int(min(ends[1] - ends[0], 5000.0)) + 2)
        bounds = road.boundaries()
        low, high = bounds[0][0], bounds[-1][0]
        band = np.vstack([_road_points(road, ends, low), _road_points(road, ends[::-1], high)])
        ax.fill(band[:, 0], band[:, 1], color="0.92", zorder=0, lw=0)
        for offset, marking in bounds:
            line = _road_points(road, ends, offset)
            ax.plot(line[:, 0], line[:, 1], color="0.55", ls="--" if marking == "dashed" else "-", lw=0.8,
                    zorder=1)


def _body(x, y, heading, length, width) -> np.ndarray:
    return corners(float(x), float(y), float(heading), float(length), float(width))


def _box(ax, x, y, heading, length, width, colour, *, gid=None, alpha=1.0, zorder=4, label=None):
    """A vehicle as a filled rectangle with a black edge and a white halo (visible on any background)."""
    from matplotlib.patches import Polygon

    patch = Polygon(_body(x, y, heading, length, width), closed=True, facecolor=colour, edgecolor="k", lw=0.8,
                    alpha=alpha, zorder=zorder, label=label, path_effects=_halo("white", 2.6))
    if gid is not None:
        patch.set_gid(gid)
    ax.add_patch(patch)
    return patch


def _outline(ax, x, y, heading, length, width, colour, *, zorder=6, label=None):
    """A predicted body: dashed in its own colour over a white halo, visible on dark and light cells."""
    body = _body(x, y, heading, length, width)
    closed = np.vstack([body, body[:1]])
    return ax.plot(closed[:, 0], closed[:, 1], color=colour, ls=(0, (3, 2)), lw=1.6, zorder=zorder, label=label,
                   path_effects=_halo("white", 3.6))[0]


def _tag(ax, x, y, heading, length, width, text, colour, *, zorder=8, fontsize=8):
    """A vehicle's id just above its box, in its colour on a white label."""
    top = _body(x, y, heading, length, width)[:, 1].max()
    return ax.annotate(text, (x, top), xytext=(0, 3), textcoords="offset points", ha="center", va="bottom",
                       fontsize=fontsize, color=colour, fontweight="bold", zorder=zorder,
                       bbox=dict(boxstyle="round,pad=0.15", fc="white", ec=colour, lw=0.6, alpha=0.9),
                       annotation_clip=True)


def _bounds(points, pad: float, pad_y: float | None = None) -> tuple[float, float, float, float]:
    points = np.asarray(points, float).reshape(-1, 2)
    points = points[np.all(np.isfinite(points), axis=1)]
    pad_y = pad if pad_y is None else pad_y
    return (points[:, 0].min() - pad, points[:, 0].max() + pad, points[:, 1].min() - pad_y,
            points[:, 1].max() + pad_y)


def _nice_stretch(factor: float) -> float:
    for nice in (1, 1.5, 2, 2.5, 3, 4, 5, 6, 8, 10, 12, 15, 20, 25, 30, 40, 50, 60, 80, 100):
        if nice >= factor:
            return float(nice)
    return float(math.ceil(factor))


def _plane_figure(plt, extent, *, width=7.6, max_height=5.4, min_height=2.6, left=0.8, right=0.3, top=0.6,
                  bottom=1.2, min_figure=7.6):
    """A figure with one axes of ``extent`` in metres: equal scale when that fits, otherwise the y axis
    stretched by a round factor so that the lanes stay visible (said on the axis). Returns fig, ax, stretch."""
    xmin, xmax, ymin, ymax = extent
    dx, dy = xmax - xmin, ymax - ymin
    w, h, stretch = width, width * dy / dx, 1.0
    if h > max_height:
        w, h = max(max_height * dx / dy, 3.0), max_height
    elif h < min_height:
        stretch = _nice_stretch(min_height / h)
        h *= stretch
    spare = max(0.0, min_figure - (left + w + right))
    left, right = left + spare / 2, right + spare / 2
    fig = plt.figure(figsize=(left + w + right, bottom + h + top))
    W, H = fig.get_size_inches()
    ax = fig.add_axes((left / W, bottom / H, w / W, h / H))
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect(stretch, adjustable="datalim" if stretch == 1.0 and h >= max_height else "box")
    ax.set_xlabel("x [m]")
    if stretch == 1.0:
        ax.set_ylabel("y [m]")
    else:
        ax.set_ylabel(f"y [m]  (stretched ×{stretch:g})")
        ax.text(0.995, 0.985, f"y axis stretched ×{stretch:g}: not to scale", transform=ax.transAxes, ha="right",
                va="top", fontsize=7, color="0.35", style="italic", zorder=9)
    return fig, ax, stretch


def _time_marks(ax, xy, time, colour, *, side=1, every=1.0, label_every: float | None = 2.0, marker="o",
                size=4.0, zorder=7, fmt="{:g} s", spacing=18.0, label_zero=True, taken: list | None = None):
    """Dots on a track every ``every`` seconds, labelled every ``label_every`` (grouped where the
    vehicle stood still: "5–7 s"), on the ``side`` (+1 left, −1 right of the motion), or on the
    other side where a label in ``taken`` (display boxes, shared between tracks) is in the way, or
    left out where both are. Call this after the axes' limits and aspect are set."""
    taken = [] if taken is None else taken
    xy, time = np.asarray(xy, float), np.asarray(time, float)
    if len(time) < 2:
        return []
    dt = float(np.median(np.diff(time)))

    def at(period):
        phase = time / period
        return np.flatnonzero(np.abs(phase - np.round(phase)) < 0.5 * dt / period + 1e-9)

    dots = at(every)
    ax.plot(xy[dots, 0], xy[dots, 1], ls="none", marker=marker, ms=size, mfc=colour, mec="white", mew=0.7,
            zorder=zorder)
    if label_every is None:
        return []
    ax.apply_aspect()
    display = ax.transData.transform(xy)
    groups: list[list[int]] = []
    for i in at(label_every):
        if not label_zero and abs(time[i]) < 1e-9:
            continue
        if groups and np.hypot(*(display[i] - display[groups[-1][0]])) < spacing:
            groups[-1].append(i)
        else:
            groups.append([i])
    texts = []
    for group in groups:
        i = group[0]
        ahead = display[min(i + 3, len(xy) - 1)] - display[max(i - 3, 0)]
        if np.hypot(*ahead) < 1e-6:  # standing: the direction it last moved in
            moved = np.flatnonzero(np.hypot(*(display[1:] - display[:-1]).T) > 1e-3)
            ahead = (display[moved[-1] + 1] - display[moved[-1]]) if moved.size else np.array([1.0, 0.0])
        ahead = ahead / np.hypot(*ahead)
        first, last = time[group[0]], time[group[-1]]
        text = fmt.format(first) if len(group) == 1 else fmt.format(first).replace(" s", "") + "–" + fmt.format(last)
        # The label's box in display pixels (7 pt type): free on this side, else on the other, else none.
        pixels = ax.figure.dpi / 72.0
        half = np.array([0.5 * 4.3 * len(text) + 2.0, 6.0]) * pixels
        for s in (side, -side):
            normal = s * np.array([-ahead[1], ahead[0]]) * 9.0
            centre = display[i] + normal * pixels
            if not any(np.all(np.abs(centre - c) < half + h) for c, h in taken):
                break
        else:
            continue
        taken.append((centre, half))
        texts.append(ax.annotate(text, xy[i], xytext=tuple(normal), textcoords="offset points", ha="center",
                                 va="center", fontsize=7, color=colour, zorder=zorder + 1, annotation_clip=True,
                                 bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.75)))
    return texts


def _scene_at(scenario, log, k):
    ego = EgoState(x=log.ego[k, 0], y=log.ego[k, 1], heading=log.ego[k, 2], speed=max(float(log.ego[k, 3]), 0.0),
                   vehicle=scenario.ego.vehicle)
    others = [Participant(kind=s.initial.kind, x=p[0], y=p[1], heading=p[2], speed=max(float(p[3]), 0.0),
                          length=s.initial.length, width=s.initial.width, id=s.initial.id)
              for s, p in zip(scenario.participants, log.participants[k])]
    return ego, others


def first_warning_index(log) -> int:
    """The step of the first warning (level ≥ 1), or of the highest risk when there is none."""
    warned = np.flatnonzero(np.asarray(log.level) >= 1)
    return int(warned[0]) if warned.size else int(np.nanargmax(np.nan_to_num(log.risk, nan=-1.0)))


def _ids(scenario, log) -> list[str]:
    return [str(s.initial.id if s.initial.id is not None else f"#{j}") for j, s in enumerate(scenario.participants)]


def _cell_edges(centres: np.ndarray) -> np.ndarray:
    """Corners (m+1, n+1) of the cells of a regular grid given by its centres (m, n)."""
    a = np.asarray(centres, float)
    for axis in (0, 1):
        a = np.moveaxis(a, axis, 0)
        if a.shape[0] >= 2:
            a = np.concatenate([2 * a[:1] - a[1:2], a, 2 * a[-1:] - a[-2:-1]])
        else:
            a = np.concatenate([a, a, a])
        a = np.moveaxis(0.5 * (a[1:] + a[:-1]), 0, axis)
    return a


# --- 1. the heat map --------------------------------------------------------------------------------------------------

def heatmap_figure(runs: dict):
    """The risk map at the first warning (cf. paper Fig. 2, 7–10): the cells' risk, the ego and every
    participant near it at that time (solid, labelled), where the risk map predicts them (dashed),
    the planned trajectory and the last seconds of every track."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    main = runs["react"]
    scenario, log = main.scenario, main.log
    ids = _ids(scenario, log)
    k = first_warning_index(log)
    ego, others = _scene_at(scenario, log, k)
    plan_obj = main.plans[k] if main.plans and k < len(main.plans) else None
    assessment = plan_obj.assessment if plan_obj is not None else assess(ego, others, scenario.road.road)
    grid = assessment.map
    tau = assessment.lookahead
    if tau > 0:
        ahead, moved = predicted(ego, tuple(others), scenario.road.road, tau)
    else:
        ahead, moved = None, ()

    # Who is in view: every participant near the ego, and the one the warning is about.
    reach = max(40.0, 4.0 * ego.speed)
    past = slice(max(0, k - int(round(2.0 / log.dt))), k + 1)
    before = slice(past.start, k)  # the dots: 1 and 2 s before
    dominant = int(log.dominant[k])
    near = [j for j, o in enumerate(others)
            if math.hypot(o.x - ego.x, o.y - ego.y) <= reach or j == dominant]
    points = [_body(ego.x, ego.y, ego.heading, ego.length, ego.width)]
    points += [_body(others[j].x, others[j].y, others[j].heading, others[j].length, others[j].width) for j in near]
    if ahead is not None:
        points.append(_body(ahead.x, ahead.y, ahead.heading, ahead.length, ahead.width))
        points += [_body(moved[j].x, moved[j].y, moved[j].heading, moved[j].length, moved[j].width) for j in near]
    edges_x, edges_y = _cell_edges(grid.world_x), _cell_edges(grid.world_y)
    points += [np.c_[edges_x.ravel(), edges_y.ravel()], log.plan[k], log.ego[past, :2]]
    points += [log.participants[past, j, :2] for j in near]
    points = np.vstack(points)
    points = points[np.all(np.isfinite(points), axis=1)]
    extent = _bounds(np.vstack([points, _road_section(scenario.road.road, points[:, 0], points[:, 1])]), pad=3.0,
                     pad_y=2.0)

    fig, ax, stretch = _plane_figure(plt, extent, width=7.0, right=1.3, top=0.75, bottom=1.25)
    _draw_roads(ax, scenario, extent)

    # Risk cells: the reachable cells with some risk (the rest of the grid is left blank, outlined).
    values = np.where(grid.reachable, grid.total, np.nan) / 1e3
    peak = np.nanmax(values) if np.any(np.isfinite(values)) else 0.0
    shown = np.where(values > 0.005 * peak, values, np.nan) if peak > 0 else values
    mesh = ax.pcolormesh(edges_x, edges_y, np.ma.masked_invalid(shown), shading="flat", cmap="inferno",
                         vmin=0.0, vmax=max(peak, 1e-9), zorder=2, alpha=0.95)
    rim_x, rim_y = (np.r_[e[0, :], e[1:, -1], e[-1, -2::-1], e[-2::-1, 0]] for e in (edges_x, edges_y))
    ax.plot(rim_x, rim_y, color="0.25", lw=0.8, ls=":", zorder=3)
    cax = fig.add_axes((ax.get_position().x1 + 0.25 / fig.get_size_inches()[0], ax.get_position().y0,
                        0.18 / fig.get_size_inches()[0], ax.get_position().height))
    fig.colorbar(mesh, cax=cax, label="cell risk $U_a$ [kJ]")

    # The last seconds of every track (dots every 1 s), under the bodies.
    ax.plot(log.ego[past, 0], log.ego[past, 1], color=COLOURS["react"], lw=1.0, alpha=0.8, zorder=3)
    for j in near:
        ax.plot(log.participants[past, j, 0], log.participants[past, j, 1], color=_participant_colour(j), lw=1.0,
                alpha=0.8, zorder=3)

    # Predicted bodies, bodies now, labels.
    if ahead is not None:
        _outline(ax, ahead.x, ahead.y, ahead.heading, ahead.length, ahead.width, COLOURS["react"])
        for j in near:
            m = moved[j]
            _outline(ax, m.x, m.y, m.heading, m.length, m.width, _participant_colour(j))
    _box(ax, ego.x, ego.y, ego.heading, ego.length, ego.width, COLOURS["react"], gid="body:ego", zorder=5)
    _tag(ax, ego.x, ego.y, ego.heading, ego.length, ego.width, "ego", COLOURS["react"])
    for j in near:
        o = others[j]
        _box(ax, o.x, o.y, o.heading, o.length, o.width, _participant_colour(j), gid=f"body:{ids[j]}", zorder=5)
        _tag(ax, o.x, o.y, o.heading, o.length, o.width, ids[j], _participant_colour(j))

    plan = log.plan[k]
    has_plan = not np.all(np.isnan(plan))
    if has_plan:
        ax.plot(plan[:, 0], plan[:, 1], color=PLAN_COLOUR, lw=2.2, zorder=4.5, path_effects=_halo("black", 4.0))
        plan_dt = plan_obj.dt if plan_obj is not None else log.dt
        _time_marks(ax, plan[1:], np.arange(1, len(plan)) * plan_dt, PLAN_COLOUR, side=-1, every=1.0, label_every=1.0,
                    fmt="+{:g} s", size=4.5, label_zero=False)
    _time_marks(ax, log.ego[before, :2], log.time[before] - log.time[k], COLOURS["react"], every=1.0,
                label_every=None, size=3.5)
    for j in near:
        track = log.participants[past, j, :2]
        if np.hypot(*(track[-1] - track[0])) < 0.5:  # standing: its dots would hide under its box
            continue
        _time_marks(ax, log.participants[before, j, :2], log.time[before] - log.time[k], _participant_colour(j),
                    every=1.0, label_every=None, size=3.5)

    handles = [Patch(fc=COLOURS["react"], ec="k", label=f"ego at t = {log.time[k]:.1f} s")]
    handles += [Patch(fc=_participant_colour(j), ec="k", label=f"{ids[j]} at t = {log.time[k]:.1f} s") for j in near]
    if ahead is not None:
        handles.append(Line2D([], [], color="0.2", ls=(0, (3, 2)), lw=1.6,
                              label=f"predicted in {tau:.1f} s (the risk map's scene)"))
    if has_plan:
        handles.append(Line2D([], [], color=PLAN_COLOUR, lw=2.2, marker="o", ms=4.5, mec="white",
                              path_effects=_halo("black", 4.0), label="planned trajectory (dots every 1 s)"))
    handles.append(Line2D([], [], color="0.35", lw=1.0, marker="o", ms=3.5, mec="white",
                          label="last 2 s (dots every 1 s)"))
    handles.append(Line2D([], [], color="0.25", lw=0.8, ls=":", label="risk-map grid (blank: no risk)"))
    fig.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, 0.005), ncol=3, fontsize=7.5,
               frameon=False)
    hidden = [ids[j] for j in range(len(others)) if j not in near]
    if hidden:
        ax.text(0.005, 0.985, f"farther than {reach:.0f} m, not shown: {', '.join(hidden)}", transform=ax.transAxes,
                ha="left", va="top", fontsize=7, color="0.35", zorder=9)
    warned = int(log.level[k]) >= 1
    fig.suptitle(f"{scenario.name}: REACT's risk map at t = {log.time[k]:.1f} s "
                 f"({'first warning, level %d' % log.level[k] if warned else 'highest risk, no warning'})\n"
                 f"{assessment.message}", fontsize=9, y=1 - 0.08 / fig.get_size_inches()[1], va="top")
    return fig


# --- 2. the trajectories ----------------------------------------------------------------------------------------------

def _draw_order(runs: dict) -> list[str]:
    """REACT's run last (on top)."""
    return [name for name in runs if name != "react"] + (["react"] if "react" in runs else [])


def trajectories_figure(runs: dict):
    """Every run's ego path and every participant's path, dots every 1 s with the time every 2 s
    (where vehicles were at the same time), the bodies at the end; y stretched on long roads."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    main = runs["react"]
    scenario, log = main.scenario, main.log
    ids = _ids(scenario, log)
    names = list(runs)
    # The view: the ego paths and the participants while they are near one of the egos, all lanes.
    points = [run.log.ego[:, :2] for run in runs.values()]
    near_end = np.zeros(log.participants.shape[1], bool)
    for j in range(log.participants.shape[1]):
        near = np.zeros(len(log.time), bool)
        for run in runs.values():
            n = min(len(run.log.time), len(log.time))
            near[:n] |= np.hypot(*(log.participants[:n, j, :2] - run.log.ego[:n, :2]).T) <= 60.0
        points.append(log.participants[near, j, :2])
        near_end[j] = near[-1]
    for j in range(log.participants.shape[1]):
        if near_end[j]:
            points.append(_body(*log.participants[-1, j, :3], *log.participant_sizes[j]))
    for run in runs.values():
        points.append(_body(*run.log.ego[-1, :3], *run.log.ego_size))
    points = np.vstack(points)
    points = np.vstack([points, _road_section(scenario.road.road, points[:, 0], points[:, 1])])
    extent = _bounds(points, pad=4.0, pad_y=3.0)
    fig, ax, stretch = _plane_figure(plt, extent, bottom=1.15)
    _draw_roads(ax, scenario, extent)

    for j in range(log.participants.shape[1]):
        colour = _participant_colour(j)
        ax.plot(log.participants[:, j, 0], log.participants[:, j, 1], color=colour, lw=1.3, zorder=3)
        _box(ax, *log.participants[-1, j, :3], *log.participant_sizes[j], colour, alpha=0.55, zorder=4)
        _tag(ax, *log.participants[-1, j, :3], *log.participant_sizes[j], ids[j], colour)
    order = _draw_order(runs)
    for name in order:
        run, colour = runs[name], _controller_colour(name, names.index(name))
        top = name == "react"
        ax.plot(run.log.ego[:, 0], run.log.ego[:, 1], color=colour, lw=2.0 if top else 4.5,
                alpha=1.0 if top else 0.45, zorder=5 if top else 4, solid_capstyle="round")
        _box(ax, *run.log.ego[-1, :3], *run.log.ego_size, colour, alpha=0.55, zorder=4)
        if run.log.collision >= 0:
            ax.plot(*run.log.ego[-1, :2], "kx", ms=11, mew=2.5, zorder=9)
    # Time marks: REACT's labels left of its motion, the others' right, the participants' where free.
    taken: list = []
    for name in ["react"] + [n for n in order if n != "react"]:
        run, colour = runs[name], _controller_colour(name, names.index(name))
        _time_marks(ax, run.log.ego[:, :2], run.log.time, colour, side=1 if name == "react" else -1,
                    marker="o" if name == "react" else "s", size=4.5 if name == "react" else 5.0, taken=taken,
                    zorder=8 if name == "react" else 7)
    for j in range(log.participants.shape[1]):
        _time_marks(ax, log.participants[:, j, :2], log.time, _participant_colour(j), side=-1, marker="D",
                    size=3.8, taken=taken)

    handles = [Line2D([], [], color=_controller_colour(n, names.index(n)), lw=2.0 if n == "react" else 4.5,
                      alpha=1.0 if n == "react" else 0.45, label=f"ego ({n})") for n in names]
    handles += [Line2D([], [], color=_participant_colour(j), lw=1.3, label=ids[j])
                for j in range(log.participants.shape[1])]
    handles.append(Line2D([], [], color="0.3", ls="none", marker="o", ms=4.5, mec="white",
                          label="dots: every 1 s; labels: time"))
    handles.append(Patch(fc="0.6", ec="k", alpha=0.55, label=f"at the end (t = {log.time[-1]:.0f} s)"))
    if any(run.log.collision >= 0 for run in runs.values()):
        handles.append(Line2D([], [], color="k", ls="none", marker="x", ms=9, mew=2.5, label="collision"))
    fig.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, 0.005),
               ncol=min(len(handles), max(2, int(fig.get_size_inches()[0] // 2.1))), fontsize=8, frameon=False)
    fig.suptitle(f"{scenario.name}: trajectories", fontsize=10, y=1 - 0.1 / fig.get_size_inches()[1], va="top")
    return fig


# --- 3. speed and risk profiles ---------------------------------------------------------------------------------------

def profiles_figure(runs: dict):
    """Speeds with t_f and the first warning t_w; REACT's runtime risk with its thresholds and levels."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    main = runs["react"]
    scenario, log = main.scenario, main.log
    ids = _ids(scenario, log)
    names = list(runs)
    warned = np.flatnonzero(log.level >= 1)
    fig, (speed_ax, risk_ax) = plt.subplots(2, 1, figsize=(9.5, 6), sharex=True, layout="constrained")
    for name in _draw_order(runs):
        run, colour = runs[name], _controller_colour(name, names.index(name))
        top = name == "react"
        speed_ax.plot(run.log.time, run.log.ego[:, 3] * 3.6, color=colour, lw=2.0 if top else 3.5,
                      alpha=1.0 if top else 0.6, zorder=3 if top else 2, label=f"ego ({name})")
    for j in range(log.participants.shape[1]):
        speed_ax.plot(log.time, log.participants[:, j, 3] * 3.6, color=_participant_colour(j), ls=":", lw=1.5,
                      label=ids[j])
    t_f = scenario.annotations.t_f
    t_w = log.time[warned[0]] if warned.size else None
    for ax_ in (speed_ax, risk_ax):
        if t_f is not None:
            ax_.axvline(t_f, color="k", ls="--", lw=0.9, label="$t_f$: hazard begins" if ax_ is speed_ax else None)
        if t_w is not None:
            ax_.axvline(t_w, color="tab:orange", lw=1.4,
                        label=f"$t_w$ = {t_w:.1f} s: first warning" if ax_ is speed_ax else None)
    speed_ax.set(ylabel="speed [km/h]", title=f"{scenario.name}: speeds and REACT's runtime risk")
    speed_ax.set_ylim(bottom=0)
    speed_ax.legend(*_react_first(speed_ax), fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    speed_ax.grid(alpha=0.3)

    for level in sorted({int(v) for v in log.level} & {1, 2}):
        risk_ax.fill_between(log.time, 0, 1.05, where=log.level == level, step="post", color=LEVEL_COLOURS[level],
                             alpha=0.8, lw=0, label=f"level {level} (react run)")
    for name in _draw_order(runs):
        run = runs[name]
        top = name == "react"
        risk_ax.plot(run.log.time, run.log.risk, color="k" if top else _controller_colour(name, names.index(name)),
                     lw=1.6 if top else 1.2, ls="-" if top else "--", zorder=3 if top else 2,
                     label=f"$R_t$ ({name} run)")
    t1, t2 = main.plans[warned[0]].assessment.thresholds if warned.size and main.plans[warned[0]] is not None \
        else _thresholds(scenario, log)
    risk_ax.axhline(t1, color="0.4", ls="--", lw=0.8, label="thresholds $T_1'$, $T_2'$")
    risk_ax.axhline(t2, color="0.4", ls="--", lw=0.8)
    risk_ax.set(xlabel="time [s]", ylabel="normalised runtime risk", ylim=(0, 1.05))
    risk_ax.legend(*_react_first(risk_ax), fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    risk_ax.grid(alpha=0.3)
    return fig


def _react_first(ax):
    """The axes' legend entries with the REACT run's first (it is drawn last, on top)."""
    handles, labels = ax.get_legend_handles_labels()
    order = sorted(range(len(labels)), key=lambda i: (0 if "react" in labels[i] else 1, i))
    return [handles[i] for i in order], [labels[i] for i in order]


def _thresholds(scenario, log) -> tuple[float, float]:
    ego, others = _scene_at(scenario, log, first_warning_index(log))
    return assess(ego, others, scenario.road.road).thresholds


def write_figures(runs: dict, out: Path) -> list[Path]:
    """The demo's three figures (with the comparison runs drawn in), written atomically into
    ``out`` under the scenario's name (as a file stem: ``_files.safe_stem``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    name = safe_stem(runs["react"].scenario.name)
    written = []
    for suffix, build in (("heatmap", heatmap_figure), ("trajectories", trajectories_figure),
                          ("profiles", profiles_figure)):
        fig = build(runs)
        written.append(out / f"{name}-{suffix}.png")
        _atomic_save(fig, written[-1], dpi=DPI)
        plt.close(fig)
    return written


# --- 4. the animation -------------------------------------------------------------------------------------------------

def animation_views(log, frames, *, reach: float = 50.0, ratio: float | None = 2.0, pad: float = 4.0,
                    min_width: float = 40.0, window: float = 1.0, road=None) -> np.ndarray:
    """The view (xmin, xmax, ymin, ymax) of each frame: the ego, every participant within ``reach``
    of it and, while a warning is on, the participant it is about, over ``window`` seconds either
    side (so the view changes slowly and a vehicle is in view before it matters); every lane of
    ``road`` abreast of the ego; at least ``min_width`` wide, widened to the axes' ``ratio``
    (width / height; None: not widened)."""
    frames = np.asarray(list(frames), int)
    steps = len(log.time)
    raw = np.empty((steps, 4))
    ego_l, ego_w = np.asarray(log.ego_size, float)
    half = 0.5 * math.hypot(ego_l, ego_w)
    sizes = np.asarray(log.participant_sizes, float).reshape(-1, 2)
    for k in range(steps):
        pts = [log.ego[k, :2] + half * np.array([[-1, -1], [1, 1]])]
        if road is not None:
            pts.append(_road_section(road, log.ego[k, 0], log.ego[k, 1]))
        if log.participants.shape[1]:
            distance = np.hypot(*(log.participants[k, :, :2] - log.ego[k, :2]).T)
            keep = distance <= reach
            if log.level[k] >= 1 and 0 <= log.dominant[k] < len(keep):
                keep[int(log.dominant[k])] = True
            for j in np.flatnonzero(keep):
                r = 0.5 * math.hypot(*sizes[j])
                pts.append(log.participants[k, j, :2] + r * np.array([[-1, -1], [1, 1]]))
        pts = np.vstack(pts)
        raw[k] = (pts[:, 0].min(), pts[:, 0].max(), pts[:, 1].min(), pts[:, 1].max())
    w = max(int(round(window / log.dt)), 0)
    union = np.empty_like(raw)
    for k in range(steps):
        chunk = raw[max(0, k - w):k + w + 1]
        union[k] = (chunk[:, 0].min(), chunk[:, 1].max(), chunk[:, 2].min(), chunk[:, 3].max())
    h = max(w // 2, 0)
    smooth = np.array([union[max(0, k - h):k + h + 1].mean(axis=0) for k in range(steps)])
    views = np.empty((len(frames), 4))
    for i, k in enumerate(frames):
        xmin, xmax, ymin, ymax = smooth[k] + np.array([-pad, pad, -pad, pad])
        cx, cy = 0.5 * (xmin + xmax), 0.5 * (ymin + ymax)
        if ratio is None:
            width, height = max(xmax - xmin, min_width), ymax - ymin
        else:
            width = max(xmax - xmin, min_width, (ymax - ymin) * ratio)
            height = width / ratio
        views[i] = (cx - width / 2, cx + width / 2, cy - height / 2, cy + height / 2)
    return views


def write_animation(run, out: Path, *, step: int = 2, progress=None) -> Path:
    """A GIF of the run, every ``step``-th step in real time (Pillow, which matplotlib already
    depends on): the view follows the ego and the participants near it; the badge on top gives
    the time, the warning level (its colour) and REACT's message."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from PIL import Image
    from matplotlib.patches import Patch

    scenario, log = run.scenario, run.log
    ids = _ids(scenario, log)
    frames = list(range(0, len(log.time), step))
    # The axes' shape: the typical shape of the views, between 1.2:1 and 2.4:1.
    loose = animation_views(log, frames, ratio=None, road=scenario.road.road)
    ratio = float(np.clip(np.median((loose[:, 1] - loose[:, 0]) / (loose[:, 3] - loose[:, 2])), 1.2, 3.2))
    ax_w = 7.0 if ratio >= 1.6 else 5.8
    ncol = 4 if ax_w >= 7.0 else 3
    entries = 1 + len(ids) + 2 + 3
    left, right, top = 0.75, 0.25, 0.8
    bottom = 0.55 + 0.2 * math.ceil(entries / ncol)
    ax_h = ax_w / ratio
    width_in, height_in = left + ax_w + right, bottom + ax_h + top
    views = animation_views(log, frames, ratio=ratio, road=scenario.road.road)
    fig = plt.figure(figsize=(width_in, height_in), dpi=80)
    ax = fig.add_axes((left / width_in, bottom / height_in, ax_w / width_in, ax_h / height_in))
    handles = [Patch(fc=COLOURS["react"], ec="k", label="ego (REACT planner)")]
    handles += [Patch(fc=_participant_colour(j), ec="k", label=ids[j]) for j in range(len(ids))]
    handles += [Line2D([], [], color=PLAN_COLOUR, lw=2.2, path_effects=_halo("black", 4.0),
                       label="planned trajectory"),
                Line2D([], [], color="0.35", lw=1.0, label="last 2 s")]
    handles += [Patch(fc=LEVEL_COLOURS[level], ec="0.3", label=f"warning level {level}") for level in (0, 1, 2)]
    legend = fig.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, 0.0), ncol=ncol,
                        fontsize=8, frameon=False)
    badge = fig.text(0.5, 1 - 0.1 / height_in, "", ha="center", va="top", fontsize=9.5,
                     bbox=dict(boxstyle="round,pad=0.35", fc=LEVEL_COLOURS[0], ec="0.3"))
    trail = int(round(2.0 / log.dt))
    n = log.participants.shape[1]

    # The artists are made once and moved from frame to frame (clearing the axes costs more).
    scene = (views[:, 0].min(), views[:, 1].max(), views[:, 2].min(), views[:, 3].max())
    _draw_roads(ax, scenario, scene)
    ax.set(xlabel="x [m]", ylabel="y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    trails = [ax.plot([], [], color=COLOURS["react"], lw=1.2, alpha=0.7, zorder=3)[0]]
    trails += [ax.plot([], [], color=_participant_colour(j), lw=1.2, alpha=0.7, zorder=3)[0] for j in range(n)]
    plan_line = ax.plot([], [], color=PLAN_COLOUR, lw=2.2, zorder=4.5, path_effects=_halo("black", 4.0))[0]
    ego_box = _box(ax, *log.ego[0, :3], *log.ego_size, COLOURS["react"], zorder=7)
    boxes = [_box(ax, *log.participants[0, j, :3], *log.participant_sizes[j], _participant_colour(j), zorder=5)
             for j in range(n)]
    tags = [_tag(ax, *log.participants[0, j, :3], *log.participant_sizes[j], ids[j], _participant_colour(j))
            for j in range(n)]

    def frame(i):
        k = frames[i]
        xmin, xmax, ymin, ymax = views[i]
        past = slice(max(0, k - trail), k + 1)
        trails[0].set_data(log.ego[past, 0], log.ego[past, 1])
        ego_box.set_xy(_body(*log.ego[k, :3], *log.ego_size))
        for j in range(n):
            trails[j + 1].set_data(log.participants[past, j, 0], log.participants[past, j, 1])
            body = _body(*log.participants[k, j, :3], *log.participant_sizes[j])
            boxes[j].set_xy(body)
            tags[j].xy = (log.participants[k, j, 0], body[:, 1].max())
        plan_line.set_data(log.plan[k][:, 0], log.plan[k][:, 1])
        ax.set(xlim=(xmin, xmax), ylim=(ymin, ymax))
        level = int(log.level[k])
        colour = LEVEL_COLOURS[min(max(level, 0), 2)]
        for spine in ax.spines.values():
            spine.set_edgecolor("0.3" if level <= 0 else colour)
            spine.set_linewidth(1.0 if level <= 0 else 4.0)
        plan = run.plans[k] if run.plans and k < len(run.plans) else None
        held = plan is not None and plan.assessment.level < level
        mode = f"   planner: {log.note[k]}" if str(log.note[k]) else ""
        message = f"REACT now level {plan.assessment.level}: {log.message[k]}" if held else str(log.message[k])
        badge.set_text(f"{scenario.name}   t = {log.time[k]:4.1f} s   warning level {level}"
                       f"{' (held by the planner)' if held else ''}{mode}\n{message}")
        badge.get_bbox_patch().set_facecolor(colour)

    # Each frame drawn once (matplotlib's FuncAnimation draws every frame twice); the legend, the
    # same in every frame and apart from the axes, drawn in the first and copied into the others.
    images, legend_pixels = [], None
    for i in range(len(frames)):
        frame(i)
        fig.canvas.draw()
        pixels = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
        if legend_pixels is None:
            box = legend.get_window_extent()
            height, width = pixels.shape[:2]
            rows = slice(max(0, int(height - box.y1) - 1), min(height, int(height - box.y0) + 2))
            cols = slice(max(0, int(box.x0) - 1), min(width, int(box.x1) + 2))
            legend_pixels = pixels[rows, cols].copy()
            legend.set_visible(False)
        else:
            pixels[rows, cols] = legend_pixels
        images.append(Image.fromarray(pixels))
        if progress is not None:  # progress(done, total) of the frames drawn
            progress(len(images), len(frames))
    plt.close(fig)
    path = out / f"{safe_stem(scenario.name)}.gif"
    with atomic_path(path) as temporary:
        images[0].save(temporary, format="GIF", save_all=True, append_images=images[1:], loop=0,
                       duration=max(20, int(round(1000 * step * log.dt))))
    return path
