"""The risk-aware avoidance optimal-control problem, built once in CasADi.

Multiple shooting over N stages of the kinematic bicycle (``vehicle/bicycle.py``):

    z = (x_0 … x_N, u_0 … u_{N−1}, s^col_1 … s^col_N, s^road_1 … s^road_N)

    min_z  ½‖r(z, p)‖² + c(p)ᵀz                      (least squares + exact L1 slack penalty)
    s.t.   x_{k+1} = F(x_k, u_k)                      dynamics (RK4)
           ‖ego disc i − participant j‖_E_j + s^col_k ≥ 1   collision (ellipse around each footprint)
           lo_k + ρ ≤ l(disc i at stage k) ± s^road_k ≤ hi_k − ρ   road edges / lane bounds
           |u_k − u_{k−1}| ≤ (jerk, steering rate)·dt   rates, k ≥ 1
           z_lo ≤ z ≤ z_hi                           x_0 fixed, 0 ≤ v ≤ v_max, inputs, s ≥ 0

The residuals r are the tracking errors (lane centre, heading, speed; terminal stage
weighted ``terminal`` times), the inputs and their rates, and the slacks. The REACT term
is added outside the least squares, w·Σ_k U_a(x_k)/E_ref, where U_a is
:func:`react_mpc.risk.field.total_field_expression` at the planned ego pose and velocity
with every participant at its predicted pose — the same expression the risk map
evaluates on its grid. The real-time backend convexifies it with the gradient and the
positive part of each stage's exact 4×4 Hessian. (A Gauss–Newton residual √(w·U) was
tried first: linearising the flank of a Gaussian bump gives a ramp whose square is a
steep parabola — curvatures of 10⁵ on the positions — that forbids exactly the large
corrections, such as braking, an emergency needs.)

Everything that changes between steps — initial state, references, weights, predicted
participants, road frame, and through the bounds the constraint mode — is a parameter
or a bound, so the three modes of the planner share one compiled problem.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..params import RiskParameters
from ..risk.field import N_ROW, total_field_expression
from ..vehicle.bicycle import KinematicBicycle

#: Order of the weight block of the parameter vector.
WEIGHTS = ("lateral", "heading", "speed", "accel", "steer", "accel_rate", "steer_rate", "risk", "terminal")

#: Cost groups reported in a plan's breakdown.
COST_GROUPS = ("tracking", "comfort", "risk", "slack")


@dataclass(frozen=True)
class ProblemSize:
    horizon: int  # N
    slots: int  # participant slots compiled in (unused ones are switched off)
    boundaries: int  # lane boundaries of the road (lanes + 1)
    discs: int  # discs covering the ego body


def disc_geometry(length, width, discs: int):
    """Centres along the body axis (from the centre of gravity) and common radius of
    ``discs`` equal discs that cover a length × width rectangle."""
    half = length / (2 * discs)
    offsets = [-length / 2 + half * (2 * i + 1) for i in range(discs)]
    radius = (half**2 + (width / 2) ** 2) ** 0.5
    return offsets, radius


class AvoidanceProblem:
    """Symbols, functions and index layout of the OCP for one :class:`ProblemSize`."""

    def __init__(self, vehicle: KinematicBicycle, risk: RiskParameters, size: ProblemSize):
        self.vehicle, self.risk, self.size = vehicle, risk, size
        N, S, B, D = size.horizon, size.slots, size.boundaries, size.discs
        self.nx, self.nu = 4, 2

        # --- decision variables -------------------------------------------------------
        n_states, n_controls = 4 * (N + 1), 2 * N
        self.nz = n_states + n_controls + 2 * N
        self.ix_states = np.arange(n_states).reshape(N + 1, 4)
        self.ix_controls = n_states + np.arange(n_controls).reshape(N, 2)
        self.ix_slack_collision = n_states + n_controls + np.arange(N)
        self.ix_slack_road = n_states + n_controls + N + np.arange(N)
        z = ca.SX.sym("z", self.nz)
        X = ca.reshape(z[:n_states], 4, N + 1)
        U = ca.reshape(z[n_states:n_states + n_controls], 2, N)
        s_col = z[self.ix_slack_collision[0]:self.ix_slack_collision[-1] + 1]
        s_road = z[self.ix_slack_road[0]:self.ix_slack_road[-1] + 1]

        # --- parameters ---------------------------------------------------------------
        blocks = {"x0": 4, "u_prev": 2, "reference": 3, "weights": len(WEIGHTS), "slack": 2, "body": 3,
                  "road": 3, "offsets": B, "lambdas": B, "agents": N_ROW * S * N}
        self.parameter_slices: dict[str, slice] = {}
        start = 0
        for name, length in blocks.items():
            self.parameter_slices[name] = slice(start, start + length)
            start += length
        self.np = start
        p = ca.SX.sym("p", self.np)
        P = {name: p[sl] for name, sl in self.parameter_slices.items()}
        w = dict(zip(WEIGHTS, (P["weights"][i] for i in range(len(WEIGHTS)))))
        l_ref, psi_ref, v_ref = P["reference"][0], P["reference"][1], P["reference"][2]
        length, width = P["body"][0], P["body"][1]
        road_x, road_y, road_heading = P["road"][0], P["road"][1], P["road"][2]
        offsets = [P["offsets"][i] for i in range(B)]
        lambdas = [P["lambdas"][i] for i in range(B)]
        agents = ca.reshape(P["agents"], N_ROW, S * N)
        disc_offsets, radius = disc_geometry(length, width, D)
        n_road = (-ca.sin(road_heading), ca.cos(road_heading))  # the road's left normal

        def lateral(px, py):  # road-frame l of a world point
            return n_road[0] * (px - road_x) + n_road[1] * (py - road_y)

        tracking, comfort, risk_terms = [], [], []
        dynamics, collision, road_lo, road_hi = [], [], [], []
        F = vehicle.discrete
        for k in range(N):
            dynamics.append(X[:, k + 1] - F(X[:, k], U[:, k]))
        for k in range(1, N + 1):
            x, y, psi, v = X[0, k], X[1, k], X[2, k], X[3, k]
            factor = w["terminal"] if k == N else 1.0
            tracking += [ca.sqrt(w["lateral"] * factor) * (lateral(x, y) - l_ref),
                         ca.sqrt(w["heading"] * factor) * (psi - psi_ref),
                         ca.sqrt(w["speed"] * factor) * (v - v_ref)]
            rows = [agents[:, (k - 1) * S + j] for j in range(S)]
            velocity = ca.vertcat(v * ca.cos(psi), v * ca.sin(psi))
            field = total_field_expression(ca.vertcat(x, y), velocity, P["body"], rows,
                                           P["road"], offsets, lambdas, risk)
            risk_terms.append(w["risk"] * field)
            c, s = ca.cos(psi), ca.sin(psi)
            for j in range(S):
                row = rows[j]
                cj, sj = ca.cos(row[2]), ca.sin(row[2])
                a = math.sqrt(2) / 2 * row[6] + radius  # ellipse through the footprint's corners, grown by ρ
                b = math.sqrt(2) / 2 * row[7] + radius
                for d in disc_offsets:
                    dx, dy = x + d * c - row[0], y + d * s - row[1]
                    along, across = cj * dx + sj * dy, -sj * dx + cj * dy
                    collision.append(ca.sqrt((along / a) ** 2 + (across / b) ** 2 + 1e-9) + s_col[k - 1])
            for d in disc_offsets:
                l_disc = lateral(x + d * c, y + d * s)
                road_lo.append(l_disc + s_road[k - 1])
                road_hi.append(l_disc - s_road[k - 1])
        previous = ca.horzcat(P["u_prev"], U[:, :-1])
        for k in range(N):
            a_k, d_k = U[0, k], U[1, k]
            comfort += [ca.sqrt(w["accel"]) * a_k, ca.sqrt(w["steer"]) * d_k,
                        ca.sqrt(w["accel_rate"]) * (a_k - previous[0, k]),
                        ca.sqrt(w["steer_rate"]) * (d_k - previous[1, k])]
        rates = [U[:, k] - U[:, k - 1] for k in range(1, N)]
        slack = ca.sqrt(P["slack"][1]) * ca.vertcat(s_col, s_road)

        groups = {"tracking": ca.vertcat(*tracking), "comfort": ca.vertcat(*comfort), "slack": slack}
        residual = ca.vertcat(*groups.values())
        risk_stages = ca.vertcat(*risk_terms)  # w·U_a(x_k)/E_ref, k = 1..N
        linear = ca.vertcat(ca.SX.zeros(n_states + n_controls), P["slack"][0] * ca.SX.ones(2 * N))
        objective = 0.5 * ca.dot(residual, residual) + ca.sum1(risk_stages) + ca.dot(linear, z)
        g_blocks = {"dynamics": ca.vertcat(*dynamics), "collision": ca.vertcat(*collision),
                    "road_lo": ca.vertcat(*road_lo), "road_hi": ca.vertcat(*road_hi), "rates": ca.vertcat(*rates)}
        self.constraint_slices: dict[str, slice] = {}
        start = 0
        for name, block in g_blocks.items():
            self.constraint_slices[name] = slice(start, start + block.numel())
            start += block.numel()
        self.ng = start
        g = ca.vertcat(*g_blocks.values())

        self.z, self.p, self.g, self.objective = z, p, g, objective
        self._rollout_map = vehicle.discrete.map(N)
        terms = {"tracking": 0.5 * ca.sumsqr(groups["tracking"]), "comfort": 0.5 * ca.sumsqr(groups["comfort"]),
                 "risk": ca.sum1(risk_stages), "slack": 0.5 * ca.sumsqr(slack) + ca.dot(linear, z)}
        self.cost_terms = ca.Function("cost_terms", [z, p], [terms[name] for name in COST_GROUPS],
                                      ["z", "p"], list(COST_GROUPS))
        self.constraints = ca.Function("constraints", [z, p], [g], ["z", "p"], ["g"])
        jac_r = ca.jacobian(residual, z)
        hessian = ca.triu(ca.mtimes(jac_r.T, jac_r))  # Gauss–Newton part, upper triangle for OSQP
        gradient = ca.mtimes(jac_r.T, residual) + linear
        # The risk of stage k depends on x_k alone: its gradient (4, N) and exact Hessian blocks (4, 4N).
        risk_gradient, risk_hessian = [], []
        for k in range(1, N + 1):
            hess_k, grad_k = ca.hessian(risk_stages[k - 1], X[:, k])
            risk_gradient.append(grad_k)
            risk_hessian.append(ca.densify(hess_k))
        constraint_matrix = ca.vertcat(ca.jacobian(g, z), ca.SX.eye(self.nz))  # bounds on z as identity rows
        self.linearisation = ca.Function(
            "linearisation", [z, p],
            [hessian, gradient, ca.densify(ca.horzcat(*risk_gradient)), ca.horzcat(*risk_hessian), g,
             constraint_matrix, objective],
            ["z", "p"], ["H", "q", "risk_gradient", "risk_hessian", "g", "A", "f"])

    # --- numeric helpers ----------------------------------------------------------------
    def pack(self, **blocks) -> np.ndarray:
        """The parameter vector from named blocks (see ``parameter_slices``)."""
        p = np.empty(self.np)
        missing = set(self.parameter_slices) - set(blocks)
        if missing:
            raise ValueError(f"missing parameter blocks: {', '.join(sorted(missing))}")
        for name, value in blocks.items():
            sl = self.parameter_slices[name]
            p[sl] = np.asarray(value, float).ravel(order="F") if name == "agents" else np.asarray(value, float).ravel()
        return p

    def states(self, z: np.ndarray) -> np.ndarray:
        return z[self.ix_states]

    def controls(self, z: np.ndarray) -> np.ndarray:
        return z[self.ix_controls]

    def assemble(self, states: np.ndarray, controls: np.ndarray) -> np.ndarray:
        """A decision vector from a trajectory (slacks zero)."""
        z = np.zeros(self.nz)
        z[self.ix_states] = states
        z[self.ix_controls] = controls
        return z

    def bounds(
        self,
        x0: np.ndarray,
        control_lower: np.ndarray,
        control_upper: np.ndarray,
        max_speed: float,
        lateral_lower: float,
        lateral_upper: float,
        active: np.ndarray,
        rate_limits: tuple[float, float],
        ego_body: tuple[float, float],
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(lbz, ubz, lbg, ubg) for one step.

        ``control_lower``/``upper`` are (N, 2); ``lateral_lower``/``upper`` the road-frame
        band the ego body must stay in; ``active`` (N, slots) switches collision rows on;
        ``rate_limits`` (jerk, steering rate) are per second.
        """
        N, D = self.size.horizon, self.size.discs
        lbz, ubz = np.full(self.nz, -np.inf), np.full(self.nz, np.inf)
        lbz[self.ix_states[0]] = ubz[self.ix_states[0]] = x0
        lbz[self.ix_states[1:, 3]] = 0.0
        ubz[self.ix_states[1:, 3]] = max_speed
        lbz[self.ix_controls], ubz[self.ix_controls] = control_lower, control_upper
        lbz[self.ix_slack_collision] = lbz[self.ix_slack_road] = 0.0
        lbg, ubg = np.zeros(self.ng), np.zeros(self.ng)
        rows = self.constraint_slices
        on = np.repeat(np.asarray(active, bool).ravel(), D)
        lbg[rows["collision"]] = np.where(on, 1.0, -np.inf)
        ubg[rows["collision"]] = np.inf
        _, radius = disc_geometry(ego_body[0], ego_body[1], D)
        lbg[rows["road_lo"]], ubg[rows["road_lo"]] = lateral_lower + radius, np.inf
        lbg[rows["road_hi"]], ubg[rows["road_hi"]] = -np.inf, lateral_upper - radius
        jerk, steer_rate = rate_limits
        per_step = np.tile([jerk * self.vehicle.dt, steer_rate * self.vehicle.dt], N - 1)
        lbg[rows["rates"]], ubg[rows["rates"]] = -per_step, per_step
        return lbz, ubz, lbg, ubg

    def dynamics_defect(self, states: np.ndarray, controls: np.ndarray) -> float:
        """Largest |x_{k+1} − F(x_k, u_k)| of a trajectory (the shooting gaps)."""
        predicted = np.asarray(self._rollout_map(states[:-1].T, controls.T)).T
        return float(np.max(np.abs(states[1:] - predicted)))
