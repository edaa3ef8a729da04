"""The planners by name (``--planner``)."""

from __future__ import annotations

from sim.robot_geometry import RobotGeometry

from .baselines import ProportionalNavigationPlanner, PursuitPlanner
from .intercept import InterceptPlanner
from .paper import PaperPlanner
from .types import Planner, RobotLimits

PLANNERS = {
    "paper": PaperPlanner,
    "pursuit": PursuitPlanner,
    "pn": ProportionalNavigationPlanner,
    "intercept": InterceptPlanner,
}


def make_planner(name: str, limits: RobotLimits, geometry: RobotGeometry) -> Planner:
    """A fresh planner of the given name; ValueError naming it (and the known ones) if there is none."""
    try:
        cls = PLANNERS[name]
    except KeyError:
        raise ValueError(f"unknown planner {name!r}; known planners: {', '.join(sorted(PLANNERS))}") from None
    return cls(limits, geometry)
