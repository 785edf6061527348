"""One call from a scene to a warning: :func:`assess` (paper Algorithm 1)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from .. import _validate as check
from .._frozen import FrozenDict
from .._repr import energy as _energy, num as _num, summary as _summary, text as _text
from ..params import NormalisationParameters, RiskParameters
from ..scene import EgoState, Participant, Road
from .inputs import resolve_scene
from .riskmap import (SECTORS, RiskMap, frame_heading, mean_risk, preview, preview_times, sector_means, sector_of,
                      sector_peaks)
from .warning import level_of, message, recommended_action, thresholds


@dataclass(frozen=True)
class Assessment:
    """Everything REACT knows about the current scene (Algorithm 1's return values)."""

    level: int  # 0 safe, 1 warning, 2 emergency (Table 2)
    direction: str  # dominant risk direction d*, one of SECTORS
    # normalised runtime risk R_t in [0, 1) of the governing scene: the earliest scene of the
    # preview that reaches ``level`` (a later scene may be riskier still; ``preview`` has them all)
    risk: float
    raw_risk: float  # mean cell risk of eq. 9 in the governing scene [J]
    sector_risks: Mapping[str, float]  # mean cell risk per sector in that scene, eq. 10 [J]
    dominant: Participant | None  # participant contributing most to d* (None: the road)
    dominant_index: int | None  # its index in the participants given
    thresholds: tuple[float, float]  # (T1', T2') of eq. 11
    action: str  # recommended response
    message: str  # human-readable warning
    map: RiskMap  # the grid of the governing scene, its coordinates and its cell risks
    lookahead: float  # τ of the governing scene: 0 = now, else the predicted scene τ s ahead [s]
    preview: tuple[tuple[float, float], ...]  # (τ, R_t) of every scene assessed

    @_summary
    def __repr__(self) -> str:
        """Level, risk, thresholds, d* and the dominant participant; the map summarised (no arrays)."""
        name = _LEVEL_NAMES.get(self.level, "?")
        t1, t2 = self.thresholds
        if self.dominant is not None:
            dominant = f"{self.dominant.label} (#{self.dominant_index})"
        else:
            dominant = "road" if self.dominant_index is None else f"#{self.dominant_index}"
        horizon = max((float(t) for t, _ in self.preview), default=0.0)
        return (f"Assessment(level={self.level} ({name}), risk R_t={_num(self.risk, '.3f')} "
                f"(Ū={_energy(self.raw_risk)}), thresholds T1'={_num(t1, '.2f')} T2'={_num(t2, '.2f')}, "
                f"d*={self.direction}, dominant={dominant}, lookahead={_num(self.lookahead, '.1f')} s "
                f"(preview: {len(self.preview)} scenes to {horizon:.1f} s),\n"
                f"  message={_text(self.message, 120)},\n"
                f"  map={self.map!r})")


#: Names of the warning levels of Table 2.
_LEVEL_NAMES = {0: "safe", 1: "warning", 2: "emergency"}


def normalise(raw_risk, ego: EgoState, params: RiskParameters):
    """Normalised runtime risk R_t = 1 − exp(−Ū / (κ·½·m_ego·max(v, v_floor)²)).

    Ū/(½ m v²) is the mean risk energy in Ω as a fraction of the ego's own kinetic
    energy; κ (``reference_fraction``) is the fraction that maps to 1 − 1/e ≈ 0.63. The
    exponential keeps R_t in [0, 1) so the paper's thresholds T1 = 0.3, T2 = 0.7 apply.
    """
    return 1.0 - np.exp(-np.asarray(raw_risk) / reference_energy(ego.speed, ego.mass, params.normalisation))


def reference_energy(speed: float, mass: float, params: NormalisationParameters) -> float:
    """E_ref = κ·½·m·max(v, v_floor)² [J]: the risk energy that R_t maps to 1 − 1/e.

    The planner divides its REACT cost by the same quantity, so the cost weight means
    the same thing at every speed."""
    return params.reference_fraction * 0.5 * mass * max(speed, params.speed_floor) ** 2


def _dominant(grid: RiskMap, sector: int) -> int | None:
    """The participant whose risk in ``sector`` (d*'s) is the largest, unless the road's
    is larger there (then d* is the road's: None)."""
    shares = sector_means(grid.participant_risk, grid)[:, sector]
    leader = int(np.argmax(shares))
    return leader if shares[leader] >= sector_means(grid.road_risk, grid)[sector] else None


def assess(
    ego: EgoState,
    participants: Sequence[Participant] = (),
    road: Road | None = None,
    *,
    braking: float = 0.0,
    desired_speed: float | None = None,
    parameters: RiskParameters | str = "default",
) -> Assessment:
    """Assess the runtime risk of a scene and grade the warning (Algorithm 1).

    ``braking`` is S_brake ∈ [0, 1]; ``desired_speed`` [m/s] gives Δv of eq. 11 (none:
    Δv = 0); ``parameters`` a :class:`RiskParameters` or the name of a set in
    ``models/risk.toml``; without ``road``, one lane along the ego's heading.
    """
    ego, others, road, params = resolve_scene(ego, participants, road, parameters)
    braking = check.in_range("braking", braking, 0.0, 1.0)
    delta_v = 0.0
    if desired_speed is not None:
        delta_v = 3.6 * (check.non_negative("desired_speed", desired_speed) - ego.speed)

    times = preview_times(params.grid)
    batch = preview(ego, others, road, params, times)
    risks = normalise(batch.mean_risks(), ego, params)
    t1, t2 = thresholds(params.warning, braking, delta_v)
    levels = [level_of(float(r), t1, t2, braking) for r in risks]
    level = max(levels)
    governing = levels.index(level)  # the earliest scene that reaches the level: now, when nothing does
    lookahead = float(times[governing])
    grid = batch.risk_map(governing)  # the scene predicted(ego, others, road, lookahead), already assessed
    total = grid.total
    raw = mean_risk(total, grid)  # eq. 9
    sectors = sector_means(total, grid)  # eq. 10
    best = int(np.argmax(sector_peaks(total, grid)))  # d*: see sector_peaks for why not argmax(sectors)
    direction = SECTORS[best]

    dominant_index = _dominant(grid, best) if others else None
    dominant = None if dominant_index is None else others[dominant_index]
    if lookahead > 0 and dominant is not None:
        # Where the threat is now, not where the extrapolation puts it: extrapolated past an
        # obstacle, the ego would otherwise read a stopped car ahead as a threat from behind.
        direction = SECTORS[sector_of(dominant.x - ego.x, dominant.y - ego.y, frame_heading(ego, road))]

    risk = float(risks[governing])
    return Assessment(
        level=level,
        direction=direction,
        risk=risk,
        raw_risk=raw,
        sector_risks=FrozenDict(zip(SECTORS, map(float, sectors))),
        dominant=dominant,
        dominant_index=dominant_index,
        thresholds=(t1, t2),
        action=recommended_action(level, direction),
        message=message(level, direction, dominant, ego, lookahead),
        map=grid,
        lookahead=lookahead,
        preview=tuple(zip(map(float, times), map(float, risks))),
    )
