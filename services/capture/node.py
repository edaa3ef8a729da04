"""The manipulator-capture process: newest estimate and robot state in, one arm command and one status out."""

from __future__ import annotations

from messages import ArmCmd, CaptureStatus
from services.common.forecast import CONFIRMED_STATUSES, TargetForecast
from services.runtime.node import Inbox, Latest, RunContext, run_service

from .controller import CaptureController


class CaptureStep:
    def __init__(self, ctx: RunContext):
        self.source = ctx.service
        self.controller = CaptureController(ctx.scenario.geometry)
        self.latest = Latest()

    def __call__(self, tick: int, now: float, inbox: Inbox) -> dict:
        self.latest.update(inbox)
        rs = self.latest.get("robot_state")
        est = TargetForecast.from_estimate(self.latest.get("estimate"), CONFIRMED_STATUSES)
        if rs is None:  # realtime start-up: the controller holds the ready pose
            cmd = self.controller.step(now, None, 0.0, 0.0, est)
        else:
            cmd = self.controller.step(
                now, (rs.x, rs.y, rs.heading), rs.v, rs.omega, est, arm_joints=rs.arm, gripper=rs.gripper,
                beam=rs.beam,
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


def main(ctx: RunContext) -> int:
    return run_service(ctx, CaptureStep)
