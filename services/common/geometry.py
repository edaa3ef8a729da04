"""The robot's description: its geometry, its drive limits and its footprint, shared by every process.

Pure data (no pybullet), so services read it the way a real stack reads its robot description; the world builds
its URDF from the same numbers.

Frames (ROS REP 103): the *base frame* has its origin on the ground under the axle midpoint, x forward,
y left, z up. Robot poses everywhere are poses of this frame (paper eq. 1-5, 23-25).

The arm is a planar 3R arm whose three joints all turn about vertical axes, mounted at the front of the base:

    grasp point = mount + l1 ∠ q1 + l2 ∠ (q1 + q2) + l3 ∠ (q1 + q2 + q3)      (in the base frame's x-y plane)

The links run at ``arm_z`` (above the object's top, so the object passes under them); two parallel fingers hang
down from the wrist, straddling heights 0.005..0.06 m, separated across the wrist's axis, and point along
``phi = q1 + q2 + q3``. The object enters between the finger tips moving in the direction ``phi + pi`` and
stops against the palm; the grasp point is the midpoint between the fingers, ``l3`` beyond the wrist joint.
In the *ready* pose (q = 0) the arm points straight ahead, so the grasp point lies ``grasp_offset`` ahead of the
axle midpoint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

FINGER_THICKNESS = 0.008  # m: the finger plates (sim/robot_model.py builds them; the capture service's sweep check)
PALM_THICKNESS = 0.01  # m: the palm plate, behind its face (``RobotGeometry.palm_x``)
FINGER_BOTTOM = 0.005  # m above the ground: the finger and palm plates span FINGER_BOTTOM..FINGER_TOP
FINGER_TOP = 0.06
LINK_THICKNESS = 0.012  # m: the arm's link bars (and the hand's), centred at ``arm_z``
LINK_WIDTH = 0.025  # m: their width across the link
CROSS_LENGTH = 0.015  # m: the hand's cross-piece along the hand, ending at the palm's face, the gripper's width


@dataclass(frozen=True)
class RobotGeometry:
    wheel_base: float = 0.30  # m, distance between the wheels' contact points (paper's L)
    wheel_radius: float = 0.05
    wheel_width: float = 0.025
    base_length: float = 0.34
    base_width: float = 0.22
    base_height: float = 0.08
    base_clearance: float = 0.03  # bottom of the base above the ground
    mast_x: float = -0.08  # mast position in the base frame
    camera_height: float = 0.45  # tilt axis height above the ground
    camera_forward: float = 0.03  # camera optical centre ahead of the tilt axis
    pan_limit: float = math.radians(170.0)  # |pan| <= pan_limit, pan 0 = straight ahead, positive = left
    tilt_min: float = math.radians(-70.0)  # negative tilt looks down
    tilt_max: float = math.radians(20.0)
    pan_tilt_speed: float = 2.0  # rad/s, both joints
    mount_x: float = 0.19  # arm mount (first joint axis) in the base frame
    arm_z: float = 0.075  # height of the arm links
    l1: float = 0.12
    l2: float = 0.10
    l3: float = 0.06  # wrist joint to the grasp point between the fingers
    joint_limit: float = math.radians(150.0)  # |q_i| <= joint_limit for the three arm joints
    arm_joint_speed: float = 3.0  # rad/s
    finger_length: float = 0.08
    gripper_open: float = 0.11  # m between the fingers when open
    gripper_speed: float = 0.2  # m/s finger closing speed (both together)
    object_size: float = 0.06  # edge of the cubic object; the finger gap when holding it

    @property
    def half_track(self) -> float:
        """b = L / 2: the lever of each wheel about the axle midpoint."""
        return self.wheel_base / 2.0

    @property
    def grasp_offset(self) -> float:
        """Distance from the axle midpoint to the grasp point in the ready pose (arm straight ahead)."""
        return self.mount_x + self.l1 + self.l2 + self.l3

    @property
    def capture_offset(self) -> float:
        """Distance from the axle midpoint to the grasp point in the *capture pose* the planners drive to.

        In the capture pose (paper 4.3.3) the robot faces the object's path at a right angle, so the object
        crosses in front of it sideways and the fingers must point across the heading (``phi = ±90 deg``). The
        ready pose cannot do that (fully stretched, the fingers point ahead); with the fingers across, the wrist
        is ``l3`` to the side of the grasp point, so the grasp point reaches at most
        ``mount_x + sqrt((l1 + l2)² - l3²) = 0.40 m`` ahead. 0.33 m puts the wrist at 69 % of the arm's reach
        (q2 ≈ 94 deg, far from both singularities), leaves the arm 7 cm to reach further and 12 cm to take back
        (the object centre must stay ahead of the base's front, x >= 0.21 m), and keeps the crossing object
        0.12 m from the base: more than the planners' 5 cm clearance.
        """
        return self.mount_x + 0.14

    @property
    def reach_max(self) -> float:
        """The farthest the open gripper's grasp point can be from the axle midpoint (the oracle's r)."""
        return self.mount_x + self.l1 + self.l2 + self.l3 + self.gripper_open / 2.0

    @property
    def base_half(self) -> tuple[float, float]:
        """Half length and half width of the base box, centred on the axle midpoint."""
        return self.base_length / 2.0, self.base_width / 2.0

    @property
    def palm_x(self) -> float:
        """The palm's face, from the wrist along the fingers: the object's back face when its centre is at the
        grasp point (``l3`` beyond the wrist). The fingers run from here ``finger_length`` on."""
        return self.l3 - self.object_size / 2.0

    @property
    def object_radius(self) -> float:
        """The cubic object seen as the disc around it, whatever its yaw: half its diagonal."""
        return self.object_size / 2.0 * math.sqrt(2.0)

    def base_gap(self, x, y, heading, obj_xy) -> np.ndarray:
        """Gap between the base box at pose(s) (x, y, heading) and the object's disc at ``obj_xy`` (negative:
        overlap); broadcasts over poses and points. The arm and gripper in front are not part of the box: the
        object passes under the links into the fingers."""
        dx = np.asarray(obj_xy)[..., 0] - x
        dy = np.asarray(obj_xy)[..., 1] - y
        c, s = np.cos(heading), np.sin(heading)
        fx, fy = np.abs(c * dx + s * dy), np.abs(-s * dx + c * dy)
        half_length, half_width = self.base_half
        ex, ey = np.maximum(fx - half_length, 0.0), np.maximum(fy - half_width, 0.0)
        return np.hypot(ex, ey) - self.object_radius

    @property
    def arm_envelope(self) -> float:
        """Radius about the arm mount that holds the fingers in any arm pose: l1 + l2 to the wrist, then the
        farthest finger point, ``finger_length`` along the fingers and half the open gap across them."""
        return self.l1 + self.l2 + math.hypot(self.finger_length, self.gripper_open / 2.0)

    @property
    def interaction_radius(self) -> float:
        """Farthest the object's centre can be from the axle midpoint while ``interaction_gap`` <= 0: the farther
        of the base's corner and the arm envelope's far edge, plus the object's radius. So ``interaction_gap`` >=
        distance - this, a cheap test that the robot is far away."""
        half_length, half_width = self.base_half
        return max(math.hypot(half_length, half_width), self.mount_x + self.arm_envelope) + self.object_radius

    def interaction_gap(self, x, y, heading, obj_xy) -> np.ndarray:
        """Gap between the object's disc at ``obj_xy`` and the nearest part of the robot at pose (x, y, heading)
        that could touch it: the base box (``base_gap``) or the arm's envelope about its mount, whatever the
        joints (``arm_envelope``). Above 0 the robot cannot be touching the object; at or below 0 it may (the
        envelope is conservative: the links pass over the object, only the fingers and palm push it)."""
        c, s = np.cos(heading), np.sin(heading)
        mx, my = x + self.mount_x * c, y + self.mount_x * s
        arm = np.hypot(np.asarray(obj_xy)[..., 0] - mx, np.asarray(obj_xy)[..., 1] - my)
        arm_gap = arm - self.arm_envelope - self.object_radius
        return np.minimum(self.base_gap(x, y, heading, obj_xy), arm_gap)


@dataclass(frozen=True)
class RobotLimits:
    """Paper eq. 26-27: |v| <= v_max, |a| <= a_max, on each wheel; the wheel base L of eq. 2/5.

    Built from a :class:`RobotGeometry` (:meth:`of`), so the wheel base has one home.
    """

    v_max: float
    a_max: float
    wheel_base: float

    @classmethod
    def of(cls, geometry: RobotGeometry, v_max: float, a_max: float) -> RobotLimits:
        return cls(v_max=v_max, a_max=a_max, wheel_base=geometry.wheel_base)

    @property
    def half_track(self) -> float:
        """b = L / 2, each wheel's lever about the axle midpoint."""
        return self.wheel_base / 2.0

    @property
    def turn_rate_max(self) -> float:
        """The fastest turn on the spot: both wheels at v_max, omega = v_max / b."""
        return self.v_max / self.half_track

    @property
    def turn_accel_max(self) -> float:
        """The quickest change of turn rate on the spot: both wheels at a_max, omega' = a_max / b."""
        return self.a_max / self.half_track
