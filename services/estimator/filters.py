"""Kalman filters on the object models (paper section 3.2, eq. 14-22), built on filterpy.

Three filters share one interface, so the tracker (and its replay history) can treat them alike:

- ``CtrvEKF``: the paper's filter. Prediction eq. 17-18 with the exact CTRV mean and, for the covariance,
  its analytic Jacobian Phi_k: P = Phi P Phi^T + Q (the paper's eq. 18 prints P + Q, leaving Phi out). Correction
  eq. 20-22. The measurement is linear, so the EKF's correction is exactly filterpy's linear ``KalmanFilter``
  one; filterpy's eq. 22 is the Joseph form P = (I-KH) P (I-KH)^T + K R K^T: the same as eq. 22 for the optimal
  gain, but it stays symmetric and PSD.
- ``CtrvUKF``: filterpy's ``UnscentedKalmanFilter`` with ``MerweScaledSigmaPoints`` on the same model (their
  per-sigma-point Python loops replaced by array operations, same results).
- ``CvKF``: the linear constant-velocity model, the baseline.

(``imm.ImmCtrv``, the interacting multiple model of a steady and a manoeuvring CTRV EKF, has the same interface.)

The EKF and the CV filter run filterpy's ``KalmanFilter.predict`` / ``update`` equations through ``_LeanKF``:
the same matrix products in the same order, written out with numpy for the 5x5 (4x4) state and 2x2
measurement, without filterpy's per-call generic work (argument dispatch, ``reshape_z``, the ``deepcopy`` of z,
the prior/posterior copies, products with H = [I 0] that only select rows and columns). With the other
hot-path changes that cut a tracker update by about 30 % (valgrind: 443k -> 317k instructions per EKF update at
20 Hz); ``_FilterpyKF`` runs the same step through filterpy itself (``use_filterpy=True``), and the tests check
the two agree to 1e-12 (on the benchmark's runs they agree bit for bit).

The filters are stateless workers: every call takes the estimate (x, P) and returns a new one, and no array is
changed in place. That is what lets the tracker snapshot and replay its history by keeping references.

The measurement is the object's ground position z = [x, y] (eq. 15, 19), so H selects the first two states in
every model; R (2, 2) comes with each measurement. Heading is kept continuous inside (never wrapped): with a
position-only measurement no residual involves an angle, and the UKF's sigma-point mean and residuals take the
heading difference on the circle so they stay correct even if sigma points straddle a wrap.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np

from services.common.planar import wrap

from .covariance import guarded
from .models import (
    CV_DIM,
    HEADING,
    SPEED,
    STATE_DIM,
    TURN_RATE,
    ctrv_jacobian,
    ctrv_predict,
    ctrv_process_noise,
    ctrv_step,
    cv_process_noise,
    cv_transition,
    polar_state,
)

MEAS_DIM = 2
BRANCH_NEGLIGIBLE = 1e-12  # probability of the other speed branch below which (O2) is left out


def symmetric(P: np.ndarray) -> np.ndarray:
    """Symmetric part of P: rounding makes P and P^T drift apart over many steps."""
    out = P + P.T
    out *= 0.5  # in place on the new array: one allocation fewer than 0.5 * (P + P.T), same numbers
    return out


def position_std(P: np.ndarray) -> np.ndarray:
    """Largest position standard deviation (sqrt of the top eigenvalue of the x-y block), for (..., n, n).

    One (n, n) matrix gives a float (evaluated with ``math``: it runs after every prediction).
    """
    if P.ndim == 2:
        a, b, c = P.item(0, 0), P.item(0, 1), P.item(1, 1)
        return math.sqrt(0.5 * (a + c) + math.sqrt(0.25 * (a - c) ** 2 + b * b))
    a, b, c = P[..., 0, 0], P[..., 0, 1], P[..., 1, 1]
    return np.sqrt(0.5 * (a + c) + np.sqrt(0.25 * (a - c) ** 2 + b * b))


def _propagated_position_std(F: np.ndarray, P: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Position std of F P F^T + Q for a stack of (F, Q), from the position rows of F only."""
    Fp = F[:, :MEAS_DIM]
    return position_std(Fp @ P @ np.swapaxes(Fp, -1, -2) + Q[:, :MEAS_DIM, :MEAS_DIM])


