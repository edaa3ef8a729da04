"""Arc-straight-arc (CSC) paths between two poses, with a radius per arc, vectorised over everything.

A radius near zero makes an arc a turn on the spot, so the family holds rotate-straight-rotate (paper 4.1),
arc-straight (4.3.1-4.3.2) and the Dubins words LSL, LSR, RSL, RSR. Turn sign s = +1 left (CCW), -1 right.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TWO_PI = 2.0 * np.pi


@dataclass(frozen=True, eq=False)
class CSC:
    """Turn a1 (>= 0, direction s1, radius r1), straight l along phi, turn a3 (direction s2, radius r2)."""

    s1: np.ndarray
    r1: np.ndarray
    a1: np.ndarray
    l: np.ndarray
    phi: np.ndarray
    s2: np.ndarray
    r2: np.ndarray
    a3: np.ndarray
    valid: np.ndarray


def _turn(angle):
    """Turn angle in [0, 2 pi), with a hair below 2 pi read as no turn (rounding of an aligned start)."""
    a = np.mod(angle, TWO_PI)
    return np.where(a > TWO_PI - 1e-9, 0.0, a)


def csc(x0, y0, th0, x1, y1, th1, s1, r1, s2, r2) -> CSC:
    """All CSC paths from (x0, y0, th0) to (x1, y1, th1); inputs broadcast against each other.

    Circle centres c = p + s r n(theta), n the left normal. The tangent from circle 0 to circle 1 satisfies
    c1 - c0 = l u(phi) + m n(phi) with m = s2 r2 - s1 r1, hence l = sqrt(d^2 - m^2), phi = atan2(c1 - c0) -
    atan2(m, l); invalid (circles too close for that tangent) where d < |m|.
    """
    cx0, cy0 = x0 - s1 * r1 * np.sin(th0), y0 + s1 * r1 * np.cos(th0)
    cx1, cy1 = x1 - s2 * r2 * np.sin(th1), y1 + s2 * r2 * np.cos(th1)
    dx, dy = cx1 - cx0, cy1 - cy0
    m = s2 * r2 - s1 * r1
    d2 = dx * dx + dy * dy
    valid = d2 >= m * m
    l = np.sqrt(np.maximum(d2 - m * m, 0.0))
    phi = np.arctan2(dy, dx) - np.arctan2(m, l)
    a1 = _turn(s1 * (phi - th0))
    a3 = _turn(s2 * (th1 - phi))
    shape = np.broadcast_shapes(*(np.shape(a) for a in (x0, y0, th0, x1, y1, th1, s1, r1, s2, r2)))
    b = [np.broadcast_to(a, shape) for a in (s1, r1, a1, l, phi, s2, r2, a3, valid)]
    return CSC(*b)
