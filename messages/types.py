"""Every message of the dataflow, as typed msgspec Structs (the wire contract).

Conventions (docs/architecture.md): SI units, radians, world frame x east / y north / z up (REP 103), angles from +x.
Every message carries ``tick`` (control period index), ``stamp`` (sim seconds of the data it describes, e.g. the
camera exposure), ``source`` (the publishing service) and ``schema`` (the wire schema version). On the wire each
struct is a MessagePack map keyed by field name, so any MessagePack client can read it.

No payload may crash a receiver, so every field is range-checked on decode (and on construction), and a bad one
is a ValueError naming it (the codec turns that into its MessageError):

- every float, alone or in a list, is finite and within +-``MAX_REAL`` (1e6: seconds, metres, m/s, radians; a
  struct may widen a field in ``_bounds``, e.g. covariances); a time of 1e308 would overflow a tick computation;
- ticks are integers in [0, ``MAX_TICK``], sizes and counts are bounded, strings and lists have a maximum length;
- shapes that depend on other fields are checked in ``_check``: an Estimate's state and covariance per status,
  equal-length path arrays, a rendered frame's byte count against width * height * 3, a detection's position and
  covariance together.

Optional numbers are ``None`` rather than NaN: NaN never travels.
"""

from __future__ import annotations

import math
from typing import Annotated, ClassVar, Literal

import msgspec

SCHEMA_VERSION = 1

MAX_REAL = 1e6  # |float| bound of every physical value (s, m, m/s, rad, px)
MAX_VARIANCE = 1e12  # covariance entries: (1e6)^2
MAX_TICK = 10**9  # a billion control periods: 58 days at 5 ms
MAX_COUNT = 2**53  # counters
MAX_SIDE = 8192  # image width and height, px
MAX_PATH = 10_000  # samples of a predicted path
MAX_PLAN_PATH = 64  # samples of the planner's robot path (about 2.5 s at 0.1 s)
MAX_NAME = 64  # service, detector and planner names
MAX_TEXT = 4096  # free text (event reasons)

NonNegInt = Annotated[int, msgspec.Meta(ge=0, le=MAX_COUNT)]
Tick = Annotated[int, msgspec.Meta(ge=0, le=MAX_TICK)]
Side = Annotated[int, msgspec.Meta(ge=1, le=MAX_SIDE)]
Name = Annotated[str, msgspec.Meta(max_length=MAX_NAME)]
Text = Annotated[str, msgspec.Meta(max_length=MAX_TEXT)]
Vec3 = Annotated[list[float], msgspec.Meta(min_length=3, max_length=3)]
Mat3 = Annotated[list[float], msgspec.Meta(min_length=9, max_length=9)]  # row-major 3x3
Mat2 = Annotated[list[float], msgspec.Meta(min_length=4, max_length=4)]  # row-major 2x2
Pixel = Annotated[list[float], msgspec.Meta(min_length=2, max_length=2)]  # (u, v)
Joints = Annotated[list[float], msgspec.Meta(max_length=16)]
Series = Annotated[list[float], msgspec.Meta(max_length=MAX_PATH)]
PlanSeries = Annotated[list[float], msgspec.Meta(max_length=MAX_PLAN_PATH)]


class Message(msgspec.Struct, kw_only=True):
    """Envelope fields shared by every message."""

    tick: Tick
    stamp: float
    source: Name
    schema: int = SCHEMA_VERSION
    seq: NonNegInt = 0  # the publisher's count on this topic, from 1 (set as it publishes; 0: not stamped)

    #: field -> largest magnitude allowed, where it is not MAX_REAL
    _bounds: ClassVar[dict[str, float]] = {}
    #: fields that measure the wall clock (a benchmark figure): they differ between two runs of the same seed
    _wall_clock: ClassVar[tuple[str, ...]] = ()

    def __post_init__(self) -> None:
        if self.schema != SCHEMA_VERSION:
            raise ValueError(f"schema {self.schema} is not the supported version {SCHEMA_VERSION} - at `$.schema`")
        for name in self.__struct_fields__:
            _check_real(name, getattr(self, name), self._bounds.get(name, MAX_REAL))
        self._check()

    def _check(self) -> None:
        """Checks across fields (raise ValueError ending in "- at `$.<field>`")."""

    def content(self) -> dict:
        """What the message says, as plain data: every field but the publisher's ``seq`` (set on the way out) and
        the wall-clock ones. Two lockstep runs of one seed give equal contents topic by topic, tick by tick."""
        data = msgspec.to_builtins(self)
        for name in ("seq", *self._wall_clock):
            data.pop(name, None)
        return data


