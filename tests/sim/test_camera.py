"""The camera: OpenCV pinhole model vs. what PyBullet renders, frame fields, pan/tilt conventions, model mode."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from sim import camera as cam
from sim.robot_model import OBJECT_ORANGE, write_scene
from sim.world import World

from .helpers import scenario


def frame_pose(frame) -> cam.CameraPose:
    return cam.CameraPose(np.array(frame.cam_pos), np.array(frame.cam_rot).reshape(3, 3))


def frame_intrinsics(frame) -> cam.Intrinsics:
    fov = 2 * math.atan((frame.height / 2) / frame.fy)
    return cam.Intrinsics(frame.width, frame.height, frame.fx, frame.fy, frame.cx, frame.cy, fov)


def test_intrinsics_follow_from_the_vertical_fov():
    k = cam.Intrinsics.from_fov(160, 120, math.radians(60.0))
    assert k.fy == pytest.approx(60.0 / math.tan(math.radians(30.0))) and k.fx == k.fy
    assert (k.cx, k.cy) == (79.5, 59.5)


@pytest.mark.parametrize("size", [(160, 120), (320, 240)])
def test_projection_of_the_true_centre_lands_on_the_mask_centroid(size):
    """Random cameras round the object at 0.5 to 3 m: the OpenCV projection vs. the rendered mask's centroid."""
    rng = np.random.default_rng(11)
    k = cam.Intrinsics.from_fov(*size, math.radians(60.0))
    gaps = []
    with World(scenario(**{"camera.mode": "render"})) as world:
        p, body = world._p, world._object
        for _ in range(30):
            centre = np.array([rng.uniform(-2, 2), rng.uniform(-2, 2), world.geometry.object_size / 2])
            p.resetBasePositionAndOrientation(
                body, centre.tolist(), p.getQuaternionFromEuler((0, 0, rng.uniform(-3, 3)))
            )
            bearing, dist = rng.uniform(-math.pi, math.pi), rng.uniform(0.5, 3.0)
            eye = centre + np.array([dist * math.cos(bearing), dist * math.sin(bearing), rng.uniform(0.2, 0.8)])
            pose = cam.CameraPose.look_at(eye, centre + rng.normal(0, 0.1 * dist, 3))
            seen = cam.mask_centroid(cam.render(p, k, pose, world._floor_look).seg, body)
            expected = cam.project(k, pose, centre)
            if seen is not None and expected is not None:
                gaps.append(math.dist(seen, expected))
    assert len(gaps) >= 20
    assert max(gaps) < 1.0, f"worst {max(gaps):.2f} px"
    assert np.mean(gaps) < 0.35  # no systematic half-pixel offset left


def test_world_frames_carry_a_pose_that_projects_onto_the_object():
    """What perception sees: the frame's own intrinsics and camera pose put the object where Truth says it is."""
    sc = scenario(**{"camera.mode": "render"})
    seen = 0
    with World(sc) as world:
        for k in range(40):
            world.command_pan_tilt(-0.5 + 0.02 * k, -0.25 - 0.004 * k)
            world.command_wheels(0.1, 0.14)
            world.step()
            state, frame, truth = world.observe()
            assert frame.pixel_convention == "opencv" and len(frame.image) == frame.width * frame.height * 3
            assert frame.robot_pose == [state.x, state.y, state.heading]
            centre = (truth.object_x, truth.object_y, sc.geometry.object_size / 2)
            expected = cam.project(frame_intrinsics(frame), frame_pose(frame), centre)
            if truth.object_pixel is not None and expected is not None:
                seen += 1
                assert math.dist(truth.object_pixel, expected) < 1.0
    assert seen > 20


def test_the_object_is_the_only_orange_in_the_picture():
    with World(scenario(**{"camera.mode": "render", "robot.pose": [0.0, 0.6, 90.0]})) as world:
        world.command_pan_tilt(0.0, -0.5)
        for _ in range(10):
            world.step()
        shot = cam.render(world._p, world._k, world._camera_pose(), world._floor_look)
        mask = shot.seg == world._object
        assert mask.sum() > 30
        hsv = cv2.cvtColor(shot.rgb, cv2.COLOR_RGB2HSV).astype(int)
        # saturated orange, lit or shaded: OpenCV hue 0..180, so orange is about 5..20
        orange = (hsv[..., 0] >= 4) & (hsv[..., 0] <= 20) & (hsv[..., 1] > 150) & (hsv[..., 2] > 90)
        assert orange[mask].mean() > 0.4  # the object's faces are mostly orange (the rest is its dark pattern)
        assert (~orange[mask]).any()  # ... and it has the dark pattern
        assert not orange[~mask].any()  # nothing else in the scene is orange
        lit = shot.rgb[mask & orange].max(axis=0)
        assert np.abs(lit.astype(int) - OBJECT_ORANGE).max() < 40  # the lit face is about RGB (235, 90, 20)


