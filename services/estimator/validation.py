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


def _array(name: str, value, shape: tuple[int, ...]) -> tuple[np.ndarray, list[float]]:
    """A float copy of ``value`` (the caller may reuse its buffer) and its entries as Python floats."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numeric, got {value!r}") from None
    if a.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {a.shape}")
    entries = a.ravel().tolist()  # checked as floats: numpy's isfinite/all cost more than they save on 2-4 values
    if not all(map(math.isfinite, entries)):
        raise ValueError(f"{name} must be finite (no NaN or inf), got {a.tolist()}")
    return a, entries


def check_measurement(z, R) -> tuple[np.ndarray, np.ndarray]:
    """z as a (2,) position in m, R as a symmetric positive definite (2, 2) covariance in m^2."""
    z, _ = _array("z", z, (2,))
    R, (a, b, b2, c) = _array("R", R, (2, 2))
    if abs(b - b2) > _SYMMETRY_RTOL * max(abs(a), abs(b), abs(b2), abs(c)):
        raise ValueError(f"R must be symmetric, got {R.tolist()}")
    b = 0.5 * (b + b2)
    if not (a > 0.0 and a * c - b * b > 0.0):
        raise ValueError(f"R must be positive definite, got {R.tolist()}")
    if b != b2:  # symmetrise exactly (already symmetric, the usual case, needs no write)
        R[0, 1] = R[1, 0] = b
    return z, R


def check_pose(name: str, value) -> tuple[float, float, float] | None:
    """None, or a finite planar pose (x m, y m, heading rad) as a tuple of Python floats."""
    if value is None:
        return None
    _, entries = _array(name, value, (3,))
    return entries[0], entries[1], entries[2]