def _check_real(name: str, value: object, bound: float) -> None:
    """Every float of a float or list-of-floats field is finite and within +-bound.

    A list is passed by min, max and fsum, which run in C (an estimate's forecast path is ~500 floats, checked at
    every publish and every decode); only a list they do not pass is walked, to name the element."""
    if isinstance(value, float):
        if not -bound <= value <= bound:  # False for NaN too
            raise ValueError(_out_of_range(value, bound) + f" - at `$.{name}`")
    elif isinstance(value, list) and value:
        if _within(value, bound):
            return
        for i, x in enumerate(value):
            if isinstance(x, float) and not -bound <= x <= bound:
                raise ValueError(_out_of_range(x, bound) + f" - at `$.{name}[{i}]`")


def _within(values: list, bound: float) -> bool:
    """True when every element is a number in [-bound, bound]: fsum is NaN when one is NaN or infinite."""
    try:
        return -bound <= min(values) and max(values) <= bound and math.isfinite(math.fsum(values))
    except (TypeError, OverflowError):  # not numbers (a list of names): walked element by element
        return False


def _out_of_range(x: float, bound: float) -> str:
    if not math.isfinite(x):
        return f"{x} is not a finite number"
    return f"{x:g} is out of range [-{bound:g}, {bound:g}]"


def _bad(field: str, reason: str) -> ValueError:
    return ValueError(f"{reason} - at `$.{field}`")


# ---------------------------------------------------------------- world ----------------------------------------


class Clock(Message, kw_only=True):
    """Tick k has begun at sim time ``stamp`` = k * tick_s."""

    tick_s: float
    mode: Literal["lockstep", "realtime"]
    time_limit_s: float

    def _check(self) -> None:
        if not self.tick_s > 0:
            raise _bad("tick_s", f"must be > 0, got {self.tick_s}")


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
    arm: Joints
    gripper: float  # opening between the fingers, m
    cmd_exposure_stamp: float | None = None
    cmd_received_stamp: float | None = None
    cmd_stamp: float | None = None
    arm_cmd_stamp: float | None = None
    arm_cmd_received_stamp: float | None = None
    clipped: NonNegInt = 0  # wheel commands clipped to the limits so far
    beam: bool = False  # the gripper's beam-break sensor: something is between the fingers


class CameraFrame(Message, kw_only=True):
    """One camera exposure at ``stamp``.

    Pixel convention ``opencv``: u = column, v = row, integer coordinates at pixel centres.
    ``cam_rot`` maps camera-frame vectors (x right, y down, z forward) into the world frame.
    ``mode`` "render": ``image`` holds ``height * width * 3`` RGB bytes, or none at all in a recording made
    without images; "model": ``image`` is empty and ``projected`` is the object's projected centre with pixel
    noise, or None when it is out of view. ``arm`` (q1, q2, q3, rad) and ``gripper`` (the finger opening, m) are
    the arm's joint readings at the exposure, as an image is stamped with the joint states of its robot: what
    perception needs to know which part of the object the arm hides. Empty / None when not known.
    """

    mode: Literal["render", "model"]
    width: Side
    height: Side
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
    arm: Joints = []
    gripper: float | None = None

    def _check(self) -> None:
        n = len(self.image)
        if self.mode == "render" and n not in (0, self.width * self.height * 3):
            raise _bad("image", f"{n} bytes, but width * height * 3 = {self.width * self.height * 3}")
        if self.mode == "model" and n:
            raise _bad("image", f"a model-mode frame carries no image, got {n} bytes")
        for name in ("fx", "fy"):
            if not getattr(self, name) > 0:
                raise _bad(name, f"focal length must be > 0, got {getattr(self, name)}")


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
    object_contact: bool = False  # the robot (any link) touches the object at the end of this tick


class Event(Message, kw_only=True):
    """Episode events: ``start``, ``capture`` (with place), ``end`` (with reason), ``failure``."""

    kind: Literal["start", "capture", "end", "failure"]
    reason: Text = ""
    captured: bool = False
    x: float | None = None
    y: float | None = None


