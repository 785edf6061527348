"""Metrics of one run (paper Table 4 and what a controller comparison needs).

Definitions:

* ``min_gap`` — smallest distance between the ego body and any participant's body [m].
* ``min_ttc`` — smallest time to collision, each participant's clearance divided by
  its closing rate (the clearance's decrease per second), over steps where it closes [s].
* ``first_warning_time`` t_w — first time REACT's level is ≥ 1; ``lead_time`` is the
  paper's Δt_wf = t_w − t_f (negative: the warning came before the hazard started);
  ``ttc_at_first_warning`` the time to collision then (NHTSA's FCW criteria).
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

Driving quality (what a passenger feels; :func:`driving_quality`):

* ``level_changes`` (and per minute), ``mode_switches_per_min`` — changes of the logged
  level and of the controller's note (the planner's mode); ``level_changes_per_hazard``
  the most of them one hazard caused: a warning episode (a run of level ≥ 1, with its
  entry and exit) belongs to the participant most often dominant in it (the road when
  none is), and a hazard's changes are those of its episodes (a cut-in car, then the van
  parked beside the ego's path: two hazards).
* ``accel_sign_changes`` — changes of the applied acceleration's sign, ignoring
  |a| < 0.1 m/s²; ``quick_reversals`` — those within 1 s of the previous one.
* ``rms_jerk``, ``peak_jerk`` [m/s³]; ``time_at_jerk_limit`` [s] at ≥ 99 % of the vehicle's.
* ``time_hard_braking`` [s] below −3 m/s² (beyond comfort).
* ``needless_stop_time`` [s] stopped (< 0.5 m/s) with nobody within the distance to stop
  from the desired speed at 3 m/s² plus 10 m (body to body), and nobody closing in within
  twice that distance (yielding to crossing traffic is not needless).
* ``creep`` [m] driven below 1 m/s after a first stop, while a stopped participant is
  ahead in the lane within 25 m (inching up to a stopped car) — unless that stretch (it
  lasts while one is ahead, whatever the speed) ends with the ego out of line behind it,
  1 m or more across the road from where the stretch began, or, at the run's end,
  steering 0.1 rad or more: pulling out round the stopped car is not inching up to it.
* ``rear_braking_time`` [s] braking below −0.5 m/s² while the level is ≥ 1 with d*
  behind and nobody ahead or alongside within the stopping distance with any part of
  their body in the ego's lane (a car cutting in alongside, its centre still in the next
  lane and d* behind-beside by bearing, is braked for rightly), nor anyone farther ahead
  in it that needs 0.5 m/s² of braking to stay 2 m behind (to its speed, or behind where
  it stops when it brakes: its acceleration from the logged speeds).
* ``progress`` — distance driven ÷ the distance at the desired speed.
"""

from __future__ import annotations

import math

import numpy as np

from ..params import vehicle_parameters
from ..risk.riskmap import REAR_SECTORS, SECTORS
from ..scene import EgoState, Participant
from ..traffic import Traffic
from .scenario import Scenario
from .simulator import Log

_DEADBAND = 0.1  # |a| below this has no sign [m/s²]
_COMFORT_DECEL = 3.0  # [m/s²]
_STOPPED = 0.5  # [m/s]
_REAR = tuple(SECTORS.index(d) for d in REAR_SECTORS)


def _ttc(log: Log) -> float:
    if log.clearance.shape[1] == 0 or len(log.time) < 2:
        return math.inf
    closing = -np.diff(log.clearance, axis=0) / log.dt
    gaps = log.clearance[1:]
    with np.errstate(divide="ignore", invalid="ignore"):
        ttc = np.where(closing > 1e-3, gaps / closing, np.inf)
    return float(np.min(ttc))


def _ttc_at(log: Log, k: int | None) -> float | None:
    """Time to collision at step k: each participant's clearance over its closing rate
    (from steps k−1 to k, or k to k+1 at the first step), the smallest of those closing."""
    if k is None or log.clearance.shape[1] == 0 or len(log.time) < 2:
        return None
    a, b = (k - 1, k) if k > 0 else (0, 1)
    closing = (log.clearance[a] - log.clearance[b]) / log.dt
    ttc = [gap / rate for gap, rate in zip(log.clearance[k], closing) if rate > 1e-3]
    return float(min(ttc)) if ttc else None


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


