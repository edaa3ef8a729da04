"""Where a service's tick goes: compute time (its step, publishing included) and wait time (for its inputs).

Per step the runtime records two wall-clock durations: *wait*, from the end of the previous step until this
step's inputs are joined (lockstep) or its trigger is released (realtime), and *compute*, the step itself with its
publishing (*publish*, the encoding and putting of its outputs, is also kept apart). In lockstep a tick's chain
is serial (world, perception, estimator, planner, world), so each service waits while the others compute. The
summary (percentiles in ms, totals in s) travels in ``NodeStats.timing`` and lands in the report's ``timing_ms``
(docs/architecture.md, "Speed"). Wall-clock figures: never part of the same-seed determinism check.

Beside them, the process's CPU time from its first step to its last (``cpu_total_s``, every thread: a planner's
solve worker and zenoh's own threads count), and per step (``cpu_per_step_ms``): what the service costs the
machine, whoever waits. Summed over the services (and the launcher's router and recorder), a tick's CPU over the
machine's cores bounds the lockstep realtime factor however the work overlaps.
"""

from __future__ import annotations

import time

import numpy as np

MAX_SAMPLES = 100_000  # ~80 min of 50 ms ticks: beyond it the oldest half is dropped (bounded memory)


class StepTiming:
    """Compute and wait durations per step, summarised on demand."""

    def __init__(self) -> None:
        self.compute: list[float] = []
        self.wait: list[float] = []
        self.publish: list[float] = []  # the part of compute spent encoding and putting the outputs
        self._free = time.perf_counter()  # when the last step ended (or the service started)
        self._cpu_first: float | None = None  # process CPU time when the first step started ...
        self._cpu_last = 0.0  # ... and when the last one ended
        self._cpu_steps = 0  # steps since then (the sample lists are bounded, this count is not)

    def started(self) -> float:
        """Mark the start of a step (its inputs are in); returns the mark for :meth:`finished`."""
        now = time.perf_counter()
        if self.compute:  # before the first step the service was starting up, not waiting for a tick
            self._add(self.wait, now - self._free)
        elif self._cpu_first is None:
            self._cpu_first = time.process_time()
        return now

    def finished(self, started: float) -> None:
        """Mark the end of the step begun at ``started``."""
        self._free = time.perf_counter()
        self._add(self.compute, self._free - started)
        self._cpu_last = time.process_time()
        self._cpu_steps += 1

    def record(self, compute_s: float, wait_s: float) -> None:
        """One step measured by its caller (the realtime world, whose waits are interleaved with its work)."""
        self._add(self.compute, compute_s)
        self._add(self.wait, wait_s)
        self._cpu_last = time.process_time()
        if self._cpu_first is None:  # the first step's own CPU is not counted: its start was not marked
            self._cpu_first = self._cpu_last
        else:
            self._cpu_steps += 1

    def published(self, seconds: float) -> None:
        """Record the publishing part of the current step."""
        self._add(self.publish, seconds)

    @staticmethod
    def _add(samples: list[float], x: float) -> None:
        if len(samples) >= MAX_SAMPLES:
            del samples[: MAX_SAMPLES // 2]
        samples.append(x)

    def summary(self) -> dict[str, float]:
        """``<compute|publish|wait>_<p50|p99>`` in ms, ``<...>_total_s``, ``steps``, and ``cpu_total_s`` and
        ``cpu_per_step_ms`` once a step has run."""
        out: dict[str, float] = {"steps": float(len(self.compute))}
        if self._cpu_first is not None and self._cpu_steps:
            cpu = max(self._cpu_last - self._cpu_first, 0.0)
            out |= {"cpu_total_s": cpu, "cpu_per_step_ms": cpu / self._cpu_steps * 1000.0}
        for name, samples in (("compute", self.compute), ("publish", self.publish), ("wait", self.wait)):
            if samples:
                p50, p99 = np.percentile(samples, [50, 99]) * 1000.0
                out |= {f"{name}_p50": float(p50), f"{name}_p99": float(p99), f"{name}_total_s": float(sum(samples))}
        return out
