"""The paper planner against the paper's own numbers (section 5) and its modes (section 4)."""

import math
from dataclasses import replace

import numpy as np
import pytest

from deploy.evaluation.closed_loop import PAPER_LIMITS, Leg, Scenario, perfect_forecast
from services.common.forecast import ObjectPath
from services.common.geometry import RobotGeometry
from services.planner.guided.paper import GAMMA_MAX, PaperPlanner, closing_speed, curve_rate, velocity_vector
from services.planner.stages.capture_pose import capture_heading
from services.planner.types import RobotSnapshot

GEOMETRY = RobotGeometry()


def test_cosine_law_gives_the_papers_18_8_cm_s():
    # Fig. 5, triangle OAA': a = 8 cm/s, b = 16 cm/s, V = 18.8 cm/s; the angle that closes it is ~97.5 deg
    assert velocity_vector(0.08, 0.16, math.radians(97.5)) == pytest.approx(0.188, abs=5e-4)
    theta = math.acos((0.08**2 + 0.16**2 - 0.188**2) / (2 * 0.08 * 0.16))
    assert math.degrees(theta) == pytest.approx(97.5, abs=0.1)


def test_closing_speed_inverts_the_cosine_law():
    rng = np.random.default_rng(3)
    for _ in range(50):
        b, theta, v = rng.uniform(0, 0.16), rng.uniform(0, math.pi), rng.uniform(0.16, 0.2)
        a = closing_speed(b, theta, v)
        assert velocity_vector(a, b, theta) == pytest.approx(v, abs=1e-9)


def test_paper_curve_turns_at_0_25_rad_s():
    # section 5: "the velocity is 10 cm/s, and the curvature rate is 0.025" (per cm) -> eq. 29
    assert pytest.approx(0.025 * 100) == GAMMA_MAX
    assert curve_rate(0.10, GAMMA_MAX) == pytest.approx(0.25)


def test_capture_heading_118_deg_gives_28_deg():
    # Fig. 6: predicted angle 118 deg (increasing) -> the robot moves at 28 deg (eq. 33)
    assert math.degrees(capture_heading(math.radians(118), 0.1, robot_side=1.0)) == pytest.approx(28.0)
    # eq. 34: decreasing -> + 90 deg
    assert math.degrees(capture_heading(math.radians(118), -0.1, robot_side=1.0)) == pytest.approx(-152.0)
    # no turn: keep the side the robot is on (left of the motion -> face right of it)
    assert math.degrees(capture_heading(0.0, 0.0, robot_side=1.0)) == pytest.approx(-90.0)
    assert math.degrees(capture_heading(0.0, 0.0, robot_side=-1.0)) == pytest.approx(90.0)


def _forecast(obj_pose, speed=0.1, turn=0.0, now=0.0):
    return perfect_forecast(Scenario((0, 0, 0), obj_pose, (Leg(100.0, speed, turn),)), now)


def _plan(robot, forecast, planner=None, now=0.0):
    planner = planner or PaperPlanner(PAPER_LIMITS, GEOMETRY)
    return planner.plan(now, 0.05, robot, forecast)


def test_standing_robot_rotates_towards_the_object_first():  # 4.1
    cmd = _plan(RobotSnapshot(0, 0, math.pi, 0.0, 0.0), _forecast((2.0, 0.0, math.pi / 2)))
    assert cmd.mode == "rotate" and cmd.v == pytest.approx(0.0, abs=1e-9) and cmd.omega != 0.0


def test_object_in_heading_goes_straight_at_the_cosine_law_speed():  # 4.1, 4.3.2
    planner = PaperPlanner(PAPER_LIMITS, GEOMETRY)
    forecast = _forecast((2.0, 0.0, math.pi / 2))
    heading = planner.triangle(0.0, RobotSnapshot(0, 0, 0.0, 0.2, 0.0), _path(forecast))["heading"]
    robot = RobotSnapshot(0, 0, heading, 0.2, 0.0)  # facing along the velocity vector
    cmd = _plan(robot, forecast, planner)
    tri = planner.triangle(0.0, robot, _path(forecast))
    assert cmd.mode == "straight"
    assert cmd.speed == pytest.approx(velocity_vector(tri["a"], tri["b"], tri["theta"]))
    assert tri["b"] == pytest.approx(0.1, abs=1e-3)
    assert cmd.intercept_xy is not None and cmd.intercept_t > 0.0


def test_moving_robot_curves_at_constant_speed_and_maximum_curvature():  # 4.3.1 with the paper's numbers
    planner = PaperPlanner(PAPER_LIMITS, GEOMETRY)
    forecast = _forecast((0.0, 2.0, 0.0), speed=0.05)
    cmds = []
    robot = RobotSnapshot(0, 0, 0.0, 0.10, 0.25)  # 10 cm/s, already on the curve
    for k in range(3):
        cmd = _plan(robot, forecast, planner, now=0.05 * k)
        cmds.append(cmd)
        robot = RobotSnapshot(0, 0, robot.heading + 0.01, cmd.v, cmd.omega)
    assert all(c.mode == "curve" for c in cmds)
    assert all(c.v == pytest.approx(0.10) and c.omega == pytest.approx(0.25) for c in cmds)
    assert cmds[0].curvature == pytest.approx(GAMMA_MAX)


def test_capture_stage_faces_the_right_angle_near_the_object():  # 4.3.3
    # object crossing 0.7 m ahead, moving +y, turning left: theta_n = 90 - 90 = 0 deg
    forecast = _forecast((0.7, -0.2, math.pi / 2), speed=0.1, turn=math.radians(5))
    cmd = _plan(RobotSnapshot(0, 0, 0.2, 0.0, 0.0), forecast)
    assert cmd.mode == "capture"
    assert cmd.heading_target == pytest.approx(0.0, abs=0.1)


def test_no_target_means_search_and_stop():
    planner = PaperPlanner(PAPER_LIMITS, GEOMETRY)
    robot = RobotSnapshot(0, 0, 0.0, 0.2, 0.1)
    lost = replace(_forecast((1.0, 0.0, 0.0)), status="lost")
    for target in (None, lost):
        cmd = planner.plan(0.0, 0.05, robot, target)
        assert cmd.mode == "search" and abs(cmd.v) < robot.v


def _path(forecast):
    return ObjectPath.from_forecast(forecast, 30.0).after(0.0)
