"""The object models (paper eq. 9-13): exact CTRV motion, the paper's Taylor form, Jacobian, process noise."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from deploy.evaluation import synthetic_tracks as synthetic
from services.common.planar import wrap
from services.estimator.models import (
    ctrv_jacobian,
    ctrv_predict,
    ctrv_process_noise,
    ctrv_step,
    cv_process_noise,
    cv_transition,
    paper_predict,
    polar_state,
)

STATES = [
    [0.3, -1.0, 0.4, 0.16, 0.2],  # turning left
    [0.0, 0.0, -2.9, 0.25, -0.6],  # turning right, heading near -pi
    [1.0, 2.0, 1.2, 0.16, 0.0],  # straight line
    [1.0, 2.0, 1.2, 0.16, 1e-12],  # straight-line limit
]


def exact_motion(x, dt):
    """Reference: integrate x' = v cos h, y' = v sin h, h' = w numerically (independent of the closed form)."""
    _, _, _, v, w = x

    def rhs(_t, s):
        return [v * np.cos(s[2]), v * np.sin(s[2]), w]

    sol = solve_ivp(rhs, (0.0, dt), x[:3], rtol=1e-12, atol=1e-14, method="DOP853")
    return np.array([*sol.y[:, -1], v, w])


@pytest.mark.parametrize("x", STATES)
@pytest.mark.parametrize("dt", [0.05, 1.0, 7.0])
def test_ctrv_prediction_is_exact_constant_turn_motion(x, dt):
    np.testing.assert_allclose(ctrv_predict(x, dt), exact_motion(x, dt), rtol=0, atol=1e-10)


def test_ctrv_full_circle_returns_to_start():
    w = 0.3
    x = np.array([0.5, -0.2, 0.7, 0.16, w])
    end = ctrv_predict(x, 2 * np.pi / w)
    np.testing.assert_allclose(end[:2], x[:2], atol=1e-12)
    assert end[2] == pytest.approx(x[2] + 2 * np.pi)  # heading stays continuous, not wrapped


@pytest.mark.parametrize("x", STATES)
@pytest.mark.parametrize("dt", [0.05, 0.1, 2.0])
def test_fused_step_is_the_three_functions_bit_for_bit(x, dt):
    """ctrv_step (the EKF's hot path) evaluates the same formulas as ctrv_predict, _jacobian, _process_noise."""
    fused = ctrv_step(np.array(x), dt, 1e-4, 4e-3)
    separate = (ctrv_predict(x, dt), ctrv_jacobian(x, dt), ctrv_process_noise(x, dt, 1e-4, 4e-3))
    for a, b in zip(fused, separate, strict=True):
        np.testing.assert_array_equal(a, b)


def test_vectorised_path_matches_single_steps():
    x = np.array(STATES[0])
    dts = np.array([0.0, 0.1, 2.5, 12.0])
    path, F, Q = ctrv_predict(x, dts), ctrv_jacobian(x, dts), ctrv_process_noise(x, dts, 1e-3, 1e-2)
    for k, dt in enumerate(dts):
        np.testing.assert_allclose(path[k], ctrv_predict(x, float(dt)), atol=1e-14)
        np.testing.assert_allclose(F[k], ctrv_jacobian(x, float(dt)), atol=1e-14)
        np.testing.assert_allclose(Q[k], ctrv_process_noise(x, float(dt), 1e-3, 1e-2), atol=1e-18)


def test_paper_equations_are_the_second_order_taylor_form():
    """eq. 9-10 differ from the exact arc by v w^2 dt^3 / 6 at leading order: third order in dt."""
    x = np.array([0.0, 0.0, 0.8, 0.16, 0.3])
    v, w = x[3], x[4]
    for dt in (0.025, 0.05, 0.1, 0.2):
        err = np.linalg.norm(paper_predict(x, dt)[:2] - ctrv_predict(x, dt)[:2])
        assert err == pytest.approx(v * w * w * dt**3 / 6.0, rel=0.05)
    # at a 10 Hz camera rate, 16 cm/s and 17 deg/s the approximation costs a few micrometres per step
    assert 2e-6 < np.linalg.norm(paper_predict(x, 0.1)[:2] - ctrv_predict(x, 0.1)[:2]) < 3e-6
    np.testing.assert_allclose(paper_predict(x, 0.1)[2:], ctrv_predict(x, 0.1)[2:], atol=1e-15)


