"""Time-correlated measurement error (correlation.py, eq. C1): the filter stays consistent when perception's
error is an AR(1) bias plus white noise, as its calibration states it."""

import math

import numpy as np
import pytest

from deploy.evaluation import synthetic_tracks as synthetic
from services.estimator import ObjectTracker, TrackerConfig
from services.estimator.correlation import r_scale

LEGS = [(8.0, 0.10, 0.0), (8.0, 0.10, np.radians(-10.0)), (20.0, 0.10, np.radians(8.0))]
TAU, SHARE, SIGMA, DT = 1.2, 0.7, 0.01, 0.05  # the calibrated pipeline's figures, 20 Hz


def correlated_errors(rng, n: int) -> np.ndarray:
    """(n, 2) errors of variance SIGMA^2 per axis, SHARE of it AR(1) with time constant TAU."""
    rho = math.exp(-DT / TAU)
    bias = np.zeros((n, 2))
    bias[0] = rng.normal(0.0, 1.0, 2)
    for k in range(1, n):
        bias[k] = rho * bias[k - 1] + math.sqrt(1 - rho**2) * rng.normal(0.0, 1.0, 2)
    white = rng.normal(0.0, 1.0, (n, 2))
    return SIGMA * (math.sqrt(SHARE) * bias + math.sqrt(1 - SHARE) * white)


def run(correlated: bool, seeds=range(6)) -> float:
    """Mean 5-D NEES after 5 s over a few 30 s runs."""
    nees = []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        truth = synthetic.leg_truth((0.0, 0.0, 0.3), LEGS, 30.0, DT)
        z = truth[:, :2] + correlated_errors(rng, len(truth))
        tracker = ObjectTracker(TrackerConfig(filter="ekf", correlated_r=correlated))
        for k, zk in enumerate(z):
            tracker.update(k * DT, zk, SIGMA**2 * np.eye(2), corr_time_s=TAU, corr_share=SHARE)
            if k * DT >= 5.0 and k % 10 == 0:
                e = tracker.estimate(k * DT)
                nees.append(synthetic.nees(e.state, e.cov, truth[k]))
    return float(np.mean(nees))


def test_scale_limits():
    assert r_scale(None, TAU, SHARE) == 1.0
    assert r_scale(DT, 0.0, SHARE) == 1.0 and r_scale(DT, TAU, 0.0) == 1.0
    assert r_scale(100.0, TAU, SHARE) == pytest.approx(1.0, abs=1e-9)  # far apart: independent
    assert r_scale(0.01, 1.0, 1.0) == pytest.approx(2 * 1.0 / 0.01, rel=1e-3)  # (C1) ~ 2 tau / dt
    # (C2): a one-sample window is white; the window's ratio is the exact variance ratio of an AR(1) mean
    assert r_scale(DT, TAU, SHARE, window_s=DT) == pytest.approx(1.0)
    rho, n = math.exp(-DT / TAU), 10
    exact = 1 + 2 * sum((1 - j / n) * rho**j for j in range(1, n))
    assert r_scale(DT, TAU, SHARE, window_s=n * DT) == pytest.approx(1 - SHARE + SHARE * exact)
    assert r_scale(DT, TAU, SHARE, window_s=1e6) == pytest.approx(r_scale(DT, TAU, SHARE), rel=1e-4)
    assert math.isfinite(r_scale(0.0, TAU, SHARE))


def test_correlated_error_keeps_the_filter_consistent():
    """As if white the filter is overconfident (NEES 21.5); with the stated correlation it is near 5 (5.0)."""
    assert run(correlated=False) > 12.0
    assert 3.5 < run(correlated=True) < 6.5


def test_a_bad_correlation_is_refused():
    tracker = ObjectTracker()
    for time_s, share in ((-1.0, 0.5), (1.0, 1.5), (math.nan, 0.5)):
        with pytest.raises(ValueError, match="correlation"):
            tracker.update(0.0, np.zeros(2), np.eye(2) * 1e-4, corr_time_s=time_s, corr_share=share)


def test_the_tentative_points_are_scaled_too():
    """The track starts from its tentative points: their R carries the correlation, so the first covariance does."""
    covs = []
    for share in (0.0, SHARE):
        tracker = ObjectTracker(TrackerConfig())
        for k in range(12):
            tracker.update(k * DT, np.array([0.005 * k, 0.0]), SIGMA**2 * np.eye(2), corr_time_s=TAU, corr_share=share)
        e = tracker.estimate(11 * DT)
        assert e.status == "tracking"
        covs.append(e.cov)
    assert covs[1][0, 0] > 2.0 * covs[0][0, 0] and covs[1][3, 3] > 2.0 * covs[0][3, 3]
