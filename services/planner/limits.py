"""The one command limiter every planner goes through (paper eq. 1-2, 5, 26-27).

Both limits act on the wheels, where the robot actually has them: each wheel speed |v +- omega b| <= v_max, and
each wheel's change per step <= a_max dt. The wheel-acceleration form implies eq. 27 for the linear speed
(|dv| = |d_left + d_right| / 2 <= a_max dt) and is what makes the oracle's S(T) bound admissible (DESIGN.md).
"""

from __future__ import annotations

import math

from .types import Mode, PlanCommand, RobotLimits, RobotSnapshot


def wheel_speeds(v: float, omega: float, half_track: float) -> tuple[float, float]:
    """Inverse of eq. 5: (left, right) = (v - omega b, v + omega b)."""
    return v - omega * half_track, v + omega * half_track


def body_speeds(left: float, right: float, half_track: float) -> tuple[float, float]:
    """Eq. 1-2: v = (u_r + u_l) / 2, omega = (u_r - u_l) / L."""
    return 0.5 * (left + right), (right - left) / (2.0 * half_track)


def _clip(x: float, bound: float) -> float:
    return max(-bound, min(bound, x))


def limit(v: float, omega: float, robot: RobotSnapshot, limits: RobotLimits, dt: float) -> tuple[float, float]:
    """The feasible (v, omega) nearest in intent to the wish: curvature kept, change direction kept.

    1. The wish is scaled into the wheel-speed box as a whole, so the path's curvature v / omega survives.
    2. The step from the current wheel speeds is scaled as a whole to a_max dt per wheel; the result lies on
       the segment between two points of the (convex) box, so it stays inside it.
    A measured state outside the box (noise) is pulled onto it first: the speed limit wins over the
    acceleration limit then.
    """
    b, v_max = limits.half_track, limits.v_max
    if not (math.isfinite(v) and math.isfinite(omega)):
        v, omega = 0.0, 0.0  # a broken wish must not move the robot
    left, right = wheel_speeds(v, omega, b)
    scale = min(1.0, v_max / max(abs(left), abs(right), 1e-12))
    left, right = left * scale, right * scale
    left0, right0 = (_clip(w, v_max) for w in wheel_speeds(robot.v, robot.omega, b))
    d_left, d_right = left - left0, right - right0
    step = min(1.0, limits.a_max * dt / max(abs(d_left), abs(d_right), 1e-12))
    left = _clip(left0 + step * d_left, v_max)
    right = _clip(right0 + step * d_right, v_max)
    return body_speeds(left, right, b)


def command(
    mode: Mode,
    v: float,
    omega: float,
    robot: RobotSnapshot,
    limits: RobotLimits,
    dt: float,
    *,
    intercept_xy: tuple[float, float] | None = None,
    intercept_t: float | None = None,
    speed: float | None = None,
    heading_target: float | None = None,
) -> PlanCommand:
    """A PlanCommand from a wish: limited, with wheel speeds (eq. 5) and the plan's description filled in."""
    v, omega = (float(a) for a in limit(v, omega, robot, limits, dt))
    left, right = wheel_speeds(v, omega, limits.half_track)
    return PlanCommand(
        mode=mode,
        wheel_left=left,
        wheel_right=right,
        v=v,
        omega=omega,
        intercept_xy=None if intercept_xy is None else (float(intercept_xy[0]), float(intercept_xy[1])),
        intercept_t=None if intercept_t is None else float(intercept_t),
        speed=abs(v) if speed is None else float(speed),
        curvature=omega / v if abs(v) > 1e-6 else 0.0,  # a turn on the spot has none to speak of: 0
        heading_target=None if heading_target is None else float(heading_target),
    )
