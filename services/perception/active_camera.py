"""The active camera (paper section 2): pan/tilt targets that keep the object at the image centre.

**Track.** The detected pixel's ray ``r = K^-1 (u, v, 1)`` is expressed in the robot base frame at the current
head angles, ``d = R_head(pan, tilt) r``; the angles that would put it on the optical axis are
``pan* = atan2(d_y, d_x)``, ``tilt* = atan2(d_z, |d_xy|)`` (exact at any tilt, unlike ``du / fx``, which
only holds near the horizon). The command is proportional: ``target = current + gain * (angle* - current)``
(pan error wrapped to [-pi, pi)); ``gain < 1`` because the pixel is one frame old by the time the joints move.

**Lost.** For ``hold_frames`` frames after the object was last seen the head holds still (a missed detection
is more often a bad frame than a lost object; before the first detection there is nothing to hold on to, so the
search starts at once). After that, when the caller has a prediction of where the object is (the estimator's),
the head points there; without one it sweeps: tilt at ``search_tilt`` (looking down to see the floor ahead from
about 0.25 m to the horizon; beside the base, the base hides the floor near it: docs/perception.md), pan at
``sweep_speed`` (the joints' full speed), first towards the side the object was last seen drifting to, or,
after pointing at a prediction, on the way the head was turning to it (a prediction behind a pan limit is
reached the long way round; a sweep that turned back would undo that). Any detection ends the search.

**At a pan limit** the sweep turns back, unless the base is turning the sweep's way (``base_turn``, faster than
``hold_turn``): then the head holds at the limit and the base carries the camera on round. Turning back would
take the base's rate from the pan's, so that the camera's direction in the world went back over the bearings it
had just looked at (1.33 - 2.0 rad/s for the paper's robot, whose search turns the base at 1.33 rad/s); held,
it goes on at the base's 1.33. With the planner's search turn (planner/stages/search_turn.py) the camera's
direction in the world sweeps at 3.3 rad/s until the pan reaches its limit (1.5 s) and at 1.33 rad/s after,
so it has looked everywhere 1.55 s into a search, against 1.8 s at 1.5 rad/s turning back (the base at its full
turn rate from the start; the base's own spin-up adds a little to both in a run).

**Limits.** Every target lies within the joint ranges, and within ``pan_tilt_speed * dt`` of the current
angles, so the command is one the joints can follow within the frame. Deterministic: no clock reads, ``dt``
is supplied.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from services.common.camera import Intrinsics
from services.common.geometry import RobotGeometry
from services.common.planar import wrap_scalar

from .camera_model import Pose2D, direction_angles, head_rotation, pan_tilt_towards
from .detection import Pixel
from .ground import pixel_ray


@dataclass(frozen=True)
class PanTiltTarget:
    pan: float  # rad
    tilt: float  # rad
    mode: str  # "track" | "hold" | "point" | "search"


@dataclass(frozen=True)
class ActiveCameraConfig:
    gain: float = 0.6  # fraction of the angular error taken out per frame
    hold_frames: int = 3  # missed frames before pointing at the prediction or sweeping
    search_tilt: float = math.radians(-25.0)
    sweep_speed: float = 2.0  # rad/s, at most the joints' speed (RobotGeometry.pan_tilt_speed: all of it)
    limit_tolerance: float = 0.05  # rad: the sweep turns back (or holds) this close to a pan limit
    hold_turn: float = 0.3  # rad/s: a base turning the sweep's way faster than this keeps the head at the limit


class ActiveCamera:
    """Pan/tilt controller: track, hold, point at a prediction, sweep (see the module docstring)."""

    def __init__(
        self, intrinsics: Intrinsics, geometry: RobotGeometry | None = None, config: ActiveCameraConfig | None = None
    ) -> None:
        self.intrinsics = intrinsics
        self.geometry = geometry or RobotGeometry()
        self.config = config or ActiveCameraConfig()
        self.reset()

    def reset(self) -> None:
        self._misses = 0
        self._seen = False  # any detection yet (until then a miss is not a bad frame: nothing to hold on to)
        self._last_side = 1.0  # +1: the object was last drifting left (positive pan)
        self._sweep_dir: float | None = None

    @property
    def misses(self) -> int:
        """Consecutive frames without a detection."""
        return self._misses

    def update(
        self,
        pixel: Pixel | None,
        pan: float,
        tilt: float,
        dt: float,
        aim: tuple[float, float] | None = None,
        base_turn: float = 0.0,
    ) -> PanTiltTarget:
        """Targets for this frame from the detection ``pixel`` (None: not seen) at the head angles of the frame.

        ``aim`` = (pan, tilt) of a predicted object position (see ``aim_at``), used once the object has been
        missing for more than ``hold_frames`` frames, instead of sweeping. ``base_turn``: the base's turn rate
        since the last frame, rad/s (positive: left), which decides what a sweep does at a pan limit.
        """
        if dt < 0:
            raise ValueError(f"dt must be >= 0, got {dt}")
        if pixel is not None:
            return self._track(pixel, pan, tilt, dt)
        self._misses += 1
        if self._seen and self._misses <= self.config.hold_frames:
            return self._command(pan, tilt, pan, tilt, dt, "hold")
        if aim is not None:
            self._sweep_dir = None
            target = self._command(aim[0], aim[1], pan, tilt, dt, "point")
            if target.pan != pan:  # a sweep after the prediction ends goes on the way the head was turning
                self._last_side = math.copysign(1.0, target.pan - pan)
            return target
        return self._sweep(pan, tilt, dt, base_turn)

    def aim_at(self, point, robot_pose: Pose2D) -> tuple[float, float]:
        """Head angles that centre the world ``point`` (x, y, z) seen from ``robot_pose``."""
        return pan_tilt_towards(point, robot_pose, self.geometry)

    def point_at(self, point, robot_pose: Pose2D, pan: float, tilt: float, dt: float) -> PanTiltTarget:
        """Targets towards the world ``point`` within the joint limits and speed (leaves the search state)."""
        want_pan, want_tilt = self.aim_at(point, robot_pose)
        return self._command(want_pan, want_tilt, pan, tilt, dt, "point")

    def _track(self, pixel: Pixel, pan: float, tilt: float, dt: float) -> PanTiltTarget:
        self._misses, self._seen = 0, True
        self._sweep_dir = None
        ray = head_rotation(pan, tilt) @ pixel_ray(pixel[0], pixel[1], self.intrinsics)
        want_pan, want_tilt = direction_angles(ray)
        pan_error = wrap_scalar(want_pan - pan)
        if pan_error != 0.0:
            self._last_side = math.copysign(1.0, pan_error)
        gain = self.config.gain
        return self._command(pan + gain * pan_error, tilt + gain * (want_tilt - tilt), pan, tilt, dt, "track")

    def _sweep(self, pan: float, tilt: float, dt: float, base_turn: float) -> PanTiltTarget:
        limit, c = self.geometry.pan_limit, self.config
        if self._sweep_dir is None:
            self._sweep_dir = self._last_side
        if self._sweep_dir * pan >= limit - c.limit_tolerance:
            if self._sweep_dir * base_turn > c.hold_turn:  # the base carries the camera on: hold at the limit
                return self._command(self._sweep_dir * limit, c.search_tilt, pan, tilt, dt, "search")
            self._sweep_dir = -self._sweep_dir  # at the end stop: come back across
        step = min(c.sweep_speed, self.geometry.pan_tilt_speed) * dt
        return self._command(pan + self._sweep_dir * step, c.search_tilt, pan, tilt, dt, "search")

    def _command(self, want_pan: float, want_tilt: float, pan: float, tilt: float, dt: float, mode: str):
        g = self.geometry
        step = g.pan_tilt_speed * dt

        def limited(want: float, now: float, lo: float, hi: float) -> float:
            want = float(np.clip(want, lo, hi))
            return float(np.clip(now + np.clip(want - now, -step, step), lo, hi))

        return PanTiltTarget(
            limited(want_pan, pan, -g.pan_limit, g.pan_limit), limited(want_tilt, tilt, g.tilt_min, g.tilt_max), mode
        )
