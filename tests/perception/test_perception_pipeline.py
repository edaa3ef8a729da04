"""The pipeline: both camera modes share everything after the pixel; garbage frames; lost and found in a loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from deploy.evaluation.synthetic_images import render_scene, render_view
from services.capture.arm_kinematics import ArmKinematics
from services.common.arm_body import ArmReading
from services.common.geometry import RobotGeometry
from services.perception.camera_model import camera_pose
from services.perception.detection import PixelDetection
from services.perception.ground import project_point
from services.perception.occlusion import occlusion
from services.perception.pipeline import ANALYTIC_SIGMAS, Perception, PerceptionConfig

GEOMETRY = RobotGeometry()
OBJECT_CENTRE_Z = GEOMETRY.object_size / 2.0
DT = 0.05


def _frame(k, robot, pan, tilt, xy, seed=0):
    """(image, exact pixel or None) of the object at ground point ``xy``."""
    pose = camera_pose(robot, pan, tilt, GEOMETRY)
    image, pixel = render_view(k, pose.position, pose.R, (*xy, OBJECT_CENTRE_Z), seed=seed)
    return image, pixel if pixel is not None and k.contains(*pixel) else None


def test_model_mode_maps_the_projected_pixel_back_to_the_object(k160):
    perception = Perception(k160, GEOMETRY, PerceptionConfig(camera_mode="model"))
    robot, pan, tilt, xy = (0.4, -0.2, 0.7), 0.1, -0.35, (1.3, 0.8)
    _, pixel = _frame(k160, robot, pan, tilt, xy)
    result = perception.process(robot_pose=robot, pan=pan, tilt=tilt, dt=DT, pixel=pixel)
    assert result.found and result.rejected is None
    np.testing.assert_allclose(result.measurement.xy, xy, atol=1e-9)
    assert result.measurement.detector == "model"
    cov = result.measurement.covariance
    np.testing.assert_allclose(cov, cov.T)
    assert np.all(np.linalg.eigvalsh(cov) > 0)
    assert result.pan_tilt.mode == "track"


class _FixedPixel:
    """A detector that reports a given pixel: lets render mode be compared with model mode exactly."""

    name = "fixed"

    def __init__(self, pixel):
        self.pixel = pixel

    def detect(self, image, predicted=None):
        return PixelDetection(True, *self.pixel, 0.9, self.name)

    def reset(self):
        pass


def test_render_and_model_modes_share_the_code_after_the_pixel(k160):
    pixel, robot, pan, tilt = (97.3, 81.6), (0.0, 0.0, 1.0), -0.4, -0.5
    sigmas = {"pixel_sigma": 0.4, "floor_sigma": 0.004}  # the modes' defaults differ (next test); set alike
    model = Perception(k160, GEOMETRY, PerceptionConfig(camera_mode="model", **sigmas))
    render = Perception(k160, GEOMETRY, PerceptionConfig(**sigmas), detector=_FixedPixel(pixel))
    a = model.process(robot_pose=robot, pan=pan, tilt=tilt, dt=DT, pixel=pixel)
    b = render.process(robot_pose=robot, pan=pan, tilt=tilt, dt=DT, image=np.zeros((120, 160, 3), np.uint8))
    np.testing.assert_array_equal(a.measurement.xy, b.measurement.xy)
    np.testing.assert_array_equal(a.measurement.covariance, b.measurement.covariance)
    assert a.pan_tilt == b.pan_tilt


def test_the_analytic_covariance_defaults_follow_the_camera_mode():
    """The model camera's stated pixel noise and a 5 mm floor; the rendered pipeline's measured 0.3 px, 3 mm."""
    for mode, (pixel, floor) in ANALYTIC_SIGMAS.items():
        config = PerceptionConfig(camera_mode=mode)
        assert (config.pixel_sigma, config.floor_sigma) == (pixel, floor)
    assert ANALYTIC_SIGMAS["render"] < ANALYTIC_SIGMAS["model"]
    assert PerceptionConfig(pixel_sigma=0.7).pixel_sigma == 0.7


@pytest.mark.parametrize("detector", ["blocks", "colour"])
def test_render_mode_measures_the_ground_position(k160, detector):
    perception = Perception(k160, GEOMETRY, PerceptionConfig(detector=detector))
    robot, pan, tilt = (0.0, 0.0, 0.0), 0.0, -0.3
    for i, xy in enumerate([(1.0, 0.1), (1.02, 0.1), (1.04, 0.11)]):
        image, _ = _frame(k160, robot, pan, tilt, xy, seed=i)
        result = perception.process(robot_pose=robot, pan=pan, tilt=tilt, dt=DT, image=image.tobytes())
        assert result.found
        error = result.measurement.xy - xy
        # the squared Mahalanobis error of an honest measurement is rarely above ~10
        assert error @ np.linalg.solve(result.measurement.covariance, error) < 10.0
        assert np.hypot(*error) < 0.02


def test_far_and_missing_objects_give_no_measurement(k160):
    perception = Perception(k160, GEOMETRY, PerceptionConfig(camera_mode="model", max_range=3.0))
    pose = camera_pose((0, 0, 0), 0.0, 0.0, GEOMETRY)
    u, v, _ = project_point((4.0, 0.0, OBJECT_CENTRE_Z), k160, pose.position, pose.R)
    assert not perception.process(robot_pose=(0, 0, 0), pan=0.0, tilt=0.0, dt=DT, pixel=(u, v)).found
    above_horizon = perception.process(robot_pose=(0, 0, 0), pan=0.0, tilt=0.0, dt=DT, pixel=(80.0, 10.0))
    assert not above_horizon.found and not above_horizon.detection.found
    assert not perception.process(robot_pose=(0, 0, 0), pan=0.0, tilt=0.0, dt=DT, pixel=None).found
    off_image = perception.process(robot_pose=(0, 0, 0), pan=0.0, tilt=0.0, dt=DT, pixel=(400.0, 60.0))
    assert not off_image.found


@pytest.mark.parametrize(
    ("garbage", "reason"),
    [(b"", "empty"), (bytes(100), "expected 57600"), (np.zeros((240, 320, 3), np.uint8), "declared 160x120"),
     (None, "needs an image")],
)  # fmt: skip
def test_garbage_frames_are_rejected_and_perception_keeps_running(k160, garbage, reason):
    perception = Perception(k160, GEOMETRY)
    robot, pan, tilt, xy = (0.0, 0.0, 0.0), 0.0, -0.3, (1.0, 0.0)
    image, _ = _frame(k160, robot, pan, tilt, xy)
    assert perception.process(robot_pose=robot, pan=pan, tilt=tilt, dt=DT, image=image).found
    bad = perception.process(robot_pose=robot, pan=pan, tilt=tilt, dt=DT, image=garbage)
    assert not bad.found and reason in bad.rejected
    assert bad.pan_tilt.mode == "hold"
    again = perception.process(robot_pose=robot, pan=pan, tilt=tilt, dt=DT, image=image)
    assert again.found and again.rejected is None


def test_garbage_model_pixels_are_rejected(k160):
    perception = Perception(k160, GEOMETRY, PerceptionConfig(camera_mode="model"))
    bad = perception.process(robot_pose=(0, 0, 0), pan=0.0, tilt=-0.3, dt=DT, pixel=(1.0, 2.0, 3.0))
    assert not bad.found and "two numbers" in bad.rejected


def test_a_frame_carrying_its_camera_pose_gives_the_same_measurement(k160):
    robot, pan, tilt, pixel = (0.3, 0.1, -0.6), 0.4, -0.45, (70.2, 90.7)
    pose = camera_pose(robot, pan, tilt, GEOMETRY)
    given = Perception(k160, GEOMETRY, PerceptionConfig(camera_mode="model"))
    a = given.process(robot_pose=robot, pan=pan, tilt=tilt, dt=DT, pixel=pixel, cam_pose=(pose.position, pose.R))
    b = Perception(k160, GEOMETRY, PerceptionConfig(camera_mode="model")).process(
        robot_pose=robot, pan=pan, tilt=tilt, dt=DT, pixel=pixel
    )
    np.testing.assert_allclose(a.measurement.xy, b.measurement.xy, atol=1e-12)


def test_unknown_camera_mode_is_refused():
    with pytest.raises(ValueError, match="camera_mode"):
        PerceptionConfig(camera_mode="stereo")


def _object_at(frame: int, jump_to) -> tuple[float, float] | None:
    """Ahead of the robot, moving slowly; hidden from frame 10 to 19, then elsewhere (``jump_to``)."""
    if frame < 10:
        return (1.4 + 0.008 * frame, 0.25 + 0.004 * frame)
    return None if frame < 20 else jump_to


@pytest.mark.parametrize("mode", ["model", "render"])
@pytest.mark.parametrize(
    "jump_to", [(-0.55, 1.25), (-0.5, -1.3)], ids=["same-side", "other-side"]
)  # azimuth ~ +114 deg / ~ -111 deg from the robot's heading: far out of the view the camera had
def test_lost_and_found(k160, mode, jump_to):
    """The object vanishes and reappears out of view; the sweep brings it back, then it is centred."""
    perception = Perception(k160, GEOMETRY, PerceptionConfig(camera_mode=mode))
    robot, pan, tilt = (0.0, 0.0, 0.0), 0.0, -0.35
    found_again = centred = None
    for frame in range(160):
        xy = _object_at(frame, jump_to)
        if xy is None:
            image, pixel = render_scene(k160.width, k160.height, [], seed=frame), None
        else:
            image, pixel = _frame(k160, robot, pan, tilt, xy, seed=frame)
        result = perception.process(robot_pose=robot, pan=pan, tilt=tilt, dt=DT, image=image, pixel=pixel)
        step = GEOMETRY.pan_tilt_speed * DT + 1e-12
        assert abs(result.pan_tilt.pan - pan) <= step and abs(result.pan_tilt.tilt - tilt) <= step
        pan, tilt = result.pan_tilt.pan, result.pan_tilt.tilt  # the joints follow the targets
        if frame < 10:
            assert result.found
        if result.found:
            assert pixel is not None and np.hypot(*(result.measurement.xy - xy)) < 0.05
            if frame >= 20 and found_again is None:
                found_again = frame
        if found_again is not None and centred is None and pixel and math.dist(pixel, k160.centre) < 2.0:
            centred = frame
    assert found_again is not None, "the sweep never brought the object back into view"
    assert centred is not None and centred - found_again <= 15, (found_again, centred)


def test_a_prediction_steers_the_head_while_the_object_is_unseen_then_the_sweep_takes_over(k160):
    config = PerceptionConfig(camera_mode="model", trust_prediction_frames=30)
    perception = Perception(k160, GEOMETRY, config)
    robot, pan, tilt = (0.0, 0.0, 0.0), 0.0, -0.3
    predicted = (0.2, -1.2)  # where the estimator believes the object is: to the right, out of view
    perception.process(robot_pose=robot, pan=pan, tilt=tilt, dt=DT, pixel=k160.centre)  # seen once, then lost
    modes = []
    for _ in range(40):
        result = perception.process(robot_pose=robot, pan=pan, tilt=tilt, dt=DT, pixel=None, predicted_xy=predicted)
        modes.append(result.pan_tilt.mode)
        pan, tilt = result.pan_tilt.pan, result.pan_tilt.tilt
        if len(modes) == 25:
            _, pixel = _frame(k160, robot, pan, tilt, predicted)
            assert pixel is not None and math.dist(pixel, k160.centre) < 1.0  # looking right at it
    hold = config.camera.hold_frames
    assert modes[:hold] == ["hold"] * hold
    assert set(modes[hold:30]) == {"point"} and set(modes[30:]) == {"search"}


def test_the_arm_over_the_object_moves_the_ground_point_and_widens_its_covariance(k160):
    """The hand reaching round an object 0.40 m ahead hides its far part: the detected centroid (here fixed)
    is moved towards the camera by the correction (test_arm_occlusion checks its sign against renders), the
    covariance grows along that shift and the measurement is flagged; an arm folded away changes nothing, nor
    does model mode (its pixel is the centre's)."""
    robot, pan, tilt, xy = (0.0, 0.0, 0.0), 0.0, -0.9, (0.40, 0.02)
    phi = 1.2
    q = ArmKinematics(GEOMETRY).ik(np.array(xy) - 0.05 * np.array([math.cos(phi), math.sin(phi)]), phi)
    pose = camera_pose(robot, pan, tilt, GEOMETRY)
    pixel = project_point(np.array([*xy, OBJECT_CENTRE_Z]), k160, pose.position, pose.R)[:2]
    image = np.zeros((120, 160, 3), np.uint8)
    over, away = ArmReading(tuple(q), 0.11), ArmReading((1.5, 1.5, 0.0), 0.11)

    def measure(arm, mode="render"):
        config = PerceptionConfig(camera_mode=mode)
        perception = Perception(k160, GEOMETRY, config, detector=_FixedPixel(pixel) if mode == "render" else None)
        frame = {"image": image} if mode == "render" else {"pixel": pixel}
        return perception.process(robot_pose=robot, pan=pan, tilt=tilt, dt=DT, arm=arm, predicted_xy=xy,
                                  predicted_heading=0.0, **frame).measurement  # fmt: skip

    plain, folded, hidden = measure(None), measure(away), measure(over)
    np.testing.assert_array_equal(folded.xy, plain.xy)
    np.testing.assert_array_equal(folded.covariance, plain.covariance)
    assert folded.flags == [] and folded.visible_fraction == 1.0
    shift = hidden.xy - plain.xy
    assert 0.005 < np.hypot(*shift) < 0.05 and shift[0] < -abs(shift[1])  # along the ray, towards the camera
    assert hidden.visible_fraction < 0.9 and hidden.flags == ["occluded"]
    along = shift / np.hypot(*shift)
    assert along @ hidden.covariance @ along > along @ plain.covariance @ along
    np.testing.assert_array_equal(measure(over, "model").xy, measure(None, "model").xy)


def test_an_object_cut_by_the_image_border_is_moved_out_to_its_centre(k160):
    """An object entering the view at the right border shows its inner part only: the detected centroid (here
    the visible part's, fixed) lies inward of the centre's projection. With no prediction yet (the first frame of
    a track) the correction is posed at the detected point and again at the corrected one; it takes the ground
    point most of the way back to the object's centre, widens the covariance along the shift and flags it; with
    ``edge_correction`` off the point stays where it was seen."""
    robot, tilt, xy = (0.0, 0.0, 0.0), -0.5, np.array([0.6, 0.0])
    centre = np.array([*xy, OBJECT_CENTRE_Z])
    for pan in np.arange(0.3, 1.2, 0.002):  # turn the head left until the object's centre is at the right border
        pose = camera_pose(robot, pan, tilt, GEOMETRY)
        u, v, _ = project_point(centre, k160, pose.position, pose.R)
        if u > k160.width - 1.5:
            break
    occ = occlusion(k160, pose.position, pose.R, xy, 0.0, GEOMETRY.object_size, [], (k160.width, k160.height))
    seen = (u - occ.correction[0], v - occ.correction[1])  # where the visible part's centroid is
    image = np.zeros((120, 160, 3), np.uint8)

    def measure(**config):
        perception = Perception(k160, GEOMETRY, PerceptionConfig(**config), detector=_FixedPixel(seen))
        return perception.process(robot_pose=robot, pan=pan, tilt=tilt, dt=DT, image=image).measurement

    corrected, plain = measure(), measure(edge_correction=False)
    miss = np.hypot(*(plain.xy - xy))
    assert miss > 0.01 and np.hypot(*(corrected.xy - xy)) < 0.2 * miss
    assert plain.flags == ["edge"] and corrected.flags == ["edge", "occluded"]
    assert 0.3 < corrected.visible_fraction < 0.8
    along = (corrected.xy - plain.xy) / np.hypot(*(corrected.xy - plain.xy))
    assert along @ corrected.covariance @ along > along @ plain.covariance @ along + (0.3 * 0.4 * miss) ** 2


@pytest.mark.parametrize(("turn", "holds"), [(1.33, True), (0.0, False)])
def test_the_sweep_reads_the_bases_turn_from_the_frames_poses(k160, turn, holds):
    """The pipeline gives the camera the base's turn rate from successive robot poses (wrapped through +-pi):
    a base spinning the sweep's way keeps the head at its stop, a still one sends it back across."""
    perception = Perception(k160, GEOMETRY, PerceptionConfig(camera_mode="model"))
    pan, tilt, heading = 0.0, 0.0, 3.0
    for _ in range(60):
        robot = (0.0, 0.0, math.remainder(heading, 2 * math.pi))
        result = perception.process(robot_pose=robot, pan=pan, tilt=tilt, dt=DT, pixel=None)
        pan, tilt, heading = result.pan_tilt.pan, result.pan_tilt.tilt, heading + turn * DT
    assert result.pan_tilt.mode == "search"
    assert (pan == pytest.approx(GEOMETRY.pan_limit, abs=0.1)) == holds
