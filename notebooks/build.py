"""Build the notebooks of this folder from the cell sources below and execute them on a
Jupyter kernel (nbclient, the ``python3`` kernel of ipykernel), so the stored outputs —
printed text, figures — are a real kernel's: ``python notebooks/build.py [NAME ...]``.

* ``quickstart.ipynb`` — the assessment, the planner and the closed loop in a few cells.
* ``paper_figures.ipynb`` — the paper's Fig. 2, Fig. 3–4, Table 4 and Fig. 7–10 computed
  with this project; every figure is also saved as PNG in ``notebooks/figures/``.

``tests/test_notebooks.py`` re-executes every notebook on a kernel and compares what it
prints with what is stored (lines with wall-clock timings excepted), so a change of the
package that changes a number shown here fails the tests until the notebooks are rebuilt.
Needs the test extra (``pip install -e ".[test]"``: nbclient, nbformat, ipykernel).
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

QUICKSTART = [
("markdown", "# react-mpc quickstart\n\nREACT's risk assessment, the risk-aware planner and the closed-loop simulator in a few cells. "
             "This notebook is built and executed on a Jupyter kernel by `notebooks/build.py` and re-executed by "
             "`tests/test_notebooks.py`."),
("code", '''from react_mpc import EgoState, Participant, Planner, Road, assess

road = Road.straight(lanes=2)                                   # lane 0 at y = 0, lane 1 to its left
ego = EgoState(x=0.0, y=0.0, heading=0.0, speed=13.9)          # 50 km/h
parked = Participant(kind="car", x=24.0, y=0.0, heading=0.0, speed=0.0)

a = assess(ego, [parked], road, desired_speed=13.9)
print(a.level, a.direction, round(a.risk, 2), a.message)'''),
("code", '''planner = Planner()
plan = planner.step(ego, [parked], road, desired_speed=13.9)
print(plan.mode, plan.status, plan.controls[0].round(2), f"{plan.solve_time * 1e3:.1f} ms")
print("planned speeds [m/s]:", plan.states[::5, 3].round(1))'''),
("markdown", "## Closed loop: the paper's intersection conflict\n\nThe same planner, stepped by the simulator on `scenarios/intersection.toml`; the human driver without warning for comparison."),
("code", '''from react_mpc.sim import HumanDriver, ReactController, load_scenario, metrics, simulate

scenario = load_scenario("intersection")
runs = {"react": simulate(scenario, ReactController()), "human": simulate(scenario, HumanDriver())}
for name, run in runs.items():
    m = metrics(scenario, run.log)
    print(f"{name:>6}: collision {m['collision']}, first warning {m['first_warning_time']}, min gap {m['min_gap']:.2f} m")'''),
("code", '''import matplotlib.pyplot as plt

fig, ax = plt.subplots(figsize=(7, 3.2), layout="constrained")  # constrained: no label is clipped
style = {"human": dict(color="tab:blue", lw=3.5, alpha=0.6), "react": dict(color="tab:red", lw=2)}
for name in ("human", "react"):                                 # REACT's line last, on top
    run = runs[name]
    ax.plot(run.log.time, run.log.ego[:, 3] * 3.6, label=f"ego ({name})", **style[name])
first_warning = runs["react"].log.time[runs["react"].log.level >= 1][0]
ax.axvline(first_warning, color="tab:orange", lw=1.2, label=f"first warning, t = {first_warning:.1f} s")
ax.set(xlabel="time [s]", ylabel="ego speed [km/h]", title="intersection conflict: ego speed", ylim=(0, None))
ax.grid(alpha=0.3)
ax.legend(loc="lower right", fontsize=8)
plt.show()'''),
]

PAPER_FIGURES = [
("markdown", """# The paper's figures and Table 4, reproduced with react-mpc

Huang et al., *REACT: Runtime-Enabled Active Collision-avoidance Technique for Autonomous Driving*
(`/work/shared/reference/REACT-paper.md` in the project's workspace): §3.1 (the risk field, Fig. 2) and §4 (Fig. 3–4 on highD,
Table 4 and Fig. 7–10 on the test track), computed with this project's code and its **default** parameter sets
(`models/risk.toml [default]`, `models/baselines.toml`, `models/drivers.toml`).

* The paper's Fig. 3–4 use highD recordings and Fig. 7–10 / Table 4 real drivers on a test track; here the same
  situations are the shipped scenario files (`scenarios/*.toml`) in the closed-loop simulator, with the modelled
  human driver (`HumanDriver`: IDM until a conflict ahead is perceived, then braking after 1.2 s) as the paper's
  "without warning" condition and the REACT planner (`ReactController`) as the "with REACT" condition.
