"""Track initiation: position and velocity from the first few measurements.

Before a track exists there is no velocity, so the first points are fitted with a straight line at constant
velocity, z_i = p + v (t_i - t_last) + noise_i, by weighted least squares (weights R_i^-1). With two points
this is the classic two-point initialisation (p = z_2, v = (z_2 - z_1) / dt); more points average the noise
down. The fit's covariance (A^T W A)^-1 is the initial uncertainty; the filters then map [p, v] to their own
state (``models.polar_state`` for the turn-rate model: heading and speed from the displacement, turn rate 0).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

Point = tuple[float, np.ndarray, np.ndarray]  # (stamp, z (2,), R (2, 2))


def fit_position_velocity(points: Sequence[Point], strategy: str) -> tuple[np.ndarray, np.ndarray]:
    """[x, y, vx, vy] at the last point's stamp and its covariance (4, 4).

    ``strategy`` "two_point" uses the first and last point only; "least_squares" uses them all.
    """
    if strategy == "two_point":
        points = (points[0], points[-1])
    t_last = points[-1][0]
    normal = np.zeros((4, 4))
    rhs = np.zeros(4)
    for stamp, z, R in points:
        A = np.hstack((np.eye(2), (stamp - t_last) * np.eye(2)))  # d z_i / d [p, v]
        AtW = A.T @ np.linalg.inv(R)
        normal += AtW @ A
        rhs += AtW @ z
    cov = np.linalg.inv(normal)
    return cov @ rhs, 0.5 * (cov + cov.T)


def span(points: Sequence[Point]) -> float:
    """Time between the first and the last point."""
    return points[-1][0] - points[0][0]
