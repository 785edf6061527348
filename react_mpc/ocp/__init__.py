"""The optimal-control problem (CasADi) and its solver backends (real-time SQP with HPIPM or OSQP, IPOPT)."""

from .instance import ConstraintMode, CostWeights, Instance, StepScene, instantiate
from .problem import AvoidanceProblem, ProblemSize
from .solvers import BACKENDS, IpoptSolver, RTISolver, SolverResult
from .verification import Tolerances, verified

__all__ = ["AvoidanceProblem", "BACKENDS", "ConstraintMode", "CostWeights", "Instance", "IpoptSolver", "ProblemSize",
           "RTISolver", "SolverResult", "StepScene", "Tolerances", "instantiate", "verified"]
