"""Track life as a pure transition function: (track, event) -> (track, outcome).

    none      -> tentative   the first measurement
    tentative -> tracking    init_min_points measurements spanning init_min_span_s
    tentative -> none, lost  more than max_misses misses in a row (back to where it came from)
    tracking  -> coasting    a frame without a detection, or a gated-out measurement
    coasting  -> tracking    an accepted measurement
    tracking, coasting -> lost   more than max_misses misses in a row, or position std above max_pos_std
    lost      -> tentative   a new measurement (re-acquisition)

- tentative: points are collected (each must be reachable from the previous one at ``max_speed``, else the
  collection restarts from the new point; the oldest are dropped while a line does not explain them,
  ``init_fit_probability``, eq. T1) until ``init_min_points`` spanning ``init_min_span_s`` give a position and
  velocity (``initiation``): speed and heading from the displacement, turn rate 0 with the prior variance
  ``init_turn_rate_std``^2.
- tracking: each measurement is predicted to its stamp (eq. 17-18), gated on its NIS (eq. 20's innovation
  covariance S = H P H^T + R, chi-square in 2 dof) and corrected (eq. 20-22). A gated-out measurement widens P
  by ``gate_inflation``, so that after a sudden manoeuvre the filter lets the measurements back in.
- adaptive R (``adaptive_r``): each measurement's R is scaled by lambda, estimated from the accepted
  innovations (``adaptive``, eq. A1-A3), before the gate and the correction; the running mean travels in the
  track (``r_scale_mean``), so replays reproduce it.
- manoeuvres (``manoeuvre_q``): the fading mean of the accepted innovations, whitened, scales the process noise
  of the following predictions while it is biased (``manoeuvre``, eq. M1-M3); it travels in the track
  (``innovation_bias``, ``q_scale``), so replays reproduce it.
- whiteness (``whiteness_cov``, off by default): moving averages of that mean's statistic and of the innovations'
  squares, kept in the track (``whiteness_statistic``, ``whiteness_nis``), give how much successive innovations
  agree; above ``whiteness_threshold`` the estimate's reported covariance widens by it (``whiteness``, W1-W3).
- contact (``contact_q``): an event that carries the robot's pose at its stamp (``observer``) and finds the robot
  within ``contact_gap`` of the track's position has its prediction's process noise scaled by at least
  ``contact_q_scale`` (``contact``, eq. I1): in the filter itself (``contact_mode`` "filter"), or, by default
  ("covariance"), only in the reported covariance ``C`` that travels beside P from the first such prediction
  (eq. I2; the state, gate and lost test stay the filter's). ``contact`` in the track says so, and the
  estimate's prediction to the current time keeps that scale.
- correlated error (``correlated_r``): a measurement whose error is stated as correlated over time (its
  ``corr_time_s``, ``corr_share``) has its R scaled for the interval since the last one applied (``correlation``,
  eq. C1) before the adaptive scale, the gate and the correction.
- coasting: misses (frames without a detection, and gated-out detections) only predict. More than
  ``max_misses`` in a row, or a position std above ``max_pos_std``, and the track is lost: its filter state is
  dropped and the next measurement starts a new tentative track.

Everything here is immutable (named tuples: cheap to copy with one field changed), so the replay history can
keep every intermediate state by reference.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from services.common.geometry import RobotGeometry

from . import adaptive, contact, correlation, manoeuvre, whiteness
from .config import TrackerConfig
from .covariance import guarded
from .filters import MEAS_DIM, position_std, quadratic_2x2
from .initiation import Point, consistent_tail, fit_position_velocity, span

NONE, TENTATIVE, TRACKING, COASTING, LOST = "none", "tentative", "tracking", "coasting", "lost"


class Measurement(NamedTuple):
    stamp: float
    z: np.ndarray  # (2,) ground position, m
    R: np.ndarray  # (2, 2) its covariance, m^2
    corr_time_s: float = 0.0  # share corr_share of R is correlated over this time (correlation.py)
    corr_share: float = 0.0
    observer: tuple[float, float, float] | None = None  # robot pose (x, y, heading) at the stamp


class Miss(NamedTuple):
    stamp: float
    observer: tuple[float, float, float] | None = None


class UpdateResult(NamedTuple):
    accepted: bool
    nis: float | None
    reason: str  # tentative | tentative_reset | initialised | updated | gated_out | too_old


class Track(NamedTuple):
    status: str = NONE
    t: float | None = None  # time of the filter estimate (x, P)
    x: np.ndarray | None = None  # the filter's own state (5 for the turn-rate filters, 4 for CV)
    P: np.ndarray | None = None
    candidates: tuple[Point, ...] = ()  # tentative points
    misses_in_row: int = 0
    nis: float | None = None  # NIS of the last accepted measurement
    last_measurement_stamp: float | None = None
    ever_tracked: bool = False
    r_scale_mean: float = 1.0  # running mean of the measurement-noise scale (adaptive.smoothed)
    innovation_bias: tuple[float, float] = (0.0, 0.0)  # fading mean of the whitened innovations (manoeuvre, M1)
    q_scale: float = 1.0  # the process-noise scale it sets for the next predictions (manoeuvre, M3)
    contact: bool = False  # the last prediction found the robot close enough to push the object (contact, I1)
    C: np.ndarray | None = None  # the reported covariance of contact_mode "covariance" (contact, I2); None: P
    whiteness_statistic: float = 0.0  # D of (W2): moving average of the bias statistic (whiteness)
    whiteness_nis: float = 0.0  # S of (W2): moving average of the whitened innovations' |w|^2


def nis(y: np.ndarray, S: np.ndarray) -> float:
    """Normalised innovation squared y^T S^-1 y of a 2-vector (closed-form 2x2 inverse: runs every update)."""
    y0, y1 = y.tolist()
    a, b, _, c = S.ravel().tolist()
    return quadratic_2x2(y0, y1, a, b, c)


def innovation_nis(z: np.ndarray, R: np.ndarray, x: np.ndarray, P: np.ndarray) -> float:
    """``nis(z - H x, H P H^T + R)`` for H = [I 0], from the few entries it needs (runs before every update)."""
    y0, y1 = z.item(0) - x.item(0), z.item(1) - x.item(1)
    return quadratic_2x2(y0, y1, P.item(0, 0) + R.item(0, 0), P.item(0, 1) + R.item(0, 1), P.item(1, 1) + R.item(1, 1))


class TrackLogic:
    """The transitions, bound to a config and a filter (``filters.CtrvEKF``, ``CtrvUKF`` or ``CvKF``)."""

    def __init__(self, config: TrackerConfig, motion_filter, geometry: RobotGeometry | None = None):
        self.config = config
        self.filter = motion_filter
        self.geometry = geometry or RobotGeometry()
        self.reach = self.geometry.interaction_radius
        self.gate = config.gate_threshold

    def apply(self, track: Track, event: Measurement | Miss) -> tuple[Track, UpdateResult | None]:
        if isinstance(event, Miss):
            return self._miss(track, event.stamp, event.observer), None
        return self._measure(track, event)

    def _measure(self, track: Track, m: Measurement) -> tuple[Track, UpdateResult]:
        if track.status == TENTATIVE:
            return self._extend(track, m)
        if track.status in (TRACKING, COASTING):
            track = self._predict(track, m.stamp, m.observer)
        if track.status in (NONE, LOST):
            return self._start(track, m), UpdateResult(True, None, "tentative")
        cfg = self.config
        stated = self.correlated_R(m, track.last_measurement_stamp)
        scale = self.r_scale(track)
        R = stated * scale if scale != 1.0 else stated
        value = innovation_nis(m.z, R, track.x, track.P)
        if value > self.gate:
            # an outlier, or the model no longer fits (a sudden change of speed or turn rate): widening P lets
            # a run of consistent "outliers" back in after a few frames instead of losing the track
            inflation = self.config.gate_inflation
            C = None if track.C is None else track.C * inflation
            track = track._replace(P=track.P * inflation, C=C)
            return self._missed(track), UpdateResult(False, value, "gated_out")
        x, P = self.filter.correct(track.x, track.P, m.z, R)
        C = (
            None
            if track.C is None
            else contact.corrected(track.P, track.C, R, self.filter.gain_scale(track.x, track.P))
        )
        y0, y1 = m.z.item(0) - track.x.item(0), m.z.item(1) - track.x.item(1)
        mean = track.r_scale_mean
        if cfg.adaptive_r:
            mean = adaptive.smoothed(mean, adaptive.scale_sample(y0, y1, stated, track.P), cfg.adaptive_r_memory)
        bias, statistic, square = self._innovation(track, y0, y1, R)
        q_scale = manoeuvre.q_scale(statistic, cfg.manoeuvre_threshold, cfg.manoeuvre_q_max) if cfg.manoeuvre_q else 1.0
        memory = cfg.whiteness_memory
        track = track._replace(
            status=TRACKING, x=x, P=P, misses_in_row=0, nis=value, last_measurement_stamp=m.stamp,
            r_scale_mean=mean, innovation_bias=bias, q_scale=q_scale, C=C,
            whiteness_statistic=adaptive.smoothed(track.whiteness_statistic, statistic, memory),
            whiteness_nis=adaptive.smoothed(track.whiteness_nis, square, memory),
        )  # fmt: skip
        return track, UpdateResult(True, value, "updated")

    def _innovation(self, track: Track, y0: float, y1: float, R) -> tuple[tuple[float, float], float, float]:
        """The innovations' fading mean after (y0, y1) (eq. M1), its statistic (M2), and |w|^2 of this one."""
        P, alpha = track.P, self.config.manoeuvre_memory
        w = manoeuvre.whitened(y0, y1, P.item(0, 0) + R.item(0, 0), P.item(0, 1) + R.item(0, 1),
                               P.item(1, 1) + R.item(1, 1))  # fmt: skip
        bias = manoeuvre.smoothed(track.innovation_bias, w, alpha)
        return bias, manoeuvre.bias_statistic(bias, alpha), w[0] * w[0] + w[1] * w[1]

    def reported_scale(self, track: Track) -> float:
        """The factor on the reported covariance (whiteness.py, eq. W3; 1 without ``whiteness_cov``)."""
        cfg = self.config
        if not cfg.whiteness_cov:
            return 1.0
        w = whiteness.ratio(track.whiteness_statistic, track.whiteness_nis)
        return whiteness.cov_scale(w, cfg.whiteness_threshold)

    def correlated_R(self, m: Measurement, last_stamp: float | None) -> np.ndarray:
        """The stated R scaled for its correlation with the measurement applied at ``last_stamp`` (eq. C2)."""
        cfg = self.config
        if not cfg.correlated_r or m.corr_share <= 0.0:
            return m.R
        dt = None if last_stamp is None else m.stamp - last_stamp
        return m.R * correlation.r_scale(dt, m.corr_time_s, m.corr_share, cfg.corr_window_s)

    def r_scale(self, track: Track) -> float:
        """The scale applied to the stated R (eq. A4; 1 without ``adaptive_r``)."""
        cfg = self.config
        if not cfg.adaptive_r:
            return 1.0
        return adaptive.used_scale(track.r_scale_mean, cfg.adaptive_r_memory, cfg.adaptive_r_max)

    def _miss(self, track: Track, stamp: float, observer) -> Track:
        if track.status in (TRACKING, COASTING):
            track = self._predict(track, stamp, observer)
        if track.status in (NONE, LOST):
            return track
        return self._missed(track)

    def _predict(self, track: Track, stamp: float, observer) -> Track:
        """eq. 17-18 to ``stamp``, with the process noise scaled for a possible push (eq. I1); lost when the
        position has become too uncertain."""
        dt = stamp - track.t
        if dt <= 0.0:
            return track
        touching = self.touching(track.x, observer)
        scale = self.prediction_scale(track, touching)
        C = self.reported_cov(track, dt, scale, touching)
        if C is not None:  # "covariance" mode: the filter itself keeps the manoeuvre scale alone
            scale = track.q_scale
        x, P = self.filter.predict(track.x, track.P, dt, scale)
        if position_std(P) > self.config.max_pos_std:
            return _lose(track)
        return track._replace(t=stamp, x=x, P=P, contact=touching, C=C)

    def reported_cov(self, track: Track, dt: float, scale: float, touching: bool) -> np.ndarray | None:
        """C^- of (I2) over ``dt`` with the scale ``scale``; None outside "covariance" mode or before any contact."""
        if self.config.contact_mode != "covariance" or (track.C is None and not touching):
            return None
        dim = self.filter.dim  # the IMM's P packs its modes after the mixture's block (imm.py)
        C = track.P[:dim, :dim] if track.C is None else track.C
        return guarded(track.x, self.filter.propagated_cov(track.x, C, dt, scale))[1]

    def touching(self, x: np.ndarray, observer) -> bool:
        """g <= g_C of (I1) for the robot at ``observer`` and the object at the state's position."""
        cfg = self.config
        if not cfg.contact_q or observer is None:
            return False
        xy = (x.item(0), x.item(1))
        if math.hypot(xy[0] - observer[0], xy[1] - observer[1]) - self.reach > cfg.contact_gap:
            return False  # the gap is at least this: far away (the usual case), decided without numpy
        return contact.gap(self.geometry, observer, xy) <= cfg.contact_gap

    def prediction_scale(self, track: Track, touching: bool) -> float:
        """kappa of (I1): the manoeuvre scale, raised to ``contact_q_scale`` while touching."""
        return contact.q_scale(track.q_scale, touching, self.config.contact_q_scale)

    def _missed(self, track: Track) -> Track:
        misses = track.misses_in_row + 1
        if misses > self.config.max_misses:
            return _lose(track)
        status = TENTATIVE if track.status == TENTATIVE else COASTING
        return track._replace(status=status, misses_in_row=misses)

    def _start(self, track: Track, m: Measurement) -> Track:
        point = (m.stamp, m.z, m.R)
        return _lose(track)._replace(status=TENTATIVE, candidates=(point,), nis=None, last_measurement_stamp=m.stamp)

    def _extend(self, track: Track, m: Measurement) -> tuple[Track, UpdateResult]:
        """Add a tentative point if it is reachable from the last one; initialise once there are enough."""
        stamp0, z0, R0 = track.candidates[-1]
        R = self.correlated_R(m, stamp0)  # the tentative points are as correlated as the tracked ones
        reach = self.config.max_speed * (m.stamp - stamp0)
        if nis(m.z - z0, R0 + R + reach * reach * np.eye(MEAS_DIM)) > self.gate:
            return self._start(track, m), UpdateResult(True, None, "tentative_reset")
        cfg = self.config
        points = consistent_tail((*track.candidates, (m.stamp, m.z, R)), cfg.init_fit_probability)
        track = track._replace(candidates=points, misses_in_row=0, last_measurement_stamp=m.stamp)
        if len(points) < cfg.init_min_points or span(points) < cfg.init_min_span_s:
            return track, UpdateResult(True, None, "tentative")
        x_cv, P_cv = fit_position_velocity(points, cfg.init_strategy)
        x, P = self.filter.initial(x_cv, P_cv, cfg.init_turn_rate_std**2)
        track = track._replace(status=TRACKING, t=m.stamp, x=x, P=P, candidates=(), ever_tracked=True)
        return track, UpdateResult(True, None, "initialised")


def _lose(track: Track) -> Track:
    """Drop the estimate; a track that never got past tentative goes back to "none"."""
    status = LOST if track.ever_tracked else NONE
    return track._replace(
        status=status, t=None, x=None, P=None, candidates=(), misses_in_row=0, innovation_bias=(0.0, 0.0), q_scale=1.0,
        contact=False, C=None,
    )  # fmt: skip
