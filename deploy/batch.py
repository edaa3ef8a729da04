"""Many episodes at once: each a `capture run` in its own process group of six processes, on an executor.

Every episode is an ordinary run folder (report.json, logs, plot), so a bench's episodes can be opened one by
one. An episode task carries its scenario's text (a cluster worker need not see the client's files) and is
idempotent: it runs in a fresh sibling folder and only a finished run replaces the episode's folder, by renames,
so a retried task overwrites the same folder whole and never mixes two attempts. Its own router is the
launcher's (a free loopback port on the machine it runs on). Executors: deploy/executors.py; progress:
deploy/progress.py.
"""

from __future__ import annotations

import contextlib
import glob
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
import uuid
from dataclasses import dataclass, field, replace
from pathlib import Path

from .executors import Executor, LocalExecutor
from .progress import EpisodeProgress
from .supervision import die_with_parent

GUARD_GRACE_S = 10.0  # SIGTERM to SIGKILL: the launcher's own grace (5 s) to stop its services, and some
_RUNNING: set[subprocess.Popen] = set()  # the episodes this process runs now (their group leaders)
_LOCK = threading.Lock()


@dataclass(frozen=True)
class Episode:
    scenario: Path
    out: Path
    flags: tuple[str, ...] = ()
    label: dict = field(default_factory=dict)  # what the summary groups by (planner, delay, ...)
    hosts: tuple[str, ...] | None = None  # None: one host; else across three (deploy/multihost.py) with these flags


def run_episode_process(ep: Episode, scenario_text: str, timeout: float = 1800.0) -> dict:
    """Run one episode into ``ep.out`` (replaced whole on success or failure alike); its report with the batch's
    fields: label, exit status, stderr tail, episode folder, wall time."""
    t0 = time.monotonic()
    out = Path(ep.out)
    part = out.with_name(f".{out.name}.part-{uuid.uuid4().hex[:8]}")
    scenario = part.with_name(part.name + ".toml")  # beside the attempt: a lost one's is swept with it
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        scenario.write_text(scenario_text)
        status, stderr = _run_in_group(_run_cmd(scenario, part, ep.flags, ep.hosts), timeout)
        report = read_report(part / "report.json")
        replace_folder(part, out)
    except OSError as exc:
        shutil.rmtree(part, ignore_errors=True)
        report, status, stderr = {}, 1, f"episode folder {out}: {exc.strerror or exc}"
    finally:
        with contextlib.suppress(OSError):
            scenario.unlink(missing_ok=True)
    return report | batch_fields(ep, status, stderr, time.monotonic() - t0)


def batch_fields(ep: Episode, status: int, stderr: str, wall_s: float) -> dict:
    """What the batch adds to an episode's report (all of a failed task's result)."""
    return {"label": ep.label, "exit_status": status, "stderr_tail": stderr[-500:], "episode_dir": str(ep.out),
            "batch_wall_s": wall_s}  # fmt: skip


def read_report(path: Path) -> dict:
    """The run's report; none when the run wrote none (or, killed mid-write, a cut one)."""
    try:
        return json.loads(path.read_text())
    except (FileNotFoundError, ValueError):
        return {}


def _run_cmd(scenario: Path, out: Path, flags: tuple[str, ...], hosts: tuple[str, ...] | None = None) -> list[str]:
    """`capture run` (or the three-host run with ``hosts``' flags) under the episode's guard
    (deploy/episode_guard.py), the leader of its process group."""
    where = (
        ["deploy.cli", "run", str(scenario)]
        if hosts is None
        else ["deploy.multihost", *hosts, "--scenario", str(scenario)]
    )
    run = [sys.executable, "-m", *where, "--out", str(out), "--no-images", *flags]
    return [sys.executable, "-m", "deploy.episode_guard", "--grace", f"{GUARD_GRACE_S:g}", "--", *run]


