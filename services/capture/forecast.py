"""The object's forecast as the capture algorithm reads it, and where it puts the object at future times.

``state = [x, y, heading, speed, turn_rate]`` (paper eq. 9-13) holds at ``stamp`` (sim seconds; None means the
time of the controller's step). ``path_t`` are absolute sim seconds, the same clock as the controller's ``now``,
and ``path_xy`` the predicted world positions at those times.

Positions at any time come from the path when it has two or more strictly increasing times (linear between its
samples, extended linearly past its ends), otherwise from the constant-turn model run from the state.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .frames import constant_twist

USABLE_STATUSES = ("tracking", "coasting")  # "tentative" is too young to move an arm for


@dataclass(frozen=True)
class TargetForecast:
    status: str
    state: tuple[float, ...]
    path_t: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    path_xy: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)))
    stamp: float | None = None

    @classmethod
    def of(cls, obj: Any) -> TargetForecast:
        """Normalise anything forecast-like: this class, or a message with ``path_x``/``path_y`` (Estimate)."""
        if isinstance(obj, cls):
            return obj
        path_t = np.asarray(getattr(obj, "path_t", ()), dtype=float)
        xy = getattr(obj, "path_xy", None)
        if xy is None:
            xy = np.stack([getattr(obj, "path_x", ()), getattr(obj, "path_y", ())], axis=-1)
        return cls(
            status=str(obj.status),
            state=tuple(float(v) for v in obj.state),
            path_t=path_t,
            path_xy=np.asarray(xy, dtype=float).reshape(-1, 2),
            stamp=getattr(obj, "stamp", None),
        )


def usable(target: Any, statuses: tuple[str, ...] = USABLE_STATUSES) -> TargetForecast | None:
    """The normalised forecast when it is worth acting on, else None (absent, lost, malformed, not finite)."""
    if target is None or getattr(target, "status", None) not in statuses:
        return None
    f = TargetForecast.of(target)
    if len(f.state) < 5 or not np.all(np.isfinite(f.state)):
        return None
    return f


def object_positions(f: TargetForecast, times: NDArray[np.float64], now: float) -> NDArray[np.float64]:
    """World positions ``(N, 2)`` of the object at absolute ``times``."""
    t = f.path_t
    if len(t) >= 2 and len(f.path_xy) == len(t) and np.all(np.diff(t) > 0) and np.all(np.isfinite(f.path_xy)):
        return np.stack([_interp_extrap(times, t, f.path_xy[:, i]) for i in (0, 1)], axis=-1)
    x, y, heading, speed, turn_rate = f.state[:5]
    t0 = now if f.stamp is None else f.stamp
    px, py, _ = constant_twist(x, y, heading, speed, turn_rate, times - t0)
    return np.stack([px, py], axis=-1)


def _interp_extrap(x: NDArray[np.float64], xp: NDArray[np.float64], fp: NDArray[np.float64]) -> NDArray:
    """Piecewise-linear interpolation that continues the end segments' slopes instead of clamping."""
    y = np.interp(x, xp, fp)
    lo, hi = x < xp[0], x > xp[-1]
    y[lo] = fp[0] + (x[lo] - xp[0]) * (fp[1] - fp[0]) / (xp[1] - xp[0])
    y[hi] = fp[-1] + (x[hi] - xp[-1]) * (fp[-1] - fp[-2]) / (xp[-1] - xp[-2])
    return y
