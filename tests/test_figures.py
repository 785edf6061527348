"""The demo's figures say what they should at a glance: every participant drawn and named, legend
entries that can be seen, lanes that stay visible on a long road, REACT's line not hidden by the
comparison run, the crossing car in the GIF's view while the warning is on, and zero-height bars
in the benchmark plot that can be seen. Short runs of the shipped scenarios, simulated once."""

import dataclasses
import re

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.colors import to_rgba  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
from PIL import Image  # noqa: E402

from react_mpc.bench import report  # noqa: E402
from react_mpc.figures import (animation_views, heatmap_figure, profiles_figure, trajectories_figure,  # noqa: E402
                               write_animation)
from react_mpc.sim import HumanDriver, ReactController, load_scenario, simulate  # noqa: E402


def _short(name: str, duration: float):
    return dataclasses.replace(load_scenario(name), duration=duration)


@pytest.fixture(scope="module")
def intersection():
    """REACT and the human driver on the intersection conflict, up to after the warning is over."""
    scenario = _short("intersection", 8.0)
    return {"react": simulate(scenario, ReactController(vehicle=scenario.ego.vehicle)),
            "human": simulate(scenario, HumanDriver(scenario.ego.vehicle))}


@pytest.fixture(scope="module")
def highway():
    scenario = _short("highway_cut_in", 6.0)
    return {"react": simulate(scenario, ReactController(vehicle=scenario.ego.vehicle))}


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _distance(a, b) -> float:
    return float(np.abs(np.subtract(to_rgba(a)[:3], to_rgba(b)[:3])).max())


def _handle_colours(handle) -> list:
    if isinstance(handle, Patch):
        return [handle.get_facecolor(), handle.get_edgecolor()]
    if isinstance(handle, Line2D):
        return [handle.get_color(), handle.get_markerfacecolor()]
    raise AssertionError(f"unexpected legend handle {handle!r}")


def _inside(ax, x, y) -> bool:
    (x0, x1), (y0, y1) = sorted(ax.get_xlim()), sorted(ax.get_ylim())
    return x0 <= x <= x1 and y0 <= y <= y1


def test_heatmap_draws_the_ego_and_every_participant_solid_and_named(intersection):
    run = intersection["react"]
    fig = heatmap_figure(intersection)
    ax = fig.axes[0]
    bodies = {p.get_gid(): p for p in ax.patches if (p.get_gid() or "").startswith("body:")}
    ids = list(run.log.participant_ids)
    assert set(bodies) == {"body:ego"} | {f"body:{i}" for i in ids}
    assert all(p.get_facecolor()[3] == 1.0 for p in bodies.values())  # solid, not a faint outline
    texts = {t.get_text() for t in ax.texts}
    assert set(ids) <= texts and "ego" in texts
    # The crossing car that causes the warning is inside the view, at its place at the first warning.
    k = int(np.flatnonzero(run.log.level >= 1)[0])
    x, y = run.log.participants[k, 0, :2]
    assert _inside(ax, x, y)
    assert np.allclose(bodies["body:B"].get_xy()[:4].mean(axis=0), (x, y))
    # Predicted bodies (the risk map's scene) are dashed outlines with a halo, for the ego and B.
    dashed = [line for line in ax.lines if line.get_linestyle() not in ("-", "None", "none", "")
              and line.get_path_effects()]
    assert len(dashed) >= 2
    assert "cell risk" in fig.axes[1].get_ylabel()  # the colour bar


def test_heatmap_legend_entries_all_differ_from_the_background(intersection):
    fig = heatmap_figure(intersection)
    ax = fig.axes[0]
    legend = fig.legends[0]
    backgrounds = [ax.get_facecolor(), fig.get_facecolor(), legend.get_frame().get_facecolor()]
    assert len(legend.legend_handles) >= 4
    for handle, text in zip(legend.legend_handles, legend.get_texts()):
        visible = [c for c in _handle_colours(handle)
                   if to_rgba(c)[3] > 0 and all(_distance(c, b) > 0.2 for b in backgrounds)]
        assert visible, f"legend entry {text.get_text()!r} is drawn in the background's colour"


