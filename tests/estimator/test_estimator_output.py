"""The output's speed-branch ambiguity (filters._CtrvFilter.output, eq. O1-O2): honest heading for a slow object."""

import math

import numpy as np
import pytest

from deploy.evaluation import synthetic_tracks as synthetic
from services.estimator import ObjectTracker, TrackerConfig
from services.estimator.filters import CtrvEKF
from services.estimator.models import HEADING, SPEED


def test_a_clearly_moving_estimate_is_output_unchanged():
    ekf = CtrvEKF(3e-4, 1.6e-2)
    x, P = np.array([1.0, 2.0, 0.5, 0.1, 0.0]), np.diag([1e-4, 1e-4, 1e-2, 1e-4, 1e-2])
    out_x, out_P = ekf.output(x, P)
    assert out_x is x and out_P is P


@pytest.mark.parametrize("v", [0.0, 0.005, -0.005])
def test_a_speed_near_zero_widens_the_heading_by_the_branch_mixture(v):
    ekf = CtrvEKF(3e-4, 1.6e-2)
    x, P = np.array([0.0, 0.0, 0.3, v, 0.0]), np.diag([1e-4, 1e-4, 1e-3, 1e-4, 1e-2])
    out_x, out_P = ekf.output(x, P)
    p = 0.5 * math.erfc(abs(v) / math.sqrt(2e-4))
    assert out_x[SPEED] == pytest.approx(abs(v))
    assert out_x[HEADING] == pytest.approx(0.3 + (math.pi if v < 0 else 0.0))
    assert out_P[HEADING, HEADING] == pytest.approx(1e-3 + p * (1 - p) * math.pi**2)
    assert P[HEADING, HEADING] == 1e-3  # the filter's own covariance is not touched


def test_an_object_that_stops_and_spins_keeps_a_consistent_heading():
    """8 s at 10 cm/s, then 12 s nearly stopped (2 mm/s) turning at 20 deg/s: the body's heading runs away from the
    filter's, which cannot see it; the reported heading variance says so (its NEES term stays small)."""
    legs = [(8.0, 0.1, 0.0), (12.0, 0.002, math.radians(20.0))]
    terms = []
    for seed in range(4):
        rng = np.random.default_rng(seed)
        truth = synthetic.leg_truth((0.0, 0.0, 0.0), legs, 20.0, 0.01)
        ticks = np.arange(0, 2000, 5)
        tracker = ObjectTracker(TrackerConfig())
        for i, z in zip(ticks, synthetic.measure(rng, truth[ticks], 0.005)):
            tracker.update(i * 0.01, z, 2.5e-5 * np.eye(2))
            if i >= 1200:
                e = tracker.estimate(i * 0.01)
                err = synthetic.state_error(e.state, truth[i])
                terms.append(err[HEADING] ** 2 / e.cov[HEADING, HEADING])
    assert np.mean(terms) < 3.0
