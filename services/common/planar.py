"""Planar maths every process shares: angle wrapping, unit vectors, the constant-twist arc, and frames.

A pose is ``(x, y, heading)`` of the robot's base frame in the world (x east, y north, angles from +x, radians).
A world point ``p`` has base-frame coordinates ``b = R(-heading) (p - [x, y])`` and back ``p = [x, y] + R(heading) b``.
Every function takes scalars or numpy arrays that broadcast, so a whole predicted trajectory is handled at once.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

SMALL_TURN = 1e-4  # rad: below this swept angle the arc is computed as its chord (advance_arc)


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
    1-5 for the robot, eq. 9-11 for the object without their small-step approximation)::

        x(t) = x + v / omega (sin(h + omega t) - sin h)
        y(t) = y - v / omega (cos(h + omega t) - cos h)          h(t) = h + omega t

    Where the swept angle |omega t| is below SMALL_TURN that form cancels (v / omega is huge, the difference of
    sines tiny), so there the arc is written as its chord, length ``v t sinc(omega t / 2)`` along
    ``h + omega t / 2``, which is exact for every turn rate, zero included. Broadcasts; plain numbers take a
    ``math`` path (the per-step loops call it often, and numpy's overhead would dominate).
    """
    if all(np.ndim(a) == 0 for a in (x, y, heading, v, omega, t)):
        return advance_arc_scalar(float(x), float(y), float(heading), float(v), float(omega), float(t))
    arrays = (np.asarray(a, dtype=float) for a in (x, y, heading, v, omega, t))
    x, y, heading, v, omega, t = np.broadcast_arrays(*arrays)
    turn = omega * t
    small = np.abs(turn) < SMALL_TURN
    safe_w = np.where(small, 1.0, omega)
    chord = v * t * np.sinc(turn / (2.0 * np.pi))  # numpy's sinc is sin(pi u) / (pi u)
    mid = heading + turn / 2.0
    dx = np.where(small, chord * np.cos(mid), v / safe_w * (np.sin(heading + turn) - np.sin(heading)))
    dy = np.where(small, chord * np.sin(mid), -v / safe_w * (np.cos(heading + turn) - np.cos(heading)))
    return x + dx, y + dy, heading + turn


def advance_arc_scalar(x: float, y: float, heading: float, v: float, omega: float, t: float):
    """:func:`advance_arc` for plain floats, without its dispatch (tick-by-tick rollouts call it often)."""
    turn = omega * t
    if abs(turn) < SMALL_TURN:
        half = turn / 2.0
        chord = v * t * (math.sin(half) / half if half != 0.0 else 1.0)
        return x + chord * math.cos(heading + half), y + chord * math.sin(heading + half), heading + turn
    r = v / omega
    return (x + r * (math.sin(heading + turn) - math.sin(heading)),
            y - r * (math.cos(heading + turn) - math.cos(heading)), heading + turn)  # fmt: skip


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
