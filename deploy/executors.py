"""Where a batch's episodes run: local threads each driving a `capture run` (``--jobs``), or a Dask cluster
(``--scheduler tcp://HOST:8786``, the optional ``cluster`` extra).

An executor maps one task function over a list of argument tuples and returns the results in order. It says when
each task starts (``started(i, where)``: local, or the worker's address) and when it ends (``finished(i, result)``),
for the progress display; a task that raised (on Dask also: its workers kept dying) gets ``failed(i, exc)`` as its
result, so one lost episode does not lose the batch. The task itself (deploy/batch.py, ``run_episode_process``)
is the same everywhere: its own router, its own process group killed in a ``finally``, its run folder replaced
atomically, so a task that a cluster runs twice (a worker lost mid-episode is rescheduled) leaves one complete
folder and the same report.
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from typing import Protocol

Started = Callable[[int, str], None]
Finished = Callable[[int, object], None]
Failed = Callable[[int, Exception], object]


class Executor(Protocol):
    def map(self, fn: Callable, tasks: Sequence[tuple], started: Started, finished: Finished,
            failed: Failed) -> list: ...  # fmt: skip


def _result(fut, i: int, failed: Failed):
    try:
        return fut.result()
    except Exception as exc:  # the task's own failure, not the client's (Ctrl-C is no Exception)
        return failed(i, exc)


def default_jobs() -> int:
    """Each episode keeps about two cores busy in bursts (world render + the chain): one per two cores, >= 1."""
    return max(1, (os.cpu_count() or 2) // 2)


class LocalExecutor:
    """``jobs`` tasks at once in threads of this process (each task's own work is its child processes)."""

    def __init__(self, jobs: int | None = None):
        self.jobs = jobs or default_jobs()

    def map(self, fn: Callable, tasks: Sequence[tuple], started: Started, finished: Finished,
            failed: Failed) -> list:  # fmt: skip
        results: list = [None] * len(tasks)

        def one(i: int, args: tuple):
            started(i, "local")
            return fn(*args)

        pool = ThreadPoolExecutor(max_workers=self.jobs)
        futures = {pool.submit(one, i, args): i for i, args in enumerate(tasks)}
        try:
            for fut in as_completed(futures):
                i = futures[fut]
                results[i] = _result(fut, i, failed)
                finished(i, results[i])
        except BaseException:  # Ctrl-C: nothing new starts, and the caller stops the running tasks
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown()
        return results


class DaskExecutor:
    """Tasks on the Dask cluster whose scheduler is at ``address``; parallelism is the workers' threads (start one
    single-threaded worker per two cores: an episode is six processes). Workers need the project installed."""

    def __init__(self, address: str, connect_timeout_s: float = 20.0):
        self.address = address
        self.connect_timeout_s = connect_timeout_s

    def map(self, fn: Callable, tasks: Sequence[tuple], started: Started, finished: Finished,
            failed: Failed) -> list:  # fmt: skip
        distributed = import_distributed()
        try:
            client = distributed.Client(self.address, timeout=self.connect_timeout_s, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise ValueError(f"--scheduler {self.address}: cannot reach the Dask scheduler: {exc}") from None
        token = uuid.uuid4().hex[:8]
        topic = f"capture-episode-started-{token}"
        try:
            client.subscribe_topic(topic, lambda event: started(*event[1]))
            futures = [client.submit(_on_worker, topic, fn, i, args, key=f"capture-episode-{token}-{i}", pure=False)
                       for i, args in enumerate(tasks)]  # fmt: skip
            index = {fut.key: i for i, fut in enumerate(futures)}
            results: list = [None] * len(tasks)
            try:
                for fut in distributed.as_completed(futures, loop=client.loop):
                    i = index[fut.key]
                    results[i] = _result(fut, i, failed)
                    finished(i, results[i])
            except BaseException:  # queued episodes are dropped; running ones end on their workers (wall-capped)
                client.cancel(futures)
                raise
            return results
        finally:
            client.close()


def _on_worker(topic: str, fn: Callable, i: int, args: tuple):
    """On a Dask worker: tell the client the task started (its address), then run it."""
    import distributed

    worker = distributed.get_worker()
    worker.log_event(topic, (i, worker.address))
    return fn(*args)


def import_distributed():
    try:
        import distributed
    except ImportError:
        msg = "--scheduler: Dask is not installed; install the cluster extra: pip install -e '.[cluster]'"
        raise ValueError(msg) from None
    return distributed


def executor_for(jobs: int | None, scheduler: str | None) -> Executor:
    """The executor the flags ask for (ValueError naming the flag when they conflict)."""
    if scheduler is None:
        return LocalExecutor(jobs)
    if jobs is not None:
        raise ValueError("--jobs: not with --scheduler (the cluster's worker threads set how many episodes run)")
    import_distributed()
    return DaskExecutor(scheduler)
