"""The risk-aware avoidance optimal-control problem, built once in CasADi.

Multiple shooting, ordered stage by stage as structure-exploiting solvers (HPIPM) need:

    z = (x_0, w_0, x_1, w_1, …, x_{N−1}, w_{N−1}, x_N)
    x_k = (x, y, ψ, v, a, δ)      pose and speed of the bicycle, and the inputs in force
    w_k = (ȧ, δ̇, s^col, s^road)   input rates over stage k, slacks of stage k's constraints

    x_{k+1} = (F(pose_k, a_k + ȧ_k·dt, δ_k + δ̇_k·dt), a_k + ȧ_k·dt, δ_k + δ̇_k·dt)

so the acceleration and steering applied over stage k are x_{k+1}[4:6], x_0[4:6] is what is
applied now, jerk and steering-rate limits are simple bounds on w_k, and input limits
are simple bounds on x_{k+1}[4:6].

    min_z  ½‖r(z, p)‖² + w_risk·Σ_k U_a(x_k)/E_ref + c(p)ᵀz
    s.t.   dynamics (RK4 of ``vehicle/bicycle.py``),
           ‖ego disc i − participant j‖_E_j + s^col_k ≥ 1       collision, k = 1..N−1 (E_j: collision_axes)
           lo + ρ ≤ l(disc i at stage k) ± s^road_k ≤ hi − ρ       road edges / lane band
           (a_k / a_brake)² + (a_lat,k / a_lat,max)² ≤ 1                friction circle, k = 1..N
           simple bounds (x_0 fixed, 0 ≤ v ≤ v_max, input box, rate box, s ≥ 0)

The residuals r are the tracking errors (lane centre, heading, speed; the terminal stage
weighted ``terminal`` times), the inputs and their per-step changes, and the slacks;
c is the exact L1 penalty on the slacks. The REACT term is U_a of
:func:`react_mpc.risk.field.total_field_expression` at the planned ego pose and velocity
with every participant at its predicted pose — the same expression the risk map
evaluates on its grid. The real-time backend convexifies it with the gradient and the
positive part of each stage's exact 4×4 Hessian, plus the Gauss–Newton curvature along
the gradient (``solvers.py::risk_curvature``). (A Gauss–Newton residual √(w·U) alone was
tried first: linearising the flank of a Gaussian bump gives a ramp whose square is a
steep parabola — curvatures of 10⁵ on the positions — that forbids exactly the large
corrections, such as braking, an emergency needs.) The last stage carries cost but no
collision or road rows (its slack would have no stage input to live in); it keeps the
friction circle, which needs no slack.

Everything that changes between steps — initial state, references, weights, predicted
participants, the road's frame at each stage, and through the bounds the constraint mode — is a parameter
or a bound, so the three modes of the planner share one compiled problem.
"""

from __future__ import annotations

import copy
import math
import threading
from dataclasses import dataclass
from typing import NamedTuple

import casadi as ca
import numpy as np

from .._casadi import NumpyFunction
from . import codegen
from ..lanes import frame_lateral
from ..params import FieldParameters
from ..risk.baselines import DRFParameters, drf_height
from ..risk.field import CASADI, N_ROW, total_field_expression
from ..vehicle.bicycle import KinematicBicycle
from ..vehicle.limits import grip_usage  # defined with the vehicle's other limits

#: Order of the weight block of the parameter vector.
WEIGHTS = ("lateral", "heading", "speed", "accel", "steer", "accel_rate", "steer_rate", "risk", "terminal")

#: The numeric functions a planner step evaluates, which :mod:`react_mpc.ocp.codegen` can
#: replace by generated code: the QP's data at an iterate (every SQP iteration), the
#: constraint values and the last stage's rows (a plan's verification) and the dynamics
#: rollout (its defect). The cost breakdown (``cost_terms``) is evaluated only when a plan's
#: cost is read, and stays in the virtual machine, as does the bicycle's single step
#: (``KinematicBicycle.step``: 11 µs a call compiled or not, all of it the call's overhead).
GENERATED = ("linearisation", "constraints", "stage_rows", "rollout")

#: Cost groups reported in a plan's breakdown.
COST_GROUPS = ("tracking", "comfort", "risk", "slack")

