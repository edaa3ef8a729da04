"""Planar helpers shared by the planners, the closed-loop simulator and the oracle."""

from __future__ import annotations

import math

import numpy as np


def wrap(angle):
    """Angle(s) folded into [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def unit(angle) -> np.ndarray:
    """Unit vector(s) along ``angle``, shape (..., 2)."""
    angle = np.asarray(angle, dtype=float)
    return np.stack([np.cos(angle), np.sin(angle)], axis=-1)


def advance_arc(x, y, heading, v, omega, t):
    """Exact solution of the unicycle eq. 3 for constant (v, omega) over time t (broadcasts).

    Used for the robot's step, the object's constant speed / turn-rate legs (eq. 9-11 without the
    small-step approximation) and the extension of a forecast beyond its horizon.
    """
    if all(np.ndim(a) == 0 for a in (x, y, heading, v, omega, t)):
        return _advance_arc_scalar(float(x), float(y), float(heading), float(v), float(omega), float(t))
    arrays = (np.asarray(a, dtype=float) for a in (x, y, heading, v, omega, t))
    x, y, heading, v, omega, t = np.broadcast_arrays(*arrays)
    turn = omega * t
    straight = np.abs(turn) < 1e-9
    safe_w = np.where(straight, 1.0, omega)
    # sin/cos of the swept angle over omega: the chord of the arc; the limit omega -> 0 is the straight line
    dx = np.where(straight, v * t * np.cos(heading), v / safe_w * (np.sin(heading + turn) - np.sin(heading)))
    dy = np.where(straight, v * t * np.sin(heading), -v / safe_w * (np.cos(heading + turn) - np.cos(heading)))
    return x + dx, y + dy, heading + turn


def _advance_arc_scalar(x: float, y: float, heading: float, v: float, omega: float, t: float):
    """advance_arc for plain numbers (the per-step loops call it often; numpy's overhead would dominate)."""
    turn = omega * t
    if abs(turn) < 1e-9:
        return x + v * t * math.cos(heading), y + v * t * math.sin(heading), heading + turn
    r = v / omega
    return (x + r * (math.sin(heading + turn) - math.sin(heading)),
            y - r * (math.cos(heading + turn) - math.cos(heading)), heading + turn)  # fmt: skip
