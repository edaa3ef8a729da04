"""The moving object's scenario path: piecewise constant speed and turn rate, heading tangent to the path.

Within a leg the object follows the paper's object model (eq. 9-13) exactly, integrated in closed form:

    x' = s cos(h),  y' = s sin(h),  h' = w      (s speed, w turn rate, both constant over the leg)

which gives an arc of radius s / w, or a straight line when w = 0. After the last leg the object keeps its last
speed and turn rate. The world samples this path; nothing here is stepped, so there is no drift over time.
"""

from __future__ import annotations

from dataclasses import dataclass

from services.common.config import ObjectLeg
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
