"""Interaction-aware process noise (contact.py, eq. I1): near the robot Q is scaled, far away nothing changes."""

import numpy as np
import pytest

from services.common.geometry import RobotGeometry
from services.estimator import ObjectTracker, TrackerConfig
from services.estimator.filters import CtrvEKF

R = np.diag([1e-4, 1e-4])
GEOMETRY = RobotGeometry()


def _run(cfg: TrackerConfig, observer, n: int = 30, dt: float = 0.1):
    """An object driving along +x at 10 cm/s from (1, 0), measured exactly; the robot at ``observer``, or at
    ``observer(x)`` for the object at x."""
    tracker = ObjectTracker(cfg)
    for k in range(n):
        x = 1.0 + 0.01 * k
        tracker.update(k * dt, [x, 0.0], R, observer=observer(x) if callable(observer) else observer)
    return tracker


def test_interaction_gap_covers_the_base_and_the_arm_and_not_beyond():
    g = GEOMETRY
    assert g.interaction_gap(0.0, 0.0, 0.0, [g.grasp_offset, 0.0]) < 0.0  # between the fingers
    assert g.interaction_gap(0.0, 0.0, 0.0, [-g.base_half[0], 0.0]) < 0.0  # against the back of the base
    assert g.interaction_gap(0.0, 0.0, 0.0, [2.0, 0.0]) > 1.0
    # the arm's envelope: just outside it the gap is the distance to it
    edge = g.mount_x + g.arm_envelope + g.object_radius
    assert g.interaction_gap(0.0, 0.0, 0.0, [edge + 0.1, 0.0]) == pytest.approx(0.1)
    # the pose turns the robot: the same point behind a robot facing -x is ahead of it
    assert g.interaction_gap(3.0, 0.0, np.pi, [3.0 - g.grasp_offset, 0.0]) < 0.0


def test_the_interaction_radius_bounds_the_gap_from_below():
    rng = np.random.default_rng(3)
    pts = rng.uniform(-1.5, 1.5, size=(4000, 2))
    gap = GEOMETRY.interaction_gap(0.2, -0.1, 0.7, pts)
    dist = np.hypot(pts[:, 0] - 0.2, pts[:, 1] + 0.1)
    assert np.all(gap >= dist - GEOMETRY.interaction_radius - 1e-12)
    assert np.min(gap - (dist - GEOMETRY.interaction_radius)) < 0.01  # and is tight (the arm's far edge)


def test_far_from_the_robot_nothing_changes_bit_for_bit():
    far = (-5.0, -5.0, 0.0)
    base = _run(TrackerConfig(contact_q=False), None).estimate(3.5)
    on = _run(TrackerConfig(contact_q=True), far)
    e = on.estimate(3.5)
    assert np.array_equal(e.state, base.state) and np.array_equal(e.cov, base.cov)
    assert np.array_equal(e.path_std, base.path_std) and on.counters.contact_predictions == 0
    # and without an observer pose (older payloads), on or not
    e = _run(TrackerConfig(contact_q=True), None).estimate(3.5)
    assert np.array_equal(e.cov, base.cov)


def _carried(x):
    return (x - GEOMETRY.grasp_offset, 0.0, 0.0)  # the robot carries the object between its fingers


def test_filter_mode_near_the_robot_the_prediction_uses_the_contact_scale():
    cfg = TrackerConfig(filter="ekf", contact_q=True, contact_q_scale=25.0, manoeuvre_q=False, contact_mode="filter")
    tracker = _run(cfg, _carried, n=20)
    # every prediction once the track has started (5 points spanning init_min_span_s 0.4 s)
    assert tracker.counters.contact_predictions == 15
    track = tracker._history.latest
    assert track.contact
    ekf = CtrvEKF(cfg.q_speed, cfg.q_turn_rate, velocity_spread_time_s=cfg.velocity_spread_time_s)
    _, P_scaled = ekf.predict(track.x, track.P, 0.4, 25.0)
    _, P_plain = ekf.predict(track.x, track.P, 0.4, 1.0)
    e = tracker.estimate(track.t + 0.4)
    assert np.allclose(e.cov, ekf.output(*ekf.predict(track.x, track.P, 0.4, 25.0))[1], rtol=1e-12, atol=0.0)
    # the scale is kappa_C times Q on top of the same Phi P Phi^T: the difference is 24 Q
    assert np.allclose(P_scaled - P_plain, 24.0 * ekf.Q(track.x, 0.4), rtol=1e-9, atol=1e-18)
    # the turn rate's variance grows by kappa_C q_w dt (its random walk, eq. 13), 25 times the free growth
    growth = e.cov[4, 4] - tracker.estimate(track.t).cov[4, 4]
    assert growth == pytest.approx(25.0 * cfg.q_turn_rate * 0.4, rel=1e-9)


