"""A short, time-ordered history of events with the state after each, for out-of-sequence measurements.

Like robot_localization's history: every event (measurement or miss) is kept with its stamp and the tracker
state after applying it. An event older than the newest is inserted where its stamp belongs; the state just
before it is taken from the history and every later event is applied again, in order. Applying an event is a
pure function of (state, event), so the replayed result is exactly what the sorted sequence would have given.

Events older than ``window_s`` before the newest are dropped; the state after the last dropped one becomes the
base that replays start from when an event goes to the very front.
"""

from __future__ import annotations

import bisect
from collections.abc import Callable
from typing import Any, Generic, TypeVar

S = TypeVar("S")  # tracker state, treated as immutable
Apply = Callable[[S, Any], tuple[S, Any]]  # (state, event) -> (new state, outcome)


class ReplayHistory(Generic[S]):
    def __init__(self, initial: S, window_s: float, apply: Apply):
        self._apply = apply
        self._window_s = window_s
        self._base = initial
        self._base_stamp = float("-inf")
        self._stamps: list[float] = []
        self._events: list[Any] = []
        self._states: list[S] = []

    @property
    def latest(self) -> S:
        return self._states[-1] if self._states else self._base

    @property
    def newest_stamp(self) -> float | None:
        return self._stamps[-1] if self._stamps else None

    def accepts(self, stamp: float) -> bool:
        """Whether an event at ``stamp`` can still be placed in order (is not older than the window)."""
        newest = self.newest_stamp
        if newest is None or stamp >= newest:
            return True
        return stamp >= max(self._base_stamp, newest - self._window_s)

    def add(self, stamp: float, event: Any) -> tuple[Any, int]:
        """Apply ``event`` at ``stamp`` in order; returns its outcome and how many later events were replayed.

        Equal stamps keep arrival order. The caller checks ``accepts(stamp)`` first.
        """
        i = bisect.bisect_right(self._stamps, stamp)
        state, outcome = self._apply(self._states[i - 1] if i else self._base, event)
        self._stamps.insert(i, stamp)
        self._events.insert(i, event)
        self._states.insert(i, state)
        for k in range(i + 1, len(self._states)):
            state, _ = self._apply(state, self._events[k])
            self._states[k] = state
        replayed = len(self._states) - i - 1
        self._trim()
        return outcome, replayed

    def _trim(self):
        oldest_kept = self._stamps[-1] - self._window_s
        n = bisect.bisect_left(self._stamps, oldest_kept)
        if n:
            self._base, self._base_stamp = self._states[n - 1], self._stamps[n - 1]
            del self._stamps[:n], self._events[:n], self._states[:n]
