"""No estimator call raises on valid input: the covariance guard, error recovery, and a property-based fuzz."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from deploy.evaluation import synthetic_tracks as synthetic
from services.estimator import ObjectTracker, TrackerConfig
from services.estimator.covariance import FilterError, guarded, is_spd
from services.estimator.tracker import TrackCounters
from services.estimator.validation import check_measurement


def test_guard_repairs_a_rounded_indefinite_covariance_and_refuses_a_non_finite_one():
    rng = np.random.default_rng(0)
    V, _ = np.linalg.qr(rng.normal(size=(5, 5)))
    P = (V * np.array([-1e-9, 1e-6, 1e-4, 1e-2, 1.0])) @ V.T  # one eigenvalue rounded below zero
    assert not is_spd(P)
    x, Q = guarded(np.zeros(5), P)
    assert is_spd(Q) and np.array_equal(Q, Q.T)
    assert np.abs(Q - P).max() < 1e-8  # moved by the size of the defect, no more
    good = np.diag([1e-4, 1e-4, 1e-2, 1e-3, 1e-2])
    assert guarded(x, good)[1] is good  # an SPD covariance passes untouched
    for bad_x, bad_P in ((np.full(5, np.nan), good), (x, np.full((5, 5), np.inf))):
        with pytest.raises(FilterError):
            guarded(bad_x, bad_P)


def test_ukf_survives_the_ill_conditioned_start_that_broke_its_correction():
    """The issue's crash, 10 Hz and 3 cm noise (bench trajectory, seed 88): the track starts at a near-zero speed
    and filterpy's P - K S K^T correction went indefinite (min eigenvalue -3e-3) at t = 1.8 s; every later call
    raised LinAlgError. It runs to the end now, without even needing the error recovery."""
    rng = np.random.default_rng(88)
    legs = synthetic.random_legs(rng, 62.0, 0.16, np.radians(12.0))
    pose0 = [rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-np.pi, np.pi)]
    truth = synthetic.leg_truth(pose0, legs, 62.0, 0.01)
    ticks = np.arange(0, 3000, 10)
    z = synthetic.measure(rng, truth[ticks], 0.03)
    tracker = ObjectTracker(TrackerConfig(filter="ukf"))
    for i, zk in zip(ticks, z):
        tracker.update(i * 0.01, zk, 0.03**2 * np.eye(2))
        e = tracker.estimate(i * 0.01)
        if e.status in ("tracking", "coasting"):
            assert np.linalg.eigvalsh(e.cov).min() > 0
    assert tracker.counters.filter_errors == 0
    assert tracker.status in ("tracking", "coasting")


@pytest.mark.parametrize("where", ["predict", "correct"])
def test_a_filter_error_is_counted_and_the_track_re_initiated(where):
    tracker = ObjectTracker(TrackerConfig(init_min_points=2, init_min_span_s=0.1))
    R = 1e-4 * np.eye(2)
    for k in range(4):
        tracker.update(0.1 * k, [0.016 * k, 0.0], R)
    assert tracker.status == "tracking"

    def broken(*args):
        raise np.linalg.LinAlgError("injected")

    setattr(tracker._filter, where, broken)
    result = tracker.update(0.4, [0.064, 0.0], R)
    assert result.reason == "reinitiated" and result.accepted  # the measurement starts a new tentative track
    assert tracker.status == "tentative" and tracker.counters.filter_errors == 1
    assert "injected" in tracker.last_error


def test_an_estimate_whose_prediction_fails_reports_lost_instead_of_raising():
    tracker = ObjectTracker(TrackerConfig(init_min_points=2, init_min_span_s=0.1))
    for k in range(4):
        tracker.update(0.1 * k, [0.016 * k, 0.0], 1e-4 * np.eye(2))
    tracker._filter.predict = lambda *a: (_ for _ in ()).throw(FloatingPointError("injected"))
    e = tracker.estimate(1.0)
    assert e.status == "lost" and np.isnan(e.state).all()
    assert tracker.counters.filter_errors == 1


# ----------------------------------------------------------------------------------------------- the fuzz ------

_DT = st.one_of(st.just(0.0), st.floats(1e-9, 1e-3), st.floats(0.02, 0.3), st.floats(1.0, 100.0), st.floats(1e3, 1e7))
_COORD = st.one_of(st.floats(-0.5, 0.5), st.floats(-1e3, 1e3), st.floats(-1e12, 1e12), st.just(0.0))
_SIGMA = st.one_of(st.floats(1e-4, 0.1), st.floats(1e-12, 1e-6), st.floats(1.0, 1e6))
_CORR = st.one_of(st.just(0.0), st.floats(-0.999999, 0.999999))
_EVENT = st.tuples(
    st.sampled_from(["update", "update", "update", "miss", "late", "estimate"]),
    _DT,
    st.tuples(_COORD, _COORD),
    st.tuples(_SIGMA, _SIGMA, _CORR),
)


def _covariance(sx: float, sy: float, rho: float) -> np.ndarray:
    return np.array([[sx * sx, rho * sx * sy], [rho * sx * sy, sy * sy]])


def _drive(filter_name: str, compensation: bool, near: bool, events, pushed: bool = False) -> TrackCounters:
    cfg = TrackerConfig(filter=filter_name, delay_compensation=compensation, init_min_points=2, init_min_span_s=0.0)
    tracker = ObjectTracker(cfg)
    t, z_prev = 0.0, np.zeros(2)
    for kind, dt, (zx, zy), (sx, sy, rho) in events:
        t += dt
        R = _covariance(sx, sy, rho)
        # "near": small steps from the last point, so the track gets going and the filters run on the rest
        z = z_prev + 1e-3 * np.array([zx, zy]) if near else np.array([zx, zy])
        try:
            check_measurement(z, R)
        except ValueError:
            continue  # an R that rounds to singular is refused at the door (tested elsewhere), not a filter case
        # "pushed": the robot holds the last point between its fingers, so the contact law (I1-I2) runs too
        robot = (z_prev[0] - 0.47, z_prev[1], 0.0) if pushed else None
        if kind == "update":
            tracker.update(t, z, R, arrival=t, observer=robot)
            z_prev = z
        elif kind == "late":
            tracker.update(t - min(dt, 1.5), z, R, arrival=t, observer=robot)
        elif kind == "miss":
            tracker.miss(t, arrival=t, observer=robot)
        e = tracker.estimate(t)
        assert e.status in ("none", "tentative", "tracking", "coasting", "lost")
        if e.status in ("tracking", "coasting"):
            assert np.isfinite(e.state).all() and np.isfinite(e.cov).all() and np.isfinite(e.path_std).all()
            np.testing.assert_array_equal(e.cov, e.cov.T)
    return tracker.counters


@pytest.mark.parametrize("filter_name", ["ekf", "ukf", "cv", "imm"])
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    compensation=st.booleans(), near=st.booleans(), pushed=st.booleans(),
    events=st.lists(_EVENT, min_size=1, max_size=40),
)  # fmt: skip
def test_no_call_raises_on_random_and_degenerate_sequences(filter_name, compensation, near, pushed, events):
    with np.errstate(all="ignore"):  # overflow to inf is expected on 1e12 inputs; it is caught, not raised
        _drive(filter_name, compensation, near, events, pushed)


def test_the_node_survives_a_tracker_that_raises_and_reports_its_counters():
    from types import SimpleNamespace

    from messages import Detection
    from services.common.config import EstimatorSection
    from services.common.geometry import RobotGeometry
    from services.estimator.node import EstimatorStep

    sc = SimpleNamespace(estimator=EstimatorSection(), geometry=RobotGeometry())
    step = EstimatorStep(SimpleNamespace(scenario=sc, service="estimator"))

    def frame(k, x):
        return Detection(tick=k, stamp=0.1 * k, source="perception", found=True, detector="blocks", x=x, y=0.0,
                         cov=[1e-4, 0.0, 0.0, 1e-4])  # fmt: skip

    for k in range(6):
        out = step(k, 0.1 * k, {"detection": [frame(k, 0.016 * k)]})["estimate"]
    assert out.status == "tracking" and out.counters["node_errors"] == 0
    step.tracker.estimate = lambda now: 1 / 0  # a bug in the tracker, not a numerical case it handles
    out = step(6, 0.6, {"detection": [frame(6, 0.096)]})["estimate"]
    assert out.status == "lost" and out.state == [] and out.counters["node_errors"] == 1
    assert out.counters["accepted"] == 7  # the replaced tracker's counts are kept
    out = step(7, 0.7, {"detection": [frame(7, 0.112)]})["estimate"]
    assert out.status == "tentative"  # started afresh