def numeric_jacobian(x, dt, eps=1e-6):
    cols = []
    for i in range(5):
        d = np.zeros(5)
        d[i] = eps
        cols.append((ctrv_predict(x + d, dt) - ctrv_predict(x - d, dt)) / (2 * eps))
    return np.array(cols).T


@pytest.mark.parametrize("x", [*STATES, [0.0, 0.0, 0.3, 0.2, 2e-4]])
@pytest.mark.parametrize("dt", [0.1, 3.0])
def test_jacobian_matches_finite_differences(x, dt):
    x = np.array(x)
    np.testing.assert_allclose(ctrv_jacobian(x, dt), numeric_jacobian(x, dt), atol=1e-7)


def test_process_noise_matches_monte_carlo_random_walks():
    """Q(dt) against the spread of many random-walk truths (eq. 12-13) started from the same state."""
    rng = np.random.default_rng(3)
    x0 = np.array([0.0, 0.0, 0.6, 0.2, 0.0])
    q_speed, q_turn_rate, dt, n = 4e-3, 2e-2, 1.0, 4000
    ends = np.array([synthetic.random_walk_truth(rng, x0, dt, 0.01, q_speed, q_turn_rate)[-1] for _ in range(n)])
    sample = np.cov(synthetic.state_error(ends, x0).T)
    Q = ctrv_process_noise(x0, dt, q_speed, q_turn_rate)
    std = np.sqrt(np.diag(Q))
    # correlation-scaled comparison: 4000 samples give ~2-3 % sampling error; the grid adds ~1 %
    np.testing.assert_allclose(sample / np.outer(std, std), Q / np.outer(std, std), atol=0.08)
    np.testing.assert_allclose(np.diag(sample), np.diag(Q), rtol=0.1)


def test_process_noise_is_symmetric_psd():
    for x in STATES:
        for dt in (0.01, 0.1, 5.0):
            Q = ctrv_process_noise(x, dt, 1e-4, 4e-3)
            np.testing.assert_array_equal(Q, Q.T)
            assert np.linalg.eigvalsh(Q).min() > -1e-18


def test_constant_velocity_model():
    x = np.array([1.0, 2.0, 0.1, -0.2])
    np.testing.assert_allclose(cv_transition(2.0) @ x, [1.2, 1.6, 0.1, -0.2])
    Q = cv_process_noise(0.5, 2.0)
    assert Q[0, 0] == pytest.approx(2.0 * 0.5**3 / 3) and Q[0, 2] == pytest.approx(2.0 * 0.5**2 / 2)
    assert Q[2, 2] == pytest.approx(1.0) and Q[0, 1] == 0.0
    np.testing.assert_array_equal(Q, Q.T)


def test_polar_state_maps_velocity_to_heading_and_speed():
    rng = np.random.default_rng(0)
    x_cv = np.array([1.0, -1.0, 0.12, -0.09])
    P_cv = np.diag([1e-4, 1e-4, 4e-6, 9e-6])
    x5, P5 = polar_state(x_cv, P_cv, 0.0, 0.04)
    assert x5[2] == pytest.approx(np.arctan2(-0.09, 0.12)) and x5[3] == pytest.approx(0.15)
    assert P5[4, 4] == 0.04 and np.all(P5[4, :4] == 0.0)
    samples = rng.multivariate_normal(x_cv, P_cv, 20000)
    polar = np.column_stack((np.arctan2(samples[:, 3], samples[:, 2]), np.hypot(samples[:, 2], samples[:, 3])))
    np.testing.assert_allclose(np.cov(polar.T), P5[2:4, 2:4], rtol=0.08, atol=1e-7)


def test_wrap_angle():
    np.testing.assert_allclose(
        wrap([0.0, np.pi, -np.pi, 3 * np.pi / 2, 7.0]), [0, -np.pi, -np.pi, -np.pi / 2, 7 - 2 * np.pi]
    )
