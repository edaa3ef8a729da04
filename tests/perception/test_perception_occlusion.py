"""The occlusion model's shortcuts: where no ray to the object can pass the arm, and where the image border cuts
nothing, projecting gives nothing."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from services.common.arm_body import arm_bounds, arm_boxes, corners_of, in_world
from services.common.camera import Intrinsics
from services.common.geometry import RobotGeometry
from services.perception.camera_model import camera_pose, pan_tilt_towards
from services.perception.ground import project_point
from services.perception.occlusion import NONE, SUPERSAMPLE, beyond_the_arm, cube_corners, occlusion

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


@settings(max_examples=300, deadline=None)
@given(distance=st.floats(0.25, 3.0), bearing=st.floats(-1.2, 1.2), yaw=st.floats(-math.pi, math.pi),
       aim=st.floats(-0.8, 0.8), tilt=st.floats(-1.0, 0.0))  # fmt: skip
def test_the_border_shortcut_only_skips_objects_wholly_in_view(distance, bearing, yaw, aim, tilt):
    """``occlusion`` with no arm answers "nothing cut" without a raster only when the cube's silhouette is inside
    the image; when it reaches past the border the raster's visible share says so."""
    robot = (0.0, 0.0, 0.0)
    xy = (distance * math.cos(bearing), distance * math.sin(bearing))
    pose = camera_pose(robot, max(-G.pan_limit, min(G.pan_limit, bearing + aim)), max(G.tilt_min, tilt), G)
    u, v, in_front = project_point(cube_corners(xy, yaw, G.object_size), K, pose.position, pose.R)
    if not np.all(in_front):
        return
    inside = u.min() >= -0.5 and u.max() <= K.width - 0.5 and v.min() >= -0.5 and v.max() <= K.height - 0.5
    occ = occlusion(K, pose.position, pose.R, xy, yaw, G.object_size, [], (K.width, K.height))
    if inside:
        assert occ == NONE
    else:
        cell = 1.0 / SUPERSAMPLE  # the raster's resolution: a cut finer than a cell is not seen
        past = u.min() < -0.5 - cell or u.max() > K.width - 0.5 + cell or v.min() < -0.5 - cell
        past = past or v.max() > K.height - 0.5 + cell
        in_view = u.max() > -0.5 and u.min() < K.width - 0.5 and v.max() > -0.5 and v.min() < K.height - 0.5
        if past and in_view:
            assert occ.visible_fraction < 1.0  # partly past the border
