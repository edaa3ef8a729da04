"""Input checks: a bad measurement is refused with a clear ValueError before it can touch the filter."""

from __future__ import annotations

import math

import numpy as np

# R must be symmetric to this relative tolerance (it is symmetrised exactly afterwards)
_SYMMETRY_RTOL = 1e-9


def check_stamp(name: str, value) -> float:
    try:
        stamp = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number of seconds, got {value!r}") from None
    if not math.isfinite(stamp):
        raise ValueError(f"{name} must be finite, got {stamp}")
    return stamp


def _array(name: str, value, shape: tuple[int, ...]) -> np.ndarray:
    try:
        a = np.array(value, dtype=float)  # a copy: the caller may reuse its buffer
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numeric, got {value!r}") from None
    if a.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"{name} must be finite (no NaN or inf), got {a.tolist()}")
    return a


def check_measurement(z, R) -> tuple[np.ndarray, np.ndarray]:
    """z as a (2,) position in m, R as a symmetric positive definite (2, 2) covariance in m^2."""
    z = _array("z", z, (2,))
    R = _array("R", R, (2, 2))
    a, b, b2, c = R.ravel().tolist()
    if abs(b - b2) > _SYMMETRY_RTOL * max(abs(a), abs(b), abs(b2), abs(c)):
        raise ValueError(f"R must be symmetric, got {R.tolist()}")
    b = 0.5 * (b + b2)
    if not (a > 0.0 and a * c - b * b > 0.0):
        raise ValueError(f"R must be positive definite, got {R.tolist()}")
    R[0, 1] = R[1, 0] = b
    return z, R
