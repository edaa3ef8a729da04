"""The world's camera: projection, PyBullet rendering, and the model mode's noisy projection.

Conventions and intrinsics: services/common/camera.py (OpenCV pixels, camera frame x right, y down, z forward);
``rot`` maps camera vectors into the world.

PyBullet's renderer takes an OpenGL view matrix (camera looks down -z, y up) and a gluPerspective projection.
Measured (tests/sim/test_camera.py): TinyRenderer samples pixel (col, row) at window coordinates
(col, H - 1 - row) from the bottom-left corner, not at OpenGL's pixel centres (col + 0.5, H - row - 0.5); with a
plain gluPerspective the mask centroid sits +0.5 px right and -0.5 px up of the OpenCV projection. The projection
matrix below shifts the image by that half pixel, so with the intrinsics above a point's OpenCV projection lands
where the renderer draws it (tested against the segmentation mask's centroid).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from services.common.camera import Intrinsics

NEAR = 0.02  # m: near clipping plane

# OpenCV camera axes expressed in a link frame whose x is the optical axis, y left, z up (the URDF camera link)
LINK_TO_OPENCV = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True)
class CameraPose:
    pos: np.ndarray  # optical centre in the world, m
    rot: np.ndarray  # 3x3, camera (OpenCV axes) to world

    @classmethod
    def from_link(cls, pos, quat_xyzw) -> CameraPose:
        """Pose of a camera looking along the link's x axis (the URDF camera link)."""
        return cls(np.asarray(pos, float), quat_to_matrix(quat_xyzw) @ LINK_TO_OPENCV)

    @classmethod
    def look_at(cls, eye, target, up=(0.0, 0.0, 1.0)) -> CameraPose:
        eye, target, up = (np.asarray(a, float) for a in (eye, target, up))
        z = target - eye
        z /= np.linalg.norm(z)
        x = np.cross(z, up)
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        return cls(eye, np.column_stack([x, y, z]))


def quat_to_matrix(q) -> np.ndarray:
    """Rotation matrix of a unit quaternion (x, y, z, w), PyBullet's order."""
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def project(k: Intrinsics, pose: CameraPose, point) -> tuple[float, float] | None:
    """OpenCV pixel of a world point, or None when it is behind the camera, beyond the far plane or off the image."""
    p = pose.rot.T @ (np.asarray(point, float) - pose.pos)
    if not NEAR < p[2] < k.far:
        return None
    u = k.fx * p[0] / p[2] + k.cx
    v = k.fy * p[1] / p[2] + k.cy
    return (float(u), float(v)) if k.contains(u, v) else None


def project_many(k: Intrinsics, pose: CameraPose, points: np.ndarray) -> np.ndarray:
    """OpenCV pixels (N x 2) of world points (N x 3) in front of the camera; NaN for the others."""
    p = (np.asarray(points, float) - pose.pos) @ pose.rot
    out = np.full((len(p), 2), np.nan)
    ahead = p[:, 2] > NEAR
    out[ahead, 0] = k.fx * p[ahead, 0] / p[ahead, 2] + k.cx
    out[ahead, 1] = k.fy * p[ahead, 1] / p[ahead, 2] + k.cy
    return out


def view_matrix(pose: CameraPose) -> list[float]:
    """OpenGL view matrix (column-major, as PyBullet takes it): GL axes are OpenCV's with y and z flipped."""
    r_gl = pose.rot * np.array([1.0, -1.0, -1.0])
    m = np.eye(4)
    m[:3, :3] = r_gl.T
    m[:3, 3] = -r_gl.T @ pose.pos
    return m.flatten(order="F").tolist()