def quadratic_2x2(y0: float, y1: float, a: float, b: float, c: float) -> float:
    """y^T S^-1 y for S = [[a, b], [b, c]], on Python floats (numpy scalar arithmetic is several times slower)."""
    return (c * y0 * y0 - 2.0 * b * y0 * y1 + a * y1 * y1) / (a * c - b * b)


def _inverse_2x2(S: np.ndarray) -> np.ndarray:
    """Closed-form inverse of the 2x2 innovation covariance (filterpy's ``inv`` hook; cheaper than np.linalg)."""
    a, b, c, d = S.ravel().tolist()
    det = a * d - b * c
    return np.array([[d / det, -b / det], [-c / det, a / det]])


class _FilterpyKF:
    """filterpy's KalmanFilter as a worker: load (x, P), run one step, hand back the new (x, P).

    The reference implementation of ``_LeanKF`` (``use_filterpy=True`` on the filters).
    """

    def __init__(self, dim: int):
        from filterpy.kalman import KalmanFilter  # not at import: see _filterpy_ukf

        self._kf = KalmanFilter(dim_x=dim, dim_z=MEAS_DIM)
        self._kf.inv = _inverse_2x2
        self._H = np.eye(MEAS_DIM, dim)

    def predict(self, x, P, F, Q):
        kf = self._kf
        kf.x, kf.P = x, P
        kf.predict(F=F, Q=Q)
        return guarded(kf.x, symmetric(kf.P))

    def correct(self, x, P, z, R):
        kf = self._kf
        kf.x, kf.P = x, P
        kf.update(z, R=R, H=self._H)
        return guarded(kf.x, symmetric(kf.P))


class _LeanKF:
    """filterpy's ``KalmanFilter.predict`` / ``update`` equations for H = [I 0], computed directly with numpy.

    Bypasses filterpy on the hot path (see the module docstring): each line below is the filterpy line it
    replaces, the products in the same order, so the results are those of ``_FilterpyKF`` to rounding (tested
    to 1e-12). H = [I 0] only selects: H x = x[:2], P H^T = P[:, :2], K H = K padded with zero columns.
    """

    def __init__(self, dim: int):
        self._I = np.eye(dim)

    def predict(self, x, P, F, Q):
        return guarded(np.dot(F, x), self.predict_cov(P, F, Q))

    @staticmethod
    def predict_cov(P, F, Q):
        """eq. 18: P = F P F^T + Q (filterpy: alpha^2 F P F^T + Q with alpha = 1), before the guard."""
        return symmetric(np.dot(np.dot(F, P), F.T) + Q)

    def correct(self, x, P, z, R, gain_scale=None):
        """eq. 20-22 (Joseph form), filterpy's ``update`` with the products by H written as selections.

        ``gain_scale`` (dim,): each row of the gain K scaled by it (``_CtrvFilter.gain_scale``, eq. U1); the
        Joseph form is the error covariance of any gain, so P stays honest for the scaled one.
        """
        SI = _inverse_2x2(P[:MEAS_DIM, :MEAS_DIM] + R)  # eq. 20: S = H P H^T + R, inverted as filterpy's hook does
        K = np.dot(P[:, :MEAS_DIM], SI)  # eq. 21: K = P H^T S^-1
        if gain_scale is not None:
            K = K * gain_scale[:, None]
        x = x + np.dot(K, z - x[:MEAS_DIM])  # eq. 22: x = x + K (z - H x)
        I_KH = self._I.copy()
        I_KH[:, :MEAS_DIM] -= K  # I - K H
        P = np.dot(np.dot(I_KH, P), I_KH.T) + np.dot(np.dot(K, R), K.T)  # eq. 22, Joseph form
        return guarded(x, symmetric(P))


def _linear_kf(dim: int, use_filterpy: bool):
    return _FilterpyKF(dim) if use_filterpy else _LeanKF(dim)


def _position(x: np.ndarray) -> np.ndarray:
    return x[:MEAS_DIM]


