"""The ego-centred grid risk map (paper §3.1.2, eq. 7–10 of that section).

The local reachable space Ω is a box around the ego, aligned with its road: it reaches
``max(ahead_min, v·ahead_time)`` ahead, ``max(behind_min, v·behind_time)`` behind and
``half_width`` to each side.

Choice: Ω has a fixed length by default (12 m ahead, 15 m behind; ``ahead_time =
behind_time = 0``); reach in *time* comes from the preview below. R_t is a mean over Ω,
and a participant's field has a fixed footprint, so an Ω that grows with speed dilutes
every threat: at 100 km/h, with Ω reaching 2 s ahead and 1 s behind (84 m), a car
cutting in 25 km/h slower never raised a warning before the planner had to brake for it.

Ω is split into ``n_long × n_lat`` cells; every cell centre is a place the ego could be,
and its risk is the total field U_a there (eq. 8). The runtime risk is the cell mean
(eq. 9) and each of the eight sectors, centred on the eight compass directions of that
frame, has its own mean (eq. 10).

Choice: Ω is the *reachable* space, so cells whose centre lies off the road (beyond its
outermost boundaries) are not part of it and are left out of every mean. Otherwise an
ego in the rightmost lane would always carry the road field of the verge in its
runtime risk, and the warning would depend on which lane it drives in.

Choice: Ω is aligned with the ego's *road* (in the direction the ego faces), not with its
heading. Ω reaches tens of metres ahead at speed, and aligned with the heading its far end
swings into the next lane at a few degrees of yaw: at 80 km/h a 3° correction back to the
lane centre put a car overtaking in the adjacent lane inside Ω and raised an emergency
(sweep family ``overtaken``). Along the road, Ω stays the ego lane's band whatever the
ego's yaw, and a swerve is judged by the road field, not by where the grid points.

Choice: the paper names front-left as θ ∈ [45°, 90°] but also lists eight positions
front/front-left/…; we centre each sector on its direction (F = [−22.5°, 22.5°],
FL = [22.5°, 67.5°], …) so that "front" means straight ahead.

Choice (not in the paper): a **preview**. The field of eq. 5 is centred on where each
participant is now, so a car crossing the ego's path is seen only about a second before
it arrives, whatever its speed (a = 0.2 s·|v_j|). Theorem 1 asks the system to respond to
the true future trajectory; REACT therefore also assesses the scene predicted at
τ = Δτ, 2Δτ, … ≤ ``preview_time`` with everyone keeping their speed and course
(:func:`predicted`; the ego along its road), and the warning follows the earliest of
these scenes that reaches the highest level. The
``paper`` parameter set has no preview.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import numpy as np

from .._frozen import ReadOnlyArrays
from ..lanes import lane_length_ratio
from ..params import FieldParameters, GridParameters, RiskParameters
from ..scene import EgoState, Participant, Road
from ..traffic import travels_against
from .._repr import energy as _energy, extent as _extent, plural as _plural, summary as _summary
from .field import NUMPY, N_ROW, boundary_weights, participant_field, road_field

#: Sector names counter-clockwise from straight ahead (45° apart).
SECTORS = ("F", "FL", "L", "RL", "B", "RR", "R", "FR")
#: The sectors ahead of the ego and behind it (the supervisor's rear state, the emergency's
#: forward escape, the metrics' braking for a threat behind): one definition.
AHEAD_SECTORS = ("F", "FL", "FR")
REAR_SECTORS = ("B", "RL", "RR")


def participant_rows(participants: tuple[Participant, ...]) -> np.ndarray:
    """(P, 8) array of participant parameters laid out as ``field.PARTICIPANT_ROW``."""
    rows = np.empty((len(participants), N_ROW))
    for i, p in enumerate(participants):
        rows[i] = (p.x, p.y, p.heading, p.speed, p.severity, p.mass, p.length, p.width)
    return rows


@dataclass(frozen=True)
class RiskMap(ReadOnlyArrays):
    """Ω and its risk: cell centres in Ω's frame (along the ego's road) and in the world, cell risks [J].

    ``participant_risk`` holds each participant's share (P × n_lat × n_long), ``road_risk``
    the road field's; ``total`` is their sum (the matrix of eq. 8 in §3.1.2).
    """

    along: np.ndarray  # (n_long,) cell centres ahead (+) / behind (−) of the ego [m]
    across: np.ndarray  # (n_lat,) cell centres to the left (+) / right (−) [m]
    world_x: np.ndarray  # (n_lat, n_long)
    world_y: np.ndarray
    participant_risk: np.ndarray  # (P, n_lat, n_long) [J]
    road_risk: np.ndarray  # (n_lat, n_long) [J]
    sector: np.ndarray  # (n_lat, n_long) index into SECTORS
    reachable: np.ndarray  # (n_lat, n_long) bool: the cell is on the road, part of Ω
    sector_weights: np.ndarray  # (n_lat·n_long, 8): 1/|C_d| for reachable cells of sector d, else 0

    @property
    def total(self) -> np.ndarray:
        """Total risk per cell [J]: every participant's field plus the road's."""
        return self.participant_risk.sum(axis=0) + self.road_risk

    @_summary
    def __repr__(self) -> str:
        n_long, n_lat = np.size(self.along), np.size(self.across)
        length, width = _extent(self.along), _extent(self.across)
        size = "" if length is None or width is None else f" over {length:.1f} m × {width:.1f} m"
        reachable = np.asarray(self.reachable, bool)
        total = np.asarray(self.total, float)
        cells = total[reachable] if reachable.any() else total.ravel()
        peak = "no cells"
        if cells.size:
            where = int(np.argmax(np.where(reachable, total, -np.inf) if reachable.any() else total))
            sector = int(np.asarray(self.sector).ravel()[where])
            name = SECTORS[sector] if 0 <= sector < len(SECTORS) else f"sector {sector}"
            peak = f"peak {_energy(np.max(cells))} in {name}"
        participants = _plural(int(np.shape(self.participant_risk)[0]), "participant")
        return (f"RiskMap({n_long}×{n_lat} cells (along × across){size}, {participants}, {peak}, "
                f"reachable {int(reachable.sum())}/{reachable.size})")


def reach(ego: EgoState, params: GridParameters) -> tuple[float, float]:
    """(ahead, behind) extent of Ω [m]: ``max(min, v·time)`` each (a fixed length when the times are 0)."""
    return (
        max(params.ahead_min, ego.speed * params.ahead_time),
        max(params.behind_min, ego.speed * params.behind_time),
    )


def sector_of(dx, dy, heading: float):
    """Index into :data:`SECTORS` of the direction (dx, dy) seen from a vehicle with ``heading``."""
    c, s = math.cos(heading), math.sin(heading)
    angle = np.arctan2(-s * np.asarray(dx) + c * np.asarray(dy), c * np.asarray(dx) + s * np.asarray(dy))
    return np.mod(np.rint(angle / (math.pi / 4)).astype(int), 8)


def frame_heading(ego: EgoState, road: Road) -> float:
    """Heading of Ω's frame: the road's direction beside the ego (its lane's tangent on a
    curve), or its reverse when the ego faces against it."""
    heading = float(road.heading_at(ego.x, ego.y))
    return heading + math.pi if travels_against(ego.heading, heading) else heading


@functools.lru_cache(maxsize=64)
def _geometry(params: GridParameters, ahead: float, behind: float):
    """Ω's cells in its own frame, which depend on the grid parameters and Ω's extent only:
    the (along, across) axes, their grids, each cell's sector and the (cells, 8) sector
    membership — computed once, not at every assessment."""
    step_long = (ahead + behind) / params.n_long
    step_lat = 2.0 * params.half_width / params.n_lat
    along = -behind + step_long * (np.arange(params.n_long) + 0.5)
    across = -params.half_width + step_lat * (np.arange(params.n_lat) + 0.5)
    grid_along, grid_across = np.meshgrid(along, across)
    sector = sector_of(grid_along, grid_across, 0.0)
    members = sector.ravel()[:, None] == np.arange(len(SECTORS))
    for array in (along, across, grid_along, grid_across, sector, members):
        array.flags.writeable = False
    return along, across, grid_along, grid_across, sector, members


def _cells(ego: EgoState, params: GridParameters, heading: float):
    """Cell centres of Ω in its frame (``heading``): (along, across) axes, and in the world."""
    along, across, grid_along, grid_across, _, _ = _geometry(params, *reach(ego, params))
    c, s = math.cos(heading), math.sin(heading)
    return along, across, ego.x + c * grid_along - s * grid_across, ego.y + s * grid_along + c * grid_across


def _field_on(world_x, world_y, ego: EgoState, rows: np.ndarray, road: Road, params: FieldParameters,
              ego_velocity=None):
    """Participant fields (..., P, n_lat, n_long), road field and reachability on Ω's cells.

    ``world_x``/``world_y`` are (..., n_lat, n_long) and ``rows`` (..., P, 8) with the same
    leading shape (one scene, or one per preview time); ``ego_velocity`` (vx, vy), each of
    the leading shape, replaces the ego's own (its course turning along a curve).
    """
    ego_vx, ego_vy = ego.velocity
    if ego_velocity is not None:
        ego_vx, ego_vy = (np.asarray(v, float)[..., None, None, None] for v in ego_velocity)
    if rows.shape[-2]:
        columns = np.moveaxis(rows, -1, 0)[..., None, None]  # (8, ..., P, 1, 1)
        per_participant = participant_field(world_x[..., None, :, :], world_y[..., None, :, :], (ego_vx, ego_vy),
                                            (ego.length, ego.width), columns, params, NUMPY)
    else:
        per_participant = np.zeros(world_x.shape[:-2] + (0,) + world_x.shape[-2:])
    offsets, markings = zip(*road.boundaries())
    _, lateral = road.to_frame(world_x, world_y)
    road_risk = road_field(lateral, ego.speed, ego.mass, ego.width, offsets, boundary_weights(markings, params),
                           params, NUMPY)
    reachable = (lateral >= offsets[0]) & (lateral <= offsets[-1])
    # An ego off the road keeps its whole box.
    reachable = reachable | ~reachable.any(axis=(-2, -1), keepdims=True)
    return per_participant, np.broadcast_to(road_risk, world_x.shape), reachable


@dataclass(frozen=True)
class PreviewBatch:
    """The scenes now and predicted τ ahead, assessed in one numpy batch (see :func:`preview`).

    ``field`` holds the fields of the participants in ``near`` only: the others add
    nothing measurable to any cell (:func:`_near_omega`).
    """

    ego: EgoState
    times: np.ndarray  # (T,) [s]
    heading: float  # Ω's frame
    world_x: np.ndarray  # (T, n_lat, n_long)
    world_y: np.ndarray
    near: np.ndarray  # (P,) bool
    field: np.ndarray  # (T, P_near, n_lat, n_long) [J]
    road_risk: np.ndarray  # (T, n_lat, n_long) [J]
    reachable: np.ndarray  # (T, n_lat, n_long) bool
    params: RiskParameters

    def mean_risks(self) -> np.ndarray:
        """Raw runtime risk (eq. 9) of each scene [J]."""
        total = self.field.sum(axis=-3) + self.road_risk
        return (total * self.reachable).sum(axis=(-2, -1)) / self.reachable.sum(axis=(-2, -1))

    @_summary
    def __repr__(self) -> str:
        times = np.asarray(self.times, float)
        span = f"τ = {times[0]:.2f}…{times[-1]:.2f} s" if times.size else "no times"
        shape = np.shape(self.world_x)[-2:]
        cells = "×".join(str(n) for n in shape[::-1])
        near = np.asarray(self.near, bool)
        return (f"PreviewBatch({_plural(times.size, 'scene')} at {span}, {cells} cells (along × across), "
                f"{int(near.sum())}/{near.size} participants near Ω)")

    def risk_map(self, index: int) -> RiskMap:
        """The :class:`RiskMap` of scene ``index`` (the participants of the batch, all of them)."""
        grid = self.params.grid
        along, across, _, _, sector, members = _geometry(grid, *reach(self.ego, grid))
        per_participant = np.zeros((len(self.near),) + sector.shape)
        per_participant[self.near] = self.field[index]
        reachable = self.reachable[index]
        # Sector means become one matrix product: columns are the averaging weights of eq. 10.
        weights = members & reachable.ravel()[:, None]
        weights = weights / np.maximum(weights.sum(axis=0), 1)
        arrays = (along, across, self.world_x[index], self.world_y[index], per_participant,
                  np.array(self.road_risk[index]), sector, reachable, weights)
        for array in arrays:
            if array.flags.writeable:
                array.flags.writeable = False  # the map is part of an immutable Assessment
        return RiskMap(*arrays)


def preview(ego: EgoState, participants: tuple[Participant, ...], road: Road, params: RiskParameters,
            times: np.ndarray) -> PreviewBatch:
    """Every scene of the preview — now (τ = 0) and predicted at each τ of ``times`` — in one batch.

    Scene τ is :func:`predicted`'s: the ego keeps its speed along its road, every
    participant its velocity; the ego's speed, hence Ω's shape, is the same at every τ.
    """
    heading = frame_heading(ego, road)
    t = np.asarray(times, float)
    rows = np.broadcast_to(participant_rows(participants), (len(t), len(participants), N_ROW)).copy()
    if len(participants):
        speed, course = rows[..., 3], rows[..., 2]
        rows[..., 0] += speed * np.cos(course) * t[:, None]
        rows[..., 1] += speed * np.sin(course) * t[:, None]
    if not road.is_straight:
        return _curved_preview(ego, rows, road, params, t, heading)
    _, _, world_x, world_y = _cells(ego, params.grid, heading)
    vx, vy = ego.speed * ego_course(ego, road)
    near = np.zeros(len(participants), bool)
    if len(participants):
        near = _near_omega(ego, rows, vx * t[:, None], vy * t[:, None], heading, params)
        rows = rows[:, near]
    world_x = world_x + vx * t[:, None, None]
    world_y = world_y + vy * t[:, None, None]
    field, road_risk, reachable = _field_on(world_x, world_y, ego, rows, road, params.field)
    return PreviewBatch(ego, t, heading, world_x, world_y, near, field, road_risk, reachable, params)


def ego_track(ego: EgoState, road: Road, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x, y, Ω heading) of the ego predicted at ``times``: at its speed along its road, at its
    offset d — round the curves of a curved road, along the straight line of a straight
    one — with Ω turning with the lane (:func:`frame_heading` at each point)."""
    t = np.asarray(times, float)
    heading = frame_heading(ego, road)
    if road.is_straight:
        vx, vy = ego.speed * ego_course(ego, road)
        return ego.x + vx * t, ego.y + vy * t, np.full(t.shape, heading)
    s0, d0 = (float(v) for v in road.to_frame(ego.x, ego.y))
    sign = -1.0 if travels_against(heading, float(road.heading_along(s0))) else 1.0
    kappa = float(road.mean_curvature(s0))  # the felt curvature (design choice 54)
    s = s0 + sign * ego.speed * t / lane_length_ratio(kappa, d0)  # at the ego's speed along its own lane
    x, y = road.from_frame(s, np.full(t.shape, d0))
    return np.asarray(x, float), np.asarray(y, float), road.heading_along(s) + (0.0 if sign > 0 else math.pi)


