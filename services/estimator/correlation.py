"""Time-correlated measurement error: R scaled for the independent information a run of measurements holds.

Perception's ground error is not white (``services/perception/calibration.py``): a share ``s`` of its variance
follows the geometry (range, where the object is in the image, the arm) and is correlated over a time ``tau``,
the rest is frame-to-frame noise. Its autocorrelation at lag ``dt`` is ``s rho`` with ``rho = exp(-dt / tau)``.
A Kalman filter fed such errors at interval ``dt`` as if white averages N of them as if their mean's variance
were ``R / N``; for the correlated part it is ``R / N_eff`` with, for N >> 1 (the AR(1) variance of a mean),

    N / N_eff = (1 + rho) / (1 - rho)       (~ 2 tau / dt when dt << tau).

Scaling each measurement's covariance by

    k(dt) = (1 - s) + s (1 + rho) / (1 - rho)                                               (C1)

makes the filter's steady-state covariance of an averaged quantity match the error it really has, so its NEES
stays near the state dimension instead of growing with the measurement rate. The price is that the filter holds
a measured bias as long as the data do: the correlated part cannot be averaged away, and this only stops the
filter from claiming it has been. ``k -> 1`` for measurements far apart in time (``dt >> tau``), and the scale
is 1 when the measurement states no correlation (``tau = 0`` or ``s = 0``: the model camera's white noise).

(C1) is the limit of an unbounded average. A filter with process noise forgets: it averages over a finite window
``W`` (``corr_window_s``), about ``n = W / dt`` measurements, and the variance of the mean of n AR(1) samples
over that of n white ones is ``1 + 2 sum_{j<n} (1 - j/n) rho^j``, in closed form

    k(dt) = (1 - s) + s [(1 + rho) / (1 - rho) - 2 rho (1 - rho^n) / (n (1 - rho)^2)]      (C2)

(-> C1 as n grows, -> 1 at n = 1). Scaling by (C1) when the filter's memory is shorter than ``tau`` makes it
underconfident (NEES 1.6 on AR(1) data with tau 1.2 s, share 0.7 at 20 Hz, ``tests/estimator``).

A bias state (Schmidt-Kalman, one per axis) would model the same error exactly but makes the state 7-D; (C1)
costs one exp per update. Pure function of Python floats.
"""

from __future__ import annotations

import math

MIN_DT_S = 1e-3  # two measurements closer than this are treated as this far apart (k stays finite)


def r_scale(dt: float | None, time_s: float, share: float, window_s: float | None = None) -> float:
    """(C2): the scale on R for a measurement ``dt`` s after the previous one applied (None: the first), the
    filter averaging over ``window_s`` (None: (C1), an unbounded window)."""
    if dt is None or time_s <= 0.0 or share <= 0.0:
        return 1.0
    dt = max(dt, MIN_DT_S)
    rho = math.exp(-dt / time_s)
    ratio = (1.0 + rho) / (1.0 - rho)
    if window_s is not None:
        n = max(1.0, window_s / dt)
        ratio -= 2.0 * rho * (1.0 - rho**n) / (n * (1.0 - rho) ** 2)
    return (1.0 - share) + share * ratio
