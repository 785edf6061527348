"""Metrics of one run (paper Table 4 and what a controller comparison needs).

Definitions:

* ``min_gap`` — smallest distance between the ego body and any participant's body [m].
* ``min_ttc`` — smallest time to collision, each participant's clearance divided by
  its closing rate (the clearance's decrease per second), over steps where it closes [s].
* ``first_warning_time`` t_w — first time REACT's level is ≥ 1; ``lead_time`` is the
  paper's Δt_wf = t_w − t_f (negative: the warning came before the hazard started).
* ``false_alarm`` — any level ≥ 1 in a scenario annotated as not hazardous, or before t_f
  in a hazardous one.
* ``miss`` — a hazardous scenario whose first warning at or after t_f is missing or later
  than ``reaction_allowance`` before the point of no return, taken as the collision or,
  without one, the closest approach.
* ``first_response_time``, ``response_lead_time``, ``response_false_alarm``,
  ``response_miss`` — the same for the controller's own reaction (``Action.responding``:
  REACT's level ≥ 1, the AEB's braking, the human's braking — the paper's t_d), without
  the reaction allowance. These compare controllers. The warning metrics above score
  the logged level: REACT's, assessed by the simulator as a monitor for a controller that
  does not plan; for the REACT planner the level it acted on (REACT's, held for
  ``level_hold`` — the same first warning, false alarm and miss, since the hold only
  extends a warning); for the DRF ablation the DRF's own.
"""

from __future__ import annotations

import math

import numpy as np

from .scenario import Scenario
from .simulator import Log


def _ttc(log: Log) -> float:
    if log.clearance.shape[1] == 0 or len(log.time) < 2:
        return math.inf
    closing = -np.diff(log.clearance, axis=0) / log.dt
    gaps = log.clearance[1:]
    with np.errstate(divide="ignore", invalid="ignore"):
        ttc = np.where(closing > 1e-3, gaps / closing, np.inf)
    return float(np.min(ttc))


def _alarms(flags: np.ndarray, times: np.ndarray, notes, t_pnr: float, allowance: float) -> dict:
    """First time ``flags`` is set, its lead over t_f, false alarm and miss (module docstring)."""
    raised = np.flatnonzero(flags)
    first = float(times[raised[0]]) if raised.size else None
    if not notes.hazardous:
        return {"first": first, "lead": None, "false_alarm": bool(raised.size), "miss": False}
    after = raised[times[raised] >= notes.t_f - 1e-9]
    first_after = float(times[after[0]]) if after.size else None
    return {"first": first, "lead": None if first is None else first - notes.t_f,
            "false_alarm": bool(np.any(flags[times < notes.t_f - 1e-9])),
            "miss": first_after is None or first_after > t_pnr - allowance}


def metrics(scenario: Scenario, log: Log) -> dict:
    """The per-run metrics as a JSON-ready dict (None for undefined values)."""
    notes = scenario.annotations
    level = log.level
    times = log.time
    collided = log.collision >= 0
    min_gap = float(log.clearance.min()) if log.clearance.size else math.inf
    if collided:
        t_pnr = log.collision_time
    else:
        t_pnr = float(times[int(np.argmin(log.clearance.min(axis=1)))]) if log.clearance.size else times[-1]
    warning = _alarms(level >= 1, times, notes, t_pnr, notes.reaction_allowance)
    # A response is already an action: no reaction allowance before the point of no return.
    response = _alarms(log.response, times, notes, t_pnr, 0.0)
    accel = log.control[np.isfinite(log.control[:, 0]), 0]  # the impact step has no control
    jerk = np.abs(np.diff(accel)) / log.dt if len(accel) > 1 else np.zeros(1)
    latency_ms = 1e3 * log.latency
    min_ttc = _ttc(log)
    return {
        "scenario": scenario.name,
        "controller": log.controller,
        "collision": bool(collided),
        "impact_speed": None if not collided else float(log.impact_speed),
        "min_gap": None if not math.isfinite(min_gap) else min_gap,
        "min_ttc": None if not math.isfinite(min_ttc) else min_ttc,
        "first_warning_time": warning["first"],
        "lead_time": warning["lead"],
        "false_alarm": warning["false_alarm"],
        "miss": bool(warning["miss"]),
        "first_response_time": response["first"],
        "response_lead_time": response["lead"],
        "response_false_alarm": response["false_alarm"],
        "response_miss": bool(response["miss"]),
        "peak_deceleration": float(max(0.0, -accel.min())) if accel.size else 0.0,
        "peak_jerk": float(jerk.max()) if jerk.size else 0.0,
        "time_in_level": {str(k): float(np.sum(level == k) * log.dt) for k in (0, 1, 2)},
        "fallback_steps": int(sum(note.startswith("fallback") for note in log.note)),
        "latency_ms": {"median": float(np.median(latency_ms)), "p99": float(np.percentile(latency_ms, 99)),
                       "max": float(latency_ms.max())},
        "duration": float(times[-1] + log.dt) if times.size else 0.0,
    }
