"""The scenario file: format of docs/architecture.md, validated before anything starts.

Two layers. :class:`ScenarioFile` mirrors the TOML (degrees, milliseconds: the human edge) and is decoded by
msgspec, which names the key of any wrong type or out-of-range value. Every number has a finite range (NaN and
infinity fail it): a value no run could mean (``v_max = 1e300``, a pose 1e300 m away, ``time_limit_s = inf``)
is refused here, before anything starts, instead of crashing a process later. :func:`load_scenario` then checks what a
type cannot say (legs, fault keys, camera size) and converts to :class:`Scenario` (SI units, radians), the only
form the rest of the code sees. Every problem raises :class:`ScenarioError` naming the file and the key.

The effective scenario of a run (file plus command-line overrides) is written to the run folder as JSON with
:func:`dump_scenario`; services load that copy, so every process of a run reads the same numbers.
"""

from __future__ import annotations

import ast
import math
import re
import tomllib
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Literal

import msgspec

from .geometry import RobotGeometry, RobotLimits


def _range(lo: float, hi: float, open_lo: bool = False):
    """A float in [lo, hi] (or (lo, hi] when ``open_lo``): finite, since NaN and infinities fail it."""
    return Annotated[float, msgspec.Meta(gt=lo, le=hi) if open_lo else msgspec.Meta(ge=lo, le=hi)]


MAX_COORD_M = 1e3  # poses: a kilometre from the origin
MAX_DEG = 3600.0  # headings and turn rates: ten turns
MAX_SPEED = 10.0  # m/s, robot and object
MAX_DURATION_S = 86_400.0  # a day: time limits and leg durations
MAX_DELAY_MS = 60_000.0

Probability = _range(0.0, 1.0)
Coord = _range(-MAX_COORD_M, MAX_COORD_M)
Degrees = _range(-MAX_DEG, MAX_DEG)
Pose = tuple[Coord, Coord, Degrees]
Leg = tuple[float, float, float]  # checked in _checked, so its errors say duration, speed, turn rate
Pixels = _range(0.0, 100.0)
PosPixels = _range(0.0, 100.0, open_lo=True)
DelayMs = _range(0.0, MAX_DELAY_MS)
Rate = _range(0.0, 100.0, open_lo=True)  # realtime speed factor
Timeout = _range(0.0, 3600.0, open_lo=True)  # s
Watchdog = _range(0.0, 60.0, open_lo=True)  # s
Speed = _range(0.0, MAX_SPEED, open_lo=True)  # m/s
Acceleration = _range(0.0, 100.0, open_lo=True)  # m/s^2
Duration = _range(0.0, MAX_DURATION_S, open_lo=True)  # s

GRAVITY = 9.81  # m/s^2

# the scenario files are data beside the world that plays them
PAPER_SCENARIO = Path(__file__).resolve().parents[2] / "sim" / "scenarios" / "paper_fig5.toml"


class ScenarioError(ValueError):
    """A bad scenario: ``key`` is the dotted TOML key, ``reason`` says what is wrong with it."""

    def __init__(self, path: str, key: str, reason: str):
        self.path, self.key, self.reason = path, key, reason
        super().__init__(f"{path}: {key}: {reason}")


class _Section(msgspec.Struct, forbid_unknown_fields=True, kw_only=True):
    pass


class ClockSection(_Section):
    mode: Literal["lockstep", "realtime"] = "lockstep"
    rate: Rate = 1.0
    tick_s: Annotated[float, msgspec.Meta(ge=0.005, le=1.0)] = 0.05
    physics_hz: Annotated[int, msgspec.Meta(ge=60, le=2000)] = 240
    tick_timeout_s: Timeout = 30.0  # lockstep: a tick whose commands do not come in this long fails the run
    watchdog_s: Watchdog = 0.5  # realtime: wheels stop when no command came for this long


class RobotSection(_Section):
    pose: Pose
    v_max: Speed
    a_max: Acceleration
    wheel_base: Annotated[float, msgspec.Meta(ge=0.1, le=2.0)] = 0.30


