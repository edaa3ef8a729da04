"""The arm as perception models it (services/common/arm_body.py, services/perception/occlusion.py) against
the world's own bodies and renders: its boxes where PyBullet's links are, and the part of the object it hides
where the segmentation mask says."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from services.common.arm_body import arm_boxes, corners, in_world
from services.perception.camera_model import pan_tilt_towards
from services.perception.ground import project_point
from services.perception.occlusion import cube_corners, occlusion
from sim import camera as cam
from sim.world import World

from .helpers import scenario

STILL = [[30.0, 0.0, 0.0]]  # one leg at rest: the object stays where it is put
AWAY = [1.5, 1.5, 0.0]  # the arm folded to the left, clear of the object ahead


def settle(world: World, joints, opening: float, ticks: int = 40) -> None:
    world.command_arm(list(joints), opening)
    for _ in range(ticks):
        world.step()


def aabb(points: np.ndarray) -> np.ndarray:
    return np.concatenate([points.min(axis=0), points.max(axis=0)])


HALF_PI = math.pi / 2


@pytest.mark.parametrize("joints", [[0.0, 0.0, 0.0], [HALF_PI, -HALF_PI, 0.0], [0.0, HALF_PI, -HALF_PI]])
def test_arm_boxes_are_where_the_world_puts_the_links(joints):
    """Poses square to the axes, so Bullet's bounding boxes (a compound shape's are rotated boxes of boxes) are
    tight; elsewhere the joint chain is joint_points', which test_robot_model checks against the links."""
    sc = scenario(**{"robot.pose": [0.0, 0.0, 0.0], "object.pose": [1.5, 1.5, 0.0], "object.legs": STILL})
    g = sc.geometry
    opening = 0.07
    with World(sc) as world:
        settle(world, joints, opening, ticks=60)
        state, _, _ = world.observe()
        boxes = [in_world(b, (state.x, state.y, state.heading)) for b in arm_boxes(g, state.arm, state.gripper)]
        p = world._p
        link_boxes = {"arm1": boxes[:1], "arm2": boxes[1:2], "arm3": boxes[2:4], "finger_left": boxes[5:6],
                      "finger_right": boxes[6:7]}  # fmt: skip
        for key, ours in link_boxes.items():
            lo, hi = p.getAABB(world._robot, world._j[key])
            model = aabb(np.vstack([corners(b) for b in ours]))
            assert model == pytest.approx(np.array([*lo, *hi]), abs=2e-3), key  # Bullet's margin ~1 mm, a finger's sag
        assert state.gripper == pytest.approx(opening, abs=2e-3)


def place(world: World, xy, yaw: float) -> None:
    """Put the (still) object at ``xy`` turned by ``yaw``, wherever the arm may have pushed it."""
    centre = [xy[0], xy[1], world.geometry.object_size / 2.0]
    world._p.resetBasePositionAndOrientation(world._object, centre, world._p.getQuaternionFromEuler([0, 0, yaw]))
    world._p.resetBaseVelocity(world._object, [0, 0, 0], [0, 0, 0])
    world.step()


def shot(world: World, pose: cam.CameraPose | None = None):
    """(frame, the object's mask centroid, its pixel count) now, seen from ``pose`` (default: the camera's)."""
    _, frame, _ = world.observe()
    seg = cam.render(world._p, world._k, pose or world._camera_pose(), world._floor_look).seg
    return frame, np.array(cam.mask_centroid(seg, world._object)), int(np.count_nonzero(seg == world._object))


def capture_poses():
    """End-game arm poses: the grasp point on the object or short of it, the fingers at several angles."""
    from services.capture.arm_kinematics import ArmKinematics

    g = scenario().geometry
    kin = ArmKinematics(g)
    for phi, short in ((0.0, 0.0), (0.6, 0.03), (-0.6, 0.0), (1.2, 0.05), (-1.0, 0.04)):
        grasp = np.array([0.40, 0.02])
        q = kin.ik(grasp - short * np.array([math.cos(phi), math.sin(phi)]), phi)
        yield pytest.param(tuple(float(c) for c in grasp), [float(a) for a in q], id=f"phi{phi:+.1f}-short{short}")


