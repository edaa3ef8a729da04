"""The planner process: the newest estimate and robot state in, one wheel command and one plan out per step."""

from __future__ import annotations

import threading
import time
from contextlib import nullcontext

from messages import Plan, WheelCmd
from services.common.forecast import TargetForecast
from services.planner.stages.in_flight import LatencyCompensated
from services.runtime.node import Inbox, Latest, RunContext, run_service

from .registry import make_planner
from .solve_worker import SolveWorker
from .types import RobotSnapshot


def snapshot(rs) -> RobotSnapshot:
    return RobotSnapshot(x=rs.x, y=rs.y, heading=rs.heading, v=rs.v, omega=rs.omega)


class PlannerStep:
    def __init__(self, ctx: RunContext):
        sc = ctx.scenario
        self.source = ctx.service
        self.name = sc.planner.name
        self.dt = sc.clock.tick_s
        planner = make_planner(self.name, sc.limits, sc.geometry)
        self.planner = LatencyCompensated(planner, sc.limits, sc.clock.tick_s, sc.planner.command_compensation)
        self.latest = Latest()
        # a planner with solve steps runs them off the tick (solve_worker.py): in realtime always, in lockstep
        # unless the scenario says in_tick (the next tick then waits for them)
        off_tick = hasattr(planner, "solve_off_tick") and (
            sc.clock.mode == "realtime" or sc.planner.lockstep_solve == "off_tick"
        )
        self._lock = threading.Lock() if off_tick else nullcontext()
        self.worker = SolveWorker(planner, self._lock, sc.clock.mode == "lockstep") if off_tick else None

    def close(self) -> None:
        if self.worker is not None:
            self.worker.close()

    def __call__(self, tick: int, now: float, inbox: Inbox) -> dict:
        if self.worker is not None:
            self.worker.wait()
        self.latest.update(inbox)
        rs, est = self.latest.get("robot_state"), self.latest.get("estimate")
        if rs is None:  # realtime start-up: nothing to act on yet, so stand still
            return self.fallback(tick, now)
        target = TargetForecast.from_estimate(est)
        start = time.perf_counter()  # the step's computing time, reported (planner_tick_ms), never acted on
        with self._lock:
            cmd = self.planner.plan(now, self.dt, snapshot(rs), rs.stamp, target, rs.cmd_stamp, rs.cmd_received_stamp)
        compute_ms = (time.perf_counter() - start) * 1e3
        exposure = est.exposure_stamp if est is not None else None
        return {
            "wheel_cmd": WheelCmd(
                tick=tick,
                stamp=now,
                source=self.source,
                left=float(cmd.wheel_left),
                right=float(cmd.wheel_right),
                exposure_stamp=exposure,
            ),
            "plan": _plan(tick, now, self.source, self.name, cmd, compute_ms),
        }

    def after_publish(self) -> None:
        """Realtime: the worker solves what this tick left, once its command is out (services/runtime/node.py)."""
        if self.worker is not None:
            self.worker.poke()

    def fallback(self, tick: int, now: float) -> dict:
        """Stand still: before there is a robot state, and when a step failed (the node runtime calls this)."""
        stop = Plan(tick=tick, stamp=now, source=self.source, mode="search", planner=self.name, v=0.0, omega=0.0,
                    speed=0.0, curvature=0.0)  # fmt: skip
        return {"wheel_cmd": WheelCmd(tick=tick, stamp=now, source=self.source, left=0.0, right=0.0), "plan": stop}


def _opt(x):
    return None if x is None else float(x)


def _plan(tick, now, source, name, cmd, compute_ms=None) -> Plan:
    ix, iy = (None, None) if cmd.intercept_xy is None else (float(cmd.intercept_xy[0]), float(cmd.intercept_xy[1]))
    return Plan(
        tick=tick, stamp=now, source=source, mode=cmd.mode, planner=name, v=float(cmd.v), omega=float(cmd.omega),
        speed=float(cmd.speed), curvature=float(cmd.curvature), heading_target=_opt(cmd.heading_target),
        intercept_x=ix, intercept_y=iy, intercept_t=_opt(cmd.intercept_t), compute_ms=_opt(compute_ms),
        **_path_fields(cmd.path),
    )  # fmt: skip


def _path_fields(path) -> dict:
    """The planned robot path as the Plan message's ``path_*`` lists (none: no fields, the defaults)."""
    if path is None:
        return {}
    names = ("t", "x", "y", "heading", "v", "omega")
    return {f"path_{n}": [float(a) for a in getattr(path, n)] for n in names}


STEP = PlannerStep  # the algorithm's binding: the node serves it (main), an in-process replay steps it


def main(ctx: RunContext) -> int:
    return run_service(ctx, STEP)
