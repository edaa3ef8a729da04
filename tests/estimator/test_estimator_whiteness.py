"""The innovations' whiteness and the reported covariance it widens (whiteness.py, eq. W1-W3)."""

import math

import numpy as np
import pytest

from deploy.evaluation import synthetic_tracks as synthetic
from services.estimator import ObjectTracker, TrackerConfig, adaptive, manoeuvre, whiteness

ALPHA = 0.8  # eq. M1's default factor
DT = 0.05


def _ratio(w: np.ndarray, memory: int = 40) -> float:
    """W of (W2) at the end of the whitened innovations ``w`` (n, 2)."""
    bias, stat, nis = (0.0, 0.0), 0.0, 0.0
    for wk in w:
        bias = manoeuvre.smoothed(bias, (wk[0], wk[1]), ALPHA)
        stat = adaptive.smoothed(stat, manoeuvre.bias_statistic(bias, ALPHA), memory)
        nis = adaptive.smoothed(nis, float(wk @ wk), memory)
    return whiteness.ratio(stat, nis)


def test_white_innovations_of_any_scale_give_one():
    rng = np.random.default_rng(1)
    for scale in (0.1, 1.0, 5.0):
        values = [_ratio(scale * rng.normal(size=(4000, 2)), memory=4000) for _ in range(3)]
        assert np.mean(values) == pytest.approx(1.0, abs=0.1)


@pytest.mark.parametrize("rho", [0.5, 0.9, -0.5])
def test_ar1_innovations_give_eq_w1(rho):
    """(W1) for AR(1) innovations: 1 + 2 sum_l (alpha rho)^l = (1 + alpha rho) / (1 - alpha rho)."""
    rng = np.random.default_rng(2)
    w = np.zeros((20000, 2))
    for k in range(1, len(w)):
        w[k] = rho * w[k - 1] + math.sqrt(1 - rho**2) * rng.normal(size=2)
    want = (1 + ALPHA * rho) / (1 - ALPHA * rho)
    assert _ratio(w, memory=len(w)) == pytest.approx(want, rel=0.1)


def test_the_cov_scale_starts_at_the_threshold():
    assert whiteness.cov_scale(0.5, 2.0) == 1.0
    assert whiteness.cov_scale(2.0, 2.0) == 1.0
    assert whiteness.cov_scale(5.0, 2.0) == pytest.approx(2.5)
    assert whiteness.ratio(0.0, 0.0) == 1.0  # before any innovation


STEP_LEGS = [(6.0, 0.12, 0.0), (3.0, 0.12, math.radians(45.0)), (6.0, 0.03, math.radians(-30.0)), (6.0, 0.15, 0.0)]
NOISE = 0.005


def _track(whiten: bool, seed: int, **settings):
    """Estimates every 0.25 s from 3 s on of an object stepping its speed and turn rate, white 5 mm detections."""
    rng = np.random.default_rng(seed)
    truth = synthetic.leg_truth((0.0, 0.0, 0.3), STEP_LEGS, 21.0, DT)
    tracker = ObjectTracker(TrackerConfig(whiteness_cov=whiten, **settings))
    estimates = []
    for k, zk in enumerate(truth[:, :2] + NOISE * rng.normal(size=(len(truth), 2))):
        tracker.update(k * DT, zk, NOISE**2 * np.eye(2))
        if k * DT >= 3.0 and k % 5 == 0:
            estimates.append((tracker.estimate(k * DT), truth[k]))
    return estimates


#: a filter whose model cannot follow the steps: a tenth of the default process noise, no manoeuvre scale
RIGID = {"q_speed": 1e-4, "q_turn_rate": 1e-3, "manoeuvre_q": False}


def test_only_the_reported_covariance_widens_and_the_nees_comes_down_where_the_innovations_agree():
    on, off = [], []
    for seed in range(4):
        for (a, truth), (b, _) in zip(_track(True, seed, **RIGID), _track(False, seed, **RIGID)):
            np.testing.assert_array_equal(a.state, b.state)  # the filter itself is untouched
            assert np.all(np.linalg.eigvalsh(a.cov - b.cov) >= -1e-9 * np.abs(b.cov).max())  # only ever wider
            assert np.all(a.path_std >= b.path_std)
            on.append(synthetic.nees(a.state, a.cov, truth))
            off.append(synthetic.nees(b.state, b.cov, truth))
    assert np.mean(off) > 100.0  # overconfident while wrong (493 here)
    assert np.mean(on) < 0.5 * np.mean(off)  # (179: the widening is at most (1 + alpha) / (1 - alpha) / c = 4.5)


def test_with_the_default_noise_it_seldom_acts():
    """The default filter follows these steps (its noise and the manoeuvre scale): its innovations stay near white
    and the reported covariance is the filter's in most estimates."""
    ratios = []
    for seed in range(3):
        for (a, _), (b, _) in zip(_track(True, seed), _track(False, seed)):
            ratios.append(a.cov[0, 0] / b.cov[0, 0])
    assert np.median(ratios) == pytest.approx(1.0) and np.mean(np.array(ratios) > 1.0) < 0.25
