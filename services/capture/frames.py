"""Planar frames and constant-twist motion, shared by the arm kinematics and the capture controller.

A pose is ``(x, y, heading)`` of the base frame in the world (DESIGN.md: x east, y north, angles from +x).
A world point ``p`` has base-frame coordinates ``b = R(-heading) (p - [x, y])`` and back ``p = [x, y] + R(heading) b``.

Every function takes scalars or numpy arrays that broadcast, so a whole predicted trajectory is transformed at once.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def wrap_angle(a: ArrayLike) -> NDArray[np.float64]:
    """Angle(s) mapped into [-pi, pi)."""
    return np.mod(np.asarray(a, dtype=float) + np.pi, 2.0 * np.pi) - np.pi


def unit(angle: ArrayLike) -> NDArray[np.float64]:
    """Unit vector(s) ``[cos a, sin a]`` along the last axis."""
    a = np.asarray(angle, dtype=float)
    return np.stack([np.cos(a), np.sin(a)], axis=-1)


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


def constant_twist(
    x: float, y: float, heading: float, speed: float, turn_rate: float, tau: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Pose after ``tau`` seconds at constant speed and turn rate (the robot's eq. 1-5 and the object model).

    The path is an arc; its chord has length ``v tau sinc(w tau / 2)`` and direction ``h + w tau / 2``, which is
    exact for every turn rate including zero (no straight-line special case, no division by w)::

        x(tau) = x + v tau sinc(w tau / 2) cos(h + w tau / 2)
        y(tau) = y + v tau sinc(w tau / 2) sin(h + w tau / 2)
        h(tau) = h + w tau
    """
    t = np.asarray(tau, dtype=float)
    half = 0.5 * turn_rate * t
    chord = speed * t * np.sinc(half / np.pi)  # numpy's sinc is sin(pi u) / (pi u)
    mid = heading + half
    return x + chord * np.cos(mid), y + chord * np.sin(mid), heading + 2.0 * half
