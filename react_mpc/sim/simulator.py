"""The closed loop: scripted participants, a controller, the bicycle plant, exact collisions.

Each step of ``dt``: the controller sees the current scene and returns a control; the
control is limited to the actuators (acceleration, braking, steering angle, jerk and
steering rate; optionally delayed by whole steps) and applied to the kinematic bicycle
of ``vehicle/bicycle.py`` (both by the plant of ``vehicle/plant.py``); every participant moves by its behaviour; the oriented
rectangles are tested for overlap. REACT's assessment is logged every step, whatever
the controller, so warnings can be scored for every condition. A run is deterministic.
"""

from __future__ import annotations

import collections
import dataclasses
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from .._files import atomic_path
from ..risk import assess
from .._repr import num as _num, plural as _plural, summary as _summary
from ..risk.riskmap import SECTORS
from ..scene import EgoState
from ..vehicle.plant import Plant
from .behaviours import World, behaviour_for
from .geometry import clearance, corners
from .scenario import Scenario


@dataclass(frozen=True)
class Log:
    """Per-step record of one run, as arrays (T = steps recorded)."""

    scenario: str
    controller: str
    dt: float
    time: np.ndarray  # (T,)
    ego: np.ndarray  # (T, 4): x, y, heading, speed at the start of each step
    control: np.ndarray  # (T, 2): applied acceleration, steering
    level: np.ndarray  # (T,) warning level: REACT's, or the planner's own risk model's
    risk: np.ndarray  # (T,) normalised runtime risk R_t
    direction: np.ndarray  # (T,) index into SECTORS of d*
    dominant: np.ndarray  # (T,) index of the dominant participant, -1 for the road
    message: np.ndarray  # (T,) REACT's message
    note: np.ndarray  # (T,) the controller's note (mode, fallback)
    response: np.ndarray  # (T,) bool: the controller reacts to a hazard (Action.responding)
    latency: np.ndarray  # (T,) controller wall time [s]
    plan: np.ndarray  # (T, N+1, 2) planned x, y (NaN when the controller does not plan)
    participants: np.ndarray  # (T, n, 4): x, y, heading, speed
    participant_ids: np.ndarray  # (n,)
    participant_sizes: np.ndarray  # (n, 2): length, width
    ego_size: np.ndarray  # (2,): length, width
    clearance: np.ndarray  # (T, n) smallest distance between the ego body and each participant [m]
    collision: int  # index of the participant hit, -1 for none
    collision_time: float  # [s], NaN for none
    impact_speed: float  # relative speed at impact [m/s], NaN for none

    @_summary
    def __repr__(self) -> str:
        """Scenario, controller, length of the run, its outcome, the warnings and the latency."""
        steps = int(np.size(self.time))
        latency = np.asarray(self.latency, float)
        timing = (f"latency mean {_num(1e3 * latency.mean(), '.1f')} ms / max {_num(1e3 * latency.max(), '.1f')} ms"
                  if latency.size else "no latency")
        return (f"Log({self.scenario!r}, controller={self.controller!r}, {_plural(steps, 'step')} × "
                f"{_num(self.dt, 'g')} s = {_num(steps * float(self.dt), '.1f')} s, "
                f"{_plural(int(np.size(self.participant_ids)), 'participant')},\n"
                f"  {_outcome(self)}, {timing})")

    def save(self, path: str | Path) -> Path:
        """Write the log as .npz atomically (a temporary file renamed into place)."""
        path = Path(path)
        fields = {f.name: np.asarray(getattr(self, f.name)) for f in dataclasses.fields(self)}
        with atomic_path(path) as temporary, open(temporary, "wb") as handle:
            np.savez_compressed(handle, **fields)
        return path

    @classmethod
    def load(cls, path: str | Path) -> "Log":
        with np.load(path, allow_pickle=False) as data:
            missing = [f.name for f in dataclasses.fields(cls) if f.name not in data.files]
            if missing:
                raise ValueError(f"{path}: not a log of this version (no {', '.join(missing)}); re-run to write it again")
            values = {}
            for f in dataclasses.fields(cls):
                value = data[f.name]
                values[f.name] = value.item() if value.ndim == 0 else value
        for name in ("scenario", "controller"):
            values[name] = str(values[name])
        return cls(**values)


@dataclass(frozen=True)
class Run:
    scenario: Scenario
    log: Log
    plans: tuple  # the controller's Plan objects per step (None entries when it does not plan)

    @_summary
    def __repr__(self) -> str:
        """Scenario, controller, steps run of the scenario's, the outcome and the plans' statuses."""
        log = self.log
        steps, planned = int(np.size(log.time)), int(self.scenario.steps)
        made = [plan for plan in self.plans if plan is not None]
        if made:
            statuses = ", ".join(f"{count} {status}" for status, count in
                                 collections.Counter(plan.status for plan in made).most_common())
            fallbacks = sum(plan.fallback for plan in made)
            plans = f"{_plural(len(made), 'plan')}: {statuses} ({fallbacks} fallback)"
        else:
            plans = "no plans (the controller does not plan)"
        return (f"Run({self.scenario.name!r}, controller={log.controller!r}, {steps}/{planned} steps of "
                f"{_num(log.dt, 'g')} s,\n  {_outcome(log)}, {plans})")


