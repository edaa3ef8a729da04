"""Peer filters for ``deploy/bench_estimator.py``: Stone Soup's constant-turn EKF/UKF and constant-velocity KF.

Optional (``pip install -e '.[peers]'``, stonesoup 1.9.1): ``available()`` says whether it is installed, and the
bench skips the peers, saying so, when it is not.

Each peer is wrapped as the bench's tracker interface (``update(stamp, z, R, arrival)``, ``estimate(now)``), so
the same loop, measurements and metrics judge every filter:

- initiation is the project's (``services.estimator.initiation``: least-squares position and velocity over the
  first ``init_min_points`` spanning ``init_min_span_s``), so the filters differ only in their recursion;
- constant turn (Stone Soup ``ConstantTurn``): state [x, vx, y, vy, w] with white acceleration of density
  ``q_accel`` per axis and a turn-rate random walk of density ``q_turn``; predicted by the EKF (analytic Jacobian)
  or the UKF (Stone Soup's defaults alpha 0.5, beta 2, kappa 0), corrected by Stone Soup's Kalman updater on
  z = [x, y]; no gate;
- constant velocity: ``CombinedLinearGaussianTransitionModel`` of two ``ConstantVelocity`` (density q_accel);
- the estimate is reported in the paper's five states by the first-order map (P1)

      heading = atan2(vy, vx), speed = |v|,  P5 = J P J^T,  J = d[x, y, heading, speed, w] / d[x, vx, y, vy, w]

  (the CV peer reports turn rate 0, its NEES over dof 4 as for the project's CV filter); its 1 s prediction is
  Stone Soup's predictor mean at now + 1 s (only that point of the path is filled: it is all the bench reads).
"""

from __future__ import annotations

import datetime
import math
from types import SimpleNamespace

import numpy as np

from services.estimator.config import TrackerConfig
from services.estimator.initiation import fit_position_velocity, span

try:  # the optional extra
    from stonesoup.models.measurement.linear import LinearGaussian
    from stonesoup.models.transition.linear import CombinedLinearGaussianTransitionModel, ConstantVelocity
    from stonesoup.models.transition.nonlinear import ConstantTurn
    from stonesoup.predictor.kalman import ExtendedKalmanPredictor, KalmanPredictor, UnscentedKalmanPredictor
    from stonesoup.types.detection import Detection
    from stonesoup.types.hypothesis import SingleHypothesis
    from stonesoup.types.state import GaussianState
    from stonesoup.updater.kalman import KalmanUpdater

    _IMPORT_ERROR = None
except ImportError as exc:  # pragma: no cover - depends on the environment
    _IMPORT_ERROR = exc

PEERS = ("ss-ct-ekf", "ss-ct-ukf", "ss-cv")
EPOCH = datetime.datetime(2000, 1, 1)

# (q_accel m^2/s^3, q_turn rad^2/s^3) of the peers, tuned like the project's filters: the constant-turn model by
# ``deploy/tune_estimator.py --filter ss-ct-ukf --runs 6`` (seeds 1000-1005, 60 s, the grid of the project's
# filters): (1e-5, 1.2e-2) scored best (0.951 against its (1e-4, 4e-3)); the EKF peer shares the model. The CV
# peer is the project's CV model and takes its tuned q_accel (filters.CvKF).
PEER_Q = {"ss-ct-ekf": (1e-5, 1.2e-2), "ss-ct-ukf": (1e-5, 1.2e-2), "ss-cv": (3e-4, 0.0)}


def available() -> bool:
    return _IMPORT_ERROR is None


def why_unavailable() -> str:
    return f"stonesoup is not installed ({_IMPORT_ERROR}); pip install -e '.[peers]'"


def _when(t: float):
    return EPOCH + datetime.timedelta(seconds=t)


