"""Filter consistency: NEES and NIS on simulated CTRV data whose turn rate (and speed) keep changing."""

import numpy as np
import pytest
from scipy.stats import chi2

from deploy.evaluation import synthetic_tracks as synthetic
from services.estimator import ObjectTracker, TrackerConfig

DURATION, RATE, SIGMA = 20.0, 10.0, 0.01
GRID = 0.01
SETTLE_S = 5.0  # initialisation assumes a straight line; judge the filter after it has forgotten that


def monte_carlo(filter_name: str, runs: int):
    """NEES samples over runs and sample times, NIS of all accepted updates."""
    cfg = TrackerConfig(filter=filter_name)
    nees, nis = [], []
    for seed in range(runs):
        rng = np.random.default_rng(1000 + seed)
        x0 = [0.0, 0.0, rng.uniform(-np.pi, np.pi), 0.16, rng.normal(0.0, cfg.init_turn_rate_std)]
        truth = synthetic.random_walk_truth(rng, x0, DURATION, GRID, cfg.q_speed, cfg.q_turn_rate)
        step = round(1 / RATE / GRID)
        ticks = np.arange(0, len(truth), step)
        z = synthetic.measure(rng, truth[ticks], SIGMA)
        tracker = ObjectTracker(cfg)
        for k, i in enumerate(ticks):
            t = i * GRID
            result = tracker.update(t, z[k], SIGMA**2 * np.eye(2))
            if t < SETTLE_S:
                continue
            if result.reason == "updated":
                nis.append(result.nis)
            if k % 5 == 0:  # every 0.5 s: samples this far apart are close to independent
                e = tracker.estimate(t)
                assert e.status in ("tracking", "coasting")  # a consistent filter still gates 0.1 %
                nees.append(synthetic.nees(e.state, e.cov, truth[i]))
    return np.array(nees), np.array(nis)


@pytest.mark.parametrize(("filter_name", "runs"), [("ekf", 40), ("ukf", 20)])  # the UKF is 3x slower
def test_nees_inside_the_95_percent_chi_square_band(filter_name, runs):
    nees, nis = monte_carlo(filter_name, runs)
    # band for the mean over the runs of a 5-dof NEES; averaging over time as well only narrows the spread
    lo, hi = chi2.ppf([0.025, 0.975], 5 * runs) / runs
    assert lo < nees.mean() < hi, (nees.mean(), lo, hi)
    # NIS: 2 dof per accepted update (nearly independent, so the band uses their count); only accepted ones are
    # counted, and the gate cuts off the tail, so the mean may sit a little below the band
    lo, hi = chi2.ppf([0.025, 0.975], 2 * len(nis)) / len(nis)
    assert 0.97 * lo < nis.mean() < hi, (nis.mean(), lo, hi)


def test_overconfident_filter_fails_the_nees_band():
    """The check can fail: a filter with 100x too little turn-rate noise is inconsistent on the same data."""
    rng = np.random.default_rng(7)
    cfg = TrackerConfig()
    x0 = [0.0, 0.0, 0.3, 0.16, 0.0]
    truth = synthetic.random_walk_truth(rng, x0, DURATION, GRID, cfg.q_speed, 0.05)
    ticks = np.arange(0, len(truth), 10)
    z = synthetic.measure(rng, truth[ticks], SIGMA)
    tracker = ObjectTracker(TrackerConfig(q_turn_rate=5e-4))
    nees = []
    for k, i in enumerate(ticks):
        tracker.update(i * GRID, z[k], SIGMA**2 * np.eye(2))
        if i * GRID >= SETTLE_S and k % 5 == 0:
            e = tracker.estimate(i * GRID)
            nees.append(synthetic.nees(e.state, e.cov, truth[i]))
    assert np.mean(nees) > chi2.ppf(0.975, 5 * len(nees)) / len(nees)