def _levels(levels: np.ndarray, limit: int = 12) -> str:
    """The sequence of warning levels with repeats removed: "0→1→2→0" (–: not assessed)."""
    levels = np.asarray(levels).ravel()
    if not levels.size:
        return "none"
    changes = levels[np.r_[True, levels[1:] != levels[:-1]]]
    names = ["–" if level < 0 else str(int(level)) for level in changes[:limit]]
    more = f"→… ({len(changes) - limit} more changes)" if len(changes) > limit else ""
    return "→".join(names) + more


def _outcome(log: Log) -> str:
    """Collision, warning levels, first warning and peak risk of a log, in words."""
    if int(log.collision) >= 0:
        ids = np.asarray(log.participant_ids)
        who = repr(str(ids[int(log.collision)])) if int(log.collision) < ids.size else f"#{int(log.collision)}"
        speed = float(log.impact_speed)
        collision = (f"collision: participant {who} at {_num(log.collision_time, '.1f')} s, "
                     f"{_num(speed, '.1f')} m/s ({_num(3.6 * speed, '.0f')} km/h)")
    else:
        collision = "collision: none"
    level, times = np.asarray(log.level), np.asarray(log.time, float)
    warned = np.flatnonzero(level >= 1)
    first = f"first warning at {times[warned[0]]:.1f} s" if warned.size else "no warning"
    risk = np.asarray(log.risk, float)
    peak = f"peak R_t={np.nanmax(risk):.3f}" if np.isfinite(risk).any() else "R_t not assessed"
    return f"{collision}, levels {_levels(level)}, {first}, {peak}"


@dataclass(frozen=True)
class _Unassessed:
    """What an unmonitored step logs in place of an assessment."""

    level: int = -1
    risk: float = float("nan")
    direction: str = SECTORS[0]
    dominant_index: int | None = None
    message: str = ""


_NOT_ASSESSED = _Unassessed()


def _check_period(controller, dt: float) -> None:
    """A controller with a ``period`` [s] must be stepped every ``period``: a
    :class:`ReactController`'s plan holds each control for its planner's
    ``ControllerParameters.dt``, and the planner's timers count steps of it. A
    ``scenario.dt`` of 1 s held the planner's 0.1 s control for a second."""
    period = getattr(controller, "period", None)
    if period is None or math.isclose(float(period), dt, rel_tol=1e-9, abs_tol=1e-12):
        return
    name = getattr(controller, "name", type(controller).__name__)
    raise ValueError(f"scenario.dt = {dt:g} s but the controller {name!r} must be stepped every {float(period):g} s "
                     f"(its period; a ReactController's is its planner's ControllerParameters.dt): give the scenario "
                     f"dt = {float(period):g}, or plan with controller_parameters().replace(dt={dt:g})")