def _curved_preview(ego: EgoState, rows: np.ndarray, road: Road, params: RiskParameters, t: np.ndarray,
                    heading: float) -> PreviewBatch:
    """The preview on a curved road: Ω travels along the ego's lane and turns with it."""
    x, y, headings = ego_track(ego, road, t)
    _, _, grid_along, grid_across, _, _ = _geometry(params.grid, *reach(ego, params.grid))
    c, s = np.cos(headings)[:, None, None], np.sin(headings)[:, None, None]
    world_x = x[:, None, None] + c * grid_along - s * grid_across
    world_y = y[:, None, None] + s * grid_along + c * grid_across
    near = np.zeros(rows.shape[1], bool)
    if rows.shape[1]:
        near = _near_omega(ego, rows, (x - ego.x)[:, None], (y - ego.y)[:, None], headings[:, None], params)
        rows = rows[:, near]
    turned = ego.heading + (headings - heading)  # the ego keeps its heading relative to the lane
    velocity = (ego.speed * np.cos(turned), ego.speed * np.sin(turned))
    field, road_risk, reachable = _field_on(world_x, world_y, ego, rows, road, params.field, velocity)
    return PreviewBatch(ego, t, heading, world_x, world_y, near, field, road_risk, reachable, params)


def build_risk_map(ego: EgoState, participants: tuple[Participant, ...], road: Road, params: RiskParameters) -> RiskMap:
    """The risk map of the scene as it is now."""
    return preview(ego, participants, road, params, np.zeros(1)).risk_map(0)


