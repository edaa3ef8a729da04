"""ObjectTracker: track life, gating, delays and out-of-order measurements, bad input."""

import numpy as np
import pytest

from deploy.evaluation import synthetic_tracks as synthetic
from services.estimator import ObjectTracker, TrackerConfig

GRID = 0.01
SIGMA = 0.01
R = SIGMA**2 * np.eye(2)
LEGS = [(6.0, 0.16, 0.0), (6.0, 0.16, np.radians(-10.0)), (20.0, 0.16, np.radians(8.0))]


def object_run(seed=0, duration=20.0, rate=10.0, legs=LEGS, pose0=(0.0, 0.0, 0.5)):
    """Stamps, noisy measurements and the truth (on the 10 ms grid) of an object at 16 cm/s."""
    rng = np.random.default_rng(seed)
    truth = synthetic.leg_truth(pose0, legs, duration + 2.0, GRID)
    ticks = np.arange(0, round(duration / GRID), round(1 / rate / GRID))
    return ticks * GRID, synthetic.measure(rng, truth[ticks], SIGMA), truth


def truth_at(truth, t):
    return truth[round(t / GRID)]


def fed(stamps, z, cfg=None):
    tracker = ObjectTracker(cfg or TrackerConfig())
    for t, zk in zip(stamps, z):
        tracker.update(t, zk, R)
    return tracker


def test_track_life_from_none_to_tracking():
    stamps, z, _ = object_run()
    tracker = ObjectTracker()
    e = tracker.estimate(0.0)
    assert tracker.status == "none" and e.status == "none" and np.isnan(e.state).all()
    reasons = [tracker.update(t, zk, R).reason for t, zk in zip(stamps[:6], z[:6])]
    # three points are enough, but they must span init_min_span_s = 0.4 s: the fifth (t = 0.4) starts it
    assert reasons == ["tentative"] * 4 + ["initialised", "updated"]
    e = tracker.estimate(stamps[5])
    assert e.status == "tracking"
    assert e.state[3] == pytest.approx(0.16, abs=0.04)
    assert e.state[2] == pytest.approx(0.5, abs=0.25)
    assert e.state[4] == 0.0 or abs(e.state[4]) < 0.3  # starts at 0 with a wide prior
    assert np.sqrt(e.cov[2, 2]) < 0.4  # heading std from a 0.4 s, 6 cm baseline


def test_tentative_estimate_stands_at_the_last_point():
    tracker = ObjectTracker()
    tracker.update(1.0, [0.2, 0.3], R)
    e = tracker.estimate(1.5)
    assert e.status == "tentative"
    np.testing.assert_allclose(e.state[:2], [0.2, 0.3])
    np.testing.assert_allclose(e.path_xy, np.tile([0.2, 0.3], (len(e.path_t), 1)))
    assert e.path_std[0] == pytest.approx(np.hypot(SIGMA, 0.5 * tracker.config.max_speed))


def test_estimate_predicts_to_now_and_the_path_covers_the_horizon():
    stamps, z, truth = object_run(duration=16.0)
    tracker = fed(stamps, z)
    now = stamps[-1] + 0.35  # between frames: the state is predicted, not the last measurement's
    e = tracker.estimate(now)
    assert e.stamp == now and e.last_measurement_stamp == stamps[-1]
    assert np.linalg.norm(e.state[:2] - truth_at(truth, now)[:2]) < 0.01
    assert len(e.path_t) == 121 and e.path_t[0] == now and e.path_t[-1] == pytest.approx(now + 12.0)
    np.testing.assert_allclose(np.diff(e.path_t), 0.1)
    np.testing.assert_allclose(e.path_xy[0], e.state[:2])
    assert np.linalg.norm(e.path_xy[10] - truth_at(truth, now + 1.0)[:2]) < 0.03
    assert np.all(np.diff(e.path_std) > 0)
    assert e.cov.shape == (5, 5) and e.state.shape == (5,)
    assert -np.pi <= e.state[2] < np.pi


