"""The classic baselines: pure pursuit and proportional navigation (both end with the paper's capture stage)."""

from __future__ import annotations

import numpy as np

from services.common.forecast import ObjectPath
from services.common.planar import wrap
from services.planner.stages.approach import turn_rate_to
from services.planner.types import RobotSnapshot

from .guidance import GuidancePlanner, motion_mode

ALIGN = np.radians(60.0)  # further off than this, turn towards the object before driving


def _bearing(robot: RobotSnapshot, xy: np.ndarray) -> float:
    return float(np.arctan2(xy[1] - robot.y, xy[0] - robot.x))


class PursuitPlanner(GuidancePlanner):
    """Head at the object's current estimate, full speed when facing it, slowing with the bearing error."""

    def guide(self, now: float, dt: float, robot: RobotSnapshot, path: ObjectPath):
        obj = path.xy[0]
        goal = _bearing(robot, obj)
        error = float(wrap(goal - robot.heading))
        v = self.limits.v_max * max(0.0, np.cos(error)) if abs(error) < ALIGN else 0.0
        omega = turn_rate_to(error, self.limits)
        return motion_mode(v, omega), v, omega, {"intercept_xy": obj, "intercept_t": now, "heading_target": goal}


class ProportionalNavigationPlanner(GuidancePlanner):
    """Proportional navigation: turn rate N times the line-of-sight rate, N = 4 (the usual 3 to 5), at full
    speed; facing more than ALIGN away from the object it first turns towards it (PN needs a closing start)."""

    N = 4.0

    def guide(self, now: float, dt: float, robot: RobotSnapshot, path: ObjectPath):
        obj = path.xy[0]
        v_obj = path.velocity(now, 0.1)
        r = obj - np.array([robot.x, robot.y])
        v_rel = v_obj - robot.v * np.array([np.cos(robot.heading), np.sin(robot.heading)])
        los_rate = float((r[0] * v_rel[1] - r[1] * v_rel[0]) / max(float(r @ r), 1e-6))
        los = _bearing(robot, obj)
        error = float(wrap(los - robot.heading))
        if abs(error) > ALIGN:
            v, omega = 0.0, turn_rate_to(error, self.limits)
        else:
            v, omega = self.limits.v_max, self.N * los_rate
        return motion_mode(v, omega), v, omega, {"intercept_xy": obj, "intercept_t": now, "heading_target": los}
