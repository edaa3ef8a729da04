"""Track initiation: two-point and least-squares position/velocity fits, and the tracker started from them."""

import numpy as np
import pytest

from services.estimator import ObjectTracker, TrackerConfig
from services.estimator.initiation import fit_position_velocity


def test_two_point_fit_is_the_classic_formula():
    R1, R2 = np.diag([1e-4, 4e-4]), np.array([[2e-4, 5e-5], [5e-5, 1e-4]])
    points = [(1.0, np.array([0.0, 0.0]), R1), (1.3, np.array([0.03, 0.06]), 2 * R1), (1.5, np.array([0.08, 0.1]), R2)]
    x, P = fit_position_velocity(points, "two_point")  # ignores the middle point
    dt = 0.5
    np.testing.assert_allclose(x, [0.08, 0.1, 0.16, 0.2])
    np.testing.assert_allclose(P[:2, :2], R2, atol=1e-15)
    np.testing.assert_allclose(P[:2, 2:], R2 / dt, atol=1e-15)
    np.testing.assert_allclose(P[2:, 2:], (R1 + R2) / dt**2, atol=1e-12)


def test_least_squares_fit_recovers_a_line_and_averages_noise():
    R = 1e-4 * np.eye(2)
    stamps = np.arange(6) * 0.1
    line = [(t, np.array([0.5 + 0.12 * t, -0.2 + 0.09 * t]), R) for t in stamps]
    x, P = fit_position_velocity(line, "least_squares")
    np.testing.assert_allclose(x, [0.5 + 0.12 * 0.5, -0.2 + 0.09 * 0.5, 0.12, 0.09], atol=1e-12)
    # velocity variance sigma^2 / sum (t - mean t)^2: 29 % below the two-point 2 sigma^2 / 0.5^2 with six points
    assert P[2, 2] == pytest.approx(1e-4 / np.sum((stamps - stamps.mean()) ** 2))
    assert P[2, 2] < 0.72 * fit_position_velocity(line, "two_point")[1][2, 2]


def test_tracker_with_two_point_initialisation():
    tracker = ObjectTracker(TrackerConfig(init_strategy="two_point", init_min_points=2, init_min_span_s=0.0))
    R = 1e-6 * np.eye(2)
    assert tracker.update(0.0, [0.0, 0.0], R).reason == "tentative"
    assert tracker.update(0.5, [0.0, 0.08], R).reason == "initialised"
    e = tracker.estimate(0.5)
    assert e.state[2] == pytest.approx(np.pi / 2) and e.state[3] == pytest.approx(0.16)
    assert e.state[4] == 0.0 and e.cov[4, 4] == pytest.approx(TrackerConfig().init_turn_rate_std ** 2)
