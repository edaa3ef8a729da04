"""Planners: robot state and object forecast in, wheel command and plan out (pure; see types.py)."""

from services.common.geometry import RobotLimits

from .registry import PLANNERS, make_planner
from .types import PlanCommand, Planner, RobotSnapshot, TargetForecast

__all__ = ["PLANNERS", "PlanCommand", "Planner", "RobotLimits", "RobotSnapshot", "TargetForecast", "make_planner"]
