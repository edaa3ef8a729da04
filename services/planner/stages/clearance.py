"""How far the robot's base keeps from the object: the base body is a box centred on the axle midpoint.

The arm and gripper in front are not part of it: the object passes under the links into the fingers.
"""

from __future__ import annotations

import numpy as np

from services.common.geometry import RobotGeometry
from services.common.planar import advance_arc
from services.common.wheels import limit
from services.planner.types import RobotSnapshot

from .approach import approach_speed

MIN_CLEARANCE = 0.05  # m, the gap the planners keep between the base and the object (brief: ~5 cm)


GUARD_HORIZON, GUARD_STEP = 2.0, 0.1  # s: how far ahead the guard looks, and how finely


def guard(v: float, omega: float, robot, limits, geometry: RobotGeometry, object_xy_at,
          stop_after: float = np.inf, horizon: float = GUARD_HORIZON) -> tuple[float, float]:  # fmt: skip
    """Replace a wish that would carry the base into the object within ``horizon`` (GUARD_HORIZON, or less
    where the wish ends sooner: the moving planner's at its plan's meeting, where the gripper takes the object).

    ``object_xy_at(times)`` gives the object's predicted positions (times relative to now). Each candidate
    wish (the wish, turning on the spot, standing still, then getting out of the way ahead or back) is held for
    the horizon and driven through the limiter step by step, so the check sees the motion the robot really
    makes, braking included. ``stop_after`` is how far the wish itself means to go (the final approach stops
    on the path, e_n ahead): its speed then follows the approach's braking law over the distance left, so a
    robot that will stop 12 cm short of the object is not judged as if it drove on into it.
    The first that keeps MIN_CLEARANCE (or, already closer, gets no closer) wins; if
    none does, the one that keeps the largest gap (an object may run into a robot that stands).
    Used by the planners whose laws do not look where the base goes, and by the intercept planner as a
    backstop against a forecast that changed under its plan.
    """
    times = np.arange(GUARD_STEP, max(horizon, GUARD_STEP) + 1e-9, GUARD_STEP)
    obj = object_xy_at(times)
    # out of reach of each other within the horizon (both at most v_max): nothing to check
    far = np.hypot(*(obj - [robot.x, robot.y]).T).min() - limits.v_max * times[-1] - np.hypot(*geometry.base_half)
    if far > MIN_CLEARANCE + geometry.object_radius:
        return v, omega
    need = min(MIN_CLEARANCE, float(geometry.base_gap(robot.x, robot.y, robot.heading, obj[0])))
    best, best_gap = (0.0, 0.0), -np.inf
    wishes = ((v, omega), (0.0, omega), (0.0, 0.0), (limits.v_max, 0.0), (-limits.v_max, 0.0))
    for k, wish in enumerate(wishes):
        gap = _min_gap_under(wish, robot, limits, geometry, obj, stop_after if k == 0 else np.inf)
        if gap >= need:
            return wish
        if gap > best_gap:
            best, best_gap = wish, gap
    return best


def _min_gap_under(wish, robot: RobotSnapshot, limits, geometry: RobotGeometry, obj, stop_after=np.inf) -> float:
    """Smallest gap to the object positions ``obj`` (one per GUARD_STEP) with ``wish`` held through the limiter
    (its speed capped by the braking law over what is left of ``stop_after``)."""
    x, y, h, v, w = robot.x, robot.y, robot.heading, robot.v, robot.omega
    gaps, left = [], stop_after
    for k in range(len(obj)):
        want = wish[0] if np.isinf(left) else float(np.clip(approach_speed(left, limits), -abs(wish[0]), abs(wish[0])))
        v, w = limit(want, wish[1], v, w, limits, GUARD_STEP)
        x, y, h = advance_arc(x, y, h, v, w, GUARD_STEP)
        left -= v * GUARD_STEP
        gaps.append(float(geometry.base_gap(x, y, h, obj[k])))
    return min(gaps)
