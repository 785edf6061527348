"""Controllers that drive the simulated ego: the REACT planner, plain cruise control, adaptive
cruise control (IDM) and a human driver with a perception–reaction delay (the paper's
"without warning" condition).

A controller has ``reset()`` and ``act(t, ego, participants, road, desired_speed, braking)
-> Action``, and optionally ``period`` [s], the only step length it can serve (the
simulator refuses a scenario of another ``dt``); ``Action.responding`` marks the steps
where it reacts to a hazard, which the metrics score as its warnings
(``first_response_time``, ``response_miss``, ...). Users plug in their own by providing
the same two methods; the benchmark's registry of named controllers is ``react_mpc.bench.sweep.CONTROLLERS``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..params import VehicleParameters, vehicle_parameters
from ..planner import Plan, Planner
from ..resources import parameter_set
from ..risk.baselines import find_lead
from ..scene import EgoState, Road
from ..traffic import Traffic, along_speed
from ..vehicle.lane_keeping import curve_feedforward, lane_keeping_steer as steer_law
from .behaviours import idm_acceleration, idm_parameters
from .geometry import corners, overlap


@dataclass(frozen=True)
class Action:
    control: np.ndarray  # (acceleration [m/s²], steering [rad]) to apply
    plan: Plan | None = None  # the planner's plan, if the controller plans
    note: str = ""  # what the controller is doing, for the log
    # The controller departs from nominal driving because of a hazard it perceives: its own
    # warning (REACT: level ≥ 1; AEB: braking; human: braking). Scored like REACT's warnings.
    responding: bool = False


def lane_keeping_steer(ego: EgoState, road: Road, vehicle: VehicleParameters) -> float:
    """Steering that holds the centre of the current lane, on curves with the feed-forward
    of its curvature (``vehicle/lane_keeping.py``)."""
    _, lateral = road.to_frame(ego.x, ego.y)
    lane = road.lane_index(ego.x, ego.y)
    centre = road.lanes[lane if lane is not None else 0].offset
    heading_error = math.remainder(ego.heading - float(road.heading_at(ego.x, ego.y)), 2 * math.pi)
    return steer_law(heading_error, float(lateral) - centre, ego.speed, vehicle.max_steer,
                     feedforward=curve_feedforward(road, ego.x, ego.y, centre, vehicle))


class ReactController:
    """The risk-aware MPC of :mod:`react_mpc.planner`."""

    name = "react"

    def __init__(self, planner: Planner | None = None, **planner_options):
        self.planner = planner if planner is not None else Planner(**planner_options)

    def __repr__(self) -> str:
        return f"ReactController({self.planner!r})"

    @property
    def period(self) -> float:
        """The planner's step [s] (``ControllerParameters.dt``): the only ``dt`` it can be run at."""
        return self.planner.parameters.dt

    def reset(self) -> None:
        self.planner.reset()

    def act(self, t, ego, participants, road, desired_speed, braking) -> Action:
        plan = self.planner.step(ego, participants, road, braking=braking, desired_speed=desired_speed)
        note = plan.mode if plan.status == "ok" else f"fallback: {plan.status}" if plan.fallback else \
            f"{plan.status}: {plan.mode}"  # "unsafe": the optimiser's plan, with the least violation
        return Action(np.array(plan.controls[0]), plan, note,
                      responding=plan.level >= 1)


class CruiseController:
    """Plain cruise control with lane keeping: holds the desired speed and the lane centre,
    blind to everyone else — the "without REACT" reference that the hazardous scenarios
    must defeat."""

    name = "cruise"

    def __init__(self, vehicle: str = "sedan"):
        self.vehicle = vehicle_parameters(vehicle)
        cruise = parameter_set("drivers.toml", "cruise")
        self.gain, self.limit = cruise["speed_gain"], cruise["cruise_accel"]

    def reset(self) -> None:
        pass

    def act(self, t, ego, participants, road, desired_speed, braking) -> Action:
        accel = float(np.clip(self.gain * (desired_speed - ego.speed), -self.limit, self.limit))
        return Action(np.array([accel, lane_keeping_steer(ego, road, self.vehicle)]), note="cruise")


class ACCController(CruiseController):
    """Adaptive cruise control: the intelligent driver model behind the lead in the lane."""

    name = "acc"

    def __init__(self, vehicle: str = "sedan"):
        super().__init__(vehicle)
        self.idm = idm_parameters()

    def longitudinal(self, ego, participants, road, desired_speed) -> float:
        lead = find_lead(ego, participants, road)
        gap, closing = (None, 0.0)
        if lead is not None:
            index, gap = lead
            other = participants[index]
            closing = ego.speed - other.speed * math.cos(other.heading - ego.heading)
        return idm_acceleration(ego.speed, desired_speed, gap, closing, self.idm)

    def act(self, t, ego, participants, road, desired_speed, braking) -> Action:
        accel = float(np.clip(self.longitudinal(ego, participants, road, desired_speed),
                              -self.vehicle.max_brake, self.vehicle.max_accel))
        return Action(np.array([accel, lane_keeping_steer(ego, road, self.vehicle)]), note="acc")


