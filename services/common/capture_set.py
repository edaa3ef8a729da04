"""The numbers of the graspable set: where the open gripper can take the object, in the base frame.

One home for what the capture service's grasp test (services/capture/grasp.py ``graspable``), the planners that
aim at a graspable meeting and the computed optimum (deploy/optimum.py) must agree on. Pure numbers, no solver.

The set (docs/planner.md, "The graspable set"): the object at base-frame ``r`` moving at relative velocity ``u``
is graspable when some arm joints ``q`` put the grasp point on ``r`` with the fingers within ``max_phi_error``
of pointing against ``u``, every joint within ``joint_limit``, the wrist ``margin`` inside the two-link reach,
elbow, wrist and grasp point ahead of ``keep_out_x`` (the base's front face plus ``arm_clearance``), the object
centre at ``x >= object_min_x`` (clear of the base), and ``|u| >= min_rel_speed`` (it enters by itself).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .geometry import RobotGeometry


@dataclass(frozen=True)
class GraspTolerances:
    """The capture service's tolerances that shape the set (defaults of ``CaptureParams``, kept here once)."""

    max_phi_error: float = math.radians(20.0)  # rad: the 2.5 cm finger clearance allows ~26 deg of drift
    reach_margin: float = 0.01  # m: wrist kept this far inside the arm's outer reach
    arm_clearance: float = 0.01  # m: arm points kept ahead of the base's front face
    object_clearance: float = 0.01  # m: object kept this far ahead of the base's front face
    min_rel_speed: float = 0.01  # m/s: slower than this relative to the gripper the object does not enter


@dataclass(frozen=True)
class CaptureSet:
    """The graspable set's numbers for one robot (SI units, radians, base frame)."""

    mount_x: float
    l1: float
    l2: float
    l3: float
    joint_limit: float
    margin: float
    keep_out_x: float
    object_min_x: float
    max_phi_error: float
    min_rel_speed: float

    @classmethod
    def of(cls, geometry: RobotGeometry, tol: GraspTolerances | None = None) -> CaptureSet:
        tol = tol or GraspTolerances()
        front = 0.5 * geometry.base_length
        return cls(
            mount_x=geometry.mount_x,
            l1=geometry.l1,
            l2=geometry.l2,
            l3=geometry.l3,
            joint_limit=geometry.joint_limit,
            margin=tol.reach_margin,
            keep_out_x=front + tol.arm_clearance,
            object_min_x=front + 0.5 * geometry.object_size + tol.object_clearance,
            max_phi_error=tol.max_phi_error,
            min_rel_speed=tol.min_rel_speed,
        )

    @property
    def wrist_reach(self) -> float:
        """Farthest the wrist may be from the mount: the two-link reach less the margin."""
        return self.l1 + self.l2 - self.margin
