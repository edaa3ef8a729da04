"""Command-latency compensation for the wheels: a Smith-predictor style forward prediction (docs/latency.md).

A command sent at ``now`` over a link of latency L takes effect at ``t_eff = now + L``. Until then the robot is
driven by the commands already in flight, which the planner sent itself. Starting from the measured state at its
stamp, each control tick from there to t_eff applies the newest sent command whose stamp + L has been reached (the
world applies the newest command it has received; before the first one, the command the state says is applied),
through the wheel limiter exactly as the world applies it, and advances the pose on the resulting arc:

    (u_l, u_r)_{j+1} = limit_wheels(u_cmd(t_j), (u_l, u_r)_j),    pose_{j+1} = advance_arc(pose_j, v_{j+1}, w_{j+1}, T)

The planner then plans from the predicted state at t_eff, with the object's forecast taken at t_eff too. With no
latency (lockstep without faults) t_eff is the state's own stamp and the prediction is the measurement itself.
"""

from __future__ import annotations

from collections import deque

from services.common.geometry import RobotLimits
from services.common.latency import LinkLatency
from services.common.planar import advance_arc
from services.common.wheels import body_speeds, limit_wheels, wheel_speeds
from services.planner.types import RobotSnapshot

_EPS = 1e-9


class InFlightWheels:
    def __init__(self, limits: RobotLimits, tick_s: float, history: int = 400):
        self.limits, self.tick_s = limits, tick_s
        self._sent: deque[tuple[float, float, float]] = deque(maxlen=history)  # (stamp, left, right)

    def sent(self, stamp: float, left: float, right: float) -> None:
        """Remember a command as it goes out."""
        self._sent.append((stamp, left, right))

    def predict(self, robot: RobotSnapshot, robot_stamp: float, now: float, latency: float,
                applied_stamp: float | None = None) -> tuple[RobotSnapshot, float]:  # fmt: skip
        """(the robot's state at t_eff, t_eff) for a command sent at ``now`` over a link of ``latency`` s.

        ``applied_stamp`` is the stamp of the command the state says is being applied (RobotState.cmd_stamp).
        """
        t_eff = now + latency
        b, v_max, dv = self.limits.half_track, self.limits.v_max, self.limits.a_max * self.tick_s
        left, right = wheel_speeds(robot.v, robot.omega, b)
        x, y, h, v, w = robot.x, robot.y, robot.heading, robot.v, robot.omega
        wish = self._command_with_stamp(applied_stamp) or (left, right)
        t = robot_stamp
        while t < t_eff - _EPS:
            wish = self._newest_arrived(t, latency) or wish
            left, right = limit_wheels(*wish, left, right, v_max, dv)
            v, w = body_speeds(left, right, b)
            step = min(self.tick_s, t_eff - t)
            x, y, h = advance_arc(x, y, h, v, w, step)
            t += step
        return RobotSnapshot(x=x, y=y, heading=h, v=v, omega=w), t_eff

    def _newest_arrived(self, t: float, latency: float) -> tuple[float, float] | None:
        for stamp, left, right in reversed(self._sent):
            if stamp + latency <= t + _EPS:
                return left, right
        return None

    def _command_with_stamp(self, stamp: float | None) -> tuple[float, float] | None:
        if stamp is None:
            return None
        for s, left, right in reversed(self._sent):
            if abs(s - stamp) <= _EPS:
                return left, right
        return None


class LatencyCompensated:
    """A planner that plans for the moment its wheel commands take effect: the latency of its link estimated from
    what the world reports it applied (services.common.latency), the state there predicted from the commands in
    flight (:class:`InFlightWheels`). ``enabled=False`` plans from the state as measured, at ``now``."""

    def __init__(self, planner, limits: RobotLimits, tick_s: float, enabled: bool = True):
        self.planner, self.enabled = planner, enabled
        self.latency = LinkLatency()
        self.in_flight = InFlightWheels(limits, tick_s)

    def plan(self, now: float, dt: float, robot: RobotSnapshot, robot_stamp: float, target,
             cmd_stamp: float | None = None, cmd_applied: float | None = None):  # fmt: skip
        """The planner's command, sent at ``now``; ``cmd_stamp``/``cmd_applied``: the stamp of the command the
        world reports applied with the state, and when it began applying it."""
        when = now
        if self.enabled:
            self.latency.observe(cmd_stamp, cmd_applied)
            robot, when = self.in_flight.predict(robot, robot_stamp, now, self.latency.seconds, cmd_stamp)
        cmd = self.planner.plan(when, dt, robot, target)
        self.in_flight.sent(now, float(cmd.wheel_left), float(cmd.wheel_right))
        return cmd
