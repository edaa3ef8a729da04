"""Pixel <-> ground plane: the ray-plane intersection, its Jacobian, and the measurement covariance.

**Ray.** Pixel ``(u, v)`` looks along ``r = ((u - cx) / fx, (v - cy) / fy, 1)`` in the camera frame, i.e.
``d = R r`` in the world from the optical centre ``p``.

**Plane.** The object's centre moves in the plane ``z = h`` (``h`` = 0.03 m, half the cube). The ray meets it
at ``X = p + t d`` with ``t = (h - p_z) / d_z``; only ``t > 0`` is a point ahead of the camera (a pixel at or
above the horizon has no ground point: ``pixel_to_ground`` returns None).

**Jacobian.** With ``q`` = u or v, ``dd/du = R[:, 0] / fx``, ``dd/dv = R[:, 1] / fy`` and
``dt/dq = -t (dd_z/dq) / d_z``, so

    dX/dq = t (dd/dq - d (dd_z/dq) / d_z),

whose x, y rows form the 2x2 ``J = d(x, y)/d(u, v)``.

**Covariance.** A pixel error with covariance ``diag(sigma_u^2, sigma_v^2)`` maps to ``Sigma = J diag J^T`` on
the ground. For a camera at height ``H`` above the plane seeing a point at ground range ``D`` under depression
``alpha = atan(H / D)``, ``dD/dalpha = -(H^2 + D^2) / H``: a pixel (``1/f`` rad) of error along the image's
vertical moves the point by ``(H^2 + D^2) / (H f) ~ D^2 / (H f)`` in range, but only by ``~ D / f`` sideways.
Range error therefore grows roughly with distance squared, and far measurements are trusted much less.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from services.common.camera import Intrinsics

_PARALLEL = 1e-9  # |d_z| below this: the ray runs along the plane


class GroundPoint(NamedTuple):
    xy: np.ndarray  # (2,) world x, y on the plane, m
    J: np.ndarray  # (2, 2) d(x, y) / d(u, v), m per pixel


def focal_centre(K) -> tuple[float, float, float, float]:
    """(fx, fy, cx, cy) from ``Intrinsics`` or a 3x3 camera matrix."""
    if isinstance(K, Intrinsics):
        return K.fx, K.fy, K.cx, K.cy
    K = np.asarray(K, float)
    if K.shape != (3, 3):
        raise ValueError(f"intrinsics must be Intrinsics or a 3x3 matrix, got shape {K.shape}")
    return K[0, 0], K[1, 1], K[0, 2], K[1, 2]


def pixel_ray(u: float, v: float, K) -> np.ndarray:
    """Camera-frame direction ``((u - cx) / fx, (v - cy) / fy, 1)`` of pixel ``(u, v)`` (not normalised)."""
    fx, fy, cx, cy = focal_centre(K)
    return np.array([(u - cx) / fx, (v - cy) / fy, 1.0])


def pixel_to_ground(
    u: float,
    v: float,
    intrinsics,
    cam_pos: np.ndarray,
    cam_R: np.ndarray,
    plane_z: float,
) -> GroundPoint | None:
    """Where pixel ``(u, v)``'s ray meets the plane ``z = plane_z``, and the Jacobian; None if never ahead."""
    fx, fy, _, _ = focal_centre(intrinsics)
    cam_pos, cam_R = np.asarray(cam_pos, float), np.asarray(cam_R, float)
    d = cam_R @ pixel_ray(u, v, intrinsics)
    if abs(d[2]) < _PARALLEL:
        return None
    t = (plane_z - cam_pos[2]) / d[2]
    if not t > 0.0:
        return None
    dd = np.stack([cam_R[:, 0] / fx, cam_R[:, 1] / fy], axis=1)  # (3, 2): dd/du, dd/dv
    dX = t * (dd - np.outer(d, dd[2]) / d[2])
    return GroundPoint((cam_pos + t * d)[:2], dX[:2])


def ground_covariance(J: np.ndarray, pixel_sigma) -> np.ndarray:
    """``J diag(sigma_u^2, sigma_v^2) J^T``: the ground covariance of a pixel error (sigma scalar or pair)."""
    sigma = np.broadcast_to(np.asarray(pixel_sigma, float), (2,))
    return J @ np.diag(sigma**2) @ J.T


def project_point(xyz, intrinsics, cam_pos: np.ndarray, cam_R: np.ndarray):
    """World point(s) ``xyz`` ((3,) or (N, 3)) -> ``(u, v, in_front)``; u, v are NaN behind the camera."""
    fx, fy, cx, cy = focal_centre(intrinsics)
    local = (np.asarray(xyz, float) - np.asarray(cam_pos, float)) @ np.asarray(cam_R, float)  # R^T (X - p)
    z = local[..., 2]
    in_front = z > _PARALLEL
    safe_z = np.where(in_front, z, np.nan)
    u = fx * local[..., 0] / safe_z + cx
    v = fy * local[..., 1] / safe_z + cy
    if np.ndim(u) == 0:
        return float(u), float(v), bool(in_front)
    return u, v, in_front
