"""`capture stress`: capture rate, time ratio and optimality ratio against injected delay, jitter and drops.

Settings (deploy/stress_plan.py): one-parameter sweeps per link (``--links wheel_cmd --delays 100,250``), a grid over
several links at once (``--grid``), or named combinations from a TOML file (``--settings FILE``), each under every
latency handling asked for (``--handling all,none``: the whole chain on, or off; ``estimator`` or ``commands``
alone shows what each part buys). The zero-fault baseline runs once; a handling that cannot change a setting's
result shares its run with the one that can. Every run uses the same seeded scenarios, in lockstep unless
``--clock-mode realtime`` (the faults then act in wall time). With ``--multihost`` every episode runs across
three network-namespace hosts (deploy/multihost.py, root only), and a setting may delay a host's whole wire
(``--links h3`` or ``[setting.wire.h3]``): latency as a network makes it, measured in realtime. Output folder:

    scenarios/<run>/...   the scenario files of every run
    episodes/<run>/...    each episode's run folder
    stress.json           one row per (setting, handling): capture rate and its 95 % Wilson interval, median and
                          p90 time ratio and optimality ratio, and the run that answered it
    stress.png            per swept (link, parameter): capture rate with its interval and median optimality ratio
                          against the value, one curve per handling; combined settings as bars
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

from services.runtime.graph import load_graph

from .batch import Episode, run_all
from .bench import _f, _optimum_flag, planner_summary
from .executors import executor_for
from .generator import ranges_of, write_scenarios
from .multihost import impair_flags, namespaces_available
from .stress_plan import HANDLING, LINKS, WIRES, Run, Setting, from_file, grid, plan, sweep
from .toml_out import to_toml

ROW_KEYS = ("episodes", "captured", "success_rate", "success_ci95", "time_ratio_median", "time_ratio_p90",
            "optimality_ratio_median", "optimality_ratio_p90", "optimum_ordered", "failures")  # fmt: skip


SWEEP_DEFAULTS = {"links": ["detection"], "delays": [0.0, 100.0, 200.0, 300.0, 500.0]}


def settings_of(args) -> list[Setting]:
    """The settings the flags ask for (ValueError naming the flag on a bad one).

    A sweep runs unless ``--settings`` is the only thing asked for; its unset flags take SWEEP_DEFAULTS.
    """
    swept = not args.settings or any((args.links, args.delays, args.jitters, args.drops, args.grid))
    links = (args.links or SWEEP_DEFAULTS["links"]) if swept else []
    delays = (args.delays if args.delays is not None else SWEEP_DEFAULTS["delays"]) if swept else []
    for link in links:
        if link not in LINKS and link not in WIRES:
            raise ValueError(f"--links: unknown link {link!r}; links are {', '.join(LINKS)} (and, with "
                             f"--multihost, the wires {', '.join(WIRES)})")  # fmt: skip
    for handling in args.handling:
        if handling not in HANDLING:
            raise ValueError(f"--handling: unknown {handling!r}; choose from {', '.join(HANDLING)}")
    values = {"delay_ms": delays, "jitter_ms": args.jitters, "drop": args.drops}
    chosen = grid(links, values) if args.grid else sweep(links, values)
    chosen += from_file(Path(args.settings)) if args.settings else []
    graph = load_graph()
    for setting in chosen:
        for edge, _ in setting.faults:
            if (reason := graph.check_fault_key(edge)) is not None:
                raise ValueError(f"setting {setting.name!r}: faults.{edge}: {reason}")
        if setting.wire and not args.multihost:
            raise ValueError(f"setting {setting.name!r}: a wire delay needs --multihost (the hosts it is the wire of)")
        if setting.wire and args.clock_mode != "realtime":
            raise ValueError(f"setting {setting.name!r}: a wire delay changes no lockstep result (the world waits "
                             "for every message); use --clock-mode realtime")  # fmt: skip
    if args.multihost and (reason := namespaces_available()) is not None:
        raise ValueError(f"--multihost: {reason}")
    return chosen


def scenario_for(base: Path, folder: Path, run: Run) -> Path:
    """The base scenario with the run's faults and handling switches."""
    data = tomllib.loads(base.read_text())
    faults = data.setdefault("faults", {})
    for edge, params in run.faults:
        faults.setdefault(edge, {}).update(dict(params))
    for dotted, on in run.switches().items():
        section, key = dotted.split(".")
        data.setdefault(section, {})[key] = on
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / base.name
    path.write_text(to_toml(data))
    return path


