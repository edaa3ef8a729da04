"""The manipulator-capture process: newest estimate and robot state in, one arm command and one status out."""

from __future__ import annotations

from messages import ArmCmd, CaptureStatus
from services.common.forecast import CONFIRMED_STATUSES, TargetForecast
from services.common.latency import LinkLatency
from services.common.planar import advance_arc
from services.runtime.node import Inbox, Latest, RunContext, run_service

from .controller import CaptureController


class CaptureStep:
    def __init__(self, ctx: RunContext):
        self.source = ctx.service
        self.controller = CaptureController(ctx.scenario.geometry)
        self.latest = Latest()
        self.compensate = ctx.scenario.capture.command_compensation
        self.latency = LinkLatency()  # of the arm_cmd link, from what the world reports it applied

    def __call__(self, tick: int, now: float, inbox: Inbox) -> dict:
        self.latest.update(inbox)
        rs = self.latest.get("robot_state")
        est = TargetForecast.from_estimate(self.latest.get("estimate"), CONFIRMED_STATUSES)
        if rs is None:  # realtime start-up: the controller holds the ready pose
            cmd = self.controller.step(now, None, 0.0, 0.0, est)
        else:
            when, pose = self._effect(now, rs)
            cmd = self.controller.step(
                when, pose, rs.v, rs.omega, est, arm_joints=rs.arm, gripper=rs.gripper, beam=rs.beam,
            )  # fmt: skip
        return {
            "arm_cmd": ArmCmd(
                tick=tick,
                stamp=now,
                source=self.source,
                joints=[float(q) for q in cmd.joints],
                gripper=float(cmd.gripper),
            ),
            "capture_status": CaptureStatus(
                tick=tick, stamp=now, source=self.source, phase=cmd.phase, attempts=int(cmd.attempts)
            ),
        }

    def _effect(self, now: float, rs) -> tuple[float, tuple[float, float, float]]:
        """The moment this step's arm command takes effect, and the robot's pose then (docs/latency.md): its
        measured pose carried on at its measured speeds from the state's stamp. Without compensation: now, and
        the pose as measured."""
        if not self.compensate:
            return now, (rs.x, rs.y, rs.heading)
        self.latency.observe(rs.arm_cmd_stamp, rs.arm_cmd_received_stamp)
        when = now + self.latency.seconds
        x, y, h = advance_arc(rs.x, rs.y, rs.heading, rs.v, rs.omega, when - rs.stamp)
        return when, (float(x), float(y), float(h))


def main(ctx: RunContext) -> int:
    return run_service(ctx, CaptureStep)