def test_estimate_does_not_change_the_filter():
    stamps, z, _ = object_run(duration=8.0)
    quiet, busy = ObjectTracker(), ObjectTracker()
    for t, zk in zip(stamps, z):
        quiet.update(t, zk, R)
        busy.update(t, zk, R)
        busy.estimate(t + 3.0)
        busy.estimate(t + 0.05)
    a, b = quiet.estimate(stamps[-1]), busy.estimate(stamps[-1])
    np.testing.assert_array_equal(a.state, b.state)
    np.testing.assert_array_equal(a.cov, b.cov)


def interleave_misses(stamps, z, every=7):
    """Events (stamp, z or None for a frame without a detection)."""
    return [(t, None if k % every == 3 else zk) for k, (t, zk) in enumerate(zip(stamps, z))]


def feed_events(tracker, events):
    for t, zk in events:
        if zk is None:
            tracker.miss(t)
        else:
            tracker.update(t, zk, R)


@pytest.mark.parametrize("filter_name", ["ekf", "ukf", "cv", "imm"])
def test_out_of_order_sequence_gives_the_sorted_result(filter_name):
    stamps, z, _ = object_run(duration=10.0, rate=20.0)
    events = interleave_misses(stamps, z)
    rng = np.random.default_rng(5)
    # each event arrives up to 0.9 s late, in arrival order: plenty of reordering, all inside history_s = 2 s
    arrival = np.array([t for t, _ in events]) + rng.uniform(0.0, 0.9, len(events))
    order = np.argsort(arrival)
    assert np.any(np.diff(order) < 0)
    shuffled = [events[i] for i in order]
    cfg = TrackerConfig(filter=filter_name)
    in_order, out_of_order = ObjectTracker(cfg), ObjectTracker(cfg)
    feed_events(in_order, events)
    feed_events(out_of_order, shuffled)
    assert out_of_order.counters.late_inserted > 50 and in_order.counters.late_inserted == 0
    a, b = in_order.estimate(10.5), out_of_order.estimate(10.5)
    assert a.status == b.status and a.status in ("tracking", "coasting")
    np.testing.assert_allclose(b.state, a.state, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.cov, a.cov, rtol=0, atol=1e-9)
    assert (a.nis, a.last_measurement_stamp) == pytest.approx((b.nis, b.last_measurement_stamp), abs=1e-9)


def test_late_measurement_is_not_applied_as_fresh():
    """One measurement 0.3 s late: inserted at its stamp it changes nothing; taken as fresh it drags the
    estimate back along the path."""
    stamps, z, _ = object_run(duration=8.0)
    order = [*range(70), 71, 72, 73, 70]  # z[70] (t = 7.0) arrives after t = 7.3
    results = {}
    for comp in (True, False):
        tracker = ObjectTracker(TrackerConfig(delay_compensation=comp))
        for k in order:
            tracker.update(stamps[k], z[k], R)
        results[comp] = tracker.estimate(stamps[73]).state
    reference = fed(stamps[:74], z[:74]).estimate(stamps[73]).state
    np.testing.assert_allclose(results[True], reference, atol=1e-9)
    assert np.linalg.norm(results[False][:2] - reference[:2]) > 0.004


@pytest.mark.parametrize("rate", [10.0, 20.0])
def test_constant_delay_compensated_at_the_current_time(rate):
    """Every measurement arrives 200 ms after its exposure; the estimate is asked for at the current tick."""
    stamps, z, truth = object_run(duration=20.0, rate=rate)
    lag = round(0.2 * rate)
    errors = {}
    for comp in (True, False):
        tracker = ObjectTracker(TrackerConfig(delay_compensation=comp))
        err = []
        for k in range(lag, len(stamps)):
            now = stamps[k]
            tracker.update(stamps[k - lag], z[k - lag], R, arrival=now)
            if now > 3.0:
                err.append(tracker.estimate(now).state[:2] - truth_at(truth, now)[:2])
        errors[comp] = np.sqrt(np.mean(np.sum(np.square(err), axis=1)))
    assert errors[True] < 0.012
    # taken as fresh, every measurement is 0.2 s * 16 cm/s = 3.2 cm behind the object
    assert errors[False] > 0.025


