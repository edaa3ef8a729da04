"""The wheel limiter: the one law every command to the wheels goes through (paper eq. 1-2, 5, 26-27).

Both limits act on the wheels, where the robot actually has them: each wheel speed |u| <= v_max, and each wheel's
change per step <= a_max dt. The wheel-acceleration form implies eq. 27 for the linear speed
(|dv| = |d_left + d_right| / 2 <= a_max dt) and is what makes the oracle's S(T) bound admissible. The world applies
it to every command it receives; the planners apply it to their wishes, so they plan with the motion the robot
will really make.
"""

from __future__ import annotations

import math

from .geometry import RobotLimits


def wheel_speeds(v: float, omega: float, half_track: float) -> tuple[float, float]:
    """Inverse of eq. 5: (left, right) = (v - omega b, v + omega b)."""
    return v - omega * half_track, v + omega * half_track


def body_speeds(left: float, right: float, half_track: float) -> tuple[float, float]:
    """Eq. 1-2: v = (u_r + u_l) / 2, omega = (u_r - u_l) / L."""
    return 0.5 * (left + right), (right - left) / (2.0 * half_track)


def _clip(x: float, bound: float) -> float:
    return max(-bound, min(bound, x))


def limit_wheels(left: float, right: float, left0: float, right0: float, v_max: float, dv_max: float):
    """The feasible wheel speeds nearest in intent to the wish (left, right), from (left0, right0) in one step.

    1. The wish is scaled into the box |u| <= v_max as a whole, so the path's curvature (eq. 5) survives.
    2. The step from (left0, right0) is scaled as a whole to at most dv_max per wheel, so its direction in
       (u_l, u_r) is kept; from a start inside the (convex) box the result lies on a segment inside it.
    A non-finite wish is a wish to stop: a broken command must not move the robot.
    """
    if not (math.isfinite(left) and math.isfinite(right)):
        left, right = 0.0, 0.0
    scale = min(1.0, v_max / max(abs(left), abs(right), 1e-12))
    left, right = left * scale, right * scale
    d_left, d_right = left - left0, right - right0
    step = min(1.0, dv_max / max(abs(d_left), abs(d_right), 1e-12))
    return _clip(left0 + step * d_left, v_max), _clip(right0 + step * d_right, v_max)


def limit(v: float, omega: float, v0: float, omega0: float, limits: RobotLimits, dt: float) -> tuple[float, float]:
    """:func:`limit_wheels` in body speeds: the feasible (v, omega) one step dt after (v0, omega0).

    A measured state outside the box (noise) is pulled onto it first: the speed limit wins over the acceleration
    limit then.
    """
    b, v_max = limits.half_track, limits.v_max
    if not (math.isfinite(v) and math.isfinite(omega)):
        v, omega = 0.0, 0.0
    left0, right0 = (_clip(w, v_max) for w in wheel_speeds(v0, omega0, b))
    left, right = limit_wheels(*wheel_speeds(v, omega, b), left0, right0, v_max, limits.a_max * dt)
    return body_speeds(left, right, b)
