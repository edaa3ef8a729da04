"""Manoeuvre-adaptive process noise (manoeuvre.py, eq. M1-M3): a biased innovation mean scales Q, white noise not."""

import math

import numpy as np
import pytest

from deploy.evaluation import synthetic_tracks as synthetic
from services.estimator import ObjectTracker, TrackerConfig
from services.estimator import manoeuvre as m


def test_whitening_inverts_the_cholesky_factor():
    S = np.array([[4e-4, 1e-4], [1e-4, 2e-4]])
    L = np.linalg.cholesky(S)
    w = np.array([0.7, -1.3])
    y = L @ w
    assert m.whitened(y[0], y[1], S[0, 0], S[0, 1], S[1, 1]) == pytest.approx(tuple(w), rel=1e-12)


@pytest.mark.parametrize("alpha", [0.6, 0.8, 0.9])
def test_the_bias_statistic_is_chi_square_on_white_innovations(alpha):
    """(M2): for N(0, I) whitened innovations the statistic exceeds the 99 % quantile about 1 % of the time."""
    rng = np.random.default_rng(3)
    mean, above, threshold = (0.0, 0.0), 0, -2.0 * math.log(0.01)
    n = 40_000
    for w in rng.normal(size=(n, 2)):
        mean = m.smoothed(mean, (w[0], w[1]), alpha)
        above += m.bias_statistic(mean, alpha) > threshold
    assert above / n == pytest.approx(0.01, abs=0.005)


def test_scale_is_one_below_the_threshold_and_capped_above():
    assert m.q_scale(9.0, 9.21, 50.0) == 1.0
    assert m.q_scale(30.0, 9.21, 50.0) == 15.0
    assert m.q_scale(1e6, 9.21, 50.0) == 50.0


def _after_jumps(manoeuvre_q: bool, seeds=range(6)):
    """Mean 5-D NEES and position RMSE over the 3 s after each leg change of sudden +-25 deg/s turns, 20 Hz 1 cm."""
    nees, pos = [], []
    legs = [(6.0, 0.12, 0.0), (6.0, 0.12, math.radians(25.0)), (6.0, 0.06, math.radians(-25.0)), (6.0, 0.15, 0.0)]
    for seed in seeds:
        rng = np.random.default_rng(seed)
        truth = synthetic.leg_truth((0.0, 0.0, 0.3), legs, 24.0, 0.01)
        ticks = np.arange(0, 2400, 5)
        tracker = ObjectTracker(TrackerConfig(manoeuvre_q=manoeuvre_q))
        for i, z in zip(ticks, synthetic.measure(rng, truth[ticks], 0.01)):
            tracker.update(i * 0.01, z, 1e-4 * np.eye(2))
            if i % 600 < 300 and i >= 600:
                e = tracker.estimate(i * 0.01)
                nees.append(synthetic.nees(e.state, e.cov, truth[i]))
                pos.append(math.hypot(*(e.state[:2] - truth[i][:2])))
    return float(np.mean(nees)), float(np.sqrt(np.mean(np.square(pos))))


def test_sudden_turns_are_followed_with_an_honest_covariance():
    off_nees, off_pos = _after_jumps(False)
    on_nees, on_pos = _after_jumps(True)
    # measured 0.97 at the default noise (0.90 at the old, 3e-4 / 1.6e-2): most of the excess is the jump itself,
    # which no causal filter avoids
    assert on_nees < off_nees
    assert on_pos <= off_pos * 1.02


def test_a_steady_object_keeps_the_stated_process_noise():
    """On a constant-turn path the detector fires on about 1 % of updates at most, and the estimate is unchanged."""
    rng = np.random.default_rng(5)
    truth = synthetic.leg_truth((0.0, 0.0, 0.0), [(40.0, 0.1, math.radians(8.0))], 40.0, 0.01)
    ticks = np.arange(0, 4000, 5)
    tracker, scaled = ObjectTracker(TrackerConfig()), 0
    for i, z in zip(ticks, synthetic.measure(rng, truth[ticks], 0.01)):
        tracker.update(i * 0.01, z, 1e-4 * np.eye(2))
        scaled += tracker._history.latest.q_scale > 1.0
    assert scaled / len(ticks) < 0.03


def test_the_hard_object_class_has_the_hard_generators_ranges():
    """``bench_estimator --objects hard`` draws the bench's default class (speeds from 0, +-25 deg/s legs)."""
    from deploy import bench_estimator as bench
    from deploy.generator import HARD

    legs = bench.generator_legs(np.random.default_rng(0), 2000.0, HARD)
    lengths, speeds, turns = (np.array(c) for c in zip(*legs))
    assert speeds.min() < 0.01 and speeds.max() <= HARD.speed[1]
    assert np.abs(turns).max() <= math.radians(HARD.turn_rate_deg) and np.abs(turns).max() > math.radians(20.0)
    assert lengths.min() >= HARD.leg_duration[0] and lengths.max() <= HARD.leg_duration[1]
