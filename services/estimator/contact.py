"""Interaction-aware process noise: while the robot may be touching the object, the object may be pushed.

The object is a dynamic body; in the end game the robot's base, fingers and palm push it. A push sets the object's
velocity towards that of the contact point within a fraction of a second: a step of speed up to the robot's
v_max (0.2 m/s) and of course up to a right angle, where the random walks of eq. 12-13 assume steps of
sqrt(q dt) (3 mm/s per 10 ms at q_speed 1e-3). Unmodelled, the filter stays sure of a motion that is no longer
true, and its NEES climbs far above 5 for the whole contact (docs/estimator.md, "Contact").

The estimator knows where the robot was at each exposure (``Detection.robot_pose``), so it can tell when a push
is possible: the gap g between the object's disc at the track's position and the robot's body (its base box or
the arm's envelope about the mount, ``RobotGeometry.interaction_gap``). Each prediction over an interval ending
at a stamp where the robot is that close scales the process noise:

    kappa = max(kappa_M, kappa_C)   if g <= g_C,   else kappa_M                                  (I1)

with kappa_M the manoeuvre scale (``manoeuvre``, M3) and kappa_C ``contact_q_scale``. The order of kappa_C: a
random walk of density q reaches a step dv after about tau = dv^2 / q; a step of the robot's v_max, followed
within tau = 1 s, needs q_v = 0.04 m^2/s^3, 40 times q_speed; a course step of 1 rad within 1 s needs (turn
chain, heading variance q_w tau^3 / 3) q_w = 3 rad^2/s^3, 90 times q_turn_rate. The default is tuned on
replays and closed-loop episodes (docs/estimator.md). Far from the robot (or without its pose) kappa is the
manoeuvre scale alone, so the filter is the same bit for bit.

Pure function of Python floats (it runs before every prediction).
"""

from __future__ import annotations

import math

from services.common.geometry import RobotGeometry


def gap(geometry: RobotGeometry, observer: tuple[float, float, float] | None, xy: tuple[float, float]) -> float:
    """g of (I1): the robot-object gap, m (+inf without an observer pose)."""
    if observer is None:
        return math.inf
    return float(geometry.interaction_gap(observer[0], observer[1], observer[2], xy))


def q_scale(manoeuvre_scale: float, touching: bool, contact_scale: float) -> float:
    """(I1): the process-noise scale of a prediction, ``touching`` when g <= g_C."""
    return max(manoeuvre_scale, contact_scale) if touching else manoeuvre_scale
