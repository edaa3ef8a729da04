"""The turn rate's gain withheld while the course is unknown (filters._CtrvFilter.gain_scale, eq. U1)."""

import numpy as np
import pytest

from services.estimator import ObjectTracker, TrackerConfig
from services.estimator.covariance import is_spd
from services.estimator.filters import CtrvEKF, CtrvUKF, CvKF
from services.estimator.models import TURN_RATE, ctrv_predict

Q_SPEED, Q_TURN = 1e-3, 3.2e-2
R = np.eye(2) * 1e-4  # 1 cm


def _estimate(speed: float, speed_std: float):
    x = np.array([1.0, 2.0, 0.3, speed, 0.4])
    P = np.diag([1e-4, 1e-4, 0.5, speed_std**2, 0.09])
    return x, P


@pytest.mark.parametrize(
    ("z", "expected"), [(0.0, 0.0), (1.0, 0.0), (1.5, 0.0), (2.25, 0.5), (3.0, None), (10.0, None)]
)
def test_the_turn_rates_gain_ramps_from_z0_to_twice_z0(z, expected):
    f = CtrvEKF(Q_SPEED, Q_TURN, turn_rate_speed_z=1.5)
    x, P = _estimate(0.02 * z, 0.02)
    scale = f.gain_scale(x, P)
    if expected is None:
        assert scale is None  # the optimal gain, untouched
    else:
        assert scale[TURN_RATE] == pytest.approx(expected) and np.all(np.delete(scale, TURN_RATE) == 1.0)


def test_off_and_for_the_cv_filter_the_gain_is_the_optimal_one():
    x, P = _estimate(0.0, 0.02)
    assert CtrvEKF(Q_SPEED, Q_TURN).gain_scale(x, P) is None
    assert CvKF(3e-4, 0.04).gain_scale(np.zeros(4), np.eye(4)) is None


@pytest.mark.parametrize("make", [CtrvEKF, CtrvUKF])
def test_a_slow_objects_turn_rate_keeps_its_estimate_and_variance_and_p_stays_spd(make):
    x, P = _estimate(0.01, 0.02)
    P[TURN_RATE, 0] = P[0, TURN_RATE] = 5e-4  # correlated with the position, so the optimal gain would move it
    z = x[:2] + np.array([0.02, -0.01])
    on, off = make(Q_SPEED, Q_TURN, turn_rate_speed_z=1.5), make(Q_SPEED, Q_TURN)
    x_on, P_on = on.correct(x, P, z, R)
    x_off, _ = off.correct(x, P, z, R)
    assert x_off[TURN_RATE] != x[TURN_RATE]
    assert x_on[TURN_RATE] == x[TURN_RATE] and P_on[TURN_RATE, TURN_RATE] == pytest.approx(P[TURN_RATE, TURN_RATE])
    assert np.allclose(x_on[:TURN_RATE], x_off[:TURN_RATE]) and is_spd(P_on)


def test_a_clearly_moving_object_is_corrected_bit_for_bit_as_without_the_rule():
    x, P = _estimate(0.1, 0.01)
    z = x[:2] + np.array([0.01, 0.02])
    a = CtrvEKF(Q_SPEED, Q_TURN, turn_rate_speed_z=1.5).correct(x, P, z, R)
    b = CtrvEKF(Q_SPEED, Q_TURN).correct(x, P, z, R)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def _worst_turn_rate_nees(z0: float, runs: int = 20) -> float:
    """The largest over runs of the mean e_w^2 / P_ww: a 0.5 cm/s object turning at -0.35 rad/s, 20 Hz, 1 cm
    noise, 12 s per run, scored after the first 2 s."""
    worst = 0.0
    for seed in range(runs):
        rng = np.random.default_rng(seed)
        truth = np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi), 0.005, -0.35])
        tracker, parts = ObjectTracker(TrackerConfig(filter="ekf", turn_rate_speed_z=z0)), []
        for k in range(240):
            stamp = 0.05 * k
            tracker.update(stamp, truth[:2] + rng.normal(0.0, 0.01, 2), R)
            e = tracker.estimate(stamp)
            if stamp > 2.0 and e.status == "tracking":
                P = np.asarray(e.cov).reshape(5, 5)
                parts.append((e.state[TURN_RATE] - truth[TURN_RATE]) ** 2 / P[TURN_RATE, TURN_RATE])
            truth = ctrv_predict(truth, 0.05)
        worst = max(worst, float(np.mean(parts)))
    return worst


def test_a_slow_turning_objects_turn_rate_stays_consistent():
    """Without the rule the swings of a noise-driven heading are read as turning: in the worst run the turn
    rate's error is 9 times its stated variance; with it the turn rate's NEES part stays under its expected 1."""
    with_rule, without = _worst_turn_rate_nees(1.5), _worst_turn_rate_nees(0.0)
    assert with_rule < 1.5 and without > 4.0, (with_rule, without)
