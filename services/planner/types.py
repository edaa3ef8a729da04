"""The planners' inputs and outputs: plain numbers, SI units, world frame x east, y north, angles from +x (rad)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Protocol

from services.common.forecast import TargetForecast
from services.common.robot_path import RobotPath

Mode = Literal["search", "rotate", "curve", "straight", "capture"]


@dataclass(frozen=True)
class RobotSnapshot:
    """Measured pose of the axle midpoint and its current linear / angular speed (eq. 1-2)."""

    x: float
    y: float
    heading: float
    v: float
    omega: float


@dataclass(frozen=True)
class PlanCommand:
    """One planner output: wheel speeds (eq. 5) and what the plan is, for the Plan message and the plots.

    ``speed`` is the cosine-law speed V of eq. 32 for the paper planner's straight segments, else the
    commanded speed |v|; ``curvature`` is omega / v (0 for a turn on the spot); ``intercept_*`` the planned
    meeting point and time, ``heading_target`` the heading the plan steers to (both may be None); ``path`` the
    robot's path the planner plans from now (services/common/robot_path.py), None where it plans none.
    """

    mode: Mode
    wheel_left: float
    wheel_right: float
    v: float
    omega: float
    intercept_xy: tuple[float, float] | None
    intercept_t: float | None
    speed: float
    curvature: float
    heading_target: float | None
    path: RobotPath | None = None


class Planner(Protocol):
    def plan(self, now: float, dt: float, robot: RobotSnapshot, target: TargetForecast | None) -> PlanCommand: ...
