"""The active camera: centring, joint limits and speed, hold, pointing, and the search sweep."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.common.geometry import RobotGeometry
from services.perception.active_camera import ActiveCamera, ActiveCameraConfig
from services.perception.camera_model import camera_pose
from services.perception.ground import project_point

GEOMETRY = RobotGeometry()
DT = 0.05
ROBOT = (0.0, 0.0, 0.0)


def _pixel(k, pan, tilt, point):
    """The object's pixel in the camera at (pan, tilt), None when it is not on the image."""
    pose = camera_pose(ROBOT, pan, tilt, GEOMETRY)
    u, v, in_front = project_point(point, k, pose.position, pose.R)
    return (u, v) if in_front and k.contains(u, v) else None


def _assert_feasible(target, pan, tilt, dt=DT):
    g = GEOMETRY
    step = g.pan_tilt_speed * dt + 1e-12
    assert abs(target.pan - pan) <= step and abs(target.tilt - tilt) <= step
    assert -g.pan_limit <= target.pan <= g.pan_limit
    assert g.tilt_min <= target.tilt <= g.tilt_max


def test_tracking_centres_the_object(k160):
    camera = ActiveCamera(k160, GEOMETRY)
    point = np.array([1.2, 0.45, 0.03])  # ahead-left, below the horizon
    pan, tilt = 0.0, -0.2
    for _ in range(30):
        target = camera.update(_pixel(k160, pan, tilt, point), pan, tilt, DT)
        assert target.mode == "track"
        _assert_feasible(target, pan, tilt)
        pan, tilt = target.pan, target.tilt
    u, v = _pixel(k160, pan, tilt, point)
    assert math.hypot(u - k160.cx, v - k160.cy) < 0.5


def test_targets_respect_limits_and_speed(k160):
    camera = ActiveCamera(k160, GEOMETRY)
    rng = np.random.default_rng(0)
    for _ in range(500):
        pan = rng.uniform(-GEOMETRY.pan_limit, GEOMETRY.pan_limit)
        tilt = rng.uniform(GEOMETRY.tilt_min, GEOMETRY.tilt_max)
        dt = rng.uniform(0.0, 0.2)
        pixel = None if rng.random() < 0.3 else tuple(rng.uniform([-50, -50], [210, 170]))
        _assert_feasible(camera.update(pixel, pan, tilt, dt), pan, tilt, dt)


def test_pan_does_not_swing_through_zero_to_reach_behind(k160):
    camera = ActiveCamera(k160, GEOMETRY)
    pan = math.radians(165.0)
    point = np.array([-1.5, -0.05, 0.03])  # azimuth ~ -178 deg: just past the +170 deg end stop
    target = camera.update(_pixel(k160, pan, -0.3, point), pan, -0.3, 1.0)
    assert target.pan == pytest.approx(GEOMETRY.pan_limit)  # pressed against the near end stop


def test_lost_holds_then_sweeps_towards_the_last_side_and_bounces(k160):
    config = ActiveCameraConfig(hold_frames=3)
    camera = ActiveCamera(k160, GEOMETRY, config)
    pan, tilt = 0.3, -0.1
    camera.update((k160.cx - 20.0, k160.cy), pan, tilt, DT)  # last seen drifting left (u < cx)
    modes, pans = [], []
    for _ in range(200):
        target = camera.update(None, pan, tilt, DT)
        _assert_feasible(target, pan, tilt)
        modes.append(target.mode)
        pan, tilt = target.pan, target.tilt
        pans.append(pan)
    assert modes[:3] == ["hold"] * 3 and set(modes[3:]) == {"search"}
    assert tilt == pytest.approx(config.search_tilt)
    pans = np.array(pans)
    assert pans[4] > pans[3]  # first towards the left, where it was last seen
    assert pans.max() >= GEOMETRY.pan_limit - config.limit_tolerance  # to the left end stop ...
    assert pans.min() <= -GEOMETRY.pan_limit + config.limit_tolerance  # ... and across to the right one
    assert camera.misses == 200


def test_lost_with_a_prediction_points_there(k160):
    camera = ActiveCamera(k160, GEOMETRY, ActiveCameraConfig(hold_frames=1))
    point = np.array([0.3, -1.4, 0.03])  # to the right, out of view
    pan, tilt = 0.0, -0.3
    camera.update((k160.cx, k160.cy), pan, tilt, DT)  # seen once (a prediction comes from a track)
    aim = camera.aim_at(point, ROBOT)
    modes = []
    for _ in range(40):
        target = camera.update(None, pan, tilt, DT, aim=aim)
        modes.append(target.mode)
        pan, tilt = target.pan, target.tilt
    assert modes[0] == "hold" and modes[-1] == "point"
    u, v = _pixel(k160, pan, tilt, point)
    assert math.hypot(u - k160.cx, v - k160.cy) < 1e-6