class _CtrvFilter:
    """What the two turn-rate filters share: the model's noise, initialisation, output, path and the turn-rate
    gain rule (``gain_scale``)."""

    dim = STATE_DIM

    def __init__(self, q_speed: float, q_turn_rate: float, turn_rate_speed_z: float = 0.0):
        self.q_speed = q_speed
        self.q_turn_rate = q_turn_rate
        self.turn_rate_speed_z = turn_rate_speed_z

    def gain_scale(self, x: np.ndarray, P: np.ndarray) -> np.ndarray | None:
        """The factor on each row of the correction's gain: the turn rate's withheld while the course is unknown.

        The turn rate is seen only through the change of heading, and the heading is the direction of a velocity
        the positions show only once the speed clearly exceeds its own uncertainty. Below that the heading swings
        with the noise (its variance is that of a direction picked at random), the filter's linearisation reads the
        swings as turning, and the turn rate is pulled far from the truth while its variance shrinks: a 1.4 cm/s
        object turning at -0.35 rad/s was estimated at +1.4 +- 0.2 rad/s (docs/estimator.md, "Slow objects"). So
        the turn rate's row of K is scaled by

            s = clip(z / z0 - 1, 0, 1),   z = |v| / sigma_v,   z0 = ``turn_rate_speed_z``            (U1)

        none of the gain below z0, all of it from 2 z0 (a ramp, so the state never jumps as z crosses a
        threshold). The withheld state is a Schmidt "consider" state: its estimate keeps its random walk and its
        variance grows as the walk says, and the Joseph form keeps P the covariance of the scaled gain's error.
        None (the optimal gain, bit for bit) when s = 1 or the rule is off (z0 = 0).
        """
        z0 = self.turn_rate_speed_z
        var_v = P.item(SPEED, SPEED)
        if z0 <= 0.0 or var_v <= 0.0:
            return None
        s = min(max(abs(x.item(SPEED)) / (math.sqrt(var_v) * z0) - 1.0, 0.0), 1.0)
        if s == 1.0:
            return None
        scale = np.ones(STATE_DIM)
        scale[TURN_RATE] = s
        return scale

    def Q(self, x: np.ndarray, dt):
        return ctrv_process_noise(x, dt, self.q_speed, self.q_turn_rate)

    def propagated_cov(self, x: np.ndarray, P: np.ndarray, dt: float, q_scale: float) -> np.ndarray:
        """Phi P Phi^T + q_scale Q(dt), Phi = df/dx at x: a covariance carried along the filter's own step (the
        reported covariance of ``contact``'s "covariance" mode; the EKF's linearisation for the UKF too)."""
        return _LeanKF.predict_cov(P, ctrv_jacobian(x, dt), q_scale * self.Q(x, dt))

    def initial(self, x_cv: np.ndarray, P_cv: np.ndarray, turn_rate_var: float):
        """State from a position/velocity estimate: turn rate 0 with variance ``turn_rate_var``."""
        return guarded(*polar_state(x_cv, P_cv, 0.0, turn_rate_var))

    def output(self, x: np.ndarray, P: np.ndarray):
        """The paper's five states and covariance (heading still continuous), with the speed made non-negative.

        A position-only measurement cannot tell (heading, speed) from (heading + pi, -speed): both give the same
        velocity v (cos h, sin h), and the same turning (eq. 9-11). A track started on a slow or noisy baseline
        can settle on the negative branch and stay there, its positions right and its heading pi off (NEES in
        the thousands against the truth). The output takes the non-negative one, an exact change of variables

            h' = h + pi,  v' = -v,  P' = T P T^T,  T = diag(1, 1, 1, -1, 1)                        (O1)

        That picks one branch; the other is still possible while the speed is not clearly away from zero (a slow
        or stopped object, whose course no position shows). With p = P(true v' < 0) = Phi(-|v| / sigma_v), the
        output heading is h' with probability 1 - p and h' + pi with p, and its variance is moment-matched to
        that two-point mixture,

            P'_hh += p (1 - p) pi^2                                                                     (O2)

        which is nothing once |v| > 4 sigma_v, and up to pi^2 / 4 (a heading known only up to a half turn) at
        v = 0. Without it a slow object's heading was reported to 5 deg while 150 deg off.
        """
        v, var_v = x.item(SPEED), P.item(SPEED, SPEED)
        p = 0.5 * math.erfc(abs(v) / math.sqrt(2.0 * var_v)) if var_v > 0.0 else 0.0
        if v >= 0.0 and p < BRANCH_NEGLIGIBLE:
            return x, P
        x, P = x.copy(), P.copy()
        if v < 0.0:
            x[HEADING] += math.pi
            x[SPEED] = -v
            P[SPEED, :] *= -1.0
            P[:, SPEED] *= -1.0
        P[HEADING, HEADING] += p * (1.0 - p) * math.pi**2
        return x, P

    def path(self, x: np.ndarray, P: np.ndarray, dts: np.ndarray, q_scale: float = 1.0):
        """Positions (N, 2) along the CTRV mean and their std (N,), linearised from ``x`` over each dts, with the
        process noise scaled by ``q_scale``."""
        Q = self.Q(x, dts)
        std = _propagated_position_std(ctrv_jacobian(x, dts), P, Q if q_scale == 1.0 else q_scale * Q)
        return ctrv_predict(x, dts)[:, :MEAS_DIM], std