class ObjectSection(_Section):
    pose: Pose
    legs: list[Leg]
    size_m: Annotated[float, msgspec.Meta(ge=0.03, le=0.07)] = 0.06  # the arm links pass over it
    # the object is a body with a drive (sim/object_motion.py ObjectMotor): its mass, and the most force and
    # yaw torque its motor puts out to hold the legs' speed and turn rate (all it has to push back with)
    mass_kg: Annotated[float, msgspec.Meta(ge=0.05, le=5.0)] = 0.4
    motor_force_n: Annotated[float, msgspec.Meta(gt=0, le=50.0)] = 3.0
    motor_torque_nm: Annotated[float, msgspec.Meta(gt=0, le=5.0)] = 0.1


class CameraSection(_Section):
    mode: Literal["render", "model"] = "render"
    width: Annotated[int, msgspec.Meta(ge=32, le=1920)] = 160
    height: Annotated[int, msgspec.Meta(ge=24, le=1080)] = 120
    fov_deg: Annotated[float, msgspec.Meta(gt=10, lt=170)] = 60.0  # vertical field of view
    pixel_noise_px: Pixels = 0.5  # model mode: std of the projected pixel's noise


# The detector, filter and planner names are checked against their services' registries by the launcher
# (deploy/choices.py): this module sits below the services and cannot see them.
ChoiceName = Annotated[str, msgspec.Meta(pattern=r"^[a-z][a-z0-9_]*$")]


class PerceptionSection(_Section):
    detector: ChoiceName = "blocks"
    # the analytic ground covariance: pixel noise propagated to the ground plane, and a floor (m) added
    # isotropically; None: the camera mode's defaults (services/perception/pipeline.py ANALYTIC_SIGMAS)
    pixel_sigma_px: PosPixels | None = None
    floor_sigma_m: Annotated[float, msgspec.Meta(gt=0, le=1.0)] | None = None
    # render mode: state each detection's covariance from the calibration table (services/perception/
    # calibration.json) with its correlation time; off by default (docs/estimator.md, "Correlated measurement error")
    calibrated_covariance: bool = False
    # render mode: move each ground point by the shift the arm's occlusion of the object predicts
    # (services/perception/occlusion.py; docs/perception.md, "The arm's occlusion")
    arm_occlusion: bool = True
    # render mode: the same for the part of the object past the image border (an object entering the view)
    edge_correction: bool = True


_Pos = Annotated[float, msgspec.Meta(gt=0, le=1e300)]  # the upper bound refuses inf (a bound refuses NaN)
_NonNeg = Annotated[float, msgspec.Meta(ge=0, le=1e300)]


class EstimatorSection(_Section):
    """The tracker's settings (``services.estimator.config.TrackerConfig``, whose docstrings give the meaning and
    the tuning), in its own units (SI, radians). A key left out, or None, takes the tracker's default: the
    defaults have one home, there. Each key is checked here as the tracker checks it, so a bad value fails at
    load time with its key named (``tests/foundation/test_scenario.py`` holds the two checks together)."""

    filter: ChoiceName = "ekf"
    delay_compensation: bool = True
    q_speed: _Pos | None = None  # m^2/s^3
    q_turn_rate: _Pos | None = None  # rad^2/s^3
    q_accel: _Pos | None = None  # m^2/s^3 (the CV filter)
    init_turn_rate_std: _Pos | None = None  # rad/s
    turn_rate_speed_z: _NonNeg | None = None  # the speed's significance below which w is not corrected (U1)
    velocity_spread_time_s: _NonNeg | None = None  # s, tau of (V2): the slow object's velocity spread
    imm_steady_scale: _Pos | None = None  # the IMM filter's Q scale per mode and switching rates, 1/s
    imm_manoeuvre_scale: _Pos | None = None
    imm_onset_rate: _Pos | None = None
    imm_settle_rate: _Pos | None = None
    imm_output: Literal["mixture", "steady"] | None = None
    gate_probability: Annotated[float, msgspec.Meta(gt=0, lt=1)] | None = None
    gate_inflation: Annotated[float, msgspec.Meta(ge=1, le=1e300)] | None = None
    adaptive_r: bool | None = None
    adaptive_r_memory: Annotated[int, msgspec.Meta(ge=1)] | None = None
    adaptive_r_max: Annotated[float, msgspec.Meta(ge=1, le=1e300)] | None = None
    manoeuvre_q: bool | None = None
    manoeuvre_memory: Annotated[float, msgspec.Meta(gt=0, lt=1)] | None = None
    manoeuvre_probability: Annotated[float, msgspec.Meta(gt=0, lt=1)] | None = None
    manoeuvre_q_max: Annotated[float, msgspec.Meta(ge=1, le=1e300)] | None = None
    contact_q: bool | None = None
    contact_q_scale: Annotated[float, msgspec.Meta(ge=1, le=1e300)] | None = None
    contact_gap: Annotated[float, msgspec.Meta(ge=-1, le=1)] | None = None  # m
    contact_mode: Literal["filter", "covariance"] | None = None
    correlated_r: bool | None = None
    corr_window_s: _Pos | None = None  # s
    whiteness_cov: bool | None = None  # widen the reported covariance by the innovations' whiteness (W3)
    whiteness_memory: Annotated[int, msgspec.Meta(ge=1)] | None = None
    whiteness_threshold: _Pos | None = None
    init_strategy: Literal["least_squares", "two_point"] | None = None
    init_min_points: Annotated[int, msgspec.Meta(ge=2)] | None = None
    init_min_span_s: _NonNeg | None = None
    init_fit_probability: Annotated[float, msgspec.Meta(gt=0, le=1)] | None = None
    max_speed: _Pos | None = None  # m/s
    max_misses: Annotated[int, msgspec.Meta(ge=0)] | None = None
    max_pos_std: _Pos | None = None  # m
    history_s: _NonNeg | None = None
    horizon_s: Annotated[float, msgspec.Meta(ge=10.0, le=1e300)] | None = None  # the planner needs >= 10 s
    path_dt: _Pos | None = None  # s

    def tracker_settings(self) -> dict:
        """The keys that are set, as keyword arguments of ``TrackerConfig``."""
        return {f: v for f in self.__struct_fields__ if (v := getattr(self, f)) is not None}


