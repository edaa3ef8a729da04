"""The IMM filter (services/estimator/imm.py, eq. IMM1-IMM5): its chain, its mixing, its modes on legs and steps."""

import math

import numpy as np
import pytest

from deploy.evaluation import synthetic_tracks as synthetic
from services.estimator import ObjectTracker, TrackerConfig
from services.estimator.filters import CtrvEKF
from services.estimator.imm import ImmCtrv, moments, transition

Q_SPEED, Q_TURN = 1e-3, 3.2e-2
R = 1e-4 * np.eye(2)


def test_the_chain_is_the_identity_at_zero_and_its_stationary_law_at_infinity():
    np.testing.assert_array_equal(transition(0.0, 0.2, 2.0), np.eye(2))
    p = transition(0.05, 0.2, 2.0)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, rtol=0, atol=1e-15)
    assert p[0, 1] == pytest.approx(0.2 * 0.05, rel=0.06)  # a dt for small dt
    far = transition(100.0, 0.2, 2.0)
    np.testing.assert_allclose(far, [[2.0 / 2.2, 0.2 / 2.2]] * 2, rtol=1e-12)
    # the chain over dt1 + dt2 is the chain over dt1 then dt2 (so the events' spacing does not matter)
    np.testing.assert_allclose(transition(0.03, 0.2, 2.0) @ transition(0.07, 0.2, 2.0), transition(0.1, 0.2, 2.0))


def test_moments_treat_the_other_speed_branch_and_a_full_turn_as_the_same_state():
    x = np.array([0.3, -0.2, 0.4, 0.12, 0.1])
    P = np.diag([1e-4, 2e-4, 0.01, 1e-4, 0.02])
    P[2, 3] = P[3, 2] = 5e-4
    flipped, Pf = x.copy(), P.copy()
    flipped[2] += math.pi + 2.0 * math.pi
    flipped[3] *= -1.0
    Pf[3, :] *= -1.0
    Pf[:, 3] *= -1.0
    mean, cov = moments([0.5, 0.5], [x, flipped], [P, Pf], x)
    np.testing.assert_allclose(mean, x, rtol=0, atol=1e-15)
    np.testing.assert_allclose(cov, P, rtol=0, atol=1e-15)