def velocity_spread(x: np.ndarray, P: np.ndarray) -> np.ndarray:
    """The velocity's spread the EKF's linearisation leaves out (V1-V2): a (2, 2) PSD matrix, m^2/s^2.

    The object's velocity is v (cos h, sin h). With v ~ N(v^, s_v^2) and h ~ N(h^, s_h^2), along the estimated
    heading a = (cos h^, sin h^) and across it n, its exact covariance is diagonal,

        along:  (v^2 + s_v^2)(1 + e^(-2 s_h^2)) / 2 - v^2 e^(-s_h^2),   across:  (v^2 + s_v^2)(1 - e^(-2 s_h^2)) / 2,

    where the linearisation states s_v^2 along and v^2 s_h^2 across. The two agree while the heading is well
    known; at low speed they do not: a slow object's course is unknown (s_h ~ 1 rad), so its velocity may point
    anywhere within about s_v, while the linearisation thins that to v s_h across, which goes to 0 with v. The
    deficit, clipped at 0 in each direction,

        D = max(d_along, 0) a a^T + max(d_across, 0) n n^T                                          (V1)

    is what ``CtrvEKF.predict`` adds to the position's covariance (V2). Replayed on the rendered bench's
    episodes the EKF without it put the position of slow objects 2-4 sigma off for seconds (docs/estimator.md).
    """
    xx, xy, yy = _spread_entries(x, P)
    return np.array([[xx, xy], [xy, yy]])


def _spread_entries(x: np.ndarray, P: np.ndarray) -> tuple[float, float, float]:
    """D of (V1) as its entries (xx, xy, yy), Python floats (the filter's hot path)."""
    v, h = x.item(SPEED), x.item(HEADING)
    var_v, var_h = P.item(SPEED, SPEED), max(P.item(HEADING, HEADING), 0.0)
    second = v * v + var_v
    e2 = math.exp(-2.0 * var_h)
    along = max(0.5 * second * (1.0 + e2) - v * v * math.exp(-var_h) - var_v, 0.0)
    across = max(0.5 * second * (1.0 - e2) - v * v * var_h, 0.0)
    c, s = math.cos(h), math.sin(h)
    return along * c * c + across * s * s, (along - across) * c * s, along * s * s + across * c * c


def _add_velocity_spread(P_new: np.ndarray, x: np.ndarray, P: np.ndarray, scale: float) -> None:
    """P_new's position block += scale D(x, P) (V2), in place on P_new (a fresh array: the filters never
    change an input)."""
    xx, xy, yy = _spread_entries(x, P)
    P_new[0, 0] += scale * xx
    P_new[0, 1] += scale * xy
    P_new[1, 0] += scale * xy
    P_new[1, 1] += scale * yy


