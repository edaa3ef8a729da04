"""What the camera sees of the object: the cube's silhouette, less what the arm hides and the image border cuts.

The detector reports the centre of what it sees (the silhouette's centroid: the colour blob's, which the block
matcher reports when it confirms a match), the ground map wants the projection of the object's centre. In the
end game the arm passes between the camera and the object and hides part of it, which pulls the centroid away
from the hidden side: up to 3 cm on the ground at 0.45-0.57 m (docs/perception.md). (The unhidden cube's
silhouette, its top and near faces, is within 2 mm of its centre's projection; that is left to the stated
covariance.)

The shift is geometry the robot knows: the camera pose, the arm's joint readings at the exposure
(services/common/arm_body.py) and where the object is. Each solid is projected as the convex hull of its eight
corners (a convex solid's silhouette); an arm box hides the object where their silhouettes overlap if its centre
is nearer the camera than the object's. In a window around the object, rasterised ``SUPERSAMPLE`` times finer
than the image,

    correction = centroid(silhouette) - centroid(visible),
    visible = (silhouette inside the image) - silhouettes(nearer boxes)

(both centroids of the same raster, so its own offsets cancel). Adding ``correction`` to a detected centroid
gives where the whole silhouette's would be; ``visible_fraction`` is the share of the silhouette left to see.
``beyond_the_arm`` says cheaply when no part of the arm can be on a ray to the object (most frames).

The image border is an occluder like the arm: an object entering the view shows only its inner part, whose
centroid lies inward of the centre's projection by up to half the silhouette (detections flagged ``edge`` were
2.5 cm off at the median on the ground, with a stated 3 mm; docs/perception.md). When the predicted silhouette
leaves the image, the cells outside it are not visible.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import cv2
import numpy as np

from services.common.arm_body import Box, corners, corners_of

from .ground import focal_centre, project_point

SUPERSAMPLE = 4  # raster cells per image pixel along each axis
_MAX_WINDOW = 512  # cells: a silhouette larger than this (the object at the lens) is not corrected


class Occlusion(NamedTuple):
    correction: tuple[float, float]  # (du, dv) px: add to the detected centroid to get the centre's pixel
    visible_fraction: float  # area seen / area of the whole silhouette, 0..1


NONE = Occlusion((0.0, 0.0), 1.0)


def cube_corners(xy, yaw: float, size: float) -> np.ndarray:
    """The eight corners of the object's cube standing on the floor at ``xy`` turned by ``yaw``."""
    return corners(Box(np.array([xy[0], xy[1], size / 2.0]), yaw, np.full(3, size)))


def _hull(points_3d: np.ndarray, intrinsics, cam_pos, cam_R) -> np.ndarray | None:
    """The image polygon (K, 2) of a convex solid's corners; None if any corner is behind the camera."""
    u, v, in_front = project_point(points_3d, intrinsics, cam_pos, cam_R)
    if not np.all(in_front):
        return None
    return cv2.convexHull(np.stack([u, v], axis=1).astype(np.float32)).reshape(-1, 2)


def _fill(mask: np.ndarray, poly: np.ndarray, origin: np.ndarray, value: int) -> None:
    cells = np.round((poly - origin) * SUPERSAMPLE).astype(np.int32)
    cv2.fillConvexPoly(mask, cells, value)


def _raster_centroid(mask: np.ndarray) -> np.ndarray | None:
    rows, cols = np.nonzero(mask)
    if rows.size == 0:
        return None
    return np.array([cols.mean(), rows.mean()]) / SUPERSAMPLE


def _overlapping(boxes: list[Box], depth: float, window, intrinsics, cam_pos, cam_R) -> list[np.ndarray]:
    """Image polygons of the boxes nearer the camera than ``depth`` whose bounds meet ``window`` (lo, hi)."""
    nearer = [b for b in boxes if float(np.linalg.norm(b.centre - cam_pos)) < depth]
    if not nearer:
        return []
    u, v, in_front = project_point(corners_of(nearer).reshape(-1, 3), intrinsics, cam_pos, cam_R)
    points = np.stack([u, v], axis=-1).reshape(len(nearer), 8, 2)
    points = points[in_front.reshape(len(nearer), 8).all(axis=1)]  # a box reaching behind the lens: too near
    lo, hi = window
    meets = np.all(points.max(axis=1) >= lo, axis=1) & np.all(points.min(axis=1) <= hi, axis=1)
    return [cv2.convexHull(p.astype(np.float32)).reshape(-1, 2) for p in points[meets]]


