"""The REACT risk field (paper §3.1.1, eq. 1–8), written once for two backends.

:func:`participant_field` and :func:`road_field` are generic over an :class:`Ops`
namespace: with :data:`NUMPY` they evaluate a whole grid of points at once (the risk
map), with :data:`CASADI` they build the symbolic expression that the MPC uses as its
soft cost and that automatic differentiation turns into the exact field force
(eq. 9–12). There is no second transcription of the formula anywhere in the package.

Deliberate deviations from the printed equations (each selectable, see
``models/risk.toml``; the `paper` set keeps the literal form):

* **Sign of cos θ (eq. 3).** As printed, (p_i − p_j)·(v_i − v_j) is negative when
  the participant closes on the ego, yet the text wants an approaching participant
  amplified (cos θ ≈ 1). ``cos_convention = "closing"`` uses (p_i − p_j)·(v_j − v_i),
  positive when participant j moves towards the point relative to the ego.
* **Stopped participants (eq. 3–5).** a = k·|v_j| collapses to 0 and eq. 5's
  U_j·|v_ij|²/(|v_j|²+ε) to 0 for a stopped participant, so a stopped car in the lane
  would carry no risk. With ``stationary_fix`` the ellipse axes are floored at half the
  summed footprints of participant and ego, and eq. 5 is used in its expanded form
  ½λm(|v_j|² + β cosθ |v_ij|²) — identical to eq. 5 whenever |v_j|² ≫ ε — so the
  relative-velocity term carries the risk of a stopped obstacle.
* **Negative energy.** For a receding participant β cosθ |v_ij|² may exceed |v_j|²;
  the energy is clamped at zero (a receding car is harmless, not attractive).
* **Road field (eq. 6–7).** As printed it is a parabola over each lane, smallest at the
  lane centre but far from zero there (½mv²·k_lane·(λ_r + λ_l)), and it jumps at every
  marking where the next lane's parabola takes over; the text wants no cost inside the
  lane. ``road_field =
  "band"`` makes it zero while the ego body is inside a lane and a spring
  ½ m v² k_lane λ (penetration / y_max)² when the body overlaps a marking or leaves the
  road (λ by marking type; unbounded beyond the road edge).
* **Relative motion (selectable, not in the default set).** ``axis_speed = "relative"``
  stretches the ellipse with the speed relative to the ego (a = k·|v_j − v_i|) and
  ``energy = "relative"`` puts the relative speed in eq. 4's kinetic energy — the energy a
  collision would dissipate — so a car moving with the ego carries little risk however
  fast both go, and the field reaches further the faster a participant closes in.
* **Regularisation.** |r| and |v_ij| in cos θ are √(·² + eps) so the field and its
  gradient are finite at coincident positions and zero relative speed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import casadi as ca
import numpy as np

from ..lanes import frame_lateral
from ..params import FieldParameters

#: Layout of one participant's parameter row, shared by the grid and the MPC.
PARTICIPANT_ROW = ("x", "y", "heading", "speed", "severity", "mass", "length", "width")
N_ROW = len(PARTICIPANT_ROW)

#: Numerical guard on the ellipse axes when ``stationary_fix`` is off [m].
_AXIS_GUARD = 1e-2


@dataclass(frozen=True)
class Ops:
    """The handful of elementary functions the field needs, per backend."""

    exp: Callable[[Any], Any]
    sqrt: Callable[[Any], Any]
    cos: Callable[[Any], Any]
    sin: Callable[[Any], Any]
    fmax: Callable[[Any, Any], Any]
    where: Callable[[Any, Any, Any], Any]


NUMPY = Ops(np.exp, np.sqrt, np.cos, np.sin, np.maximum, np.where)
CASADI = Ops(ca.exp, ca.sqrt, ca.cos, ca.sin, ca.fmax, ca.if_else)


def participant_field(px, py, ego_velocity, ego_size, row, params: FieldParameters, ops: Ops):
    """Interaction risk field U_ij of participant j at points (px, py) [J] (eq. 1–5).

    ``row`` is a sequence ordered as :data:`PARTICIPANT_ROW`. The point is where the ego
    would be, moving with velocity ``ego_velocity`` = (v_x, v_y) [m/s]; ``ego_size`` is its
    (length, width) [m]. Inputs broadcast (numpy) or are CasADi expressions.
    """
    (ego_vx, ego_vy), (ego_length, ego_width) = ego_velocity, ego_size
    xj, yj, heading, speed, severity, mass, length, width = (row[i] for i in range(N_ROW))
    cos_h, sin_h = ops.cos(heading), ops.sin(heading)
    vjx, vjy = speed * cos_h, speed * sin_h
    dx, dy = px - xj, py - yj  # p_i - p_j

    # Elliptical distance (eq. 3, second), the ellipse aligned with the participant's heading.
    along = cos_h * dx + sin_h * dy
    across = -sin_h * dx + cos_h * dy
    rel_vx, rel_vy = vjx - ego_vx, vjy - ego_vy  # v_j - v_i
    rel_speed_sq = rel_vx**2 + rel_vy**2 + params.epsilon
    a = params.k_long * (ops.sqrt(rel_speed_sq) if params.axis_speed == "relative" else speed)
    b = params.lateral_scale + 0.0 * speed
    if params.stationary_fix:
        a = ops.fmax(a, 0.5 * (length + ego_length))
        b = ops.fmax(b, 0.5 * (width + ego_width))
    else:
        a = ops.fmax(a, _AXIS_GUARD)
    r_tilde_sq = along**2 / a**2 + across**2 / b**2

    # Directional term (eq. 1, 3): cosθ·|v_ij|² = (r·v_rel)/(|r||v_rel|)·|v_rel|².
    distance = ops.sqrt(dx**2 + dy**2 + params.distance_eps)
    closing = (dx * rel_vx + dy * rel_vy) / (distance * ops.sqrt(rel_speed_sq))
    cos_theta = closing if params.cos_convention == "closing" else -closing
    speed_sq = rel_speed_sq if params.energy == "relative" else speed**2
    directional = params.beta * cos_theta * rel_speed_sq
    if not params.stationary_fix:  # eq. 5 literally: U_j · β cosθ |v_ij|² / (|v_j|² + ε)
        directional = directional * speed_sq / (speed_sq + params.epsilon)
    energy = positive_part(speed_sq + directional, params.energy_smoothing, ops)  # eq. 4–5, clamped: see module docstring
    return 0.5 * severity * mass * energy * ops.exp(-r_tilde_sq)


def positive_part(value, width: float, ops: Ops):
    """max(value, 0), its corner rounded over |value| < ``width`` by the parabola
    (value + width)² / (4·width): equal to max(value, 0) outside the band, continuously
    differentiable everywhere. An exact max gave the planner's objective a kink where a
    receding participant's energy crosses zero; IPOPT, which assumes a twice
    differentiable objective, cycled there (docs/design-choices.md)."""
    inside = -ops.fmax(-ops.fmax(value + width, 0.0), -2.0 * width)  # clip(value + width, 0, 2·width)
    return inside**2 / (4.0 * width) + ops.fmax(value - width, 0.0)


def boundary_weights(markings: tuple[str, ...], params: FieldParameters) -> tuple[float, ...]:
    """λ_lane of each boundary (eq. 6): dashed 1, solid 1.5 (paper); road edge λ_edge.

    In the ``band`` road field the outermost boundaries are the road's limits whatever
    their marking, so they take λ_edge.
    """
    table = {"dashed": params.lambda_dashed, "solid": params.lambda_solid, "road_edge": params.lambda_edge}
    weights = [table[m] for m in markings]
    if params.road_field == "band":
        weights[0] = weights[-1] = params.lambda_edge
    return tuple(weights)


def padded_boundaries(offsets, weights, count: int, params: FieldParameters) -> tuple[tuple, tuple]:
    """The boundaries (``offsets``, ``weights``) extended to ``count`` entries without
    changing :func:`road_field` anywhere, so one compiled problem serves every road up
    to ``count − 1`` lanes.

    ``band``: extra inner markings of weight 0 (a bump of height 0). ``paper``: copies of
    the first inner marking with its own weight, which add only empty lanes [o₁, o₁).
    A one-lane road has no inner marking, and eq. 7's single lane is open on both sides,
    so in the ``paper`` field it cannot be padded: it is returned as it is (the caller
    keeps a problem with two boundaries for it).
    """
    offsets, weights = tuple(offsets), tuple(weights)
    extra = count - len(offsets)
    if extra < 0:
        raise ValueError(f"a road with {len(offsets)} boundaries does not fit {count}")
    if extra == 0 or (params.road_field == "paper" and len(offsets) < 3):
        return offsets, weights
    if params.road_field == "paper":
        return (offsets[:2] + (offsets[1],) * extra + offsets[2:],
                weights[:2] + (weights[1],) * extra + weights[2:])
    return (offsets[:1] + (offsets[0],) * extra + offsets[1:], weights[:1] + (0.0,) * extra + weights[1:])


def road_field(lateral, ego_speed, ego_mass, ego_width, offsets, weights, params: FieldParameters, ops: Ops):
    """Road-constrained spring field U_E,a at road-frame lateral positions [J] (eq. 6–7).

    ``offsets`` and ``weights`` are the lane boundaries right to left and their λ_lane
    (:func:`boundary_weights`); they may be numbers or symbols.
    """
    scale = 0.5 * ego_mass * ego_speed**2 * params.k_lane
    n = len(offsets)
    if params.road_field == "paper":
        # eq. 7 as printed, with the two boundaries of the lane that contains the point.
        total = 0.0 * lateral
        for i in range(n - 1):
            spring = weights[i] * ((lateral - offsets[i]) / params.y_max) ** 2
            spring = spring + weights[i + 1] * ((lateral - offsets[i + 1]) / params.y_max) ** 2
            above_right = 1.0 if i == 0 else ops.where(lateral >= offsets[i], 1.0, 0.0)
            below_left = 1.0 if i == n - 2 else ops.where(lateral < offsets[i + 1], 1.0, 0.0)
            total = total + above_right * below_left * spring
        return scale * total
    half = 0.5 * ego_width
    # Outer boundaries: one-sided springs once the body leaves the road.
    total = weights[0] * (ops.fmax(offsets[0] + half - lateral, 0.0) / params.y_max) ** 2
    total = total + weights[n - 1] * (ops.fmax(lateral + half - offsets[n - 1], 0.0) / params.y_max) ** 2
    # Inner markings: a bump while the body overlaps the line, zero inside the lane.
    for i in range(1, n - 1):
        gap = ops.sqrt((lateral - offsets[i]) ** 2 + 1e-9)  # |·|, smoothed for the gradient
        total = total + weights[i] * (ops.fmax(half - gap, 0.0) / params.y_max) ** 2
    return scale * total


def total_field_expression(point, ego_velocity, ego_body, rows, road_frame, offsets, weights, params: FieldParameters):
    """Total field U_a (eq. 8) as a CasADi expression of symbolic or numeric arguments.

    ``point`` (2,) and ``ego_velocity`` (2,) are the ego's; ``ego_body`` is (length,
    width, mass); ``rows`` a list of participant rows; ``road_frame`` (x0, y0, heading)
    of the road's frame tangent beside the point (``react_mpc/lanes.py``), in which its
    boundary ``offsets``/``weights`` are given.
    """
    px, py = point[0], point[1]
    length, width, mass = ego_body[0], ego_body[1], ego_body[2]
    total = 0
    for row in rows:
        total = total + participant_field(px, py, (ego_velocity[0], ego_velocity[1]), (length, width), row, params,
                                          CASADI)
    lateral = frame_lateral(road_frame, px, py)
    speed = ca.sqrt(ego_velocity[0] ** 2 + ego_velocity[1] ** 2 + params.epsilon)
    return total + road_field(lateral, speed, mass, width, offsets, weights, params, CASADI)


def field_function(params: FieldParameters, n_participants: int, n_boundaries: int) -> ca.Function:
    """``casadi.Function`` U_a(p, v, body, agents, road, offsets, weights) and its force −∇_p U_a.

    Built once per (field parameters, problem size) and cached by the callers; evaluating
    it numerically, differentiating it or embedding it in an NLP all use the same
    expression graph as the risk map.
    """
    p = ca.SX.sym("p", 2)
    v = ca.SX.sym("v", 2)
    body = ca.SX.sym("body", 3)
    agents = ca.SX.sym("agents", N_ROW, n_participants)
    frame = ca.SX.sym("road", 3)
    offsets = ca.SX.sym("offsets", n_boundaries)
    weights = ca.SX.sym("weights", n_boundaries)
    rows = [agents[:, j] for j in range(n_participants)]
    u = total_field_expression(p, v, body, rows, frame, [offsets[i] for i in range(n_boundaries)],
                               [weights[i] for i in range(n_boundaries)], params)
    force = -ca.gradient(u, p)  # eq. 9 and 12, exact
    return ca.Function(
        "react_field",
        [p, v, body, agents, frame, offsets, weights],
        [u, force],
        ["p", "v", "body", "agents", "road", "offsets", "weights"],
        ["U", "F"],
    )
