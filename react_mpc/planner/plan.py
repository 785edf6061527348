"""The planner's answer for one step: an immutable :class:`Plan`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Iterator, Mapping

import numpy as np

from .._frozen import FrozenDict, ReadOnlyArrays
from ..risk import Assessment
from .._repr import num as _num, plural as _plural, summary as _summary, text as _text
from .modes import ConstraintMode

#: Plan statuses other than "ok": why the fallback plan was returned.
FALLBACK_REASONS = ("deadline", "solver_failed", "non_finite", "defect", "constraint_violation", "error")


class LazyCost(Mapping):
    """A read-only cost breakdown evaluated on first access: it takes one more CasADi
    evaluation of the objective, which a control loop that never looks should not pay.
    Pickled or copied, it is evaluated first and travels as its values (the evaluation
    closes over the compiled problem, which stays in the process that built it)."""

    def __init__(self, evaluate: Callable[[], Mapping[str, float]]):
        self._evaluate: Callable[[], Mapping[str, float]] | None = evaluate
        self._values: dict[str, float] | None = None

    @classmethod
    def evaluated(cls, values: Mapping[str, float]) -> "LazyCost":
        """A breakdown whose values are already known."""
        cost = cls(None)
        cost._values = {name: float(value) for name, value in values.items()}
        return cost

    def _get(self) -> dict[str, float]:
        values = self._values
        if values is None:
            # Read once: a plan read from two threads may evaluate twice, but never calls
            # an evaluation the other thread has just dropped (_values is set before it is).
            evaluate = self._evaluate
            if evaluate is None:
                return self._values
            values = {name: float(value) for name, value in evaluate().items()}
            self._values = values
            self._evaluate = None
        return values

    def __reduce__(self):
        return LazyCost.evaluated, (self._get(),)

    def __getitem__(self, key: str) -> float:
        return self._get()[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._get())

    def __len__(self) -> int:
        return len(self._get())

    def __repr__(self) -> str:
        return repr(self._get())


@dataclass(frozen=True)
class Plan(ReadOnlyArrays):
    """Planned trajectory and everything needed to trust (or distrust) it.

    ``states`` (N+1, 4): x, y, heading, speed at t_k = k·dt, row 0 the current state;
    ``controls`` (N, 2): acceleration [m/s²] and steering angle [rad] held over each
    stage — apply ``controls[0]``. ``status`` is "ok" or the reason for a fallback
    (:data:`FALLBACK_REASONS`; "deadline" only when the planner was given a wall-clock
    deadline), or "unsafe": no plan that keeps the constraints was found, and this is the
    optimiser's, with the least violation. Every plan is finite and applicable; ``safe``
    says whether it was verified collision-free against the predictions (no slack) and
    within the road band along the whole horizon — "ok" implies it.

    A plan pickles and deep-copies (its arrays stay read-only, its cost breakdown is
    evaluated on the way), so it can be logged or returned from a process pool.
    """

    states: np.ndarray
    controls: np.ndarray
    dt: float
    level: int  # the level that selected the mode: REACT's after the planner's hold (assessment.level is REACT's own); the DRF's in the DRF ablation
    mode: str  # the supervisor state whose constraint mode was used (supervisor.py STATES; escalated: "emergency")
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
    max_collision_slack: float = 0.0  # largest collision-constraint violation the solver accepted
    ignored: int = 0  # participants beyond max_participants left out of the problem (the farthest over the horizon)
    timing: Mapping[str, float] = field(default_factory=FrozenDict)  # where step_time went [s]: prediction (with the input
    # checks), assessment, linearisation (QP data), qp (the QP solver; IPOPT: its whole call), other

    safe: bool = False  # verified: no collision with a predicted participant, within the road band, at every stage
    solves: int = 0  # optimiser calls of the step: the first, re-linearisations on curves, escalation, refinement, manoeuvre classes

    @property
    def fallback(self) -> bool:
        """The plan is a fallback, not the optimiser's (see ``status``)."""
        return self.status in FALLBACK_REASONS

    @property
    def first_control(self) -> np.ndarray:
        """The control to apply now: (acceleration [m/s²], steering [rad])."""
        return self.controls[0]

    @property
    def times(self) -> np.ndarray:
        """Time of each planned state from now [s]."""
        return self.dt * np.arange(len(self.states))

    @property
    def direction(self) -> str:
        """REACT's dominant sector d* (one of ``SECTORS``)."""
        return self.assessment.direction

    @property
    def message(self) -> str:
        """REACT's warning message for the driver."""
        return self.assessment.message

    @_summary
    def __repr__(self) -> str:
        """Status, level, mode, horizon, the first control and the timings; never the arrays or
        the (lazily evaluated) cost breakdown."""
        kind = "fallback" if self.fallback else "optimiser"
        stages = int(np.shape(self.controls)[0]) if np.ndim(self.controls) else 0
        dt = self.dt if isinstance(self.dt, (int, float)) else float("nan")
        controls = np.asarray(self.controls, float)
        if controls.ndim == 2 and controls.shape[0] and controls.shape[1] >= 2:
            first = f"a={_num(controls[0, 0], '+.2f')} m/s² δ={_num(controls[0, 1], '+.3f')} rad"
        else:
            first = "none"
        extras = []
        if not self.max_collision_slack < 1e-6:  # solver round-off is not worth a mention; NaN is
            extras.append(f"collision slack {_num(self.max_collision_slack, '.2g')}")
        if self.ignored:
            extras.append(f"{self.ignored} participants ignored")
        extra = "".join(f", {item}" for item in extras)
        assessment = self.assessment
        react = (f"REACT level {assessment.level} R_t={_num(assessment.risk, '.2f')} d*={assessment.direction}: "
                 f"{_text(assessment.message, 70)}") if assessment is not None else "no assessment"
        return (f"Plan(status={self.status!r} ({kind}), safe={self.safe}, level={self.level}, mode={self.mode!r}, "
                f"horizon {stages} stages × {_num(dt, '.2g')} s = {_num(stages * dt, '.1f')} s, "
                f"backend={self.backend!r},\n"
                f"  first control {first}, solve {_num(1e3 * self.solve_time, '.1f')} ms in "
                f"{_plural(self.iterations, 'iteration')}, step {_num(1e3 * self.step_time, '.1f')} ms, "
                f"defect {_num(self.defect, '.2g')}{extra},\n"
                f"  {react}, detail={_text(self.detail, 60)})")
