"""The frame the paper planner and the classic baselines share: search without a target, the paper's capture
stage (4.3.3) once the object's next position is within reach, the planner's own guidance law otherwise."""

from __future__ import annotations

import numpy as np

from services.common.forecast import ObjectPath
from services.common.geometry import RobotGeometry, RobotLimits
from services.planner.stages.approach import ApproachTarget, approach_command, forward_distance
from services.planner.stages.capture_pose import capture_heading, capture_point, grasp_point, side_of
from services.planner.stages.command import command
from services.planner.stages.frame import PlannerFrame
from services.planner.types import PlanCommand, RobotSnapshot

NEXT_DT = 1.0  # s: the "next predicted position" (the paper does not give its sampling interval)
PATH_AHEAD = 20.0  # s of forecast these planners look at
MISSED = 1.0  # s after the held next position: the object is past it, decide anew
TURNING = 0.05  # rad/s: slower turning than this is a straight line (mode)


def capture_stage(now: float, robot: RobotSnapshot, path: ObjectPath, geometry: RobotGeometry,
                  limits: RobotLimits, t_next: float) -> ApproachTarget | None:  # fmt: skip
    """Paper 4.3.3 for the object's next position, the one predicted for ``t_next``.

    When it lies within what the robot can reach in one sampling time (the gripper's reach plus
    v_max NEXT_DT), face theta_n of eq. 33-34 (increasing or decreasing: the heading change over the interval
    before t_next) and drive the grasp point onto the path 5 cm in front of it; our reading: along the heading,
    as the robot of Fig. 6 "moves in the direction of 28 degrees and captures the object".
    """
    h0 = path.at(t_next - NEXT_DT)[1]
    p1, h1 = path.at(t_next)
    axle = np.array([robot.x, robot.y])
    if np.hypot(*(p1 - axle)) > geometry.reach_max + limits.v_max * NEXT_DT:
        return None
    theta_n = capture_heading(float(h1), float(h1 - h0) / NEXT_DT, side_of(axle, p1, h1))
    c = capture_point(p1, h1, path.speed)
    grasp = grasp_point(robot.x, robot.y, robot.heading, geometry.capture_offset)
    e_n = forward_distance(grasp, robot.heading, c, theta_n)
    return ApproachTarget(point=c, psi=theta_n, e_n=e_n, t_arrive=t_next, aim=path.still)


def motion_mode(v: float, omega: float, v_small: float = 0.02) -> str:
    """The plan mode that names a (v, omega) command."""
    if abs(v) < v_small and abs(omega) >= TURNING:
        return "rotate"
    return "curve" if abs(omega) >= TURNING else "straight"


class GuidancePlanner(PlannerFrame):
    """Base of the paper planner and the baselines; subclasses implement ``guide``."""

    horizon = PATH_AHEAD

    def __init__(self, limits: RobotLimits, geometry: RobotGeometry):
        super().__init__(limits, geometry)
        self._capture_t: float | None = None  # the next-position time the capture stage is held on

    def target_lost(self) -> None:
        """Forget state kept between calls (the target is gone)."""
        self._capture_t = None

    def _capture(self, now: float, robot: RobotSnapshot, path: ObjectPath) -> ApproachTarget | None:
        """The capture stage, held on the next position it was decided for until the object is past it
        (re-planned from each newest forecast for that same time); then decided anew."""
        if self._capture_t is not None and now <= self._capture_t + MISSED:
            stage = capture_stage(now, robot, path, self.geometry, self.limits, self._capture_t)
            if stage is not None:
                return stage
        stage = capture_stage(now, robot, path, self.geometry, self.limits, now + NEXT_DT)
        self._capture_t = None if stage is None else now + NEXT_DT
        return stage

    def chase(self, now: float, dt: float, robot: RobotSnapshot, path: ObjectPath) -> PlanCommand:
        stage = self._capture(now, robot, path)
        if stage is not None:
            v, omega, goal, stop_after = approach_command(robot, stage, self.limits, self.geometry.capture_offset)
            mode, info = "capture", {"intercept_xy": stage.point, "intercept_t": stage.t_arrive, "heading_target": goal}
        else:
            mode, v, omega, info = self.guide(now, dt, robot, path)
            stop_after = np.inf
        # these laws do not look where the base goes: the guard keeps it out of the object
        v, omega = self.guard(v, omega, robot, path, now, stop_after)
        return command(mode, v, omega, robot, self.limits, dt, **info)

    def guide(self, now: float, dt: float, robot: RobotSnapshot, path: ObjectPath) -> tuple[str, float, float, dict]:
        """The guidance law's wish: (mode, v, omega, plan description for limits.command)."""
        raise NotImplementedError