def projection_matrix(k: Intrinsics) -> list[float]:
    """gluPerspective, vertical fov, aspect W/H (column-major): x_ndc = f X / (aspect Z), f = 1 / tan(fov / 2)."""
    f = 1.0 / math.tan(k.fov / 2.0)
    aspect = k.width / k.height
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 2] = (k.far + NEAR) / (NEAR - k.far)
    m[2, 3] = 2.0 * k.far * NEAR / (NEAR - k.far)
    m[3, 2] = -1.0
    # TinyRenderer samples pixel (col, row) at window coordinates (col, H - 1 - row), half a pixel off the
    # OpenGL centres (col + 0.5, H - row - 0.5): shift the image by -1/2 px in x and y so that it samples the
    # pinhole model's pixel centres, where cx = (W - 1) / 2 and cy = (H - 1) / 2 hold.
    m[0, 2] = 1.0 / k.width  # x_ndc -= 1/W (half a pixel), as x_clip += (1/W) * Z with w_clip = -Z
    m[1, 2] = 1.0 / k.height
    return m.flatten(order="F").tolist()


@dataclass(frozen=True)
class Floor:
    """The ground plane z = 0 as the camera sees it: an endless checker of ``square`` squares (like the physics
    plane), with the sky above the horizon and beyond the far plane.

    TinyRenderer spends most of a frame filling the floor (about 0.3 us a pixel: 6 of the 7 ms at 160x120), so the
    floor has no visual shape in the physics scene and :meth:`paint` draws it instead: the floor's image is a
    homography of the plane, warped from one checker tile in well under a millisecond. Exact for a flat floor
    that lies below everything else in view.
    """

    square: float
    dark: tuple[int, int, int]  # where floor(x / square) + floor(y / square) is even
    light: tuple[int, int, int]
    sky: tuple[int, int, int] = (205, 212, 220)
    tile_px: int = 8  # texture pixels per square
    shade: float = 0.935  # TinyRenderer's default light on an upward face: the textured mesh floor looks the same

    def tile(self) -> np.ndarray:
        n = self.tile_px
        img = np.empty((2 * n, 2 * n, 3), np.uint8)
        img[:] = np.round(np.multiply(self.light, self.shade))
        img[:n, :n] = np.round(np.multiply(self.dark, self.shade))
        img[n:, n:] = img[:n, :n]
        return img

    def paint(self, k: Intrinsics, pose: CameraPose, rgb: np.ndarray, background: np.ndarray) -> None:
        """Fill the ``background`` pixels of ``rgb`` with the floor (or the sky), in place."""
        # pixel -> ray d = R K^-1 (u, v, 1); its floor hit c - (c_z / d_z) d is, in homogeneous form,
        # (c_x d_z - c_z d_x, c_y d_z - c_z d_y, d_z): one 3x3 homography from the image onto the plane
        k_inv = np.array([[1 / k.fx, 0, -k.cx / k.fx], [0, 1 / k.fy, -k.cy / k.fy], [0, 0, 1]])
        m, c = pose.rot @ k_inv, pose.pos
        onto_floor = np.array([c[0] * m[2] - c[2] * m[0], c[1] * m[2] - c[2] * m[1], m[2]])
        # floor metres -> tile pixels; nearest sampling rounds, so shift by half a texel to cut at the squares
        s = self.tile_px / self.square
        to_tile = np.array([[s, 0, -0.5], [0, s, -0.5], [0, 0, 1]])
        floor = cv2.warpPerspective(
            self.tile(), to_tile @ onto_floor, (k.width, k.height),
            flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_WRAP,
        )  # fmt: skip
        # sky: rays that rise, or meet the floor beyond the far plane (the hit's camera depth is -c_z / d_z)
        d_z = m[2, 0] * np.arange(k.width)[None, :] + m[2, 1] * np.arange(k.height)[:, None] + m[2, 2]
        floor[d_z >= -c[2] / k.far] = self.sky
        cv2.copyTo(floor, background.astype(np.uint8), rgb)


@dataclass(frozen=True)
class Rendered:
    rgb: np.ndarray  # H x W x 3 uint8
    seg: np.ndarray  # H x W int: body unique id per pixel, -1 for background