def preview_times(params: GridParameters) -> np.ndarray:
    """τ = 0, Δτ, 2Δτ, … ≤ ``preview_time``: the times ahead at which the scene is assessed [s]."""
    count = int(math.floor(params.preview_time / params.preview_step + 1e-9))
    return params.preview_step * np.arange(count + 1)


def ego_course(ego: EgoState, road: Road) -> np.ndarray:
    """Unit vector of the ego's predicted course: along its road, in the road direction it faces.

    The ego is predicted to keep its speed *and its place on the road*: extrapolating its
    heading would send every lane change or swerve off the road within the preview and
    raise the road field's alarm for a manoeuvre the ego is steering through.
    """
    heading = frame_heading(ego, road)
    return np.array([math.cos(heading), math.sin(heading)])


def predicted(ego: EgoState, participants: tuple[Participant, ...], road: Road, tau: float):
    """The scene τ seconds ahead: the ego keeps its speed along its road, every participant its velocity."""
    if tau == 0.0:
        return ego, tuple(participants)
    if road.is_straight:
        dx, dy = ego.speed * tau * ego_course(ego, road)
        ahead = dataclasses.replace(ego, x=ego.x + dx, y=ego.y + dy)
    else:
        x, y, heading = (float(v[0]) for v in ego_track(ego, road, [tau]))
        ahead = dataclasses.replace(ego, x=x, y=y, heading=ego.heading + heading - frame_heading(ego, road))
    moved = tuple(dataclasses.replace(p, x=p.x + p.velocity[0] * tau, y=p.y + p.velocity[1] * tau)
                  for p in participants)
    return ahead, moved


