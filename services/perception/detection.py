"""The one result every detector returns, and the interface they share.

``detect(image, predicted) -> PixelDetection``: ``predicted`` is where the object is expected, ``(u, v)`` in
pixels, or ``None`` when nothing is known; a detector uses it to gate its search (it is a hint, not an answer).
Pixel coordinates follow OpenCV: ``u`` = column, ``v`` = row, integer values at pixel centres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

Pixel = tuple[float, float]
BBox = tuple[int, int, int, int]  # x, y (top-left pixel), width, height, in pixels


@dataclass(frozen=True)
class PixelDetection:
    """Where the object is in one image; ``found`` False means "not seen" (u, v are then NaN)."""

    found: bool
    u: float = math.nan
    v: float = math.nan
    score: float = 0.0  # in [0, 1]; each detector documents what it means
    detector: str = ""
    bbox: BBox | None = None

    @classmethod
    def missing(cls, detector: str, score: float = 0.0) -> PixelDetection:
        return cls(found=False, score=float(score), detector=detector)

    @property
    def pixel(self) -> Pixel | None:
        return (self.u, self.v) if self.found else None

    def shifted(self, du: float, dv: float) -> PixelDetection:
        """The same detection in a frame whose origin is ``(-du, -dv)``: used to leave a cropped window."""
        bbox = None if self.bbox is None else (self.bbox[0] + int(du), self.bbox[1] + int(dv), *self.bbox[2:])
        return replace(self, u=self.u + du, v=self.v + dv, bbox=bbox)


class Detector(Protocol):
    name: str

    def detect(self, image: np.ndarray, predicted: Pixel | None = None) -> PixelDetection: ...

    def reset(self) -> None: ...