def _run_in_group(cmd: list[str], timeout: float) -> tuple[int, str]:
    """Run ``cmd`` as the leader of a new process group (all it starts joins it) and, whatever happens, stop the
    whole group before returning. The leader gets SIGTERM when this thread ends (a worker lost mid-episode), so
    the guard stops the group even when no ``finally`` here runs."""
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL,
                            text=True, start_new_session=True, preexec_fn=die_with_parent)  # fmt: skip
    with _LOCK:
        _RUNNING.add(proc)
    try:
        _, stderr = proc.communicate(timeout=timeout)
        return proc.returncode, stderr
    except subprocess.TimeoutExpired:
        return 1, f"episode timed out after {timeout:g} s"
    finally:
        _stop_group(proc)
        with _LOCK:
            _RUNNING.discard(proc)


def stop_running() -> None:
    """SIGTERM to every episode this process is running (a bench interrupted): in their own sessions they do not
    get the terminal's Ctrl-C. Each guard stops its group, and each task's ``finally`` makes sure of it."""
    with _LOCK:
        for proc in _RUNNING:
            _signal_leader(proc, signal.SIGTERM)


def _stop_group(proc: subprocess.Popen) -> None:
    """SIGTERM to the leader alone (the guard passes one SIGTERM to the group, then SIGKILL after its grace), then
    SIGKILL to the group here too: stragglers, even when the leader has exited."""
    if proc.poll() is None:
        _signal_leader(proc, signal.SIGTERM)
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.communicate(timeout=GUARD_GRACE_S + 5.0)
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGKILL)  # a session leader's group id is its pid
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.communicate(timeout=5.0)


def _signal_leader(proc: subprocess.Popen, sig: int) -> None:
    with contextlib.suppress(ProcessLookupError):
        proc.send_signal(sig)


def replace_folder(new: Path, out: Path) -> None:
    """Put folder ``new`` at ``out`` by renames: a reader sees the old folder or the new one, never a mix (a
    concurrent attempt that got there first is moved aside and removed)."""
    for _ in range(3):
        if out.exists():
            old = out.with_name(f".{out.name}.old-{uuid.uuid4().hex[:8]}")
            with contextlib.suppress(FileNotFoundError):
                out.rename(old)
            shutil.rmtree(old, ignore_errors=True)
        try:
            new.rename(out)
            return
        except OSError:  # another attempt renamed its folder in between: move that one aside too
            if not out.exists():
                raise
    raise OSError(f"cannot move {new} to {out}: another attempt keeps replacing it")


def run_all(episodes: list[Episode], executor: Executor | None = None, progress: bool = True,
            per_episode: bool = False) -> list[dict]:  # fmt: skip
    """Every episode's result, in order. ``per_episode``: the progress shows a line per running episode."""
    executor = executor or LocalExecutor()
    tasks = [(replace(ep, out=Path(ep.out).resolve()), Path(ep.scenario).read_text())
             for ep in episodes]  # fmt: skip
    names = [_name(ep) for ep in episodes]

    def failed(i: int, exc: Exception) -> dict:
        return batch_fields(tasks[i][0], 1, f"episode task failed: {exc!r}", 0.0)

    with EpisodeProgress(names, enabled=progress, per_episode=per_episode) as bar:
        try:
            results = executor.map(run_episode_process, tasks, bar.started, bar.finished, failed)
        except BaseException:
            stop_running()
            raise
    for ep, _ in tasks:
        remove_attempts(ep.out)
    return results


def remove_attempts(out: Path) -> None:
    """Remove what unfinished attempts left beside ``out`` (a task whose worker died mid-episode): once every
    result is in, no attempt is still writing there."""
    for stale in out.parent.glob(f".{glob.escape(out.name)}.part-*"):
        if stale.is_dir():
            shutil.rmtree(stale, ignore_errors=True)
        else:
            stale.unlink(missing_ok=True)


def _name(ep: Episode) -> str:
    """The episode's folder below the batch's episodes/ folder, e.g. ``intercept/hard-0003``."""
    return f"{Path(ep.out).parent.name}/{Path(ep.out).name}"