def stress(args) -> int:
    executor = executor_for(args.jobs, args.scheduler)  # its flags checked before any file is written
    out = Path(args.out)
    bases = write_scenarios(out / "scenarios" / "base", range(args.seed, args.seed + args.episodes), ranges_of(args))
    settings = settings_of(args)
    runs, answer = plan(settings, args.handling)
    flags = ("--planner", args.planner, "--clock-mode", args.clock_mode, *_optimum_flag(args))
    episodes = [Episode(scenario_for(b, out / "scenarios" / r.tag, r), out / "episodes" / r.tag / b.stem, flags,
                        {"run": r.tag}, impair_flags(r.wire) if args.multihost else None)
                for r in runs for b in bases]  # fmt: skip
    print(f"stress: {len(settings)} settings x {len(args.handling)} handlings -> {len(runs)} runs "
          f"({len(runs) - 1} + the baseline) x {len(bases)} episodes = {len(episodes)}")  # fmt: skip
    results = run_all(episodes, executor, progress=not args.quiet, per_episode=True)
    summary = {r.tag: planner_summary([x for x in results if x["label"]["run"] == r.tag]) for r in runs}
    rows = [_row(s, h, answer[(s.name, h)], summary) for s in settings for h in args.handling]
    rows.insert(0, _row(Setting("baseline", ()), "all", Run((), ()), summary))
    report = {"planner": args.planner, "clock_mode": args.clock_mode, "multihost": args.multihost,
              "episodes_run": len(episodes), "rows": rows}  # fmt: skip
    (out / "stress.json").write_text(json.dumps(report, indent=2) + "\n")
    _print(rows)
    plot_stress(rows, out / "stress.png")
    print(f"stress: {out / 'stress.json'}")
    return 0


def _row(setting: Setting, handling: str, run: Run, summary: dict) -> dict:
    link, parameter, value = setting.curve or (None, None, None)
    return {"setting": setting.name, "link": link, "parameter": parameter, "value": value, "handling": handling,
            "run": run.tag} | {k: summary[run.tag][k] for k in ROW_KEYS}  # fmt: skip


def _print(rows: list[dict]) -> None:
    print(
        f"{'setting':<34} {'handling':>9} {'caught':>7} {'95% CI':>15} {'ratio p50':>9} {'opt p50':>8} {'opt p90':>8}"
    )
    for r in rows:
        ci = f"[{r['success_ci95'][0]:.2f}, {r['success_ci95'][1]:.2f}]" if r["success_ci95"] else "-"
        print(f"{r['setting']:<34} {r['handling']:>9} {r['captured']:>3}/{r['episodes']:<3} {ci:>15} "
              f"{_f(r['time_ratio_median']):>9} {_f(r['optimality_ratio_median']):>8} "
              f"{_f(r['optimality_ratio_p90']):>8}")  # fmt: skip


def plot_stress(rows: list[dict], path: Path) -> None:
    """Panels only for what was swept: a column per (link, parameter) of a sweep, one for combined settings."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = sorted({(r["link"], r["parameter"]) for r in rows if r["link"] is not None})
    combined = [r for r in rows if r["link"] is None and r["setting"] != "baseline"]
    columns = len(curves) + bool(combined)
    if not columns:
        return
    fig, axes = plt.subplots(2, columns, figsize=(4.4 * columns, 6.8), dpi=100, squeeze=False)
    baseline = rows[0]
    for col, (link, parameter) in enumerate(curves):
        for handling in dict.fromkeys(r["handling"] for r in rows[1:]):
            points = [r for r in rows if (r["link"], r["parameter"], r["handling"]) == (link, parameter, handling)
                      and r["value"]]  # value 0 is the baseline, drawn once  # fmt: skip
            sel = [baseline, *sorted(points, key=lambda r: r["value"])]
            xs = [r["value"] or 0.0 for r in sel]
            _rate_with_ci(axes[0][col], xs, sel, f"handling {handling}")
            axes[1][col].plot(xs, [r["optimality_ratio_median"] or float("nan") for r in sel], "-o", ms=3,
                              label=f"handling {handling}")  # fmt: skip
        axes[0][col].set_title(f"{link}: {parameter}")
        axes[1][col].set_xlabel(parameter)
    if combined:
        bars = [baseline, *combined]  # the baseline beside them, for the eye
        ax, xs = axes[0][-1], list(range(len(bars)))
        labels = [f"{r['setting']}\n{r['handling']}" for r in bars]
        ax.bar(xs, [r["success_rate"] or 0.0 for r in bars], color="0.8")
        _rate_with_ci(ax, xs, bars, None, fmt="none")  # the Wilson interval on every bar
        ax.set_xticks(xs, labels, fontsize=6, rotation=30, ha="right")
        ax.set_title("combined settings")
        axes[1][-1].bar(xs, [r["optimality_ratio_median"] or 0.0 for r in bars])
        axes[1][-1].set_xticks(xs, labels, fontsize=6, rotation=30, ha="right")
    for ax in axes[0]:
        ax.set_ylim(0, 1.05)
        ax.set_ylabel("capture rate (95 % Wilson)")
    for ax in axes[1]:
        ax.set_ylabel("median optimality ratio")
    if curves:
        axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _rate_with_ci(ax, xs, rows, label, fmt="-o") -> None:
    rates = [r["success_rate"] or 0.0 for r in rows]
    cis = [r["success_ci95"] or [rate, rate] for r, rate in zip(rows, rates, strict=True)]
    low = [max(0.0, rate - ci[0]) for rate, ci in zip(rates, cis, strict=True)]
    high = [max(0.0, ci[1] - rate) for rate, ci in zip(rates, cis, strict=True)]
    ax.errorbar(
        xs, rates, yerr=[low, high], fmt=fmt, ms=3, capsize=3, label=label, color="k" if fmt == "none" else None
    )
