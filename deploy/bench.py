"""`capture bench`: many seeded episodes, several planners side by side, a summary with confidence intervals.

Episodes come from a seeded generator (deploy/generator.py: ``hard`` by default, ``classic`` the earlier one; its
ranges overridable by flags) or from a folder of scenario files. Every planner runs every scenario, so differences
are paired. Output folder:

    scenarios/        the generated scenario files
    episodes/<planner>/<scenario>/   each episode's ordinary run folder (report.json, logs, trajectory.png)
    summary.json      per planner: success rate with a 95 % Wilson interval (feasible scenarios), median and p90
                      time_ratio (over the oracle bound) and optimality_ratio (over the computed optimum),
                      capture time, path length, estimator errors, wall time, failures, and the count of
                      captures with lower_bound_s <= optimum_s <= capture_time_s; the capture issue's
                      tails: the worst optimality ratio and the captures over 3x, base touches and the
                      closest gap, the longest stall and the episodes with one over STALL_S; the service
                      steps that raised (each counted and replaced by the node's fallback: a defect to look
                      at, never a result), per service, and the episodes they happened in
    bench.png         success per planner and the time-ratio, optimality-ratio and capture-time distributions

``--reuse PREV --changed planner``: episodes whose recorded run the changed services replay exactly are copied
from the previous bench PREV instead of run (deploy/reuse.py).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from deploy.evaluation.stats import NEES_BAND, mean, quantile, wilson_interval
from services.runtime.graph import load_graph

from .batch import Episode, run_all
from .executors import default_jobs, executor_for
from .generator import ranges_of, write_scenarios
from .replay import replayable
from .reuse import copy_episode, reusable

#: a stall: the object within the arm's reach this long uncaught (the capture issue's criterion: none)
STALL_S = 5.0

#: summary keys measured in wall-clock time: the rest is the same for the same seeds, on any executor
SUMMARY_WALL_CLOCK_KEYS = ("optimum_wall_s_mean", "wall_s_mean")


def without_wall_clock(summary: dict) -> dict:
    """summary.json's per-planner figures less the wall-clock ones: equal for the same seeds on any executor."""
    return {p: {k: v for k, v in s.items() if k not in SUMMARY_WALL_CLOCK_KEYS} for p, s in summary["planners"].items()}


def planner_summary(results: list[dict]) -> dict:
    feasible = [r for r in results if "infeasible" not in r.get("scenario", "")]
    infeasible = [r for r in results if "infeasible" in r.get("scenario", "")]
    caught = [r for r in feasible if r.get("captured")]
    ci = wilson_interval(len(caught), len(feasible))
    ratios = [r.get("time_ratio") for r in caught]
    optimality = [r["optimality_ratio"] for r in caught if r.get("optimality_ratio") is not None]
    errors = [_step_errors(r) for r in results]
    gaps = [r["min_base_gap_m"] for r in results if r.get("min_base_gap_m") is not None]
    stalls = [r["longest_stall_s"] for r in results if r.get("longest_stall_s") is not None]
    return {
        "episodes": len(results),
        "feasible": len(feasible),
        "captured": len(caught),
        "success_rate": len(caught) / len(feasible) if feasible else None,
        "success_ci95": list(ci) if ci else None,
        "time_ratio_median": quantile(ratios, 0.5),
        "time_ratio_p90": quantile(ratios, 0.9),
        "optimality_ratio_median": quantile(optimality, 0.5),
        "optimality_ratio_p90": quantile(optimality, 0.9),
        "optimality_ratio_max": max(optimality, default=None),
        "optimality_over_3x": sum(x > 3.0 for x in optimality),  # the capture issue: none
        "base_touched": sum(g <= 0.0 for g in gaps),
        "min_base_gap_min_m": min(gaps, default=None),
        "longest_stall_max_s": max(stalls, default=None),
        "stalls_over_5s": sum(x > STALL_S for x in stalls),
        "optimum_ordered": sum(_ordered(r) for r in caught),
        "optimum_wall_s_mean": mean([r.get("optimum_wall_s") for r in results]),
        "capture_time_median_s": quantile([r.get("capture_time_s") for r in caught], 0.5),
        "path_length_median_m": quantile([r.get("path_length_m") for r in caught], 0.5),
        "estimator_pos_rmse_median_m": quantile([(r.get("estimator") or {}).get("pos_rmse_m") for r in results], 0.5),
        "estimator_pred1s_rmse_median_m": quantile(
            [(r.get("estimator") or {}).get("pred1s_rmse_m") for r in results], 0.5
        ),
        "estimator_nees_median": quantile([(r.get("estimator") or {}).get("nees_mean") for r in results], 0.5),
        "estimator_nees_in_2.5_8": _share_in(
            [(r.get("estimator") or {}).get("nees_mean") for r in results], *NEES_BAND
        ),
        "estimator_gated_out_total": _counter_total(results, "gated_out"),
        "estimator_errors_total": _counter_total(results, "filter_errors") + _counter_total(results, "node_errors"),
        "perception_found_rate_mean": mean([(r.get("perception") or {}).get("found_rate") for r in results]),
        "perception_found_rate_in_view_median": quantile(
            [(r.get("perception") or {}).get("found_rate_in_view") for r in results], 0.5
        ),
        "first_found_median_s": quantile([(r.get("perception") or {}).get("first_found_s") for r in results], 0.5),
        "wall_s_mean": mean([r.get("wall_s") for r in results]),
        "infeasible": len(infeasible),
        "infeasible_captured": sum(bool(r.get("captured")) for r in infeasible),
        "failures": [r.get("episode_dir") for r in results if r.get("exit_status") != 0],
        "step_errors_total": sum(sum(e.values()) for e in errors),
        "step_errors_by_service": _by_service(errors),
        "step_errors_episodes": [
            r.get("episode_dir") or r.get("scenario") for r, e in zip(results, errors, strict=True) if any(e.values())
        ],
    }


