"""The reference risk models of Table 1 (TTC, THW, RSS, DRF) in REACT's three-level form.

Every baseline is ``f(ego, participants, road, *, parameters=None) -> BaselineResult``
with ``value`` (continuous), ``level`` (0 safe / 1 warning / 2 emergency), ``source``
(index into ``participants`` of the participant that set the value, or ``None``) and
``name``. Parameters and thresholds live in ``models/baselines.toml`` with their sources.

Choices the paper leaves open:

* **Lead (TTC, THW, RSS).** The ego lane is ``road.lane_index(ego.x, ego.y)``. A
  participant is a candidate when its centre lies in that lane (as highD's
  ``precedingId``) and ahead of the ego's centre along the road; the lead is the
  candidate with the smallest bumper-to-bumper gap along the road (footprint extents in
  road coordinates, floored at 0). Off the road there is no lane and no lead. Speeds are velocity components along the road;
  accelerations are ignored. Anything outside the ego lane is invisible to these three
  models, which is the Table-1 limitation ("only considers longitudinal risks").
* **RSS** covers only the same-direction case with the other vehicle in front;
  vehicles behind and oncoming traffic are not modelled (a lead moving backwards along
  the road counts as stopped). ``value`` is the ratio gap / d_min (inf when d_min = 0).
* **DRF** sums over participants only (no road-edge cost, unit cost for every kind) and,
  as in the paper, has no field behind the ego; with the ego stopped (d_la = 0) it is
  zero. Field parameters are the paper's "normal" setting as carried by public
  re-implementations (t_la 3.5 s, p 0.0064, c 0.5 m, m 0.001, k_1 0, k_2 1.3823); the
  warning / emergency thresholds (1 and 5 m^2) are this project's calibration: for a
  stopped car ahead of an ego at 10 m/s they are crossed at gaps of about 25 m and 18 m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from typing import Callable, Sequence

import numpy as np

from .. import _validate as check
from ..params import vehicle_parameters, from_table
from ..resources import parameter_set
from ..scene import EgoState, Participant, Road, participants_tuple
from ..traffic import Traffic
from .field import NUMPY

INF = math.inf


@dataclass(frozen=True)
class BaselineResult:
    """One baseline's verdict on one scene."""

    name: str  # "TTC", "THW", "RSS" or "DRF"
    value: float  # TTC, THW [s]; RSS gap / d_min [-]; DRF perceived risk [m^2 at unit cost]
    level: int  # 0 safe, 1 warning, 2 emergency
    source: int | None  # index of the deciding participant, None when nothing decides


@dataclass(frozen=True)
class _TimeThresholds:
    """Level 1 below ``warning``, level 2 below ``emergency`` [s]."""

    warning: float
    emergency: float

    def __post_init__(self) -> None:
        name = type(self).__name__
        check.positive(f"{name}.warning", self.warning)
        check.positive(f"{name}.emergency", self.emergency)
        if self.emergency >= self.warning:
            raise ValueError(f"{name}.emergency must be < warning, got {self.emergency!r}")


@dataclass(frozen=True)
class TTCParameters(_TimeThresholds):
    """TTC thresholds [s]."""


@dataclass(frozen=True)
class THWParameters(_TimeThresholds):
    """THW thresholds [s]."""


@dataclass(frozen=True)
class RSSParameters:
    """ad-rss-lib longitudinal dynamics of the ego (rear vehicle) and the lead's braking."""

    response_time: float  # ρ [s]
    accel_max: float  # [m/s^2]
    brake_min: float  # [m/s^2], positive deceleration
    brake_max: float  # [m/s^2], positive deceleration
    max_speed_on_acceleration: float  # [m/s]
    warning_ratio: float  # [-]

    def __post_init__(self) -> None:
        check.non_negative("RSSParameters.response_time", self.response_time)
        check.non_negative("RSSParameters.accel_max", self.accel_max)
        for name in ("brake_min", "brake_max", "max_speed_on_acceleration"):
            check.positive(f"RSSParameters.{name}", getattr(self, name))
        if self.brake_max < self.brake_min:
            raise ValueError(f"RSSParameters.brake_max must be >= brake_min, got {self.brake_max!r}")
        if check.finite("RSSParameters.warning_ratio", self.warning_ratio) <= 1.0:
            raise ValueError(f"RSSParameters.warning_ratio must be > 1, got {self.warning_ratio!r}")


