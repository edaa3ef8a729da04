"""The manipulator-capture process: newest estimate, robot state and plan in, one arm command and one status out.

The plan (lagged in lockstep: step k has tick k-1's) carries the planner's robot path in absolute sim time, so a
tick-old path still says where the robot goes; the controller uses it where it is fresh (robot_path.py)."""

from __future__ import annotations

from messages import ArmCmd, CaptureStatus, Plan
from services.common.forecast import CHASED_STATUSES, TargetForecast
from services.common.latency import LinkLatency
from services.common.robot_path import RobotPath, predict_robot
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
        est = TargetForecast.from_estimate(self.latest.get("estimate"), CHASED_STATUSES)
        path = planned_path(self.latest.get("plan"))
        if rs is None:  # realtime start-up: the controller holds the ready pose
            cmd = self.controller.step(now, None, 0.0, 0.0, est)
        else:
            when, pose = self._effect(now, rs, path)
            cmd = self.controller.step(
                when, pose, rs.v, rs.omega, est, arm_joints=rs.arm, gripper=rs.gripper, beam=rs.beam, robot_path=path,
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

    def _effect(self, now: float, rs, path: RobotPath | None) -> tuple[float, tuple[float, float, float]]:
        """The moment this step's arm command takes effect, and the robot's pose then (docs/latency.md): its
        measured pose carried on from the state's stamp along the planned path where it is fresh, else at its
        measured speeds (the controller predicts on from there the same way). Without compensation: now, and the
        pose as measured."""
        if not self.compensate:
            return now, (rs.x, rs.y, rs.heading)
        self.latency.observe(rs.arm_cmd_stamp, rs.arm_cmd_received_stamp)
        when = now + self.latency.seconds
        x, y, h = predict_robot((rs.x, rs.y, rs.heading), rs.stamp, rs.v, rs.omega, when, path)
        return when, (float(x), float(y), float(h))


def planned_path(plan: Plan | None) -> RobotPath | None:
    """The robot path a Plan message carries (None without a plan or a path; the message is validated)."""
    if plan is None:
        return None
    return RobotPath.of(plan.path_t, plan.path_x, plan.path_y, plan.path_heading, plan.path_v, plan.path_omega)


STEP = CaptureStep  # the algorithm's binding: the node serves it (main), an in-process replay steps it


def main(ctx: RunContext) -> int:
    return run_service(ctx, STEP)