def test_measurement_older_than_the_history_is_refused():
    stamps, z, _ = object_run(duration=6.0)
    tracker = fed(stamps, z)
    before = tracker.estimate(6.0)
    result = tracker.update(stamps[-1] - 2.5, z[-25], R)
    assert result == (False, None, "too_old") and tracker.counters.too_old == 1
    after = tracker.estimate(6.0)
    np.testing.assert_array_equal(before.state, after.state)


def test_outliers_are_gated_out():
    stamps, z, truth = object_run(duration=20.0)
    bad = [60, 95, 130, 131, 170]
    spoiled = z.copy()
    spoiled[bad] += [0.4, -0.3]
    cfg = TrackerConfig()
    tracker, results = ObjectTracker(cfg), {}
    for k, (t, zk) in enumerate(zip(stamps, spoiled)):
        results[k] = tracker.update(t, zk, R)
    for k in bad:
        assert not results[k].accepted and results[k].reason == "gated_out"
        assert results[k].nis > 10 * cfg.gate_threshold
    gated = [k for k, r in results.items() if r.reason == "gated_out"]
    # a 0.999 gate also refuses the odd good measurement (here one, 3 s after a turn-rate change)
    assert set(bad) <= set(gated) and len(gated) <= len(bad) + 1
    assert tracker.counters.gated_out == len(gated)
    assert tracker.counters.accepted == len(stamps) - len(gated)
    e = tracker.estimate(stamps[-1])
    clean = fed(stamps, z).estimate(stamps[-1])
    assert e.status == "tracking"
    assert np.linalg.norm(e.state[:2] - truth_at(truth, stamps[-1])[:2]) < 0.015
    assert np.linalg.norm(e.path_xy[10] - clean.path_xy[10]) < 0.01


def test_sudden_manoeuvre_does_not_lose_the_track():
    """Speed and turn rate jump at once (0.16 -> 0.05 m/s, 0 -> 11 deg/s): the gate briefly refuses the
    measurements, P widens, and the track follows again without being lost."""
    legs = [(5.0, 0.16, 0.0), (5.0, 0.05, 0.2), (5.0, 0.25, -0.2), (10.0, 0.16, 0.0)]
    stamps, z, truth = object_run(duration=20.0, legs=legs)
    tracker = ObjectTracker()
    statuses = []
    for t, zk in zip(stamps, z):
        tracker.update(t, zk, R)
        statuses.append(tracker.status)
    assert "lost" not in statuses and statuses[-1] == "tracking"
    assert tracker.counters.gated_out < 10
    assert np.linalg.norm(tracker.estimate(stamps[-1]).state[:2] - truth_at(truth, stamps[-1])[:2]) < 0.01


def test_track_is_lost_after_max_misses_and_reacquired():
    stamps, z, truth = object_run(duration=20.0)
    cfg = TrackerConfig(max_misses=5)
    tracker = fed(stamps[:50], z[:50], cfg)
    for k in range(50, 55):
        tracker.miss(stamps[k])
        assert tracker.status == "coasting"
    e = tracker.estimate(stamps[54])
    assert e.status == "coasting" and np.linalg.norm(e.state[:2] - truth_at(truth, stamps[54])[:2]) < 0.02
    tracker.miss(stamps[55])
    assert tracker.status == "lost" and tracker.counters.misses == 6
    e = tracker.estimate(stamps[56])
    assert e.status == "lost" and np.isnan(e.state).all() and np.isnan(e.path_xy).all()
    # seen again a second later
    reasons = [tracker.update(t, zk, R).reason for t, zk in zip(stamps[65:75], z[65:75])]
    assert reasons[:5] == ["tentative"] * 4 + ["initialised"] and tracker.status == "tracking"
    e = tracker.estimate(stamps[74])
    assert np.linalg.norm(e.state[:2] - truth_at(truth, stamps[74])[:2]) < 0.015