@dataclass(frozen=True)
class DRFParameters:
    """Driver's Risk Field of Kolekar et al. (2020); see ``models/baselines.toml``."""

    look_ahead: float  # t_la [s]
    steepness: float  # p [1/m^2]
    width_offset: float  # c [m]
    width_slope: float  # m [-]
    k_inner: float  # k_1 [1/rad]
    k_outer: float  # k_2 [1/rad]
    cost: float  # [-]
    cell: float  # quadrature step [m]
    warning: float  # [m^2]
    emergency: float  # [m^2]

    def __post_init__(self) -> None:
        for name in ("look_ahead", "steepness", "width_offset", "cost", "cell", "warning", "emergency"):
            check.positive(f"DRFParameters.{name}", getattr(self, name))
        for name in ("width_slope", "k_inner", "k_outer"):
            check.non_negative(f"DRFParameters.{name}", getattr(self, name))
        if self.emergency <= self.warning:
            raise ValueError(f"DRFParameters.emergency must be > warning, got {self.emergency!r}")


@dataclass(frozen=True)
class BaselineParameters:
    """The four parameter sets, as loaded by :func:`baseline_parameters`."""

    ttc: TTCParameters
    thw: THWParameters
    rss: RSSParameters
    drf: DRFParameters


@cache
def baseline_parameters(name: str = "default") -> BaselineParameters:
    """Load the parameter set ``name`` of ``models/baselines.toml``."""
    table = parameter_set("baselines.toml", name)
    parts = {"ttc": TTCParameters, "thw": THWParameters, "rss": RSSParameters, "drf": DRFParameters}
    missing = set(parts) - set(table)
    if missing:
        raise ValueError(f"models/baselines.toml [{name}]: missing table(s) {sorted(missing)}")
    return BaselineParameters(
        **{key: from_table(cls, table[key], f"models/baselines.toml [{name}.{key}]") for key, cls in parts.items()}
    )


# --- lead selection (TTC, THW, RSS) -----------------------------------------------------


def _along(road: Road, velocity: np.ndarray, x: float, y: float) -> float:
    """The speed along the road beside (x, y)."""
    heading = float(road.heading_at(x, y))
    return float(velocity[0] * math.cos(heading) + velocity[1] * math.sin(heading))


def find_lead(ego: EgoState, participants: Sequence[Participant], road: Road) -> tuple[int, float] | None:
    """(index, bumper-to-bumper gap [m]) of the nearest participant ahead in the ego's lane, or None.

    A participant belongs to the lane that holds its centre, as highD's ``precedingId``
    does; so a car cutting in becomes the lead only once its centre crosses the line —
    the longitudinal-only limitation Table 1 and Fig. 3 of the paper describe
    (:meth:`react_mpc.traffic.Traffic.lead_by_road`).
    """
    return Traffic(ego, participants, road).lead_by_road()


def _time_level(value: float, t: _TimeThresholds) -> int:
    return 2 if value < t.emergency else 1 if value < t.warning else 0


def _lead_scene(ego, participants, road, parameters):
    """Validated inputs, the lead (index, gap) or None, and the along-road speeds."""
    participants, params = _checked(ego, participants, road, parameters)
    lead = find_lead(ego, participants, road)
    if lead is None:
        return params, None, 0.0, 0.0, 0.0
    index, gap = lead
    return params, index, gap, _along(road, ego.velocity, ego.x, ego.y), \
        _along(road, participants[index].velocity, participants[index].x, participants[index].y)


def _checked(ego, participants, road, parameters):
    if not isinstance(ego, EgoState):
        raise ValueError(f"ego must be an EgoState, got {ego!r}")
    if not isinstance(road, Road):
        raise ValueError(f"road must be a Road, got {road!r}")
    if parameters is not None and not isinstance(parameters, BaselineParameters):
        raise ValueError(f"parameters must be BaselineParameters, got {parameters!r}")
    return participants_tuple(participants), parameters or baseline_parameters()


