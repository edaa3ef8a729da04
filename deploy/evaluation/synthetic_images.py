"""Synthetic camera images with the object at known sub-pixel positions, for tests and benches.

The floor is a grey/green checker whose cells are whole pixels (so it needs no anti-aliasing); each object is
a square of the object's orange with a dark cross, rendered by supersampling: every pixel the square touches is
the mean of ``k x k`` point samples, so an edge crossing a pixel blends the colours by the covered fraction, as
a camera integrating over its pixel does. The square and its cross are symmetric about the centre, so the
segmentation-mask centroid is exactly the ``(u, v)`` asked for. Deterministic for a given ``seed``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from services.perception.colour_blob import OBJECT_RGB
from services.perception.ground import project_point

FLOOR_GREY = (128, 128, 128)
FLOOR_GREEN = (70, 130, 70)
PATTERN_DARK = (40, 30, 25)


@dataclass(frozen=True)
class SquareObject:
    u: float  # centre column, pixels (integer = pixel centre)
    v: float  # centre row
    size: float  # edge length in pixels
    colour: tuple[int, int, int] = OBJECT_RGB
    cross_width: float = 0.2  # fraction of the edge; 0 = no pattern
    cross_extent: float = 0.7  # fraction of the edge the cross's arms span (1 = cuts the face in four)


def checker_floor(width: int, height: int, cell: int = 16) -> np.ndarray:
    rows, cols = np.indices((height, width))
    dark = ((rows // cell + cols // cell) % 2).astype(bool)
    return np.where(dark[..., None], np.array(FLOOR_GREEN, float), np.array(FLOOR_GREY, float))


def _paint(canvas: np.ndarray, obj: SquareObject, k: int) -> None:
    """Composite one supersampled square onto ``canvas`` (float RGB) in place."""
    height, width = canvas.shape[:2]
    half = obj.size / 2.0
    x0, x1 = max(0, math.floor(obj.u - half)), min(width, math.ceil(obj.u + half) + 1)
    y0, y1 = max(0, math.floor(obj.v - half)), min(height, math.ceil(obj.v + half) + 1)
    if x0 >= x1 or y0 >= y1:
        return
    # sample s of pixel i sits at i - 1/2 + (s + 1/2)/k: pixel i covers [i - 1/2, i + 1/2]
    xs = x0 - 0.5 + (np.arange((x1 - x0) * k) + 0.5) / k - obj.u
    ys = y0 - 0.5 + (np.arange((y1 - y0) * k) + 0.5) / k - obj.v
    dx, dy = np.abs(xs)[None, :], np.abs(ys)[:, None]
    inside = (dx <= half) & (dy <= half)
    arm, reach = obj.cross_width * half, obj.cross_extent * half
    cross = inside & (((dx <= arm) & (dy <= reach)) | ((dy <= arm) & (dx <= reach)))
    background = np.repeat(np.repeat(canvas[y0:y1, x0:x1], k, axis=0), k, axis=1)
    samples = np.where(inside[..., None], np.array(obj.colour, float), background)
    samples = np.where(cross[..., None], np.array(PATTERN_DARK, float), samples)
    canvas[y0:y1, x0:x1] = samples.reshape(y1 - y0, k, x1 - x0, k, 3).mean(axis=(1, 3))


def render_scene(
    width: int,
    height: int,
    objects: Sequence[SquareObject],
    supersample: int = 8,
    noise_sigma: float = 2.0,
    seed: int = 0,
    cell: int = 16,
) -> np.ndarray:
    """An ``height x width x 3`` uint8 RGB image of the floor with ``objects`` painted in order."""
    canvas = checker_floor(width, height, cell)
    for obj in objects:
        _paint(canvas, obj, supersample)
    if noise_sigma > 0:
        canvas += np.random.default_rng(seed).normal(0.0, noise_sigma, canvas.shape)
    return np.clip(np.rint(canvas), 0, 255).astype(np.uint8)


def render_view(
    intrinsics,
    cam_pos: np.ndarray,
    cam_R: np.ndarray,
    object_xyz,
    object_size: float = 0.06,
    seed: int = 0,
    supersample: int = 8,
) -> tuple[np.ndarray, tuple[float, float] | None]:
    """The object at ``object_xyz`` seen by a camera: its centre projected, its size ``f * edge / depth``.

    A stand-in for the world's renderer in closed-loop tests: the floor stays an image-space checker (it does
    not move with the camera) and the cube is drawn as its front face. Returns the image and the object's true
    pixel (None when it is behind the camera or entirely off the image).
    """
    k = intrinsics
    u, v, in_front = project_point(object_xyz, k, cam_pos, cam_R)
    depth = float((np.asarray(object_xyz, float) - np.asarray(cam_pos, float)) @ np.asarray(cam_R, float)[:, 2])
    objects = []
    pixel = None
    if in_front:
        size = k.fy * object_size / depth
        objects.append(SquareObject(u, v, size))
        if -size / 2 - 0.5 < u < k.width - 0.5 + size / 2 and -size / 2 - 0.5 < v < k.height - 0.5 + size / 2:
            pixel = (u, v)
    return render_scene(k.width, k.height, objects, supersample, seed=seed), pixel
