"""Track initiation: position and velocity from the first few measurements.

Before a track exists there is no velocity, so the first points are fitted with a straight line at constant
velocity, z_i = p + v (t_i - t_last) + noise_i, by weighted least squares (weights R_i^-1). With two points
this is the classic two-point initialisation (p = z_2, v = (z_2 - z_1) / dt); more points average the noise
down. The fit's covariance (A^T W A)^-1 is the initial uncertainty; the filters then map [p, v] to their own
state (``models.polar_state`` for the turn-rate model: heading and speed from the displacement, turn rate 0).

The fit is trusted only if the line explains the points (eq. T1): its weighted residual

    chi2 = sum_i r_i^T R_i^-1 r_i,   r_i = z_i - (p + v (t_i - t_last)),   chi-square in 2 N - 4 dof,

is under the dof's quantile at ``init_fit_probability``. A step in the points (a detector that re-anchors on the
whole view after a first template cut by the image border, or a first point off by centimetres) fitted by a
line gives a velocity that is the step's, with a covariance that knows nothing of it: the first estimates of
such tracks had heading errors of 0.5-3 rad at a stated std of 0.05 rad. ``consistent_tail`` drops the oldest
points until the rest are explained (a turn at 25 deg/s over 0.5 s leaves a line by 2 mm: well inside).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.special import gammaincinv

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


def fit_residual(points: Sequence[Point], x: np.ndarray) -> float:
    """The weighted residual chi2 of eq. T1 of the constant-velocity line ``x`` = [p, v] at the last stamp."""
    t_last = points[-1][0]
    total = 0.0
    for stamp, z, R in points:
        r = z - (x[:2] + (stamp - t_last) * x[2:])
        total += float(r @ np.linalg.solve(R, r))
    return total


def chi_square_quantile(probability: float, dof: int) -> float:
    """The chi-square quantile: 2 P^-1(dof / 2, probability), P the regularised lower incomplete gamma function.

    scipy.stats.chi2.ppf's own formula, bit for bit, without importing scipy.stats (about 1 s of start-up)."""
    return float(2.0 * gammaincinv(dof / 2, probability))


def consistent_tail(points: Sequence[Point], probability: float) -> tuple[Point, ...]:
    """The longest newest run of ``points`` that a least-squares line explains (eq. T1), at least 3 points (the
    fewest with residual dof); fewer than that is returned as the newest points alone, to wait for more."""
    points = tuple(points)
    while len(points) >= 3:
        x, _ = fit_position_velocity(points, "least_squares")
        if fit_residual(points, x) <= chi_square_quantile(probability, 2 * len(points) - 4):
            return points
        points = points[1:]
    return points


def span(points: Sequence[Point]) -> float:
    """Time between the first and the last point."""
    return points[-1][0] - points[0][0]
