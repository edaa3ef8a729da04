"""The filters (paper eq. 14-22) as stateless workers: purity, agreement, heading continuity, symmetry."""

import numpy as np
import pytest

from deploy.evaluation import synthetic_tracks as synthetic
from services.estimator.filters import CtrvEKF, CtrvUKF, CvKF, position_std
from services.estimator.imm import ImmCtrv
from services.estimator.models import ctrv_predict

Q_SPEED, Q_TURN = 1e-4, 4e-3
R = 1e-4 * np.eye(2)


def filters():
    imm = ImmCtrv(Q_SPEED, Q_TURN, 0.1, 10.0, 0.2, 2.0)
    return [CtrvEKF(Q_SPEED, Q_TURN), CtrvUKF(Q_SPEED, Q_TURN), CvKF(2e-3, 0.04), imm]


def start(f):
    x_cv, P_cv = np.array([0.0, 0.0, 0.16, 0.0]), np.diag([1e-4, 1e-4, 1e-3, 1e-3])
    return f.initial(x_cv, P_cv, 0.04)


@pytest.mark.parametrize("f", filters(), ids=lambda f: f.name)
def test_filters_do_not_modify_their_inputs(f):
    x, P = start(f)
    x0, P0, z, R0 = x.copy(), P.copy(), np.array([0.02, 0.0]), R.copy()
    x1, P1 = f.predict(x, P, 0.1)
    x2, P2 = f.correct(x1, P1, z, R)
    np.testing.assert_array_equal(x, x0)
    np.testing.assert_array_equal(P, P0)
    np.testing.assert_array_equal(R, R0)
    assert x2 is not x1 and P2 is not P1


@pytest.mark.parametrize("f", filters(), ids=lambda f: f.name)
def test_correction_pulls_towards_the_measurement_and_shrinks_p(f):
    x, P = start(f)
    x1, P1 = f.correct(x, P, np.array([0.01, -0.01]), R)
    assert 0.0 < x1[0] < 0.01 and -0.01 < x1[1] < 0.0
    assert position_std(P1) < position_std(P)
    np.testing.assert_array_equal(P1, P1.T)
    assert np.linalg.eigvalsh(P1).min() > 0


def test_position_std_of_one_matrix_matches_the_stacked_form():
    P = np.array([[4e-4, 1e-4, 0.0], [1e-4, 2e-4, 0.0], [0.0, 0.0, 1.0]])
    stacked = position_std(np.stack([P, 2 * P]))
    assert position_std(P) == pytest.approx(stacked[0], rel=1e-15)
    assert position_std(2 * P) == pytest.approx(stacked[1], rel=1e-15)


def test_ukf_captures_the_second_order_mean_the_ekf_misses():
    """Predicted mean against Monte Carlo: the UKF is within sampling error, the EKF is off by the curvature
    term E[cos(h + e)] = cos(h) exp(-var/2); both covariances agree with the samples."""
    ekf, ukf = CtrvEKF(Q_SPEED, Q_TURN), CtrvUKF(Q_SPEED, Q_TURN)
    x = np.array([0.0, 0.0, 0.4, 0.16, 0.15])
    P = np.diag([1e-4, 1e-4, 0.01, 1e-4, 0.01])
    dt = 0.5
    s = np.random.default_rng(4).multivariate_normal(x, P, 200_000)
    h, v, w = s[:, 2], s[:, 3], s[:, 4]
    arc = np.column_stack((s[:, 0] + v / w * (np.sin(h + w * dt) - np.sin(h)),
                           s[:, 1] - v / w * (np.cos(h + w * dt) - np.cos(h))))  # fmt: skip
    (xe, Pe), (xu, Pu) = ekf.predict(x, P, dt), ukf.predict(x, P, dt)
    mc = arc.mean(axis=0)
    assert np.linalg.norm(xu[:2] - mc) < 5e-5 < 2e-4 < np.linalg.norm(xe[:2] - mc)
    spread = np.cov(arc.T) + ekf.Q(x, dt)[:2, :2]  # the samples carry no process noise
    np.testing.assert_allclose(Pu[:2, :2], spread, rtol=0.02, atol=1e-6)
    np.testing.assert_allclose(Pe[:2, :2], spread, rtol=0.02, atol=1e-6)


def test_ukf_mean_and_residual_use_the_circle_at_plus_minus_pi():
    """Sigma points either side of the wrap must average to ~pi, not to ~0."""
    ukf = CtrvUKF(Q_SPEED, Q_TURN)
    P = np.diag([1e-4, 1e-4, 0.3**2, 1e-4, 1e-4])
    base = np.array([0.0, 0.0, np.pi - 0.05, 0.16, 0.0])
    wrapped = base.copy()
    wrapped[2] -= 2 * np.pi
    (xa, Pa), (xb, Pb) = ukf.predict(base, P, 0.1), ukf.predict(wrapped, P, 0.1)
    assert xa[2] == pytest.approx(base[2], abs=1e-3)  # continuous: stays near the input, no jump
    np.testing.assert_allclose(synthetic.state_error(xa, xb), 0.0, atol=1e-12)
    np.testing.assert_allclose(Pa, Pb, atol=1e-12)
    assert Pa[2, 2] == pytest.approx(0.3**2, rel=0.05)


