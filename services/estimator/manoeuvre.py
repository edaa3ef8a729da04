"""Manoeuvre detection from the innovations' bias, and the process-noise scale it sets.

A random-walk model (eq. 12-13) spreads a change of speed or turn rate over time; the object's real changes
are sudden (a new leg, a push by the robot). After one, the filter is sure of a state that is no longer true:
its innovations stop averaging zero and its NEES climbs far above the state dimension until the random walk
catches up. Measurement noise that is merely larger than stated does the opposite: the innovations grow but
stay white. So the *mean* of the innovations tells a manoeuvre apart (adaptive R, ``adaptive``, answers the
second case from their square).

Each accepted innovation y with covariance S = H P^- H^T + R (eq. 20) is whitened, w = L^-1 y with L L^T = S
(N(0, I) for a consistent filter), and averaged with a fading memory of factor alpha:

    m_k = alpha m_{k-1} + (1 - alpha) w_k                                                    (M1)

For white w the stationary covariance of m is (1 - alpha) / (1 + alpha) I, so

    d_k = (1 + alpha) / (1 - alpha) |m_k|^2                                                  (M2)

is chi-square with 2 degrees of freedom. Above the threshold d_max (a chi-square quantile) the model no longer
fits, and the process noise of the following predictions is scaled by (Bar-Shalom, Li & Kirubarajan 2001,
11.2, "continuous noise level adjustment")

    kappa_k = min(d_k / 2, kappa_max)  if d_k > d_max,   else 1                              (M3)

(d / 2 is the ratio of the bias's energy to what a consistent filter would show), so the state and its
covariance follow the change, and the NEES with them, instead of staying confident while wrong.

Pure functions of Python floats (they run on every update).
"""

from __future__ import annotations

import math


def whitened(y0: float, y1: float, a: float, b: float, c: float) -> tuple[float, float]:
    """L^-1 y for S = [[a, b], [b, c]] = L L^T (Cholesky, lower); S must be positive definite."""
    l00 = math.sqrt(a)
    l10 = b / l00
    l11 = math.sqrt(c - l10 * l10)
    w0 = y0 / l00
    return w0, (y1 - l10 * w0) / l11


def smoothed(mean: tuple[float, float], w: tuple[float, float], alpha: float) -> tuple[float, float]:
    """(M1): the fading-memory mean of the whitened innovations."""
    return alpha * mean[0] + (1.0 - alpha) * w[0], alpha * mean[1] + (1.0 - alpha) * w[1]


def bias_statistic(mean: tuple[float, float], alpha: float) -> float:
    """(M2): chi-square in 2 dof for a consistent filter."""
    return (1.0 + alpha) / (1.0 - alpha) * (mean[0] * mean[0] + mean[1] * mean[1])


def q_scale(statistic: float, threshold: float, scale_max: float) -> float:
    """(M3): the scale of the process noise while the innovations stay biased."""
    if statistic <= threshold:
        return 1.0
    return min(statistic / 2.0, scale_max)
