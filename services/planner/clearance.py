"""How far the robot's base keeps from the object: the base body is a box centred on the axle midpoint.

The arm and gripper in front are not part of it: the object passes under the links into the fingers.
"""

from __future__ import annotations

import numpy as np

from .approach import approach_speed
from .limits import limit
from .planar import advance_arc
from .types import RobotSnapshot

BASE_HALF = (0.17, 0.11)  # m, half length / half width of the 0.34 x 0.22 base
OBJECT_RADIUS = 0.03 * np.sqrt(2.0)  # m, the 6 cm cube seen as the disc around it, whatever its yaw
MIN_CLEARANCE = 0.05  # m, the gap the planners keep between the base and the object (brief: ~5 cm)


def base_gap(x, y, heading, obj_xy) -> np.ndarray:
    """Gap between the base box and the object's disc (negative: overlap); broadcasts over poses and points."""
    dx = np.asarray(obj_xy)[..., 0] - x
    dy = np.asarray(obj_xy)[..., 1] - y
    c, s = np.cos(heading), np.sin(heading)
    fx, fy = np.abs(c * dx + s * dy), np.abs(-s * dx + c * dy)
    ex, ey = np.maximum(fx - BASE_HALF[0], 0.0), np.maximum(fy - BASE_HALF[1], 0.0)
    return np.hypot(ex, ey) - OBJECT_RADIUS


GUARD_HORIZON, GUARD_STEP = 2.0, 0.1  # s: how far ahead the guard looks, and how finely


def guard(v: float, omega: float, robot, limits, object_xy_at, stop_after: float = np.inf) -> tuple[float, float]:
    """Replace a wish that would carry the base into the object within GUARD_HORIZON.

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
    times = np.arange(GUARD_STEP, GUARD_HORIZON + 1e-9, GUARD_STEP)
    obj = object_xy_at(times)
    # out of reach of each other within the horizon (both at most v_max): nothing to check
    far = np.hypot(*(obj - [robot.x, robot.y]).T).min() - limits.v_max * GUARD_HORIZON - np.hypot(*BASE_HALF)
    if far > MIN_CLEARANCE + OBJECT_RADIUS:
        return v, omega
    need = min(MIN_CLEARANCE, float(base_gap(robot.x, robot.y, robot.heading, obj[0])))
    best, best_gap = (0.0, 0.0), -np.inf
    wishes = ((v, omega), (0.0, omega), (0.0, 0.0), (limits.v_max, 0.0), (-limits.v_max, 0.0))
    for k, wish in enumerate(wishes):
        gap = _min_gap_under(wish, robot, limits, obj, stop_after if k == 0 else np.inf)
        if gap >= need:
            return wish
        if gap > best_gap:
            best, best_gap = wish, gap
    return best


def _min_gap_under(wish, robot: RobotSnapshot, limits, obj, stop_after: float = np.inf) -> float:
    """Smallest gap to the object positions ``obj`` (one per GUARD_STEP) with ``wish`` held through the limiter
    (its speed capped by the braking law over what is left of ``stop_after``)."""
    x, y, h, v, w = robot.x, robot.y, robot.heading, robot.v, robot.omega
    gaps, left = [], stop_after
    for k in range(len(obj)):
        want = wish[0] if np.isinf(left) else float(np.clip(approach_speed(left, limits), -abs(wish[0]), abs(wish[0])))
        v, w = limit(want, wish[1], RobotSnapshot(x=x, y=y, heading=h, v=v, omega=w), limits, GUARD_STEP)
        x, y, h = advance_arc(x, y, h, v, w, GUARD_STEP)
        left -= v * GUARD_STEP
        gaps.append(float(base_gap(x, y, h, obj[k])))
    return min(gaps)