class HumanDriver(ACCController):
    """A driver who follows like the intelligent driver model until a conflict is
    perceived, then brakes after a perception–reaction time.

    A conflict is perceived when, extrapolating everyone at constant velocity, the ego's
    body would come within ``conflict_margin`` of the body of a participant ahead within
    ``perceive_ttc`` seconds (exact rectangle tests every 0.1 s).
    """

    name = "human"
    driver_pedal = True  # its braking is a driver's pedal: REACT's S_brake (eq. 11, Table 2)

    def __init__(self, vehicle: str = "sedan"):
        super().__init__(vehicle)
        p = parameter_set("drivers.toml", "human")
        self.reaction_time, self.perceive_ttc = p["reaction_time"], p["perceive_ttc"]
        self.margin, self.brake = p["conflict_margin"], p["brake"]
        self.reset()

    def reset(self) -> None:
        self.perceived_at: float | None = None

    def _conflict(self, ego, participants) -> bool:
        m = self.margin
        c, s = math.cos(ego.heading), math.sin(ego.heading)
        # Drivers watch ahead: a car closing from behind is not braked for.
        participants = [o for o in participants if c * (o.x - ego.x) + s * (o.y - ego.y) > 0.0]
        for t in np.arange(0.0, self.perceive_ttc + 1e-9, 0.1):
            box = corners(ego.x + ego.velocity[0] * t, ego.y + ego.velocity[1] * t, ego.heading,
                          ego.length + 2 * m, ego.width + 2 * m)
            for other in participants:
                v = other.velocity
                if overlap(box, corners(other.x + v[0] * t, other.y + v[1] * t, other.heading,
                                        other.length, other.width)):
                    return True
        return False

    def act(self, t, ego, participants, road, desired_speed, braking) -> Action:
        if self.perceived_at is None and self._conflict(ego, participants):
            self.perceived_at = t
        steer = lane_keeping_steer(ego, road, self.vehicle)
        if self.perceived_at is not None and t >= self.perceived_at + self.reaction_time:
            if not self._conflict(ego, participants) and ego.speed > 0.5:
                self.perceived_at = None  # the conflict is over
            else:
                return Action(np.array([-self.brake, steer]), note="human: braking", responding=True)
        accel = float(np.clip(self.longitudinal(ego, participants, road, desired_speed),
                              -self.vehicle.max_brake, self.vehicle.max_accel))
        note = "human: reacting" if self.perceived_at is not None else "human: cruise"
        return Action(np.array([accel, steer]), note=note)



class MirrorDriver(HumanDriver):
    """The human driver of :class:`HumanDriver` who also watches the mirror: a car closing
    from behind in the lane (reaching the ego within ``mirror_ttc`` at constant speeds,
    within ``mirror_range``) is escaped by speeding up at ``escape_accel``, up to
    ``escape_gain_kmh`` over the desired speed, when the room ahead allows it
    (``models/drivers.toml`` [mirror]). The baseline that REACT's rear warning is fairly
    compared with: the plain human model only looks ahead."""

    name = "human-mirror"

    def __init__(self, vehicle: str = "sedan"):
        super().__init__(vehicle)
        p = parameter_set("drivers.toml", "mirror")
        self.mirror_ttc, self.mirror_range = p["mirror_ttc"], p["mirror_range"]
        self.escape_accel, self.escape_gain = p["escape_accel"], p["escape_gain_kmh"] / 3.6
        self.free_headway = p["free_headway"]

    def _rear_threat(self, traffic: Traffic) -> bool:
        """A car closing from behind in the lane, seen in the mirror within ``mirror_ttc``."""
        ego = traffic.ego
        for other in traffic.others:
            behind = -traffic.ahead(other) - 0.5 * (ego.length + other.length)
            closing = along_speed(ego, other) - ego.speed
            if (0.0 < behind <= self.mirror_range and closing > 0.1 and behind / closing < self.mirror_ttc
                    and traffic.body(other).lane == traffic.me.lane):
                return True
        return False

    def _room_ahead(self, traffic: Traffic) -> bool:
        """Nobody in the lane ahead within ``free_headway`` (at least 1 s at 1 m/s)."""
        ego = traffic.ego
        return not any(0.0 < traffic.gap(other, traffic.ahead(other)) < self.free_headway * max(ego.speed, 1.0)
                       and traffic.body(other).lane == traffic.me.lane for other in traffic.others)

    def act(self, t, ego, participants, road, desired_speed, braking) -> Action:
        action = super().act(t, ego, participants, road, desired_speed, braking)
        traffic = Traffic(ego, participants, road)
        if action.responding or not self._rear_threat(traffic):
            return action
        if not self._room_ahead(traffic) or ego.speed >= desired_speed + self.escape_gain:
            return action
        accel = min(self.escape_accel, self.vehicle.max_accel)
        return Action(np.array([accel, action.control[1]]), note="human: escaping forward", responding=True)