class PlannerSection(_Section):
    name: ChoiceName = "moving"  # docs/planner.md "The default"; intercept (its fallback) and paper are baselines
    command_compensation: bool = True  # plan for the moment the wheel command takes effect (docs/latency.md)
    # off_tick: the solver's steps beside the chain, a tick driving the plan solved from the tick before, as
    # realtime always does; in_tick: lockstep runs them in the tick, the command waiting for them (1.5x slower,
    # the captures the same within the bench's sensitivity: docs/planner.md "Solves off the tick")
    lockstep_solve: Literal["in_tick", "off_tick"] = "off_tick"


class CaptureSection(_Section):
    command_compensation: bool = True  # time the arm for the moment its command takes effect (docs/latency.md)


class FaultSection(_Section):
    delay_ms: DelayMs = 0.0
    jitter_ms: DelayMs = 0.0
    drop: Probability = 0.0
    duplicate: Probability = 0.0


class ScenarioFile(_Section):
    name: Annotated[str, msgspec.Meta(min_length=1, max_length=200)]
    seed: Annotated[int, msgspec.Meta(ge=0)]
    time_limit_s: Duration
    robot: RobotSection
    object: ObjectSection
    clock: ClockSection = msgspec.field(default_factory=ClockSection)
    camera: CameraSection = msgspec.field(default_factory=CameraSection)
    perception: PerceptionSection = msgspec.field(default_factory=PerceptionSection)
    estimator: EstimatorSection = msgspec.field(default_factory=EstimatorSection)
    planner: PlannerSection = msgspec.field(default_factory=PlannerSection)
    capture: CaptureSection = msgspec.field(default_factory=CaptureSection)
    faults: dict[str, FaultSection] = msgspec.field(default_factory=dict)


# ---------------------------------------------------------------- the internal form (SI, radians) ---------------


@dataclass(frozen=True)
class ObjectLeg:
    duration: float  # s
    speed: float  # m/s
    turn_rate: float  # rad/s


@dataclass(frozen=True)
class ObjectDrive:
    """The object's body and motor (scenario ``[object]`` mass_kg, motor_force_n, motor_torque_nm)."""

    mass: float = 0.4  # kg
    force: float = 3.0  # N, the most the motor pushes with (in the floor plane, any direction)
    torque: float = 0.1  # N m, the most yaw torque it turns with


@dataclass(frozen=True)
class Fault:
    delay_s: float = 0.0
    jitter_s: float = 0.0
    drop: float = 0.0
    duplicate: float = 0.0