def test_a_sweep_after_pointing_goes_on_the_way_the_head_was_turning(k160):
    """Seed 1211: the object passed the +170 deg stop, so the prediction was reached the long way, down through
    0; when the prediction ended the sweep must not turn back up to the stop it came from."""
    camera = ActiveCamera(k160, GEOMETRY, ActiveCameraConfig(hold_frames=1))
    pan, tilt = GEOMETRY.pan_limit, -0.8
    camera.update((k160.cx - 40.0, k160.cy), pan, tilt, DT)  # last seen drifting left, at the left stop
    aim = (math.radians(-120.0), -0.8)  # the track coasting on, behind the stop: reached through 0
    for _ in range(10):
        target = camera.update(None, pan, tilt, DT, aim=aim)
        pan, tilt = target.pan, target.tilt
    assert target.mode == "point" and pan < GEOMETRY.pan_limit - 0.5
    pans = []
    for _ in range(10):  # the prediction is gone (the track lost): sweep
        target = camera.update(None, pan, tilt, DT)
        assert target.mode == "search"
        pans.append(target.pan)
        pan, tilt = target.pan, target.tilt
    assert np.all(np.diff(pans) < 0.0)  # on down, towards the object, not back to the stop


def test_before_the_first_detection_the_search_starts_at_once(k160):
    """There is no bad frame to wait out before anything has been seen: the first miss already sweeps."""
    camera = ActiveCamera(k160, GEOMETRY)
    target = camera.update(None, 0.0, 0.0, DT)
    assert target.mode == "search" and target.pan == pytest.approx(GEOMETRY.pan_tilt_speed * DT)


@pytest.mark.parametrize(("base_turn", "holds"), [(1.33, True), (0.0, False), (-1.33, False)])
def test_at_a_pan_limit_the_head_holds_while_the_base_carries_it_on(k160, base_turn, holds):
    camera = ActiveCamera(k160, GEOMETRY)
    pan, tilt, pans = 0.0, 0.0, []
    for _ in range(60):  # 3 s: the pan reaches its left stop after 1.5 s
        target = camera.update(None, pan, tilt, DT, base_turn=base_turn)
        pan, tilt = target.pan, target.tilt
        pans.append(pan)
    assert max(pans) == pytest.approx(GEOMETRY.pan_limit, abs=0.1)
    assert (pans[-1] == pytest.approx(GEOMETRY.pan_limit, abs=0.1)) == holds  # else on its way back across


def _covered_at(k, config: ActiveCameraConfig, base_turn: float) -> float | None:
    """Seconds into a search until the camera's direction in the world has swept every bearing, the base
    turning at ``base_turn`` the sweep's way (the planner's search turn)."""
    camera, half_fov = ActiveCamera(k, GEOMETRY, config), math.atan((k.width / 2) / k.fx)
    pan = tilt = heading = 0.0
    seen = np.zeros(3600, dtype=bool)  # tenths of a degree
    for i in range(200):
        edges = np.degrees(heading + pan + np.linspace(-half_fov, half_fov, 2000))
        seen[np.round(edges * 10).astype(int) % 3600] = True
        if seen.all():
            return i * DT
        target = camera.update(None, pan, tilt, DT, base_turn=base_turn)
        pan, tilt, heading = target.pan, target.tilt, heading + base_turn * DT
    return None


def test_the_search_has_looked_everywhere_sooner_at_full_speed_holding_at_the_limit(k160):
    """At the joints' full 2 rad/s the pan reaches its stop before the circle is covered; held there, the base
    turns the camera on over the rest (1.55 s), where the old 1.5 rad/s sweep that turned back took 1.8 s."""
    turn = 0.2 / 0.15  # the paper's robot turning on the spot at its wheels' full speed, rad/s
    new = _covered_at(k160, ActiveCameraConfig(), turn)
    old = _covered_at(k160, ActiveCameraConfig(sweep_speed=1.5, hold_turn=math.inf), turn)
    turning_back = _covered_at(k160, ActiveCameraConfig(hold_turn=math.inf), turn)
    assert new is not None and new <= 1.6
    assert old is not None and old >= new + 0.2
    assert turning_back is None or turning_back > 3.0  # a full-speed sweep that turned back would leave a gap


def test_point_at_is_speed_limited_and_exact(k160):
    camera = ActiveCamera(k160, GEOMETRY)
    point = np.array([-0.8, 0.9, 0.03])
    pan, tilt = 0.0, 0.0
    for _ in range(60):
        target = camera.point_at(point, ROBOT, pan, tilt, DT)
        _assert_feasible(target, pan, tilt)
        pan, tilt = target.pan, target.tilt
    u, v = _pixel(k160, pan, tilt, point)
    assert (u, v) == pytest.approx((k160.cx, k160.cy), abs=1e-6)


def test_bad_dt_is_refused(k160):
    with pytest.raises(ValueError, match="dt"):
        ActiveCamera(k160).update(None, 0.0, 0.0, -0.1)
