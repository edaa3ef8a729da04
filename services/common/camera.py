"""The pinhole camera's intrinsics: one description for the world that renders with it and perception that
inverts it.

Pixels follow OpenCV: u = column, v = row, integer coordinates at pixel centres, so the image spans
u in [-0.5, W - 0.5]. The intrinsics come from the vertical field of view::

    fy = (H / 2) / tan(fov / 2),  fx = fy,  cx = (W - 1) / 2,  cy = (H - 1) / 2
    u = fx X / Z + cx,  v = fy Y / Z + cy        ((X, Y, Z) the point in the camera frame: x right, y down, z forward)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

FAR = 12.0  # m: the robot camera's far plane (the renderer draws nothing beyond; model mode sees nothing beyond)


@dataclass(frozen=True)
class Intrinsics:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    fov: float  # vertical field of view, rad
    far: float = FAR  # m: nothing beyond this depth is seen

    @classmethod
    def from_fov(cls, width: int, height: int, fov: float, far: float = FAR) -> Intrinsics:
        """Square pixels, principal point at the image centre, vertical field of view ``fov`` in radians."""
        f = (height / 2.0) / math.tan(fov / 2.0)
        return cls(width, height, f, f, (width - 1) / 2.0, (height - 1) / 2.0, fov, far)

    @classmethod
    def from_calibration(cls, width: int, height: int, fx: float, fy: float, cx: float, cy: float) -> Intrinsics:
        """As a camera frame states them (the world that owns the camera calibrated it)."""
        return cls(width, height, fx, fy, cx, cy, 2.0 * math.atan((height / 2.0) / fy))

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def centre(self) -> tuple[float, float]:
        return self.cx, self.cy

    def contains(self, u: float, v: float, margin: float = 0.0) -> bool:
        """Whether ``(u, v)`` lies on the image, at least ``margin`` pixels inside its edge."""
        return -0.5 + margin <= u <= self.width - 0.5 - margin and -0.5 + margin <= v <= self.height - 0.5 - margin