@dataclass(frozen=True)
class Scenario:
    name: str
    seed: int
    time_limit_s: float
    clock: ClockSection
    robot_pose: tuple[float, float, float]  # x, y, heading (rad)
    v_max: float
    a_max: float
    geometry: RobotGeometry
    object_pose: tuple[float, float, float]
    object_legs: tuple[ObjectLeg, ...]
    camera: CameraSection
    perception: PerceptionSection
    estimator: EstimatorSection
    planner: PlannerSection
    capture: CaptureSection
    faults: dict[str, Fault] = field(default_factory=dict)
    object_drive: ObjectDrive = ObjectDrive()
    source: ScenarioFile | None = None  # the validated file form, for dump_scenario

    @property
    def limits(self) -> RobotLimits:
        return RobotLimits.of(self.geometry, self.v_max, self.a_max)

    @property
    def camera_fov(self) -> float:
        return math.radians(self.camera.fov_deg)


_AT = re.compile(r"^(.*?)\s*-\s*at\s*`\$\.?([^`]*)`\s*$", re.S)
_FAULT_KEY = re.compile(r"^[A-Za-z0-9_\-]+/[A-Za-z0-9_\-]+$")


def load_scenario(path: str | Path | None = None) -> Scenario:
    """Read, validate and convert a scenario file (.toml, or the .json a run folder holds)."""
    path = Path(path) if path is not None else PAPER_SCENARIO
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ScenarioError(str(path), "(file)", f"cannot read: {exc.strerror or exc}") from None
    if path.suffix == ".json":
        data = _parse(path, lambda: msgspec.json.decode(raw))
    else:
        data = _parse(path, lambda: tomllib.loads(raw.decode("utf-8")))
    return scenario_from_dict(data, str(path))