NX, NW = 6, 4  # stage state and stage input sizes


class StageLimits(NamedTuple):
    """The bounds of one step's stages 1..N (``react_mpc/ocp/instance.py`` sets them)."""

    controls: tuple[np.ndarray, np.ndarray]  # (N, 2) lower and upper (a [m/s²], δ [rad]) of each stage
    speeds: tuple[np.ndarray, np.ndarray]  # (N,) lower and upper speed [m/s]
    band: tuple[float, float]  # the road-frame band the ego body stays in [m]
    rates: tuple[float, float]  # jerk [m/s³] and steering-rate [rad/s] limits
    grip: np.ndarray | float = 1.0  # (N,) the friction circle's bound (1, or above where the rates cannot reach inside it yet)


@dataclass(frozen=True)
class ProblemSize:
    horizon: int  # N
    slots: int  # participant slots compiled in (unused ones are switched off)
    boundaries: int  # lane boundaries of the road (lanes + 1)
    discs: int  # discs covering the ego body
    risk_model: str = "react"  # the soft cost: "react" (eq. 8) or "drf" (the DRF ablation)


#: The collision ellipse's growth per metre of disc radius (see :func:`collision_axes`).
ELLIPSE_GROWTH = 1.35


def collision_axes(length, width, radius):
    """Semi-axes of the ellipse a disc centre must stay outside: through the footprint's
    corners, grown by ``ELLIPSE_GROWTH`` × the disc radius ρ.

    Grown by ρ alone (the earlier choice) a disc on the ellipse could still reach 6 cm into
    a car's footprint and 8 % past the ellipse for a bus. The ellipse must contain the
    footprint's Minkowski sum with the disc — a rectangle with quarter circles of radius ρ
    at its corners — and over footprints 0.3–15 m × 0.3–3 m and ρ 0.3–2 m the largest
    growth that needs is 1.344 ρ (``tests/planner/test_collision_constraint.py``)."""
    return (math.sqrt(2) / 2 * length + ELLIPSE_GROWTH * radius,
            math.sqrt(2) / 2 * width + ELLIPSE_GROWTH * radius)


def disc_geometry(length, width, discs: int):
    """Centres along the body axis (from the centre of gravity) and common radius of
    ``discs`` equal discs that cover a length × width rectangle."""
    half = length / (2 * discs)
    offsets = [-length / 2 + half * (2 * i + 1) for i in range(discs)]
    radius = (half**2 + (width / 2) ** 2) ** 0.5
    return offsets, radius


#: Width of the smoothed step of the DRF at the ego's position [m] (the planner's cost only).
_DRF_SMOOTH = 0.5


def _drf_cost(px, py, psi, v, rows, params: DRFParameters):
    """Σ_j λ_j ∫ DRF over participant j's footprint, the DRF along the straight path of the
    planned ego pose (``risk/baselines.py::drf_height``): the ablation that puts Kolekar et
    al.'s field in REACT's place as the planner's soft cost. Across the path the Gaussian
    is integrated exactly over the footprint's width (erf), along it the centre's value is
    taken times the length — the DRF's σ of ≈ 0.5 m makes a point sample far too sharp."""
    c, s = ca.cos(psi), ca.sin(psi)
    total = 0
    for row in rows:
        dx, dy = row[0] - px, row[1] - py
        along, across = c * dx + s * dy, -s * dx + c * dy
        ridge = drf_height(along, 0.0, params.width_slope, v * params.look_ahead, params, CASADI, smooth=_DRF_SMOOTH)
        sigma = ca.fmax(params.width_slope * along + params.width_offset, params.width_offset)  # as in drf_height
        half, scale = 0.5 * row[7], math.sqrt(2.0) * sigma
        across_integral = sigma * math.sqrt(math.pi / 2) * (ca.erf((across + half) / scale) - ca.erf((across - half) / scale))
        total = total + row[4] * row[6] * ridge * across_integral  # λ_j (0 for unused slots) · L_j · ∫ dn
    return total


def _grip_function(vehicle):
    v, a, d = ca.SX.sym("v"), ca.SX.sym("a"), ca.SX.sym("d")
    return ca.Function("grip", [v, a, d], [grip_usage(v, a, d, vehicle)])


