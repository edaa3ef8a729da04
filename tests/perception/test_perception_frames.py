"""Garbage frames are refused with a clear ValueError; good ones decode to H x W x 3 uint8."""

from __future__ import annotations

import numpy as np
import pytest

from services.perception.detectors import make_detector
from services.perception.images import crop_around, decode_frame, validate_image


def test_decode_round_trip():
    image = np.arange(4 * 3 * 3, dtype=np.uint8).reshape(3, 4, 3)
    decoded = decode_frame(image.tobytes(), 4, 3)
    assert decoded.shape == (3, 4, 3) and decoded.dtype == np.uint8
    np.testing.assert_array_equal(decoded, image)


@pytest.mark.parametrize(
    ("data", "width", "height", "reason"),
    [
        (b"", 160, 120, "empty"),
        (bytes(160 * 120 * 3 - 1), 160, 120, "expected 57600"),
        (bytes(160 * 120 * 4), 160, 120, "has 76800 bytes"),
        (bytes(320 * 240 * 3), 160, 120, "expected 57600"),
        ("not bytes", 160, 120, "must be bytes"),
        (bytes(12), 0, 4, "width must be a positive integer"),
        (bytes(12), 2, -2, "height must be a positive integer"),
        (bytes(12), 2.0, 2, "width must be a positive integer"),
    ],
)
def test_decode_rejects_garbage(data, width, height, reason):
    with pytest.raises(ValueError, match=reason):
        decode_frame(data, width, height)


@pytest.mark.parametrize(
    ("image", "reason"),
    [
        (np.zeros((120, 160, 3), np.float32), "dtype must be uint8"),
        (np.zeros((120, 160), np.uint8), r"shape \(H, W, 3\)"),
        (np.zeros((120, 160, 4), np.uint8), r"shape \(H, W, 3\)"),
        (np.zeros((0, 160, 3), np.uint8), "empty"),
        ([[1, 2, 3]], "numpy array"),
        (None, "numpy array"),
    ],
)
def test_validate_rejects_garbage(image, reason):
    with pytest.raises(ValueError, match=reason):
        validate_image(image)


def test_validate_checks_declared_size():
    with pytest.raises(ValueError, match="declared 320x240"):
        validate_image(np.zeros((120, 160, 3), np.uint8), 320, 240)


@pytest.mark.parametrize("name", ["colour", "blocks"])
def test_detectors_refuse_garbage(name):
    detector = make_detector(name)
    with pytest.raises(ValueError, match="dtype"):
        detector.detect(np.zeros((120, 160, 3), np.int16))
    # and keep working afterwards
    assert not detector.detect(np.full((120, 160, 3), 128, np.uint8)).found


def test_crop_around_clips_to_the_image():
    image = np.zeros((10, 20, 3), np.uint8)
    window, x0, y0 = crop_around(image, 1.2, 8.7, 3.0)
    assert (x0, y0) == (0, 6) and window.shape == (4, 5, 3)  # centres in [-1.8, 4.2] x [5.7, 9]
    window, x0, y0 = crop_around(image, 100.0, -50.0, 2.0)  # far off the image: still a valid window
    assert window.size > 0 and 0 <= x0 < 20 and 0 <= y0 < 10
