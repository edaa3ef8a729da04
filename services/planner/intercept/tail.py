"""The tail chase: catching an object the right-angle capture cannot get in front of, over its tail.

Paper 4.3.3 captures at a right angle to the object's motion, which needs the robot *ahead* of the object.
When the object is nearly as fast as the robot and moving away (the paper's own Fig. 5 case: 16 cm/s against
20 cm/s), getting ahead and turning across its path costs tens of seconds: the robot only gains
``v_max - v_object`` and loses more than that on every turn. The arm can do better: with the fingers pointing
straight ahead (the ready pose, grasp point ``grasp_offset`` ahead of the axle) an object the robot slowly
overtakes enters them from the front, exactly as the capture controller's relative-path rule expects
(fingers against the relative velocity, which points backwards).

The law (a lead pursuit that ends in a speed match):

    aim    = object position predicted ``lead`` ahead,  lead = clip((d - d_tips) / v_max, 0, TAIL_LEAD)
    omega  = turn rate that brings the heading onto the aim (approach.turn_rate_to)
    v      = clip(v_along + approach_speed(e), 0, v_max),   e = d cos(bearing error) - (grasp_offset - TAIL_DEPTH)

``d`` is the axle-to-object distance, ``v_along`` the object's speed along the robot's heading: far away the robot
drives flat out and cuts the object's corners (the lead). From ``d_tips = grasp_offset + finger_length`` on, where
the object's near face meets the finger tips, the lead is zero and the heading points at the object itself: a lead
there aims the gripper's axis beside a turning object and puts a finger tip against its face, where it holds the
robot back and the object never enters. Close, the robot closes the last gap ``e`` with the approach's braking law
on top of the object's speed, so the object ends TAIL_DEPTH inside the gripper's stretched reach, where the arm
takes it without the stretched singularity. Facing more than ALIGN off the aim point the robot turns before
driving. Its known limit (a finger against a circling object's flank) and what was tried against it:
docs/planner.md, "Tail chase".

When to chase the tail rather than drive to a right-angle capture pose is decided on time (:func:`tail_time`):
the earliest T at which a robot driving straight at v_max, after turning to face the object, could put the
object TAIL_DEPTH inside the stretched reach, ``|o(T) - p| - (grasp_offset - TAIL_DEPTH) <= v_max (T - now -
t_turn)``. It is optimistic (the straight line, no accelerating), as the chains' times are not; the planner
therefore asks of a tail chase that it be SWITCH earlier than the chain, and only of an object moving away
(its velocity along the line of sight at least RECEDING of its speed): head on, the object would rush into the
fingers faster than they close.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.common.forecast import ObjectPath
from services.common.geometry import RobotGeometry, RobotLimits
from services.common.planar import unit, wrap
from services.planner.stages.approach import approach_speed, turn_rate_to
from services.planner.types import RobotSnapshot

TAIL_LEAD = 1.0  # s: the farthest ahead on the object's path the pursuit aims
TAIL_DEPTH = 0.05  # m: the object ends this far inside the stretched reach (grasp_offset) ahead of the axle
ALIGN = np.radians(60.0)  # further off the aim than this, turn on the spot first
RECEDING = 0.5  # the object's speed along the line of sight over its speed, at least, for a tail chase


def tail_grasp_offset(geometry: RobotGeometry) -> float:
    """Where, ahead of the axle, the tail chase brings the object to rest relative to the robot."""
    return geometry.grasp_offset - TAIL_DEPTH


@dataclass(frozen=True)
class TailCommand:
    v: float
    omega: float
    aim_xy: np.ndarray  # where the heading is steered
    aim_t: float  # the time the object is predicted there
    heading_goal: float
    gap: float  # m still to close (e above; negative: closer than the goal)
    v_along: float  # m/s, the object's speed along the robot's heading


def tail_chase(now: float, robot: RobotSnapshot, path: ObjectPath, limits: RobotLimits,
               geometry: RobotGeometry) -> TailCommand:  # fmt: skip
    """The tail-chase wish for this tick (the caller limits and guards it)."""
    axle = np.array([robot.x, robot.y])
    obj = path.xy[0]
    d = float(np.hypot(*(obj - axle)))
    lead = float(np.clip((d - geometry.grasp_offset - geometry.finger_length) / limits.v_max, 0.0, TAIL_LEAD))
    aim_xy, _ = path.at(now + lead)
    goal = float(np.arctan2(aim_xy[1] - robot.y, aim_xy[0] - robot.x))
    error = float(wrap(goal - robot.heading))
    bearing_error = float(wrap(np.arctan2(obj[1] - robot.y, obj[0] - robot.x) - robot.heading))
    gap = d * float(np.cos(bearing_error)) - tail_grasp_offset(geometry)
    v_along = float(path.velocity(now, 0.1) @ unit(robot.heading))
    v = float(np.clip(v_along + approach_speed(gap, limits), 0.0, limits.v_max)) if abs(error) <= ALIGN else 0.0
    return TailCommand(v, turn_rate_to(error, limits), aim_xy, now + lead, goal, gap, v_along)


def tail_time(now: float, robot: RobotSnapshot, path: ObjectPath, limits: RobotLimits,
              geometry: RobotGeometry) -> float:  # fmt: skip
    """Optimistic time of a tail capture (module doc); inf when the object is not moving away or the path ends
    before the robot could close up."""
    axle = np.array([robot.x, robot.y])
    los = path.xy[0] - axle
    dist = float(np.hypot(*los))
    vel = path.velocity(now, 0.1)
    speed = float(np.hypot(*vel))
    if path.still or dist < 1e-9 or float(vel @ los) / dist < RECEDING * speed:
        return np.inf
    bearing_error = abs(float(wrap(np.arctan2(los[1], los[0]) - robot.heading)))
    t_turn = bearing_error / limits.turn_rate_max
    gap = np.hypot(*(path.xy - axle).T) - tail_grasp_offset(geometry)
    ok = np.flatnonzero(gap <= limits.v_max * np.maximum(path.t - now - t_turn, 0.0))
    return float(path.t[ok[0]]) if len(ok) else np.inf