#: A participant whose elliptical distance r̃² (eq. 3) to every cell of Ω exceeds this adds at
#: most exp(−60) ≈ 1e-26 of its peak energy to any cell, so its field is not evaluated (it is 0
#: in the risk map).
_FAR = 60.0


def _near_omega(ego: EgoState, rows: np.ndarray, shift_x, shift_y, heading, params: RiskParameters) -> np.ndarray:
    """Mask (P,) of the participants that come within r̃² ≤ :data:`_FAR` of Ω at some preview time
    (Ω's frame ``heading``: one, or one per preview time).

    r̃² ≥ |p − p_j|² / max(a, b)², and |p − p_j| is at least the distance from the
    participant to Ω's box, so the test never drops a participant that matters.
    """
    if np.ndim(heading):
        c, s = np.cos(heading), np.sin(heading)
    else:
        c, s = math.cos(heading), math.sin(heading)
    dx = rows[..., 0] - (ego.x + shift_x)
    dy = rows[..., 1] - (ego.y + shift_y)
    along, across = c * dx + s * dy, -s * dx + c * dy
    ahead, behind = reach(ego, params.grid)
    gap_along = np.maximum(np.maximum(along - ahead, -behind - along), 0.0)
    gap_across = np.maximum(np.abs(across) - params.grid.half_width, 0.0)
    # |v_j − v_i| ≤ |v_j| + |v_i| bounds the relative axis (axis_speed = "relative")
    field = params.field
    speed = rows[..., 3] + (ego.speed + math.sqrt(field.epsilon) if field.axis_speed == "relative" else 0.0)
    axis = np.maximum(field.k_long * speed, field.lateral_scale)
    axis = np.maximum(axis, 0.5 * (np.maximum(rows[..., 6], rows[..., 7]) + max(ego.length, ego.width)))
    return ((gap_along**2 + gap_across**2) <= _FAR * axis**2).any(axis=0)


