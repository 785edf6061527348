"""The planner's answer for one step: an immutable :class:`Plan`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from ..risk import Assessment
from .modes import ConstraintMode

#: Plan statuses other than "ok": why the fallback plan was returned.
FALLBACK_REASONS = ("time_budget", "solver_failed", "non_finite", "defect", "error")


@dataclass(frozen=True)
class Plan:
    """Planned trajectory and everything needed to trust (or distrust) it.

    ``states`` (N+1, 4): x, y, heading, speed at t_k = k·dt, row 0 the current state;
    ``controls`` (N, 2): acceleration [m/s²] and steering angle [rad] held over each
    stage — apply ``controls[0]``. ``status`` is "ok" or the reason for a fallback
    (:data:`FALLBACK_REASONS`); a fallback plan is still finite and safe to apply.
    """

    states: np.ndarray
    controls: np.ndarray
    dt: float
    level: int  # the assessment's warning level
    mode: str  # constraint mode used ("nominal", "decelerate", "emergency")
    status: str
    detail: str  # solver message, or what the fallback did and why
    backend: str
    iterations: int
    solve_time: float  # solver wall time [s]
    step_time: float  # whole planner step: prediction, assessment, solve [s]
    cost: Mapping[str, float]  # tracking / comfort / risk / slack at the returned plan
    defect: float  # largest dynamics residual of states vs. controls
    limits: ConstraintMode
    assessment: Assessment

    @property
    def fallback(self) -> bool:
        return self.status != "ok"

    @property
    def first_control(self) -> np.ndarray:
        return self.controls[0]

    @property
    def times(self) -> np.ndarray:
        return self.dt * np.arange(len(self.states))

    @property
    def direction(self) -> str:
        return self.assessment.direction

    @property
    def message(self) -> str:
        return self.assessment.message
