"""The final right-angle approach of paper 4.3.3, shared by every planner (mode "capture").

With the robot facing the object's path at a right angle, only two errors matter: how far the grasp point
still has to go along the heading to reach the path (e_n, nulled with the linear speed) and the heading error
to the right angle (nulled with the turn rate). Where along the path the grasp point lands is free: the object
runs into it anyway, as long as it gets there first. Where the grasp point must reach one point (a still object,
which does not come to the gripper, or a point held on a tightly curving path) the robot instead keeps its
heading ray on that point (``aim``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.common.forecast import ObjectPath
from services.common.geometry import RobotLimits
from services.common.planar import unit, wrap
from services.planner.intercept.profile import segment_time
from services.planner.types import RobotSnapshot

HEADING_GAIN = 2.5  # 1/s, heading error -> turn rate
SETTLE_TIME = 0.3  # s, e_n / SETTLE_TIME near the goal: a proportional end instead of bang-bang chatter
BRAKE_SHARE = 0.8  # of a_max used to plan the stop, so the limiter's discrete steps still stop in time


@dataclass(frozen=True)
class ApproachTarget:
    """Where the grasp point goes: onto the line through ``point`` normal to u(psi), ``e_n`` ahead."""

    point: np.ndarray
    psi: float
    e_n: float
    t_arrive: float  # when the object is expected at ``point``
    aim: bool = False  # steer the heading ray through ``point`` (a fixed point to hit) rather than to psi


def forward_distance(grasp: np.ndarray, heading: float, point: np.ndarray, psi: float) -> float:
    """Distance along the robot's heading from the grasp point to the line through point normal to u(psi)."""
    cos = float(np.cos(heading - psi))
    if cos < 0.3:
        return 0.0  # facing too far off the path: turn first, do not drive
    return float(np.dot(point - grasp, unit(psi))) / cos


def ray_crossings(grasp: np.ndarray, heading: float, path: ObjectPath, e_min: float, e_max: float):
    """Crossings of the heading ray from the grasp point with the future path, in the object's time order.

    Each is (point, time, object heading there, forward distance e_n), with e_min <= e_n <= e_max.
    """
    rel = path.xy - grasp
    u = unit(heading)
    f = rel @ u
    lat = rel[:, 1] * u[0] - rel[:, 0] * u[1]
    k = np.flatnonzero((np.sign(lat[:-1]) * np.sign(lat[1:]) <= 0) & (lat[:-1] != lat[1:]))
    s = lat[k] / (lat[k] - lat[k + 1])
    f_x = f[k] + s * (f[k + 1] - f[k])
    out = []
    for i, si, fi in zip(k, s, f_x):
        if e_min <= fi <= e_max:
            point = path.xy[i] + si * (path.xy[i + 1] - path.xy[i])
            when = path.t[i] + si * (path.t[i + 1] - path.t[i])
            h = path.heading[i] + si * (path.heading[i + 1] - path.heading[i])
            out.append((point, float(when), float(h), float(fi)))
    return out


def nearest_right_angle(object_heading: float, heading: float) -> float:
    """Of the two right-angle headings, the one closer to the robot's heading."""
    a, b = wrap(object_heading - np.pi / 2), wrap(object_heading + np.pi / 2)
    return float(a if abs(wrap(a - heading)) <= abs(wrap(b - heading)) else b)


def time_to_cover(distance: float, v0: float, limits: RobotLimits) -> float:
    """Shortest time to move ``distance`` straight ahead from speed v0 and stop there."""
    v0 = min(max(v0, 0.0), limits.v_max)
    d = abs(distance)
    return float(segment_time(d, v0, 0.0, limits.v_max, limits.a_max)) if d > 1e-9 else 0.0


def approach_speed(e_n: float, limits: RobotLimits) -> float:
    """Linear speed that closes e_n and stops on it: braking curve far out, proportional near zero."""
    mag = min(limits.v_max, np.sqrt(2.0 * BRAKE_SHARE * limits.a_max * abs(e_n)), abs(e_n) / SETTLE_TIME)
    return float(np.copysign(mag, e_n))


def approach_goal(robot: RobotSnapshot, target: ApproachTarget, grasp_offset: float) -> tuple[float, float]:
    """(heading goal, e_n) of the final approach: the distance still to drive along the heading, and where to."""
    if not target.aim:
        return target.psi, target.e_n
    d = target.point - np.array([robot.x, robot.y])
    return float(np.arctan2(d[1], d[0])), float(np.hypot(*d)) - grasp_offset


def approach_command(robot: RobotSnapshot, target: ApproachTarget, limits: RobotLimits, grasp_offset: float):
    """(v, omega, heading goal, e_n) of the final approach; the caller limits it (and guards it with e_n)."""
    goal, e_n = approach_goal(robot, target, grasp_offset)
    return approach_speed(e_n, limits), turn_rate_to(goal - robot.heading, limits), goal, e_n


def turn_braking(limits: RobotLimits) -> float:
    """Angular deceleration (rad/s^2) the planners count on: the wheels' a_max on the lever b, with margin."""
    return BRAKE_SHARE * limits.a_max / limits.half_track


def turn_rate_to(error: float, limits: RobotLimits) -> float:
    """Turn rate that closes a heading error and stops on it: proportional near it, braking curve further out."""
    e = float(wrap(error))
    return float(np.copysign(min(HEADING_GAIN * abs(e), np.sqrt(2.0 * turn_braking(limits) * abs(e))), e))


def heading_when_stopped(robot: RobotSnapshot, limits: RobotLimits) -> float:
    """Where the heading ends if the current turn is braked now."""
    return robot.heading + robot.omega * abs(robot.omega) / (2.0 * turn_braking(limits))
