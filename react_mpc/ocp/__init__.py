"""The optimal-control problem (CasADi) and its solver backends (OSQP real-time iteration, IPOPT)."""

from .problem import AvoidanceProblem, ProblemSize
from .solvers import BACKENDS, IpoptSolver, RTISolver, SolverResult

__all__ = ["AvoidanceProblem", "BACKENDS", "IpoptSolver", "ProblemSize", "RTISolver", "SolverResult"]