# ---------------------------------------------------------------- services -------------------------------------


class Detection(Message, kw_only=True):
    """One per camera frame, found or not; ``stamp`` is the frame's exposure time.

    The ground-plane position comes whole: ``x`` and ``y`` together, ``cov`` only with them.
    ``flags``: conditions under which the measurement is less trustworthy, its covariance already inflated for
    them (``"edge"``: the object is cut by the image border; ``"occluded"``: under 98 % of it predicted in view,
    past the border or behind the arm, its point corrected for that). ``corr_time_s`` / ``corr_share``:
    ``corr_share`` of ``cov`` is an error correlated over ``corr_time_s`` (perception's calibration); 0 when it is
    white.
    ``robot_pose``: the observer's pose (x, y, heading) at the exposure, as a tracker's detection carries its
    sensor platform's pose (the estimator uses it to tell when the robot may be pushing the object); None when
    not known. Defaults keep older payloads decoding.
    """

    found: bool
    detector: Name
    score: float = 0.0
    u: float | None = None
    v: float | None = None
    x: float | None = None  # ground-plane position of the object's centre
    y: float | None = None
    cov: Mat2 | None = None  # 2x2 covariance of (x, y), row-major
    flags: Annotated[list[Name], msgspec.Meta(max_length=8)] = []
    corr_time_s: Annotated[float, msgspec.Meta(ge=0, le=MAX_REAL)] = 0.0
    corr_share: Annotated[float, msgspec.Meta(ge=0, le=1)] = 0.0
    robot_pose: Vec3 | None = None  # x, y, heading of the robot at the exposure

    _bounds: ClassVar[dict[str, float]] = {"cov": MAX_VARIANCE}

    def _check(self) -> None:
        if (self.x is None) != (self.y is None):
            raise _bad("y" if self.y is None else "x", "x and y come together")
        if self.cov is not None and self.x is None:
            raise _bad("cov", "a covariance without a position (x, y)")


class PanTiltCmd(Message, kw_only=True):
    pan: float
    tilt: float


#: Estimate statuses with a track: they carry a 5-element state and a 25-element covariance
TRACK_STATUSES = ("tentative", "tracking", "coasting")
_SHAPES = {"none": ((0, 0),), "lost": ((0, 0), (5, 25))} | {s: ((5, 25),) for s in TRACK_STATUSES}


class Estimate(Message, kw_only=True):
    """The object's state predicted to ``stamp`` (the current tick) and its predicted path.

    state = [x, y, heading, speed, turn_rate] (paper eq. 9-13); ``cov`` is 5x5 row-major. A track (status
    tentative, tracking, coasting) has both; ``none`` has neither; ``lost`` has neither, or the last state whose
    prediction grew too uncertain to keep. ``path_t``/``path_x``/``path_y`` have one length; ``path_std`` (m, the
    predicted position's standard deviation at each path time, the filter's covariance and process noise carried
    along the path) has it too, or is empty (not known). ``exposure_stamp`` is the exposure of the newest
    detection applied (carried on for latency accounting).
    ``counters``: the estimator's running totals (gated_out, filter_errors, refused, ...), for the report.
    """

    status: Literal["none", "tentative", "tracking", "coasting", "lost"]
    state: Annotated[list[float], msgspec.Meta(max_length=5)]
    cov: Annotated[list[float], msgspec.Meta(max_length=25)]
    nis: float | None = None
    last_measurement_stamp: float | None = None
    exposure_stamp: float | None = None
    path_t: Series = []
    path_x: Series = []
    path_y: Series = []
    path_std: Series = []
    counters: dict[Name, NonNegInt] = {}

    _bounds: ClassVar[dict[str, float]] = {"cov": MAX_VARIANCE, "nis": MAX_VARIANCE, "path_std": MAX_VARIANCE}

    def _check(self) -> None:
        shape = (len(self.state), len(self.cov))
        allowed = _SHAPES[self.status]
        if shape not in allowed:
            field = "cov" if shape[0] in {s for s, _ in allowed} else "state"
            want = " or ".join(f"{s} and {c}" for s, c in allowed)
            raise _bad(
                field, f"status {self.status} needs state and cov of {want} elements, got {shape[0]} and {shape[1]}"
            )
        if not len(self.path_t) == len(self.path_x) == len(self.path_y):
            lengths = f"{len(self.path_t)}, {len(self.path_x)}, {len(self.path_y)}"
            raise _bad("path_x", f"path_t, path_x and path_y must have one length, got {lengths}")
        if self.path_std and len(self.path_std) != len(self.path_t):
            raise _bad("path_std", f"must be empty or as long as path_t ({len(self.path_t)}), got {len(self.path_std)}")
        if self.path_std and min(self.path_std) < 0.0:
            raise _bad("path_std", "a standard deviation is >= 0")


