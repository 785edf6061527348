"""Closed-loop simulation: scenario files, scripted participants, controllers, metrics."""

from .controllers import ACCController, Action, CruiseController, HumanDriver, MirrorDriver, ReactController
from .metrics import metrics
from .scenario import Scenario, ScenarioError, list_scenarios, load_scenario
from .simulator import Log, Run, simulate

__all__ = ["ACCController", "Action", "CruiseController", "HumanDriver", "Log", "MirrorDriver", "ReactController", "Run",
           "Scenario",
           "ScenarioError", "list_scenarios", "load_scenario", "metrics", "simulate"]