def test_pan_left_is_positive_and_tilt_down_is_negative():
    with World(scenario(**{"robot.pose": [0.0, 0.0, 0.0]})) as world:
        world.command_pan_tilt(math.pi / 2, -0.5)
        for _ in range(20):
            world.step()
        state, frame, _ = world.observe()
    axis = np.array(frame.cam_rot).reshape(3, 3)[:, 2]  # optical axis in the world
    assert state.pan == pytest.approx(math.pi / 2, abs=1e-3) and state.tilt == pytest.approx(-0.5, abs=1e-3)
    assert axis == pytest.approx([0.0, math.cos(0.5), -math.sin(0.5)], abs=2e-3)  # robot faces +x: left is +y
    right = np.array(frame.cam_rot).reshape(3, 3)[:, 0]
    assert right == pytest.approx([1.0, 0.0, 0.0], abs=2e-3)


def test_pan_tilt_move_at_bounded_speed_within_limits():
    sc = scenario()
    g = sc.geometry
    with World(sc) as world:
        world.command_pan_tilt(10.0, -10.0)  # beyond the limits
        prev = world.observe()[0]
        for _ in range(60):
            world.step()
            st = world.observe()[0]
            assert abs(st.pan - prev.pan) <= g.pan_tilt_speed * sc.clock.tick_s * 1.05
            prev = st
    assert prev.pan == pytest.approx(g.pan_limit, abs=2e-3) and prev.tilt == pytest.approx(g.tilt_min, abs=2e-3)


def test_model_mode_projects_without_rendering_and_respects_the_view():
    with World(scenario(**{"camera.pixel_noise_px": 0.0})) as world:
        _, frame, truth = world.observe()  # the paper's start: the object 30 deg right of the robot's heading
        assert frame.mode == "model" and frame.image == b"" and frame.encoding == "none"
        assert frame.projected == truth.object_pixel and truth.object_pixel is not None
        world.command_pan_tilt(world.geometry.pan_limit, 0.0)  # look backwards
        for _ in range(40):
            world.step()
        _, frame, truth = world.observe()
        assert frame.projected is None and truth.object_pixel is None


def test_projection_is_none_behind_and_off_the_image():
    k = cam.Intrinsics.from_fov(160, 120, math.radians(60.0))
    pose = cam.CameraPose.look_at([0, 0, 1], [1, 0, 1])
    assert cam.project(k, pose, [-1, 0, 1]) is None
    assert cam.project(k, pose, [1, 5, 1]) is None
    assert cam.project(k, pose, [1, 0, 1]) == pytest.approx((k.cx, k.cy))


def test_painted_floor_matches_the_renderers_textured_floor(tmp_path):
    """The GUI's floor is a textured mesh that TinyRenderer draws; without the GUI the camera paints it instead."""
    k = cam.Intrinsics.from_fov(160, 120, math.radians(60.0))
    pose = cam.CameraPose.look_at([0.3, -0.2, 0.45], [1.5, 0.8, 0.0])
    sc = scenario()
    files = write_scene(tmp_path, sc.geometry, sc.object_drive.mass)  # the world's own scene files
    with World(sc) as world:
        p = world._p
        mesh = p.createMultiBody(0, -1, p.createVisualShape(p.GEOM_MESH, fileName=str(files.floor_obj)))
        p.changeVisualShape(mesh, -1, textureUniqueId=p.loadTexture(str(files.floor_texture)))
        drawn = cam.render(p, k, pose)
        painted = drawn.rgb.copy()
        world._floor_look.paint(k, pose, painted, np.ones((k.height, k.width), bool))
    floor = drawn.seg == mesh
    assert floor.mean() > 0.5
    diff = np.abs(drawn.rgb.astype(int) - painted.astype(int)).max(axis=2)[floor]
    assert (diff <= 3).mean() > 0.97  # the rest: squares' edges, where the two samplers round differently