def _step_errors(r: dict) -> dict[str, int]:
    """Per service, the steps that raised in this episode (the report's ``rejected["step"]``, services/runtime)."""
    services = ((r.get("messages") or {}).get("services")) or {}
    return {name: ((s.get("by_topic") or {}).get("rejected") or {}).get("step", 0) for name, s in services.items()}


def _by_service(errors: list[dict[str, int]]) -> dict[str, int]:
    totals: dict[str, int] = {}
    for per_service in errors:
        for name, n in per_service.items():
            if n:
                totals[name] = totals.get(name, 0) + n
    return totals


def _share_in(values, lo: float, hi: float) -> float | None:
    """Fraction of the known values inside [lo, hi] (issue 15's NEES criterion: >= 90 % in [2.5, 8])."""
    known = [v for v in values if v is not None]
    return sum(lo <= v <= hi for v in known) / len(known) if known else None


def _counter_total(results: list[dict], name: str) -> int:
    return sum(((r.get("estimator") or {}).get("counters") or {}).get(name, 0) for r in results)


def _ordered(r: dict) -> bool:
    """lower_bound_s <= optimum_s <= capture_time_s on a captured episode with all three figures."""
    lb, opt, t = r.get("lower_bound_s"), r.get("optimum_s"), r.get("capture_time_s")
    return None not in (lb, opt, t) and lb <= opt <= t


def summarise(results: list[dict], planners: list[str]) -> dict:
    return {p: planner_summary([r for r in results if r["label"].get("planner") == p]) for p in planners}


def print_table(summary: dict, out=sys.stdout) -> None:
    head = f"{'planner':<10} {'caught':>9} {'rate':>6} {'95% CI':>15} {'ratio p50':>9} {'ratio p90':>9} "
    head += f"{'opt p50':>8} {'opt p90':>8} {'opt max':>8} {'>3x':>4} {'lb<=opt<=t':>10} {'t p50 s':>8} "
    head += f"{'touched':>7} {'stall s':>7} {'fail':>4} {'errs':>4}"
    print(head, file=out)
    for name, s in summary.items():
        rate = f"{s['success_rate']:.3f}" if s["success_rate"] is not None else "-"
        ci = f"[{s['success_ci95'][0]:.3f}, {s['success_ci95'][1]:.3f}]" if s["success_ci95"] else "-"
        print(
            f"{name:<10} {s['captured']:>4}/{s['feasible']:<4} {rate:>6} {ci:>15} {_f(s['time_ratio_median']):>9} "
            f"{_f(s['time_ratio_p90']):>9} {_f(s['optimality_ratio_median']):>8} {_f(s['optimality_ratio_p90']):>8} "
            f"{_f(s['optimality_ratio_max'], 2):>8} {s['optimality_over_3x']:>4} "
            f"{s['optimum_ordered']:>5}/{s['captured']:<4} {_f(s['capture_time_median_s'], 1):>8} "
            f"{s['base_touched']:>7} {_f(s['longest_stall_max_s'], 1):>7} {len(s['failures']):>4} "
            f"{s['step_errors_total']:>4}",
            file=out,
        )


