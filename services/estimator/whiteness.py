"""The innovations' whiteness, and the reported covariance widened by it.

A filter whose model lags the motion (an unmodelled step of speed or turn rate, a push by the robot) is sure of
a state that is no longer true, and its successive innovations agree. With m_k the fading mean of the whitened
innovations w (factor alpha, eq. M1) and d_k its statistic (M2), for innovations of any scale s = E|w|^2 and
lag-l correlation rho_l,

    E[d] = s (1 + 2 sum_l alpha^l rho_l)                                                       (W1)

so the ratio of moving averages over about N updates (eq. A3's, ``adaptive.smoothed``),

    W_k = D_k / S_k,   D_k = D_(k-1) + (d_k - D_(k-1)) / N,   S_k = S_(k-1) + (|w_k|^2 - S_(k-1)) / N   (W2)

is 1 for white innovations whatever their scale, above 1 when successive ones agree and under 1 when they
alternate (more process noise than the motion needs): the variance ratio N / N_eff of an average at the filter's
own memory, at most (1 + alpha) / (1 - alpha). The estimate reports

    cov = P max(1, W_k / c)                                                                     (W3)

with c = ``whiteness_threshold``. The bench's tracks are not white even in the NEES band (W a median 1.6 there,
3.1 over it; docs/estimator.md), so only a clear excess widens. Only what the estimate reports changes (its
covariance and ``path_std``); the filter's state, gain and P do not, as in contact's covariance mode. The
manoeuvre scale (M3) answers the same sign by widening Q, which changes the state; this law only says how much
less the filter knows. Measurement errors correlated over seconds hardly show here: the filter follows their
slow part as motion and its innovations stay near white (AR(1) errors with tau 1.2 s: the reported covariance
widened by at most 7 % in 90 % of estimates), so perception's stated correlation (correlation.py) remains the law
for those.

Pure functions of Python floats.
"""

from __future__ import annotations


def ratio(statistic_mean: float, nis_mean: float) -> float:
    """W of (W2); 1 before any innovation."""
    return statistic_mean / nis_mean if nis_mean > 0.0 else 1.0


def cov_scale(w: float, threshold: float) -> float:
    """(W3): the factor on the reported covariance."""
    return max(1.0, w / threshold)