* **Δt_wf = t_w − t_f** (paper, §4.3): t_f is when the conflict vehicle changes state (the scenario's annotation),
  t_w REACT's first warning (level ≥ 1). The paper reports REACT warning *earlier* than the driver's own reaction
  (t_w < t_d), so a **smaller Δt_wf is an earlier warning**; negative would be a warning before t_f (a false alarm).
* Every figure is saved in `notebooks/figures/` (`paper_fig*.png`). The notebook is built and executed on a Jupyter
  kernel by `notebooks/build.py` and re-executed by `tests/test_notebooks.py`, which compares every printed line
  with the stored output (only the wall-clock line at the end is exempt): the printed numbers are the checked ones."""),
("code", '''import os
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import react_mpc

started = time.perf_counter()
# Figures go to figures/ beside this notebook, whether the kernel runs in notebooks/ or in the
# repository root; PAPER_FIGURES_DIR overrides that (the tests write to a temporary folder).
here = Path("notebooks") if Path("notebooks", "paper_figures.ipynb").exists() else Path(".")
FIGURES = Path(os.environ.get("PAPER_FIGURES_DIR", here / "figures"))
FIGURES.mkdir(parents=True, exist_ok=True)
plt.rcParams.update({"figure.dpi": 72, "savefig.dpi": 100, "axes.grid": True, "grid.alpha": 0.3, "font.size": 9})


def save(fig, name):
    """Save a figure as notebooks/figures/<name> (100 dpi) and say so."""
    fig.savefig(FIGURES / name)
    print(f"saved figures/{name}")


print(f"react-mpc {react_mpc.__version__}, risk parameter set 'default'")'''),
("markdown", """## Fig. 2 — the risk field around each type of participant, and the road field

REACT's interaction field U_ij (eq. 1–5) is evaluated with `react_mpc.risk.field.participant_field` on a 60 m × 16 m
grid around one participant at the origin heading +x (east), for each type of `models/participants.toml`
(λ: car 1.0, truck 1.5, pedestrian 0.8, cyclist 0.8, static obstacle 1.0; each with its default mass and body).
The field is the risk energy [J] an ego (the sedan, 4.5 m × 1.8 m, 1500 kg) would meet *at that point, moving with
a given velocity*, so it depends on the ego's motion as well as the participant's. Three cases:

1. the participant **stopped**, the ego driving east at 10 m/s (it approaches the participant from behind);
2. the participant at **10 m/s** east, the ego at the same 10 m/s (no relative motion: only the kinetic-energy term ½λm|v_j|²);
3. the participant at **10 m/s** east, the ego at rest (the paper's Fig. 2(b)/(c): the field stretched along the motion).

The default set keeps the relative-speed term for a stopped participant and floors the ellipse axes at half the
summed footprints (`stationary_fix`, see `react_mpc/risk/field.py`): with the printed eq. 5 a stopped car carries no risk at all."""),
("code", '''import dataclasses

from matplotlib.colors import LogNorm
from matplotlib.patches import Rectangle

from react_mpc import EgoState, Participant, Road, assess, risk_parameters
from react_mpc.risk.field import NUMPY, participant_field
from react_mpc.risk.riskmap import participant_rows

params = risk_parameters("default")
sedan = EgoState(x=0.0, y=0.0, heading=0.0, speed=0.0)       # the ego's body and mass
KINDS = ("car", "truck", "pedestrian", "cyclist", "static_obstacle")
CASES = {  # name: (participant speed, ego speed) [m/s], both heading east
    "stopped; ego at 10 m/s": (0.0, 10.0),
    "10 m/s; ego at 10 m/s": (10.0, 10.0),
    "10 m/s; ego at rest": (10.0, 0.0),
}
xs, ys = np.linspace(-30.0, 30.0, 481), np.linspace(-8.0, 8.0, 129)   # 0.125 m
X, Y = np.meshgrid(xs, ys)


def field_around(participant, ego_speed):
    """U_ij [J] on the grid for an ego driving east at ego_speed at every grid point."""
    row = participant_rows((participant,))[0]
    return participant_field(X, Y, (ego_speed, 0.0), (sedan.length, sedan.width), row, params.field, NUMPY)


fields, peaks = {}, {}
for kind in KINDS:
    for case, (speed, ego_speed) in CASES.items():
        if kind == "static_obstacle" and speed > 0:
            continue  # a static obstacle does not move
        p = Participant(kind=kind, x=0.0, y=0.0, heading=0.0, speed=speed)
        fields[kind, case] = (p, field_around(p, ego_speed))
        peaks[kind, case] = float(fields[kind, case][1].max())

print(f"Fig. 2 — peak of U_ij on the grid [kJ] (sedan ego; beta = {params.field.beta:g})")
print(f"{'type':<16}{'lambda':>7}{'mass kg':>9}" + "".join(f"{c:>24}" for c in CASES))
for kind in KINDS:
    p = fields[kind, "stopped; ego at 10 m/s"][0]
    cells = "".join(f"{peaks[kind, c] / 1e3:>24,.1f}" if (kind, c) in peaks else f"{'-':>24}" for c in CASES)
    print(f"{kind:<16}{p.severity:>7.1f}{p.mass:>9,.0f}{cells}")'''),
("code", '''norm = LogNorm(vmin=1e2, vmax=max(peaks.values()))
fig, axes = plt.subplots(len(KINDS), len(CASES), figsize=(12, 7.4), sharex=True, sharey=True, layout="constrained")
for i, kind in enumerate(KINDS):
    for j, case in enumerate(CASES):
        ax = axes[i, j]
        ax.set_aspect("equal")
        if (kind, case) not in fields:
            ax.text(0.5, 0.5, "a static obstacle does not move", ha="center", va="center", transform=ax.transAxes)
            ax.grid(False)
            continue
        p, u = fields[kind, case]
        image = ax.pcolormesh(X, Y, np.where(u >= norm.vmin, u, np.nan), norm=norm, cmap="inferno_r", shading="nearest")
        ax.add_patch(Rectangle((-p.length / 2, -p.width / 2), p.length, p.width, fill=False, ec="tab:cyan", lw=1.5))
        if p.speed > 0:
            ax.annotate("", xy=(p.length / 2 + 6, 0), xytext=(p.length / 2, 0),
                        arrowprops=dict(arrowstyle="->", color="tab:cyan", lw=1.5))
        ax.text(0.01, 0.96, f"peak {peaks[kind, case] / 1e3:,.0f} kJ", transform=ax.transAxes, va="top", fontsize=8,
                bbox=dict(fc="white", ec="none", alpha=0.8, pad=1))
        if i == 0:
            ax.set_title(f"participant {case}\\n(ego heading east)")
        if j == 0:
            ax.set_ylabel(f"{kind.replace('_', ' ')}\\n(λ {p.severity:g}, {p.mass:,.0f} kg)\\ny [m]")
        if i == len(KINDS) - 1:
            ax.set_xlabel("x [m] (participant heading east, →)")
fig.colorbar(image, ax=axes, shrink=0.6, label="interaction field U_ij [J] (log scale; white: < 100 J)")
fig.suptitle("Fig. 2 — REACT's interaction risk field around each type of participant (default parameters)")
save(fig, "paper_fig2_participant_fields.png")
plt.show()'''),
("markdown", """**Which type yields more risk at equal mass and speed?** The field is linear in λ_j·m_j (eq. 4–5), so at equal
mass and speed the type enters only through λ — and through the body, which floors the ellipse axes. Below, the
same 1500 kg participant at 5 m/s is placed 10 m (bumper to bumper) ahead of an ego at 10 m/s on a three-lane road,
once with the car's body for every type (λ alone) and once with each type's own body. `assess` gives the mean cell
risk Ū of Ω (eq. 9), R_t and the level of the scene *now* (the preview switched off, so every type is compared on the
same scene), and with the default 3 s preview the level and the look-ahead τ of the predicted scene that sets it."""),
("code", '''road3 = Road.straight(lanes=3, lane_width=3.5)                 # lanes centred at y = 0, 3.5, 7 m
ego = EgoState(x=0.0, y=3.5, heading=0.0, speed=10.0)           # middle lane
now_only = params.replace(preview_time=0.0)                     # the current scene only


def ahead(kind, gap=10.0, speed=5.0, **body):
    p = Participant(kind=kind, x=0.0, y=3.5, heading=0.0, speed=speed, **body)
    return dataclasses.replace(p, x=ego.length / 2 + gap + p.length / 2)


print("1500 kg at 5 m/s, 10 m ahead of an ego at 10 m/s (same lane); scene now | with the 3 s preview:")
print(f"{'type':<16}{'body':<12}{'peak U [kJ]':>12}{'mean U [kJ]':>12}{'R_t':>7}{'level':>6}  |{'level':>6}{'at tau':>8}")
equal = {}
for body in ("car's", "own"):
    for kind in KINDS:
        size = dict(length=4.5, width=1.8) if body == "car's" else {}
        p = ahead(kind, mass=1500.0, **size)
        a, full = assess(ego, [p], road3, desired_speed=10.0, parameters=now_only), assess(ego, [p], road3, desired_speed=10.0)
        equal[kind, body] = a
        print(f"{kind:<16}{body:<12}{a.map.total.max() / 1e3:>12,.1f}{a.raw_risk / 1e3:>12,.1f}{a.risk:>7.3f}{a.level:>6}"
              f"  |{full.level:>6}{full.lookahead:>6.1f} s")
for body in ("car's", "own"):
    car, truck = equal["car", body], equal["truck", body]
    print(f"truck / car, {body} body: mean risk x{truck.raw_risk / car.raw_risk:.2f}, R_t {truck.risk:.3f} vs {car.risk:.3f} "
          f"-> the truck yields more risk: {truck.raw_risk > car.raw_risk}")
default_truck = assess(ego, [ahead("truck")], road3, desired_speed=10.0, parameters=now_only)
print(f"a truck of its default 12 t there: mean risk {default_truck.raw_risk / 1e3:,.1f} kJ, "
      f"R_t {default_truck.risk:.3f}, level {default_truck.level}")'''),
("markdown", """**The road field** (eq. 6–7) across a two- and a three-lane road (3.5 m lanes, dashed inner markings, solid edges) as a
function of the ego centre's lateral position, for the default set (`road_field = "band"`: zero while the ego's body is
inside a lane, a spring while it overlaps a marking or leaves the road) and the paper's eq. 7 as printed
(`risk_parameters("paper")`: in each lane the sum of two springs from its boundaries, a parabola that is lowest —
but not zero — at the lane centre and jumps at every marking). Below, REACT's ego-centred risk map Ω
(`assess(...).map`: cell centres `world_x`, `world_y`, risks `total`, cells on the road `reachable`) for an ego at
10 m/s in the middle lane with a car stopped 10 m ahead."""),
("code", '''from react_mpc.risk.field import boundary_weights, road_field

paper = risk_parameters("paper")


def road_profile(road, speed, p):
    offsets, markings = zip(*road.boundaries())
    lateral = np.linspace(offsets[0] - 1.0, offsets[-1] + 1.0, 1201)
    u = road_field(lateral, speed, sedan.mass, sedan.width, offsets, boundary_weights(markings, p.field), p.field, NUMPY)
    return lateral, u, offsets, markings


fig = plt.figure(figsize=(11, 7.2), layout="constrained")
top, bottom = fig.subfigures(2, 1, height_ratios=[1.1, 1])
profile_axes = top.subplots(1, 2, sharey=True)
print("Fig. 2 — road field U_E,a [kJ] at 10 m/s (ego centre position):")
for ax, lanes in zip(profile_axes, (2, 3)):
    road = Road.straight(lanes=lanes, lane_width=3.5)
    for name, p, ls in (("default (band)", params, "-"), ("paper eq. 7", paper, "--")):
        for speed, colour in ((10.0, "tab:blue"), (20.0, "tab:red")):
            lateral, u, offsets, markings = road_profile(road, speed, p)
            ax.plot(lateral, u / 1e3, ls=ls, color=colour, lw=1.8 if ls == "-" else 1.3,
                    label=f"{name}, ego {speed:.0f} m/s")
            if speed == 10.0 and lanes == 3:
                at = lambda y: float(np.interp(y, lateral, u)) / 1e3
                print(f"  {name:<15} middle lane centre {at(3.5):6.1f}, body touching its left marking "
                      f"{at(5.25 - sedan.width / 2):6.1f}, centre on the marking {at(5.25):6.1f}, "
                      f"centre on the road edge {at(offsets[-1]):6.1f}")
    for offset, marking in zip(offsets, markings):
        ax.axvline(offset, color="0.35", lw=1.2, ls="-" if marking != "dashed" else (0, (4, 3)))
    ax.set(title=f"{lanes}-lane road (grey: markings, solid edges, dashed inner)",
           xlabel="ego centre's lateral position y [m] (lanes centred at 0, 3.5, 7 m)", ylim=(0, 300))
profile_axes[0].set_ylabel("road field U_E,a [kJ]")
profile_axes[1].legend(fontsize=8, loc="upper center", ncols=2)
top.suptitle("Fig. 2 (road) — the road-constrained field across the road (sedan ego, 1500 kg)")

ego = EgoState(x=0.0, y=3.5, heading=0.0, speed=10.0)
stopped = Participant(kind="car", x=ego.length / 2 + 10.0 + 2.25, y=3.5, heading=0.0, speed=0.0)
a = assess(ego, [stopped], road3, desired_speed=10.0)
m = a.map
ax = bottom.subplots()
shown = np.where(m.reachable, m.total, np.nan) / 1e3
mesh = ax.pcolormesh(m.world_x, m.world_y, shown, cmap="inferno_r", shading="nearest")
for body, colour in ((ego, "tab:red"), (stopped, "tab:purple")):
    ax.add_patch(Rectangle((body.x - body.length / 2, body.y - body.width / 2), body.length, body.width,
                           fill=False, ec=colour, lw=2))
ax.text(ego.x, ego.y, "ego", ha="center", va="center", color="tab:red")
ax.text(stopped.x, stopped.y + 1.3, "stopped car", ha="center", va="bottom", color="tab:purple")
for offset, marking in road3.boundaries():
    ax.axhline(offset, color="0.4", lw=1, ls="-" if marking != "dashed" else (0, (4, 3)))
ax.set(xlim=(-18, 20), ylim=(-2.2, 9.2), aspect="equal", xlabel="x [m]", ylabel="y [m]",
       title=f"REACT's risk map Ω (assess().map.total, {m.total.shape[1]} × {m.total.shape[0]} cells, on the ego lane): "
             f"R_t = {a.risk:.2f}, level {a.level}, d* = {a.direction}")
bottom.colorbar(mesh, ax=ax, label="cell risk [kJ]", shrink=0.8)
save(fig, "paper_fig2_road_field_and_map.png")
plt.show()
print(f"risk map: {m.total.shape[1]} x {m.total.shape[0]} cells, R_t {a.risk:.3f}, level {a.level}, d* {a.direction}, "
      f"lookahead {a.lookahead:.1f} s; {a.message}")'''),
("markdown", """## Fig. 3–4 — five risk models on a highway cut-in and a chain-braking scene

The paper compares TTC, THW, RSS, DRF and REACT on two highD scenes. Here: `scenarios/highway_cut_in.toml` (three
lanes, 100 km/h; the former lead leaves left while a car 25 km/h slower cuts in from the right at t_f = 1 s) and
`scenarios/highway_chain_braking.toml` (90 km/h; the lead brakes hard to 30 km/h at t_f = 3 s, a follower behind the
ego), driven by the human driver without warning. `react_mpc.bench.warning_study.build_episode` records the scenes the
driver saw and `scores(scene, params)` gives every model's (score, level) on each — the inputs of the project's
warnings study (`python -m react_mpc.bench warnings`), with each model at its own thresholds
(`models/baselines.toml`; REACT at T1'/T2' of eq. 11).

**Normalisation for plotting.** Each score s rises with danger (REACT Ū/E_ref over −ln(1−T1'), 1/TTC, 1/THW,
d_min/gap for RSS, DRF's perceived risk) and has its own level-1 threshold θ₁. The curves show
**n = 1 − (1 − T1)^(s/θ₁)** with T1 = 0.3: every model's level-1 threshold is at the same height 0.3, n is in [0, 1),
and for REACT n *is* its runtime risk R_t whenever T1' = T1 (Δv = 0). The bottom panel shows each model's level."""),
("code", '''from matplotlib.colors import ListedColormap

from react_mpc.bench.warning_study import MODELS, build_episode, scores
from react_mpc.figures import LEVEL_COLOURS

MODEL_COLOURS = {"REACT": "tab:red", "TTC": "tab:blue", "THW": "tab:green", "RSS": "tab:purple", "DRF": "tab:orange"}


def normalised(score, model):
    ratio = np.clip(np.asarray(score, float) / MODELS[model].warning, 0.0, 1e6)
    return 1.0 - (1.0 - params.warning.T1) ** ratio


def first_at(times, levels, level):
    hit = np.flatnonzero(levels >= level)
    return float(times[hit[0]]) if hit.size else None


def fmt(t, t_f=None):
    if t is None:
        return "-"
    return f"{t:.1f} s" if t_f is None else f"{t:.1f} s ({t - t_f:+.1f})"


highway, react_rt = {}, {}
for name, label in (("highway_cut_in", "Fig. 3 — highway cut-in"), ("highway_chain_braking", "Fig. 4 — highway chain braking")):
    episode = build_episode(f"scenario:{name}")
    rows = [scores(scene, params) for scene in episode.scenes]
    times = np.array([scene.time for scene in episode.scenes])
    score = {m: np.array([r[m][0] for r in rows]) for m in MODELS}
    level = {m: np.array([r[m][1] for r in rows]) for m in MODELS}
    highway[name] = (label, episode, times, score, level)
    t_f = episode.t_f
    print(f"{label} ({name}): t_f = {t_f:.1f} s, {len(times)} scenes, human driver without warning")
    print(f"  {'model':<6}{'first level 1 (- t_f)':>24}{'first level 2 (- t_f)':>24}{'time at level >= 1':>20}  warns before t_f")
    for m in MODELS:
        l1, l2 = first_at(times, level[m], 1), first_at(times, level[m], 2)
        dwell = np.count_nonzero(level[m] >= 1) * (times[1] - times[0])
        early = bool(np.any(level[m][times < t_f - 1e-9] >= 1))
        print(f"  {m:<6}{fmt(l1, t_f):>24}{fmt(l2, t_f):>24}{dwell:>18.1f} s  {early}")
    react = [assess(s.ego, s.participants, s.road, braking=s.braking, desired_speed=s.desired_speed, parameters=params)
             for s in episode.scenes]
    react_rt[name] = np.array([a.risk for a in react])
    k = int(np.argmax(react_rt[name]))
    print(f"  REACT's highest R_t {react[k].risk:.3f} at {times[k]:.1f} s, where T1' = {react[k].thresholds[0]:.3f} "
          f"(ego at {episode.scenes[k].ego.speed * 3.6:.0f} km/h, desired {episode.scenes[k].desired_speed * 3.6:.0f} km/h)")'''),
("code", '''level_map = ListedColormap(LEVEL_COLOURS)
for number, name in ((3, "highway_cut_in"), (4, "highway_chain_braking")):
    label, episode, times, score, level = highway[name]
    t_f = episode.t_f
    fig, axes = plt.subplot_mosaic([["xy", "xy"], ["speed", "risk"], ["speed", "levels"]], figsize=(11, 7.4),
                                   layout="constrained", height_ratios=[1, 1.2, 0.8])
    ego_xy = np.array([[s.ego.x, s.ego.y] for s in episode.scenes])
    others = np.array([[[p.x, p.y, p.speed] for p in s.participants] for s in episode.scenes])
    ids = [str(p.id) for p in episode.scenes[0].participants]
    colours = ["tab:blue", "tab:olive", "tab:brown"]
    ax = axes["xy"]
    ax.plot(ego_xy[:, 0], ego_xy[:, 1], color="tab:red", lw=2.5, label="ego (human driver)")
    for j, pid in enumerate(ids):
        ax.plot(others[:, j, 0], others[:, j, 1], color=colours[j], lw=2, label=pid.replace("_", " "))
    every = slice(0, None, 20)   # a dot every 2 s
    ax.scatter(ego_xy[every, 0], ego_xy[every, 1], color="tab:red", s=14, zorder=3)
    for j in range(len(ids)):
        ax.scatter(others[every, j, 0], others[every, j, 1], color=colours[j], s=14, zorder=3)
    for offset in (0.0, 3.75, 7.5, 11.25):
        ax.axhline(offset - 1.875, color="0.5", lw=1, ls=(0, (4, 3)) if 0 < offset < 11.25 else "-")
    ax.set(xlabel="x [m] (dots every 2 s)", ylabel="y [m]", ylim=(-2.5, 10), title="(a) trajectories (y stretched)")
    ax.legend(fontsize=8, loc="upper left", ncols=4)
    ax = axes["speed"]
    ax.plot(times, [s.ego.speed * 3.6 for s in episode.scenes], color="tab:red", lw=2.5, label="ego")
    for j, pid in enumerate(ids):
        ax.plot(times, others[:, j, 2] * 3.6, color=colours[j], lw=1.8, label=pid.replace("_", " "))
    ax.axvline(t_f, color="black", ls="--", lw=1, label=f"t_f = {t_f:.1f} s")
    ax.set(xlabel="time [s]", ylabel="speed [km/h]", title="(b) speeds")
    ax.legend(fontsize=8)
    ax = axes["risk"]
    for m in MODELS:
        ax.plot(times, normalised(score[m], m), color=MODEL_COLOURS[m], lw=2.2 if m == "REACT" else 1.5, label=m)
    ax.plot(times, react_rt[name], color="tab:red", ls="--", lw=1, label="REACT R_t, unscaled")
    ax.axhline(params.warning.T1, color="0.3", ls=":", lw=1.2, label="each model's level-1 threshold")
    ax.axvline(t_f, color="black", ls="--", lw=1)
    ax.set(ylabel="normalised risk n [-]", ylim=(0, 1.5), yticks=np.linspace(0, 1, 6),
           title="(c) risk, n = 1 − (1 − T1)^(score / threshold)")
    ax.legend(fontsize=7, ncols=3, loc="upper center")
    ax.tick_params(labelbottom=False)
    ax = axes["levels"]
    grid = np.array([level[m] for m in MODELS])
    dt = times[1] - times[0]
    ax.imshow(grid, aspect="auto", cmap=level_map, vmin=0, vmax=2, interpolation="nearest",
              extent=(times[0] - dt / 2, times[-1] + dt / 2, len(MODELS) - 0.5, -0.5))
    ax.set_yticks(range(len(MODELS)), list(MODELS))
    ax.axvline(t_f, color="black", ls="--", lw=1)
    ax.sharex(axes["risk"])
    ax.grid(False)
    ax.set(xlabel="time [s]", title="(d) level: green 0 safe, yellow 1 warning, red 2 emergency")
    fig.suptitle(f"{label}: five risk models on the same scenes ({name}, human driver without warning)")
    save(fig, f"paper_fig{number}_{name}.png")
    plt.show()'''),
("markdown", """## Table 4 — warning time, false alarms and misses

The paper's four test-track cases are `car_following_braking` (CF), `cut_in` (CI), `rear_approaching` (RV) and
`intersection` (IC) (Table 3); its normal driving is here `free_driving`, `steady_following`, `adjacent_close`,
`overtaken` and the NGSIM I-80 replay `ngsim_following`. Each runs twice: the REACT planner
(`simulate(scenario, ReactController())`, scored with `metrics`: the warning it acted on) and the human driver
without warning (`HumanDriver`). REACT is also scored as a *monitor* of the human-driven run, as in the calibration
study (`react_mpc.bench.calibration.scenario_episodes` + `first_warning`). The human's own Δt_df = t_d − t_f
(t_d: first braking for the hazard, `response_lead_time`) is the paper's human row."""),
("code", '''from react_mpc.bench.calibration import first_warning, scenario_episodes
from react_mpc.bench.warning_study import build_episode
from react_mpc.sim import HumanDriver, ReactController, load_scenario, metrics, simulate

HAZARDS = {"CF": "car_following_braking", "CI": "cut_in", "RV": "rear_approaching", "IC": "intersection"}
NORMAL = ("free_driving", "steady_following", "adjacent_close", "overtaken", "ngsim_following")
PAPER = {"CF": (2.3, 2.7), "CI": (1.7, 0.6), "RV": (2.7, 0.8), "IC": (4.4, 4.8)}   # Table 4: REACT, human [s]

scenarios, runs, results = {}, {}, {}
for name in (*HAZARDS.values(), *NORMAL):
    scenario = scenarios[name] = load_scenario(name)
    runs[name] = {"react": simulate(scenario, ReactController()), "human": simulate(scenario, HumanDriver(scenario.ego.vehicle))}
    results[name] = {k: metrics(scenario, run.log) for k, run in runs[name].items()}
episodes = {e.name: e for e in scenario_episodes([*HAZARDS.values(), *NORMAL])}
# scenario_episodes leaves out the NGSIM replay (the calibration scores the NGSIM chains instead): the same recording of
# the human-driven run for it, by the warnings study's build_episode
episodes["ngsim_following"] = build_episode("scenario:ngsim_following")
monitor = {name: first_warning(episodes[name], params) for name in (*HAZARDS.values(), *NORMAL)}


def lead(dt):
    return "-" if dt is None else f"{dt:+.1f}"


print("Table 4 — warning time [s]; Δt_wf = t_w − t_f, smaller = earlier (negative: before t_f)")
print(f"{'case':<5}{'t_f':>5}{'paper REACT':>13}{'REACT planner':>15}{'REACT monitor':>15}{'paper human':>13}{'human Δt_df':>13}"
      f"  human without warning")
for case, name in HAZARDS.items():
    t_f = scenarios[name].annotations.t_f
    r, h = results[name]["react"], results[name]["human"]
    log = runs[name]["human"].log
    outcome = f"collides at {log.collision_time:.1f} s" if h["collision"] else f"min gap {h['min_gap']:.2f} m"
    if h["first_response_time"] is None:
        outcome = "never brakes, " + outcome
    print(f"{case:<5}{t_f:>5.1f}{PAPER[case][0]:>13.1f}{lead(r['lead_time']):>15}"
          f"{lead(None if monitor[name] is None else monitor[name] - t_f):>15}{PAPER[case][1]:>13.1f}"
          f"{lead(h['response_lead_time']):>13}  {outcome}")
planner_fa = [n for n in (*HAZARDS.values(), *NORMAL) if results[n]["react"]["false_alarm"]]
planner_miss = [n for n in HAZARDS.values() if results[n]["react"]["miss"]]
planner_hit = [n for n in (*HAZARDS.values(), *NORMAL) if results[n]["react"]["collision"]]
monitor_fa = [n for n, t in monitor.items() if t is not None and (not episodes[n].hazardous or t < episodes[n].t_f - 1e-9)]
monitor_miss = [n for n, t in monitor.items() if episodes[n].hazardous and t is None]
human_fa = [n for n in (*HAZARDS.values(), *NORMAL) if results[n]["human"]["response_false_alarm"]]
human_miss = [n for n in HAZARDS.values() if results[n]["human"]["response_miss"]]
human_hit = [n for n in (*HAZARDS.values(), *NORMAL) if results[n]["human"]["collision"]]
print(f"false alarms (any warning in normal driving or before t_f) — paper REACT 0 %, human 25 %:")
print(f"  REACT planner {len(planner_fa)}/{len(results)} runs {planner_fa}; REACT monitor {len(monitor_fa)}/{len(monitor)} "
      f"{monitor_fa}; human braking {len(human_fa)}/{len(results)} {human_fa}")
print(f"misses (no timely warning in a hazard) — paper REACT 0 %, human 25 %:")
print(f"  REACT planner {len(planner_miss)}/4 {planner_miss}; REACT monitor {len(monitor_miss)}/4 {monitor_miss}; "
      f"human braking {len(human_miss)}/4 {human_miss}")
print(f"collisions: REACT planner {len(planner_hit)}/{len(results)} {planner_hit}; human without warning "
      f"{len(human_hit)}/{len(results)} {human_hit}")
for n in monitor_fa:
    e = episodes[n]
    scene = next(s for s in e.scenes if s.time == monitor[n])
    a = assess(scene.ego, scene.participants, scene.road, braking=scene.braking, desired_speed=scene.desired_speed)
    print(f"  monitor's false alarm in {n} at {monitor[n]:.1f} s: {a.message!r} (R_t {a.risk:.2f}, T1' {a.thresholds[0]:.2f}, "
          f"scene {a.lookahead:.1f} s ahead)")
# The recorded scenes carry S_brake = 0 (the recorder does not pass the driver's pedal on); the simulator's own
# monitor of HumanDriver (log.level) feeds the pedal as S_brake (eq. 11). Do they agree?
same = all(monitor[n] == results[n]["human"]["first_warning_time"] for n in monitor)
print(f"first warnings of the recorded scenes = the simulator's monitor of the human (with its pedal): {same}")'''),
("markdown", """## Fig. 7–10 — speed, gap and risk with and without REACT

For each case, the human driver without warning (blue) and the REACT planner (red): the ego's speed and the conflict
vehicle's, the gap between their bodies (`log.clearance`), and the normalised runtime risk R_t (`log.risk`: REACT
as a monitor in the human run, the planner's own assessment in the REACT run) with the base thresholds T1 = 0.3,
T2 = 0.7 (eq. 11 moves them with Δv and S_brake). Marked: t_f, REACT's first warning t_w (planner run), and the
human's braking t_d."""),
("code", '''FIGURE_NAMES = {"CF": (7, "car-following braking"), "CI": (8, "cut-in"), "RV": (9, "rear-approaching"),
                "IC": (10, "intersection conflict")}
for case, name in HAZARDS.items():
    number, title = FIGURE_NAMES[case]
    human, react = runs[name]["human"].log, runs[name]["react"].log
    h, r = results[name]["human"], results[name]["react"]
    t_f = scenarios[name].annotations.t_f
    other = str(human.participant_ids[0])
    fig, axes = plt.subplots(3, 1, figsize=(10, 7.4), sharex=True, layout="constrained")
    outside = dict(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax = axes[0]
    ax.plot(human.time, human.ego[:, 3] * 3.6, color="tab:blue", lw=3.5, alpha=0.6, label="ego, human without warning")
    ax.plot(react.time, react.ego[:, 3] * 3.6, color="tab:red", lw=1.8, label="ego, REACT planner")
    ax.plot(human.time, human.participants[:, 0, 3] * 3.6, color="0.25", ls="--", lw=1.3, label=f"conflict vehicle ({other})")
    ax.set(ylabel="speed [km/h]", ylim=(0, None), title=f"Fig. {number} — {title} ({name})")
    ax.legend(**outside)
    ax = axes[1]
    ax.plot(human.time, human.clearance[:, 0], color="tab:blue", lw=3.5, alpha=0.6, label="human without warning")
    ax.plot(react.time, react.clearance[:, 0], color="tab:red", lw=1.8, label="REACT planner")
    if h["collision"]:
        ax.plot(human.collision_time, 0.0, "X", color="black", ms=10, clip_on=False,
                label=f"collision (human), t = {human.collision_time:.1f} s")
    ax.set(ylabel=f"gap to {other} [m]\\n(body to body)", ylim=(0, None))
    ax.legend(**outside)
    ax = axes[2]
    ax.plot(human.time, human.risk, color="tab:blue", lw=3.5, alpha=0.6, label="R_t, REACT monitoring the human")
    ax.plot(react.time, react.risk, color="tab:red", lw=1.8, label="R_t, REACT planner")
    ax.axhline(params.warning.T1, color="tab:orange", ls=":", lw=1.2, label="T1 = 0.3 (warning)")
    ax.axhline(params.warning.T2, color="darkred", ls=":", lw=1.2, label="T2 = 0.7 (emergency)")
    ax.set(ylabel="runtime risk R_t [-]", ylim=(0, 1.02), xlabel="time [s]")
    marks = [(t_f, "black", "--", f"t_f = {t_f:.1f} s"),
             (r["first_warning_time"], "tab:red", "-.", "t_w (REACT)"), (h["first_response_time"], "tab:blue", "-.", "t_d (human brakes)")]
    for t, colour, ls, label in marks:
        if t is None:
            ax.plot([], [], color=colour, ls=ls, label=f"{label}: none")
            continue
        for a in axes:
            a.axvline(t, color=colour, ls=ls, lw=1.1)
        ax.plot([], [], color=colour, ls=ls, label=f"{label}" + ("" if "t_f" in label else f" = {t:.1f} s"))
    ax.legend(**outside)
    save(fig, f"paper_fig{number:02d}_{name}.png")
    plt.show()
    print(f"{case} ({name}): t_f {t_f:.1f} s, t_w {fmt(r['first_warning_time'])}, t_d {fmt(h['first_response_time'])}; "
          f"min gap human {h['min_gap']:.2f} m / REACT {r['min_gap']:.2f} m; "
          f"lowest speed human {human.ego[:, 3].min() * 3.6:.1f} / REACT {react.ego[:, 3].min() * 3.6:.1f} km/h")'''),
("markdown", "## The warnings study in small: warnings in time against false alarms\n\nThe paper's claim — REACT warns earlier than the classic measures *without false alarms* — as curves: every model\nswept over its threshold, the share of hazards warned in time (at or after t_f, and at least 1 s before the closest\napproach of the unwarned run) against the false-alarm events per hour of real NGSIM I-80 driving. This cell runs the\nstudy of `python -m react_mpc.bench warnings` on a slice that fits a notebook: the shipped scenarios (no family\nvariations) and four NGSIM chains seen from each of their followers, both splits together. The full study, on the\nheld-out split with 2.5 h of real traffic, and what it shows, are in `docs/warnings.md`."),
("code", 'import shutil\nimport tempfile\nfrom pathlib import Path\n\nfrom IPython.display import Image, display\n\nfrom react_mpc.bench import warning_study\nfrom react_mpc.bench.calibration import ARTEFACTS\nfrom react_mpc.resources import data_dir\n\nwork = Path(tempfile.mkdtemp())\nchains = [p for p in sorted((data_dir("scenarios") / "data" / "ngsim-i80").glob("*.csv")) if p.stem not in ARTEFACTS][:4]\n(work / "ngsim").mkdir()\nfor chain in chains:\n    shutil.copy(chain, work / "ngsim" / chain.name)\nwarning_study.study(work / "study.sqlite", variations=0, ngsim=work / "ngsim")\nrows = warning_study.load_episodes(work / "study.sqlite", ngsim=work / "ngsim")\nsmall = warning_study.summary(rows, split=None)\nprint(f"{small[\'episodes\'][\'hazard\']} hazards, {small[\'episodes\'][\'normal\']} normal-driving runs, "\n      f"{small[\'real_hours\'] * 60:.0f} min of real traffic in {small[\'episodes\'][\'real\']} NGSIM views")\nprint(f"{\'model\':<7}{\'own level 1: in time\':>22}{\'FA events/h\':>13}   in time at ≤ 20 / 100 false alarms per hour")\nfor model, native in small["native"].items():\n    budgets = small["in_time_at"][model]\n    print(f"{model:<7}{native[\'in_time\']:>17}/{native[\'hazards\']:<4}{native[\'real_events_per_hour\']:>13.0f}   "\n          f"{budgets[\'20\']:>6.0%} / {budgets[\'100\']:.0%}")\npath = warning_study.plot_curves({**small, "split": "shipped scenarios + 4 chains"}, FIGURES / "paper_warning_curves.png")\ndisplay(Image(filename=str(path)))\nshutil.rmtree(work)'),
("markdown", """## Where this project's results differ from the paper's

Numbers as printed above (default parameter sets); the cells print them, this summary was written from them.

* **Table 4, REACT.** Δt_wf is smaller than the paper's in all four cases (the planner: CF +0.2 s vs 2.3 s, CI +0.5 vs
  1.7, RV +2.2 vs 2.7, IC +2.7 vs 4.4): REACT warns *sooner after t_f* here. t_f is the scripted event of each
  scenario file (in IC the conflict exists from t = 0), whereas the paper measured it on the track, so the size of the
  gap says little; the order of the cases nearly agrees (IC latest, RV next in both; the paper's earliest is CI, here
  CF). No miss and no collision with REACT, and no false alarm in the paper's cases or in the synthetic
  normal driving, as in the paper's 0 % / 0 % — except that REACT *monitoring the simulated human* on the NGSIM I-80
  replay warns once (the scene previewed up to 3 s ahead shows the ego closing on the car in front), which the
  paper's 0 % false alarms would not allow; the REACT planner driving the same replay does not warn.
* **Table 4, human.** The modelled driver brakes 2.2 s after t_f in CF (paper 2.7 s) and 5.1 s in IC (4.8 s), but
  never for the cut-in nor for the car closing from behind (paper 0.6 s and 0.8 s): it perceives only conflicts
  ahead within 3 s at constant velocity, and in RV it is hit. Its misses are 2 of 4 hazards (paper: 25 % false
  alarms and 25 % misses over 8 trials).
* **Fig. 3.** REACT never warns on the human-driven highway cut-in: its R_t peaks below T1', which eq. 11 has raised
  because the driver has already slowed below the desired speed (Δv > 0). In the paper REACT and DRF detect the
  lateral cut-in and TTC/THW/RSS only react after it. Here TTC and THW react when the cutter's centre enters the
  ego lane, as in the paper, but RSS and DRF are at level 2 from the first scene (the lead 40 m ahead at 100 km/h is
  inside RSS's safe distance with `models/baselines.toml`'s parameters, and inside DRF's 3.5 s look-ahead), so they
  do not single out the cut-in.
* **Fig. 4.** REACT warns once, 2.7 s after the lead starts braking and only briefly (through the preview scene 3 s
  ahead), then releases — the paper's REACT and DRF warn during the deceleration and release afterwards. TTC and THW
  never warn (the human slows with the lead); RSS stays at level 2 throughout and DRF drops to level 1 only late —
  like the paper's THW and RSS, which "persistently output high-risk levels".
* **Fig. 2.** The printed eq. 5 gives a stopped participant no field at all (U_j = ½λm|v_j|² = 0), where the paper's
  Fig. 2(a) shows a circular one; the default set carries a stopped participant's risk by the relative-speed term
  (`stationary_fix`). A participant moving with the ego then carries only its kinetic energy, two orders of magnitude
  less than the same participant met at 10 m/s closing speed (β = 128). At equal mass and speed a truck yields 1.5×
  a car's risk (λ 1.5 vs 1.0), more with its larger body. Eq. 7 as printed is lowest — not zero — at the lane centre
  and jumps at every marking; the default band field is zero inside a lane."""),
("code", '''print(f"notebook wall clock: {time.perf_counter() - started:.1f} s")'''),
]

NOTEBOOKS = {"quickstart.ipynb": QUICKSTART, "paper_figures.ipynb": PAPER_FIGURES}


def notebook(cells):
    """An nbformat v4 notebook of ``cells`` with stable cell ids (a rebuild changes only what changed)."""
    import nbformat

    nb = nbformat.v4.new_notebook()
    nb.metadata = {"kernelspec": {"display_name": "Python 3", "language": "python", "name": "python3"},
                   "language_info": {"name": "python"}}
    for i, (kind, source) in enumerate(cells):
        cell = nbformat.v4.new_markdown_cell(source) if kind == "markdown" else nbformat.v4.new_code_cell(source)
        cell.id = f"cell-{i}"
        nb.cells.append(cell)
    return nb


def execute(nb, cwd: Path, timeout: int = 600):
    """Run every cell of ``nb`` in place on a fresh ``python3`` kernel started in ``cwd``; raises on a cell error."""
    from nbclient import NotebookClient

    client = NotebookClient(nb, kernel_name="python3", timeout=timeout, record_timing=False,
                            resources={"metadata": {"path": str(cwd)}})
    client.execute()
    return nb


def build(name: str) -> float:
    import nbformat

    start = time.perf_counter()
    nb = execute(notebook(NOTEBOOKS[name]), HERE)
    nbformat.validate(nb)
    nbformat.write(nb, HERE / name)
    return time.perf_counter() - start


def main(argv: list[str]) -> None:
    import os

    os.environ.pop("MPLBACKEND", None)  # the kernel's inline backend stores the figures as outputs
    for name in argv or list(NOTEBOOKS):
        print(f"wrote notebooks/{name} (executed in {build(name):.1f} s)")


if __name__ == "__main__":
    main(sys.argv[1:])