def _f(x, digits: int = 3) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def plot_bench(results: list[dict], summary: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(summary)
    fig, axes = plt.subplots(1, 4, figsize=(17, 4), dpi=100)
    rates = [summary[n]["success_rate"] or 0.0 for n in names]
    cis = [summary[n]["success_ci95"] or [r, r] for n, r in zip(names, rates, strict=True)]
    # clamped: at 10/10 the Wilson upper end is 1 - 1e-16, and matplotlib refuses a negative bar
    errs = [[max(0.0, r - lo) for r, (lo, _) in zip(rates, cis, strict=True)],
            [max(0.0, hi - r) for r, (_, hi) in zip(rates, cis, strict=True)]]  # fmt: skip
    axes[0].bar(names, rates, yerr=errs, capsize=4, color="tab:blue")
    axes[0].set_ylim(0, 1.05)
    axes[0].set_title("capture rate (95 % Wilson)")
    by = {n: [r for r in results if r["label"].get("planner") == n and r.get("captured")] for n in names}
    axes[1].boxplot([[r["time_ratio"] for r in by[n] if r.get("time_ratio")] or [float("nan")] for n in names],
                    tick_labels=names)  # fmt: skip
    axes[1].axhline(1.0, color="grey", lw=0.8)
    axes[1].set_title("time ratio (capture time / oracle bound)")
    axes[2].boxplot([[r["optimality_ratio"] for r in by[n] if r.get("optimality_ratio")] or [float("nan")]
                     for n in names], tick_labels=names)  # fmt: skip
    axes[2].axhline(1.0, color="grey", lw=0.8)
    axes[2].set_title("optimality ratio (capture time / optimum)")
    for n in names:
        axes[3].hist([r["capture_time_s"] for r in by[n]], bins=20, alpha=0.5, label=n)
    axes[3].set_title("capture time [s]")
    axes[3].legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _optimum_flag(args) -> tuple[str, ...]:
    return ("--no-optimum",) if getattr(args, "no_optimum", False) else ()


def _reusable(args, episodes: list[Episode]) -> dict:
    """The episodes ``--reuse`` may take from a previous bench (deploy/reuse.py), by index; none without it."""
    if not args.reuse:
        return {}
    prev = Path(args.reuse)
    if not (prev / "episodes").is_dir():
        raise ValueError(f"--reuse {prev}: not a bench output folder (no episodes/ in it)")
    graph = load_graph()
    changed = replayable(graph, args.changed, "--changed")
    return reusable(episodes, prev, graph, changed, args.jobs or default_jobs())


def bench(args) -> int:
    executor = executor_for(args.jobs, args.scheduler)  # its flags checked before any file is written
    out = Path(args.out)
    planners = [p.strip() for p in args.planners.split(",") if p.strip()]
    if args.folder:
        scenarios = sorted(Path(args.folder).glob("*.toml"))
        if not scenarios:
            raise ValueError(f"{args.folder}: no *.toml scenario files")
    else:
        scenarios = write_scenarios(out / "scenarios", range(args.seed, args.seed + args.episodes), ranges_of(args))
    episodes = [
        Episode(s, out / "episodes" / p / s.stem, ("--planner", p, *_optimum_flag(args)), {"planner": p})
        for s in scenarios for p in planners
    ]  # fmt: skip
    reused = _reusable(args, episodes)
    ran = run_all([ep for i, ep in enumerate(episodes) if i not in reused], executor, progress=not args.quiet)
    fresh = iter(ran)
    results = [copy_episode(ep, reused[i]) if i in reused else next(fresh) for i, ep in enumerate(episodes)]
    summary = summarise(results, planners)
    head = {"planners": summary, "episodes": len(scenarios)}
    if args.reuse:
        head |= {"reused_from": str(args.reuse), "reused": len(reused)}
    (out / "summary.json").write_text(json.dumps(head, indent=2) + "\n")
    print_table(summary)
    if args.reuse:
        print(f"reused {len(reused)} of {len(episodes)} episodes from {args.reuse}: their replay of "
              f"{args.changed} gave every recorded output (the rest ran)")  # fmt: skip
    plot_bench(results, summary, out / "bench.png")
    print(f"summary: {out / 'summary.json'}")
    return 0