class PeerTracker:
    """A Stone Soup filter behind the bench's tracker interface (no delay handling: the bench feeds it in order)."""

    def __init__(self, kind: str, config: TrackerConfig, path_n: int, q: tuple[float, float] | None = None):
        if not available():
            raise RuntimeError(why_unavailable())
        self.kind, self.config, self._n = kind, config, path_n
        q_accel, q_turn = q or PEER_Q[kind]
        if kind == "ss-cv":
            self._model = CombinedLinearGaussianTransitionModel([ConstantVelocity(q_accel), ConstantVelocity(q_accel)])
            self._predictor = KalmanPredictor(self._model)
            self.dim = 4
        else:
            self._model = ConstantTurn(linear_noise_coeffs=np.array([q_accel, q_accel]), turn_noise_coeff=q_turn)
            predictor = ExtendedKalmanPredictor if kind == "ss-ct-ekf" else UnscentedKalmanPredictor
            self._predictor = predictor(self._model)
            self.dim = 5
        self._measurement = None
        self._updater = None
        self._state = None
        self._points: list = []

    def update(self, stamp: float, z, R, arrival: float | None = None):
        z, R = np.asarray(z, dtype=float), np.asarray(R, dtype=float)
        if self._state is None:
            return self._collect(stamp, z, R)
        if self._measurement is None or not np.array_equal(self._measurement.noise_covar, R):
            self._measurement = LinearGaussian(ndim_state=self.dim, mapping=(0, 2), noise_covar=R)
            self._updater = KalmanUpdater(self._measurement)
        prior = self._predictor.predict(self._state, timestamp=_when(stamp))
        detection = Detection(z.reshape(2, 1), timestamp=_when(stamp), measurement_model=self._measurement)
        self._state = self._updater.update(SingleHypothesis(prior, detection))
        return SimpleNamespace(accepted=True, reason="updated")

    def _collect(self, stamp, z, R):
        self._points.append((stamp, z, R))
        cfg = self.config
        if len(self._points) < cfg.init_min_points or span(self._points) < cfg.init_min_span_s:
            return SimpleNamespace(accepted=True, reason="tentative")
        x_cv, P_cv = fit_position_velocity(self._points, cfg.init_strategy)  # [x, y, vx, vy]
        order = [0, 2, 1, 3]  # -> [x, vx, y, vy]
        mean, cov = x_cv[order], P_cv[np.ix_(order, order)]
        if self.dim == 5:
            mean = np.append(mean, 0.0)
            cov = np.pad(cov, ((0, 1), (0, 1)))
            cov[4, 4] = cfg.init_turn_rate_std**2
        self._state = GaussianState(mean.reshape(-1, 1), cov, timestamp=_when(stamp))
        return SimpleNamespace(accepted=True, reason="initialised")

    def estimate(self, now: float):
        if self._state is None:
            return SimpleNamespace(status="tentative")
        t = (self._state.timestamp - EPOCH).total_seconds()
        state = self._state if now <= t else self._predictor.predict(self._state, timestamp=_when(now))
        ahead = self._predictor.predict(state, timestamp=_when(max(now, t) + 1.0))
        path = np.full((self._n, 2), np.nan)
        path[0] = np.asarray(state.state_vector, dtype=float).ravel()[[0, 2]]
        path[-1] = np.asarray(ahead.state_vector, dtype=float).ravel()[[0, 2]]
        x5, P5 = to_paper_state(np.asarray(state.state_vector, dtype=float).ravel(), np.asarray(state.covar))
        return SimpleNamespace(status="tracking", state=x5, cov=P5, path_xy=path)


def to_paper_state(mean: np.ndarray, cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(P1): [x, vx, y, vy(, w)] and its covariance to [x, y, heading, speed, w] (w = 0, variance 1 without it)."""
    px, vx, py, vy = mean[:4].tolist()
    w = float(mean[4]) if len(mean) == 5 else 0.0
    speed = max(math.hypot(vx, vy), 1e-9)
    J = np.zeros((5, len(mean)))
    J[0, 0] = J[1, 2] = 1.0
    J[2, 1], J[2, 3] = -vy / speed**2, vx / speed**2
    J[3, 1], J[3, 3] = vx / speed, vy / speed
    if len(mean) == 5:
        J[4, 4] = 1.0
    P = J @ cov @ J.T
    if len(mean) == 4:
        P[4, 4] = 1.0
    return np.array([px, py, math.atan2(vy, vx), speed, w]), 0.5 * (P + P.T)