class WheelCmd(Message, kw_only=True):
    left: float
    right: float
    exposure_stamp: float | None = None


class Plan(Message, kw_only=True):
    """What the planner commands and aims at. ``path_*``: the robot's path it plans, sampled at absolute sim
    times ``path_t`` (strictly increasing) in the world frame: pose (x, y, heading) and the twist (v, omega) it
    moves on from each sample (services/common/robot_path.py); all six one length, empty when the planner plans
    no path (the capture service then predicts the robot at constant twist). Defaults keep older payloads
    decoding."""

    _wall_clock: ClassVar[tuple[str, ...]] = ("compute_ms",)

    mode: Literal["search", "rotate", "curve", "straight", "capture"]
    planner: Name
    v: float
    omega: float
    speed: float  # the cosine-law speed V of eq. 32 (or the commanded speed)
    curvature: float
    heading_target: float | None = None
    intercept_x: float | None = None
    intercept_y: float | None = None
    intercept_t: float | None = None
    compute_ms: float | None = None  # wall-clock ms the planner's step took (a benchmark figure, not deterministic)
    path_t: PlanSeries = []
    path_x: PlanSeries = []
    path_y: PlanSeries = []
    path_heading: PlanSeries = []
    path_v: PlanSeries = []
    path_omega: PlanSeries = []

    def _check(self) -> None:
        names = ("path_t", "path_x", "path_y", "path_heading", "path_v", "path_omega")
        lengths = [len(getattr(self, n)) for n in names]
        if len(set(lengths)) > 1:
            raise _bad("path_x", f"{', '.join(names)} must have one length, got {', '.join(map(str, lengths))}")
        t = self.path_t
        for i in range(1, len(t)):
            if not t[i] > t[i - 1]:
                raise _bad(f"path_t[{i}]", f"path_t must increase strictly, got {t[i - 1]:g} then {t[i]:g}")


class ArmCmd(Message, kw_only=True):
    joints: Joints
    gripper: float  # target opening between the fingers, m


class CaptureStatus(Message, kw_only=True):
    phase: Literal["idle", "reach", "grasp", "holding", "missed"]
    attempts: NonNegInt = 0


# ---------------------------------------------------------------- runtime --------------------------------------


class NodeStats(Message, kw_only=True):
    """A service's counters, answered on its ``stats`` queryable.

    ``rejected`` counts per input topic the payloads that did not decode or validate, and under ``step`` the steps
    that raised; ``rejected_from`` counts every reject by ``<topic> from <sender>`` (the sender the payload
    claims, or ``?``); ``shed`` counts per topic messages dropped because a bounded queue was full (future ticks
    beyond the join window, the fault gates' held messages, the raw arrival queue); ``stale`` counts per topic
    lockstep messages for a tick the service had already stepped (never in a fault-free run: a duplicate, a
    restarted upstream's answer for a tick already past, or a stranger's). ``rejoined_at`` is the tick a
    restarted lockstep process answered without inputs before joining the next one (-1: it started with the run).
    ``timing``: where its steps' wall time went (services/runtime/timing.py).
    """

    published: dict[str, int]
    received: dict[str, int]
    rejected: dict[str, int]
    dropped_by_faults: dict[str, int]
    delayed_by_faults: dict[str, int] = {}
    duplicated_by_faults: dict[str, int] = {}
    rejected_from: dict[str, int] = {}
    shed: dict[str, int] = {}
    refused: dict[str, int] = {}
    stale: dict[str, int] = {}
    steps: int = 0
    rejoined_at: Annotated[int, msgspec.Meta(ge=-1, le=MAX_TICK)] = -1
    timing: dict[str, float] = {}  # services/runtime/timing.py: compute and wait per step, ms (wall clock)
