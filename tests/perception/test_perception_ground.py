"""The ground-plane map: conventions, round trips with the projection (ours and the world's), Jacobian, covariance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.common.geometry import RobotGeometry
from services.perception.camera_model import camera_pose, pan_tilt_towards
from services.perception.ground import ground_covariance, pixel_ray, pixel_to_ground, project_point

GEOMETRY = RobotGeometry()
OBJECT_CENTRE_Z = GEOMETRY.object_size / 2.0


def test_camera_pose_conventions():
    g = GEOMETRY
    ahead = camera_pose((0.0, 0.0, 0.0), 0.0, 0.0, g)
    np.testing.assert_allclose(ahead.R[:, 2], [1, 0, 0], atol=1e-12)  # optical axis: robot forward
    np.testing.assert_allclose(ahead.R[:, 0], [0, -1, 0], atol=1e-12)  # image right: robot right
    np.testing.assert_allclose(ahead.R[:, 1], [0, 0, -1], atol=1e-12)  # image down: down
    np.testing.assert_allclose(ahead.position, [g.mast_x + g.camera_forward, 0, g.camera_height], atol=1e-12)
    np.testing.assert_allclose(camera_pose((0, 0, 0), math.pi / 2, 0.0, g).R[:, 2], [0, 1, 0], atol=1e-12)  # left
    assert camera_pose((0, 0, 0), 0.0, -0.3, g).R[2, 2] < 0  # negative tilt looks down
    turned = camera_pose((1.0, 2.0, math.pi / 2), 0.0, 0.0, g)
    np.testing.assert_allclose(turned.R[:, 2], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(turned.position[:2], [1.0, 2.0 + g.mast_x + g.camera_forward], atol=1e-12)


def _random_views(k, n, seed):
    """(camera pose, ground point in view) pairs over robot poses and head angles."""
    rng = np.random.default_rng(seed)
    views = []
    while len(views) < n:
        pose = camera_pose((*rng.uniform(-3, 3, 2), rng.uniform(-math.pi, math.pi)),
                           rng.uniform(-2.9, 2.9), rng.uniform(-1.2, -0.1), GEOMETRY)  # fmt: skip
        u, v = rng.uniform(0, k.width - 1), rng.uniform(0, k.height - 1)
        hit = pixel_to_ground(u, v, k, pose.position, pose.R, OBJECT_CENTRE_Z)
        if hit is not None:
            views.append((pose, (u, v), hit))
    return views


def test_pixel_to_ground_and_project_point_round_trip(k_any):
    for pose, (u, v), hit in _random_views(k_any, 200, seed=1):
        point = np.array([*hit.xy, OBJECT_CENTRE_Z])
        pu, pv, in_front = project_point(point, k_any, pose.position, pose.R)
        assert in_front
        assert pu == pytest.approx(u, abs=1e-9) and pv == pytest.approx(v, abs=1e-9)


def test_round_trip_with_the_worlds_projection(k160):
    """The world's model camera (sim.camera) projects; our map must land back on the point it projected."""
    sim_camera = pytest.importorskip("sim.camera")
    k_world = sim_camera.Intrinsics.from_fov(160, 120, math.radians(60.0))
    assert (k_world.fx, k_world.cx, k_world.cy) == pytest.approx((k160.fx, k160.cx, k160.cy))
    rng = np.random.default_rng(2)
    hits = 0
    for _ in range(200):
        pose = camera_pose((*rng.uniform(-2, 2, 2), rng.uniform(-3, 3)), rng.uniform(-2, 2), -0.4, GEOMETRY)
        point = np.array([*(pose.position[:2] + rng.uniform(-2.5, 2.5, 2)), OBJECT_CENTRE_Z])
        pixel = sim_camera.project(k_world, sim_camera.CameraPose(pose.position, pose.R), point)
        if pixel is None:
            continue
        hits += 1
        np.testing.assert_allclose(
            pixel_to_ground(*pixel, k160, pose.position, pose.R, OBJECT_CENTRE_Z).xy, point[:2], atol=1e-9
        )
    assert hits > 20


def test_jacobian_matches_finite_differences(k160):
    eps = 1e-4
    for pose, (u, v), hit in _random_views(k160, 50, seed=3):
        du = (
            pixel_to_ground(u + eps, v, k160, pose.position, pose.R, OBJECT_CENTRE_Z).xy
            - pixel_to_ground(u - eps, v, k160, pose.position, pose.R, OBJECT_CENTRE_Z).xy
        )
        dv = (
            pixel_to_ground(u, v + eps, k160, pose.position, pose.R, OBJECT_CENTRE_Z).xy
            - pixel_to_ground(u, v - eps, k160, pose.position, pose.R, OBJECT_CENTRE_Z).xy
        )
        numeric = np.column_stack([du, dv]) / (2 * eps)
        np.testing.assert_allclose(hit.J, numeric, rtol=1e-5, atol=1e-9)


