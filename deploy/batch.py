"""Many episodes at once: each a `capture run` in its own process group of six processes, a few in parallel.

Every episode is an ordinary run folder (report.json, logs, plot), so a bench's episodes can be opened one by
one. A progress line on stderr counts finished episodes and their outcome.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path


@dataclass(frozen=True)
class Episode:
    scenario: Path
    out: Path
    flags: tuple[str, ...] = ()
    label: dict = field(default_factory=dict)  # what the summary groups by (planner, delay, ...)


def default_jobs() -> int:
    """Each episode keeps about two cores busy in bursts (world render + the chain): one per two cores, >= 1."""
    return max(1, (os.cpu_count() or 2) // 2)


def run_episode_process(ep: Episode, timeout: float = 1800.0) -> dict:
    cmd = [sys.executable, "-m", "deploy.cli", "run", str(ep.scenario), "--out", str(ep.out), "--no-images",
           *ep.flags]  # fmt: skip
    t0 = time.monotonic()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        status, stderr = proc.returncode, proc.stderr
    except subprocess.TimeoutExpired:
        status, stderr = 1, f"episode timed out after {timeout:g} s"
    report_path = ep.out / "report.json"
    report = json.loads(report_path.read_text()) if report_path.exists() else {}
    return report | {"label": ep.label, "exit_status": status, "stderr_tail": stderr[-500:],
                     "episode_dir": str(ep.out), "batch_wall_s": time.monotonic() - t0}  # fmt: skip


def run_all(episodes: list[Episode], jobs: int | None = None, progress: bool = True) -> list[dict]:
    jobs = jobs or default_jobs()
    results: list[dict] = [{} for _ in episodes]
    done = caught = failed = 0
    t0 = time.monotonic()
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(run_episode_process, ep): i for i, ep in enumerate(episodes)}
        for fut in as_completed(futures):
            r = results[futures[fut]] = fut.result()
            done += 1
            caught += bool(r.get("captured"))
            failed += r["exit_status"] != 0
            if progress:
                _bar(done, len(episodes), caught, failed, time.monotonic() - t0)
    if progress:
        print(file=sys.stderr)
    return results


def _bar(done: int, total: int, caught: int, failed: int, elapsed: float) -> None:
    width = 30
    filled = int(width * done / total)
    eta = elapsed / done * (total - done)
    line = (f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total} captured {caught} failed {failed} "
            f"elapsed {elapsed:5.0f} s eta {eta:5.0f} s")  # fmt: skip
    print(line, end="", file=sys.stderr, flush=True)
