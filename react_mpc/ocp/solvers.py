"""Two backends for :class:`~react_mpc.ocp.problem.AvoidanceProblem`.

* :class:`RTISolver` — sequential quadratic programming in the real-time-iteration style:
  a convex QP at the current iterate (Gauss–Newton Hessian of the least-squares terms;
  for the REACT term the positive part of its exact per-stage Hessian plus its
  Gauss–Newton curvature along the gradient), solved with
  HPIPM (structure-exploiting interior point, via CasADi) or OSQP, a full step, repeated
  up to ``iterations`` times or until the step is small. The QP's sparsity is fixed by
  the problem, so the QP solver is set up once and afterwards only values change.
* :class:`IpoptSolver` — the reference: CasADi ``nlpsol`` with IPOPT and the exact
  Hessian on the same NLP (same objective, same constraints, same bounds).

Both bound their work by iteration counts, so the same call gives the same result on
any machine and under any load. A wall-clock ``deadline`` (an absolute
``time.perf_counter()`` value) is optional — the user's choice for a real-time target —
and its outcome is reported, as is every failure: nothing raises, and the planner turns
any unsuccessful :class:`SolverResult` into a flagged fallback plan.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
import osqp
import scipy.sparse as sparse

from .._casadi import NumpyFunction
from .problem import AvoidanceProblem

_OSQP_OK = {int(osqp.SolverStatus.OSQP_SOLVED), int(osqp.SolverStatus.OSQP_SOLVED_INACCURATE)}
_OSQP_TIME = int(osqp.SolverStatus.OSQP_TIME_LIMIT_REACHED)
_NO_TIME_LIMIT = 1e10  # OSQP's own "no limit" [s]

#: Added to the QP Hessian's diagonal [cost per unit²]: negligible beside the tracking weights (~1).
_REGULARISATION = 1e-4


@dataclass(frozen=True)
class SolverResult:
    z: np.ndarray  # decision vector (the last iterate, whatever the status)
    status: str  # "ok", "deadline", "solver_failed", "non_finite" (the planner adds "defect", "error")
    detail: str  # the solver's own words
    iterations: int  # SQP iterations (rti) or IPOPT iterations
    solve_time: float  # wall time [s]: measured and reported, never used to decide unless a deadline is set
    linearisation_time: float = 0.0  # of which evaluating the QP's data (rti) [s]
    qp_time: float = 0.0  # of which in the QP solver (rti), or the whole IPOPT call [s]

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def __repr__(self) -> str:  # the decision vector runs to hundreds of numbers: its size only
        return (f"SolverResult(status={self.status!r}, {self.iterations} iterations, {1e3 * self.solve_time:.2f} ms, "
                f"z: {np.size(self.z)} values, detail={self.detail!r})")


def _csc(sparsity: ca.Sparsity) -> sparse.csc_matrix:
    """A scipy CSC matrix with CasADi's sparsity pattern (values in the same order)."""
    colind, row = sparsity.get_ccs()
    return sparse.csc_matrix((np.ones(sparsity.nnz()), np.asarray(row), np.asarray(colind)),
                             shape=(sparsity.size1(), sparsity.size2()))


