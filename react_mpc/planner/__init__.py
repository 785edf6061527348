"""The risk-aware avoidance planner: prediction, level → constraint mode, solve, fallback."""

from .config import MODES, ControllerParameters, ModeParameters, controller_parameters
from .modes import ConstraintMode, select_mode
from .plan import Plan
from .planner import Planner
from .prediction import predict

__all__ = ["ConstraintMode", "ControllerParameters", "MODES", "ModeParameters", "Plan", "Planner",
           "controller_parameters", "predict", "select_mode"]
