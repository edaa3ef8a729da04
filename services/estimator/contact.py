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

Two ways to apply kappa (``contact_mode``):

- "filter": the filter's own prediction uses kappa Q. Its gain rises with it, so its state follows a push, but
  also every detection's noise: the course and turn rate it hands the planner jitter while the robot hovers
  near the object, and in the closed loop some captures came later (docs/estimator.md).
- "covariance": the filter keeps its gain (its state, and all the loop does with it, unchanged bit for bit) and
  reports the covariance that gain's error really has if the object is pushed: the covariance analysis of a
  suboptimal filter (Gelb 1974, ch. 7). A second covariance C is carried beside the filter's P, started from P at
  the first prediction in reach, propagated with the scaled noise and corrected with the filter's gain
  K = P^- H^T (H P^- H^T + R)^-1:

      C^- = Phi C Phi^T + kappa Q,   C = (I - K H) C^- (I - K H)^T + K R K^T                     (I2)

  (Phi the model's Jacobian at the prior state, also for the UKF). Away from the robot kappa = kappa_M and C
  converges back to P at the filter's own rate. The NIS gate and the lost test keep using P.

Pure functions (they run before every prediction).
"""

from __future__ import annotations

import math

import numpy as np

from services.common.geometry import RobotGeometry

from .covariance import guarded
from .filters import MEAS_DIM, symmetric


def gap(geometry: RobotGeometry, observer: tuple[float, float, float] | None, xy: tuple[float, float]) -> float:
    """g of (I1): the robot-object gap, m (+inf without an observer pose)."""
    if observer is None:
        return math.inf
    return float(geometry.interaction_gap(observer[0], observer[1], observer[2], xy))


def q_scale(manoeuvre_scale: float, touching: bool, contact_scale: float) -> float:
    """(I1): the process-noise scale of a prediction, ``touching`` when g <= g_C."""
    return max(manoeuvre_scale, contact_scale) if touching else manoeuvre_scale


def corrected(P_prior: np.ndarray, C_prior: np.ndarray, R: np.ndarray, gain_scale=None) -> np.ndarray:
    """(I2)'s correction: C after a measurement of covariance R applied with the gain of the filter's P^-
    (its rows scaled by ``gain_scale`` as the filter scaled them, ``filters._CtrvFilter.gain_scale``)."""
    n = len(C_prior)  # P_prior may pack more after its first n x n block (the IMM's modes, imm.py)
    S = P_prior[:MEAS_DIM, :MEAS_DIM] + R
    K = np.linalg.solve(S, P_prior[:MEAS_DIM, :n]).T  # P H^T S^-1 (S symmetric)
    if gain_scale is not None:
        K = K * gain_scale[:, None]
    I_KH = np.eye(n)
    I_KH[:, :MEAS_DIM] -= K
    C = I_KH @ C_prior @ I_KH.T + K @ R @ K.T
    return guarded(np.zeros(len(C)), symmetric(C))[1]
