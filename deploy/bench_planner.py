"""Closed-loop success rates and time ratios of the planners on seeded random feasible scenarios.

    .venv/bin/python -m deploy.bench_planner [--n 100] [--planners paper,pursuit,pn,intercept]
    .venv/bin/python -m deploy.bench_planner --planners intercept --command-delay 0.25 [--no-compensation]
    nice .venv/bin/python -m deploy.bench_planner --planners moving,intercept --n 10 --no-optimum --jobs 1   # tick ms

Each episode runs in the small simulator of deploy/evaluation/closed_loop.py (commands applied exactly; the
forecast perfect, or with ``--forecast model`` the true state extrapolated so that changes of leg come unforeseen);
the time ratio is the capture time over the oracle lower bound of deploy/evaluation/oracle.py for the same scenario,
the optimality ratio the capture time over the computed optimum of deploy/optimum.py (``--no-optimum`` skips it,
~1 s each); ``lb<=opt<=t`` counts the captures on which the bound, the optimum and the capture time are in that
order; ``tick ms`` is each planner call's computing time (wall clock, every tick of every episode: run it
with ``--jobs 1`` on a quiet machine for the per-tick cost).
"""

from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from deploy.evaluation.closed_loop import DT, FORECASTS, PAPER_LIMITS, random_scenario, run_episode
from deploy.evaluation.oracle import lower_bound
from deploy.evaluation.stats import wilson_interval
from services.common.geometry import RobotGeometry
from services.planner.registry import PLANNERS, make_planner


def episode(planner: str, seed: int, forecast: str = "legs", with_optimum: bool = True, command_delay: float = 0.0,
            compensation: bool = True) -> dict:  # fmt: skip
    """One seeded episode: captured, capture time, oracle bound, time ratio, optimum, base gap, violation."""
    geometry = RobotGeometry()
    scenario = random_scenario(seed)
    start = time.perf_counter()
    timed = _Timed(make_planner(planner, PAPER_LIMITS, geometry))
    ep = run_episode(timed, scenario, geometry, forecast=forecast, record=with_optimum, command_delay=command_delay,
                     compensation=compensation)  # fmt: skip
    wall = time.perf_counter() - start
    opt = _optimum(scenario, ep, geometry) if with_optimum else None
    t = np.arange(0.0, scenario.time_limit + DT / 2, DT)
    xy, heading, _, _ = scenario.object_state(t)
    bound = lower_bound(t, xy, heading, scenario.robot_pose, 0.0, PAPER_LIMITS, geometry)
    ratio = ep.capture_time / bound if ep.captured and bound else None
    return {
        "planner": planner, "seed": seed, "captured": ep.captured, "capture_time": ep.capture_time, "bound": bound,
        "ratio": ratio, "min_gap": ep.min_gap, "violation": ep.worst_violation, "wall": wall,
        "optimum": opt and opt.time_s, "opt_ratio": ep.capture_time / opt.time_s if ep.captured and opt and opt.time_s
        else None, "opt_wall": opt and opt.wall_s, "tick_ms": timed.ms,
    }  # fmt: skip


class _Timed:
    """A planner whose every call's computing time is kept (ms): the per-tick cost figure."""

    def __init__(self, planner):
        self.planner, self.ms = planner, []

    def plan(self, *args):
        start = time.perf_counter()
        cmd = self.planner.plan(*args)
        self.ms.append((time.perf_counter() - start) * 1e3)
        return cmd


def _optimum(scenario, ep, geometry):
    """deploy/optimum.py on this scenario, with the episode's own path as a start and a replayed candidate."""
    from deploy.optimum import optimum

    p = np.array([row[:6] for row in ep.robot_path], dtype=float)
    b = PAPER_LIMITS.half_track
    run = {"t": p[:, 0], "pose": p[:, 1:4], "wheels": np.column_stack([p[:, 4] - p[:, 5] * b, p[:, 4] + p[:, 5] * b])}
    return optimum(scenario, PAPER_LIMITS, geometry, run=run if ep.captured else None)