def test_covariance_mode_keeps_the_filters_state_and_reports_the_gains_error_covariance():
    """(I2): the same state as without the law, bit for bit; C propagated with kappa_C Q, corrected with P's gain."""
    cfg = TrackerConfig(filter="ekf", contact_q=True, contact_q_scale=25.0, manoeuvre_q=False)
    assert cfg.contact_mode == "covariance"
    plain = _run(TrackerConfig(filter="ekf", manoeuvre_q=False, contact_q=False), _carried, n=20)
    tracker = _run(cfg, _carried, n=20)
    a, b = plain.estimate(2.3), tracker.estimate(2.3)
    assert np.array_equal(a.state, b.state) and np.array_equal(a.path_xy, b.path_xy) and a.status == b.status
    assert np.all(np.linalg.eigvalsh(b.cov - a.cov) > -1e-15) and b.cov[4, 4] > 1.5 * a.cov[4, 4]
    assert np.all(b.path_std >= a.path_std)
    # one more step by hand: the filter's P^-, C^- = Phi C Phi^T + kappa Q, then the Joseph form with P^-'s gain
    before = tracker._history.latest
    ekf = CtrvEKF(cfg.q_speed, cfg.q_turn_rate, velocity_spread_time_s=cfg.velocity_spread_time_s)
    dt, z = 0.1, np.array([1.2, 0.0])
    x_prior, P_prior = ekf.predict(before.x, before.P, dt)
    C_prior = ekf.propagated_cov(before.x, before.C, dt, 25.0)
    K = P_prior[:, :2] @ np.linalg.inv(P_prior[:2, :2] + R)
    I_KH = np.eye(5)
    I_KH[:, :2] -= K
    C = I_KH @ C_prior @ I_KH.T + K @ R @ K.T
    tracker.update(before.t + dt, z, R, observer=_carried(1.2))
    after = tracker._history.latest
    assert np.allclose(after.C, C, rtol=1e-10, atol=1e-16)
    assert np.array_equal(after.x, ekf.correct(x_prior, P_prior, z, R)[0])


def test_the_contact_scale_never_lowers_the_manoeuvre_scale():
    from services.estimator import contact

    assert contact.q_scale(50.0, True, 10.0) == 50.0
    assert contact.q_scale(3.0, True, 10.0) == 10.0
    assert contact.q_scale(3.0, False, 10.0) == 3.0
    assert contact.gap(GEOMETRY, None, (0.0, 0.0)) == float("inf")


def test_a_bad_observer_pose_is_refused_and_the_state_unchanged():
    tracker = _run(TrackerConfig(contact_q=True), None, n=10)
    before = tracker.estimate(1.0)
    for bad in ([0.0, 0.0], [0.0, float("nan"), 0.0], "pose"):
        with pytest.raises(ValueError, match="observer"):
            tracker.update(1.0, [1.1, 0.0], R, observer=bad)
        with pytest.raises(ValueError, match="observer"):
            tracker.miss(1.0, observer=bad)
    assert np.array_equal(tracker.estimate(1.0).cov, before.cov)


def test_the_node_hands_the_detections_robot_pose_to_the_tracker():
    from types import SimpleNamespace

    from messages import Detection
    from services.common.config import EstimatorSection
    from services.estimator.node import EstimatorStep

    sc = SimpleNamespace(estimator=EstimatorSection(contact_q=True), geometry=GEOMETRY)
    step = EstimatorStep(SimpleNamespace(scenario=sc, service="estimator"))
    pose = [1.0 - GEOMETRY.grasp_offset, 0.0, 0.0]
    for k in range(12):
        det = Detection(tick=k, stamp=0.1 * k, source="perception", found=k != 8, detector="blocks",
                        x=1.0 + 0.01 * k if k != 8 else None, y=0.0 if k != 8 else None,
                        cov=[1e-4, 0.0, 0.0, 1e-4] if k != 8 else None, robot_pose=pose)  # fmt: skip
        out = step(k, 0.1 * k, {"detection": [det]})["estimate"]
    assert out.status == "tracking" and out.counters["contact_predictions"] > 0


@pytest.mark.parametrize("name", ["ukf", "cv"])
def test_covariance_mode_runs_every_filter_and_leaves_its_state_alone(name):
    plain = _run(TrackerConfig(filter=name, contact_q=False), None, n=20).estimate(2.3)
    touched = _run(TrackerConfig(filter=name), _carried, n=20).estimate(2.3)
    assert np.array_equal(plain.state, touched.state) and np.array_equal(plain.path_xy, touched.path_xy)
    assert np.all(np.linalg.eigvalsh(touched.cov - plain.cov) > -1e-12) and np.trace(touched.cov) > np.trace(plain.cov)
