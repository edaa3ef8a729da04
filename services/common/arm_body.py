"""The arm's forward kinematics and its solid parts as boxes: what the camera sees in front of the object.

Forward kinematics in the base frame's x-y plane (``geometry``; mount ``m = [mount_x, 0]``, ``∠a = [cos a,
sin a]``)::

    elbow = m + l1 ∠q1,   wrist = elbow + l2 ∠(q1 + q2),   grasp = wrist + l3 ∠phi,   phi = q1 + q2 + q3

The links run at ``arm_z``. The world builds the arm's URDF from these same numbers (sim/robot_model.py); the
boxes place the parts a camera sees, so perception can tell which pixels of the object the arm hides: the two
links along ``q1`` and ``q1 + q2``, and the hand's parts (bar, palm, cross-piece, the two fingers at
``±(opening / 2 + FINGER_THICKNESS / 2)`` across its axis) fixed in the wrist frame rotated by ``phi``. A box
is its centre, its rotation about z and its full size; ``corners`` gives its eight corners.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .geometry import (
    CROSS_LENGTH,
    FINGER_BOTTOM,
    FINGER_THICKNESS,
    FINGER_TOP,
    LINK_THICKNESS,
    LINK_WIDTH,
    PALM_THICKNESS,
    RobotGeometry,
)
from .planar import unit

_UNIT = np.array([[sx, sy, sz] for sx in (-0.5, 0.5) for sy in (-0.5, 0.5) for sz in (-0.5, 0.5)])


class ArmReading(NamedTuple):
    """The arm's joint readings: (q1, q2, q3) in rad and the finger opening in m."""

    joints: tuple[float, float, float]
    opening: float

    @classmethod
    def of(cls, frame) -> ArmReading | None:
        """The readings a camera frame (``arm``, ``gripper``) carries; None when it carries none."""
        if len(frame.arm) < 3 or frame.gripper is None:
            return None
        return cls(tuple(float(q) for q in frame.arm[:3]), float(frame.gripper))


class Box(NamedTuple):
    centre: np.ndarray  # (3,) m, base frame
    yaw: float  # rad about z
    size: np.ndarray  # (3,) full extents along the box's own x, y, z, m


def corners(box: Box) -> np.ndarray:
    """The box's eight corners, (8, 3), in the frame its centre is given in."""
    return corners_of([box])[0]


def corners_of(boxes: list[Box]) -> np.ndarray:
    """The eight corners of each box, (N, 8, 3)."""
    centres = np.array([b.centre for b in boxes])
    yaws = np.array([b.yaw for b in boxes])
    local = _UNIT[None, :, :] * np.array([b.size for b in boxes])[:, None, :]  # (N, 8, 3)
    c, s = np.cos(yaws)[:, None], np.sin(yaws)[:, None]
    x, y = local[..., 0], local[..., 1]
    turned = np.stack([c * x - s * y, s * x + c * y, local[..., 2]], axis=-1)
    return centres[:, None, :] + turned


def _along(origin: np.ndarray, yaw: float, local) -> np.ndarray:
    """``origin`` plus the vector ``local`` (x, y, z) given in a frame turned by ``yaw`` about z."""
    c, s = math.cos(yaw), math.sin(yaw)
    x, y, z = local
    return origin + np.array([c * x - s * y, s * x + c * y, z])


def joint_points(geometry: RobotGeometry, q) -> np.ndarray:
    """Mount, elbow, wrist and grasp point ``(..., 4, 2)`` for joint vector(s) ``(..., 3)`` (module docstring)."""
    g = geometry
    angles = np.cumsum(np.asarray(q, dtype=float), axis=-1)  # absolute link directions q1, q1+q2, q1+q2+q3
    links = unit(angles) * np.array([g.l1, g.l2, g.l3])[:, None]
    steps = np.concatenate([np.zeros_like(links[..., :1, :]), np.cumsum(links, axis=-2)], axis=-2)
    return np.array([g.mount_x, 0.0]) + steps


def arm_boxes(geometry: RobotGeometry, joints, opening: float) -> list[Box]:
    """The links, the hand and the fingers at joint angles ``joints`` (q1, q2, q3) and finger ``opening`` (m)."""
    g = geometry
    q = np.asarray(joints, dtype=float)[:3]
    a1, a2, phi = (float(a) for a in np.cumsum(q))
    mount, elbow, wrist = (np.array([*point, g.arm_z]) for point in joint_points(g, q)[:3])
    link = (LINK_WIDTH, LINK_THICKNESS)
    finger_h = FINGER_TOP - FINGER_BOTTOM
    finger_z = (FINGER_TOP + FINGER_BOTTOM) / 2.0 - g.arm_z  # below the link plane
    width = g.gripper_open + 2.0 * FINGER_THICKNESS
    px = g.palm_x
    boxes = [
        Box(_along(mount, a1, (g.l1 / 2.0, 0.0, 0.0)), a1, np.array([g.l1, *link])),
        Box(_along(elbow, a2, (g.l2 / 2.0, 0.0, 0.0)), a2, np.array([g.l2, *link])),
        Box(_along(wrist, phi, (px / 2.0, 0.0, 0.0)), phi, np.array([px, *link])),
        Box(_along(wrist, phi, (px - PALM_THICKNESS / 2.0, 0.0, finger_z)), phi,
            np.array([PALM_THICKNESS, width, finger_h])),
        Box(_along(wrist, phi, (px - CROSS_LENGTH / 2.0, 0.0, 0.0)), phi,
            np.array([CROSS_LENGTH, width, LINK_THICKNESS])),
    ]  # fmt: skip
    for side in (1.0, -1.0):
        y = side * (opening / 2.0 + FINGER_THICKNESS / 2.0)
        centre = _along(wrist, phi, (px + g.finger_length / 2.0, y, finger_z))
        boxes.append(Box(centre, phi, np.array([g.finger_length, FINGER_THICKNESS, finger_h])))
    return boxes


def in_world(box: Box, robot_pose) -> Box:
    """The base-frame ``box`` placed for a robot at ``robot_pose`` (x, y, heading)."""
    x, y, heading = robot_pose
    return Box(_along(np.array([x, y, 0.0]), heading, box.centre), box.yaw + heading, box.size)


def arm_bounds(geometry: RobotGeometry) -> tuple[float, float]:
    """(reach, top): the radius about the mount's axis and the height that hold every part of the arm in any
    pose. The wrist is at most ``l1 + l2`` from the mount and the hand is rigid about it, so the hand's farthest
    corner from the wrist (fingers open) plus ``l1 + l2`` bounds it; the links' corners are nearer. No joint
    lifts a part, so the top is the highest corner of any pose."""
    g = geometry
    boxes = arm_boxes(g, (0.0, 0.0, 0.0), g.gripper_open)
    wrist = np.array([g.mount_x + g.l1 + g.l2, 0.0])
    hand = corners_of(boxes[2:])[..., :2] - wrist
    reach = g.l1 + g.l2 + float(np.max(np.hypot(hand[..., 0], hand[..., 1])))
    return reach, float(np.max(corners_of(boxes)[..., 2]))
