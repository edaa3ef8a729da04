"""The run folder's report.json (keys of docs/architecture.md) and trajectory plot, from the recording.

The report is written whatever reached the recording: only the graph's publishers' messages are read (strangers'
are counted in ``messages.foreign``, undecodable ones in ``messages.undecodable``), and a metric that raises on
what it was given is reported as null with the reason in ``report_errors`` instead of costing the report.
"""

from __future__ import annotations

import itertools
import logging
import os

import numpy as np

from deploy.evaluation import metrics as ev
from services.common.config import Scenario

from .launcher import RunResult, write_json
from .recorder import RECORDING, Recording, sequence_gaps

log = logging.getLogger("capture.report")

#: report keys that depend on the wall clock (everything else is identical for the same scenario and seed)
WALL_CLOCK_KEYS = ("wall_s", "realtime_factor", "episode_wall_s", "run_id", "latency_wall_ms", "load_average",
                   "optimum_wall_s", "timing_ms", "planner_tick_ms", "cpu")  # fmt: skip


def finish_run(scenario: Scenario, result: RunResult, optimum: bool = True) -> dict:
    """Build and write report.json (and the trajectory plot) for a finished run.

    ``optimum``: compute the minimum-time optimum (deploy/optimum.py, ~1 s); off for quick runs.
    """
    rec = Recording(result.out / RECORDING, publishers=result.publishers or None)
    opt = None
    if optimum:
        try:
            opt = ev.optimum_of_run(scenario, rec["truth"])
        except Exception as exc:  # the optimum must never cost the report
            log.warning("optimum failed: %s", exc)
    report = build_report(scenario, rec, result, opt)
    try:
        write_json(result.out / "report.json", report)
    except OSError as exc:  # disk full or gone: the run failed, and says so in one line
        result.status = 1 if result.status == 0 else result.status
        result.reason = result.reason or f"cannot write {result.out / 'report.json'}: {exc.strerror or exc}"
        return report
    try:
        from .plot import plot_trajectory

        optimal_path = opt.path if opt is not None and opt.time_s is not None else None
        plot_trajectory(rec, scenario, report, result.out / "trajectory.png", optimal_path)
    except Exception as exc:  # a plot must never cost the report
        log.warning("trajectory plot failed: %s", exc)
    return report


def build_report(scenario: Scenario, rec: Recording, result: RunResult, opt=None) -> dict:
    errors: dict[str, str] = {}

    def safe(key: str, fn, *args):
        try:
            return fn(*args)
        except Exception as exc:  # evidence of a bad recording, not a reason to lose the report
            errors[key] = f"{type(exc).__name__}: {exc}"
            log.warning("report: %s could not be computed: %s", key, errors[key])
            return None

    truth = rec["truth"]
    by_tick = ev.truth_by_tick(truth)
    events = rec["event"]
    capture = next((e for e in events if e.kind == "capture"), None)
    end = next((e for e in events if e.kind in ("end", "failure")), None)
    capture_time = capture.stamp if capture is not None else None
    bound = safe("lower_bound_s", ev.lower_bound_s, scenario, truth)
    sim_s = max((t.stamp for t in truth), default=0.0)
    optimum_s = opt.time_s if opt is not None else None
    report = {
        "scenario": scenario.name,
        "seed": scenario.seed,
        "planner": scenario.planner.name,
        "clock": scenario.clock.mode,
        "secure": result.secure,
        "camera": scenario.camera.mode,
        "status": result.status,
        "end_reason": result.reason or (end.reason if end else ""),
        "captured": capture is not None,
        "capture_time_s": capture_time,
        "capture_point": [capture.x, capture.y] if capture is not None else None,
        "lower_bound_s": bound,
        "time_ratio": capture_time / bound if capture_time is not None and bound else None,
        "optimum_s": optimum_s,
        "optimality_ratio": capture_time / optimum_s if capture_time is not None and optimum_s else None,
        "optimum": _optimum_detail(opt),
        "optimum_wall_s": opt.wall_s if opt is not None else None,  # what computing it cost
        "path_length_m": safe("path_length_m", ev.path_length, truth),
        "ticks": len(truth),
        "sim_s": sim_s,
        "wall_s": result.wall_s,
        "episode_wall_s": result.episode_wall_s,
        "realtime_factor": sim_s / result.episode_wall_s if result.episode_wall_s > 0 else None,
        "perception": safe("perception", ev.perception_metrics, rec["detection"], by_tick),
        "estimator": safe("estimator", ev.estimator_metrics, rec["estimate"], by_tick, scenario.clock.tick_s),
        "latency_ms": safe("latency_ms", ev.latency_ms, rec["robot_state"]),
        "latency_wall_ms": safe("latency_wall_ms", ev.hop_latency_ms, rec.by_topic, rec.walls),
        "planner_tick_ms": safe("planner_tick_ms", _planner_tick_ms, rec["plan"]),
        "load_average": list(os.getloadavg()),
        "limits": safe("limits", _limit_check, scenario, truth),
        "min_base_gap_m": safe("min_base_gap_m", ev.min_base_gap, truth, scenario.geometry),
        "longest_stall_s": safe("longest_stall_s", ev.longest_stall, truth, scenario.geometry, scenario.clock.tick_s),
        "why_not_captured": None if capture is not None else safe("why", _why_not, scenario, truth, bound, result, end),
        "restarts": result.restarts,
        "timing_ms": {name: s.timing for name, s in sorted(result.stats.items())},  # runtime/timing.py
        "cpu": safe("cpu", cpu_per_tick, result, scenario.clock.tick_s),
        "messages": _message_totals(result) | _recording_counts(rec),
        "run_id": result.run_id,
    }
    report["report_errors"] = errors
    return report


