"""The batch machinery without a run: executors, the episode folder's replacement, the process group, progress."""

from __future__ import annotations

import io
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rich.console import Console

from deploy.batch import Episode, _run_in_group, remove_attempts, replace_folder, run_episode_process
from deploy.cli import main
from deploy.executors import LocalExecutor, executor_for
from deploy.progress import EpisodeProgress
from tests.integration.conftest import ROOT, processes_with


def test_a_replaced_folder_holds_the_new_attempt_only_and_nothing_is_left_beside_it(tmp_path):
    out = tmp_path / "episode"
    for attempt in ("first", "second"):
        new = tmp_path / f".episode.part-{attempt}"
        (new / "logs").mkdir(parents=True)
        (new / f"{attempt}.json").write_text(attempt)
        replace_folder(new, out)
    assert sorted(p.name for p in out.rglob("*")) == ["logs", "second.json"]
    assert [p.name for p in tmp_path.iterdir()] == ["episode"]
    (tmp_path / ".episode.part-lost").mkdir()  # an attempt whose worker died, and its scenario
    (tmp_path / ".episode.part-lost.toml").write_text("")
    (tmp_path / ".other.part-running").mkdir()  # another episode's: not this one's to remove
    remove_attempts(out)
    assert sorted(p.name for p in tmp_path.iterdir()) == [".other.part-running", "episode"]


def _square(x: int) -> int:
    time.sleep(0.01 * (5 - x))  # the later tasks end first
    if x == 3:
        raise RuntimeError("episode 3 broke")
    return x * x


def test_the_local_executor_keeps_the_order_reports_every_start_and_end_and_survives_a_failed_task():
    started, finished = [], []
    results = LocalExecutor(jobs=3).map(
        _square, [(i,) for i in range(5)], lambda i, where: started.append((i, where)),
        lambda i, r: finished.append((i, r)), lambda i, exc: f"failed {i}: {exc}",
    )  # fmt: skip
    assert results == [0, 1, 4, "failed 3: episode 3 broke", 16]
    assert sorted(started) == [(i, "local") for i in range(5)]
    assert sorted(finished) == list(enumerate(results))


def test_jobs_and_scheduler_do_not_go_together(tmp_path, capsys):
    assert isinstance(executor_for(None, None), LocalExecutor)
    with pytest.raises(ValueError, match="--jobs"):
        executor_for(2, "tcp://127.0.0.1:8786")
    assert main(["bench", "--jobs", "2", "--scheduler", "tcp://127.0.0.1:8786", "--out", str(tmp_path / "b")]) == 2
    assert "--jobs: not with --scheduler" in capsys.readouterr().err
    assert not (tmp_path / "b").exists()  # refused before anything was written


def test_an_episode_whose_folder_cannot_be_made_fails_with_the_reason(tmp_path):
    (tmp_path / "file").write_text("")
    ep = Episode(tmp_path / "s.toml", tmp_path / "file" / "episode", (), {"planner": "x"})
    result = run_episode_process(ep, "")
    assert result["exit_status"] == 1 and "episode folder" in result["stderr_tail"]
    assert result["label"] == {"planner": "x"} and "captured" not in result


def _sleeps(marker: str) -> list[int]:
    """PIDs of the ``sleep MARKER`` processes themselves (not the command lines that mention them)."""
    return [pid for pid in processes_with(f"sleep {marker}")
            if Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")[0] == b"sleep"]  # fmt: skip


def _guarded(marker: str) -> list[str]:
    """The guard over a group that ignores SIGTERM (as a hung launcher would): only SIGKILL ends it."""
    stubborn = f"trap '' TERM; sleep {marker} & sleep {marker}"
    return [sys.executable, "-m", "deploy.episode_guard", "--grace", "0.5", "--", "sh", "-c", stubborn]


def test_an_episode_s_whole_process_group_is_stopped_when_it_times_out():
    marker = "61.2345"  # a duration no other process uses: how the test finds the group's processes
    status, reason = _run_in_group(_guarded(marker), timeout=1.0)
    assert status == 1 and "timed out" in reason
    assert not processes_with(marker)


def test_the_guard_stops_its_group_when_whoever_started_it_dies():
    """A Dask worker killed mid-episode runs no ``finally``: the guard, told by PR_SET_PDEATHSIG, stops the group."""
    marker = "61.3456"
    parent = subprocess.Popen([sys.executable, "-c", (
        "import subprocess, sys, time; from deploy.supervision import die_with_parent; "
        f"subprocess.Popen({_guarded(marker)!r}, start_new_session=True, preexec_fn=die_with_parent); time.sleep(60)"
    )], cwd=ROOT)  # fmt: skip
    try:
        deadline = time.monotonic() + 30
        while len(_sleeps(marker)) < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert len(_sleeps(marker)) == 2
    finally:
        parent.kill()
        parent.wait()
    deadline = time.monotonic() + 30
    while processes_with(marker) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not processes_with(marker)  # the sleeps, their shell and the guard


def _results():
    return [{"exit_status": 0, "captured": True, "capture_time_s": 12.5}, {"exit_status": 0, "captured": False},
            {"exit_status": 1}]  # fmt: skip


def test_progress_off_a_terminal_is_one_plain_line_per_finished_episode():
    stream = io.StringIO()
    names = ["intercept/hard-1", "intercept/hard-2", "paper/hard-1"]
    with EpisodeProgress(names, per_episode=True, console=Console(file=stream)) as bar:
        for i, result in enumerate(_results()):
            bar.started(i, "local")
            bar.finished(i, result)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 3 and "\x1b" not in stream.getvalue() and "\r" not in stream.getvalue()
    assert lines[0].startswith("[1/3] intercept/hard-1: captured at 12.5 s; captured 1 failed 0")
    assert lines[2].startswith("[3/3] paper/hard-1: failed (exit 1); captured 1 failed 1")
    quiet = io.StringIO()
    with EpisodeProgress(names, enabled=False, console=Console(file=quiet)) as bar:
        bar.finished(0, _results()[0])
    assert quiet.getvalue() == ""


def test_progress_on_a_terminal_shows_the_running_episodes_and_the_bar():
    stream = io.StringIO()
    names = ["intercept/hard-1", "intercept/hard-2", "paper/hard-1"]
    with EpisodeProgress(names, per_episode=True, console=Console(file=stream, force_terminal=True, width=120)) as bar:
        bar.started(0, "tcp://10.0.0.7:4001")
        bar.started(1, "local")
        assert sorted(bar.running) == [0, 1]
        bar.finished(0, _results()[0])
        bar.started(0, "late event")  # a start that arrives after its result is ignored
        assert sorted(bar.running) == [1]
        bar.finished(1, _results()[1])
        bar.finished(2, _results()[2])
    assert bar.running == {} and (bar.done, bar.caught, bar.failed) == (3, 1, 1)
    assert "3/3" in stream.getvalue() and "captured 1 failed 1" in stream.getvalue()
