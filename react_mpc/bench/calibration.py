"""How REACT's reference fraction κ trades false alarms on real traffic against warnings.

``python -m react_mpc.bench calibration --ngsim DIR``: REACT as a monitor of the
recorded followers of the NGSIM I-80 chains in DIR (``shared/data/ngsim-i80`` of the
project's data, 75 files; the three pairs its README names as reconstruction artefacts
are skipped), and the REACT planner in closed loop on every shipped scenario, for each κ.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..params import RiskParameters, risk_parameters
from ..risk import assess
from ..scene import EgoState, Participant, Road

#: Chains whose last follower is a reconstruction artefact (data README).
ARTEFACTS = ("124_136_140_146_162_164", "202_210_213_222_234_252", "46_45_53_68_72_81")
CAR_HALF_LENGTH = 2.25  # NGSIM positions are front bumpers of ~4.5 m cars


def ngsim_monitor(folder: Path, params: RiskParameters, stride: int = 3) -> dict:
    """Chains in which REACT warns on the recorded follower, and the distribution of R_t."""
    road = Road.straight(lanes=1, lane_width=3.7)
    warned, risks, chains = 0, [], 0
    for path in sorted(Path(folder).glob("*.csv")):
        if path.stem in ARTEFACTS:
            continue
        data = np.genfromtxt(path, delimiter=",", names=True)
        chains += 1
        any_warning = False
        for k in range(0, len(data), stride):
            ego = EgoState(x=data["Y6"][k] - CAR_HALF_LENGTH, y=0.0, heading=0.0, speed=max(data["v6"][k], 0.0),
                           acceleration=data["a6"][k])
            others = [Participant(kind="car", x=data[f"Y{j}"][k] - CAR_HALF_LENGTH, y=0.0, heading=0.0,
                                  speed=max(data[f"v{j}"][k], 0.0), acceleration=data[f"a{j}"][k]) for j in (5, 4, 3)]
            braking = float(np.clip(-data["a6"][k] / 8.0, 0.0, 0.999))
            result = assess(ego, others, road, braking=braking, parameters=params)
            risks.append(result.risk)
            any_warning |= result.level >= 1
        warned += any_warning
    return {"chains": chains, "warned": warned, "risk_median": float(np.median(risks)),
            "risk_p99": float(np.percentile(risks, 99))}


def closed_loop(params: RiskParameters) -> dict:
    from ..sim import ReactController, list_scenarios, load_scenario, metrics, simulate

    out = {}
    for name in list_scenarios():
        scenario = load_scenario(name)
        m = metrics(scenario, simulate(scenario, ReactController(risk=params)).log)
        out[name] = {k: m[k] for k in ("collision", "first_warning_time", "false_alarm")}
    return out


def calibration(folder: Path, fractions=(0.3, 0.6, 1.0, 1.5)) -> list[dict]:
    rows = []
    for kappa in fractions:
        params = risk_parameters().replace(reference_fraction=kappa)
        rows.append({"reference_fraction": kappa, "ngsim": ngsim_monitor(folder, params),
                     "scenarios": closed_loop(params)})
    return rows
