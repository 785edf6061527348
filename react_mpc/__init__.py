"""react-mpc: REACT runtime collision-risk assessment and risk-aware MPC avoidance planning."""

from .planner import ControllerParameters, Plan, Planner, controller_parameters
from .params import (FieldParameters, GridParameters, NormalisationParameters, RiskParameters, VehicleParameters,
                     WarningParameters, risk_parameters, vehicle_parameters)
from .risk import Assessment, assess
from .scene import EgoState, Lane, Participant, Road

__all__ = [
    "Assessment",
    "ControllerParameters",
    "EgoState",
    "FieldParameters",
    "GridParameters",
    "Lane",
    "NormalisationParameters",
    "Participant",
    "Plan",
    "Planner",
    "RiskParameters",
    "Road",
    "VehicleParameters",
    "WarningParameters",
    "assess",
    "controller_parameters",
    "risk_parameters",
    "vehicle_parameters",
]
__version__ = "0.1.0"
