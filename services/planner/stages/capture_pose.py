"""The capture pose of paper 4.3.3 (eq. 33-34): robot at a right angle to the object's motion, grasp point
5 cm in front of the object on its path. Shared by the planners, the closed-loop check and the oracle."""

from __future__ import annotations

import numpy as np

from services.common.forecast import STILL_SPEED
from services.common.planar import unit, wrap

CAPTURE_LEAD = 0.05  # m: the grasp point waits this far ahead of the object (paper 4.3.3)
TURN_EPS = np.radians(0.5)  # rad/s: below this the turn direction of eq. 33-34 is undecided


def capture_point(xy, heading, speed=1.0):
    """c = object position + 5 cm along its heading (broadcasts).

    Along the tangent rather than the arc: for turn radii >= 0.4 m the two differ by < 3 mm at 5 cm.
    A (nearly) still object is its own capture point.
    """
    lead = np.where(np.asarray(speed) >= STILL_SPEED, CAPTURE_LEAD, 0.0)
    return np.asarray(xy, dtype=float) + lead[..., None] * unit(heading)


def right_angle_headings(object_heading):
    """The two headings at a right angle to the object's motion: (heading - 90 deg, heading + 90 deg)."""
    h = np.asarray(object_heading, dtype=float)
    return wrap(h - np.pi / 2), wrap(h + np.pi / 2)


def side_of(robot_xy, object_xy, object_heading) -> float:
    """+1 if the robot is left of the object's line of motion, -1 if right (0 counts as left)."""
    d = np.asarray(robot_xy, dtype=float) - np.asarray(object_xy, dtype=float)
    u = unit(object_heading)
    return 1.0 if u[0] * d[1] - u[1] * d[0] >= 0.0 else -1.0


def capture_heading(object_heading: float, turn_rate: float, robot_side: float) -> float:
    """Eq. 33-34: theta_n = predicted angle - 90 deg if it increases, + 90 deg if it decreases.

    With no clear turn (|turn_rate| < TURN_EPS) the robot keeps the side it is on: left of the object's
    motion means facing right of it (- 90 deg), which is also what eq. 33 gives for a left turn, so the rule
    is continuous as a gentle left turn straightens out with the robot on the inside.
    """
    if turn_rate > TURN_EPS:
        sign = -1.0
    elif turn_rate < -TURN_EPS:
        sign = 1.0
    else:
        sign = -1.0 if robot_side > 0 else 1.0
    return float(wrap(object_heading + sign * np.pi / 2))


def grasp_point(x, y, heading, grasp_offset: float) -> np.ndarray:
    """The ready-pose grasp point, grasp_offset ahead of the axle midpoint."""
    return np.stack([x, y], axis=-1) + grasp_offset * unit(heading)


def axle_for_grasp(grasp_xy, heading, grasp_offset: float) -> np.ndarray:
    """The axle midpoint that puts the ready-pose grasp point at grasp_xy with the given heading."""
    return np.asarray(grasp_xy, dtype=float) - grasp_offset * unit(heading)
