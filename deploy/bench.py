"""`capture bench`: many seeded episodes, several planners side by side, a summary with confidence intervals.

Episodes come from a seeded generator (deploy/generator.py: ``hard`` by default, ``classic`` the earlier one; its
ranges overridable by flags) or from a folder of scenario files. Every planner runs every scenario, so differences
are paired. Output folder:

    scenarios/        the generated scenario files
    episodes/<planner>/<scenario>/   each episode's ordinary run folder (report.json, logs, trajectory.png)
    summary.json      per planner: success rate with a 95 % Wilson interval (feasible scenarios), median and p90
                      time_ratio, capture time, path length, estimator errors, wall time, failures
    bench.png         success per planner and the time-ratio and capture-time distributions
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from deploy.evaluation.stats import mean, quantile, wilson_interval

from .batch import Episode, run_all
from .generator import ranges_for, write_scenarios


def planner_summary(results: list[dict]) -> dict:
    feasible = [r for r in results if "infeasible" not in r.get("scenario", "")]
    infeasible = [r for r in results if "infeasible" in r.get("scenario", "")]
    caught = [r for r in feasible if r.get("captured")]
    ci = wilson_interval(len(caught), len(feasible))
    ratios = [r.get("time_ratio") for r in caught]
    return {
        "episodes": len(results),
        "feasible": len(feasible),
        "captured": len(caught),
        "success_rate": len(caught) / len(feasible) if feasible else None,
        "success_ci95": list(ci) if ci else None,
        "time_ratio_median": quantile(ratios, 0.5),
        "time_ratio_p90": quantile(ratios, 0.9),
        "capture_time_median_s": quantile([r.get("capture_time_s") for r in caught], 0.5),
        "path_length_median_m": quantile([r.get("path_length_m") for r in caught], 0.5),
        "estimator_pos_rmse_median_m": quantile([(r.get("estimator") or {}).get("pos_rmse_m") for r in results], 0.5),
        "estimator_pred1s_rmse_median_m": quantile(
            [(r.get("estimator") or {}).get("pred1s_rmse_m") for r in results], 0.5
        ),
        "perception_found_rate_mean": mean([(r.get("perception") or {}).get("found_rate") for r in results]),
        "first_found_median_s": quantile([(r.get("perception") or {}).get("first_found_s") for r in results], 0.5),
        "wall_s_mean": mean([r.get("wall_s") for r in results]),
        "infeasible": len(infeasible),
        "infeasible_captured": sum(bool(r.get("captured")) for r in infeasible),
        "failures": [r.get("episode_dir") for r in results if r.get("exit_status") != 0],
    }


def summarise(results: list[dict], planners: list[str]) -> dict:
    return {p: planner_summary([r for r in results if r["label"].get("planner") == p]) for p in planners}


def print_table(summary: dict, out=sys.stdout) -> None:
    head = f"{'planner':<10} {'caught':>9} {'rate':>6} {'95% CI':>15} {'ratio p50':>9} {'ratio p90':>9} "
    head += f"{'t p50 s':>8} {'fail':>4}"
    print(head, file=out)
    for name, s in summary.items():
        rate = f"{s['success_rate']:.3f}" if s["success_rate"] is not None else "-"
        ci = f"[{s['success_ci95'][0]:.3f}, {s['success_ci95'][1]:.3f}]" if s["success_ci95"] else "-"
        print(
            f"{name:<10} {s['captured']:>4}/{s['feasible']:<4} {rate:>6} {ci:>15} {_f(s['time_ratio_median']):>9} "
            f"{_f(s['time_ratio_p90']):>9} {_f(s['capture_time_median_s'], 1):>8} {len(s['failures']):>4}",
            file=out,
        )


def _f(x, digits: int = 3) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def plot_bench(results: list[dict], summary: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(summary)
    fig, axes = plt.subplots(1, 3, figsize=(13, 4), dpi=100)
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
    for n in names:
        axes[2].hist([r["capture_time_s"] for r in by[n]], bins=20, alpha=0.5, label=n)
    axes[2].set_title("capture time [s]")
    axes[2].legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _pair(values) -> tuple[float, float] | None:
    return None if values is None else (float(values[0]), float(values[1]))


def bench(args) -> int:
    out = Path(args.out)
    planners = [p.strip() for p in args.planners.split(",") if p.strip()]
    if args.folder:
        scenarios = sorted(Path(args.folder).glob("*.toml"))
        if not scenarios:
            raise ValueError(f"{args.folder}: no *.toml scenario files")
    else:
        ranges = ranges_for(
            args.generator, distance=_pair(args.distance), speed=_pair(args.speed), turn_rate_deg=args.turn_rate,
            infeasible_fraction=args.infeasible_fraction, time_limit_s=args.time_limit, camera_mode=args.camera_mode,
        )  # fmt: skip
        scenarios = write_scenarios(out / "scenarios", range(args.seed, args.seed + args.episodes), ranges)
    episodes = [
        Episode(s, out / "episodes" / p / s.stem, ("--planner", p), {"planner": p})
        for s in scenarios for p in planners
    ]  # fmt: skip
    results = run_all(episodes, jobs=args.jobs, progress=not args.quiet)
    summary = summarise(results, planners)
    (out / "summary.json").write_text(json.dumps({"planners": summary, "episodes": len(scenarios)}, indent=2) + "\n")
    print_table(summary)
    plot_bench(results, summary, out / "bench.png")
    print(f"summary: {out / 'summary.json'}")
    return 0
