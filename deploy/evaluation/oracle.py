"""The oracle lower bound on the capture time (docs/architecture.md, "Judging a capture").

With wheel speed limit v_w = v_max, wheel acceleration a_w = a_max, half-track b and the robot's start speed
v0, the wheel distance any controller can cover by time T is

    S(T) = integral_0^T min(v_w, v0 + a_w s) ds,

and since |v| + b |omega| = max(|v_r|, |v_l|), the axle's travel plus b times its turning never exceeds it.
Capturing at T needs the axle within r (the farthest the open gripper reaches, geometry.reach_max) of the
capture point c(T), 5 cm ahead of the object on its true path, and, only for a capture test that asks for it,
the heading turned to within ``heading_allowance`` of a right angle to the object's motion. So no controller
captures before

    T_LB = inf { T : max(0, |c(T) - p0| - r) + b dpsi(T) <= S(T) },

dpsi(T) = max(0, min over both right-angle headings |psi(T) - theta0| - heading_allowance).

Admissibility choices (the bound must stay below any real capture time, time_ratio >= 1):
- v0 is the faster wheel's speed at the start (the robot's speed when it starts without turning).
- Both right-angle headings count (the nearer wins), whatever side the planner would pick.
- ARM_HEADING_ALLOWANCE = pi: no heading term. The capture service's test (services/capture/grasp.py,
  ``graspable``) asks the fingers to point against the object's motion *relative to the robot*, and that
  relative motion includes the robot's own velocity and turning; tail captures (object moving away, e.g.
  robot (0, 0, 0) at rest, object at (0.9, 0) moving along +x at 0.08 m/s: captured at 4.75 s), head-on
  captures and crossings are all graspable, so no end heading is excluded and no turn may be charged
  (the former 45 deg allowance gave 5.64 s on that case, above a real capture). ``heading_allowance < pi`` is
  kept for a capture test that does demand a right-angle base heading within that allowance.
- A still object (slower than forecast.STILL_SPEED) will not run into the gripper, so it is its own
  capture point; 5 cm ahead of it would let the bound exceed a capture with the grasp point on the object.
- Between truth samples the crossing is interpolated linearly; S is convex, so its chord lies above it and
  the interpolated crossing is never later than the true one.
"""

from __future__ import annotations

import numpy as np

from services.common.geometry import RobotGeometry, RobotLimits
from services.common.planar import wrap
from services.planner.stages.capture_pose import capture_point, right_angle_headings

ARM_HEADING_ALLOWANCE = np.pi  # no heading term: every end heading admits a graspable state (module doc)


def wheel_distance(t, v0: float, limits: RobotLimits):
    """S(T): the most wheel distance the faster wheel can cover in time t from speed v0."""
    t = np.asarray(t, dtype=float)
    v_w, a_w = limits.v_max, limits.a_max
    v0 = min(max(v0, 0.0), v_w)
    t_ramp = (v_w - v0) / a_w
    ramp = v0 * t + 0.5 * a_w * t**2
    cruise = v0 * t_ramp + 0.5 * a_w * t_ramp**2 + v_w * (t - t_ramp)
    return np.where(t <= t_ramp, ramp, cruise)


def needed_distance(truth_t, truth_xy, truth_heading, robot_pose0, limits: RobotLimits, geometry: RobotGeometry,
                    heading_allowance: float = ARM_HEADING_ALLOWANCE) -> np.ndarray:  # fmt: skip
    """max(0, |c(T) - p0| - r) + b dpsi(T) at each truth sample."""
    x0, y0, th0 = robot_pose0
    c = capture_point(truth_xy, truth_heading, _speeds(truth_t, truth_xy))
    reach = np.maximum(np.hypot(c[:, 0] - x0, c[:, 1] - y0) - geometry.reach_max, 0.0)
    psi_a, psi_b = right_angle_headings(truth_heading)
    turn = np.minimum(np.abs(wrap(psi_a - th0)), np.abs(wrap(psi_b - th0)))
    dpsi = np.maximum(turn - heading_allowance, 0.0)
    return reach + limits.half_track * dpsi


def lower_bound(truth_t, truth_xy, truth_heading, robot_pose0, v0: float, limits: RobotLimits,
                geometry: RobotGeometry, heading_allowance: float = ARM_HEADING_ALLOWANCE) -> float | None:  # fmt: skip
    """T_LB in seconds after truth_t[0], or None if the condition never holds within the truth horizon."""
    t = np.asarray(truth_t, dtype=float) - float(truth_t[0])
    xy = np.asarray(truth_xy, dtype=float).reshape(-1, 2)
    gap = needed_distance(t, xy, np.asarray(truth_heading, dtype=float), robot_pose0, limits, geometry,
                          heading_allowance) - wheel_distance(t, v0, limits)  # fmt: skip
    hit = np.flatnonzero(gap <= 0.0)
    if len(hit) == 0:
        return None
    k = int(hit[0])
    if k == 0:
        return 0.0
    # linear crossing between the last sample short of it and the first one past it
    return float(t[k - 1] + (t[k] - t[k - 1]) * gap[k - 1] / (gap[k - 1] - gap[k]))


def _speeds(t: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """The object's speed at each sample, from the truth path itself."""
    if len(xy) < 2:
        return np.zeros(len(xy))
    return np.hypot(*np.gradient(xy, axis=0).T) / np.maximum(np.gradient(t), 1e-9)