class CtrvEKF(_CtrvFilter):
    """Extended Kalman filter on the paper's CTRV model (eq. 14-22).

    ``use_filterpy``: run predict and correct through filterpy's ``KalmanFilter`` (the reference) instead of
    the same equations written out in ``_LeanKF`` (the default, cheaper per update).
    ``velocity_spread_time_s``: tau of (V2), 0 for the paper's prediction alone.
    """

    name = "ekf"

    def __init__(self, q_speed: float, q_turn_rate: float, turn_rate_speed_z: float = 0.0, use_filterpy: bool = False,
                 velocity_spread_time_s: float = 0.0):  # fmt: skip
        if use_filterpy and turn_rate_speed_z > 0.0:
            raise ValueError("the filterpy reference has no turn-rate gain rule (eq. U1): turn_rate_speed_z = 0")
        super().__init__(q_speed, q_turn_rate, turn_rate_speed_z)
        self._kf = _linear_kf(STATE_DIM, use_filterpy)
        self._lean = not use_filterpy
        self.velocity_spread_time_s = velocity_spread_time_s

    def predict(self, x: np.ndarray, P: np.ndarray, dt: float, q_scale: float = 1.0):
        """eq. 17-18: x <- f(x, dt) exactly, P <- Phi P Phi^T + q_scale Q(dt) with Phi = df/dx at x; then

            P_pos += tau dt D(x, P)                                                                 (V2)

        D of (V1), tau = ``velocity_spread_time_s``. A velocity error persists, so over a time tau it moves the
        position by tau times itself (variance tau^2 D); spread over the steps as a random walk that is tau dt
        per step. tau stands for how long the filter keeps a position before measurements replace it."""
        if self._lean:
            # filterpy's predict bypassed (see _LeanKF: same products, without its per-call overhead); mean,
            # Jacobian and noise from one evaluation of their shared terms
            x_new, Phi, Q = ctrv_step(x, dt, self.q_speed * q_scale, self.q_turn_rate * q_scale)
            P_new = self._kf.predict_cov(P, Phi, Q)
        else:
            # filterpy's predict also forms Phi x, the linearised mean; the exact mean replaces it
            _, P_new = self._kf.predict(x, P, ctrv_jacobian(x, dt), q_scale * self.Q(x, dt))
            x_new = ctrv_predict(x, dt)
        tau = self.velocity_spread_time_s
        if tau > 0.0 and dt > 0.0:
            _add_velocity_spread(P_new, x, P, tau * dt)  # both paths hand back a fresh array (symmetric)
        return guarded(x_new, P_new)

    def correct(self, x: np.ndarray, P: np.ndarray, z: np.ndarray, R: np.ndarray):
        """eq. 20-22 with H = [I 0] (Joseph-form covariance), the turn rate's gain scaled by (U1)."""
        if self._lean:
            return self._kf.correct(x, P, z, R, self.gain_scale(x, P))
        return self._kf.correct(x, P, z, R)


def _circular_mean(sigmas: np.ndarray, Wm: np.ndarray) -> np.ndarray:
    """Weighted mean of sigma points, heading averaged as offsets from the central point on the circle."""
    mean = Wm @ sigmas
    ref = sigmas[0, HEADING]
    mean[HEADING] = ref + Wm @ wrap(sigmas[:, HEADING] - ref)
    return mean


