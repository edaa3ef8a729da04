"""Planar maths every process shares: angle wrapping, unit vectors, the constant-twist arc, and frames.

A pose is ``(x, y, heading)`` of the robot's base frame in the world (x east, y north, angles from +x, radians).
A world point ``p`` has base-frame coordinates ``b = R(-heading) (p - [x, y])`` and back ``p = [x, y] + R(heading) b``.
Every function takes scalars or numpy arrays that broadcast, so a whole predicted trajectory is handled at once.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray


def wrap(angle):
    """Angle(s) folded into [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def wrap_scalar(angle: float) -> float:
    """:func:`wrap` for one plain number (the world's and the camera's per-step loops)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def unit(angle) -> np.ndarray:
    """Unit vector(s) ``[cos a, sin a]`` along the last axis, shape (..., 2)."""
    angle = np.asarray(angle, dtype=float)
    return np.stack([np.cos(angle), np.sin(angle)], axis=-1)


def advance_arc(x, y, heading, v, omega, t):
    """Pose after time t at constant speed v and turn rate omega: the exact solution of the unicycle (paper eq.
    1-5 for the robot, eq. 9-11 for the object without their small-step approximation).

    The path is an arc; its chord has length ``v t sinc(omega t / 2)`` and direction ``h + omega t / 2``::

        x(t) = x + v t sinc(omega t / 2) cos(h + omega t / 2)
        y(t) = y + v t sinc(omega t / 2) sin(h + omega t / 2)          h(t) = h + omega t

    exact for every turn rate, zero included: no straight-line special case and no v / omega that cancels
    catastrophically for small turns. Broadcasts; plain numbers take a ``math`` path (the per-step loops call it
    often, and numpy's overhead would dominate).
    """
    if all(np.ndim(a) == 0 for a in (x, y, heading, v, omega, t)):
        return _advance_arc_scalar(float(x), float(y), float(heading), float(v), float(omega), float(t))
    t = np.asarray(t, dtype=float)
    half = 0.5 * np.asarray(omega, dtype=float) * t
    chord = np.asarray(v, dtype=float) * t * np.sinc(half / np.pi)  # numpy's sinc is sin(pi u) / (pi u)
    mid = np.asarray(heading, dtype=float) + half
    return x + chord * np.cos(mid), y + chord * np.sin(mid), heading + 2.0 * half


def _advance_arc_scalar(x: float, y: float, heading: float, v: float, omega: float, t: float):
    half = 0.5 * omega * t
    chord = v * t * (math.sin(half) / half if half != 0.0 else 1.0)
    mid = heading + half
    return x + chord * math.cos(mid), y + chord * math.sin(mid), heading + 2.0 * half


def world_to_base(points: ArrayLike, x: ArrayLike, y: ArrayLike, heading: ArrayLike) -> NDArray[np.float64]:
    """World point(s) ``(..., 2)`` into the base frame of pose(s) ``(x, y, heading)``: ``R(-h) (p - t)``."""
    p = np.asarray(points, dtype=float)
    dx, dy = p[..., 0] - x, p[..., 1] - y
    c, s = np.cos(heading), np.sin(heading)
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)


def base_to_world(points: ArrayLike, x: ArrayLike, y: ArrayLike, heading: ArrayLike) -> NDArray[np.float64]:
    """Base-frame point(s) ``(..., 2)`` of pose(s) ``(x, y, heading)`` into the world: ``t + R(h) b``."""
    b = np.asarray(points, dtype=float)
    c, s = np.cos(heading), np.sin(heading)
    return np.stack([x + c * b[..., 0] - s * b[..., 1], y + s * b[..., 0] + c * b[..., 1]], axis=-1)
