"""The planners by name (``--planner``)."""

from __future__ import annotations

from services.common.geometry import RobotGeometry, RobotLimits
from services.planner.guided.baselines import ProportionalNavigationPlanner, PursuitPlanner
from services.planner.guided.paper import PaperPlanner
from services.planner.intercept.planner import InterceptPlanner
from services.planner.moving.planner import MovingPlanner

from .types import Planner

PLANNERS = {
    "paper": PaperPlanner,
    "pursuit": PursuitPlanner,
    "pn": ProportionalNavigationPlanner,
    "intercept": InterceptPlanner,
    "moving": MovingPlanner,
}


def make_planner(name: str, limits: RobotLimits, geometry: RobotGeometry) -> Planner:
    """A fresh planner of the given name; ValueError naming it (and the known ones) if there is none."""
    try:
        cls = PLANNERS[name]
    except KeyError:
        raise ValueError(f"unknown planner {name!r}; known planners: {', '.join(sorted(PLANNERS))}") from None
    return cls(limits, geometry)
