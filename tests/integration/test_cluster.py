"""`capture bench --scheduler`: episodes on a Dask cluster give the local executor's summary on the same seeds."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

if os.environ.get("CI"):  # CI installs the cluster extra (make test): there the test must run, never skip
    import distributed
else:
    distributed = pytest.importorskip("distributed", reason="the cluster extra: pip install -e '.[cluster]'")
import psutil  # distributed's own dependency
from dask import config as dask_config  # distributed's own dependency

from deploy.batch import Episode, run_episode_process
from deploy.bench import without_wall_clock
from deploy.executors import DaskExecutor
from deploy.report import WALL_CLOCK_KEYS

from .conftest import ROOT, capture_cmd, ignore_sigint, processes_with

pytestmark = [pytest.mark.slow, pytest.mark.alone]

BENCH = ("bench", "--episodes", "2", "--seed", "3", "--planners", "intercept", "--camera-mode", "model",
         "--time-limit", "5", "--no-optimum", "--quiet")  # fmt: skip


def _bench(out: Path, *flags: str) -> dict:
    proc = subprocess.run(capture_cmd(*BENCH, "--out", str(out), *flags), cwd=ROOT, capture_output=True, text=True,
                          timeout=300)  # fmt: skip
    assert proc.returncode == 0, proc.stderr + proc.stdout
    assert "\x1b" not in proc.stderr and "\r" not in proc.stderr  # not a terminal: plain lines
    return json.loads((out / "summary.json").read_text())


def _report(folder: Path) -> dict:
    report = json.loads((folder / "report.json").read_text())
    return {k: v for k, v in report.items() if k not in WALL_CLOCK_KEYS}


def test_a_dask_cluster_gives_the_local_summary_and_a_retried_episode_is_harmless(tmp_path, monkeypatch):
    local = _bench(tmp_path / "local", "--jobs", "2")
    before = {p.pid for p in psutil.Process().children(recursive=True)}
    # every dask server (scheduler, nanny, worker) makes a scratch space with lock files, by default in
    # /tmp/dask-scratch-space, which outlives the cluster: here, in the test's folder (the environment for the
    # worker processes, the config for this one's scheduler)
    scratch = str(tmp_path / "dask-scratch")
    monkeypatch.setenv("DASK_TEMPORARY_DIRECTORY", scratch)
    with (
        dask_config.set({"temporary-directory": scratch}),
        distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            scheduler_port=0,
        ) as cluster,
    ):
        dask = _bench(tmp_path / "dask", "--scheduler", cluster.scheduler_address)
        # a task run again (a lost worker's task is rescheduled) replaces the same folder whole
        folder = tmp_path / "dask" / "episodes" / "intercept" / "hard-00003"
        first = _report(folder)
        scenario = tmp_path / "dask" / "scenarios" / "hard-00003.toml"
        ep = Episode(scenario, folder, ("--planner", "intercept", "--no-optimum"), {"planner": "intercept"})
        seen = []
        [again] = DaskExecutor(cluster.scheduler_address).map(
            run_episode_process, [(ep, scenario.read_text())], lambda i, where: seen.append(where),
            lambda i, r: None, lambda i, exc: pytest.fail(f"the task raised {exc!r}"),
        )  # fmt: skip
    assert dask["episodes"] == local["episodes"] == 2
    assert without_wall_clock(dask) == without_wall_clock(local)
    assert dask["planners"]["intercept"]["failures"] == []
    for name in ("hard-00003", "hard-00004"):
        a, b = (tmp_path / run / "episodes" / "intercept" / name for run in ("local", "dask"))
        assert _report(a) == _report(b), name
    assert again["exit_status"] == 0 and _report(folder) == first
    assert {k: v for k, v in again.items() if k in first} == first
    assert sorted(p.name for p in folder.parent.iterdir()) == ["hard-00003", "hard-00004"]  # no attempt left over
    assert seen and seen[0].startswith("tcp://127.0.0.1:")  # it ran on a worker, which said so
    assert not processes_with(str(tmp_path))
    assert (tmp_path / "dask-scratch" / "dask-scratch-space").is_dir()  # the servers' scratch went there
    left = [p.cmdline() for p in psutil.Process().children(recursive=True) if p.pid not in before]
    assert not [c for c in left if "resource_tracker" not in " ".join(c)], left  # the workers are gone too


def test_an_interrupted_bench_stops_its_running_episodes(tmp_path):
    """Ctrl-C: the episodes, each in its own process group out of the terminal's reach, are stopped all the same."""
    import signal
    import time

    out = tmp_path / "bench"
    proc = subprocess.Popen(capture_cmd(*BENCH, "--out", str(out), "--jobs", "2"), cwd=ROOT, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, preexec_fn=ignore_sigint)  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while not list((out / "episodes").glob("*/.*.part-*/logs/world.log")) and time.monotonic() < deadline:
            time.sleep(0.2)  # until an episode's services are starting
        assert processes_with(str(out)), "no episode started"
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=60)
    finally:
        proc.kill()
        proc.wait()
    assert proc.returncode == 130, stderr
    assert "interrupted; its local episodes were stopped" in stderr
    assert not processes_with(str(out))
    assert not (out / "summary.json").exists()
