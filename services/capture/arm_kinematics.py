"""Kinematics of the planar 3R arm, in the base frame's x-y plane: forward kinematics is
``services.common.arm_body.joint_points`` (mount, elbow, wrist, grasp point; ``phi = q1 + q2 + q3``).

Inverse kinematics for a grasp point ``g`` and finger direction ``phi``: the wrist is ``w = g - l3 ∠phi``; with
``d = |w - m|`` the elbow angle follows from the law of cosines and the shoulder from the two-link triangle::

    cos q2 = (d² - l1² - l2²) / (2 l1 l2),   q2 = ±acos(.)             (the two elbows)
    q1 = atan2(w - m) - atan2(l2 sin q2, l1 + l2 cos q2),   q3 = phi - q1 - q2

A solution counts when ``|q_i| <= joint_limit`` (angles wrapped to [-pi, pi); the limit is below pi, so the
wrapped angle is the only candidate) and, optionally, when the elbow, wrist and grasp point all stay ahead of a
keep-out line ``x >= keep_out_x`` (the arm runs at base height: swung backwards it would hit the base).
Of the valid elbows the one nearest (max-norm) to a preferred configuration is returned, so a moving arm does not
flip elbows between ticks.

Everything is vectorised: the ``*_batch`` functions take N targets at once, which the controller needs to test
every sample of a predicted path in one call.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from services.common.arm_body import joint_points
from services.common.geometry import RobotGeometry
from services.common.planar import unit, wrap

_EPS = 1e-9  # tolerance on cos q2 and on the limits: the ready pose (q = 0) is exactly at full stretch
READY = np.zeros(3)  # straight ahead: centre of every joint's range, so any reach pose is at most one limit away


class ArmKinematics:
    """FK, analytic IK and the closest reachable finger direction for one robot geometry."""

    def __init__(self, geometry: RobotGeometry, keep_out_x: float | None = None):
        self.g = geometry
        self.mount = np.array([geometry.mount_x, 0.0])
        self.keep_out_x = keep_out_x

    # ------------------------------------------------------------ forward
    def joint_points(self, q: ArrayLike) -> NDArray[np.float64]:
        """Mount, elbow, wrist and grasp point ``(..., 4, 2)`` for joint vector(s) ``(..., 3)``."""
        return joint_points(self.g, q)

    def fk(self, q: ArrayLike) -> tuple[NDArray[np.float64], float]:
        """Grasp point (base frame) and finger direction ``phi = q1 + q2 + q3`` of one joint vector."""
        q = np.asarray(q, dtype=float)
        return self.joint_points(q)[-1], float(wrap(q.sum()))

    # ------------------------------------------------------------ inverse
    def ik(
        self, target: ArrayLike, phi: float, prefer: ArrayLike | None = None, margin: float = 0.0
    ) -> NDArray[np.float64] | None:
        """Joints putting the grasp point at ``target`` with fingers along ``phi``, or None if unreachable.

        ``margin`` shrinks the outer reach of the wrist (keeps the arm off the stretched singularity).
        """
        q, ok = self.ik_batch(np.reshape(target, (1, 2)), np.array([phi]), prefer, margin)
        return q[0] if ok[0] else None

    def ik_batch(
        self, targets: ArrayLike, phis: ArrayLike, prefer: ArrayLike | None = None, margin: float = 0.0
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """IK of N targets ``(N, 2)`` with directions ``(N,)``: joints ``(N, 3)`` and a validity mask ``(N,)``."""
        targets, phis = np.asarray(targets, dtype=float), np.asarray(phis, dtype=float)
        prefer = READY if prefer is None else np.asarray(prefer, dtype=float)
        l1, l2 = self.g.l1, self.g.l2
        w = targets - self.g.l3 * unit(phis) - self.mount
        d = np.hypot(w[:, 0], w[:, 1])
        cos_q2 = (d**2 - l1**2 - l2**2) / (2.0 * l1 * l2)
        in_reach = (np.abs(cos_q2) <= 1.0 + _EPS) & (d <= l1 + l2 - margin + _EPS)
        best_q = np.zeros((len(phis), 3))
        best_cost = np.full(len(phis), np.inf)
        for elbow in (1.0, -1.0):
            q2 = elbow * np.arccos(np.clip(cos_q2, -1.0, 1.0))
            q1 = np.arctan2(w[:, 1], w[:, 0]) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
            q = wrap(np.stack([q1, q2, phis - q1 - q2], axis=-1))
            ok = in_reach & self._admissible(q)
            cost = np.where(ok, np.max(np.abs(q - prefer), axis=-1), np.inf)
            better = cost < best_cost
            best_q[better], best_cost[better] = q[better], cost[better]
        return best_q, np.isfinite(best_cost)

    def _admissible(self, q: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Joint limits, and every arm point except the mount ahead of the keep-out line."""
        ok = np.all(np.abs(q) <= self.g.joint_limit + _EPS, axis=-1)
        if self.keep_out_x is not None:
            ok &= np.all(self.joint_points(q)[..., 1:, 0] >= self.keep_out_x - _EPS, axis=-1)
        return ok

    # ------------------------------------------------------------ closest reachable direction
    def closest_reachable_phi(
        self,
        target: ArrayLike,
        phi_desired: float,
        max_error: float = math.pi,
        prefer: ArrayLike | None = None,
        margin: float = 0.0,
    ) -> tuple[float, NDArray[np.float64]] | None:
        """The finger direction nearest ``phi_desired`` (within ``max_error``) at which ``target`` is reachable.

        Returns ``(phi, joints)``, or None when no direction within ``max_error`` reaches the point. The
        difference ``phi_desired - phi`` is the heading error the arm cannot take up itself: the robot's share.
        """
        phi, q, ok = self.closest_reachable_phi_batch(
            np.reshape(target, (1, 2)), np.array([phi_desired]), max_error, prefer, margin
        )
        return (float(phi[0]), q[0]) if ok[0] else None

    def closest_reachable_phi_batch(
        self,
        targets: ArrayLike,
        phis_desired: ArrayLike,
        max_error: float = math.pi,
        prefer: ArrayLike | None = None,
        margin: float = 0.0,
        step: float = math.radians(1.0),
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
        """Vectorised :meth:`closest_reachable_phi`: ``phi (N,)``, ``joints (N, 3)``, ``ok (N,)``.

        The reachable directions of a point form intervals, so a grid of offsets ``0, ±step, ±2 step, ...``
        (in order of size) finds the nearest interval; bisection between the first valid offset and its invalid
        neighbour towards zero then locates the interval's edge to ``step / 2**6``.
        """
        targets = np.asarray(targets, dtype=float)
        want = np.asarray(phis_desired, dtype=float)
        n_steps = max(math.floor(max_error / step), 0)
        ks = np.arange(1, n_steps + 1)
        offsets = np.concatenate([[0.0], np.stack([ks, -ks], axis=-1).ravel() * step])  # by |offset|
        n, m = len(want), len(offsets)
        _, valid = self.ik_batch(np.repeat(targets, m, axis=0), (want[:, None] + offsets).ravel(), prefer, margin)
        valid = valid.reshape(n, m)
        ok = valid.any(axis=1)
        hit = offsets[np.argmax(valid, axis=1)]  # first valid offset of each row (0 where none)
        good = hit.copy()
        edge = np.flatnonzero(ok & (hit != 0.0))  # rows whose nearest direction is an interval's edge
        g, b = hit[edge], hit[edge] - np.sign(hit[edge]) * step  # b: invalid neighbour one step nearer zero
        for _ in range(6):
            mid = 0.5 * (g + b)
            _, mid_ok = self.ik_batch(targets[edge], want[edge] + mid, prefer, margin)
            g, b = np.where(mid_ok, mid, g), np.where(mid_ok, b, mid)
        good[edge] = g
        phi = wrap(want + good)
        q, q_ok = self.ik_batch(targets, phi, prefer, margin)
        return phi, q, ok & q_ok