def _positions(matrix: sparse.csc_matrix, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Index into ``matrix.data`` of each (row, col) entry, which must be structural."""
    out = np.empty(len(rows), dtype=np.int64)
    for n, (r, c) in enumerate(zip(rows, cols)):
        lo, hi = matrix.indptr[c], matrix.indptr[c + 1]
        out[n] = lo + np.searchsorted(matrix.indices[lo:hi], r)
    return out


def positive_part(blocks: np.ndarray) -> np.ndarray:
    """Project symmetric matrices (…, n, n) onto the PSD cone (negative eigenvalues to 0)."""
    values, vectors = np.linalg.eigh(blocks)
    return (vectors * np.maximum(values, 0.0)[..., None, :]) @ np.swapaxes(vectors, -1, -2)


#: The smallest stage value of the REACT term the Gauss–Newton curvature divides by (cost units).
RISK_FLOOR = 1e-2


def risk_curvature(hessians: np.ndarray, gradients: np.ndarray, values: np.ndarray) -> np.ndarray:
    """The convex curvature (…, n, n) the QP gives the REACT term of each stage: the
    positive part of its exact Hessian plus its Gauss–Newton curvature along its own
    gradient, ∇U∇Uᵀ / (2U) (U = (√U)²). Where the exact Hessian is indefinite (the flank
    of a participant's field) its positive part leaves the QP a bare slope, and a
    one-iteration step jumped across it: behind a close lead the acceleration alternated
    ±0.3 m/s² step by step (R157 cut-in). A Gauss–Newton Hessian alone forbade the large
    corrections an emergency needs (docs/design-choices.md, choice 10); added to the
    exact curvature's positive part it only damps the step along the slope."""
    # Floored: where a participant's energy meets its clamp at 0 (eq. 4) U falls to 0 at a
    # finite slope, and the term would grow as 1/U — a hundred times the exact curvature at
    # some stages, the stiffness choice 10 avoids. Below the floor (a hundredth of the cost
    # of a stage) the slope gets the curvature it would have there.
    value = np.maximum(values, RISK_FLOOR)[..., None, None]
    return positive_part(hessians) + gradients[..., :, None] * gradients[..., None, :] / (2.0 * value)


class RTISolver:
    """Convexified SQP whose QP subproblems go to HPIPM or OSQP, set up once per problem."""

    name = "rti"

    def __init__(self, problem: AvoidanceProblem, *, qp_solver: str = "hpipm", tolerance: float = 1e-3,
                 eps: float = 1e-4, max_qp_iterations: int = 4000, hpipm_iterations: int = 50):
        self.problem = problem
        self.tolerance = tolerance
        self._lin = problem.linearisation
        J = _csc(self._lin.sparsity_out("J"))
        # P's pattern: the Gauss–Newton pattern united with a dense 4×4 block per stage for
        # the risk term and the diagonal; fixed once, so the QP solver is set up once.
        base = _csc(self._lin.sparsity_out("H")).tocoo()
        blocks = problem.ix_states[1:, :4]  # (N, 4) pose variables of x_1..x_N
        i, j = np.triu_indices(4)
        block_rows, block_cols = blocks[:, i].ravel(), blocks[:, j].ravel()
        diagonal = np.arange(problem.nz)
        pattern = sparse.coo_matrix((np.ones(len(base.row) + len(block_rows) + problem.nz),
                                     (np.r_[base.row, block_rows, diagonal], np.r_[base.col, block_cols, diagonal])),
                                    shape=(problem.nz, problem.nz)).tocsc()
        pattern.sum_duplicates()
        pattern.sort_indices()
        self._P = pattern
        self._base_at = _positions(pattern, base.row, base.col)
        self._block_at = _positions(pattern, block_rows, block_cols)
        self._diagonal_at = _positions(pattern, diagonal, diagonal)
        self._block_upper = (i, j)
        self._stage_poses = blocks
        self._linearise = NumpyFunction(problem.evaluator("linearisation"))  # generated code, or the VM
        if qp_solver == "osqp":
            self._qp = _OSQP(pattern, J, dict(eps_abs=eps, eps_rel=eps, max_iter=max_qp_iterations))
        elif qp_solver == "hpipm":
            self._qp = _HPIPM(pattern, J, problem, hpipm_iterations)
        else:
            raise ValueError(f"qp_solver must be 'hpipm' or 'osqp', got {qp_solver!r}")
        self.qp_solver = qp_solver

    def _evaluate(self, z: np.ndarray, p: np.ndarray):
        """P's values (upper triangle), q, g(z) and J's values of the QP at z."""
        H, q, risk_gradient, risk_hessian, risk, g, J, _ = self._linearise(z, p)
        N = self.problem.size.horizon
        Px = np.zeros(self._P.nnz)
        Px[self._base_at] = H
        # A small proximal term makes the Hessian definite (longitudinal position has no
        # cost of its own), which interior-point and active-set QP solvers want.
        Px[self._diagonal_at] += _REGULARISATION
        blocks = risk_hessian.reshape(N, 4, 4)  # column-major nonzeros: each block transposed, symmetrised below
        upper_i, upper_j = self._block_upper
        grad = risk_gradient.reshape(N, 4)
        hess = risk_curvature(0.5 * (blocks + np.swapaxes(blocks, 1, 2)), grad, np.asarray(risk, float).reshape(N))
        Px[self._block_at] += hess[:, upper_i, upper_j].ravel()
        q[self._stage_poses] += grad
        return Px, q, g, J

    def solve(self, z: np.ndarray, p: np.ndarray, bounds, iterations: int = 1,
              deadline: float | None = None) -> SolverResult:
        """Up to ``iterations`` SQP iterations from ``z``.

        With a ``deadline`` (absolute ``time.perf_counter()`` time), an iteration after the
        first is started only if one more, as long as the last, still ends before it —
        each iterate is a usable plan, so stopping early is not a failure. A solve that
        ends after the deadline anyway (the first iteration alone was too long, or the
        machine stalled) has status "deadline"; its iterate is still returned, the best
        guess for the next step.
        """
        lbz, ubz, lbg, ubg = bounds
        max_iterations = iterations
        start = time.perf_counter()
        z = np.clip(np.asarray(z, float), lbz, ubz)  # the fixed x_0 and the box hold at the start
        detail, iterations, last, spent = "", 0, 0.0, [0.0, 0.0]

        def result(z, status, detail, iterations):
            return SolverResult(z, status, detail, iterations, time.perf_counter() - start, *spent)

        for iterations in range(1, max_iterations + 1):
            began = time.perf_counter()
            if deadline is not None and iterations > 1 and began + last > deadline:
                iterations -= 1
                detail += f"; deadline: stopped after {iterations} of {max_iterations} iterations"
                break
            Px, q, g, Jx = self._evaluate(z, p)
            linearised = time.perf_counter()
            spent[0] += linearised - began
            if not (np.all(np.isfinite(Px)) and np.all(np.isfinite(q)) and np.all(np.isfinite(Jx))
                    and np.all(np.isfinite(g))):
                return result(z, "non_finite", "non-finite linearisation", iterations)
            limit = None if deadline is None else max(deadline - time.perf_counter(), 1e-6)
            status, step, detail = self._qp.solve(Px, q, Jx, lbg - g, ubg - g, lbz - z, ubz - z, limit)
            spent[1] += time.perf_counter() - linearised
            if status != "ok":
                return result(z, status, detail, iterations)
            if not np.all(np.isfinite(step)):
                return result(z, "non_finite", f"{detail}: non-finite step", iterations)
            z = z + step
            last = time.perf_counter() - began
            if np.max(np.abs(step)) < self.tolerance:
                break
        end = time.perf_counter()
        if deadline is not None and end > deadline:
            return result(z, "deadline", f"{detail}; deadline missed by {1e3 * (end - deadline):.1f} ms", iterations)
        return result(z, "ok", detail, iterations)

    def reset(self) -> None:
        """Forget the QP solver's warm start (a new episode, or after a failure)."""
        self._qp.reset()


class _OSQP:
    """The QP subproblem with OSQP: bounds on z as identity rows under J; set up on first
    use, then only the numeric values are updated (OSQP warm-starts from its last solution)."""

    def __init__(self, P: sparse.csc_matrix, J: sparse.csc_matrix, settings: dict):
        nz = J.shape[1]
        A = sparse.vstack([J, sparse.identity(nz, format="csc")], format="csc")
        A.sort_indices()
        coo = J.tocoo()
        self._J_at = _positions(A, coo.row, coo.col)  # J's values arrive in its CSC order
        self._P, self._A = P.copy(), A
        self._Ax = A.data.copy()  # the identity rows keep their ones
        # adaptive_rho_interval fixed: OSQP can time rho updates by a fraction of its setup
        # time, which would make the iterates depend on the machine's load.
        self._settings = dict(polishing=False, verbose=False, warm_starting=True, adaptive_rho=True,
                              adaptive_rho_interval=50, check_termination=10, **settings)
        self._qp: osqp.OSQP | None = None

    def solve(self, Px, q, Jx, lg, ug, lz, uz, time_limit: float | None):
        time_limit = _NO_TIME_LIMIT if time_limit is None else time_limit
        self._Ax[self._J_at] = Jx
        l, u = np.concatenate([lg, lz]), np.concatenate([ug, uz])
        if self._qp is None:
            self._P.data[:], self._A.data[:] = Px, self._Ax
            self._qp = osqp.OSQP()
            self._qp.setup(self._P, q, self._A, l, u, time_limit=time_limit, **self._settings)
        else:
            self._qp.update(Px=Px, Ax=self._Ax, q=q, l=l, u=u)
            self._qp.update_settings(time_limit=time_limit)
        result = self._qp.solve(raise_error=False)
        info = result.info
        detail = f"OSQP: {info.status}, {info.iter} ADMM iterations"
        if info.status_val not in _OSQP_OK:
            return ("deadline" if info.status_val == _OSQP_TIME else "solver_failed"), None, detail
        return "ok", np.asarray(result.x), detail

    def reset(self) -> None:
        self._qp = None


#: HPIPM treats infinite bounds as this value. The QP is in the step Δz, so no real bound
#: comes near it; measured, 1e8 and above stall the interior point (no convergence in
#: 100 iterations) where 1e4–1e6 converge in about ten.
_HPIPM_INF = 1e4
#: HPIPM's modes: the fast one for every QP, and the one a QP it cannot solve is solved
#: again in (more careful residuals and factorisation, the same iteration limit).
_HPIPM_MODES = ("speed_abs", "robust")


class _HPIPM:
    """The QP subproblem with HPIPM (interior point, Riccati recursion over the stages)
    through CasADi's ``conic``; the stage structure comes from the problem's layout.
    HPIPM takes no time limit: a deadline is checked between SQP iterations."""

    def __init__(self, P: sparse.csc_matrix, J: sparse.csc_matrix, problem: AvoidanceProblem, iterations: int):
        coo = P.tocoo()
        full = sparse.coo_matrix((np.ones(2 * coo.nnz), (np.r_[coo.row, coo.col], np.r_[coo.col, coo.row])),
                                 shape=P.shape).tocsc()
        full.sum_duplicates()
        full.sort_indices()
        self._n_full = full.nnz
        self._upper_at = _positions(full, coo.row, coo.col)
        self._lower_at = _positions(full, coo.col, coo.row)
        self._off = coo.row != coo.col
        self._h_sp = ca.Sparsity(full.shape[0], full.shape[1], full.indptr.tolist(), full.indices.tolist())
        self._a_sp = ca.Sparsity(J.shape[0], J.shape[1], J.indptr.tolist(), J.indices.tolist())
        N = problem.size.horizon
        options = {"N": N, "nx": [6] * (N + 1), "nu": [4] * N + [0], "ng": list(problem.stage_constraints),
                   "error_on_fail": False, "print_time": False, "inf": _HPIPM_INF}
        self._call, self._robust = (NumpyFunction(ca.conic(f"react_mpc_qp_{mode}", "hpipm", {"h": self._h_sp, "a": self._a_sp},
                                                           {**options, "hpipm": {"iter_max": iterations, "mode": mode}}))
                                    for mode in _HPIPM_MODES)
        self._h = np.zeros(self._n_full)

    def solve(self, Px, q, Jx, lg, ug, lz, uz, time_limit: float | None):
        h = self._h
        h[self._upper_at] = Px
        h[self._lower_at[self._off]] = Px[self._off]
        x = self._call(h, q, Jx, lg, ug, lz, uz)[0]  # remaining inputs (x0, multipliers) stay zero
        stats = self._call.stats()
        detail = f"HPIPM: {stats.get('return_status', '?')}, {stats.get('iter_count', '?')} iterations"
        if not stats.get("success", False):
            # The fast mode's iterations stall on some feasible QPs (status 1: the
            # iteration limit; at high speed, emergency braking on curves): the robust
            # mode, the same iteration limit, solves almost all of them (design choice 67).
            x = self._robust(h, q, Jx, lg, ug, lz, uz)[0]
            stats = self._robust.stats()
            detail += f"; robust mode: {stats.get('return_status', '?')}, {stats.get('iter_count', '?')} iterations"
            if not stats.get("success", False):
                return "solver_failed", None, detail
        return "ok", x, detail

    def reset(self) -> None:
        pass


_ipopt_building = threading.Lock()


class IpoptSolver:
    """CasADi ``nlpsol`` + IPOPT on the same NLP, exact Hessian.

    Its work is bounded by ``max_iterations``; with a ``deadline`` configured (seconds per
    step, fixed for the solver's life), IPOPT's own wall-time limit is set to it once, at
    construction, and a call that ends after its absolute deadline reports "deadline".
    The ``nlpsol`` is built once per problem and options and shared (IPOPT keeps nothing
    between calls); each solver calls it through a buffer of its own, so its memory and
    its statistics are its own when solvers are stepped from several threads.
    """

    name = "ipopt"

    def __init__(self, problem: AvoidanceProblem, *, max_iterations: int = 200, tolerance: float = 1e-6,
                 deadline: float | None = None):
        self.problem = problem
        ipopt = {"print_level": 0, "sb": "yes", "max_iter": max_iterations, "tol": tolerance, "mu_strategy": "adaptive"}
        if deadline is not None:
            ipopt["max_wall_time"] = deadline
        key = (max_iterations, tolerance, deadline)
        with _ipopt_building:
            if key not in problem.nlp_solvers:
                problem.nlp_solvers[key] = ca.nlpsol(
                    "react_mpc_ipopt", "ipopt", {"x": problem.z, "p": problem.p, "f": problem.objective, "g": problem.g},
                    {"print_time": False, "ipopt": ipopt})
        self._solver = problem.nlp_solvers[key]
        self._call = NumpyFunction(self._solver)

    def solve(self, z: np.ndarray, p: np.ndarray, bounds, iterations: int = 0,
              deadline: float | None = None) -> SolverResult:
        """IPOPT to convergence (``iterations`` is ignored: IPOPT's own limit applies)."""
        lbz, ubz, lbg, ubg = bounds
        start = time.perf_counter()
        z_out = self._call(np.clip(z, lbz, ubz), p, lbz, ubz, lbg, ubg)[0]  # x0, p, bounds; multipliers from 0
        elapsed = time.perf_counter() - start
        stats = self._call.stats()
        message = str(stats.get("return_status", "unknown"))
        iterations = int(stats.get("iter_count", 0))
        if not np.all(np.isfinite(z_out)):
            status = "non_finite"
        elif message == "Maximum_WallTime_Exceeded" or (deadline is not None and start + elapsed > deadline):
            status = "deadline"
        elif not stats.get("success", False):
            status = "solver_failed"
        else:
            status = "ok"
        return SolverResult(z_out, status, f"IPOPT: {message}", iterations, elapsed, 0.0, elapsed)

    def reset(self) -> None:
        pass


BACKENDS = {"rti": RTISolver, "ipopt": IpoptSolver}