def _state_residual(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = a - b
    d[..., HEADING] = wrap(d[..., HEADING])
    return d


def _unscented_transform(sigmas, Wm, Wc, noise_cov=None, mean_fn=None, residual_fn=None):
    """filterpy's unscented transform, vectorised (filterpy loops over the points if given a residual_fn)."""
    mean = mean_fn(sigmas, Wm) if mean_fn else Wm @ sigmas
    d = residual_fn(sigmas, mean) if residual_fn else sigmas - mean
    P = (d.T * Wc) @ d
    return mean, P if noise_cov is None else P + noise_cov


@cache
def _filterpy_ukf():
    """filterpy's UKF and sigma points, vectorised: (UKF class, sigma-point class).

    Built on first use: importing filterpy imports scipy.stats (about 1 s of every estimator start-up, and an
    episode starts one), and only the UKF and the filterpy reference path need it.
    """
    from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

    class VectorisedUKF(UnscentedKalmanFilter):
        """filterpy's UKF with its per-sigma-point Python loops replaced by array operations (same results)."""

        def cross_variance(self, x, z, sigmas_f, sigmas_h):
            return (self.residual_x(sigmas_f, x).T * self.Wc) @ self.residual_z(sigmas_h, z)

    class VectorisedSigmaPoints(MerweScaledSigmaPoints):
        """Van der Merwe's scaled points x, x + U_k, x - U_k (U upper Cholesky factor of (n + lambda) P)."""

        def sigma_points(self, x, P):
            n = self.n
            U = np.linalg.cholesky((self.alpha**2 * (n + self.kappa)) * P).T  # n + lambda = alpha^2 (n + kappa)
            return np.vstack((x, x + U, x - U))

    return VectorisedUKF, VectorisedSigmaPoints


class CtrvUKF(_CtrvFilter):
    """Unscented Kalman filter on the same CTRV model, scaled sigma points (alpha=1, beta=2, kappa=0).

    alpha=1, kappa=0 puts the 2n+1 points at +-sqrt(n) sigma with a zero central mean weight: no negative
    weights, so the predicted covariance is PSD in exact arithmetic (``covariance.guarded`` repairs rounding).

    The correction is the linear one of ``_LeanKF`` (eq. 20-22, Joseph form). The measurement h(x) = H x is
    linear, and symmetric sigma points reproduce a linear map's moments exactly: the unscented z mean is H x,
    its covariance H P H^T + R and the cross covariance P H^T, so the unscented correction *is* the linear one.
    filterpy's UKF update computes it as P - K S K^T, which loses definiteness when P is ill-conditioned (it
    did at 10 Hz, 3 cm noise, after a track started at near-zero speed: smallest eigenvalue -3e-3, and every
    later step raised LinAlgError); the Joseph form is a sum of PSD terms, and it is cheaper.
    """

    name = "ukf"

    def __init__(self, q_speed: float, q_turn_rate: float, turn_rate_speed_z: float = 0.0):
        super().__init__(q_speed, q_turn_rate, turn_rate_speed_z)
        self._linear = _LeanKF(STATE_DIM)
        ukf, sigma_points = _filterpy_ukf()
        self._points = sigma_points(STATE_DIM, alpha=1.0, beta=2.0, kappa=0.0)
        self._kf = ukf(
            dim_x=STATE_DIM,
            dim_z=MEAS_DIM,
            dt=0.0,
            hx=_position,
            fx=ctrv_predict,
            points=self._points,
            x_mean_fn=_circular_mean,
            residual_x=_state_residual,
        )

    def predict(self, x: np.ndarray, P: np.ndarray, dt: float, q_scale: float = 1.0):
        kf = self._kf
        kf.x, kf.P = x, P
        kf.Q = q_scale * self.Q(x, dt)
        kf.predict(dt=dt, UT=_unscented_transform)
        return guarded(kf.x, symmetric(kf.P))

    def correct(self, x: np.ndarray, P: np.ndarray, z: np.ndarray, R: np.ndarray):
        """eq. 20-22: the unscented correction of a linear measurement, computed in closed form (see above), the
        turn rate's gain scaled by (U1)."""
        return self._linear.correct(x, P, z, R, self.gain_scale(x, P))


class CvKF:
    """Linear Kalman filter on the constant-velocity model [x, y, vx, vy] (the baseline).

    Process noise: white acceleration of density ``q_accel`` per axis (``cv_process_noise``); the object's
    accelerations are its turns, v w, and white noise of density q spreads the velocity by sqrt(q tau) over the
    filter's memory tau where the turns move it by a_rms tau, so q ~ a_rms^2 tau (docs/estimator.md, "CV baseline").

    Turn rate is not estimated: the five-state output reports 0 with the prior variance ``turn_rate_var``
    (the benchmark's CV NEES leaves it out: dof 4).
    """

    name = "cv"
    dim = CV_DIM

    def __init__(self, q_accel: float, turn_rate_var: float, use_filterpy: bool = False):
        self.q_accel = q_accel
        # the CV model does not estimate turn rate: the five-state output reports 0 with this variance
        self.turn_rate_var = turn_rate_var
        self._kf = _linear_kf(CV_DIM, use_filterpy)

    def initial(self, x_cv: np.ndarray, P_cv: np.ndarray, turn_rate_var: float):
        return guarded(x_cv, symmetric(P_cv))

    def predict(self, x: np.ndarray, P: np.ndarray, dt: float, q_scale: float = 1.0):
        return self._kf.predict(x, P, cv_transition(dt), cv_process_noise(dt, self.q_accel * q_scale))

    def correct(self, x: np.ndarray, P: np.ndarray, z: np.ndarray, R: np.ndarray):
        return self._kf.correct(x, P, z, R)

    def gain_scale(self, x: np.ndarray, P: np.ndarray) -> None:
        """The optimal gain always (no turn rate to withhold, see ``_CtrvFilter.gain_scale``)."""
        return None

    def propagated_cov(self, x: np.ndarray, P: np.ndarray, dt: float, q_scale: float) -> np.ndarray:
        """F P F^T + Q(dt) with the white acceleration scaled by ``q_scale`` (see ``_CtrvFilter``)."""
        return _LeanKF.predict_cov(P, cv_transition(dt), cv_process_noise(dt, self.q_accel * q_scale))

    def output(self, x: np.ndarray, P: np.ndarray):
        return polar_state(x, P, 0.0, self.turn_rate_var)

    def path(self, x: np.ndarray, P: np.ndarray, dts: np.ndarray):
        """The straight line x + v t and its position std."""
        F = cv_transition(dts)
        return (F @ x)[:, :MEAS_DIM], _propagated_position_std(F, P, cv_process_noise(dts, self.q_accel))