def ttc(ego, participants, road, *, parameters: BaselineParameters | None = None) -> BaselineResult:
    """Time to collision gap / (v_e − v_l) with the lead [s]; inf when not closing (Table 1)."""
    params, index, gap, v_e, v_l = _lead_scene(ego, participants, road, parameters)
    value = gap / (v_e - v_l) if index is not None and v_e > v_l else INF
    return BaselineResult("TTC", value, _time_level(value, params.ttc), index)


def thw(ego, participants, road, *, parameters: BaselineParameters | None = None) -> BaselineResult:
    """Time headway gap / v_e to the lead [s]; inf when the ego does not move forward (Table 1)."""
    params, index, gap, v_e, _ = _lead_scene(ego, participants, road, parameters)
    value = gap / v_e if index is not None and v_e > 0.0 else INF
    return BaselineResult("THW", value, _time_level(value, params.thw), index)


# --- RSS (Shalev-Shwartz et al. 2017, as implemented by ad-rss-lib) ----------------------


def rss_stopping_distance(
    speed: float, response_time: float, accel_max: float, brake_min: float, max_speed: float = INF
) -> float:
    """Distance [m] covered when accelerating at ``accel_max`` for ``response_time`` (capped at
    ``max_speed``) and then braking at ``brake_min`` to a stop: ad-rss-lib's "stated braking
    pattern" (tests/RSSFormulaTestsCalculateDistanceAfterStatedBrakingPattern.cpp: 100 km/h,
    1 s, 3.5 m/s², 4 m/s² → 151.81 m)."""
    speed = check.non_negative("speed", speed)
    rho = check.non_negative("response_time", response_time)
    accel = check.non_negative("accel_max", accel_max)
    brake = check.positive("brake_min", brake_min)
    # Time spent accelerating before the cap; a car already above the cap just holds its speed.
    t_acc = rho if accel == 0.0 else min(rho, max(max_speed - speed, 0.0) / accel)
    v_end = speed + accel * t_acc
    during = speed * t_acc + 0.5 * accel * t_acc**2 + v_end * (rho - t_acc)
    return during + v_end**2 / (2.0 * brake)


def rss_safe_distance(rear_speed: float, front_speed: float, params: RSSParameters) -> float:
    """RSS minimum longitudinal gap d_min [m], same direction, rear vehicle = ego:
    [v_r ρ + ½ a ρ² + (v_r + ρ a)² / (2 b_min) − v_f² / (2 b_max)]⁺."""
    rear = rss_stopping_distance(
        rear_speed, params.response_time, params.accel_max, params.brake_min, params.max_speed_on_acceleration
    )
    front = check.non_negative("front_speed", front_speed) ** 2 / (2.0 * params.brake_max)
    return max(rear - front, 0.0)


def rss(ego, participants, road, *, parameters: BaselineParameters | None = None) -> BaselineResult:
    """RSS: value = gap / d_min; level 2 when gap < d_min, 1 when gap < warning_ratio · d_min."""
    params, index, gap, v_e, v_l = _lead_scene(ego, participants, road, parameters)
    # Only forward motion enters: a lead moving backwards along the road counts as stopped.
    d_min = rss_safe_distance(max(v_e, 0.0), max(v_l, 0.0), params.rss) if index is not None else 0.0
    value = gap / d_min if d_min > 0.0 else INF
    level = 2 if value < 1.0 else 1 if value < params.rss.warning_ratio else 0
    return BaselineResult("RSS", value, level, index)


# --- DRF (Kolekar, de Winter & Abbink, Nat. Commun. 11, 4850, 2020) ----------------------


