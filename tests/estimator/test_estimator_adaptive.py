"""Adaptive measurement noise (adaptive.py, eq. A1-A4): consistent when perception understates its noise."""

import numpy as np
import pytest

from deploy.evaluation import synthetic_tracks as synthetic
from services.estimator import ObjectTracker, TrackerConfig
from services.estimator.adaptive import scale_sample

LEGS = [(8.0, 0.16, 0.0), (8.0, 0.16, np.radians(-10.0)), (20.0, 0.16, np.radians(8.0))]


def run(true_sigma: float, stated_sigma: float, adaptive: bool, seeds=range(4)):
    """Mean 5-D NEES after 5 s, the gate's rejections, and the last scale, over a few 30 s runs at 10 Hz."""
    nees, gated, scales = [], 0, []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        truth = synthetic.leg_truth((0.0, 0.0, 0.3), LEGS, 32.0, 0.01)
        ticks = np.arange(0, 3000, 10)
        z = synthetic.measure(rng, truth[ticks], true_sigma)
        tracker = ObjectTracker(TrackerConfig(adaptive_r=adaptive))
        for i, zk in zip(ticks, z):
            tracker.update(i * 0.01, zk, stated_sigma**2 * np.eye(2))
            if i >= 500 and i % 50 == 0:
                e = tracker.estimate(i * 0.01)
                nees.append(synthetic.nees(e.state, e.cov, truth[i]))
        gated += tracker.counters.gated_out
        scales.append(tracker.estimate(30.0).r_scale)
    return float(np.mean(nees)), gated, float(np.mean(scales))


def test_scale_sample_is_unbiased():
    """(A2): over many innovations of covariance H P H^T + lambda R the samples average to lambda."""
    rng = np.random.default_rng(1)
    R, P = np.array([[1e-4, 2e-5], [2e-5, 2e-4]]), np.diag([5e-5, 3e-5, 1.0, 1.0, 1.0])
    y = rng.multivariate_normal([0.0, 0.0], P[:2, :2] + 9.0 * R, 50_000)
    assert np.mean([scale_sample(a, b, R, P) for a, b in y]) == pytest.approx(9.0, rel=0.03)


def test_understated_noise_is_learnt_and_the_filter_stays_consistent():
    """Perception states 1 cm, the truth is 3 cm: without adaptation the NEES is far above 5 and the gate refuses
    good measurements; with it the scale approaches 9 and the NEES comes back near 5."""
    off_nees, off_gated, _ = run(0.03, 0.01, adaptive=False)
    on_nees, on_gated, scale = run(0.03, 0.01, adaptive=True)
    assert off_nees > 10.0 and off_gated > 10
    assert 2.5 < on_nees < 8.0 and on_gated < off_gated / 3
    assert 5.0 < scale < 12.0


def test_clean_data_keeps_the_stated_noise():
    nees, _, scale = run(0.01, 0.01, adaptive=True)
    assert scale < 1.1 and 2.5 < nees < 8.0