class AvoidanceProblem:
    """Symbols, functions and index layout of the OCP for one :class:`ProblemSize`."""

    def __init__(self, vehicle: KinematicBicycle, risk: FieldParameters, size: ProblemSize,
                 drf: DRFParameters | None = None):
        if not isinstance(risk, FieldParameters):  # the field is all of REACT that is compiled in
            raise ValueError(f"risk must be FieldParameters (RiskParameters.field), got {type(risk).__name__}")
        self.vehicle, self.risk, self.size, self._drf = vehicle, risk, size, drf
        if size.risk_model == "drf" and drf is None:
            raise ValueError("a DRF problem needs the DRF parameters")
        N, S, B, D = size.horizon, size.slots, size.boundaries, size.discs
        dt = vehicle.dt

        # --- decision variables, stage-wise ---------------------------------------------
        self.nz = N * (NX + NW) + NX
        stage = (NX + NW) * np.arange(N + 1)
        self.ix_states = stage[:, None] + np.arange(NX)  # (N+1, 6)
        self.ix_inputs = stage[:N, None] + NX + np.arange(NW)  # (N, 4)
        self.ix_rates = self.ix_inputs[:, :2]
        self.ix_slack_collision = self.ix_inputs[1:, 2]  # stages 1..N−1
        self.ix_slack_road = self.ix_inputs[1:, 3]
        self.ix_applied = self.ix_states[1:, 4:6]  # inputs in force over stages 0..N−1
        z = ca.SX.sym("z", self.nz)
        X = [z[self.ix_states[k]] for k in range(N + 1)]
        W = [z[self.ix_inputs[k]] for k in range(N)]

        # --- parameters ---------------------------------------------------------------
        # The road enters stage by stage: the frame tangent to the lanes at the stage's
        # planned position, the heading of the lane there, the steering that holds its
        # curvature and the speed its curvature allows (``react_mpc/lanes.py``); on a
        # straight road every stage has the same.
        blocks = {"reference": 1, "speed_ref": N, "weights": len(WEIGHTS), "slack": 2, "body": 3,
                  "road": 3 * N, "heading_ref": N, "steer_ref": N, "offsets": B, "lambdas": B,
                  "agents": N_ROW * S * N}
        self.parameter_slices: dict[str, slice] = {}
        start = 0
        for name, length in blocks.items():
            self.parameter_slices[name] = slice(start, start + length)
            start += length
        self.np = start
        p = ca.SX.sym("p", self.np)
        P = {name: p[sl] for name, sl in self.parameter_slices.items()}
        w = dict(zip(WEIGHTS, (P["weights"][i] for i in range(len(WEIGHTS)))))
        l_ref = P["reference"][0]
        frames = ca.reshape(P["road"], 3, N)
        agents = ca.reshape(P["agents"], N_ROW, S * N)

        # The field and the collision rows of one stage are written once, as functions of
        # that stage's symbols, and called for each stage: a call on SX arguments inlines
        # the same expression graph in C++, so the problem is built in a fraction of the
        # time the Python-level scalar operations took stage by stage (nothing else changes).
        stage_field, stage_rows = self._stage_functions(risk, size, drf, P, D)

        tracking, comfort, risk_terms, slack = [], [], [], []
        g_stages, ng = [], []
        F = vehicle.discrete
        grip = _grip_function(vehicle.parameters)
        for k in range(N + 1):
            x = X[k]
            rows = []
            if k < N:  # gap_k: F(x_k, w_k) − x_{k+1} (HPIPM's "A B −I" rows)
                applied = x[4:6] + dt * W[k][0:2]
                rows.append(ca.vertcat(F(x[0:4], applied), applied) - X[k + 1])
            if k == 0:
                g_stages.append(ca.vertcat(*rows))
                ng.append(0)
                continue
            px, py, psi, v = x[0], x[1], x[2], x[3]
            factor = w["terminal"] if k == N else 1.0
            frame = frames[:, k - 1]
            road_args = (P["body"], frame, P["offsets"], P["lambdas"])
            tracking += [ca.sqrt(w["lateral"] * factor) * (frame_lateral(frame, px, py) - l_ref),
                         ca.sqrt(w["heading"] * factor) * (psi - P["heading_ref"][k - 1]),
                         ca.sqrt(w["speed"] * factor) * (v - P["speed_ref"][k - 1])]
            comfort += [ca.sqrt(w["accel"]) * x[4], ca.sqrt(w["steer"]) * (x[5] - P["steer_ref"][k - 1])]
            agents_k = agents[:, (k - 1) * S:k * S]
            risk_terms.append(w["risk"] * stage_field(x[0:4], agents_k, *road_args))
            lincon = []
            if k < N:
                s_col, s_road = W[k][2], W[k][3]
                lincon = ca.vertsplit(stage_rows(x[0:4], s_col, s_road, agents_k, *road_args))
                slack += [s_col, s_road]
            # The friction circle of the inputs in force over the stage that ends here, at
            # both ends of it (v_k, and v_{k-1} = v_k − a_k·dt): the lateral term grows with v².
            lincon += [grip(x[3], x[4], x[5]), grip(x[3] - dt * x[4], x[4], x[5])]
            g_stages.append(ca.vertcat(*rows, *lincon))
            ng.append(len(lincon))
        for k in range(N):
            comfort += [ca.sqrt(w["accel_rate"]) * dt * W[k][0], ca.sqrt(w["steer_rate"]) * dt * W[k][1]]
        slack = ca.vertcat(*slack)
        self.stage_constraints = ng  # HPIPM's ng, length N+1
        n_col, n_road_rows = S * D, 2 * D
        self.grip_rows = np.concatenate([self._stage_row_start(k, ng) + (n_col + n_road_rows if k < N else 0)
                                         + np.arange(2) for k in range(1, N + 1)])
        self.collision_rows = np.concatenate(
            [self._stage_row_start(k, ng) + np.arange(n_col) for k in range(1, N)])
        road_rows = np.concatenate([self._stage_row_start(k, ng) + n_col + np.arange(n_road_rows)
                                    for k in range(1, N)])
        self.road_lo_rows, self.road_hi_rows = road_rows[0::2], road_rows[1::2]
        self.dynamics_rows = np.concatenate([self._stage_row_start(k, ng) - NX + np.arange(NX)
                                             for k in range(N)])

        groups = {"tracking": ca.vertcat(*tracking), "comfort": ca.vertcat(*comfort),
                  "slack": ca.sqrt(P["slack"][1]) * slack}
        residual = ca.vertcat(*groups.values())
        risk_stages = ca.vertcat(*risk_terms)  # w·U_a(x_k)/E_ref, k = 1..N
        linear = ca.SX.zeros(self.nz)
        linear[np.r_[self.ix_slack_collision, self.ix_slack_road].tolist()] = P["slack"][0]
        objective = 0.5 * ca.dot(residual, residual) + ca.sum1(risk_stages) + ca.dot(linear, z)
        g = ca.vertcat(*g_stages)
        self.ng = g.numel()

        self.z, self.p, self.g, self.objective = z, p, g, objective
        self._rollout = vehicle.discrete.map(N)
        self._stage_rows = stage_rows
        self.nlp_solvers: dict = {}  # IPOPT solvers of this problem (solvers.py), shared by its owned copies
        self._generated: dict = {}  # name -> generated function or None (the VM), shared by the owned copies
        self.codegen = "off"  # how this copy evaluates (see owned)
        terms = {"tracking": 0.5 * ca.sumsqr(groups["tracking"]), "comfort": 0.5 * ca.sumsqr(groups["comfort"]),
                 "risk": ca.sum1(risk_stages), "slack": 0.5 * ca.sumsqr(groups["slack"]) + ca.dot(linear, z)}
        self.cost_terms = ca.Function("cost_terms", [z, p], [terms[name] for name in COST_GROUPS],
                                      ["z", "p"], list(COST_GROUPS))
        self.constraints = ca.Function("constraints", [z, p], [g], ["z", "p"], ["g"])
        jac_r = ca.jacobian(residual, z)
        hessian = ca.triu(ca.mtimes(jac_r.T, jac_r))  # Gauss–Newton part, upper triangle
        gradient = ca.mtimes(jac_r.T, residual) + linear
        # The risk of stage k depends on the pose of x_k alone: its gradient (4, N) and
        # exact Hessian blocks (4, 4N).
        risk_gradient, risk_hessian = [], []
        for k in range(1, N + 1):
            hess_k, grad_k = ca.hessian(risk_stages[k - 1], X[k][0:4])
            risk_gradient.append(grad_k)
            risk_hessian.append(ca.densify(hess_k))
        self.linearisation = ca.Function(
            "linearisation", [z, p],
            [hessian, gradient, ca.densify(ca.horzcat(*risk_gradient)), ca.horzcat(*risk_hessian),
             ca.densify(risk_stages), g, ca.jacobian(g, z), objective],
            ["z", "p"], ["H", "q", "risk_gradient", "risk_hessian", "risk", "g", "J", "f"])
        self._buffers()

    def _function(self, name: str) -> ca.Function:
        """The CasADi function of ``name`` (one of :data:`GENERATED`)."""
        return {"linearisation": self.linearisation, "constraints": self.constraints,
                "stage_rows": self._stage_rows, "rollout": self._rollout}[name]

    def evaluator(self, name: str) -> ca.Function:
        """What this copy evaluates ``name`` (one of :data:`GENERATED`) with: its generated
        code if this copy was made with code generation and the code is there, else the
        CasADi function itself (the virtual machine). Both give the same numbers."""
        if self.codegen != "off":
            generated = self._generated.get(name)
            if generated is not None:
                return generated
        return self._function(name)

    def generated_functions(self) -> tuple[str, ...]:
        """The functions of :data:`GENERATED` this copy evaluates through generated code."""
        return tuple(name for name in GENERATED if self.evaluator(name) is not self._function(name))

    def generate(self, mode: str) -> dict[str, bool]:
        """Load (mode "load") or compile and load (mode "build") the generated code of
        every function in :data:`GENERATED` (:func:`react_mpc.ocp.codegen.generated`), once
        per problem and process; which ones have it. A function whose code was found missing
        in "load" mode is looked for again by a later "build"."""
        size = self.size
        where = (f"{size.slots} slot(s), {size.boundaries} boundaries, N = {size.horizon}, {size.discs} discs, "
                 f"{size.risk_model}")
        # Everything the functions are built from (with the package's sources, codegen's index key).
        recipe = repr((self.vehicle.parameters, self.vehicle.dt, self.risk, size,
                       self._drf if size.risk_model == "drf" else None))
        with _building:  # problems are shared across threads: load each library once
            for name in GENERATED:
                if self._generated.get(name) is None and (name not in self._generated or mode == "build"):
                    self._generated[name] = codegen.generated(self._function(name), mode, f"{name} ({where})",
                                                              f"{recipe} {name}")
            return {name: self._generated[name] is not None for name in GENERATED}

    def _buffers(self) -> None:
        """The numpy buffers the numeric helpers below evaluate through (see :meth:`owned`)."""
        self._rollout_map = NumpyFunction(self.evaluator("rollout"))
        self._constraints_numpy = NumpyFunction(self.evaluator("constraints"))
        self._stage_rows_numpy = NumpyFunction(self.evaluator("stage_rows"))

    def owned(self, codegen: str = "off") -> AvoidanceProblem:
        """This problem with numeric buffers of its own, evaluated through generated code
        where ``codegen`` (:data:`react_mpc.ocp.codegen.MODES`) is not "off" and the code is
        there (:meth:`generate` loads or builds it), else through the virtual machine.

        The symbols, the CasADi functions and the index layout are shared: nothing changes
        them after construction, and CasADi evaluates one function from several threads at
        once, each evaluation in memory of its own. A buffer is the exception — one
        evaluation's arguments, results and work memory — so each planner takes its own
        copy of the problem, and planners stepped from different threads never evaluate
        into the same buffer (shared, two planners built in one thread and stepped from
        two gave plans that differed from run to run)."""
        if codegen != "off":
            self.generate(codegen)
        twin = copy.copy(self)
        twin.codegen = codegen
        twin._buffers()
        return twin

    @staticmethod
    def _stage_functions(risk: FieldParameters, size: ProblemSize, drf: DRFParameters | None, P, discs: int):
        """(field, rows): the soft cost U of one stage's pose, and its collision and road
        rows ‖disc − participant‖_E + s^col ≥ 1, l(disc) ± s^road, as CasADi functions."""
        S, B = size.slots, size.boundaries
        pose, agents = ca.SX.sym("pose", 4), ca.SX.sym("agents", N_ROW, S)
        s_col, s_road = ca.SX.sym("s_col"), ca.SX.sym("s_road")
        body, frame = ca.SX.sym("body", 3), ca.SX.sym("road", 3)
        offsets, lambdas = ca.SX.sym("offsets", B), ca.SX.sym("lambdas", B)
        px, py, psi, v = pose[0], pose[1], pose[2], pose[3]
        rows = [agents[:, j] for j in range(S)]
        if size.risk_model == "drf":
            field = _drf_cost(px, py, psi, v, rows, drf)
        else:
            velocity = ca.vertcat(v * ca.cos(psi), v * ca.sin(psi))
            field = total_field_expression(ca.vertcat(px, py), velocity, body, rows, frame,
                                           [offsets[i] for i in range(B)], [lambdas[i] for i in range(B)], risk)
        disc_offsets, radius = disc_geometry(body[0], body[1], discs)
        c, s = ca.cos(psi), ca.sin(psi)
        lincon = []
        for row in rows:
            cj, sj = ca.cos(row[2]), ca.sin(row[2])
            a, b = collision_axes(row[6], row[7], radius)
            for d in disc_offsets:
                dx, dy = px + d * c - row[0], py + d * s - row[1]
                along, across = cj * dx + sj * dy, -sj * dx + cj * dy
                lincon.append(ca.sqrt((along / a) ** 2 + (across / b) ** 2 + 1e-9) + s_col)
        for d in disc_offsets:
            l_disc = frame_lateral(frame, px + d * c, py + d * s)
            lincon += [l_disc + s_road, l_disc - s_road]
        road_inputs = [body, frame, offsets, lambdas]
        return (ca.Function("stage_field", [pose, agents, *road_inputs], [field]),
                ca.Function("stage_rows", [pose, s_col, s_road, agents, *road_inputs], [ca.vertcat(*lincon)]))

    @staticmethod
    def _stage_row_start(k: int, ng: list[int]) -> int:
        """Row of g where stage k's own constraints (after its gap rows) start."""
        return sum(NX + ng[i] for i in range(k)) + (NX if k < len(ng) - 1 else 0)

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
        """Planned poses and speeds (N+1, 4)."""
        return z[self.ix_states[:, :4]]

    def controls(self, z: np.ndarray) -> np.ndarray:
        """Inputs in force over each stage (N, 2): acceleration, steering angle."""
        return z[self.ix_applied]

    def assemble(self, states: np.ndarray, controls: np.ndarray, applied: np.ndarray) -> np.ndarray:
        """A decision vector from a trajectory and the inputs in force now (slacks zero)."""
        z = np.zeros(self.nz)
        z[self.ix_states[:, :4]] = states
        z[self.ix_states[0, 4:6]] = applied
        z[self.ix_applied] = controls
        z[self.ix_rates] = np.diff(np.vstack([applied, controls]), axis=0) / self.vehicle.dt
        return z

    def bounds(self, x0: np.ndarray, applied: np.ndarray, active: np.ndarray, limits: StageLimits,
               ego_body: tuple[float, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(lbz, ubz, lbg, ubg) for one step.

        ``x0`` is the pose and speed now, ``applied`` the inputs in force now; ``active``
        (N, slots) switches collision rows on; ``limits`` are the stages' boxes and rows
        (:class:`StageLimits`); ``ego_body`` is (length, width) [m].
        """
        control_lower, control_upper = limits.controls
        lateral_lower, lateral_upper = limits.band
        rate_limits, grip_bounds = limits.rates, limits.grip
        N, D = self.size.horizon, self.size.discs
        lbz, ubz = np.full(self.nz, -np.inf), np.full(self.nz, np.inf)
        lbz[self.ix_states[0, :4]] = ubz[self.ix_states[0, :4]] = x0
        lbz[self.ix_states[0, 4:6]] = ubz[self.ix_states[0, 4:6]] = applied
        lbz[self.ix_states[1:, 3]], ubz[self.ix_states[1:, 3]] = limits.speeds
        lbz[self.ix_applied], ubz[self.ix_applied] = control_lower, control_upper
        lbz[self.ix_rates], ubz[self.ix_rates] = -np.asarray(rate_limits), np.asarray(rate_limits)
        lbz[self.ix_inputs[:, 2:]] = 0.0
        ubz[self.ix_inputs[0, 2:]] = 0.0  # stage 0 has no constraints to relax
        lbg, ubg = np.zeros(self.ng), np.zeros(self.ng)
        on = np.repeat(np.asarray(active, bool)[1:N].ravel(), D)  # stages 1..N−1
        lbg[self.collision_rows] = np.where(on, 1.0, -np.inf)
        ubg[self.collision_rows] = np.inf
        _, radius = disc_geometry(ego_body[0], ego_body[1], D)
        lbg[self.road_lo_rows], ubg[self.road_lo_rows] = lateral_lower + radius, np.inf
        lbg[self.road_hi_rows], ubg[self.road_hi_rows] = -np.inf, lateral_upper - radius
        lbg[self.grip_rows] = -np.inf
        ubg[self.grip_rows] = np.repeat(np.broadcast_to(np.asarray(grip_bounds, float), (N,)), 2)
        return lbz, ubz, lbg, ubg

    def constraint_values(self, z: np.ndarray, p: np.ndarray) -> np.ndarray:
        """g(z, p) as a numpy vector."""
        return self._constraints_numpy(z, p)[0]

    def final_collision_values(self, pose: np.ndarray, p: np.ndarray) -> np.ndarray:
        """The collision rows (slots × discs, no slack) of the last stage's pose against the
        participants predicted there — the rows the OCP does not carry at stage N, evaluated
        with the same stage function."""
        S, N, D = self.size.slots, self.size.horizon, self.size.discs
        sl = self.parameter_slices
        agents = p[sl["agents"]].reshape(N_ROW, S * N, order="F")[:, (N - 1) * S:]
        frame = p[sl["road"]][-3:]  # stage N's
        rows = self._stage_rows_numpy(pose, 0.0, 0.0, agents, p[sl["body"]], frame, p[sl["offsets"]],
                                      p[sl["lambdas"]])[0]
        return rows[:S * D]

    def dynamics_defect(self, states: np.ndarray, controls: np.ndarray) -> float:
        """Largest |x_{k+1} − F(x_k, u_k)| of a trajectory (the shooting gaps)."""
        predicted = self._rollout_map(states[:-1].T, controls.T)[0].reshape(-1, 4)
        return float(np.max(np.abs(states[1:] - predicted)))


# --- building once per process --------------------------------------------------------
_built: dict = {}  # shared by every thread: a problem holds no evaluation state of its own (see owned)
_building = threading.Lock()  # one build at a time, so two threads never build the same problem twice
_builds = [0]


def build_count() -> int:
    """How many problems this process has built (the tests check that ``step`` builds none)."""
    return _builds[0]


def cached_problem(vehicle: KinematicBicycle, risk: FieldParameters, size: ProblemSize,
                   drf: DRFParameters | None = None) -> AvoidanceProblem:
    """The problem for these parameters and size, built on first request in this process.

    Everything compiled into a problem is in the key — the vehicle and its time step, the
    REACT field's parameters (``RiskParameters.field``), the size and, for the DRF cost, its
    parameters — and everything else (weights, references, bounds, modes) is a run-time
    parameter, so planners of different controller sets, and of risk sets that differ only
    in Ω, R_t or the warning, share problems. The problem is shared by every thread; a
    planner evaluates it through buffers of its own (:meth:`AvoidanceProblem.owned`).
    """
    key = (vehicle.parameters, vehicle.dt, risk, size, drf if size.risk_model == "drf" else None)
    with _building:
        if key not in _built:
            _built[key] = AvoidanceProblem(vehicle, risk, size, drf)
            _builds[0] += 1
        return _built[key]
