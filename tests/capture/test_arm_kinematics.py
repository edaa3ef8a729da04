"""Arm kinematics and frames: FK/IK round trips, unreachable targets, the closest reachable direction."""

import math

import numpy as np
import pytest

from services.capture.arm_kinematics import ArmKinematics
from services.common.geometry import RobotGeometry
from services.common.planar import base_to_world, world_to_base, wrap

G = RobotGeometry()


@pytest.fixture
def kin():
    return ArmKinematics(G)


def random_joints(rng, n, limit=G.joint_limit):
    return rng.uniform(-limit, limit, size=(n, 3))


def test_ready_pose_points_straight_ahead(kin):
    grasp, phi = kin.fk([0.0, 0.0, 0.0])
    np.testing.assert_allclose(grasp, [G.grasp_offset, 0.0])
    assert phi == 0.0
    np.testing.assert_allclose(kin.ik(grasp, 0.0), [0.0, 0.0, 0.0], atol=1e-6)


def test_fk_ik_round_trip_over_random_reachable_targets(kin):
    rng = np.random.default_rng(1)
    for q in random_joints(rng, 500):
        target, phi = kin.fk(q)
        sol = kin.ik(target, phi)
        assert sol is not None
        assert np.all(np.abs(sol) <= G.joint_limit + 1e-9)
        got, got_phi = kin.fk(sol)
        np.testing.assert_allclose(got, target, atol=1e-9)
        assert abs(wrap(got_phi - phi)) < 1e-9
        # with the original as the preferred configuration, IK gives the same elbow back
        np.testing.assert_allclose(kin.ik(target, phi, prefer=q), q, atol=1e-7)


def test_batch_ik_matches_scalar_ik(kin):
    rng = np.random.default_rng(2)
    targets = rng.uniform([0.0, -0.4], [0.6, 0.4], size=(300, 2))
    phis = rng.uniform(-math.pi, math.pi, size=300)
    q, ok = kin.ik_batch(targets, phis)
    for i in range(300):
        one = kin.ik(targets[i], phis[i])
        assert (one is not None) == ok[i]
        if ok[i]:
            np.testing.assert_allclose(q[i], one)
    assert 0 < ok.sum() < 300  # the sample covers both cases


@pytest.mark.parametrize(
    ("target", "phi", "why"),
    [
        ((1.0, 0.0), 0.0, "beyond the outer reach"),
        ((G.mount_x + G.l3, 0.0), 0.0, "wrist on the shoulder: inside the inner reach"),
        ((G.mount_x + 0.2, 0.0), math.pi, "fingers backwards: the wrist would sit beyond reach"),
        ((G.mount_x - 0.25, 0.0), math.pi, "behind the shoulder: q1 beyond its limit"),
    ],
)
def test_unreachable_targets_give_none(kin, target, phi, why):
    assert kin.ik(target, phi) is None, why


def test_joint_limits_are_respected():
    # a pose only reachable with |q3| > limit: grasp folded back towards the shoulder
    kin = ArmKinematics(G)
    target, phi = kin.fk([0.0, 0.0, math.radians(170.0)])
    assert kin.ik(target, phi) is None


def test_keep_out_line_rejects_poses_reaching_behind_the_base_front():
    front = 0.5 * G.base_length
    free, fenced = ArmKinematics(G), ArmKinematics(G, keep_out_x=front)
    rng = np.random.default_rng(5)
    targets, phis = [], []
    for q in random_joints(rng, 400):
        t, p = free.fk(q)
        targets.append(t)
        phis.append(p)
    _, ok_free = free.ik_batch(np.array(targets), np.array(phis))
    q_fenced, ok_fenced = fenced.ik_batch(np.array(targets), np.array(phis))
    assert ok_free.all()
    assert 0 < ok_fenced.sum() < len(phis)  # some poses need the arm over the base
    assert np.all(fenced.joint_points(q_fenced[ok_fenced])[:, 1:, 0] >= front - 1e-9)


def test_closest_reachable_phi_is_exact_when_reachable(kin):
    target, phi = kin.fk([0.3, -0.4, 0.5])
    got_phi, q = kin.closest_reachable_phi(target, phi)
    assert got_phi == pytest.approx(phi)
    np.testing.assert_allclose(kin.fk(q)[0], target, atol=1e-9)


def test_closest_reachable_phi_finds_the_nearest_direction(kin):
    rng = np.random.default_rng(3)
    grid = np.linspace(-math.pi, math.pi, 7201)  # 0.05 deg
    for _ in range(40):
        target = rng.uniform([0.2, -0.25], [0.47, 0.25])
        want = rng.uniform(-math.pi, math.pi)
        _, ok = kin.ik_batch(np.repeat([target], len(grid), axis=0), grid)
        if not ok.any():
            assert kin.closest_reachable_phi(target, want) is None
            continue
        best = np.min(np.abs(wrap(grid[ok] - want)))
        phi, q = kin.closest_reachable_phi(target, want)
        err = abs(wrap(phi - want))
        assert err <= best + 1e-3  # never farther than the fine brute force
        assert err >= best - math.radians(0.1)  # and a real solution, not a near miss
        got, got_phi = kin.fk(q)
        np.testing.assert_allclose(got, target, atol=1e-9)
        assert abs(wrap(got_phi - phi)) < 1e-9


def test_closest_reachable_phi_respects_max_error(kin):
    target = (G.mount_x + 0.2, 0.0)  # reachable with phi near 0, not with phi = pi
    assert kin.closest_reachable_phi(target, math.pi, max_error=math.radians(30.0)) is None
    assert kin.closest_reachable_phi(target, math.pi) is not None
    assert kin.closest_reachable_phi((2.0, 0.0), 0.0) is None


def test_world_base_round_trip_and_convention():
    pose = (1.0, -2.0, math.radians(30.0))
    ahead = base_to_world([1.0, 0.0], *pose)
    np.testing.assert_allclose(ahead, [1.0 + math.cos(pose[2]), -2.0 + math.sin(pose[2])])
    rng = np.random.default_rng(4)
    pts = rng.normal(size=(20, 2))
    np.testing.assert_allclose(base_to_world(world_to_base(pts, *pose), *pose), pts)
    np.testing.assert_allclose(world_to_base([0.0, 1.0], 0.0, 0.0, math.pi / 2), [1.0, 0.0], atol=1e-12)