def simulate(scenario: Scenario, controller, *, actuator_delay: int = 0, monitor: bool = True,
             progress: Callable[[int, int], None] | None = None) -> Run:
    """Run ``scenario`` in closed loop with ``controller``; stops at a collision.

    With ``monitor`` (default) REACT assesses every step a controller that does not plan
    (its warnings are what the metrics score); without it such steps are logged as not
    assessed — level −1, risk NaN — which only a caller asking about collisions alone
    (the benchmark's avoidability oracle) should want. A controller with a ``period``
    (a :class:`ReactController`: its planner's ``ControllerParameters.dt``) is refused
    a scenario of another ``dt`` with a ``ValueError``, before the first step.
    """
    dt = scenario.dt
    _check_period(controller, dt)
    controller.reset()
    ego = scenario.ego
    applied = np.array([ego.acceleration or 0.0, ego.steering or 0.0])  # not given in the scenario: at rest
    plant = Plant(ego.vehicle, dt, applied, actuator_delay)
    vehicle = plant.vehicle
    road = scenario.road.road
    agents = [behaviour_for(spec, road) for spec in scenario.participants]
    others = [spec.initial for spec in scenario.participants]
    ids = [p.id for p in others]
    for spec in scenario.participants:  # a Scenario built through the API: named here, not a KeyError at step 0
        if spec.behaviour.type == "idm" and spec.behaviour.params["leader"] not in {*ids, "ego"}:
            raise ValueError(f"participant {spec.initial.id!r}: behaviour.leader {spec.behaviour.params['leader']!r} "
                             f"is no participant of the scenario, nor 'ego'")
    rows: dict[str, list] = {k: [] for k in ("time", "ego", "control", "level", "risk", "direction", "dominant",
                                             "message", "note", "response", "latency", "plan", "participants", "clearance")}
    plans = []
    collision, collision_time, impact = -1, float("nan"), float("nan")
    horizon_points = None
    steps = scenario.steps
    for k in range(steps):
        t = k * dt
        # S_brake of eq. 11 is the *driver's* brake pedal (Table 2: a driver braking fully
        # needs no warning). Only a controller that models a driver (``driver_pedal``) has
        # one; an automated ego's own braking is not a pedal, and fed back it lowered T2'
        # towards 0, so the planner's braking raised its own emergency. Kept below 1 so a
        # modelled driver braking fully is still monitored.
        pedal = getattr(controller, "driver_pedal", False)
        braking = float(np.clip(-applied[0] / vehicle.max_brake, 0.0, 0.99)) if pedal else 0.0
        start = time.perf_counter()
        action = controller.act(t, ego, others, road, scenario.desired_speed, braking)
        latency = time.perf_counter() - start
        plan = action.plan
        if plan is not None:
            assessment = plan.assessment
        elif monitor:
            assessment = assess(ego, others, road, braking=braking, desired_speed=scenario.desired_speed)
        else:
            assessment = _NOT_ASSESSED
        if plan is not None and horizon_points is None:
            horizon_points = len(plan.states)
        ego_box = corners(ego.x, ego.y, ego.heading, ego.length, ego.width)
        boxes = [corners(p.x, p.y, p.heading, p.length, p.width) for p in others]
        rows["time"].append(t)
        rows["ego"].append([ego.x, ego.y, ego.heading, ego.speed])
        # The level the controller acted on (the DRF ablation's own); REACT's otherwise.
        rows["level"].append(plan.level if plan is not None else assessment.level)
        rows["risk"].append(assessment.risk)
        rows["direction"].append(SECTORS.index(assessment.direction))
        rows["dominant"].append(-1 if assessment.dominant_index is None else assessment.dominant_index)
        rows["message"].append(assessment.message)
        rows["note"].append(action.note)
        rows["response"].append(bool(getattr(action, "responding", False)))  # a user's action may not say
        rows["latency"].append(latency)
        rows["plan"].append(None if plan is None else np.array(plan.states[:, :2]))
        rows["participants"].append([[p.x, p.y, p.heading, p.speed] for p in others])
        gaps = [clearance(ego_box, b) for b in boxes]
        rows["clearance"].append(gaps)
        plans.append(plan)
        # clearance is exactly 0 when (and only when) the separating-axis test finds overlap
        hit = next((i for i, gap in enumerate(gaps) if gap == 0.0), None)
        if hit is not None:
            collision, collision_time = hit, t
            impact = float(np.linalg.norm(ego.velocity - others[hit].velocity))
            rows["control"].append([np.nan, np.nan])  # no control is applied after the impact
            break

        applied = plant.command(np.asarray(action.control, float))
        rows["control"].append(applied.tolist())
        state = plant.step(np.array([ego.x, ego.y, ego.heading, ego.speed]))
        world = World(ego, dict(zip(ids, others)))
        others = [agent.step(p, t, dt, world) for agent, p in zip(agents, others)]
        ego = dataclasses.replace(ego, x=float(state[0]), y=float(state[1]), heading=float(state[2]),
                                  speed=float(state[3]), acceleration=float(applied[0]), steering=float(applied[1]))
        if progress is not None:
            progress(k + 1, steps)

    n_plan = horizon_points or 1
    plan_array = np.full((len(rows["time"]), n_plan, 2), np.nan)
    for i, points in enumerate(rows["plan"]):
        if points is not None:
            plan_array[i] = points
    n = len(ids)
    log = Log(
        scenario=scenario.name, controller=getattr(controller, "name", type(controller).__name__), dt=dt,
        time=np.array(rows["time"]), ego=np.array(rows["ego"]), control=np.array(rows["control"]),
        level=np.array(rows["level"], dtype=int), risk=np.array(rows["risk"]),
        direction=np.array(rows["direction"], dtype=int), dominant=np.array(rows["dominant"], dtype=int),
        message=np.array(rows["message"], dtype=str), note=np.array(rows["note"], dtype=str),
        response=np.array(rows["response"], dtype=bool),
        latency=np.array(rows["latency"]), plan=plan_array,
        participants=np.array(rows["participants"], dtype=float).reshape(len(rows["time"]), n, 4),
        participant_ids=np.array(ids, dtype=str),
        participant_sizes=np.array([[s.initial.length, s.initial.width] for s in scenario.participants]).reshape(n, 2),
        ego_size=np.array([scenario.ego.length, scenario.ego.width]),
        clearance=np.array(rows["clearance"], dtype=float).reshape(len(rows["time"]), n),
        collision=collision, collision_time=collision_time, impact_speed=impact,
    )
    return Run(scenario, log, tuple(plans))


__all__ = ["EgoState", "Log", "Run", "simulate"]
