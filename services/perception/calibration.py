"""The calibrated error model of the rendered pipeline: ground covariance by range and view, and its time scale.

``calibration.json`` (next to this file) is written by ``deploy/calibrate_perception.py``, which renders the
world over a grid of ranges, image positions and arm poses and along chases, and compares the pipeline's ground
point with the truth. It is valid for one camera (resolution, field of view) and one detector; ``ErrorModel.fits``
says whether it applies, and the pipeline falls back to the analytic ``J diag(sigma^2) J^T`` when it does not.
Re-run the script when the camera, the renderer, the object or the detector changes.

**Covariance.** The error is split along the ray (the ground direction from the camera to the point) and across
it: the along-ray part grows with range squared (a pixel of the image's vertical moves the point by
``~ D^2 / (H f)``, see ``ground``), the across-ray part with range. For a measurement at ground range ``D``

    Sigma = sigma_along(D)^2 a a^T + sigma_across(D)^2 c c^T,     a = ray direction, c = a rotated by 90 deg

with each sigma interpolated linearly in log(sigma) over log(D) between the bins' median ranges (held flat
beyond the first and the last). Each bin's sigma is the RMS error, its bias included: the stated covariance is
the error's second moment, which is what a filter's NIS and NEES test.

**Conditions.** ``edge``: the object's expected half-extent reaches past the image border, so part of it is cut
off and its centroid pulled inwards; it has its own bins and is flagged. ``near``: within the arm's reach the
arm can hide part of the object (the pipeline cannot see the arm's pose), so these bins carry the occluded
frames the calibration rendered at those ranges.

**Time correlation.** The error is not white: it follows the geometry (range, where the object is in the image,
the arm), which changes slowly. The calibration fits the normalised errors' autocorrelation to
``rho(tau) = share * exp(-tau / time_s)``: ``share`` of the variance is correlated over ``time_s``, the rest is
frame-to-frame noise. Detections carry both, so the estimator can weigh a run of measurements by the independent
information it really holds (``services/estimator/correlation.py``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

DEFAULT_PATH = Path(__file__).with_name("calibration.json")
CONDITIONS = ("clean", "edge")


@dataclass(frozen=True)
class Bin:
    range_m: float  # median ground range of the bin's samples
    n: int
    sigma_along: float  # m, RMS error along the ray (bias included)
    sigma_across: float  # m, RMS error across the ray


@dataclass(frozen=True)
class ErrorModel:
    """The table (module docstring). Pure: numbers in, numbers out."""

    valid_for: dict
    bins: dict[str, tuple[Bin, ...]]  # condition -> bins in increasing range
    corr_time_s: float
    corr_share: float

    def __post_init__(self) -> None:
        for name in CONDITIONS:
            rows = self.bins.get(name)
            if not rows:
                raise ValueError(f"calibration: condition {name!r} has no bins")
            ranges = [b.range_m for b in rows]
            if ranges != sorted(ranges) or len(set(ranges)) != len(ranges):
                raise ValueError(f"calibration: {name!r} bins must have increasing ranges, got {ranges}")
            if not all(b.sigma_along > 0 and b.sigma_across > 0 and b.range_m > 0 for b in rows):
                raise ValueError(f"calibration: {name!r} bins need positive range and sigmas")
        if not (self.corr_time_s >= 0 and 0 <= self.corr_share <= 1):
            raise ValueError(
                f"calibration: correlation time {self.corr_time_s} s / share {self.corr_share} out of range"
            )

    def fits(self, width: int, height: int, vertical_fov: float, detector: str, camera_mode: str) -> bool:
        """Whether the table was measured for this camera and detector."""
        v = self.valid_for
        return (
            camera_mode == v["camera_mode"]
            and detector == v["detector"]
            and (width, height) == (v["width"], v["height"])
            and abs(math.degrees(vertical_fov) - v["vertical_fov_deg"]) < 0.01
        )

    def sigmas(self, range_m: float, condition: str = "clean") -> tuple[float, float]:
        """(sigma_along, sigma_across) in m at ground range ``range_m`` (log-log interpolation, flat outside)."""
        rows = self.bins[condition]
        x = math.log(max(range_m, 1e-6))
        xs = [math.log(b.range_m) for b in rows]
        along = math.exp(float(np.interp(x, xs, [math.log(b.sigma_along) for b in rows])))
        across = math.exp(float(np.interp(x, xs, [math.log(b.sigma_across) for b in rows])))
        return along, across

    def covariance(self, range_m: float, ray_xy, condition: str = "clean") -> np.ndarray:
        """The 2x2 ground covariance for a point at ``range_m`` seen along the ground direction ``ray_xy``."""
        a = np.asarray(ray_xy, float)[:2]
        norm = float(np.hypot(*a))
        a = a / norm if norm > 0 else np.array([1.0, 0.0])
        c = np.array([-a[1], a[0]])
        along, across = self.sigmas(range_m, condition)
        return along**2 * np.outer(a, a) + across**2 * np.outer(c, c)

    @classmethod
    def from_dict(cls, data: dict, source: str = "calibration") -> ErrorModel:
        try:
            bins = {
                name: tuple(
                    Bin(float(b["range_m"]), int(b["n"]), float(b["sigma_along"]), float(b["sigma_across"]))
                    for b in data["bins"][name]
                )
                for name in CONDITIONS
            }
            corr = data["correlation"]
            return cls(dict(data["valid_for"]), bins, float(corr["time_s"]), float(corr["share"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{source}: not a perception calibration table ({exc!r})") from None


@cache
def load(path: str | Path = DEFAULT_PATH) -> ErrorModel:
    """The table in ``path`` (the committed one by default); errors name the file."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: cannot read the perception calibration ({exc})") from None
    return ErrorModel.from_dict(data, str(path))


def condition(u: float, v: float, width: int, height: int, half_extent_px: float) -> str:
    """``edge`` when the object's expected half-extent around its detected centre reaches past the border."""
    h = half_extent_px
    inside = h <= u <= width - 1 - h and h <= v <= height - 1 - h
    return "clean" if inside else "edge"


def half_extent_px(fx: float, object_size: float, distance_m: float) -> float:
    """The object's expected half-extent in pixels at ``distance_m`` from the camera (half its plan diagonal)."""
    return fx * object_size * math.sqrt(0.5) / max(distance_m, 1e-6)
