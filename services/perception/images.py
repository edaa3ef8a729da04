"""Camera frames: decode the wire bytes into an image and refuse anything that is not one.

An image is an ``H x W x 3`` ``uint8`` RGB array, row-major (row = v, column = u). A frame on the wire is the
same bytes, row after row, with its width and height declared beside it; a frame whose byte count does not
match its declared size is garbage (a truncated or mislabelled message), never something to reshape and guess.
Every check raises ``ValueError`` with the reason, so the node can log it once and carry on.
"""

from __future__ import annotations

import math

import numpy as np

CHANNELS = 3


def _check_size(width: int, height: int) -> None:
    for name, value in (("width", width), ("height", height)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value <= 0:
            raise ValueError(f"frame {name} must be a positive integer, got {value!r}")


def decode_frame(data: bytes, width: int, height: int) -> np.ndarray:
    """Turn ``width * height * 3`` RGB bytes into a read-only ``(height, width, 3)`` uint8 image."""
    _check_size(width, height)
    if not isinstance(data, bytes | bytearray | memoryview):
        raise ValueError(f"frame data must be bytes, got {type(data).__name__}")
    expected = width * height * CHANNELS
    if len(data) == 0:
        raise ValueError(f"frame data is empty (expected {expected} bytes for {width}x{height} RGB)")
    if len(data) != expected:
        raise ValueError(
            f"frame data has {len(data)} bytes, expected {expected} for {width}x{height} RGB "
            f"(width * height * {CHANNELS})"
        )
    return np.frombuffer(data, dtype=np.uint8).reshape(height, width, CHANNELS)


def validate_image(image: object, width: int | None = None, height: int | None = None) -> np.ndarray:
    """Return ``image`` if it is an ``H x W x 3`` uint8 array (of the declared size, when given)."""
    if not isinstance(image, np.ndarray):
        raise ValueError(f"image must be a numpy array, got {type(image).__name__}")
    if image.dtype != np.uint8:
        raise ValueError(f"image dtype must be uint8, got {image.dtype}")
    if image.ndim != 3 or image.shape[2] != CHANNELS:
        raise ValueError(f"image must have shape (H, W, 3), got {image.shape}")
    if image.shape[0] == 0 or image.shape[1] == 0:
        raise ValueError(f"image is empty: shape {image.shape}")
    if width is not None and height is not None and image.shape[:2] != (height, width):
        raise ValueError(f"image is {image.shape[1]}x{image.shape[0]}, declared {width}x{height}")
    return image


def crop_around(image: np.ndarray, u: float, v: float, half: float) -> tuple[np.ndarray, int, int]:
    """The pixels of ``image`` whose centres lie within ``half`` of ``(u, v)`` on both axes, and the origin.

    Clipped to the image (never empty: at least the nearest edge pixel). A point at ``(u, v)`` in the image is
    at ``(u - x0, v - y0)`` in the window.
    """
    height, width = image.shape[:2]
    x0 = min(max(0, math.ceil(u - half)), width - 1)
    y0 = min(max(0, math.ceil(v - half)), height - 1)
    x1 = max(x0 + 1, min(width, math.floor(u + half) + 1))
    y1 = max(y0 + 1, min(height, math.floor(v + half) + 1))
    return image[y0:y1, x0:x1], x0, y0
