"""Track initiation: two-point and least-squares position/velocity fits, and the tracker started from them."""

import numpy as np
import pytest
from scipy.stats import chi2

from services.estimator import ObjectTracker, TrackerConfig
from services.estimator.initiation import consistent_tail, fit_position_velocity, fit_residual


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


def _line(stamps, R, offset=(0.0, 0.0)):
    return [(t, np.array([0.5 + 0.07 * t + offset[0], -0.2 + offset[1]]), R) for t in stamps]


def test_a_line_with_noise_is_consistent_and_kept_whole():
    rng = np.random.default_rng(3)
    R = 1e-5 * np.eye(2)
    points = [(t, z + rng.normal(0, np.sqrt(1e-5), 2), R) for t, z, _ in _line(np.arange(10) * 0.05, R)]
    x, _ = fit_position_velocity(points, "least_squares")
    assert fit_residual(points, x) < chi2.ppf(0.999, 2 * len(points) - 4)
    assert consistent_tail(points, 0.999) == tuple(points)


def test_a_step_in_the_points_drops_the_points_before_it():
    """Five points 4 cm off (a first template cut by the image border), then five on the line (eq. T1)."""
    R = (4e-3) ** 2 * np.eye(2)
    stamps = np.arange(10) * 0.05
    points = _line(stamps[:5], R, offset=(-0.025, 0.04)) + _line(stamps[5:], R)
    x, _ = fit_position_velocity(points, "least_squares")
    assert fit_residual(points, x) > chi2.ppf(0.999, 16)  # the line through the step is refused
    assert consistent_tail(points, 0.999) == tuple(points[5:])
    assert consistent_tail(points, 1.0) == tuple(points)  # probability 1 keeps every point


def test_the_tracker_starts_from_the_points_after_a_step_with_the_right_heading():
    """The step as the tracker sees it: without eq. T1 the track starts heading across the step (-y, at
    0.13 m/s) where the object moves along +x at 0.07 m/s."""
    R = (4e-3) ** 2 * np.eye(2)
    stamps = np.arange(19) * 0.05
    points = _line(stamps[:5], R, offset=(-0.025, 0.04)) + _line(stamps[5:], R)

    def first_estimate(cfg):
        tracker = ObjectTracker(cfg)
        for t, z, R_i in points:
            if tracker.update(t, z, R_i).reason == "initialised":
                return tracker.estimate(t)

    robust, naive = first_estimate(TrackerConfig()), first_estimate(TrackerConfig(init_fit_probability=1.0))
    assert abs(robust.state[2]) < 0.05 and robust.state[3] == pytest.approx(0.07, abs=2e-3)
    assert abs(naive.state[2]) > 0.5  # the step's direction
