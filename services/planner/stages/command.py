"""The planners' one way out: a wish (v, omega) limited by the wheel limiter, as a PlanCommand."""

from __future__ import annotations

from services.common.geometry import RobotLimits
from services.common.wheels import limit, wheel_speeds
from services.planner.types import Mode, PlanCommand, RobotSnapshot

SPOT_SPEED = 1e-3  # m/s: slower than this a command is a turn on the spot, whose curvature omega / v is
# reported as 0. At 1e-6 m/s a 1 rad/s turn gave 1e6 1/m, past the Plan message's bound: 10 planner steps of
# the 200-episode rendered bench raised, and each lost its tick's command to the stand-still fallback.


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
    v, omega = (float(a) for a in limit(v, omega, robot.v, robot.omega, limits, dt))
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
        curvature=omega / v if abs(v) >= SPOT_SPEED else 0.0,
        heading_target=None if heading_target is None else float(heading_target),
    )
