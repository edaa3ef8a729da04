"""A small closed-loop simulator for the planners' tests: no physics engine, no bus, no clock.

The robot is the unicycle of eq. 3, integrated exactly over each step with the command applied as given; the
object follows constant speed / turn-rate legs (the last one goes on forever); the forecast is perfect, taken
from the true legs. Capture, checked at SUBSTEPS points per step so a fast pass is not missed, is what the
capture service's arm could do (services/capture): the object, in the base frame, clear of the base, moving
relative to the robot, and reachable with the fingers pointing against that relative motion (within the
controller's max_phi_error). The right-angle capture of paper 4.3.3 and the tail capture of tail.py both
end so; so does an object that passes within the arm's reach on its way.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from services.capture.controller import CaptureController
from services.capture.grasp import graspable
from services.common.config import ObjectLeg as Leg  # the scenario's own leg: duration s, speed m/s, turn rate rad/s
from services.common.geometry import RobotGeometry, RobotLimits
from services.common.planar import advance_arc, unit, world_to_base
from services.common.wheels import limit
from services.planner.stages.command import command
from services.planner.stages.in_flight import LatencyCompensated
from services.planner.types import PlanCommand, Planner, RobotSnapshot, TargetForecast

DT = 0.05
SUBSTEPS = 4
FORECAST_HORIZON, FORECAST_SPACING = 12.0, 0.1  # s
PAPER_LIMITS = RobotLimits.of(RobotGeometry(), v_max=0.20, a_max=0.15)  # paper section 5, docs/architecture.md defaults


@dataclass(frozen=True)
class Scenario:
    robot_pose: tuple[float, float, float]  # x, y, heading
    object_pose: tuple[float, float, float]
    legs: tuple[Leg, ...]
    time_limit: float = 120.0
    robot_twist: tuple[float, float] = (0.0, 0.0)  # v (m/s), omega (rad/s) at t = 0: at rest unless given

    def _leg_starts(self):
        """Times and object states (x, y, heading) where each leg begins."""
        t, (x, y, h) = [0.0], self.object_pose
        starts = [(x, y, h)]
        for leg in self.legs[:-1]:
            x, y, h = (float(a) for a in advance_arc(x, y, h, leg.speed, leg.turn_rate, leg.duration))
            t.append(t[-1] + leg.duration)
            starts.append((x, y, h))
        return np.array(t), np.array(starts)

    def object_state(self, times):
        """True object positions (n, 2), headings, speeds and turn rates at the given times."""
        times = np.atleast_1d(np.asarray(times, dtype=float))
        t0, s0 = self._leg_starts()
        k = np.clip(np.searchsorted(t0, times, side="right") - 1, 0, len(t0) - 1)
        speed = np.array([leg.speed for leg in self.legs])[k]
        turn = np.array([leg.turn_rate for leg in self.legs])[k]
        x, y, h = advance_arc(s0[k, 0], s0[k, 1], s0[k, 2], speed, turn, times - t0[k])
        return np.column_stack([x, y]), h, speed, turn


def perfect_forecast(scenario: Scenario, now: float, horizon: float = FORECAST_HORIZON) -> TargetForecast:
    """What a perfect estimator would publish at ``now``: the true state and the true future path, known for
    certain (its std 0 all along)."""
    path_t = now + FORECAST_SPACING * np.arange(round(horizon / FORECAST_SPACING) + 1)
    xy, heading, speed, turn = scenario.object_state(path_t)
    return replace(_forecast(now, path_t, xy, heading, speed, turn), path_std=np.zeros(len(path_t)))


def model_forecast(scenario: Scenario, now: float, horizon: float = FORECAST_HORIZON) -> TargetForecast:
    """What an exact estimator of the paper's model (eq. 9-13) would publish: the true state now, extrapolated
    at constant speed and turn rate, so a change of leg comes as a surprise (the correction of Fig. 6)."""
    path_t = now + FORECAST_SPACING * np.arange(round(horizon / FORECAST_SPACING) + 1)
    xy0, h0, v0, w0 = scenario.object_state(now)
    x, y, heading = advance_arc(xy0[0, 0], xy0[0, 1], h0[0], v0[0], w0[0], path_t - now)
    n = len(path_t)
    return _forecast(now, path_t, np.column_stack([x, y]), heading, np.full(n, v0[0]), np.full(n, w0[0]))


FORECASTS = {"legs": perfect_forecast, "model": model_forecast}


def _forecast(now, path_t, xy, heading, speed, turn) -> TargetForecast:
    return TargetForecast(
        stamp=now, status="tracking", x=float(xy[0, 0]), y=float(xy[0, 1]), heading=float(heading[0]),
        speed=float(speed[0]), turn_rate=float(turn[0]), path_t=path_t, path_xy=xy,
    )  # fmt: skip


def is_capture(pose, obj_xy, obj_vel, v: float, omega: float, controller: CaptureController) -> np.ndarray:
    """The capture test of the module doc for poses ``(N, 3)``, object positions and velocities ``(N, 2)``
    (world) and the robot's speed and turn rate."""
    pose = np.asarray(pose, dtype=float)
    x, y, h = pose[:, 0], pose[:, 1], pose[:, 2]
    r = world_to_base(obj_xy, x, y, h)
    # d/dt of R(-h)(o - p): the velocities rotated into the base frame, less the frame's own turning
    rel = world_to_base(obj_vel - v * unit(h), 0.0, 0.0, h) - omega * np.column_stack([-r[:, 1], r[:, 0]])
    return graspable(r, rel, controller.kin, controller.select)


