"""The optimal-control problem (CasADi) and its solver backends (real-time SQP with HPIPM or OSQP, IPOPT)."""

from .problem import AvoidanceProblem, ProblemSize
from .solvers import BACKENDS, IpoptSolver, RTISolver, SolverResult

__all__ = ["AvoidanceProblem", "BACKENDS", "IpoptSolver", "ProblemSize", "RTISolver", "SolverResult"]
