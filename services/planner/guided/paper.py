"""The ``paper`` planner: section 4 of the paper, re-planned every call.

Our reading of the vague passages:
- 4.1 Initial-condition dependence: the object counts as "in the robot's heading" when the heading error to
  the direction of the velocity vector below is within STRAIGHT_TOL; then the robot goes straight. Otherwise a
  (nearly) standing robot rotates on the spot towards it first; a moving one curves (4.3.1). Facing more than
  90 deg away it stops and rotates (a curve at the paper's curvature would take it far off first).
- 4.3.1 Curve: the speed held constant at its value when the curve began (at most what the wheels allow at
  the maximum curvature), curvature the maximum gamma_max = 0.025 /cm of the paper's experiment (eq. 30),
  turn rate omega = gamma v (eq. 29: d theta = gamma dS), heading steered towards the object's predicted next
  position (eq. 31).
- 4.3.2 Straight: the velocity triangle of Fig. 3-4. b is the object's velocity from its predicted next
  position (NEXT_DT ahead). a is the range rate: the speed at which the object should come at the robot
  along the line of sight. With the object's relative velocity along that line, the robot's velocity is
  V = b - a (vectors) and eq. 32 gives its size, theta the angle between a (object towards robot) and b.
  Measured, a would be zero for a robot at rest and a still object and V = 0 forever; we take the shortest
  time reading of 4.2 instead: the largest a with V <= v_max, braked near the object so that the range
  closes without overshoot. The robot heads along V, which points at where the object will be at
  t1 = range / a: "the velocity V in which the present robot must move in the direction of time t1 of the
  predicted object" (the intercept point of the plan).
- 4.3.3 Capture: guidance.capture_stage (shared with the baselines).
"""

from __future__ import annotations

import numpy as np

from services.common.forecast import ObjectPath
from services.common.planar import wrap
from services.planner.stages.approach import turn_rate_to
from services.planner.types import RobotSnapshot

from .guidance import NEXT_DT, GuidancePlanner

STRAIGHT_TOL = np.radians(10.0)  # 4.1: the object is "in the heading" within this
STANDING = 0.03  # m/s: slower than this the robot rotates on the spot rather than curving
GAMMA_MAX = 2.5  # 1/m: the paper's curvature rate 0.025 /cm (section 5)
HEADING_GAIN = 1.5  # 1/s: small heading corrections on the straight


def velocity_vector(a: float, b: float, theta: float) -> float:
    """Eq. 32, the second cosine law: V^2 = a^2 + b^2 - 2 a b cos(theta)."""
    return float(np.sqrt(max(a * a + b * b - 2.0 * a * b * np.cos(theta), 0.0)))


def closing_speed(b: float, theta: float, v: float) -> float | None:
    """The a for which eq. 32 gives V = v (the larger root), None if the object is too fast sideways."""
    disc = v * v - (b * np.sin(theta)) ** 2
    if disc < 0.0:
        return None
    return float(b * np.cos(theta) + np.sqrt(disc))


def curve_rate(speed: float, curvature: float) -> float:
    """Eq. 29 per unit time: d theta / dt = gamma dS / dt = gamma v."""
    return speed * curvature


class PaperPlanner(GuidancePlanner):
    """Paper section 4 (see module doc)."""

    def __init__(self, limits, geometry):
        super().__init__(limits, geometry)
        self._curve_speed: float | None = None

    def target_lost(self) -> None:
        super().target_lost()
        self._curve_speed = None

    def guide(self, now: float, dt: float, robot: RobotSnapshot, path: ObjectPath):
        tri = self.triangle(now, robot, path)
        error = float(wrap(tri["heading"] - robot.heading))
        info = {"intercept_xy": tri["intercept"], "intercept_t": tri["t1"], "heading_target": tri["heading"]}
        if abs(error) <= STRAIGHT_TOL:
            self._curve_speed = None
            v, omega = tri["V"], HEADING_GAIN * error
            return "straight", v, omega, {**info, "speed": tri["V"]}
        if abs(robot.v) >= STANDING and abs(error) <= np.pi / 2:
            if self._curve_speed is None:  # constant speed on the curve: the one it began with
                self._curve_speed = min(abs(robot.v), self.limits.v_max / (1 + self.limits.half_track * GAMMA_MAX))
            v = self._curve_speed
            omega = float(np.copysign(curve_rate(v, GAMMA_MAX), error))
            return "curve", v, omega, {**info, "speed": v}
        self._curve_speed = None
        return "rotate", 0.0, turn_rate_to(error, self.limits), {**info, "speed": 0.0}

    def triangle(self, now: float, robot: RobotSnapshot, path: ObjectPath) -> dict:
        """The velocity triangle of Fig. 3-4 (eq. 32): a, b, theta, V, the heading of V, t1, intercept point."""
        obj = path.xy[0]
        b_vec = path.velocity(now, NEXT_DT)
        b = float(np.hypot(*b_vec))
        los = obj - np.array([robot.x, robot.y])
        rng = float(np.hypot(*los))
        u = los / max(rng, 1e-9)
        theta = float(np.arccos(np.clip(-u @ b_vec / b, -1.0, 1.0))) if b > 1e-9 else 0.0
        a = closing_speed(b, theta, self.limits.v_max)
        if a is None or a <= 1e-6:  # no triangle closes within v_max: head at the next position
            nxt = path.at(now + NEXT_DT)[0]
            d = nxt - np.array([robot.x, robot.y])
            return {"a": 0.0, "b": b, "theta": theta, "V": self.limits.v_max, "t1": now + NEXT_DT,
                    "heading": float(np.arctan2(d[1], d[0])), "intercept": nxt}  # fmt: skip
        # shortest time (4.2), but able to brake before the range is closed (the capture stage takes over)
        room = max(rng - self.geometry.reach_max, 0.0)
        a = min(a, float(np.sqrt(2.0 * self.limits.a_max * room)) + 1e-3)
        v_vec = b_vec + a * u
        t1 = rng / a
        return {"a": a, "b": b, "theta": theta, "V": velocity_vector(a, b, theta), "t1": now + t1,
                "heading": float(np.arctan2(v_vec[1], v_vec[0])), "intercept": obj + b_vec * t1}  # fmt: skip
