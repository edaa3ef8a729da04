"""A scripted stand-in for the world and the estimator, for driving the capture controller in tests.

The object follows legs ``(duration s, speed m/s, turn rate rad/s)`` like a scenario's; the estimate is perfect
(its state is the truth and its path the constant-turn prediction). Actuators move towards their commands at the
rated speeds. ``contact`` records, when the closing fingers reach the object's width, the time and the object's
distances from the real grasp point and from the commanded (predicted) one. When ``sticky``, an object the
fingers meet within ``catch_tol`` of the grasp point is held: from then on it moves with the gripper, which is
what the estimate then reports.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from services.capture.arm_kinematics import ArmKinematics
from services.capture.controller import ArmCommand, CaptureController
from services.common.forecast import TargetForecast
from services.common.geometry import RobotGeometry
from services.common.planar import advance_arc, base_to_world, world_to_base
from services.common.robot_path import RobotPath

TICK = 0.05


@dataclass
class Record:
    t: float
    cmd: ArmCommand
    object_xy: np.ndarray
    grasp_xy: np.ndarray  # the real gripper's grasp point, world
    opening: float


@dataclass
class ScriptedRun:
    robot_pose: tuple[float, float, float]
    object_pose: tuple[float, float, float]
    legs: list[tuple[float, float, float]]
    robot_v: float = 0.0
    robot_omega: float = 0.0
    sticky: bool = True
    catch_tol: float = 0.02
    hide: tuple[float, float] | None = None  # time span in which the estimate is None
    tentative_until: float = 0.0  # before this the track is tentative: its position, no velocity, no path
    measured: bool = True  # pass the actuators' readings (else the controller relies on its own model)
    geometry: RobotGeometry = field(default_factory=RobotGeometry)
    robot_path: RobotPath | None = None  # the robot moves along this (planned) path instead of a constant twist
    give_path: bool = True  # ... and the controller is told the path
    contact: list[tuple[float, float, float]] = field(default_factory=list)

    def object_state(self, t: float) -> np.ndarray:
        """``[x, y, heading, speed, turn rate]`` at ``t``; the last leg goes on for ever."""
        x, y, h = self.object_pose
        left = t
        for i, (duration, speed, turn) in enumerate(self.legs):
            last = i == len(self.legs) - 1
            dt = left if last else min(left, duration)
            x, y, h = (float(a) for a in advance_arc(x, y, h, speed, turn, dt))
            left -= dt
            if left <= 0.0 or last:
                return np.array([x, y, h, speed, turn])
        raise ValueError("no legs")

    def robot_at(self, t):
        """Robot pose ``(x, y, heading)`` at time(s) ``t``: constant speed and turn rate from the start pose, or
        along ``robot_path``."""
        if self.robot_path is not None:
            return tuple(float(a) if np.ndim(a) == 0 else a for a in self.robot_path.poses(t))
        return advance_arc(*self.robot_pose, self.robot_v, self.robot_omega, t)

    def twist_at(self, t: float) -> tuple[float, float]:
        """The robot's measured speed and turn rate at ``t``."""
        path = self.robot_path
        if path is None:
            return self.robot_v, self.robot_omega
        return float(np.interp(t, path.t, path.v)), float(np.interp(t, path.t, path.omega))

    def run(self, duration: float, controller: CaptureController | None = None) -> list[Record]:
        g = self.geometry
        ctl = controller or CaptureController(g)
        kin = ArmKinematics(g)
        q, opening = np.zeros(3), g.gripper_open
        held: np.ndarray | None = None  # object position in the base frame while held
        records = []
        for k in range(round(duration / TICK) + 1):
            t = k * TICK
            pose = self.robot_at(t)
            grasp = base_to_world(kin.fk(q)[0], *pose)
            state = self.object_state(t)
            v, omega = self.twist_at(t)
            if held is not None:
                state = np.array([*base_to_world(held, *pose), pose[2], v, omega])
            target = self._forecast(t, state, held is not None)
            readings = {"arm_joints": q, "gripper": opening} if self.measured else {}
            if self.robot_path is not None and self.give_path:
                readings["robot_path"] = self._published_path(t)
            cmd = ctl.step(t, pose, v, omega, target, **readings)
            records.append(Record(t, cmd, state[:2].copy(), grasp, opening))
            # actuators over the coming tick; the fingers stop on a caught object
            q = q + np.clip(np.array(cmd.joints) - q, -g.arm_joint_speed * TICK, g.arm_joint_speed * TICK)
            floor = g.object_size if held is not None else 0.0
            opening = max(
                opening + np.clip(cmd.gripper - opening, -g.gripper_speed * TICK, g.gripper_speed * TICK), floor
            )
            if held is None and opening <= g.object_size < records[-1].opening:
                base_grasp = kin.fk(q)[0]
                obj = self.object_state(t + TICK)[:2]
                miss = float(np.hypot(*(_to_base(obj, self.robot_at(t + TICK)) - base_grasp)))
                self.contact.append((t + TICK, miss, float(np.hypot(*(obj - np.array(cmd.grasp_xy))))))
                if self.sticky and miss <= self.catch_tol:
                    held, opening = base_grasp, g.object_size
        return records

    def _published_path(self, t: float) -> RobotPath:
        """What the planner would have published a tick ago: 2.5 s of the robot's path at 0.1 s from t - TICK."""
        times = max(t - TICK, 0.0) + 0.1 * np.arange(26)
        x, y, h = self.robot_path.poses(times)
        twist = [np.interp(times, self.robot_path.t, a) for a in (self.robot_path.v, self.robot_path.omega)]
        return RobotPath.of(times, x, y, h, *twist)

    def _forecast(self, t: float, state: np.ndarray, held: bool) -> TargetForecast | None:
        if self.hide is not None and self.hide[0] <= t < self.hide[1]:
            return None
        if t < self.tentative_until:
            return TargetForecast.from_state("tentative", (*state[:2], 0.0, 0.0, 0.0), t)
        path_t = t + np.arange(0.0, 3.0, 0.1)
        if held:  # moves with the robot: the constant-twist robot path shifted to the object
            path_xy = base_to_world(_to_base(state[:2], self.robot_at(t)), *self.robot_at(path_t))
        else:
            px, py, _ = advance_arc(*state, path_t - t)
            path_xy = np.stack([px, py], axis=-1)
        return TargetForecast.from_state("tracking", state, t, path_t, path_xy)


def _to_base(p: np.ndarray, pose: tuple[float, float, float]) -> np.ndarray:
    return world_to_base(p, *pose)


def phases(records: list[Record]) -> list[str]:
    """The phase sequence with repeats collapsed."""
    out: list[str] = []
    for r in records:
        if not out or out[-1] != r.cmd.phase:
            out.append(r.cmd.phase)
    return out
