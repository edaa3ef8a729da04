"""ObjectTracker: detections in, the object's state and predicted path out (paper section 3, eq. 9-22).

Delays: each measurement is applied at its stamp (the camera exposure), not at its arrival. Events are kept in
a ``ReplayHistory`` so that one older than the newest is inserted where it belongs and the rest replayed;
``estimate(now)`` then predicts to the current time without touching the filter. With
``delay_compensation=False`` a measurement is instead taken as fresh: applied at the newest time the tracker
knows (its arrival, when given, else the newest event), which is the naive behaviour benchmarks compare with.

Errors: no call raises once its input is valid. A filter step or an initiation that fails on degenerate
numbers (``covariance.ESTIMATOR_ERRORS``: a covariance beyond repair, an overflow, a singular fit) is caught,
counted in ``counters.filter_errors`` and the track re-initiated: its history is dropped and the event that
failed is applied to a fresh, lost track (a measurement starts a new tentative one). ``estimate`` does the same
when its prediction fails or is not finite.

Pure algorithm: no clock reads, no I/O. Times are seconds on one clock (the sim clock).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from services.common.geometry import RobotGeometry
from services.common.planar import wrap

from .config import TrackerConfig
from .covariance import ESTIMATOR_ERRORS, FilterError
from .filters import MEAS_DIM, CtrvEKF, CtrvUKF, CvKF, position_std
from .history import ReplayHistory
from .imm import ImmCtrv
from .models import HEADING, STATE_DIM
from .track import LOST, NONE, TENTATIVE, Measurement, Miss, Track, TrackLogic, UpdateResult
from .validation import check_measurement, check_pose, check_stamp

__all__ = ["ObjectTracker", "TrackCounters", "TrackEstimate", "TrackerConfig", "UpdateResult"]


@dataclass(frozen=True)
class TrackEstimate:
    """The object's state predicted to ``stamp``.

    State, covariance and path are NaN when there is no filter estimate (status none, or lost by misses). A
    track whose prediction to ``stamp`` has become too uncertain is reported lost with its (poor) state.
    """

    status: str  # none | tentative | tracking | coasting | lost
    stamp: float  # s, the time the state describes
    state: np.ndarray  # (5,) [x m, y m, heading rad in [-pi, pi), speed m/s, turn rate rad/s]
    cov: np.ndarray  # (5, 5); with contact_mode "covariance", the push-aware C of contact.py (eq. I2)
    nis: float | None  # NIS of the last accepted measurement
    last_measurement_stamp: float | None
    path_t: np.ndarray  # (N,) absolute times, stamp .. stamp + horizon_s
    path_xy: np.ndarray  # (N, 2) predicted positions (CTRV mean; straight line for the CV filter)
    path_std: np.ndarray  # (N,) largest position std along the path (linearised from stamp)
    r_scale: float = 1.0  # the scale applied to the stated measurement covariance (adaptive R, eq. A4)


@dataclass
class TrackCounters:
    accepted: int = 0  # measurements used (tentative points included)
    gated_out: int = 0  # measurements rejected by the NIS gate
    late_inserted: int = 0  # measurements older than the newest event, inserted and replayed
    misses: int = 0  # frames reported without a detection
    too_old: int = 0  # late measurements beyond history_s, dropped
    filter_errors: int = 0  # estimator errors caught (the track was re-initiated each time)
    manoeuvre_updates: int = 0  # accepted updates after which the innovations' bias scaled Q (manoeuvre.py)
    contact_predictions: int = 0  # events predicted with the robot close enough to push the object (contact.py)


#: The filters by name (``[estimator] filter``, ``--filter``): the one list of them.
FILTERS = {
    "ekf": lambda c: CtrvEKF(
        c.q_speed, c.q_turn_rate, c.turn_rate_speed_z, velocity_spread_time_s=c.velocity_spread_time_s
    ),
    "ukf": lambda c: CtrvUKF(c.q_speed, c.q_turn_rate, c.turn_rate_speed_z),
    "cv": lambda c: CvKF(c.q_accel, c.init_turn_rate_std**2),
    "imm": lambda c: ImmCtrv(
        c.q_speed,
        c.q_turn_rate,
        c.imm_steady_scale,
        c.imm_manoeuvre_scale,
        c.imm_onset_rate,
        c.imm_settle_rate,
        c.turn_rate_speed_z,
        c.imm_output,
        c.velocity_spread_time_s,
    ),
}


def make_filter(config: TrackerConfig):
    try:
        factory = FILTERS[config.filter]
    except KeyError:
        raise ValueError(f"unknown filter {config.filter!r}; choose one of {sorted(FILTERS)}") from None
    return factory(config)


class ObjectTracker:
    """``geometry``: the robot's (``RobotGeometry``, the default one if None), for the contact scale (eq. I1)."""

    def __init__(self, config: TrackerConfig | None = None, geometry: RobotGeometry | None = None):
        self.config = config or TrackerConfig()
        self._filter = make_filter(self.config)
        self._logic = TrackLogic(self.config, self._filter, geometry)
        self._history = ReplayHistory(Track(), self.config.history_s, self._logic.apply)
        self.last_error: str | None = None  # the most recent estimator error caught, for the log
        n = round(self.config.horizon_s / self.config.path_dt)
        self._path_dts = np.arange(n + 1) * self.config.path_dt
        self.counters = TrackCounters()

    @property
    def status(self) -> str:
        return self._history.latest.status

    @property
    def innovation_bias(self) -> tuple[float, float]:
        """The fading mean of the whitened innovations after the newest event (manoeuvre.py, eq. M1)."""
        return self._history.latest.innovation_bias

    def update(
        self, stamp: float, z, R, arrival: float | None = None, corr_time_s: float = 0.0, corr_share: float = 0.0,
        observer=None,
    ) -> UpdateResult:  # fmt: skip
        """Apply a ground position ``z`` (2,) m with covariance ``R`` (2, 2) m^2, exposed at ``stamp``.

        ``corr_share`` of ``R`` is an error correlated over ``corr_time_s`` (``correlation``; 0: white).
        ``observer``: the robot's pose (x, y, heading) at ``stamp``, or None (``contact``, eq. I1).

        ``arrival`` (optional) is when it reached the estimator; only the naive mode uses it. Raises
        ValueError on a non-finite or badly shaped z or R, or an R that is not symmetric positive definite;
        the state is then unchanged.
        """
        stamp = check_stamp("stamp", stamp)
        z, R = check_measurement(z, R)
        arrival = _optional_stamp("arrival", arrival)
        observer = check_pose("observer", observer)
        placed = self._place(stamp, arrival)
        if placed is None:
            self.counters.too_old += 1
            return UpdateResult(False, None, "too_old")
        corr_time_s, corr_share = _correlation(corr_time_s, corr_share)
        result = self._add(placed, Measurement(placed, z, R, corr_time_s, corr_share, observer))
        self.counters.accepted += result.accepted
        self.counters.gated_out += result.reason == "gated_out"
        self.counters.manoeuvre_updates += result.reason == "updated" and self._history.latest.q_scale > 1.0
        self.counters.contact_predictions += self._history.latest.contact
        return result

    def miss(self, stamp: float, arrival: float | None = None, observer=None) -> None:
        """A frame exposed at ``stamp`` had no detection: the track coasts (and may be declared lost)."""
        stamp = check_stamp("stamp", stamp)
        arrival = _optional_stamp("arrival", arrival)
        observer = check_pose("observer", observer)
        self.counters.misses += 1
        placed = self._place(stamp, arrival)
        if placed is not None:
            self._add(placed, Miss(placed, observer))
            self.counters.contact_predictions += self._history.latest.contact

    def _add(self, stamp: float, event: Measurement | Miss) -> UpdateResult | None:
        """Apply ``event`` through the history; on an estimator error re-initiate and apply it to the new track.

        A measurement's outcome is then "reinitiated" (or "filter_error" if even the fresh track fails on it).
        """
        try:
            return self._history.add(stamp, event)[0]
        except ESTIMATOR_ERRORS as exc:
            self._reinitiate(exc)
        try:
            outcome, _ = self._history.add(stamp, event)
        except ESTIMATOR_ERRORS as exc:
            self._reinitiate(exc)
            outcome = None
        if not isinstance(event, Measurement):
            return None
        if outcome is None:
            return UpdateResult(False, None, "filter_error")
        return UpdateResult(outcome.accepted, None, "reinitiated")

    def _reinitiate(self, exc: Exception) -> None:
        """Count the error and drop the track and its history: the next event starts afresh."""
        self.counters.filter_errors += 1
        self.last_error = f"{type(exc).__name__}: {exc}"
        ever = self._history.latest.ever_tracked
        track = Track(status=LOST if ever else NONE, ever_tracked=ever)
        self._history = ReplayHistory(track, self.config.history_s, self._logic.apply)

    def _place(self, stamp: float, arrival: float | None) -> float | None:
        """The stamp an event is applied at, or None when it is too old to insert."""
        newest = self._history.newest_stamp
        if not self.config.delay_compensation:
            return max(t for t in (stamp, newest, arrival) if t is not None)
        if not self._history.accepts(stamp):
            return None
        self.counters.late_inserted += newest is not None and stamp < newest
        return stamp

    def estimate(self, now: float) -> TrackEstimate:
        """The state predicted to ``now`` and the path beyond it; the filter itself is not changed.

        A ``now`` before the newest applied event gives the estimate at that event (``stamp`` says so): the
        filter does not predict backwards.
        """
        now = check_stamp("now", now)
        try:
            return self._predicted_estimate(now)
        except ESTIMATOR_ERRORS as exc:
            self._reinitiate(exc)
            return self._empty_estimate(self._history.latest, now)

    def _predicted_estimate(self, now: float) -> TrackEstimate:
        track = self._history.latest
        if track.status == TENTATIVE:
            return _finite(self._tentative_estimate(track, now))
        if track.x is None:
            return self._empty_estimate(track, now)
        now = max(now, track.t)
        logic = self._logic
        C = track.C
        if now == track.t:
            x, P = track.x, track.P
        else:
            # the last event's contact scale holds until the next event says otherwise (eq. I1)
            dt, scale = now - track.t, logic.prediction_scale(track, track.contact)
            C = logic.reported_cov(track, dt, scale, track.contact)
            x, P = self._filter.predict(track.x, track.P, dt, track.q_scale if C is not None else scale)
        state, cov = self._filter.output(x, P)
        xy, std = self._filter.path(x, P, self._path_dts)
        if C is not None:  # contact_mode "covariance": the filter's state, the covariance of (I2)
            cov = self._filter.output(x, C)[1]
            std = self._filter.path(x, C, self._path_dts)[1]
        widen = logic.reported_scale(track)  # (W3): successive innovations agree, the model lags the motion
        if widen != 1.0:
            cov, std = cov * widen, std * math.sqrt(widen)
        # the filter has not seen the evidence yet, but a prediction this uncertain is no longer a track
        status = LOST if position_std(P) > self.config.max_pos_std else track.status
        return _finite(self._estimate(track, status, now, _wrapped(state), cov.copy(), xy, std))

    def _tentative_estimate(self, track: Track, now: float) -> TrackEstimate:
        """Before initialisation: the last point, standing still, uncertain by how far it could have moved."""
        stamp, z, R = track.candidates[-1]
        elapsed = max(now - stamp, 0.0)
        cov = np.diag([0.0, 0.0, np.pi**2, self.config.max_speed**2, self.config.init_turn_rate_std**2])
        cov[:MEAS_DIM, :MEAS_DIM] = R + (self.config.max_speed * elapsed) ** 2 * np.eye(MEAS_DIM)
        reach = self.config.max_speed * (elapsed + self._path_dts)
        std = np.sqrt(position_std(R) ** 2 + reach**2)
        state = np.array([z[0], z[1], 0.0, 0.0, 0.0])
        return self._estimate(track, TENTATIVE, now, state, cov, np.tile(z, (len(self._path_dts), 1)), std)

    def _empty_estimate(self, track: Track, now: float) -> TrackEstimate:
        n = len(self._path_dts)
        state, cov = np.full(STATE_DIM, np.nan), np.full((STATE_DIM, STATE_DIM), np.nan)
        xy, std = np.full((n, MEAS_DIM), np.nan), np.full(n, np.nan)
        return self._estimate(track, track.status, now, state, cov, xy, std)

    def _estimate(self, track, status, stamp, state, cov, xy, std) -> TrackEstimate:
        return TrackEstimate(
            status=status,
            stamp=stamp,
            state=state,
            cov=cov,
            nis=track.nis,
            last_measurement_stamp=track.last_measurement_stamp,
            path_t=stamp + self._path_dts,
            path_xy=xy,
            path_std=std,
            r_scale=self._logic.r_scale(track),
        )


def _finite(e: TrackEstimate) -> TrackEstimate:
    """``e`` if every number in it is finite (an overflow on extreme input gives inf), else ``FilterError``."""
    total = float(np.sum(e.state)) + float(np.sum(e.cov)) + float(np.sum(e.path_xy)) + float(np.sum(e.path_std))
    if not np.isfinite(total):
        raise FilterError("estimate is not finite")
    return e


def _optional_stamp(name: str, value) -> float | None:
    return None if value is None else check_stamp(name, value)


def _wrapped(state: np.ndarray) -> np.ndarray:
    out = np.array(state, dtype=float)
    out[HEADING] = wrap(out[HEADING])
    return out


def _correlation(time_s, share) -> tuple[float, float]:
    """The stated correlation, checked: a finite time >= 0 and a share in [0, 1] (else ValueError)."""
    time_s, share = float(time_s), float(share)
    if not (math.isfinite(time_s) and time_s >= 0.0 and 0.0 <= share <= 1.0):
        raise ValueError(f"correlation time {time_s} s and share {share} must be finite, >= 0 and a share <= 1")
    return time_s, share
