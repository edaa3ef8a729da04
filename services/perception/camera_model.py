"""The pinhole camera on the robot's pan/tilt head: intrinsics, the camera pose, and pointing.

**Intrinsics.** ``u = fx * x / z + cx``, ``v = fy * y / z + cy`` in the OpenCV camera frame (x right, y down,
z forward along the optical axis). Integer pixel coordinates are pixel centres, so an image ``W`` pixels wide
spans ``u`` in ``[-0.5, W - 0.5]`` and its centre is ``cx = (W - 1) / 2``; a vertical field of view ``phi``
gives ``fy = (H / 2) / tan(phi / 2)`` (square pixels: ``fx = fy``). This is the projection a renderer with the
same vertical field of view and aspect ratio produces.

**Head kinematics** (``RobotGeometry``; base frame x forward, y left, z up). The pan axis is vertical through
the mast at ``(mast_x, 0)``; the tilt axis is horizontal at ``camera_height``; the optical centre sits
``camera_forward`` ahead of the tilt axis *on the optical axis*. With ``Rz``/``Ry`` the right-handed rotations
about z and y, the camera-to-base rotation is

    R_head(pan, tilt) = Rz(pan) . Ry(-tilt) . R_opt,    R_opt = [[0, 0, 1], [-1, 0, 0], [0, -1, 0]]

(``R_opt`` sends the optical axis z to base x, image-right x to base -y, image-down y to base -z; ``Ry(-tilt)``
because negative tilt looks down; positive pan turns left). For a robot at ``(x, y, theta)`` the camera-to-
world rotation is ``R = Rz(theta) . R_head`` and the optical centre is

    p = (x, y, 0) + Rz(theta) (mast_x, 0, camera_height) + camera_forward * R[:, 2].

Since the optical centre lies on the optical axis through the pan/tilt pivot, pointing the axis at a point
from the pivot (``pan_tilt_towards``) is exact, whatever the distance.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from services.common.geometry import RobotGeometry

R_OPT = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])

Pose2D = tuple[float, float, float]  # x m, y m, heading rad (from +x, counter-clockwise)


class CameraPose(NamedTuple):
    position: np.ndarray  # (3,) optical centre in the world, m
    R: np.ndarray  # (3, 3) camera-frame vectors -> world-frame vectors


def rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def head_rotation(pan: float, tilt: float) -> np.ndarray:
    """Camera frame -> robot base frame at the given pan/tilt (radians)."""
    return rot_z(pan) @ rot_y(-tilt) @ R_OPT


def pivot_position(robot_pose: Pose2D, geometry: RobotGeometry) -> np.ndarray:
    """The pan/tilt pivot (where the pan axis meets the tilt axis) in the world."""
    x, y, theta = robot_pose
    return np.array([x, y, 0.0]) + rot_z(theta) @ np.array([geometry.mast_x, 0.0, geometry.camera_height])


def camera_pose(robot_pose: Pose2D, pan: float, tilt: float, geometry: RobotGeometry) -> CameraPose:
    """Optical centre and camera-to-world rotation for the robot pose and head angles (module docstring)."""
    R = rot_z(robot_pose[2]) @ head_rotation(pan, tilt)
    return CameraPose(pivot_position(robot_pose, geometry) + geometry.camera_forward * R[:, 2], R)


def direction_angles(direction: np.ndarray) -> tuple[float, float]:
    """(pan, tilt) that point the optical axis along ``direction`` given in the robot base frame."""
    dx, dy, dz = direction
    return math.atan2(dy, dx), math.atan2(dz, math.hypot(dx, dy))


def pan_tilt_towards(point: np.ndarray, robot_pose: Pose2D, geometry: RobotGeometry) -> tuple[float, float]:
    """Head angles that centre the world ``point`` in the image (unlimited; pan in (-pi, pi])."""
    offset = np.asarray(point, float) - pivot_position(robot_pose, geometry)
    return direction_angles(rot_z(-robot_pose[2]) @ offset)