def _well_inside(intrinsics, cam_pos, cam_R, object_xy, size: float, image_size) -> bool:
    """Whether the cube's bounding sphere (radius rho = sqrt(3)/2 size) projects inside the image, whatever its
    yaw: its image lies within f rho / (d - rho) (1 + tan^2 theta) px of the centre's projection (depth d along
    the axis, theta off it; the off-axis stretch bounded generously)."""
    fx, fy, cx, cy = focal_centre(intrinsics)
    centre = np.array([object_xy[0], object_xy[1], size / 2.0])
    u, v, in_front = project_point(centre, intrinsics, cam_pos, cam_R)
    depth = float((centre - cam_pos) @ np.asarray(cam_R, float)[:, 2])
    rho = 0.5 * math.sqrt(3.0) * size
    if not in_front or depth <= 2.0 * rho:
        return False
    r = max(fx, fy) * rho / (depth - rho) * (1.0 + ((u - cx) / fx) ** 2 + ((v - cy) / fy) ** 2)
    w, h = image_size
    return -0.5 + r <= u <= w - 0.5 - r and -0.5 + r <= v <= h - 0.5 - r


def _outside_image(mask: np.ndarray, origin: np.ndarray, image_size: tuple[int, int]) -> None:
    """Clear the cells of ``mask`` (window at pixel ``origin``) outside the image, [-0.5, w - 0.5] x [-0.5, h - 0.5]
    in pixel coordinates (the OpenCV convention: pixel centres at integers)."""
    lo = np.clip(np.ceil((-0.5 - origin) * SUPERSAMPLE).astype(int), 0, None)  # first cell inside
    hi = np.floor((np.asarray(image_size, float) - 0.5 - origin) * SUPERSAMPLE).astype(int) + 1  # first past it
    mask[:, : lo[0]] = 0
    mask[: lo[1], :] = 0
    mask[:, max(hi[0], 0) :] = 0
    mask[max(hi[1], 0) :, :] = 0


def beyond_the_arm(cam_pos, object_xy, object_radius: float, mount_xy, reach: float, top: float) -> bool:
    """Whether no part of the arm can lie between the camera and the object, so nothing need be projected.

    Every arm point is within ``s_max = |camera - mount| + reach`` of the camera on the ground and at most ``top``
    high (``arm_body.arm_bounds``); every object point is at least ``d = |camera - object| - object_radius`` away
    and at least at the floor. The lowest ray to the object, from the camera's height ``H`` to the floor at
    ``d``, is at ``H (1 - s / d)`` over ground distance ``s``, so all rays clear the arm when
    ``H (1 - s_max / d) > top``.
    """
    cam = np.asarray(cam_pos, float)
    height = cam[2]
    d = float(np.hypot(*(np.asarray(object_xy, float)[:2] - cam[:2]))) - object_radius
    s_max = float(np.hypot(*(np.asarray(mount_xy, float)[:2] - cam[:2]))) + reach
    return height > top and d > s_max and height * (1.0 - s_max / d) > top


def occlusion(intrinsics, cam_pos, cam_R, object_xy, object_yaw: float, object_size: float,
              occluders: list[Box], image_size: tuple[int, int] | None = None) -> Occlusion:  # fmt: skip
    """The centre's pixel correction and the visible share for the object at ``object_xy`` (module docstring).

    ``occluders`` are world-frame boxes (``arm_body.in_world``); those farther from the camera than the object
    are behind it and ignored. ``image_size`` (width, height) px: the border cuts what lies outside it (None:
    an unbounded image, the arm alone).
    """
    cam_pos = np.asarray(cam_pos, float)
    if not occluders and (image_size is None or _well_inside(intrinsics, cam_pos, cam_R, object_xy, object_size,
                                                             image_size)):  # fmt: skip
        return NONE  # nothing can hide any of it: most frames, decided without the raster
    obj = _hull(cube_corners(object_xy, object_yaw, object_size), intrinsics, cam_pos, cam_R)
    if obj is None:
        return NONE
    centre = np.array([object_xy[0], object_xy[1], object_size / 2.0])
    depth = float(np.linalg.norm(centre - cam_pos))
    lo, hi = obj.min(axis=0), obj.max(axis=0)
    hulls = _overlapping(occluders, depth, (lo, hi), intrinsics, cam_pos, cam_R)
    cut = image_size is not None and not (np.all(lo >= -0.5) and np.all(hi <= np.asarray(image_size, float) - 0.5))
    origin = np.floor(lo) - 1.0
    shape = np.ceil((hi - origin) * SUPERSAMPLE).astype(int) + 2  # cells: x, y
    if not (hulls or cut) or shape.max() > _MAX_WINDOW:
        return NONE
    mask = np.zeros((shape[1], shape[0]), np.uint8)
    _fill(mask, obj, origin, 1)
    whole = _raster_centroid(mask)
    area = int(np.count_nonzero(mask))
    for h in hulls:
        _fill(mask, h, origin, 0)
    if cut:
        _outside_image(mask, origin, image_size)
    seen = _raster_centroid(mask)
    if whole is None:
        return NONE
    if seen is None:
        return Occlusion((0.0, 0.0), 0.0)
    correction = whole - seen
    fraction = float(np.count_nonzero(mask)) / area if area else 1.0
    return Occlusion((float(correction[0]), float(correction[1])), fraction)