@dataclass
class Episode:
    captured: bool = False
    capture_time: float | None = None
    ticks: int = 0
    min_gap: float = np.inf  # m, closest the base came to the object (negative: it drove into it)
    worst_violation: float = 0.0  # m/s by which a command broke a limit (0: never)
    robot_path: list = field(default_factory=list)  # (t, x, y, heading, v, omega, mode) per tick
    object_path: list = field(default_factory=list)


def limit_violation(cmd, robot: RobotSnapshot, limits: RobotLimits, dt: float) -> float:
    """How far a command breaks eq. 26-27, the wheel limits or the wheel/body consistency of eq. 5 (0 = not)."""
    b = limits.half_track
    over = [
        abs(cmd.v) - limits.v_max,
        abs(cmd.v - robot.v) - limits.a_max * dt,
        abs(cmd.wheel_left) - limits.v_max,
        abs(cmd.wheel_right) - limits.v_max,
        abs(cmd.wheel_left - (cmd.v - cmd.omega * b)),
        abs(cmd.wheel_right - (cmd.v + cmd.omega * b)),
    ]
    return max(0.0, *over)


def run_episode(
    planner: Planner, scenario: Scenario, geometry: RobotGeometry, limits: RobotLimits = PAPER_LIMITS,
    dt: float = DT, record: bool = False, forecast: str = "legs", command_delay: float = 0.0,
    compensation: bool = True,
) -> Episode:  # fmt: skip
    """Run one episode to capture or the time limit (``forecast``: a key of FORECASTS).

    ``command_delay`` s: each wheel command reaches the robot that much later (whole ticks), and is then applied
    through the wheel limiter as the world applies it; the planner compensates for it (``compensation``) as in
    the real system (services/planner/stages/in_flight.py), learning the delay from what the robot reports.
    """
    predict = FORECASTS[forecast]
    arm = CaptureController(geometry)
    ep = Episode()
    x, y, h = scenario.robot_pose
    v, omega = scenario.robot_twist
    fractions = np.arange(1, SUBSTEPS + 1) / SUBSTEPS
    lag = round(command_delay / dt)
    driver = LatencyCompensated(planner, limits, dt, compensation)
    sent: list[PlanCommand] = []
    applied: tuple[float | None, float | None] = (None, None)  # stamp of the command applied, and since when
    for k in range(round(scenario.time_limit / dt)):
        now = k * dt
        robot = RobotSnapshot(x=x, y=y, heading=h, v=v, omega=omega)
        cmd = driver.plan(now, dt, robot, now, predict(scenario, now), *applied)
        if lag:
            sent.append(cmd)
            cmd, applied = _delayed(sent, k - lag, robot, limits, dt, applied, now)
        ep.worst_violation = max(ep.worst_violation, limit_violation(cmd, robot, limits, dt))
        if record:
            ep.robot_path.append((now, x, y, h, cmd.v, cmd.omega, cmd.mode))
            ep.object_path.append(tuple(scenario.object_state(now)[0][0]))
        sub_t = now + fractions * dt
        px, py, ph = advance_arc(x, y, h, cmd.v, cmd.omega, fractions * dt)
        obj_xy, obj_h, obj_v, _ = scenario.object_state(sub_t)
        ep.min_gap = min(ep.min_gap, float(np.min(geometry.base_gap(px, py, ph, obj_xy))))
        obj_vel = obj_v[:, None] * unit(obj_h)
        hit = is_capture(np.column_stack([px, py, ph]), obj_xy, obj_vel, cmd.v, cmd.omega, arm)
        ep.ticks = k + 1
        if hit.any():
            ep.captured, ep.capture_time = True, float(sub_t[np.argmax(hit)])
            break
        x, y, h, v, omega = float(px[-1]), float(py[-1]), float(ph[-1]), cmd.v, cmd.omega
    return ep


def _delayed(sent, index, robot, limits, dt, applied, now):
    """The command the robot applies now: the one sent ``index`` ticks in (or the last one applied), through the
    limiter from the robot's wheel speeds, as (PlanCommand, (its stamp, since when))."""
    if index < 0:
        return command("search", robot.v, robot.omega, robot, limits, dt), applied
    cmd = sent[index]
    v, w = limit(cmd.v, cmd.omega, robot.v, robot.omega, limits, dt)
    return command(cmd.mode, v, w, robot, limits, dt), (index * dt, now)


def random_scenario(seed: int, max_speed: float = 0.16, max_turn_deg: float = 20.0) -> Scenario:
    """A feasible random case: object slower than the robot, 0.8-2 m away, any headings, 1-3 legs."""
    rng = np.random.default_rng(seed)
    dist, bearing = rng.uniform(0.8, 2.0), rng.uniform(-np.pi, np.pi)
    legs = tuple(
        Leg(
            duration=float(rng.uniform(4.0, 12.0)),
            speed=float(rng.uniform(0.04, max_speed)),
            turn_rate=float(np.radians(rng.uniform(-max_turn_deg, max_turn_deg))),
        )
        for _ in range(int(rng.integers(1, 4)))
    )
    return Scenario(
        robot_pose=(0.0, 0.0, float(rng.uniform(-np.pi, np.pi))),
        object_pose=(float(dist * np.cos(bearing)), float(dist * np.sin(bearing)), float(rng.uniform(-np.pi, np.pi))),
        legs=legs,
    )