def _path_coordinates(ego: EgoState, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Arc length s along the ego's kinematic path, lateral distance n to it and whether each
    point lies inside the turn. The path is the circle of radius L / tan|δ| through the ego
    (kinematic car, wheelbase L), straight for δ = 0."""
    dx, dy = x - ego.x, y - ego.y
    c, s = math.cos(ego.heading), math.sin(ego.heading)
    steering = ego.steering or 0.0  # not given: straight ahead
    if abs(steering) < 1e-9:
        return c * dx + s * dy, np.abs(-s * dx + c * dy), np.zeros(np.shape(x), dtype=bool)
    radius = vehicle_parameters(ego.vehicle).wheelbase / math.tan(abs(steering))
    turn = math.copysign(1.0, steering)  # +1 left, -1 right
    cx, cy = -turn * radius * s, turn * radius * c  # centre relative to the ego
    r = np.hypot(dx - cx, dy - cy)
    start = math.atan2(-cy, -cx)
    swept = np.mod(turn * (np.arctan2(dy - cy, dx - cx) - start), 2.0 * math.pi)
    return radius * swept, np.abs(r - radius), r < radius


def drf_height(s, n, widening, reach, params: DRFParameters, ops, smooth: float = 0.0):
    """DRF height at path coordinates (s along, n across): p (s − d_la)² exp(−n² / 2σ²) for
    0 <= s <= d_la = ``reach``, σ = widening · s + c; zero elsewhere. Generic over
    :class:`react_mpc.risk.field.Ops`; ``smooth`` > 0 replaces the step at s = 0 by a
    logistic of that width [m], so the planner's cost is differentiable."""
    # σ >= c wherever the field is non-zero; the floor only keeps exp() finite behind the ego.
    sigma = ops.fmax(widening * s + params.width_offset, params.width_offset)
    ahead = ops.fmax(reach - s, 0.0)
    window = 1.0 / (1.0 + ops.exp(-s / smooth)) if smooth > 0 else ops.where(s >= 0.0, 1.0, 0.0)
    return params.steepness * ahead**2 * window * ops.exp(-(n**2) / (2.0 * sigma**2))


def drf_field(ego: EgoState, x, y, params: DRFParameters) -> np.ndarray:
    """DRF height at world points along the ego's kinematic path (:func:`drf_height`), with
    σ's slope m + k |δ| and k = k_1 inside / k_2 outside the turn."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    s, n, inside = _path_coordinates(ego, x, y)
    k = np.where(inside, params.k_inner, params.k_outer)
    return drf_height(s, n, params.width_slope + k * abs(ego.steering or 0.0), ego.speed * params.look_ahead, params, NUMPY)


def _footprint_samples(p: Participant, cell: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Cell-centre points covering the participant's rectangle and the area of one cell."""
    nu, nv = max(1, math.ceil(p.length / cell)), max(1, math.ceil(p.width / cell))
    u = (np.arange(nu) + 0.5) * p.length / nu - p.length / 2
    v = (np.arange(nv) + 0.5) * p.width / nv - p.width / 2
    uu, vv = np.meshgrid(u, v)
    c, s = math.cos(p.heading), math.sin(p.heading)
    return p.x + c * uu - s * vv, p.y + s * uu + c * vv, (p.length / nu) * (p.width / nv)


def drf_risks(ego: EgoState, participants: Sequence[Participant], params: DRFParameters) -> list[float]:
    """Perceived risk of each participant: cost × ∫ DRF over its footprint [m^2]."""
    out = []
    for p in participants:
        px, py, area = _footprint_samples(p, params.cell)
        out.append(params.cost * float(drf_field(ego, px, py, params).sum()) * area)
    return out


def drf(ego, participants, road, *, parameters: BaselineParameters | None = None) -> BaselineResult:
    """DRF perceived risk Σ_j cost ∫ DRF dA; level by ``warning`` / ``emergency`` thresholds.
    ``road`` only checks the signature: the paper's road-edge costs are not modelled."""
    participants, params = _checked(ego, participants, road, parameters)
    risks = drf_risks(ego, participants, params.drf)
    total = float(sum(risks))
    source = int(np.argmax(risks)) if total > 0.0 else None
    level = 2 if total >= params.drf.emergency else 1 if total >= params.drf.warning else 0
    return BaselineResult("DRF", total, level, source)


#: Name → baseline, all with the signature (ego, participants, road, *, parameters=None).
BASELINES: dict[str, Callable[..., BaselineResult]] = {"TTC": ttc, "THW": thw, "RSS": rss, "DRF": drf}