@pytest.mark.parametrize(("object_xy", "joints"), list(capture_poses()))
def test_the_hidden_part_of_the_object_is_predicted_from_the_arm(object_xy, joints):
    """Render the object with the arm away and in a capture pose around it: the model's correction takes the
    occluded centroid back to the unoccluded one, and its visible share is the mask's."""
    sc = scenario(**{"camera.mode": "render", "robot.pose": [0.0, 0.0, 0.0], "object.legs": STILL,
                     "object.pose": [1.5, 1.5, 0.0]})  # fmt: skip
    g, yaw = sc.geometry, math.radians(20.0)
    with World(sc) as world:
        world.command_pan_tilt(*pan_tilt_towards(np.array([*object_xy, g.object_size / 2]), (0, 0, 0), g))
        settle(world, joints, g.gripper_open)
        place(world, object_xy, yaw)
        pose = world._camera_pose()
        frame, hidden, hidden_px = shot(world, pose)
        settle(world, AWAY, g.gripper_open)  # swinging the arm shifts the base: render from the same pose
        place(world, object_xy, yaw)
        _, clear, clear_px = shot(world, pose)
    K = np.array([[frame.fx, 0, frame.cx], [0, frame.fy, frame.cy], [0, 0, 1]])
    boxes = [in_world(b, frame.robot_pose) for b in arm_boxes(g, frame.arm, frame.gripper)]
    occ = occlusion(K, frame.cam_pos, np.array(frame.cam_rot).reshape(3, 3), object_xy, yaw, g.object_size, boxes)
    moved = hidden - clear
    corrected = moved + occ.correction
    assert np.hypot(*moved) > 1.0  # the arm does pull the centroid
    assert np.hypot(*corrected) < 0.3 * np.hypot(*moved)
    assert occ.visible_fraction == pytest.approx(hidden_px / clear_px, abs=0.08)


@pytest.mark.parametrize("side", [-1.0, 1.0])
def test_the_part_of_the_object_past_the_image_border_is_predicted(side):
    """Turn the camera away from the object until the image's side border cuts it about in half: the visible
    part's centroid (the mask's) lies inward of the centre's projection by pixels, the prediction of what the
    border cuts takes it back, and the visible share is the mask's."""
    sc = scenario(**{"camera.mode": "render", "robot.pose": [0.0, 0.0, 0.0], "object.legs": STILL,
                     "object.pose": [1.5, 1.5, 0.0]})  # fmt: skip
    g, yaw, object_xy = sc.geometry, math.radians(20.0), (0.6, 0.0)
    with World(sc) as world:
        settle(world, AWAY, g.gripper_open)
        place(world, object_xy, yaw)
        centre = np.array([*object_xy, g.object_size / 2])
        for lateral in np.arange(0.3, 0.7, 0.004):  # aim beside the object until its centre is at the border
            world.command_pan_tilt(*pan_tilt_towards(centre + np.array([0.0, side * lateral, 0.0]), (0, 0, 0), g))
            for _ in range(10):
                world.step()
            place(world, object_xy, yaw)
            frame, seen, seen_px = shot(world)
            K = np.array([[frame.fx, 0, frame.cx], [0, frame.fy, frame.cy], [0, 0, 1]])
            R = np.array(frame.cam_rot).reshape(3, 3)
            u, v, _ = project_point(centre, K, frame.cam_pos, R)
            if min(u, frame.width - 1 - u) < 1.0:
                break
        else:
            pytest.fail("the camera never brought the object to the border")
    occ = occlusion(K, frame.cam_pos, R, object_xy, yaw, g.object_size, [], (frame.width, frame.height))
    offset = seen - np.array([u, v])
    corrected = offset + np.array(occ.correction)
    assert np.hypot(*offset) > 2.0  # the border does pull the centroid inward
    assert np.hypot(*corrected) < 0.3 * np.hypot(*offset)
    assert 0.2 < occ.visible_fraction < 0.8
    pu, pv, _ = project_point(cube_corners(object_xy, yaw, g.object_size), K, frame.cam_pos, R)
    silhouette_px = cv2.contourArea(cv2.convexHull(np.stack([pu, pv], axis=1).astype(np.float32)))
    assert seen_px == pytest.approx(occ.visible_fraction * silhouette_px, rel=0.15)