def _traffic(log: Log, road, k: int) -> tuple[Traffic, dict[int, int]]:
    """Step k of the log as a :class:`~react_mpc.traffic.Traffic` snapshot — the lane
    queries the planner asks, asked of the recording — and each participant's index in
    the log (participants not present at k, NaN rows, are left out)."""
    x, y, heading, speed = log.ego[k]
    ego = EgoState(x=x, y=y, heading=heading, speed=max(speed, 0.0), length=log.ego_size[0], width=log.ego_size[1])
    others, index = [], {}
    for i, (px, py, ph, pv) in enumerate(log.participants[k]):
        if np.isfinite([px, py, ph, pv]).all():
            # the kind and the speed's sign do not enter a lane query
            other = Participant(kind="car", x=px, y=py, heading=ph, speed=abs(pv),
                                length=log.participant_sizes[i, 0], width=log.participant_sizes[i, 1])
            index[id(other)] = i
            others.append(other)
    return Traffic(ego, others, road), index


def _ahead(traffic: Traffic, index: dict[int, int], pairs, speeds: np.ndarray):
    """(gaps [m] bumper to bumper, logged ``speeds`` [m/s], log indices) of a query's
    (participant, ahead) pairs."""
    pairs = list(pairs)
    gaps = np.array([traffic.gap(other, ahead) for other, ahead in pairs], float)
    which = np.array([index[id(other)] for other, _ in pairs], int)
    return gaps, speeds[which], which


def _braking_needed(speed: float, gaps: np.ndarray, speeds: np.ndarray, accels: np.ndarray) -> np.ndarray:
    """The constant deceleration [m/s²] that keeps the ego 2 m behind each participant
    ahead: to its speed for one keeping it, to a stop behind where it stops for one
    braking (a_j < −0.1 m/s²)."""
    room = np.maximum(gaps - 2.0, 0.1)
    braking = accels < -0.1
    stop = room + np.where(braking, speeds**2 / (2.0 * np.maximum(-accels, 0.1)), 0.0)
    return np.where(braking, speed**2 / (2.0 * np.maximum(stop, 0.1)),
                    np.maximum(speed - speeds, 0.0) ** 2 / (2.0 * room))


def _changes_per_hazard(level: np.ndarray, dominant: np.ndarray) -> int:
    """The most level changes one hazard caused (``level_changes_per_hazard``)."""
    level = np.asarray(level)
    warned = np.concatenate([[False], level >= 1, [False]])
    starts = np.flatnonzero(~warned[:-1] & warned[1:])
    ends = np.flatnonzero(warned[:-1] & ~warned[1:])  # exclusive
    per_hazard: dict[int, int] = {}
    for start, end in zip(starts, ends):
        changes = int(np.count_nonzero(np.diff(level[start:end]))) + int(start > 0) + int(end < level.size)
        who = np.asarray(dominant[start:end])
        who = who[who >= 0]
        hazard = int(np.bincount(who).argmax()) if who.size else -1
        per_hazard[hazard] = per_hazard.get(hazard, 0) + changes
    return int(max(per_hazard.values(), default=0))


