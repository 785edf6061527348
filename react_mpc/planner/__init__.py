"""The risk-aware avoidance planner: prediction, level → constraint mode, solve, fallback."""

from .config import (CONTROLLER_GROUPS, MODES, ControllerParameters, CurveParameters, FollowingParameters,
                     LevelParameters, ModeParameters, PassingParameters, SizeParameters, SolverParameters,
                     StandstillParameters, controller_from_table, controller_parameters)
from .modes import ConstraintMode, select_mode
from .plan import Plan
from .planner import Planner
from .prediction import predict
from .supervisor import Decision, State, Supervisor

__all__ = ["CONTROLLER_GROUPS", "ConstraintMode", "ControllerParameters", "CurveParameters", "Decision",
           "FollowingParameters",
           "LevelParameters", "MODES", "ModeParameters", "PassingParameters", "Plan", "Planner", "SizeParameters",
           "SolverParameters", "StandstillParameters", "State", "Supervisor", "controller_from_table",
           "controller_parameters", "predict", "select_mode"]
