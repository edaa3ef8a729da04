"""Every message of the dataflow, as typed msgspec Structs (the wire contract).

Conventions (docs/architecture.md): SI units, radians, world frame x east / y north / z up (REP 103), angles from +x.
Every message carries ``tick`` (control period index), ``stamp`` (sim seconds of the data it describes, e.g. the
camera exposure), ``source`` (the publishing service) and ``schema`` (the wire schema version). On the wire each
struct is a MessagePack map keyed by field name, so any MessagePack client can read it.

Optional numbers are ``None`` rather than NaN: NaN never travels. Fields listed in a struct's ``_finite`` are
checked on construction and on decode, so a NaN or infinity is rejected with the field's name.
"""

from __future__ import annotations

import math
from typing import Annotated, ClassVar, Literal

import msgspec

SCHEMA_VERSION = 1

NonNegInt = Annotated[int, msgspec.Meta(ge=0)]
Vec3 = Annotated[list[float], msgspec.Meta(min_length=3, max_length=3)]
Mat3 = Annotated[list[float], msgspec.Meta(min_length=9, max_length=9)]  # row-major 3x3
Mat2 = Annotated[list[float], msgspec.Meta(min_length=4, max_length=4)]  # row-major 2x2
Pixel = Annotated[list[float], msgspec.Meta(min_length=2, max_length=2)]  # (u, v)


class Message(msgspec.Struct, kw_only=True):
    """Envelope fields shared by every message."""

    tick: NonNegInt
    stamp: float
    source: str
    schema: int = SCHEMA_VERSION

    _finite: ClassVar[tuple[str, ...]] = ()

    def __post_init__(self) -> None:
        if self.schema != SCHEMA_VERSION:
            raise ValueError(f"schema {self.schema} is not the supported version {SCHEMA_VERSION} - at `$.schema`")
        for name in ("stamp", *self._finite):
            _require_finite(name, getattr(self, name))


def _require_finite(name: str, value: object) -> None:
    if value is None:
        return
    values = value if isinstance(value, list) else [value]
    for i, x in enumerate(values):
        if isinstance(x, float) and not math.isfinite(x):
            where = f"$.{name}[{i}]" if isinstance(value, list) else f"$.{name}"
            raise ValueError(f"{x} is not a finite number - at `{where}`")


# ---------------------------------------------------------------- world ----------------------------------------


class Clock(Message, kw_only=True):
    """Tick k has begun at sim time ``stamp`` = k * tick_s."""

    tick_s: float
    mode: Literal["lockstep", "realtime"]
    time_limit_s: float


class RobotState(Message, kw_only=True):
    """What the robot's own drivers report: odometry pose (axle midpoint), speeds, joint readings.

    ``cmd_exposure_stamp`` is the camera exposure behind the wheel command now applied and ``cmd_received_stamp``
    the sim time it reached the world: their difference is the exposure-to-actuation latency. ``cmd_stamp`` is
    that command's own stamp (when its sender sent it): ``cmd_received_stamp - cmd_stamp`` is the command link's
    latency, from which the planner predicts where the robot will be when its next command takes effect. The
    ``arm_cmd_*`` pair says the same of the arm command now applied.
    """

    x: float
    y: float
    heading: float
    v: float
    omega: float
    wheel_left: float
    wheel_right: float
    pan: float
    tilt: float
    arm: list[float]
    gripper: float  # opening between the fingers, m
    cmd_exposure_stamp: float | None = None
    cmd_received_stamp: float | None = None
    cmd_stamp: float | None = None
    arm_cmd_stamp: float | None = None
    arm_cmd_received_stamp: float | None = None
    clipped: int = 0  # wheel commands clipped to the limits so far
    beam: bool = False  # the gripper's beam-break sensor: something is between the fingers

    _finite: ClassVar[tuple[str, ...]] = ("x", "y", "heading", "v", "omega", "pan", "tilt", "arm")


class CameraFrame(Message, kw_only=True):
    """One camera exposure at ``stamp``.

    Pixel convention ``opencv``: u = column, v = row, integer coordinates at pixel centres.
    ``cam_rot`` maps camera-frame vectors (x right, y down, z forward) into the world frame.
    ``mode`` "render": ``image`` holds ``height * width * 3`` RGB bytes; "model": ``image`` is empty and
    ``projected`` is the object's projected centre with pixel noise, or None when it is out of view.
    """

    mode: Literal["render", "model"]
    width: int
    height: int
    encoding: Literal["rgb8", "none"]
    image: bytes
    fx: float
    fy: float
    cx: float
    cy: float
    pixel_convention: Literal["opencv"] = "opencv"
    pan: float
    tilt: float
    cam_pos: Vec3
    cam_rot: Mat3
    robot_pose: Vec3  # x, y, heading at exposure
    projected: Pixel | None = None

    _finite: ClassVar[tuple[str, ...]] = ("fx", "fy", "cx", "cy", "cam_pos", "cam_rot", "robot_pose")