def driving_quality(scenario: Scenario, log: Log) -> dict:
    """The driving-quality metrics of the module docstring."""
    dt, road = log.dt, scenario.road.road
    minutes = max(len(log.time) * dt / 60.0, 1e-9)
    accel = log.control[:, 0]
    valid = np.isfinite(accel)
    a, t = accel[valid], log.time[valid]
    signs = np.sign(np.where(np.abs(a) < _DEADBAND, 0.0, a))
    moving = np.flatnonzero(signs)
    flips = moving[1:][signs[moving[1:]] != signs[moving[:-1]]]
    flip_times = t[flips]
    jerk = np.diff(a) / dt if a.size > 1 else np.zeros(0)
    limit = vehicle_parameters(scenario.ego.vehicle).max_jerk
    speed = log.ego[:, 3]
    desired = scenario.desired_speed
    envelope = desired**2 / (2 * _COMFORT_DECEL) + 10.0
    needless = rear_braking = 0  # steps
    creep = 0.0
    stopped_once = False
    lateral = np.asarray(road.to_frame(log.ego[:, 0], log.ego[:, 1])[1], float)
    steering = np.nan_to_num(log.control[:, 1])
    slow, slow_from = 0.0, None  # this stretch's slow distance, and the ego's lateral position at its start

    for k in range(len(log.time)):
        traffic, index = _traffic(log, road, k)
        distances, speeds, _ = _ahead(traffic, index, traffic.in_lane_ahead(), log.participants[k, :, 3])
        reaching, reaching_speeds, which = _ahead(traffic, index, traffic.reaching_into(), log.participants[k, :, 3])  # a car cutting in is ahead
        gaps = log.clearance[k] if log.clearance.shape[1] else np.full(1, np.inf)
        closing = gaps < log.clearance[k - 1] if k > 0 and log.clearance.shape[1] else np.zeros(gaps.shape, bool)
        # Yielding is not needless: nobody within the envelope, and nobody closing in
        # within twice it (crossing traffic still on its way to the conflict).
        if (speed[k] < _STOPPED and desired > _STOPPED and gaps.min() > envelope
                and not np.any(closing & (gaps < 2 * envelope))):
            needless += 1
        behind_stopped = bool(np.any((distances < 25.0) & (speeds < _STOPPED)))
        if speed[k] < 0.05 and behind_stopped:
            stopped_once = True
        if slow_from is not None and (not behind_stopped or speed[k] < 0.05):  # the stretch ends
            pulled_out = not behind_stopped and abs(lateral[k] - slow_from) >= 1.0
            creep += 0.0 if pulled_out else slow
            slow, slow_from = 0.0, None
        if stopped_once and behind_stopped and speed[k] >= 0.05:
            slow_from = lateral[k] if slow_from is None else slow_from
            slow += speed[k] * dt if speed[k] < 1.0 else 0.0
        stopping = speed[k] ** 2 / (2 * _COMFORT_DECEL) + 10.0
        if valid[k] and accel[k] < -0.5 and log.level[k] >= 1 and log.direction[k] in _REAR \
                and not np.any(reaching < stopping):
            # ... nor anyone farther ahead whom the ego must brake for: a lead braking hard
            # 40 m ahead, beyond the stopping distance, is braked for rightly
            previous = log.participants[max(k - 1, 0), which, 3]
            lead_accels = (reaching_speeds - previous) / dt if k > 0 else np.zeros(which.size)
            if not np.any(_braking_needed(speed[k], reaching, reaching_speeds, lead_accels) >= 0.5):
                rear_braking += 1
    if slow_from is not None:  # still going at the end: pulling out if across by 1 m or steering away
        end = len(log.time) - 1
        creep += 0.0 if abs(lateral[end] - slow_from) >= 1.0 or abs(steering[end]) >= 0.1 else slow
    travelled = float(np.sum(np.hypot(*np.diff(log.ego[:, :2], axis=0).T)))
    return {
        "level_changes": int(np.count_nonzero(np.diff(log.level))),
        "level_changes_per_hazard": _changes_per_hazard(log.level, log.dominant),
        "level_changes_per_min": float(np.count_nonzero(np.diff(log.level))) / minutes,
        "mode_switches_per_min": float(sum(a != b for a, b in zip(log.note[1:], log.note[:-1]))) / minutes,
        "accel_sign_changes": int(flips.size),
        "quick_reversals": int(np.count_nonzero(np.diff(flip_times) < 1.0 - 1e-9)) if flips.size > 1 else 0,
        "rms_jerk": float(np.sqrt(np.mean(jerk**2))) if jerk.size else 0.0,
        "time_at_jerk_limit": float(np.count_nonzero(np.abs(jerk) >= 0.99 * limit) * dt),
        "time_hard_braking": float(np.count_nonzero(a < -_COMFORT_DECEL) * dt),
        "needless_stop_time": needless * dt,
        "creep": float(creep),
        "rear_braking_time": rear_braking * dt,
        "progress": travelled / max(desired * len(log.time) * dt, 1e-9) if desired > 0 else 1.0,
    }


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
        # TTC when REACT first warned (the NHTSA forward-collision-warning criteria)
        "ttc_at_first_warning": _ttc_at(log, None if warning["first"] is None else
                                        int(np.flatnonzero(level >= 1)[0])),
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
        **driving_quality(scenario, log),
    }