def _parse(path: Path, read):
    try:
        return read()
    except (tomllib.TOMLDecodeError, msgspec.DecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(str(path), "(syntax)", str(exc)) from None


def scenario_from_dict(data: dict, where: str = "<scenario>") -> Scenario:
    if not isinstance(data, dict):
        raise ScenarioError(where, "(top level)", "a scenario is a table of keys")
    data = dict(data)
    faults = data.pop("faults", {})
    sf = _convert(data, ScenarioFile, where, "")
    if not isinstance(faults, dict):
        raise ScenarioError(where, "faults", 'must be a table of [faults."<service>/<topic>"] tables')
    # dict keys are invisible in msgspec's error paths, so each fault table is converted under its own key
    sf.faults = {k: _convert(v, FaultSection, where, f"faults.{k}") for k, v in faults.items()}
    return _checked(sf, where)


def _convert(data, kind: type, where: str, prefix: str):
    try:
        return msgspec.convert(data, kind)
    except msgspec.ValidationError as exc:
        raise _key_error(where, str(exc), prefix, kind) from None


def _key_error(where: str, text: str, prefix: str, kind: type) -> ScenarioError:
    m = _AT.match(text)
    reason, key = (m.group(1), m.group(2)) if m else (text, "")
    for pattern, says in (
        (r"Object contains unknown field `([^`]*)`", "unknown key"),
        (r"Object missing required field `([^`]*)`", "missing required key"),
    ):
        if found := re.match(pattern, reason):
            key, reason = ".".join(x for x in (key, found.group(1)) if x), says
    if reason.startswith("Invalid enum value"):
        reason += f"; expected one of {', '.join(map(repr, _choices(kind, key)))}"
    full = ".".join(x for x in (prefix, key) if x) or "(top level)"
    return ScenarioError(where, full, reason)


def literal_choices(dotted: str) -> list[str]:
    """The values a Literal key of the scenario file may take, e.g. ``camera.mode`` (for the command line)."""
    return list(_choices(ScenarioFile, dotted))


def _choices(kind: type, dotted: str) -> tuple:
    """The allowed values of the Literal field at ``dotted`` (for enum errors)."""
    t = kind
    for part in dotted.split("."):
        t = typing.get_type_hints(t, include_extras=False).get(part)
    return typing.get_args(t)


def _checked(sf: ScenarioFile, where: str) -> Scenario:
    def fail(key: str, reason: str):
        raise ScenarioError(where, key, reason)

    if not sf.object.legs:
        fail("object.legs", "needs at least one [duration s, speed m/s, turn rate deg/s] leg")
    for i, (duration, speed, turn) in enumerate(sf.object.legs):
        if not 0 < duration <= MAX_DURATION_S:
            fail(f"object.legs[{i}][0]", f"duration must be > 0 s and <= {MAX_DURATION_S:g} s, got {duration}")
        if not speed >= 0:
            fail(f"object.legs[{i}][1]", f"speed must be >= 0 m/s, got {speed}")
        if not speed <= MAX_SPEED:
            fail(f"object.legs[{i}][1]", f"speed must be <= {MAX_SPEED:g} m/s, got {speed}")
        if not abs(turn) <= MAX_DEG:
            fail(f"object.legs[{i}][2]", f"turn rate must be a finite number within +-{MAX_DEG:g} deg/s, got {turn}")
    if any(ch < " " for ch in sf.name):
        fail("name", "must not contain control characters")
    if sf.object.motor_force_n > sf.object.mass_kg * GRAVITY:
        # traction on a floor of friction 1 is at most the weight; a stronger drive would also tip the object
        # over when it pushes against something at its top edge (torque F a/2 against its weight's m g a/2)
        fail(
            "object.motor_force_n",
            f"must be at most mass_kg * {GRAVITY} = {sf.object.mass_kg * GRAVITY:.3g} N "
            f"(the object's weight: its traction, and what keeps it upright), got {sf.object.motor_force_n}",
        )
    for key in sf.faults:
        if not _FAULT_KEY.match(key):
            fail(f"faults.{key}", "fault tables are keyed by <receiving service>/<topic>")
    for name, values in (("robot.pose", sf.robot.pose), ("object.pose", sf.object.pose)):
        if not all(math.isfinite(x) for x in values):
            fail(name, "must be finite numbers")
    est = sf.estimator
    horizon, path_dt = est.horizon_s or 12.0, est.path_dt or 0.1  # TrackerConfig's defaults
    if path_dt > horizon:
        fail("estimator.path_dt", f"must not exceed horizon_s ({horizon} s), got {path_dt}")
    geometry = RobotGeometry(wheel_base=sf.robot.wheel_base, object_size=sf.object.size_m)
    return Scenario(
        name=sf.name,
        seed=sf.seed,
        time_limit_s=sf.time_limit_s,
        clock=sf.clock,
        robot_pose=_pose(sf.robot.pose),
        v_max=sf.robot.v_max,
        a_max=sf.robot.a_max,
        geometry=geometry,
        object_pose=_pose(sf.object.pose),
        object_legs=tuple(ObjectLeg(d, s, math.radians(w)) for d, s, w in sf.object.legs),
        camera=sf.camera,
        perception=sf.perception,
        estimator=sf.estimator,
        planner=sf.planner,
        capture=sf.capture,
        faults={k: Fault(f.delay_ms / 1000.0, f.jitter_ms / 1000.0, f.drop, f.duplicate) for k, f in sf.faults.items()},
        object_drive=ObjectDrive(sf.object.mass_kg, sf.object.motor_force_n, sf.object.motor_torque_nm),
        source=sf,
    )


def _pose(p: Pose) -> tuple[float, float, float]:
    return (float(p[0]), float(p[1]), math.radians(p[2]))


def with_overrides(scenario: Scenario, **changes) -> Scenario:
    """A copy with file-level keys replaced, e.g. ``{"seed": 3, "planner.name": "paper"}``; re-validated."""
    data = msgspec.to_builtins(scenario.source)
    for dotted, value in changes.items():
        node = data
        *parents, leaf = dotted.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return scenario_from_dict(data, f"{scenario.name} (with overrides)")


def parse_assignments(items: list[str], flag: str = "--set") -> dict:
    """``KEY=VALUE`` flag items as a dict, each value a Python literal (1e-3, True, "imm"); ValueError naming the
    flag and the item that is not one."""
    settings = {}
    for item in items:
        key, sep, value = item.partition("=")
        try:
            if not sep or not key:
                raise ValueError("expected KEY=VALUE")
            settings[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError) as exc:
            raise ValueError(f"{flag} {item!r}: {exc}") from None
    return settings


def dump_scenario(scenario: Scenario, path: str | Path) -> Path:
    """Write the effective scenario (file form) as JSON for the services of a run."""
    path = Path(path)
    path.write_bytes(msgspec.json.format(msgspec.json.encode(scenario.source), indent=2))
    return path
