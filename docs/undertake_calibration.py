"""Choose ``undertake_speed`` (models/controller.toml) on data the benchmark does not test on.

    python docs/undertake_calibration.py [--seed 1] [--jobs 2]

UN R157's cut-in family, drawn with ``--seed`` (the benchmark's sweep draws seed 0), is
driven by the REACT planner with each candidate limit on passing slower traffic on the
right: 20, 15 and 10 km/h faster. The shipped value is the largest candidate with no
collision that full braking from t_f avoids (the benchmark's ``avoidable``). Seed 1 gave
(planner of the commit that set it):

    limit  avoidable collisions  collisions  mean progress
    20 km/h         1 / 39            2          0.686
    15 km/h         1 / 39            2          0.669
    10 km/h         0 / 39            0          0.649
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor

from react_mpc.bench.families import load_family, variation
from react_mpc.bench.sweep import avoidable
from react_mpc.planner import Planner
from react_mpc.planner.config import controller_parameters
from react_mpc.sim import ReactController, metrics, simulate

CANDIDATES_KMH = (20.0, 15.0, 10.0)
FAMILY = "r157_cut_in"


def _run(job: tuple[float, int, int]) -> tuple[float, bool, bool, float]:
    limit, index, seed = job
    scenario = variation(load_family(FAMILY), index, seed=seed)
    planner = Planner(controller_parameters().replace(undertake_speed=limit))
    m = metrics(scenario, simulate(scenario, ReactController(planner)).log)
    return limit, bool(avoidable(scenario)), bool(m["collision"]), float(m["progress"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=1, help="the family's seed (default 1; the benchmark's is 0)")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    args = parser.parse_args()
    count = load_family(FAMILY).variations
    limits = [kmh / 3.6 for kmh in CANDIDATES_KMH]
    with ProcessPoolExecutor(args.jobs) as pool:
        rows = list(pool.map(_run, [(limit, i, args.seed) for limit in limits for i in range(count)]))
    print("limit  avoidable collisions  collisions  mean progress")
    chosen = None
    for kmh, limit in zip(CANDIDATES_KMH, limits):
        mine = [r for r in rows if r[0] == limit]
        hits = sum(1 for r in mine if r[1] and r[2])
        print(f"{kmh:3.0f} km/h      {hits:3d} / {sum(1 for r in mine if r[1]):<3d}       "
              f"{sum(1 for r in mine if r[2]):3d}          {sum(r[3] for r in mine) / len(mine):.3f}")
        if chosen is None and hits == 0:
            chosen = kmh
    print(f"largest limit with no avoidable collision: {chosen} km/h" if chosen else "no candidate avoids them all")


if __name__ == "__main__":
    main()
