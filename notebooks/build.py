"""Build notebooks/quickstart.ipynb by executing its cells (stdout and figures stored as
outputs): ``python notebooks/build.py``. The test suite re-executes it."""
import base64
import contextlib
import io
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
import matplotlib  # noqa: E402
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

cells = [
("markdown", "# react-mpc quickstart\n\nREACT's risk assessment, the risk-aware planner and the closed-loop simulator in a few cells. "
             "This notebook is executed when it is built and re-executed by `tests/test_notebooks.py`."),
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

nb_cells, namespace, count = [], {}, 0
for kind, source in cells:
    if kind == "markdown":
        nb_cells.append({"cell_type": "markdown", "metadata": {}, "source": source.splitlines(True)})
        continue
    count += 1
    buffer = io.StringIO()
    shown = []
    plt.show = lambda *a, **k: shown.append(plt.gcf())
    with contextlib.redirect_stdout(buffer):
        exec(compile(source, f"cell{count}", "exec"), namespace)
    outputs = []
    if buffer.getvalue():
        outputs.append({"output_type": "stream", "name": "stdout", "text": buffer.getvalue().splitlines(True)})
    for fig in shown:
        png = io.BytesIO(); fig.savefig(png, format="png", dpi=80); plt.close(fig)
        outputs.append({"output_type": "display_data", "metadata": {},
                        "data": {"image/png": base64.b64encode(png.getvalue()).decode(), "text/plain": ["<Figure>"]}})
    nb_cells.append({"cell_type": "code", "execution_count": count, "metadata": {}, "outputs": outputs,
                     "source": source.splitlines(True)})
notebook = {"cells": nb_cells, "metadata": {"kernelspec": {"display_name": "Python 3", "language": "python", "name": "python3"},
            "language_info": {"name": "python"}}, "nbformat": 4, "nbformat_minor": 5}
with open(ROOT / "notebooks" / "quickstart.ipynb", "w", encoding="utf-8") as f:
    json.dump(notebook, f, indent=1)
print("wrote notebooks/quickstart.ipynb")