def test_with_equal_modes_the_imm_is_the_ekf():
    """Mixing two identical modes changes nothing, so the IMM with one noise in both is the EKF (to rounding)."""
    truth = synthetic.leg_truth((0.0, 0.0, 0.5), [(4.0, 0.12, 0.3), (4.0, 0.05, -0.4), (4.0, 0.15, 0.0)], 12.0, 0.01)
    z = synthetic.measure(np.random.default_rng(3), truth[::5], 0.01)
    a = ObjectTracker(TrackerConfig(filter="ekf"))
    b = ObjectTracker(TrackerConfig(filter="imm", imm_steady_scale=1.0, imm_manoeuvre_scale=1.0))
    for k, zk in enumerate(z):
        ra, rb = a.update(0.05 * k, zk, R), b.update(0.05 * k, zk, R)
        assert ra.reason == rb.reason
    ea, eb = a.estimate(12.1), b.estimate(12.1)
    assert ea.status == eb.status == "tracking"
    np.testing.assert_allclose(eb.state, ea.state, rtol=0, atol=1e-12)
    np.testing.assert_allclose(eb.cov, ea.cov, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(eb.path_xy, ea.path_xy, rtol=0, atol=1e-10)
    np.testing.assert_allclose(eb.path_std, ea.path_std, rtol=1e-9)


def _mode_trace(legs, duration, seed=0):
    """The manoeuvre mode's probability after each 20 Hz measurement of a 1 cm-noise run on ``legs``."""
    f = ImmCtrv(Q_SPEED, Q_TURN, 0.1, 10.0, 0.2, 2.0)
    truth = synthetic.leg_truth((0.0, 0.0, 0.0), legs, duration, 0.01)
    z = synthetic.measure(np.random.default_rng(seed), truth[::5], 0.01)
    v0 = legs[0][1]
    x, P = f.initial(np.array([z[0, 0], z[0, 1], v0, 0.0]), np.diag([1e-4, 1e-4, 1e-4, 1e-4]), 0.04)
    mu = []
    for zk in z[1:]:
        x, P = f.predict(x, P, 0.05)
        x, P = f.correct(x, P, zk, R)
        mu.append(f.mode_probabilities(x)[1])
    return np.array(mu)


def test_a_step_raises_the_manoeuvre_mode_and_a_steady_leg_lowers_it():
    """6 s straight at 0.12 m/s, then a step to 0.04 m/s turning at 40 deg/s: the manoeuvre mode wins within
    a second of the step and the steady mode has it back during each leg (the prior, the chain's stationary law,
    gives the manoeuvre mode 0.091)."""
    mu = _mode_trace([(6.0, 0.12, 0.0), (6.0, 0.04, math.radians(40.0))], 12.0)
    step = 119  # mu[k] follows measurement k + 1 at 0.05 (k + 1) s: mu[119] is the first after the step at 6 s
    assert np.median(mu[40:step]) < 0.08  # steady leg (from 2 s on)
    assert mu[step : step + 20].max() > 0.5  # within a second of the step
    assert np.median(mu[step + 60 :]) < 0.1  # settled on the new leg


def test_after_a_step_the_imm_is_less_over_confident_than_the_ekf_and_as_sure_before_it():
    """6 s at 0.05 m/s straight, then 0.16 m/s turning at 40 deg/s (the hard generator's largest steps), 20 Hz,
    1 cm, ten seeds: in the 2 s after the step the EKF's 5-D NEES averages 15 (measured), the IMM's a third less;
    on the leg before it the two agree (the steady mode is the EKF's noise)."""
    legs = [(6.0, 0.05, 0.0), (6.0, 0.16, math.radians(40.0))]
    truth = synthetic.leg_truth((0.0, 0.0, 0.0), legs, 12.0, 0.01)
    before, after = {"ekf": [], "imm": []}, {"ekf": [], "imm": []}
    for seed in range(10):
        z = synthetic.measure(np.random.default_rng(seed), truth[::5], 0.01)
        for name in before:
            tracker = ObjectTracker(TrackerConfig(filter=name))
            for k, zk in enumerate(z):
                t = 0.05 * k
                tracker.update(t, zk, R)
                e = tracker.estimate(t)
                if t >= 2.0 and t < 8.0 and e.status == "tracking":
                    (before if t < 6.0 else after)[name].append(synthetic.nees(e.state, e.cov, truth[5 * k]))
    assert np.mean(after["ekf"]) > 10.0
    assert np.mean(after["imm"]) < 0.7 * np.mean(after["ekf"])
    assert np.mean(before["imm"]) == pytest.approx(np.mean(before["ekf"]), rel=0.1)


def test_the_imm_uses_the_ekf_for_every_mode():
    f = ImmCtrv(Q_SPEED, Q_TURN, 1.0, 30.0, 0.05, 2.0)
    assert isinstance(f.base, CtrvEKF) and f.scales == (1.0, 30.0)
    assert f.initial_mu == pytest.approx([2.0 / 2.05, 0.05 / 2.05])
    assert f.path_scale == pytest.approx((2.0 + 0.05 * 30.0) / 2.05)


def test_the_steady_output_is_the_steady_mode_with_the_mixtures_mean_square_error():
    """(IMM6): the state the track reads is mode 1's; its covariance is the mixture's plus the offset of the
    mixture's mean, so it is never smaller than the mixture's, and equal when the modes agree."""
    mixture = ImmCtrv(Q_SPEED, Q_TURN, 1.0, 30.0, 0.05, 2.0)
    steady = ImmCtrv(Q_SPEED, Q_TURN, 1.0, 30.0, 0.05, 2.0, output="steady")
    truth = synthetic.leg_truth((0.0, 0.0, 0.0), [(3.0, 0.05, 0.0), (3.0, 0.16, math.radians(40.0))], 6.0, 0.01)
    z = synthetic.measure(np.random.default_rng(8), truth[::5], 0.01)
    x_cv, P_cv = np.array([0.0, 0.0, 0.05, 0.0]), np.diag([1e-4, 1e-4, 1e-4, 1e-4])
    states = [f.initial(x_cv, P_cv, 0.04) for f in (mixture, steady)]
    for zk in z[1:]:
        states = [f.correct(*f.predict(x, P, 0.05), zk, R) for f, (x, P) in zip((mixture, steady), states)]
        (xm, Pm), (xs, Ps) = states
        np.testing.assert_allclose(xs[5:], xm[5:], rtol=0, atol=1e-12)  # the modes and mu: the same filter
        np.testing.assert_array_equal(xs[:5], xs[5:10])
        d = xm[:5] - xs[:5]
        np.testing.assert_allclose(Ps[:5, :5], Pm[:5, :5] + np.outer(d, d), rtol=1e-12, atol=1e-18)
    assert np.linalg.norm(d) > 1e-3  # after the step the modes disagree: the test saw a real offset


def test_an_unknown_output_is_refused():
    with pytest.raises(ValueError, match="imm_output"):
        TrackerConfig(imm_output="best")
