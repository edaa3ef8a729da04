"""The moving object's scenario path: piecewise constant speed and turn rate, heading tangent to the path.

Within a leg the object follows the paper's object model (eq. 9-13) exactly, integrated in closed form:

    x' = s cos(h),  y' = s sin(h),  h' = w      (s speed, w turn rate, both constant over the leg)

which gives an arc of radius s / w, or a straight line when w = 0. After the last leg the object keeps its last
speed and turn rate. :class:`ScheduledPath` is that path as scheduled (nothing stepped, so no drift over time):
what the undisturbed object does, and what the oracle bound and the evaluation judge against.

The world's object is a body, not a rail: :class:`ObjectMotor` is its drive. Every physics substep it asks for
the motion the schedule makes over that substep (forward, sideways and turn, in the object's own frame) from
wherever the body is and however it is turned, and pushes the body towards that velocity with a force and a yaw
torque bounded by the scenario's ``motor_force_n`` and ``motor_torque_nm``. Undisturbed, the body therefore
retraces the schedule (the bounds only show at leg changes); pushed, it resists with at most those bounds, and
once free it goes on at the scheduled speed and turn rate from where it was pushed to, not back to the path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from services.common.config import ObjectDrive, ObjectLeg
from services.common.planar import advance_arc


@dataclass(frozen=True)
class ObjectState:
    x: float
    y: float
    heading: float
    speed: float
    turn_rate: float


class ScheduledPath:
    """The analytic path of the scenario's object, as scheduled: ``state(t)`` for any t >= 0."""

    def __init__(self, pose: tuple[float, float, float], legs: tuple[ObjectLeg, ...]):
        if not legs:
            raise ValueError("an object path needs at least one leg")
        self._legs = legs
        # pose at the start of every leg, so state(t) costs one closed-form step
        self._starts: list[tuple[float, float, float, float]] = []  # (t0, x, y, heading)
        t0, x, y, h = 0.0, *pose
        for leg in legs:
            self._starts.append((t0, x, y, h))
            x, y, h = advance_arc(x, y, h, leg.speed, leg.turn_rate, leg.duration)
            t0 += leg.duration

    def state(self, t: float) -> ObjectState:
        """Pose and velocity at time ``t`` (s since the start); the last leg continues forever."""
        i = self._leg_index(t)
        leg = self._legs[i]
        t0, x, y, h = self._starts[i]
        x, y, h = advance_arc(x, y, h, leg.speed, leg.turn_rate, max(0.0, t - t0))
        return ObjectState(x, y, h, leg.speed, leg.turn_rate)

    def _leg_index(self, t: float) -> int:
        for i in range(len(self._legs) - 1, -1, -1):
            if t >= self._starts[i][0]:
                return i
        return 0

    def body_motion(self, t: float, dt: float) -> tuple[float, float, float]:
        """The schedule's motion over [t, t + dt] in the object's frame at t: (forward m, left m, turn rad).

        Within one leg that is the same arc wherever the leg is (the chord of length s dt sinc(w dt / 2) along
        half the turn); across a leg change it is read off the path's poses at both ends.
        """
        i = self._leg_index(t)
        if i == len(self._legs) - 1 or t + dt <= self._starts[i + 1][0]:
            leg = self._legs[i]
            turn = leg.turn_rate * dt
            half = turn / 2.0
            chord = leg.speed * dt * (math.sin(half) / half if abs(half) > 1e-9 else 1.0)
            return chord * math.cos(half), chord * math.sin(half), turn
        a, b = self.state(t), self.state(t + dt)
        c, s = math.cos(a.heading), math.sin(a.heading)
        dx, dy = b.x - a.x, b.y - a.y
        return c * dx + s * dy, -s * dx + c * dy, b.heading - a.heading


class ObjectMotor:
    """The object's drive (see the module docstring): a velocity servo with a bounded force and yaw torque.

    Each substep it sets the body's planar velocity and yaw rate to the schedule's over the substep, in one
    step (the gain is mass / dt and inertia / dt) unless that takes more than the bounds, which clip it: the
    force's magnitude to ``drive.force`` (in any direction of the floor plane), the torque to ``drive.torque``.
    """

    def __init__(self, path: ScheduledPath, drive: ObjectDrive, inertia_z: float):
        self.path, self.drive, self.inertia_z = path, drive, inertia_z

    def wrench(self, t: float, dt: float, heading: float, vx: float, vy: float, wz: float):
        """(fx, fy, torque_z) in the world frame for the substep [t, t + dt], from the body's heading and its
        velocity (vx, vy) and yaw rate wz now."""
        forward, left, turn = self.path.body_motion(t, dt)
        c, s = math.cos(heading), math.sin(heading)
        gain = self.drive.mass / (dt * dt)  # from displacement error to force: mass * (velocity error) / dt
        fx = gain * (c * forward - s * left - vx * dt)
        fy = gain * (s * forward + c * left - vy * dt)
        norm = math.hypot(fx, fy)
        if norm > self.drive.force:
            fx, fy = fx * self.drive.force / norm, fy * self.drive.force / norm
        tz = self.inertia_z * (turn / dt - wz) / dt
        tz = max(-self.drive.torque, min(self.drive.torque, tz))
        return fx, fy, tz
