"""NIS-driven measurement-noise scale: R is taken as lambda R_stated, lambda estimated from the innovations.

Perception states a covariance R for each measurement; in the closed loop the real error is often larger
(range-dependent pixel error, partial views, the arm hiding part of the object). A filter that believes R
is overconfident: its NEES is far above the state dimension and its gate refuses good measurements. The
innovation y = z - H x^- of a consistent filter has covariance S = H P^- H^T + R (eq. 20); if the measurement
noise is really lambda R,

    E[y^T R^-1 y] = tr(R^-1 H P^- H^T) + 2 lambda                                         (A1)

(2 = the measurement dimension), so each accepted update gives an unbiased, noisy sample of the scale,

    lambda_k = (y^T R^-1 y - tr(R^-1 H P^- H^T)) / 2,                                     (A2)

smoothed by an exponential moving average over the last ~N updates (covariance matching, Mehra 1972),

    m_k = (1 - 1/N) m_{k-1} + lambda_k / N,                                               (A3)

and used less its own noise, clipped to [1, lambda_max]:

    lambda = min(max(m_k - 2 sigma_m, 1), lambda_max),   sigma_m = 1 / sqrt(2 N - 1)         (A4)

sigma_m is the spread of m on consistent data (lambda_k then has variance ~1 when P^- << R, and the average of
(A3) divides it by 2N - 1). The stated R is a floor: the scale only makes the filter more cautious, and on clean
data m exceeds 1 + 2 sigma_m about 2 % of the time, so R stays as stated (without the margin the clip alone
biased the scale to ~1.06 at N = 20, and the NIS of clean data below its band). The cap keeps a burst of
outliers from erasing the measurement.
The gate (eq. 20's NIS against the chi-square quantile) uses the scaled R, so the rejections it counts are
measurements that are outliers even for the noise actually observed.

Pure functions of Python floats (they run on every update).
"""

from __future__ import annotations

import math


def scale_sample(y0: float, y1: float, R, P) -> float:
    """(A2) from the innovation (y0, y1), the stated R (2, 2) and the prior P (only its position block is used)."""
    a, b, c = R.item(0, 0), R.item(0, 1), R.item(1, 1)
    det = a * c - b * b
    # R^-1 = [[c, -b], [-b, a]] / det
    quad = (c * y0 * y0 - 2.0 * b * y0 * y1 + a * y1 * y1) / det
    trace = (c * P.item(0, 0) - 2.0 * b * P.item(0, 1) + a * P.item(1, 1)) / det
    return 0.5 * (quad - trace)


def smoothed(mean: float, sample: float, memory: int) -> float:
    """(A3): the moving average over about ``memory`` updates."""
    return mean + (sample - mean) / memory


def used_scale(mean: float, memory: int, scale_max: float) -> float:
    """(A4): the scale applied to R."""
    return min(max(mean - 2.0 / math.sqrt(2 * memory - 1), 1.0), scale_max)