@pytest.mark.parametrize("f", [filters()[i] for i in (0, 1, 3)], ids=lambda f: f.name)
def test_heading_stays_continuous_over_many_turns(f):
    """An object circling for 60 s turns 30 rad; the filter's heading follows without a 2 pi jump."""
    rng = np.random.default_rng(2)
    truth = synthetic.leg_truth((0.0, 0.0, 3.0), [(70.0, 0.16, 0.5)], 62.0, 0.01)
    x, P = f.initial(np.array([0.0, 0.0, 0.16 * np.cos(3.0), 0.16 * np.sin(3.0)]), np.eye(4) * 1e-4, 0.04)
    headings = []
    for k in range(1, 600):
        x, P = f.predict(x, P, 0.1)
        x, P = f.correct(x, P, truth[10 * k, :2] + rng.normal(0, 0.01, 2), R)
        headings.append(x[2])
    assert np.abs(np.diff(headings)).max() < 0.2
    assert headings[-1] == pytest.approx(truth[5990, 2], abs=0.1)  # ~ 3 + 30 rad, not wrapped
    np.testing.assert_array_equal(P, P.T)
    assert np.linalg.eigvalsh(P).min() > 0


@pytest.mark.parametrize("f", filters(), ids=lambda f: f.name)
def test_path_starts_at_the_state_and_grows_uncertain(f):
    x, P = start(f)
    dts = np.arange(121) * 0.1
    xy, std = f.path(x, P, dts)
    assert xy.shape == (121, 2) and std.shape == (121,)
    np.testing.assert_allclose(xy[0], x[:2])
    assert std[0] == pytest.approx(position_std(P)) and np.all(np.diff(std) > 0)


def test_ekf_path_is_the_ctrv_mean():
    ekf = CtrvEKF(Q_SPEED, Q_TURN)
    x, P = np.array([1.0, 1.0, 0.2, 0.16, -0.1]), np.eye(5) * 1e-4
    xy, _ = ekf.path(x, P, np.array([0.0, 3.0, 10.0]))
    np.testing.assert_allclose(xy[2], ctrv_predict(x, 10.0)[:2])


@pytest.mark.parametrize(
    ("lean", "reference"),
    [
        (CtrvEKF(Q_SPEED, Q_TURN), CtrvEKF(Q_SPEED, Q_TURN, use_filterpy=True)),
        (CvKF(2e-3, 0.04), CvKF(2e-3, 0.04, use_filterpy=True)),
    ],
    ids=["ekf", "cv"],
)
def test_lean_path_matches_filterpy(lean, reference):
    """The EKF's (and CV filter's) equations written out with numpy give filterpy's KalmanFilter results, step
    by step over a seeded run of uneven steps, manoeuvres and measurement covariances."""
    rng = np.random.default_rng(11)
    truth = synthetic.random_walk_truth(rng, [0.0, 0.0, 0.7, 0.16, 0.1], 30.0, 0.01, 1e-4, 4e-2)
    x_cv = np.array([truth[0, 0], truth[0, 1], 0.16 * np.cos(0.7), 0.16 * np.sin(0.7)])
    (xa, Pa), (xb, Pb) = (f.initial(x_cv, np.diag([1e-4, 1e-4, 1e-3, 1e-3]), 0.04) for f in (lean, reference))
    k = 0
    for _ in range(300):
        dt = rng.uniform(0.02, 0.15)
        k = min(k + round(dt / 0.01), len(truth) - 1)
        A = rng.normal(0.0, 0.01, (2, 2))
        R_k = A @ A.T + 1e-5 * np.eye(2)
        z = truth[k, :2] + rng.multivariate_normal([0.0, 0.0], R_k)
        for step in ("predict", "correct"):
            args = (dt,) if step == "predict" else (z, R_k)
            (xa, Pa), (xb, Pb) = getattr(lean, step)(xa, Pa, *args), getattr(reference, step)(xb, Pb, *args)
            np.testing.assert_allclose(xa, xb, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(Pa, Pb, rtol=1e-12, atol=1e-12 * np.abs(Pb).max())
            np.testing.assert_array_equal(Pa, Pa.T)


def test_output_takes_the_non_negative_speed_branch_of_the_same_motion():
    """(O1): (h, -v) and (h + pi, v) are one motion; the output reports the second, covariance transformed."""
    f = CtrvEKF(Q_SPEED, Q_TURN)
    x = np.array([0.1, 0.2, 0.3, -0.12, 0.05])
    A = np.random.default_rng(2).normal(size=(5, 5)) * 0.01
    P = A @ A.T
    y, Py = f.output(x, P)
    assert y[3] == pytest.approx(0.12) and y[2] == pytest.approx(0.3 + np.pi)
    np.testing.assert_allclose(
        ctrv_predict(y, 1.7), ctrv_predict(x, 1.7) + np.array([0, 0, np.pi, 0.24, 0]), atol=1e-15
    )
    T = np.diag([1.0, 1.0, 1.0, -1.0, 1.0])
    np.testing.assert_allclose(Py, T @ P @ T.T, rtol=0, atol=0)
    assert f.output(y, Py)[0] is y  # already non-negative: untouched


def test_a_track_on_the_negative_speed_branch_is_reported_consistently():
    """Generator-class run (10 Hz, 3 cm; bench seed 2000) whose track settles at negative speed: NEES was ~2000."""
    from deploy import bench_estimator
    from services.estimator import TrackerConfig

    e = bench_estimator.run_once(TrackerConfig(), 10.0, 0.0, 2000, 60.0, 0.03, None, "generator")
    assert np.mean(e.nees) < 10.0
