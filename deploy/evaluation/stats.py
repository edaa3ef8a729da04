"""Summary statistics for benches: Wilson intervals, quantiles that tolerate missing values."""

from __future__ import annotations

import math

import numpy as np

NEES_BAND = (2.5, 8.0)  # issue 15: an episode's mean 5-D NEES inside this (a consistent filter's mean is 5)


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float] | None:
    """The Wilson score interval for a binomial proportion (95 % by default); None when n = 0."""
    if n == 0:
        return None
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def quantile(values, q: float) -> float | None:
    xs = [v for v in values if v is not None]
    return float(np.quantile(xs, q)) if xs else None


def mean(values) -> float | None:
    xs = [v for v in values if v is not None]
    return float(np.mean(xs)) if xs else None
