"""`capture stress`: capture rate and time ratio against injected delay, jitter and drops, on chosen links.

Links (receiver-side, docs/architecture.md, "Faults"): ``detection`` = estimator/detection, ``estimate`` =
planner/estimate and capture/estimate, ``wheel_cmd`` = world/wheel_cmd. Every setting runs the same seeded
scenarios in lockstep, with the estimator's delay handling on and off, so each curve is paired across settings.
Output folder:

    scenarios/<setting>/...   the scenario files of every setting
    episodes/...              each episode's run folder
    stress.json               one row per (link, parameter, value, delay handling): capture rate + 95 % CI,
                              median and p90 time ratio and optimality ratio (capture time / computed optimum)
    stress.png                capture rate, median time ratio and median optimality ratio against each parameter
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

from .batch import Episode, run_all
from .bench import _f, _optimum_flag, planner_summary
from .generator import GeneratorRanges, write_scenarios
from .toml_out import to_toml

LINKS = {
    "detection": ("estimator/detection",),
    "estimate": ("planner/estimate", "capture/estimate"),
    "wheel_cmd": ("world/wheel_cmd",),
}
PARAMETERS = {"delay_ms": "delay_ms", "jitter_ms": "jitter_ms", "drop": "drop"}
ROW_KEYS = ("episodes", "captured", "success_rate", "success_ci95", "time_ratio_median", "time_ratio_p90",
            "optimality_ratio_median", "optimality_ratio_p90", "optimum_ordered", "failures")  # fmt: skip


def variant(base: Path, folder: Path, link: str, parameter: str, value: float, compensation: bool) -> Path:
    data = tomllib.loads(base.read_text())
    faults = data.setdefault("faults", {})
    for key in LINKS[link]:
        faults.setdefault(key, {})[parameter] = float(value)
    data.setdefault("estimator", {})["delay_compensation"] = compensation
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / base.name
    path.write_text(to_toml(data))
    return path


def settings(args) -> list[tuple[str, str, float]]:
    rows = []
    for link in args.links:
        if link not in LINKS:
            raise ValueError(f"--links: unknown link {link!r}; links are {', '.join(LINKS)}")
        for parameter, values in (("delay_ms", args.delays), ("jitter_ms", args.jitters), ("drop", args.drops)):
            rows += [(link, parameter, float(v)) for v in values or []]
    return rows


def stress(args) -> int:
    out = Path(args.out)
    ranges = GeneratorRanges(time_limit_s=args.time_limit, camera_mode=args.camera_mode)
    bases = write_scenarios(out / "scenarios" / "base", range(args.seed, args.seed + args.episodes), ranges)
    episodes = []
    for link, parameter, value in settings(args):
        for comp in (True, False):
            tag = f"{link}-{parameter}-{value:g}-{'comp' if comp else 'nocomp'}"
            label = {"link": link, "parameter": parameter, "value": value, "delay_compensation": comp}
            for base in bases:
                path = variant(base, out / "scenarios" / tag, link, parameter, value, comp)
                flags = ("--planner", args.planner, *_optimum_flag(args))
                episodes.append(Episode(path, out / "episodes" / tag / base.stem, flags, label))
    results = run_all(episodes, jobs=args.jobs, progress=not args.quiet)
    rows = []
    for key in dict.fromkeys(tuple(sorted(r["label"].items())) for r in results):
        group = [r for r in results if tuple(sorted(r["label"].items())) == key]
        s = planner_summary(group)
        rows.append(dict(key) | {k: s[k] for k in ROW_KEYS})
    (out / "stress.json").write_text(json.dumps({"planner": args.planner, "rows": rows}, indent=2) + "\n")
    _print(rows)
    plot_stress(rows, out / "stress.png")
    print(f"stress: {out / 'stress.json'}")
    return 0


def _print(rows: list[dict]) -> None:
    print(f"{'link':<10} {'parameter':<10} {'value':>7} {'comp':>5} {'rate':>6} {'ratio p50':>9} {'opt p50':>8} "
          f"{'opt p90':>8}")  # fmt: skip
    for r in rows:
        rate = "-" if r["success_rate"] is None else f"{r['success_rate']:.2f}"
        ratio = _f(r["time_ratio_median"])
        comp = "on" if r["delay_compensation"] else "off"
        print(f"{r['link']:<10} {r['parameter']:<10} {r['value']:>7g} {comp:>5} {rate:>6} {ratio:>9} "
              f"{_f(r['optimality_ratio_median']):>8} {_f(r['optimality_ratio_p90']):>8}")  # fmt: skip


def plot_stress(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = sorted({(r["link"], r["parameter"]) for r in rows})
    if not panels:
        return
    fig, axes = plt.subplots(3, len(panels), figsize=(4.2 * len(panels), 9.5), dpi=100, squeeze=False)
    for col, (link, parameter) in enumerate(panels):
        for comp, style in ((True, "-o"), (False, "--s")):
            sel = sorted((r for r in rows if (r["link"], r["parameter"], r["delay_compensation"]) ==
                          (link, parameter, comp)), key=lambda r: r["value"])  # fmt: skip
            xs = [r["value"] for r in sel]
            label = f"delay handling {'on' if comp else 'off'}"
            axes[0][col].plot(xs, [r["success_rate"] or 0 for r in sel], style, label=label)
            axes[1][col].plot(xs, [r["time_ratio_median"] or float("nan") for r in sel], style, label=label)
            axes[2][col].plot(xs, [r["optimality_ratio_median"] or float("nan") for r in sel], style, label=label)
        axes[0][col].set_title(f"{link}: {parameter}")
        axes[0][col].set_ylim(0, 1.05)
        axes[0][col].set_ylabel("capture rate")
        axes[1][col].set_ylabel("median time ratio")
        axes[2][col].set_ylabel("median optimality ratio")
        axes[2][col].set_xlabel(parameter)
        axes[0][col].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
