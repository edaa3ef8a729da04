"""The velocity spread the EKF's linearisation leaves out, added to the position's covariance (filters, eq. V1-V2)."""

import numpy as np
import pytest

from deploy.evaluation import synthetic_tracks as synthetic
from services.estimator import ObjectTracker, TrackerConfig
from services.estimator.filters import CtrvEKF, velocity_spread
from services.estimator.models import HEADING, ctrv_predict

Q_SPEED, Q_TURN = 1e-3, 3.2e-2
R = np.eye(2) * 1e-4  # 1 cm


def _estimate(speed: float, speed_std: float, heading_std: float, heading: float = 0.7):
    x = np.array([1.0, 2.0, heading, speed, 0.1])
    P = np.diag([1e-4, 1e-4, heading_std**2, speed_std**2, 0.04])
    return x, P


@pytest.mark.parametrize(
    ("speed", "speed_std", "heading_std"), [(0.005, 0.01, 1.2), (0.0, 0.02, 2.0), (0.05, 0.01, 0.6)]
)
def test_the_spread_is_the_exact_velocity_covariance_less_the_linearised_one(speed, speed_std, heading_std):
    x, P = _estimate(speed, speed_std, heading_std)
    rng = np.random.default_rng(1)
    v = rng.normal(speed, speed_std, 400_000)
    h = rng.normal(x[HEADING], heading_std, 400_000)
    a = np.array([np.cos(x[HEADING]), np.sin(x[HEADING])])
    n = np.array([-a[1], a[0]])
    u = np.column_stack([v * np.cos(h), v * np.sin(h)])
    exact = np.cov(u.T)
    linear = speed_std**2 * np.outer(a, a) + speed**2 * heading_std**2 * np.outer(n, n)
    D = velocity_spread(x, P)
    scale = speed**2 + speed_std**2
    for d in (a, n):  # the exact covariance is diagonal in (a, n); D is its excess over the linearised one there
        assert d @ D @ d == pytest.approx(max(d @ (exact - linear) @ d, 0.0), abs=0.01 * scale)
    assert a @ D @ n == pytest.approx(0.0, abs=1e-15) and np.all(np.linalg.eigvalsh(D) >= -1e-18)


def test_a_known_heading_adds_next_to_nothing_and_tau_zero_is_the_paper_prediction_bit_for_bit():
    x, P = _estimate(0.15, 0.005, 0.02)
    assert np.abs(velocity_spread(x, P)).max() < 1e-7  # s_v^2 s_h^2 = 1e-8 across, nothing along
    plain = CtrvEKF(Q_SPEED, Q_TURN).predict(x, P, 0.05)
    off = CtrvEKF(Q_SPEED, Q_TURN, velocity_spread_time_s=0.0).predict(x, P, 0.05)
    on = CtrvEKF(Q_SPEED, Q_TURN, velocity_spread_time_s=1.0).predict(x, P, 0.05)
    assert np.array_equal(plain[0], off[0]) and np.array_equal(plain[1], off[1])
    assert np.array_equal(plain[0], on[0]) and np.allclose(on[1], plain[1], rtol=0.0, atol=1e-9)


def test_the_position_grows_by_tau_dt_times_the_spread_in_both_implementations():
    x, P = _estimate(0.005, 0.01, 1.2)
    D = velocity_spread(x, P)
    for reference in (False, True):
        plain = CtrvEKF(Q_SPEED, Q_TURN, use_filterpy=reference).predict(x, P, 0.05)[1]
        on = CtrvEKF(Q_SPEED, Q_TURN, use_filterpy=reference, velocity_spread_time_s=1.5).predict(x, P, 0.05)[1]
        extra = on - plain
        assert np.allclose(extra[:2, :2], 1.5 * 0.05 * D, rtol=1e-9, atol=1e-18)
        assert np.array_equal(extra[2:, :], np.zeros((3, 5))) and np.array_equal(extra[:, 2:], np.zeros((5, 3)))
    with pytest.raises(ValueError, match="velocity_spread_time_s"):
        TrackerConfig(velocity_spread_time_s=-1.0)


def _run_means(tau: float, speed: float, runs: int = 20) -> np.ndarray:
    """Per run (10 s at 20 Hz, 1 cm white noise, a random course at ``speed``): mean 5-D NEES and mean NEES of
    the position alone, over the estimates of a tracking track."""
    out = []
    for seed in range(runs):
        rng = np.random.default_rng(seed)
        truth = np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi), speed, 0.0])
        tracker, whole, position = ObjectTracker(TrackerConfig(filter="ekf", velocity_spread_time_s=tau)), [], []
        for k in range(200):
            stamp = 0.05 * k
            tracker.update(stamp, truth[:2] + rng.normal(0.0, 0.01, 2), R)
            e = tracker.estimate(stamp)
            if e.status == "tracking":
                P = np.asarray(e.cov).reshape(5, 5)
                err = synthetic.state_error(e.state, truth)
                whole.append(synthetic.nees(e.state, P, truth))
                position.append(float(err[:2] @ np.linalg.solve(P[:2, :2], err[:2])))
            truth = ctrv_predict(truth, 0.05)
        out.append((np.mean(whole), np.mean(position)))
    return np.array(out)


def test_a_slow_objects_position_is_no_longer_claimed_several_sigma_too_sure():
    """At 1 cm/s on a random course the worst run's mean NEES was 24 (position alone 6.5, against 2) without
    the spread; with it every run stays under 8 (position under 2.5). A clearly moving object (0.1 m/s) is
    scored within 10 % of before: the heading is known there and the spread is next to nothing."""
    without, with_ = _run_means(0.0, 0.01), _run_means(1.0, 0.01)
    assert without[:, 0].max() > 12.0 and without[:, 1].max() > 4.0
    assert with_[:, 0].max() < 8.0 and with_[:, 1].max() < 2.5
    fast_without, fast_with = _run_means(0.0, 0.1, runs=10), _run_means(1.0, 0.1, runs=10)
    assert fast_with[:, 0].mean() == pytest.approx(fast_without[:, 0].mean(), rel=0.1)
