"""The perception pipeline: one frame in, one ground measurement (or not-found) and pan/tilt targets out.

    frame (image, or the model camera's pixel) --detector--> pixel --ray/plane--> ground xy, covariance
                                                               \\--active camera--> pan/tilt targets

Render mode runs a detector on the image; model mode takes the world's projected pixel as the detection.
Everything after the pixel is the same code in both modes.

**Gating.** The detector's prediction is the estimator's predicted position at exposure, or else the last
measured ground point (for ``memory_frames`` missed frames), projected through *this* frame's camera pose, so
the head's and the robot's motion since are accounted for. A prediction that has not produced a detection for
``memory_frames`` frames is dropped and the search runs ungated, so a wrong prediction cannot lock the object
out.

**The arm's occlusion.** Render mode, with the arm's joint readings at the exposure: the part of the object the
arm hides pulls the detected centroid away from the centre; ``occlusion`` predicts that shift from the camera
pose, the arm's boxes and the object's predicted pose (the estimator's, else the uncorrected ground point) and
the ground point is taken at the corrected pixel. The correction is not exact (the predicted pose, the
detector's own response to a cut silhouette), so ``occlusion_share`` of the ground shift it made is added to the
covariance along that shift; ``visible_fraction`` says how much of the object was predicted in view. The image
border cuts the object the same way (``edge_correction``): an object entering the view is seen by its inner part
only. When the pose came from the uncorrected point (no prediction yet: the first frames of a track, which is when
the object enters the view), the correction is posed again at the corrected point until it settles (within
``POSE_TOLERANCE_M``, at most ``POSE_ITERATIONS`` times): the fixed point x = d + c(x).

**Covariance.** Render mode, with a calibration table that fits the camera and the detector
(``calibration``, measured by ``deploy/calibrate_perception.py``): the table's along/across-ray covariance at the
measurement's range and condition (``edge``: the object is cut by the image border, flagged). Otherwise (model
mode, or no fitting table) ``J diag(pixel_sigma^2) J^T`` (see ``ground``) plus ``floor_sigma^2 I``: the floor
stands for what the pixel model leaves out (the cube's 6 cm extent, the silhouette centroid versus the centre's
projection, the robot pose at exposure). Their defaults depend on the mode (``ANALYTIC_SIGMAS``): the model
camera's stated pixel noise (0.5 px) with a 5 mm floor; for the rendered pipeline 0.3 px and 2 mm (3 mm until
the estimator's velocity spread, eq. V2, took up what the floor had covered for: at 0.45-1.2 m the 3 mm floor
stated twice the error the 200-episode bench measured; docs/estimator.md). The table's correlation time
and share travel with each measurement (``corr_time_s``, ``corr_share``; 0 for the analytic model, whose pixel
noise is white). Measurements beyond ``max_range`` are dropped: near the horizon the map is too ill-conditioned
to be worth a measurement.

**Garbage frames** (wrong size, empty, wrong type) are refused with the reason in ``rejected``; the result is
then "not found" and the camera keeps its hold/search behaviour, so perception keeps running.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from services.common.arm_body import ArmReading, arm_bounds, arm_boxes, in_world
from services.common.camera import Intrinsics
from services.common.geometry import RobotGeometry
from services.common.planar import wrap_scalar

from . import calibration
from .active_camera import ActiveCamera, ActiveCameraConfig, PanTiltTarget
from .camera_model import CameraPose, Pose2D, camera_pose
from .detection import Detector, Pixel, PixelDetection
from .detectors import make_detector
from .ground import ground_covariance, pixel_to_ground, project_point
from .images import decode_frame, validate_image
from .occlusion import NONE, Occlusion, beyond_the_arm, occlusion

CAMERA_MODES = ("render", "model")
# mode -> (pixel sigma px, floor sigma m) of the analytic covariance when the config leaves them None
ANALYTIC_SIGMAS = {"render": (0.3, 0.002), "model": (0.5, 0.005)}
POSE_ITERATIONS, POSE_TOLERANCE_M = 4, 5e-4  # re-posing the correction with no prediction: x = d + c(x)
OCCLUDED_BELOW = 0.98  # predicted visible share under which a measurement is flagged ``occluded``


@dataclass(frozen=True)
class PerceptionConfig:
    camera_mode: str = "render"  # "render": detect in images; "model": the world's projected pixel
    detector: str = "blocks"  # see detectors.make_detector
    detector_options: Mapping[str, object] = field(default_factory=dict)
    pixel_sigma: float | None = None  # px, 1-sigma of a detected centre; None: ANALYTIC_SIGMAS of the mode
    floor_sigma: float | None = None  # m, added isotropically to every ground covariance; None: as above
    plane_z: float | None = None  # m: the plane the object's centre moves in; None: half the object's size
    max_range: float = 6.0  # m from the camera, on the ground
    calibration: str | None = str(calibration.DEFAULT_PATH)  # error table for render mode; None: analytic only
    memory_frames: int = 5  # a prediction is used for gating for this many missed frames
    trust_prediction_frames: int = 40  # the head points at the estimator's prediction this long, then sweeps
    camera: ActiveCameraConfig = field(default_factory=ActiveCameraConfig)
    arm_occlusion: bool = True  # render mode: correct the ground point for the part of the object the arm hides
    occlusion_share: float = 0.4  # the correction's 1-sigma as a share of the ground shift it makes
    edge_correction: bool = True  # render mode: the same correction for the part of the object past the border

    def __post_init__(self) -> None:
        if self.camera_mode not in CAMERA_MODES:
            raise ValueError(f"camera_mode must be one of {CAMERA_MODES}, got {self.camera_mode!r}")
        pixel, floor = ANALYTIC_SIGMAS[self.camera_mode]  # the mode's defaults, filled in once here
        object.__setattr__(self, "pixel_sigma", pixel if self.pixel_sigma is None else self.pixel_sigma)
        object.__setattr__(self, "floor_sigma", floor if self.floor_sigma is None else self.floor_sigma)


@dataclass(frozen=True)
class GroundMeasurement:
    xy: np.ndarray  # (2,) world position of the object's centre, m
    covariance: np.ndarray  # (2, 2) m^2
    pixel: Pixel  # the detected centre it came from
    score: float
    detector: str
    range_m: float  # ground distance from the camera
    condition: str = "clean"  # calibration.CONDITIONS: "edge" when the object is cut by the image border
    corr_time_s: float = 0.0  # the error's correlation time (calibration table; 0: white)
    corr_share: float = 0.0  # the share of the covariance correlated over corr_time_s
    visible_fraction: float = 1.0  # share of the silhouette in view: not hidden by the arm nor past the border

    @property
    def flags(self) -> list[str]:
        """Its conditions for a consumer: ``edge`` (cut by the border), ``occluded`` (under ``OCCLUDED_BELOW`` of it
        predicted in view: the arm, the border)."""
        flags = [] if self.condition == "clean" else [self.condition]
        return flags + (["occluded"] if self.visible_fraction < OCCLUDED_BELOW else [])


@dataclass(frozen=True)
class PerceptionResult:
    detection: PixelDetection
    measurement: GroundMeasurement | None  # None: not found (or no usable ground point)
    pan_tilt: PanTiltTarget
    rejected: str | None = None  # why the frame was refused, if it was

    @property
    def found(self) -> bool:
        return self.measurement is not None


class Perception:
    """Frame -> (measurement or not-found, pan/tilt targets). Pure: no clock, no bus (module docstring)."""

    def __init__(
        self,
        intrinsics: Intrinsics,
        geometry: RobotGeometry | None = None,
        config: PerceptionConfig | None = None,
        detector: Detector | None = None,
    ) -> None:
        self.intrinsics = intrinsics
        self.geometry = geometry or RobotGeometry()
        self.config = config or PerceptionConfig()
        self.plane_z = self.geometry.object_size / 2.0 if self.config.plane_z is None else self.config.plane_z
        if detector is None and self.config.camera_mode == "render":
            detector = make_detector(self.config.detector, **self.config.detector_options)
        self.detector = detector
        self.camera = ActiveCamera(intrinsics, self.geometry, self.config.camera)
        self._last_xy: np.ndarray | None = None
        self._last_heading: float | None = None  # the base's, at the last frame (its turn rate for the sweep)
        self.error_model = self._error_model()
        self._arm_bounds = arm_bounds(self.geometry)

    def _error_model(self) -> calibration.ErrorModel | None:
        """The calibration table when it was measured for this camera and detector (module docstring)."""
        c, k = self.config, self.intrinsics
        if c.calibration is None or c.camera_mode != "render":
            return None
        model = calibration.load(c.calibration)
        name = getattr(self.detector, "name", c.detector)  # the detector actually used (one may be passed in)
        return model if model.fits(k.width, k.height, k.fov, name, c.camera_mode) else None

    def reset(self) -> None:
        self.camera.reset()
        self._last_xy = self._last_heading = None
        if self.detector is not None:
            self.detector.reset()

    def process(
        self,
        *,
        robot_pose: Pose2D,
        pan: float,
        tilt: float,
        dt: float,
        image: np.ndarray | bytes | None = None,
        pixel: Pixel | None = None,
        predicted_xy=None,
        predicted_heading: float | None = None,
        cam_pose: CameraPose | None = None,
        arm: ArmReading | None = None,
    ) -> PerceptionResult:
        """One frame: robot pose and head angles at exposure, ``dt`` since the previous frame.

        Render mode reads ``image`` (an RGB array or the frame's raw bytes); model mode reads ``pixel`` (None
        when the object is out of view). ``predicted_xy`` / ``predicted_heading`` are the estimator's object
        position and course at exposure, if it has them. ``cam_pose`` (position, R) is the camera pose at
        exposure when the frame carries it; otherwise it follows from the robot pose and head angles
        (``camera_model.camera_pose``). ``arm``: the arm's joint readings at exposure, for its occlusion.
        """
        pose = camera_pose(robot_pose, pan, tilt, self.geometry) if cam_pose is None else CameraPose(*cam_pose)
        misses = self.camera.misses
        gate_with = predicted_xy if predicted_xy is not None else self._last_xy
        predicted = self._to_pixel(gate_with, pose) if misses < self.config.memory_frames else None
        rejected = None
        try:
            observed = self._observe(image, pixel)
        except ValueError as exc:  # only the frame's own checks: a detector's errors are bugs, not garbage
            detection, rejected = PixelDetection.missing(self._source), str(exc)
        else:
            detection = observed if isinstance(observed, PixelDetection) else self.detector.detect(observed, predicted)
        hidden = _Hidden(robot_pose, arm, predicted_xy, predicted_heading)
        measurement = self._measure(detection, pose, hidden) if detection.found else None
        if measurement is None:
            detection = PixelDetection.missing(detection.detector, detection.score) if detection.found else detection
        else:
            self._last_xy = measurement.xy
        aim = None
        if predicted_xy is not None and misses < self.config.trust_prediction_frames:
            aim = self.camera.aim_at((*np.asarray(predicted_xy, float)[:2], self.plane_z), robot_pose)
        pan_tilt = self.camera.update(detection.pixel, pan, tilt, dt, aim, self._base_turn(robot_pose, dt))
        return PerceptionResult(detection, measurement, pan_tilt, rejected)

    def _base_turn(self, robot_pose: Pose2D, dt: float) -> float:
        """The base's turn rate since the last frame, rad/s (0 for the first frame or dt = 0)."""
        heading, last = float(robot_pose[2]), self._last_heading
        self._last_heading = heading
        return 0.0 if last is None or dt <= 0.0 else wrap_scalar(heading - last) / dt

    @property
    def _source(self) -> str:
        return "model" if self.detector is None else self.detector.name

    def _observe(self, image, pixel) -> np.ndarray | PixelDetection:
        """The checked frame: the image in render mode, the model camera's detection in model mode."""
        if self.config.camera_mode == "model":
            return self._model_detection(pixel)
        if image is None:
            raise ValueError("render mode needs an image, got None")
        k = self.intrinsics
        if isinstance(image, bytes | bytearray | memoryview):
            image = decode_frame(image, k.width, k.height)
        return validate_image(image, k.width, k.height)

    def _model_detection(self, pixel) -> PixelDetection:
        if pixel is None:
            return PixelDetection.missing("model")
        try:
            u, v = (float(c) for c in pixel)
        except (TypeError, ValueError):
            raise ValueError(f"model pixel must be two numbers (u, v), got {pixel!r}") from None
        if not (math.isfinite(u) and math.isfinite(v) and self.intrinsics.contains(u, v)):
            return PixelDetection.missing("model")
        return PixelDetection(True, u, v, 1.0, "model")

    def _to_pixel(self, xy, pose: CameraPose) -> Pixel | None:
        """Where the ground point ``xy`` appears in this frame, if it is in view."""
        if xy is None:
            return None
        point = np.array([*np.asarray(xy, float)[:2], self.plane_z])
        u, v, in_front = project_point(point, self.intrinsics, pose.position, pose.R)
        return (u, v) if in_front and self.intrinsics.contains(u, v) else None

    def _occlusion(self, pose: CameraPose, hidden: _Hidden, seen_xy: np.ndarray) -> Occlusion:
        """What the arm hides and the border cuts of the object where it is predicted (else where it was seen),
        render mode."""
        c = self.config
        if c.camera_mode != "render" or not (c.arm_occlusion or c.edge_correction):
            return NONE
        xy = seen_xy if hidden.predicted_xy is None else np.asarray(hidden.predicted_xy, float)[:2]
        yaw = 0.0 if hidden.predicted_heading is None else hidden.predicted_heading
        k = self.intrinsics
        image = (k.width, k.height) if c.edge_correction else None
        return occlusion(k, pose.position, pose.R, xy, yaw, self.geometry.object_size, self._arm(pose, hidden, xy),
                         image)  # fmt: skip

    def _arm(self, pose: CameraPose, hidden: _Hidden, xy) -> list:
        """The arm's world-frame boxes, or none when it is off, unknown, or cannot be on a ray to ``xy``."""
        if hidden.arm is None or not self.config.arm_occlusion:
            return []
        x, y, heading = hidden.robot_pose
        g = self.geometry
        mount = (x + g.mount_x * math.cos(heading), y + g.mount_x * math.sin(heading))
        if beyond_the_arm(pose.position, xy, g.object_radius, mount, *self._arm_bounds):
            return []  # the common case, the object out beyond the arm: nothing to project
        return [in_world(b, hidden.robot_pose) for b in arm_boxes(g, *hidden.arm)]

    def _corrected(self, detection: PixelDetection, pose: CameraPose, occ: Occlusion):
        """The ground point of the detected pixel moved by ``occ``'s correction; None if there is none."""
        du, dv = occ.correction
        if du == 0.0 and dv == 0.0:
            return None
        return pixel_to_ground(detection.u + du, detection.v + dv, self.intrinsics, pose.position, pose.R,
                               self.plane_z)  # fmt: skip

    def _ground(self, detection: PixelDetection, pose: CameraPose, hidden: _Hidden):
        """(ground point, occlusion, the correction's covariance) of the detected centroid (module docstring)."""
        hit = pixel_to_ground(detection.u, detection.v, self.intrinsics, pose.position, pose.R, self.plane_z)
        if hit is None:
            return None, NONE, np.zeros((2, 2))
        occ = self._occlusion(pose, hidden, hit.xy)
        moved = self._corrected(detection, pose, occ)
        if moved is None:
            return hit, occ, np.zeros((2, 2))
        for _ in range(POSE_ITERATIONS if hidden.predicted_xy is None else 0):  # posed at the uncorrected point
            again = self._occlusion(pose, hidden, moved.xy)  # pose it again where the correction put it
            point = self._corrected(detection, pose, again)
            if point is None:
                break
            occ, moved, step = again, point, float(np.hypot(*(point.xy - moved.xy)))
            if step < POSE_TOLERANCE_M:
                break
        shift = self.config.occlusion_share * (moved.xy - hit.xy)
        return moved, occ, np.outer(shift, shift)

    def _measure(self, detection: PixelDetection, pose: CameraPose, hidden: _Hidden) -> GroundMeasurement | None:
        hit, occ, correction_cov = self._ground(detection, pose, hidden)
        if hit is None:
            return None
        range_m = float(np.hypot(*(hit.xy - pose.position[:2])))
        if range_m > self.config.max_range:
            return None
        c, k = self.config, self.intrinsics
        distance = float(np.linalg.norm([*(hit.xy - pose.position[:2]), self.plane_z - pose.position[2]]))
        half = calibration.half_extent_px(k.fx, self.geometry.object_size, distance)
        condition = calibration.condition(detection.u, detection.v, k.width, k.height, half)
        model = self.error_model
        if model is None:
            covariance = ground_covariance(hit.J, c.pixel_sigma) + c.floor_sigma**2 * np.eye(2)
            corr = (0.0, 0.0)
        else:
            covariance = model.covariance(range_m, hit.xy - pose.position[:2], condition)
            corr = (model.corr_time_s, model.corr_share)
        return GroundMeasurement(
            hit.xy, covariance + correction_cov, (detection.u, detection.v), detection.score, detection.detector,
            range_m, condition, *corr, occ.visible_fraction,
        )  # fmt: skip


class _Hidden(NamedTuple):
    """What the occlusion prediction needs of a frame besides its camera pose."""

    robot_pose: Pose2D
    arm: ArmReading | None
    predicted_xy: object
    predicted_heading: float | None