def render(client, k: Intrinsics, pose: CameraPose, floor: Floor | None = None, segmentation: bool = True) -> Rendered:
    """One image from the PyBullet client (TinyRenderer: CPU, deterministic, no shadows), floor painted in."""
    flags = 0 if segmentation else client.ER_NO_SEGMENTATION_MASK
    _, _, rgba, depth, seg = client.getCameraImage(
        k.width,
        k.height,
        viewMatrix=view_matrix(pose),
        projectionMatrix=projection_matrix(k),
        renderer=client.ER_TINY_RENDERER,
        shadow=0,
        flags=flags,
    )
    rgb = np.array(np.asarray(rgba, np.uint8).reshape(k.height, k.width, 4)[:, :, :3])
    seg = np.asarray(seg).reshape(k.height, k.width)
    if floor is not None:
        # background: no body in the mask, or (without a mask) the depth buffer left at the far plane
        far = np.asarray(depth).reshape(k.height, k.width) >= np.nextafter(np.float32(1), np.float32(0))
        floor.paint(k, pose, rgb, seg < 0 if segmentation else far)
    return Rendered(rgb, seg)


def mask_centroid(seg: np.ndarray, body_id: int) -> tuple[float, float] | None:
    """Centroid (u, v) of the pixels showing ``body_id``, in OpenCV pixel coordinates; None if none do."""
    rows, cols = np.nonzero(seg == body_id)
    if rows.size == 0:
        return None
    return (float(cols.mean()), float(rows.mean()))


class PixelNoise:
    """The model camera's measurement noise: isotropic Gaussian pixels from a seeded generator.

    One draw per frame whether or not the object is in view, so the stream (and every later frame) depends only on
    the seed and the frame count.
    """

    def __init__(self, seed: int, std_px: float):
        self._rng = np.random.default_rng(np.random.SeedSequence([seed, 0xCA3E]))
        self._std = std_px

    def apply(self, k: Intrinsics, pixel: tuple[float, float] | None) -> tuple[float, float] | None:
        du, dv = self._rng.normal(0.0, self._std, 2) if self._std > 0 else (0.0, 0.0)
        if pixel is None:
            return None
        return (pixel[0] + float(du), pixel[1] + float(dv))


# ---------------------------------------------------------------- overview image -------------------------------

OVERVIEW_SIZE = (640, 480)
_ROBOT_TRAIL = (40, 90, 230)  # RGB
_OBJECT_TRAIL = (235, 90, 20)


def overview_pose(points: np.ndarray, fov: float, aspect: float) -> CameraPose:
    """An oblique view from the south, 55 deg down, far enough back to hold every point."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre = (lo + hi) / 2.0
    radius = max(0.8, float(np.linalg.norm(hi - lo)) / 2.0 + 0.4)
    dist = radius / math.tan(min(fov, fov * aspect) / 2.0) * 1.05
    down = math.radians(55.0)
    eye = np.array([centre[0], centre[1] - dist * math.cos(down), dist * math.sin(down)])
    return CameraPose.look_at(eye, np.array([centre[0], centre[1], 0.0]))


def save_overview(client, path, floor: Floor, robot_trail, object_trail, capture_xy=None) -> None:
    """Render the whole scene and draw the paths so far (robot blue, object orange, capture point ringed)."""
    w, h = OVERVIEW_SIZE
    fov = math.radians(50.0)
    trails = [np.array([(x, y, 0.0) for x, y in t]) for t in (robot_trail, object_trail)]
    pose = overview_pose(np.vstack(trails), fov, w / h)
    k = Intrinsics.from_fov(w, h, fov, far=4.0 * float(np.linalg.norm(pose.pos - trails[0][-1])) + 5.0)
    img = render(client, k, pose, floor, segmentation=False).rgb
    for trail, colour in zip(trails, (_ROBOT_TRAIL, _OBJECT_TRAIL)):
        px = project_many(k, pose, trail)
        px = px[~np.isnan(px).any(axis=1)]
        cv2.polylines(img, [np.round(px).astype(np.int32)], False, colour, 2, cv2.LINE_AA)
    if capture_xy is not None:
        c = project(k, pose, (*capture_xy, 0.0))
        if c is not None:
            cv2.circle(img, (round(c[0]), round(c[1])), 9, (255, 255, 255), 2, cv2.LINE_AA)
    cv2.imwrite(str(path), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