def cpu_per_tick(result: RunResult, tick_s: float, cores: int | None = None) -> dict | None:
    """What a tick costs the machine: each process's CPU per tick in ms (services/runtime/timing.py; the
    launcher's router and recorder, from the first clock to the last), their sum, and the lockstep realtime
    factor that sum allows on ``cores`` (default: this process's), however the work overlaps: tick * cores / sum.
    Meaningful when every process runs on this machine (not across hosts)."""
    per_tick = {name: s.timing["cpu_per_step_ms"] for name, s in sorted(result.stats.items())
                if "cpu_per_step_ms" in s.timing}  # fmt: skip
    if result.launcher_cpu_s is not None and result.clocks > 1:
        per_tick["launcher"] = result.launcher_cpu_s / (result.clocks - 1) * 1000.0
    if not per_tick:
        return None
    cores = cores or len(os.sched_getaffinity(0))
    total = sum(per_tick.values())
    bound = tick_s * 1000.0 * cores / total if total > 0 else None
    return {"per_tick_ms": per_tick, "total_per_tick_ms": total, "cores": cores, "realtime_factor_bound": bound}


def _recording_counts(rec) -> dict:
    """What the recording held beside the graph's messages, and ``recording_gaps``: the graph's messages it
    misses by their publishers' sequence numbers (0: complete)."""
    gaps = sum(sequence_gaps([m.seq for m in msgs]) for msgs in rec.by_topic.values())
    return {"undecodable": rec.undecodable, "foreign": rec.foreign, "recording_gaps": gaps}


def _optimum_detail(opt) -> dict | None:
    """How the optimum was found: the winning start, the modelled closing time, every start, its cost."""
    if opt is None:
        return None
    return {"start": opt.start, "close_time_s": opt.close_time, "starts": opt.starts}


def _why_not(scenario: Scenario, truth, bound, result: RunResult, end) -> str:
    """One line on why the run ended without a capture (printed by ``capture run``, kept in the report)."""
    if result.status != 0:
        return f"the run failed: {result.reason}"
    reason = end.reason if end else "no end event"
    top = max(leg.speed for leg in scenario.object_legs)  # as scheduled: the bound is on the scheduled path
    if bound is None:
        return (f"{reason}: no robot within its limits could have reached the object before "
                f"{scenario.time_limit_s:g} s (oracle lower bound: none); it is scheduled at up to {top:.2f} m/s, "
                f"the robot at most {scenario.v_max:.2f} m/s")  # fmt: skip
    return f"{reason}: the oracle bound was {bound:.1f} s, but the robot did not catch the object in time"


def _limit_check(scenario: Scenario, truth) -> dict:
    """The robot's speed and acceleration as the truth shows them (the world enforces the limits)."""
    ordered = sorted(truth, key=lambda t: t.tick)
    v = [t.robot_v for t in ordered]
    dt = scenario.clock.tick_s
    acc = [abs(b - a) / dt for a, b in itertools.pairwise(v)]
    b = scenario.geometry.half_track
    wheel = [max(abs(t.wheel_left), abs(t.wheel_right)) for t in ordered]
    return {
        "v_max_seen": max((abs(x) for x in v), default=0.0),
        "a_max_seen": max(acc, default=0.0),
        "wheel_max_seen": max(wheel, default=0.0),
        "v_max": scenario.v_max,
        "a_max": scenario.a_max,
        "half_track": b,
    }


def _planner_tick_ms(plans) -> dict | None:
    """The planner's computing time per step (wall clock, Plan.compute_ms): p50, p99, max, over the run."""
    ms = [p.compute_ms for p in plans if p.compute_ms is not None]
    if not ms:
        return None
    p50, p99 = np.percentile(ms, [50, 99])
    return {"p50": float(p50), "p99": float(p99), "max": float(max(ms)), "steps": len(ms)}


def _message_totals(result: RunResult) -> dict:
    """Sums of the services' counters. ``rejected`` adds what failed to decode, the steps that raised and the
    inputs the algorithms refused (``refused``, also apart); ``shed`` what bounded queues dropped; ``stale``
    lockstep messages for a tick already stepped (a restart's, a duplicate, a stranger's)."""
    totals = {"published": 0, "received": 0, "rejected": 0, "dropped_by_faults": 0, "refused": 0, "shed": 0,
              "stale": 0}  # fmt: skip
    per_service = {}
    for name, s in result.stats.items():
        refused = sum(s.refused.values())
        row = {
            "published": sum(s.published.values()),
            "received": sum(s.received.values()),
            "rejected": sum(s.rejected.values()) + refused,
            "dropped_by_faults": sum(s.dropped_by_faults.values()),
            "refused": refused,
            "shed": sum(s.shed.values()),
            "stale": sum(s.stale.values()),
        }
        per_service[name] = row | {
            "by_topic": {
                "published": s.published,
                "received": s.received,
                "rejected": s.rejected,
                "refused": s.refused,
                "shed": s.shed,
                "stale": s.stale,
                "dropped_by_faults": s.dropped_by_faults,
                "delayed_by_faults": s.delayed_by_faults,
            },
            "rejected_from": s.rejected_from,
        }
        for k in totals:
            totals[k] += row[k]
    return totals | {"services": per_service, "answered": sorted(result.stats)}
