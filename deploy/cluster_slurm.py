"""A Dask cluster of Slurm jobs for `capture bench` and `capture stress` (dask-jobqueue; an example, not run in CI).

    pip install -e '.[cluster,slurm]'     # on the login node, into a venv the compute nodes see (shared home)
    python -m deploy.cluster_slurm --jobs 4 --cpus 16 --walltime 02:00:00 -- bench --episodes 200 --out runs/b
    python -m deploy.cluster_slurm --jobs 4 --cpus 16          # prints the scheduler's address and waits (Ctrl-C)
    capture bench --scheduler tcp://LOGIN-NODE:PORT ...         # ... from another shell

Each Slurm job holds ``--cpus`` cores and runs ``--cpus // 2`` single-threaded workers: an episode is six processes
keeping about two cores busy, so one episode per two cores (dask-jobqueue's ``cores`` and ``processes`` are both
``cpus // 2``: one thread each; ``job_cpu`` asks Slurm for all the cores). The scheduler runs in this process on
the login node; workers reach it on ``--interface``. Episode folders are written on the workers at the client's
``--out`` path, so put it on the shared filesystem (the summary itself comes back with the results).
"""

from __future__ import annotations

import argparse
import time


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--jobs", type=int, default=2, help="Slurm jobs (nodes) to start")
    p.add_argument("--cpus", type=int, default=16, help="cores per job; one worker per two")
    p.add_argument("--memory", default="32GB", help="memory per job")
    p.add_argument("--walltime", default="01:00:00")
    p.add_argument("--queue", help="Slurm partition")
    p.add_argument("--account", help="Slurm account")
    p.add_argument("--interface", help="network interface the workers reach the scheduler on, e.g. ib0")
    p.add_argument("capture", nargs=argparse.REMAINDER, help="after --: a capture bench/stress command to run on it")
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    from dask_jobqueue import SLURMCluster  # the slurm extra

    workers = max(1, args.cpus // 2)
    cluster = SLURMCluster(cores=workers, processes=workers, job_cpu=args.cpus, memory=args.memory,
                           walltime=args.walltime, queue=args.queue, account=args.account,
                           interface=args.interface)  # fmt: skip
    with cluster:
        cluster.scale(jobs=args.jobs)
        print(f"Dask scheduler at {cluster.scheduler_address}: {args.jobs} jobs x {workers} workers", flush=True)
        command = [a for a in args.capture if a != "--"]
        if command:
            from .cli import main as capture

            return capture([*command, "--scheduler", cluster.scheduler_address])
        try:
            while True:
                time.sleep(3600)
        except KeyboardInterrupt:
            return 0


if __name__ == "__main__":
    raise SystemExit(main())
