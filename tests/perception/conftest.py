"""Shared fixtures for the perception tests: cameras at the two resolutions the issue measures."""

from __future__ import annotations

import math

import pytest

from services.common.camera import Intrinsics

VERTICAL_FOV = math.radians(60.0)


@pytest.fixture
def k160() -> Intrinsics:
    return Intrinsics.from_fov(160, 120, VERTICAL_FOV)


@pytest.fixture(params=[(160, 120), (320, 240)], ids=["160x120", "320x240"])
def k_any(request) -> Intrinsics:
    return Intrinsics.from_fov(*request.param, VERTICAL_FOV)
