"""One bench on the local executor and on a Dask LocalCluster of as many single-threaded workers: wall times, and
whether the two summaries agree (they must: same seeds, lockstep).

    python -m deploy.bench_cluster --episodes 4 --workers 2 --time-limit 10 --rounds 2

The cluster's start-up is timed apart from its bench. On one machine the cluster cannot be faster than the same
number of local jobs; what it shows is the executor's overhead, before the cluster spreads over machines.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from .bench import without_wall_clock
from .cli import main as capture
from .executors import import_distributed


def _bench(flags: list[str], out: Path, *executor: str) -> float:
    t0 = time.monotonic()
    if capture([*flags, "--out", str(out), *executor]) != 0:
        raise SystemExit(f"capture bench {' '.join(executor)} failed")
    return time.monotonic() - t0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=4)
    p.add_argument("--workers", type=int, default=2, help="local jobs, and the cluster's workers")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--time-limit", type=float, default=10.0, metavar="S")
    p.add_argument("--rounds", type=int, default=2, help="runs of each executor, in ABBA order")
    p.add_argument("--out", default="runs/bench_cluster")
    args = p.parse_args(argv)
    distributed = import_distributed()
    out = Path(args.out)
    flags = ["bench", "--episodes", str(args.episodes), "--seed", str(args.seed), "--planners", "intercept",
             "--camera-mode", "model", "--time-limit", str(args.time_limit), "--no-optimum", "--quiet"]  # fmt: skip
    walls: dict[str, list[float]] = {"local": [], "dask": []}
    t0 = time.monotonic()
    with distributed.LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:  # fmt: skip
        start_s = time.monotonic() - t0
        executor = {"local": ("--jobs", str(args.workers)), "dask": ("--scheduler", cluster.scheduler_address)}
        # ABBA order: a load that drifts during the measurement weighs on both executors alike
        for k in range(args.rounds):
            for name in ("local", "dask") if k % 2 == 0 else ("dask", "local"):
                walls[name].append(_bench(flags, out / f"{name}{k}", *executor[name]))
    summaries = [without_wall_clock(_summary(out / f"{name}{k}")) for name in walls for k in range(args.rounds)]
    same = all(s == summaries[0] for s in summaries)
    print(f"{args.episodes} episodes, {args.workers} in parallel, model camera, {args.time_limit:g} s limit")
    for name, label in (("local", f"local executor --jobs {args.workers}"), ("dask", f"Dask {args.workers} workers")):
        each = ", ".join(f"{w:.1f}" for w in walls[name])
        print(f"{label:<26} mean {sum(walls[name]) / len(walls[name]):6.1f} s  ({each})")
    print(f"cluster start-up {start_s:.1f} s; dask / local {sum(walls['dask']) / sum(walls['local']):.2f}")
    print(f"same summary on every run (less wall-clock figures): {'yes' if same else 'NO'}")
    return 0 if same else 1


def _summary(folder: Path) -> dict:
    return json.loads((folder / "summary.json").read_text())


if __name__ == "__main__":
    raise SystemExit(main())