def test_highway_trajectories_keep_the_lanes_visible(highway):
    fig = trajectories_figure(highway)
    ax = fig.axes[0]
    fig.canvas.draw()
    lane_width = highway["react"].scenario.road.road.lanes[0].width
    x = np.mean(ax.get_xlim())
    (_, y0), (_, y1) = ax.transData.transform([(x, 0.0), (x, lane_width)])
    assert (y1 - y0) / ax.bbox.height >= 0.12  # a lane is at least an eighth of the plot's height
    assert ax.get_aspect() == 1.0 or "stretched" in ax.get_ylabel()  # a stretched axis says so
    # Time marks: labelled times along the ego's path.
    labels = [t.get_text() for t in ax.texts if re.fullmatch(r"\d+(–\d+)? s", t.get_text())]
    assert len(labels) >= 3


def test_compare_draws_the_react_line_on_top_and_both_visible(intersection):
    fig = trajectories_figure(intersection)
    ax = fig.axes[0]
    paths = {}
    for name, run in intersection.items():
        paths[name] = next(line for line in ax.lines
                           if len(line.get_xdata()) == len(run.log.time)
                           and np.allclose(line.get_xydata(), run.log.ego[:, :2]) and line.get_linestyle() == "-")
    react, human = paths["react"], paths["human"]
    assert react.get_zorder() > human.get_zorder()  # REACT's line on top ...
    assert human.get_linewidth() > react.get_linewidth()  # ... the human's wider line shows beside it
    # Each ego path has its own dots every second (a different marker each).
    markers = {line.get_marker() for line in ax.lines if line.get_linestyle() in ("None", "none")
               and len(line.get_xdata()) == 8}
    assert len(markers) >= 2
    speeds = profiles_figure(intersection).axes[0]
    lines = {line.get_label(): line for line in speeds.lines}
    assert lines["ego (react)"].get_zorder() > lines["ego (human)"].get_zorder()


def test_animation_views_hold_the_crossing_car_while_warning(intersection):
    run = intersection["react"]
    log = run.log
    frames = range(0, len(log.time), 2)
    views = animation_views(log, frames, ratio=1.5, road=run.scenario.road.road)
    assert np.allclose((views[:, 1] - views[:, 0]) / (views[:, 3] - views[:, 2]), 1.5)
    warned = [i for i, k in enumerate(frames) if log.level[k] >= 1]
    assert len(warned) >= 5
    for i in warned:
        k = list(frames)[i]
        xmin, xmax, ymin, ymax = views[i]
        for x, y in (log.participants[k, 0, :2], log.ego[k, :2]):
            assert xmin <= x <= xmax and ymin <= y <= ymax, (log.time[k], x, y, views[i])


def test_animation_is_a_small_gif_with_every_frame(intersection, tmp_path):
    run = intersection["react"]
    path = write_animation(run, tmp_path, step=4)
    assert path.stat().st_size < 3_000_000
    with Image.open(path) as gif:
        assert gif.n_frames == len(range(0, len(run.log.time), 4))


def test_bench_plot_marks_zero_rates_and_writes_its_file(tmp_path):
    summary = [
        {"controller": "aeb", "scenario": "cut_in", "collision_rate": 0.0, "response_false_alarm_rate": 0.3,
         "response_miss_rate": 0.0},
        {"controller": "react", "scenario": "cut_in", "collision_rate": 0.2, "response_false_alarm_rate": 0.0,
         "response_miss_rate": 0.1},
        {"controller": "aeb", "scenario": "free_driving", "collision_rate": 0.0, "response_false_alarm_rate": 0.0,
         "response_miss_rate": None},
        {"controller": "react", "scenario": "free_driving", "collision_rate": 0.0, "response_false_alarm_rate": 0.0,
         "response_miss_rate": None},
    ]
    fig = report._rates_figure(summary)
    for ax, key in zip(fig.axes[:3], ("collision_rate", "response_false_alarm_rate", "response_miss_rate")):
        zero_bars = [bar for bar in ax.patches if bar.get_height() == 0 and bar.get_width() < 0.5]
        marked = [line for line in ax.lines
                  if line.get_marker() not in (None, "None", "") and line.get_markersize() > 2]
        points = np.vstack([line.get_xydata() for line in marked]) if marked else np.empty((0, 2))
        expected = sum(1 for s in summary if s[key] == 0)
        assert len(zero_bars) >= expected
        for bar in zero_bars:
            centre = bar.get_x() + bar.get_width() / 2
            assert np.any(np.isclose(points[:, 0], centre) & np.isclose(points[:, 1], 0.0)), (key, centre)
        assert all(not line.get_clip_on() for line in marked)  # not cut in half by the axes
    assert "n/a" in {t.get_text() for t in fig.axes[2].texts}  # free_driving has no miss rate
    (path,) = report.plot(summary, tmp_path)
    assert path.name == "bench-rates.png" and path.stat().st_size > 10_000