def test_track_is_lost_when_its_position_becomes_too_uncertain():
    stamps, z, _ = object_run(duration=10.0)
    cfg = TrackerConfig(max_misses=10_000, max_pos_std=0.05)
    tracker = fed(stamps[:50], z[:50], cfg)
    assert tracker.estimate(stamps[49] + 60.0).status == "lost"  # reported so without touching the filter
    assert tracker.status == "tracking"
    t, stds = stamps[49], []
    while tracker.status != "lost":
        stds.append(np.sqrt(np.linalg.eigvalsh(tracker.estimate(t).cov[:2, :2]).max()))
        t += 0.1
        tracker.miss(t)
    assert tracker.counters.misses < 100  # the uncertainty, not the miss count, ended it
    assert stds[0] < 0.01 and 0.04 < stds[-1] <= 0.05
    assert np.isnan(tracker.estimate(t).state).all()


def test_a_point_out_of_reach_restarts_the_tentative_track():
    tracker = ObjectTracker()
    assert tracker.update(0.0, [0.0, 0.0], R).reason == "tentative"
    assert tracker.update(0.1, [2.0, 2.0], R).reason == "tentative_reset"  # 28 m/s: not the same object
    assert tracker.update(0.2, [2.01, 2.0], R).reason == "tentative"
    np.testing.assert_allclose(tracker.estimate(0.2).state[:2], [2.01, 2.0])


def test_constant_velocity_baseline_predicts_a_straight_line():
    stamps, z, _ = object_run(duration=12.0)
    e = fed(stamps, z, TrackerConfig(filter="cv")).estimate(stamps[-1])
    d = e.path_xy - e.path_xy[0]
    cross = d[:, 0] * d[-1, 1] - d[:, 1] * d[-1, 0]
    np.testing.assert_allclose(cross, 0.0, atol=1e-12)
    assert e.state[4] == 0.0


BAD_INPUTS = [
    ("z", dict(z=[np.nan, 0.0])),
    ("z", dict(z=[0.0, np.inf])),
    ("z", dict(z=[0.0, 0.0, 0.0])),
    ("z", dict(z="here")),
    ("R", dict(R=np.array([[np.nan, 0.0], [0.0, 1e-4]]))),
    ("R", dict(R=np.array([[1e-4, 0.0], [0.0, np.inf]]))),
    ("R", dict(R=np.eye(3))),
    ("R", dict(R=np.array([[1e-4, 2e-4], [2e-4, 1e-4]]))),  # indefinite
    ("R", dict(R=np.array([[1e-4, 1e-5], [0.0, 1e-4]]))),  # not symmetric
    ("R", dict(R=np.zeros((2, 2)))),
    ("stamp", dict(stamp=np.nan)),
    ("stamp", dict(stamp=np.inf)),
    ("arrival", dict(arrival=np.nan)),
]


@pytest.mark.parametrize(("field", "bad"), BAD_INPUTS, ids=[f"{f}-{i}" for i, (f, _) in enumerate(BAD_INPUTS)])
def test_bad_measurement_is_refused_and_the_state_stays(field, bad):
    stamps, z, _ = object_run(duration=5.0)
    tracker = fed(stamps, z)
    before, counters = tracker.estimate(5.0), dict(vars(tracker.counters))
    args = {"stamp": 5.0, "z": z[-1], "R": R, "arrival": None, **bad}
    with pytest.raises(ValueError, match=field):
        tracker.update(**args)
    after = tracker.estimate(5.0)
    np.testing.assert_array_equal(after.state, before.state)
    np.testing.assert_array_equal(after.cov, before.cov)
    assert vars(tracker.counters) == counters
    assert tracker.update(5.0, z[-1], R).accepted  # and it carries on


def test_bad_miss_stamp_is_refused():
    tracker = ObjectTracker()
    with pytest.raises(ValueError, match="stamp"):
        tracker.miss(float("nan"))
    assert tracker.counters.misses == 0


def test_caller_buffers_are_copied():
    tracker = ObjectTracker()
    z, cov = np.array([0.0, 0.0]), R.copy()
    tracker.update(0.0, z, cov)
    z[:] = 5.0
    cov[:] = 7.0
    e = tracker.estimate(0.0)
    np.testing.assert_allclose(e.state[:2], [0.0, 0.0])
    e.cov[:] = 0.0
    assert tracker.estimate(0.0).cov[0, 0] > 0.0
