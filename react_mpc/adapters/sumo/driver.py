"""Commanding a SUMO vehicle: the plan's pose one SUMO step ahead, and :class:`ReactDriver`,
the planner as the driver of a vehicle."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ... import _validate as check
from ...planner import Plan, Planner
from ...scene import EgoState, Participant, Road
from .frames import angle_of, front_of
from .road import AHEAD, BEHIND, _blocks, road_along, road_edges
from .scene import MAX_RADIUS, RADIUS, ego_state, participants, subscribe, unsubscribe
from .session import _present, connection


def state_at(plan: Plan, t: float) -> np.ndarray:
    """The plan's (x, y, heading, speed) at time ``t`` [s] after its start (linear between
    its stages; ``t`` of one stage is ``plan.states[1]``)."""
    t = check.finite("t", t)
    states, dt = np.asarray(plan.states, float), float(plan.dt)
    if not 0.0 <= t <= dt * (len(states) - 1) + 1e-9:
        raise ValueError(f"t must lie within the plan's horizon [0, {dt * (len(states) - 1):g}] s, got {t!r}")
    k = min(int(t / dt + 1e-9), len(states) - 2)
    w = t / dt - k
    if abs(w) < 1e-9:
        return states[k].copy()
    return (1.0 - w) * states[k] + w * states[k + 1]


def command(sumo, vehicle_id: str, state: Sequence[float], length: float) -> None:
    """Move ``vehicle_id`` to the pose (x, y, heading) of a body of ``length`` centred at
    (x, y), and set its speed, at the next simulation step (package docstring: Commands).
    With SUMO's default speed mode the speed set is capped by the vehicle's ``decel`` and
    ``accel``; :class:`ReactDriver` switches the checks off (speed mode 0)."""
    x, y, heading, speed = (check.finite(f"state[{i}]", value) for i, value in enumerate(state[:4]))
    fx, fy = front_of((x, y), heading, length)
    sumo.vehicle.moveToXY(vehicle_id, "", -1, fx, fy, angle=angle_of(heading), keepRoute=2)
    sumo.vehicle.setSpeed(vehicle_id, max(speed, 0.0))


@dataclass
class ReactDriver:
    """The planner as the driver of vehicle ``vehicle_id`` in a running SUMO simulation
    (example: package docstring). Call :meth:`step` once before each ``simulationStep``.

    ``sumo`` is the libsumo or traci module or a ``traci.Connection`` (default: the loaded
    libsumo simulation, else TraCI's). ``desired_speed`` [m/s] defaults to the speed SUMO
    allows the vehicle (the lane's limit times its speed factor, capped by its maximum
    speed). ``radius`` [m]: the participants' circle; ``ahead`` and ``behind`` [m]: the road's
    reach along the route (:func:`road_edges`). The driver takes the vehicle over at its first
    step (SUMO's speed checks and lane changes off, a context subscription for the
    neighbours) and hands it back at :meth:`release`.
    """

    planner: Planner
    vehicle_id: str = "ego"
    sumo: object = None
    desired_speed: float | None = None
    radius: float = RADIUS
    ahead: float = AHEAD
    behind: float = BEHIND

    def __post_init__(self) -> None:
        if not isinstance(self.planner, Planner):
            raise ValueError(f"ReactDriver.planner must be a Planner, got {self.planner!r}")
        if not isinstance(self.vehicle_id, str) or not self.vehicle_id:
            raise ValueError(f"ReactDriver.vehicle_id must be a SUMO vehicle id, got {self.vehicle_id!r}")
        if self.desired_speed is not None:
            self.desired_speed = check.non_negative("ReactDriver.desired_speed", self.desired_speed)
        self.radius = check.in_range("ReactDriver.radius", self.radius, 0.0, MAX_RADIUS)
        self.ahead = check.non_negative("ReactDriver.ahead", self.ahead)
        self.behind = check.non_negative("ReactDriver.behind", self.behind)
        self.sumo = connection(self.sumo)
        self.last_plan: Plan | None = None
        self._modes: tuple[int, int] | None = None  # the speed and lane-change modes before taking over
        self._applied: tuple[float, float] | None = None
        self._heading: float | None = None
        self._roads: dict[tuple, Road] = {}
        self._blocks: dict[tuple[str, str], list[list[str]]] = {}

    @property
    def in_control(self) -> bool:
        return self._modes is not None

    def take_over(self) -> None:
        """Take the vehicle from SUMO (the first :meth:`step` does it)."""
        if self.in_control:
            return
        _present(self.sumo, self.vehicle_id)
        step = float(self.sumo.simulation.getDeltaT())
        horizon = self.planner.parameters.dt * self.planner.horizon
        if not 0.0 < step <= horizon:
            raise ValueError(f"SUMO's step length {step:g} s must lie within the planner's horizon "
                             f"(0, {horizon:g}] s")
        v = self.sumo.vehicle
        self._modes = (int(v.getSpeedMode(self.vehicle_id)), int(v.getLaneChangeMode(self.vehicle_id)))
        v.setSpeedMode(self.vehicle_id, 0)
        v.setLaneChangeMode(self.vehicle_id, 0)
        subscribe(self.sumo, self.vehicle_id, self.radius)

    def release(self) -> None:
        """Hand the vehicle back to SUMO: its speed and lane-change modes as they were, its
        speed SUMO's again, the subscription dropped (nothing to do if it has left)."""
        if not self.in_control:
            return
        modes, self._modes = self._modes, None
        if self.vehicle_id in self.sumo.vehicle.getIDList():
            v = self.sumo.vehicle
            v.setSpeed(self.vehicle_id, -1.0)
            v.setSpeedMode(self.vehicle_id, modes[0])
            v.setLaneChangeMode(self.vehicle_id, modes[1])
            unsubscribe(self.sumo, self.vehicle_id)

    def reset(self) -> None:
        """A new episode: the planner reset and the vehicle released."""
        self.release()
        self.planner.reset()
        self.last_plan, self._applied, self._heading = None, None, None
        self._roads.clear()
        self._blocks.clear()

    def road(self) -> Road:
        """The vehicle's road now (cached per stretch of edges)."""
        edges = road_edges(self.sumo, self.vehicle_id, self.ahead, self.behind)
        vclass = self.sumo.vehicle.getVehicleClass(self.vehicle_id)
        lane = self.sumo.vehicle.getLaneID(self.vehicle_id)
        if (edges[0], vclass) not in self._blocks:
            self._blocks[edges[0], vclass] = _blocks(self.sumo, edges[0], vclass)
        blocks = self._blocks[edges[0], vclass]
        key = (edges, vclass, lane if len(blocks) > 1 else None)
        if key not in self._roads:
            self._roads[key] = road_along(self.sumo, edges, vclass, lane)
        return self._roads[key]

    def scene(self) -> tuple[EgoState, list[Participant], Road]:
        """What the planner sees now: the ego, the participants and the road."""
        ego = ego_state(self.sumo, self.vehicle_id, self._applied, self._heading,
                        vehicle_set=self.planner.vehicle_name or "sedan")
        others = participants(self.sumo, self.vehicle_id, self.radius, subscribed=self.in_control)
        return ego, others, self.road()

    def desired(self) -> float:
        """The speed [m/s] the planner is asked for: ``desired_speed``, else SUMO's allowed one."""
        if self.desired_speed is not None:
            return self.desired_speed
        v = self.sumo.vehicle
        return min(float(v.getAllowedSpeed(self.vehicle_id)), float(v.getMaxSpeed(self.vehicle_id)))

    def step(self) -> Plan:
        """Plan from SUMO's scene and command the plan's pose one SUMO step ahead."""
        self.take_over()
        ego, others, road = self.scene()
        plan = self.planner.step(ego, others, road, desired_speed=self.desired())
        step = float(self.sumo.simulation.getDeltaT())
        state = state_at(plan, step)
        command(self.sumo, self.vehicle_id, state, ego.length)
        self.last_plan = plan
        last = min(max(math.ceil(step / plan.dt - 1e-9) - 1, 0), len(plan.controls) - 1)  # in force at the step's end
        self._applied = (float(plan.controls[last][0]), float(plan.controls[last][1]))
        self._heading = float(state[2])
        return plan
