"""The shared planar maths: one wrap convention, the constant-twist arc, frames."""

import math

import numpy as np
import pytest

from services.common.planar import advance_arc, base_to_world, world_to_base, wrap, wrap_scalar


def test_wrap_is_half_open_at_plus_pi_everywhere():
    angles = [0.0, math.pi, -math.pi, 3 * math.pi / 2, 7.0, -7.0]
    want = [0.0, -math.pi, -math.pi, -math.pi / 2, 7.0 - 2 * math.pi, -7.0 + 2 * math.pi]
    np.testing.assert_allclose(wrap(angles), want, atol=1e-12)
    assert [wrap_scalar(a) for a in angles] == pytest.approx(want, abs=1e-12)


def test_the_arc_is_exact_and_continuous_through_a_zero_turn_rate():
    x, y, h = advance_arc(0.0, 0.0, 0.0, 0.2, 0.5, np.array([math.pi / 0.5]))  # half a turn of radius 0.4
    np.testing.assert_allclose([x[0], y[0], h[0]], [0.0, 2 * 0.2 / 0.5, math.pi], atol=1e-12)
    straight = advance_arc(0.0, 0.0, 0.3, 0.2, 0.0, 2.0)
    for w in (1e-12, 1e-9, 1e-6):  # the v / w form cancels here; the chord form does not
        np.testing.assert_allclose(
            advance_arc(0.0, 0.0, 0.3, 0.2, w, 2.0), straight, atol=4.0 * w
        )  # the true arc is w t off


def test_scalar_and_array_arcs_agree():
    rng = np.random.default_rng(3)
    for _ in range(200):
        args = rng.normal(size=6)
        scalar = advance_arc(*(float(a) for a in args))
        array = advance_arc(*(np.array([a]) for a in args))
        np.testing.assert_allclose(np.ravel(array), scalar, rtol=1e-12, atol=1e-12)


def test_frames_are_inverse():
    pts = np.random.default_rng(1).normal(size=(20, 2))
    back = base_to_world(world_to_base(pts, 0.4, -1.0, 2.1), 0.4, -1.0, 2.1)
    np.testing.assert_allclose(back, pts, atol=1e-12)