def preview_mean_risks(ego: EgoState, participants: tuple[Participant, ...], road: Road, params: RiskParameters,
                       times: np.ndarray) -> np.ndarray:
    """Raw runtime risk (eq. 9) of the scene predicted at each preview time τ, in one batch [J].

    Equals ``mean_risk(build_risk_map(*predicted(ego, participants, road, τ), road, params).total, ...)``
    for every τ.
    """
    return preview(ego, participants, road, params, times).mean_risks()


def sector_means(values: np.ndarray, grid: RiskMap) -> np.ndarray:
    """Mean of ``values`` (..., n_lat, n_long) over each sector's reachable cells (eq. 10) → (..., 8).

    A sector with no reachable cell (off the road) has mean 0.
    """
    return values.reshape(values.shape[:-2] + (-1,)) @ grid.sector_weights


def sector_peaks(values: np.ndarray, grid: RiskMap) -> np.ndarray:
    """Largest value of ``values`` (n_lat, n_long) over each sector's reachable cells → (8,); 0 where none.

    d* is the sector with the highest peak, not the highest mean of eq. 10: Ω is 27 m by
    3.5 m, so the wedge-shaped sectors differ in area tenfold and the mean favours the small
    ones beside the ego — a car right behind read as "rear-right", the rear wedge's mean
    being diluted by its far cells.
    """
    members = grid.sector_weights > 0.0  # (cells, 8): the reachable cells of each sector
    peaks = np.where(members, np.ravel(values)[:, None], -np.inf).max(axis=0)
    return np.where(np.isfinite(peaks), peaks, 0.0)


def mean_risk(values: np.ndarray, grid: RiskMap) -> float:
    """Mean over the reachable cells: the raw runtime risk of eq. 9 [J]."""
    return float(values[grid.reachable].mean())