def test_rays_that_miss_the_plane_ahead_give_none(k160):
    level = camera_pose((0, 0, 0), 0.0, 0.0, GEOMETRY)
    assert pixel_to_ground(80.0, 20.0, k160, level.position, level.R, OBJECT_CENTRE_Z) is None  # above the horizon
    assert pixel_to_ground(80.0, k160.cy, k160, level.position, level.R, OBJECT_CENTRE_Z) is None  # along the horizon
    assert pixel_to_ground(80.0, 110.0, k160, level.position, level.R, OBJECT_CENTRE_Z) is not None
    # a camera under the plane looking down never meets it ahead
    assert pixel_to_ground(80.0, 110.0, k160, np.array([0, 0, 0.01]), level.R, OBJECT_CENTRE_Z) is None


def test_range_error_grows_with_distance_squared(k160):
    """Centre the point (so it is on the optical axis): sigma_range = sigma/f (H^2 + D^2) / H exactly."""
    sigma_px = 1.0
    ranges = np.array([0.5, 1.0, 1.5, 2.0, 3.0, 4.0])
    range_sd, lateral_sd = [], []
    for d in ranges:
        point = np.array([d + GEOMETRY.mast_x, 0.0, OBJECT_CENTRE_Z])
        pose = camera_pose((0, 0, 0), *pan_tilt_towards(point, (0, 0, 0), GEOMETRY), GEOMETRY)
        u, v, _ = project_point(point, k160, pose.position, pose.R)
        assert (u, v) == pytest.approx((k160.cx, k160.cy), abs=1e-9)
        cov = ground_covariance(pixel_to_ground(u, v, k160, pose.position, pose.R, OBJECT_CENTRE_Z).J, sigma_px)
        range_sd.append(math.sqrt(cov[0, 0]))  # x is the range direction here
        lateral_sd.append(math.sqrt(cov[1, 1]))
        h, dist = pose.position[2] - OBJECT_CENTRE_Z, point[0] - pose.position[0]
        assert range_sd[-1] == pytest.approx(sigma_px / k160.fy * (h * h + dist * dist) / h, rel=1e-9)
    assert np.all(np.diff(range_sd) > 0) and np.all(np.diff(lateral_sd) > 0)
    far = ranges >= 1.0
    range_slope = np.polyfit(np.log(ranges[far]), np.log(range_sd)[far], 1)[0]
    lateral_slope = np.polyfit(np.log(ranges[far]), np.log(lateral_sd)[far], 1)[0]
    assert 1.7 < range_slope < 2.1  # ~ D^2
    assert 0.9 < lateral_slope < 1.1  # ~ D


def test_ground_covariance_shapes():
    J = np.array([[0.01, 0.002], [-0.001, 0.03]])
    np.testing.assert_allclose(ground_covariance(J, 2.0), 4.0 * J @ J.T)
    cov = ground_covariance(J, (1.0, 3.0))
    np.testing.assert_allclose(cov, J @ np.diag([1.0, 9.0]) @ J.T)
    np.testing.assert_allclose(cov, cov.T)
    assert np.all(np.linalg.eigvalsh(cov) > 0)


def test_project_point_many_and_behind(k160):
    pose = camera_pose((0, 0, 0), 0.0, -0.3, GEOMETRY)
    points = np.array([[1.0, 0.0, 0.03], [2.0, 0.5, 0.03], [-1.0, 0.0, 0.03]])
    u, v, in_front = project_point(points, k160, pose.position, pose.R)
    assert in_front.tolist() == [True, True, False]
    assert np.isnan(u[2]) and np.isnan(v[2])
    single = project_point(points[1], k160, pose.position, pose.R)
    assert single[:2] == pytest.approx((u[1], v[1]))


def test_pixel_ray_accepts_a_camera_matrix(k160):
    np.testing.assert_allclose(pixel_ray(10.0, 20.0, k160.K), pixel_ray(10.0, 20.0, k160))
    np.testing.assert_allclose(pixel_ray(k160.cx, k160.cy, k160), [0, 0, 1])
    with pytest.raises(ValueError, match="3x3"):
        pixel_ray(1.0, 2.0, np.eye(2))
