"""Receiver-side fault injection for one subscription: delay, jitter, drop, duplication (seeded).

Pure: it is told the message's stamp and its arrival, and answers when to release each copy.

- Delay: every copy is held ``delay_s + jitter_s * u`` with u ~ U(-1, 1), clipped at zero.
- Drop: each message is dropped with probability ``drop``; a kept one is duplicated with probability
  ``duplicate`` (the copy gets its own jitter draw).
- Lockstep acts in sim time: a message stamped s and held d is released at the first tick k with
  k * tick_s >= s + d (docs/architecture.md, "Faults"), so the run stays deterministic. Realtime acts in wall
  time: it is released at arrival + d.

The draws come from one generator per (scenario seed, receiver, topic), consumed in arrival order, which in
lockstep is the tick order: the same seed gives the same drops and delays, message for message.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass

import numpy as np

_EPS = 1e-9  # ticks are k * tick_s in floating point: absorb the rounding of s + d at a tick boundary


@dataclass
class FaultCounters:
    dropped: int = 0
    delayed: int = 0
    duplicated: int = 0


class FaultGate:
    def __init__(self, seed: int, receiver: str, topic: str, delay_s=0.0, jitter_s=0.0, drop=0.0, duplicate=0.0):
        self.delay_s, self.jitter_s, self.drop, self.duplicate = delay_s, jitter_s, drop, duplicate
        self.rng = np.random.default_rng([seed, zlib.crc32(f"{receiver}/{topic}".encode())])
        self.counters = FaultCounters()

    @property
    def active(self) -> bool:
        return bool(self.delay_s or self.jitter_s or self.drop or self.duplicate)

    def holds(self) -> list[float]:
        """How long to hold each copy of the next message; [] means it is dropped."""
        if self.drop and self.rng.random() < self.drop:
            self.counters.dropped += 1
            return []
        copies = 2 if self.duplicate and self.rng.random() < self.duplicate else 1
        if copies == 2:
            self.counters.duplicated += 1
        holds = [self._hold() for _ in range(copies)]
        if any(h > 0 for h in holds):
            self.counters.delayed += 1
        return holds

    def _hold(self) -> float:
        jitter = self.jitter_s * (2.0 * self.rng.random() - 1.0) if self.jitter_s else 0.0
        return max(0.0, self.delay_s + jitter)

    def release_ticks(self, stamp: float, arrival_tick: int, tick_s: float) -> list[int]:
        """Lockstep: the tick at which each copy is delivered (never before the tick it arrived in)."""
        return [max(arrival_tick, math.ceil((stamp + h) / tick_s - _EPS)) for h in self.holds()]

    def release_times(self, arrival_wall: float) -> list[float]:
        """Realtime: the wall time at which each copy is delivered."""
        return [arrival_wall + h for h in self.holds()]
