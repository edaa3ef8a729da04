"""Perception: find the object in each frame, keep it centred, and turn the pixel into a ground measurement.

Pure algorithm (no bus, no clock, no pybullet); ``node.py`` binds it to zenoh. Modules:

- ``frames``: decode and validate camera frames (garbage -> ValueError).
- ``detection``: ``PixelDetection``, the one result of every detector, and the ``Detector`` interface.
- ``colour_blob``, ``representative_blocks``, ``detectors``: the detectors and ``make_detector(name, **cfg)``.
- ``camera_model``: intrinsics, the pan/tilt head's kinematics, pointing.
- ``ground``: pixel ray, ray/plane intersection with its Jacobian, covariance, projection.
- ``active_camera``: pan/tilt tracking and search.
- ``pipeline``: ``Perception.process``, tying them together.
- ``synthetic``: rendered test images with the object at known sub-pixel positions.
"""

from services.common.camera import Intrinsics

from .active_camera import ActiveCamera, ActiveCameraConfig, PanTiltTarget
from .camera_model import CameraPose, camera_pose, pan_tilt_towards
from .detectors import (
    BlockConfig,
    ColourBlobConfig,
    ColourBlobDetector,
    Detector,
    PixelDetection,
    RepresentativeBlockDetector,
    make_detector,
)
from .ground import GroundPoint, ground_covariance, pixel_ray, pixel_to_ground, project_point
from .images import decode_frame, validate_image
from .pipeline import GroundMeasurement, Perception, PerceptionConfig, PerceptionResult

__all__ = [
    "ActiveCamera",
    "ActiveCameraConfig",
    "BlockConfig",
    "CameraPose",
    "ColourBlobConfig",
    "ColourBlobDetector",
    "Detector",
    "GroundMeasurement",
    "GroundPoint",
    "Intrinsics",
    "PanTiltTarget",
    "Perception",
    "PerceptionConfig",
    "PerceptionResult",
    "PixelDetection",
    "RepresentativeBlockDetector",
    "camera_pose",
    "decode_frame",
    "ground_covariance",
    "make_detector",
    "pan_tilt_towards",
    "pixel_ray",
    "pixel_to_ground",
    "project_point",
    "validate_image",
]
