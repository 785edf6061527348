"""Vehicle models for the planner and the simulator."""

from .bicycle import STATES, CONTROLS, KinematicBicycle
from .limits import grip_usage, limit_controls, rate_exceeded
from .plant import Plant

__all__ = ["CONTROLS", "KinematicBicycle", "Plant", "STATES", "grip_usage", "limit_controls", "rate_exceeded"]
