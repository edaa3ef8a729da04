"""Does the arm's move to a new pose keep the gripper off the object?

The links pass over the object (they are above its top); the palm and the two fingers hang down to the floor and
push whatever they meet. A move from ``q_now`` to a target ``q`` runs each joint at ``arm_joint_speed`` until it
arrives (the actuator law the controller models and the world applies), so at ``s`` seconds into the move::

    q(s) = q_now + clip(q - q_now, -w s, w s),                                                         (S1)

and the gripper at ``q(s)`` is three plates, each the segment along its middle (hand frame: x along the fingers
from the wrist, y across; ``o`` the opening, ``f = FINGER_THICKNESS / 2``, ``p = PALM_THICKNESS / 2``): the palm
from ``(palm_x - p, -(o/2 + 2f))`` to ``(palm_x - p, o/2 + 2f)``, the fingers from ``(palm_x, +-(o/2 + f))`` to
``(palm_x + finger_length, +-(o/2 + f))``. With the object as the disc inscribed in its square at ``r(s)``
(the relative path) its gap to the gripper is::

    gap(s) = min over the plates of dist(r(s), plate's segment) - its half thickness - object_size / 2  (S2)

The inscribed disc, not the cube's half diagonal: an object between the open fingers has 2.5 cm either side of
its faces, which the diagonal's disc would eat to 1.3 cm; a corner may so graze a finger, but the sweeps this
check is for (a finger swung across the object) go centimetres deep.

A move is clear when ``min over s in (0, t_move] of gap(s) >= min(0, gap(0))``: it does not touch the object, or,
touching it already, does not press further in. Without this the arm swung between reach poses, and back to the
ready pose, through an object beside the robot (seed 913 of the hard generator: ten attempts, the object thrown at
up to 1.4 m/s by a finger, 21 s against a 3.4 s optimum).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from services.common.geometry import FINGER_THICKNESS, PALM_THICKNESS

from .arm_kinematics import ArmKinematics

SWEEP_SAMPLES = 8  # poses checked along a move (the arm moves at most 3 rad/s x 1 s; 8 samples: <= 0.4 rad apart)


def gripper_segments(kin: ArmKinematics, q: NDArray[np.float64], opening: float) -> NDArray[np.float64]:
    """The palm and both fingers ``(..., 3, 2, 2)`` (segment, end, xy) in the base frame for joints ``(..., 3)``."""
    g = kin.g
    pts = kin.joint_points(q)
    wrist = pts[..., 2, :]
    phi = np.sum(q, axis=-1)
    ex = np.stack([np.cos(phi), np.sin(phi)], axis=-1)
    ey = np.stack([-np.sin(phi), np.cos(phi)], axis=-1)
    f, p = FINGER_THICKNESS / 2.0, PALM_THICKNESS / 2.0
    x0, x1, side = g.palm_x, g.palm_x + g.finger_length, opening / 2.0 + f
    local = np.array([
        [[x0 - p, -side - f], [x0 - p, side + f]],
        [[x0, side], [x1, side]],
        [[x0, -side], [x1, -side]],
    ])  # fmt: skip
    return wrist[..., None, None, :] + local[..., :1] * ex[..., None, None, :] + local[..., 1:] * ey[..., None, None, :]


def gripper_gap(kin: ArmKinematics, q: NDArray[np.float64], opening: float, obj: NDArray[np.float64]) -> NDArray:
    """Eq. S2: the gap between the object's disc at ``obj (..., 2)`` and the gripper at joints ``q (..., 3)``."""
    seg = gripper_segments(kin, q, opening)
    a, b = seg[..., 0, :], seg[..., 1, :]
    p = np.asarray(obj)[..., None, :]
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, axis=-1) / np.sum(ab * ab, axis=-1), 0.0, 1.0)
    half = np.array([PALM_THICKNESS, FINGER_THICKNESS, FINGER_THICKNESS]) / 2.0
    return (np.linalg.norm(p - (a + t[..., None] * ab), axis=-1) - half).min(axis=-1) - kin.g.object_size / 2.0


def move_clear(
    kin: ArmKinematics,
    q_now: NDArray[np.float64],
    targets: NDArray[np.float64],
    opening: float,
    tau: NDArray[np.float64],
    obj_xy: NDArray[np.float64],
) -> NDArray[np.bool_]:
    """Which moves from ``q_now`` to ``targets (K, 3)`` are clear (module doc), the object at ``obj_xy (M, 2)``
    (base frame) at times ``tau (M,)`` after now; past the path's end it is held at the last sample."""
    q_now = np.asarray(q_now, dtype=float)
    targets = np.atleast_2d(targets)
    w = kin.g.arm_joint_speed
    t_move = np.max(np.abs(targets - q_now), axis=-1) / w  # (K,)
    s = t_move[:, None] * (np.arange(1, SWEEP_SAMPLES + 1) / SWEEP_SAMPLES)  # (K, S)
    step = np.clip(targets[:, None, :] - q_now, -w * s[..., None], w * s[..., None])  # eq. S1
    obj = np.stack([np.interp(s, tau, obj_xy[:, 0]), np.interp(s, tau, obj_xy[:, 1])], axis=-1)
    gaps = gripper_gap(kin, q_now + step, opening, obj)  # (K, S)
    now = float(gripper_gap(kin, q_now, opening, obj_xy[0]))
    return gaps.min(axis=-1) >= min(0.0, now)
