"""Helpers for tests that start real processes: every one is stopped by its PID, nothing is left behind."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from services.common.config import PAPER_SCENARIO

ROOT = Path(__file__).resolve().parents[2]


def wait_for(predicate, timeout: float, what: str):
    """``predicate()``'s first truthy value within ``timeout`` s (polled every 50 ms), else AssertionError."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if value := predicate():
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def scenario_file(tmp_path: Path, replace: dict[str, str] | None = None, extra: str = "", name="s.toml") -> Path:
    """The paper scenario with textual replacements and extra TOML appended."""
    text = PAPER_SCENARIO.read_text()
    for old, new in (replace or {}).items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / name
    path.write_text(text + "\n" + extra)
    return path


def processes_with(marker: str) -> list[int]:
    """PIDs whose command line mentions ``marker`` (a run id or output folder)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if marker in cmdline:
            found.append(int(entry.name))
    return found


def ignore_sigint() -> None:
    """A child's ``preexec_fn``: start it with SIGINT ignored, as a script's background job (``&``, nohup, many CI
    runners) starts it, so that a test of Ctrl-C holds however pytest itself was started."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def capture_cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "deploy.cli", *args]


def run_capture(out: Path, *args: str, timeout: float = 400) -> tuple[subprocess.CompletedProcess, dict | None]:
    proc = subprocess.run(
        capture_cmd("run", *args, "--out", str(out)),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    report_path = out / "report.json"
    report = json.loads(report_path.read_text()) if report_path.exists() else None
    assert not processes_with(str(out)), "a process of the run survived it"
    return proc, report


@pytest.fixture
def no_leftovers(tmp_path):
    yield tmp_path
    assert not processes_with(str(tmp_path)), "a process started by this test is still running"
