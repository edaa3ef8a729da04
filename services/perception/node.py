"""The perception process: camera frames in, one Detection and one pan/tilt command out per step.

The intrinsics come with every frame (the camera is calibrated by the world that owns it), so the pipeline is
built on the first frame and rebuilt if they ever change. A frame whose image is garbage (wrong size, empty)
is refused by the pipeline with a reason: it is counted, logged once, and published as "not found".

The previous tick's estimate (a lagged input, see deploy/graph.toml) is read at each frame's exposure time to
gate the detector and to aim the camera while the object is out of sight.

In lockstep a step always publishes one detection: when faults held back or dropped this tick's frame there is
nothing new to report, and a not-found detection stamped now (``detector = "none"``) says exactly that.
"""

from __future__ import annotations

import logging

import numpy as np

from messages import CameraFrame, Detection, PanTiltCmd
from services.common.arm_body import ArmReading
from services.common.camera import Intrinsics
from services.common.forecast import CONFIRMED_STATUSES, ObjectPath, TargetForecast
from services.runtime.node import Inbox, Latest, RunContext, run_service

from . import calibration
from .pipeline import Perception, PerceptionConfig, PerceptionResult

log = logging.getLogger("capture.perception")


def predicted_at(estimate, stamp: float) -> tuple[np.ndarray, float] | None:
    """The estimator's predicted object position and course at ``stamp`` (the exposure); None without a track."""
    forecast = TargetForecast.from_estimate(estimate, CONFIRMED_STATUSES)
    if forecast is None:
        return None
    xy, heading = ObjectPath.from_forecast(forecast, stamp).at(stamp)
    return xy, float(heading)


def intrinsics_of(frame: CameraFrame) -> Intrinsics:
    return Intrinsics.from_calibration(frame.width, frame.height, frame.fx, frame.fy, frame.cx, frame.cy)


class PerceptionStep:
    def __init__(self, ctx: RunContext):
        sc = ctx.scenario
        self.source = ctx.service
        self.geometry = sc.geometry
        self.config = PerceptionConfig(
            camera_mode=sc.camera.mode,
            detector=sc.perception.detector,
            pixel_sigma=sc.perception.pixel_sigma_px,
            floor_sigma=sc.perception.floor_sigma_m,
            calibration=str(calibration.DEFAULT_PATH) if sc.perception.calibrated_covariance else None,
            arm_occlusion=sc.perception.arm_occlusion,
            edge_correction=sc.perception.edge_correction,
        )
        self.pipeline: Perception | None = None
        self.intrinsics: Intrinsics | None = None
        self.last_stamp: float | None = None
        self.pan_tilt: tuple[float, float] | None = None
        self.refused = 0
        self.latest = Latest()

    def __call__(self, tick: int, now: float, inbox: Inbox) -> dict:
        self.latest.update(inbox)
        detection = None
        for frame in inbox.get("camera", []):
            detection = self._process(frame, predicted_at(self.latest.get("estimate"), frame.stamp) or (None, None))
        if detection is None:
            return self.fallback(tick, now)
        return {"detection": detection, "pan_tilt_cmd": self._pan_tilt_cmd(tick, now)}

    def fallback(self, tick: int, now: float) -> dict:
        """Nothing seen, the camera held where it is aimed: a step without a frame, or one that failed."""
        nothing = Detection(tick=tick, stamp=now, source=self.source, found=False, detector="none")
        return {"detection": nothing, "pan_tilt_cmd": self._pan_tilt_cmd(tick, now)}

    def refused_inputs(self) -> dict[str, int]:
        return {"camera": self.refused}

    def _pan_tilt_cmd(self, tick: int, now: float) -> PanTiltCmd:
        pan, tilt = self.pan_tilt if self.pan_tilt is not None else (0.0, 0.0)
        return PanTiltCmd(tick=tick, stamp=now, source=self.source, pan=pan, tilt=tilt)

    def _pipeline_for(self, frame: CameraFrame) -> Perception:
        k = intrinsics_of(frame)
        if self.pipeline is None or k != self.intrinsics:
            self.pipeline, self.intrinsics = Perception(k, self.geometry, self.config), k
        return self.pipeline

    def _process(self, frame: CameraFrame, predicted) -> Detection:
        pipeline = self._pipeline_for(frame)
        dt = 0.0 if self.last_stamp is None else max(0.0, frame.stamp - self.last_stamp)
        self.last_stamp = frame.stamp
        cam_pose = (np.asarray(frame.cam_pos), np.asarray(frame.cam_rot).reshape(3, 3))
        result = pipeline.process(
            robot_pose=tuple(frame.robot_pose), pan=frame.pan, tilt=frame.tilt, dt=dt,
            image=frame.image if frame.mode == "render" else None,
            pixel=tuple(frame.projected) if frame.projected is not None else None, cam_pose=cam_pose,
            predicted_xy=predicted[0], predicted_heading=predicted[1], arm=ArmReading.of(frame),
        )  # fmt: skip
        if result.rejected is not None:
            self.refused += 1
            if self.refused == 1:
                log.warning("refused a camera frame (counted, logged once): %s", result.rejected)
        self.pan_tilt = (result.pan_tilt.pan, result.pan_tilt.tilt)
        return self._detection(frame, result)

    def _detection(self, frame: CameraFrame, result: PerceptionResult) -> Detection:
        d, m = result.detection, result.measurement
        common = dict(tick=frame.tick, stamp=frame.stamp, source=self.source, detector=d.detector or "none",
                      robot_pose=[float(c) for c in frame.robot_pose])  # fmt: skip
        if m is None:
            return Detection(found=False, score=float(d.score), **common)
        return Detection(
            found=True, score=float(m.score), u=float(m.pixel[0]), v=float(m.pixel[1]), x=float(m.xy[0]),
            y=float(m.xy[1]), cov=[float(c) for c in np.asarray(m.covariance).ravel()],
            flags=m.flags, corr_time_s=float(m.corr_time_s),
            corr_share=float(m.corr_share), **common,
        )  # fmt: skip


STEP = PerceptionStep  # the algorithm's binding: the node serves it (main), an in-process replay steps it


def main(ctx: RunContext) -> int:
    return run_service(ctx, STEP)
