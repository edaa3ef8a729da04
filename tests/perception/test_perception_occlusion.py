"""The occlusion model's shortcut: where no ray to the object can pass the arm, projecting gives nothing."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from services.common.arm_body import arm_bounds, arm_boxes, corners_of, in_world
from services.common.camera import Intrinsics
from services.common.geometry import RobotGeometry
from services.perception.camera_model import camera_pose, pan_tilt_towards
from services.perception.occlusion import NONE, beyond_the_arm, occlusion

G = RobotGeometry()
K = Intrinsics.from_fov(160, 120, math.radians(60.0))
REACH, TOP = arm_bounds(G)
joint = st.floats(-G.joint_limit, G.joint_limit)


def test_the_arm_bounds_hold_every_part_in_any_pose():
    rng = np.random.default_rng(0)
    for q in rng.uniform(-G.joint_limit, G.joint_limit, (200, 3)):
        c = corners_of(arm_boxes(G, q, float(rng.uniform(0.0, G.gripper_open))))
        assert np.hypot(c[..., 0] - G.mount_x, c[..., 1]).max() <= REACH + 1e-9
        assert c[..., 2].max() <= TOP + 1e-9


@settings(max_examples=150, deadline=None)
@given(q1=joint, q2=joint, q3=joint, distance=st.floats(0.3, 3.0), bearing=st.floats(-math.pi, math.pi),
       yaw=st.floats(-math.pi, math.pi))  # fmt: skip
def test_an_object_beyond_the_arm_is_never_found_hidden(q1, q2, q3, distance, bearing, yaw):
    robot = (0.2, -0.1, 0.4)
    mount = (robot[0] + G.mount_x * math.cos(robot[2]), robot[1] + G.mount_x * math.sin(robot[2]))
    xy = (robot[0] + distance * math.cos(bearing), robot[1] + distance * math.sin(bearing))
    pan, tilt = pan_tilt_towards(np.array([*xy, G.object_size / 2]), robot, G)
    pose = camera_pose(robot, max(-G.pan_limit, min(G.pan_limit, pan)), max(G.tilt_min, tilt), G)
    boxes = [in_world(b, robot) for b in arm_boxes(G, (q1, q2, q3), G.gripper_open)]
    if beyond_the_arm(pose.position, xy, G.object_radius, mount, REACH, TOP):
        assert occlusion(K, pose.position, pose.R, xy, yaw, G.object_size, boxes) == NONE
    else:
        assert distance < 1.0  # the shortcut covers everything past a metre
