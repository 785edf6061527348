"""react-mpc: REACT runtime collision-risk assessment and risk-aware MPC avoidance planning."""

from .planner import ControllerParameters, Plan, Planner, controller_parameters
from .params import RiskParameters, VehicleParameters, risk_parameters, vehicle_parameters
from .risk import Assessment, assess
from .scene import EgoState, Lane, Participant, Road

__all__ = [
    "Assessment",
    "ControllerParameters",
    "EgoState",
    "Lane",
    "Participant",
    "Plan",
    "Planner",
    "RiskParameters",
    "Road",
    "VehicleParameters",
    "assess",
    "controller_parameters",
    "risk_parameters",
    "vehicle_parameters",
]
__version__ = "0.1.0"
