"""A batch's progress on stderr: on a terminal a live display (rich), elsewhere one plain line per finished episode.

Terminal: one bar over all episodes with the captures, failures, elapsed time and ETA; with ``per_episode`` (stress
sweeps) also one line per running episode, its name, where it runs (``local`` or the Dask worker) and for how
long. Not a terminal (CI logs, a file): ``[done/total] name: outcome`` lines only, no control characters. Called
from executor threads (and the Dask client's event loop), so every update takes the lock.
"""

from __future__ import annotations

import sys
import threading
import time

from rich.console import Console, Group
from rich.live import Live
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    SpinnerColumn,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)


class EpisodeProgress:
    def __init__(self, names: list[str], enabled: bool = True, per_episode: bool = False,
                 console: Console | None = None):  # fmt: skip
        self.names = names
        self.enabled = enabled
        self.per_episode = per_episode
        self.console = console or Console(file=sys.stderr)
        self.stream = self.console.file
        self.live = enabled and self.console.is_terminal
        self.done = self.caught = self.failed = 0
        self.running: dict[int, TaskID] = {}
        self.ended: set[int] = set()
        self._lock = threading.Lock()
        self._t0 = time.monotonic()

    def __enter__(self) -> EpisodeProgress:
        self._t0 = time.monotonic()
        if not self.live:
            return self
        self.overall = Progress(
            TextColumn("episodes"), BarColumn(), MofNCompleteColumn(),
            TextColumn("captured {task.fields[caught]} failed {task.fields[failed]}"),
            TimeElapsedColumn(), TextColumn("eta"), TimeRemainingColumn(), console=self.console,
        )  # fmt: skip
        self.bar = self.overall.add_task("episodes", total=len(self.names), caught=0, failed=0)
        self.episodes = Progress(
            SpinnerColumn(), TextColumn("{task.description}", markup=False),
            TextColumn("{task.fields[where]}", markup=False, style="dim"), TimeElapsedColumn(), console=self.console,
        )  # fmt: skip
        shown = (self.episodes, self.overall) if self.per_episode else (self.overall,)
        self._display = Live(Group(*shown), console=self.console, refresh_per_second=4)
        self._display.start()
        return self

    def __exit__(self, *exc) -> None:
        if self.live:
            self._display.stop()

    def started(self, i: int, where: str) -> None:
        """Episode ``i`` started ``where``; an event that arrives after its result (Dask) is ignored."""
        with self._lock:
            if self.live and self.per_episode and i not in self.ended and i not in self.running:
                self.running[i] = self.episodes.add_task(self.names[i], total=None, where=where)

    def finished(self, i: int, result: dict) -> None:
        with self._lock:
            self.ended.add(i)
            self.done += 1
            self.caught += bool(result.get("captured"))
            self.failed += result.get("exit_status") != 0
            if i in self.running:
                self.episodes.remove_task(self.running.pop(i))
            if self.live:
                self.overall.update(self.bar, completed=self.done, caught=self.caught, failed=self.failed)
            elif self.enabled:
                print(self._line(i, result), file=self.stream, flush=True)

    def _line(self, i: int, result: dict) -> str:
        elapsed = time.monotonic() - self._t0
        eta = elapsed / self.done * (len(self.names) - self.done)
        return (f"[{self.done}/{len(self.names)}] {self.names[i]}: {outcome(result)}; captured {self.caught} "
                f"failed {self.failed}; elapsed {elapsed:.0f} s eta {eta:.0f} s")  # fmt: skip


def outcome(result: dict) -> str:
    if result.get("exit_status") != 0:
        return f"failed (exit {result.get('exit_status')})"
    t = result.get("capture_time_s")
    return f"captured at {t:.1f} s" if result.get("captured") and t is not None else "not captured"