def summary(rows: list[dict]) -> str:
    head = f"{'planner':10s} {'caught':>8s} {'rate':>6s} {'95% CI':>13s} {'ratio p50':>9s} {'p90':>6s} "
    head += f"{'opt p50':>7s} {'p90':>5s} {'lb<=opt<=t':>10s} "
    head += f"{'t p50 s':>8s} {'min gap m':>9s} {'hits':>4s} {'max viol':>8s} {'wall s':>7s} "
    head += f"{'tick ms p50':>11s} {'p99':>6s} {'max':>6s}"
    lines = [head]
    for name in dict.fromkeys(r["planner"] for r in rows):
        rs = [r for r in rows if r["planner"] == name]
        k, n = sum(r["captured"] for r in rs), len(rs)
        lo, hi = wilson_interval(k, n)
        ratios = [r["ratio"] for r in rs if r["ratio"] is not None]
        times = [r["capture_time"] for r in rs if r["captured"]]
        gaps = [r["min_gap"] for r in rs]
        p50, p90 = (np.median(ratios), np.percentile(ratios, 90)) if ratios else (np.nan, np.nan)
        opt = [r["opt_ratio"] for r in rs if r.get("opt_ratio") is not None]
        o50, o90 = (np.median(opt), np.percentile(opt, 90)) if opt else (np.nan, np.nan)
        ordered = sum(r["captured"] and _ordered(r) for r in rs)
        ms = np.concatenate([r["tick_ms"] for r in rs])
        lines.append(
            f"{name:10s} {k:>4d}/{n:<3d} {k / n:6.1%} [{lo:5.1%},{hi:5.1%}] {p50:9.2f} {p90:6.2f} "
            f"{o50:7.2f} {o90:5.2f} {ordered:>6d}/{k:<3d} "
            f"{np.median(times) if times else np.nan:8.1f} {min(gaps):9.3f} {sum(g < 0 for g in gaps):4d} "
            f"{max(r['violation'] for r in rs):8.1e} {sum(r['wall'] for r in rs):7.1f} "
            f"{np.median(ms):11.2f} {np.percentile(ms, 99):6.2f} {ms.max():6.1f}"
        )
    return "\n".join(lines)


def _ordered(r: dict) -> bool:
    return None not in (r["bound"], r.get("optimum")) and r["bound"] <= r["optimum"] <= r["capture_time"]


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100, help="episodes per planner (seeds --seed.. --seed + n - 1)")
    ap.add_argument("--planners", default=",".join(PLANNERS), help="comma-separated planner names")
    ap.add_argument(
        "--forecast",
        choices=sorted(FORECASTS),
        default="legs",
        help="legs: perfect (true future legs); model: true state extrapolated (legs change unforeseen)",
    )
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--no-optimum", action="store_true", help="skip the computed optimum (~1 s per episode)")
    ap.add_argument("--seed", type=int, default=0, help="first seed")
    ap.add_argument("--command-delay", type=float, default=0.0, metavar="S", help="wheel commands this much late")
    ap.add_argument("--no-compensation", action="store_true", help="plan without the command-latency compensation")
    args = ap.parse_args(argv)
    names = [p for p in args.planners.split(",") if p]
    for name in names:
        if name not in PLANNERS:
            raise SystemExit(f"unknown planner {name!r}; known: {', '.join(PLANNERS)}")
    seeds = range(args.seed, args.seed + args.n)
    tasks = [(name, seed, args.forecast, not args.no_optimum, args.command_delay, not args.no_compensation)
             for name in names for seed in seeds]  # fmt: skip
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        rows = list(pool.map(episode, *zip(*tasks)))
    print(f"{args.n} seeded feasible scenarios per planner (closed_loop.random_scenario, seeds {seeds.start}-"
          f"{seeds.stop - 1}), forecast: {args.forecast}, wheel commands {args.command_delay * 1000:g} ms late, "
          f"compensation {'off' if args.no_compensation else 'on'}")  # fmt: skip
    print(summary(rows))


if __name__ == "__main__":
    main()
