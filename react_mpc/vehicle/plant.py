"""The ego's plant in a closed loop: its actuators and the kinematic bicycle they drive.

One object for every loop that moves the ego by the project's own bicycle (the
simulator's, the CommonRoad adapter's), so each limits, delays and steps it alike::

    plant = Plant("sedan", dt=0.1, applied=np.array([0.0, 0.0]))
    plant.command(control)         # limited to the actuators (and delayed), now in force
    state = plant.step(state)      # one step of dt under it

A command is limited by :func:`~react_mpc.vehicle.limits.limit_controls` from the inputs
in force, then joins a queue ``delay`` steps long: what leaves the queue is what the
actuators apply. The loops that hand the ego to another simulator (SUMO moves it to the
plan's pose, highway-env steps its own) have no plant here.
"""

from __future__ import annotations

import numpy as np

from ..params import VehicleParameters
from .bicycle import KinematicBicycle
from .limits import limit_controls


class Plant:
    """The actuators and the bicycle of one vehicle stepping every ``dt`` [s].

    ``applied`` is (a [m/s²], δ [rad]) in force at the start; ``delay`` the actuator delay
    in whole steps (the queue starts full of ``applied``). :attr:`applied` is what the
    actuators apply now."""

    def __init__(self, vehicle: VehicleParameters | str, dt: float, applied: np.ndarray, delay: int = 0):
        self.model = KinematicBicycle(vehicle, dt)
        self.vehicle: VehicleParameters = self.model.parameters
        self.dt = self.model.dt
        self.applied = applied
        self._queue = [applied] * delay

    def command(self, control, hold: float | None = None) -> np.ndarray:
        """Command ``control`` (a [m/s²], δ [rad]) to be held for ``hold`` [s] (default
        ``dt``; a loop that plans less often than it steps holds a command for several
        steps, and the rate limits reach that much further). Returns the inputs in force
        now: the limited command, or with a delay the one commanded ``delay`` steps ago."""
        self._queue.append(limit_controls(control, self.applied, self.vehicle, self.dt if hold is None else hold))
        self.applied = self._queue.pop(0)
        return self.applied

    def step(self, state: np.ndarray) -> np.ndarray:
        """The state (x, y, ψ, v) [m, m, rad, m/s] one step of ``dt`` after ``state`` under
        the inputs in force (:meth:`KinematicBicycle.step`: the vehicle does not reverse)."""
        return self.model.step(state, self.applied)


__all__ = ["Plant"]
