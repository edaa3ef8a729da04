"""The robot in PyBullet is built as robot_geometry.py says: frames the arm IK and the planner rely on."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from services.common.geometry import RobotGeometry
from sim.camera import quat_to_matrix
from sim.robot_model import FINGER_BOTTOM, FINGER_TOP, MODELS_DIR, robot_urdf
from sim.world import World

from .helpers import scenario


def link_in_base(world: World, key: str) -> np.ndarray:
    """Position of a link's URDF frame in the robot's base frame (axle midpoint on the ground)."""
    x, y, h, *_ = world._robot_pose_and_speed()
    pos, _ = world._link_frame(key)
    c, s = math.cos(h), math.sin(h)
    d = pos - (x, y, 0.0)
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])


def grasp_point(g: RobotGeometry, q) -> tuple[float, float]:
    """robot_geometry.py's arm formula: mount + l1 ∠ q1 + l2 ∠ (q1 + q2) + l3 ∠ (q1 + q2 + q3)."""
    a1, a2, a3 = q[0], q[0] + q[1], q[0] + q[1] + q[2]
    x = g.mount_x + g.l1 * math.cos(a1) + g.l2 * math.cos(a2) + g.l3 * math.cos(a3)
    y = g.l1 * math.sin(a1) + g.l2 * math.sin(a2) + g.l3 * math.sin(a3)
    return x, y


def test_urdf_is_generated_from_the_geometry():
    g = RobotGeometry(wheel_base=0.4)
    root = ET.fromstring(robot_urdf(g))
    joints = {j.get("name"): j for j in root.iter("joint")}
    left = [float(v) for v in joints["wheel_left_joint"].find("origin").get("xyz").split()]
    assert left == pytest.approx([0.0, 0.2, g.wheel_radius])
    pan = joints["pan_joint"].find("limit")
    assert float(pan.get("upper")) == pytest.approx(g.pan_limit) and g.pan_limit >= math.radians(90)
    assert {j.get("type") for j in joints.values()} >= {"continuous", "revolute", "prismatic", "fixed"}


def test_links_sit_where_the_geometry_puts_them():
    sc = scenario(**{"robot.pose": [1.0, -0.5, 40.0]})
    g = sc.geometry
    with World(sc) as world:
        world.step()
        assert link_in_base(world, "wheel_left") == pytest.approx([0.0, g.half_track, g.wheel_radius], abs=1e-3)
        assert link_in_base(world, "wheel_right") == pytest.approx([0.0, -g.half_track, g.wheel_radius], abs=1e-3)
        tilt_axis = link_in_base(world, "tilt")
        assert tilt_axis == pytest.approx([g.mast_x, 0.0, g.camera_height], abs=1e-3)
        _, frame, _ = world.observe()
        optical = np.array(frame.cam_rot).reshape(3, 3)[:, 2]
        expected_cam = np.array(world._link_frame("tilt")[0]) + g.camera_forward * optical
        assert np.array(frame.cam_pos) == pytest.approx(expected_cam, abs=1e-6)
        state = world.observe()[0]
        assert (state.x, state.y) == pytest.approx((1.0, -0.5), abs=1e-3)
        assert state.heading == pytest.approx(math.radians(40.0), abs=1e-3)


@pytest.mark.parametrize("q", [(0.0, 0.0, 0.0), (0.6, -0.9, 0.4), (-1.2, 1.5, -0.8)])
def test_arm_forward_kinematics_match_robot_geometry(q):
    """The grasp point (between the fingers, l3 beyond the wrist) is where robot_geometry's formula says."""
    sc = scenario(**{"robot.pose": [0.0, 0.0, 0.0]})
    g = sc.geometry
    with World(sc) as world:
        world.command_arm(list(q), g.gripper_open)
        for _ in range(30):
            world.step()
        state = world.observe()[0]
        assert state.arm == pytest.approx(list(q), abs=2e-3)
        wrist = link_in_base(world, "arm3")
        _, orn = world._link_frame("arm3")
        grasp = wrist + quat_to_matrix(orn) @ [g.l3, 0.0, 0.0]
        assert grasp[:2] == pytest.approx(grasp_point(g, q), abs=3e-3)
        assert grasp[2] == pytest.approx(g.arm_z, abs=2e-3)
        assert state.gripper == pytest.approx(g.gripper_open, abs=1e-3)
    assert FINGER_BOTTOM == 0.005 and FINGER_TOP == 0.06  # the heights robot_geometry.py states


def test_arm_and_gripper_move_at_bounded_speed():
    sc = scenario()
    g, dt = sc.geometry, sc.clock.tick_s
    with World(sc) as world:
        world.command_arm([2.0, -2.0, 1.0], 0.0)
        prev = world.observe()[0]
        for _ in range(20):
            world.step()
            st = world.observe()[0]
            assert max(abs(a - b) for a, b in zip(st.arm, prev.arm)) <= g.arm_joint_speed * dt * 1.1
            assert abs(st.gripper - prev.gripper) <= g.gripper_speed * dt * 1.1
            prev = st
        assert prev.arm == pytest.approx([2.0, -2.0, 1.0], abs=0.02)
        assert prev.gripper == pytest.approx(0.0, abs=1e-3)


def test_the_kept_reference_urdf_is_current():
    """sim/models/robot.urdf is the default robot for people to read; `python -m sim.robot_model` rewrites it."""
    assert (MODELS_DIR / "robot.urdf").read_text() == robot_urdf(RobotGeometry())