class Truth(Message, kw_only=True):
    """Ground truth, for recording and evaluation only: no service subscribes to it."""

    object_x: float
    object_y: float
    object_heading: float
    object_speed: float
    object_turn_rate: float
    robot_x: float
    robot_y: float
    robot_heading: float
    robot_v: float
    robot_omega: float
    wheel_left: float  # the wheel speeds actually applied this tick (after clipping)
    wheel_right: float
    captured: bool
    object_pixel: Pixel | None = None  # segmentation-mask centroid (render) or exact projection (model)


class Event(Message, kw_only=True):
    """Episode events: ``start``, ``capture`` (with place), ``end`` (with reason), ``failure``."""

    kind: Literal["start", "capture", "end", "failure"]
    reason: str = ""
    captured: bool = False
    x: float | None = None
    y: float | None = None


# ---------------------------------------------------------------- services -------------------------------------


class Detection(Message, kw_only=True):
    """One per camera frame, found or not; ``stamp`` is the frame's exposure time.

    ``flags``: conditions under which the measurement is less trustworthy, its covariance already inflated for
    them (``"edge"``: the object is cut by the image border). ``corr_time_s`` / ``corr_share``: ``corr_share`` of
    ``cov`` is an error correlated over ``corr_time_s`` (perception's calibration); 0 when it is white. Defaults
    keep older payloads decoding.
    """

    found: bool
    detector: str
    score: float = 0.0
    u: float | None = None
    v: float | None = None
    x: float | None = None  # ground-plane position of the object's centre
    y: float | None = None
    cov: Mat2 | None = None  # 2x2 covariance of (x, y), row-major
    flags: list[str] = []
    corr_time_s: Annotated[float, msgspec.Meta(ge=0)] = 0.0
    corr_share: Annotated[float, msgspec.Meta(ge=0, le=1)] = 0.0

    _finite: ClassVar[tuple[str, ...]] = ("score", "u", "v", "x", "y", "cov", "corr_time_s", "corr_share")


class PanTiltCmd(Message, kw_only=True):
    pan: float
    tilt: float

    _finite: ClassVar[tuple[str, ...]] = ("pan", "tilt")


class Estimate(Message, kw_only=True):
    """The object's state predicted to ``stamp`` (the current tick) and its predicted path.

    state = [x, y, heading, speed, turn_rate] (paper eq. 9-13); ``cov`` is 5x5 row-major; both are empty when
    there is no track (status none or lost).
    ``exposure_stamp`` is the exposure of the newest detection applied (carried on for latency accounting).
    ``counters``: the estimator's running totals (gated_out, filter_errors, refused, ...), for the report.
    """

    status: Literal["none", "tentative", "tracking", "coasting", "lost"]
    state: list[float]
    cov: list[float]
    nis: float | None = None
    last_measurement_stamp: float | None = None
    exposure_stamp: float | None = None
    path_t: list[float] = []
    path_x: list[float] = []
    path_y: list[float] = []
    counters: dict[str, int] = {}

    _finite: ClassVar[tuple[str, ...]] = ("state", "cov", "nis", "path_t", "path_x", "path_y")


class WheelCmd(Message, kw_only=True):
    left: float
    right: float
    exposure_stamp: float | None = None

    _finite: ClassVar[tuple[str, ...]] = ("left", "right")


class Plan(Message, kw_only=True):
    mode: Literal["search", "rotate", "curve", "straight", "capture"]
    planner: str
    v: float
    omega: float
    speed: float  # the cosine-law speed V of eq. 32 (or the commanded speed)
    curvature: float
    heading_target: float | None = None
    intercept_x: float | None = None
    intercept_y: float | None = None
    intercept_t: float | None = None


class ArmCmd(Message, kw_only=True):
    joints: list[float]
    gripper: float  # target opening between the fingers, m

    _finite: ClassVar[tuple[str, ...]] = ("joints", "gripper")


class CaptureStatus(Message, kw_only=True):
    phase: Literal["idle", "reach", "grasp", "holding", "missed"]
    attempts: int = 0


# ---------------------------------------------------------------- runtime --------------------------------------


class NodeStats(Message, kw_only=True):
    """A service's counters, answered on its ``stats`` queryable."""

    published: dict[str, int]
    received: dict[str, int]
    rejected: dict[str, int]
    dropped_by_faults: dict[str, int]
    delayed_by_faults: dict[str, int] = {}
    duplicated_by_faults: dict[str, int] = {}
    steps: int = 0
