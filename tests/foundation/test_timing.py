"""The per-step compute / wait breakdown (services/runtime/timing.py) on a scripted clock."""

from __future__ import annotations

import pytest

from services.runtime import timing
from services.runtime.timing import StepTiming


def test_waits_and_computes_are_split_and_start_up_is_not_a_wait(monkeypatch):
    clock = iter([0.0, 5.0, 5.002, 5.010, 5.013, 5.020, 5.024])  # created; 3 steps of 2, 3, 4 ms, waits 8, 7 ms
    monkeypatch.setattr(timing.time, "perf_counter", lambda: next(clock))
    t = StepTiming()
    for _ in range(3):
        t.finished(t.started())
    assert t.compute == pytest.approx([0.002, 0.003, 0.004])
    assert t.wait == pytest.approx([0.008, 0.007])  # the 5 s before the first step was start-up
    s = t.summary()
    assert s["steps"] == 3 and s["compute_p50"] == pytest.approx(3.0) and s["wait_total_s"] == pytest.approx(0.015)
    assert "publish_p50" not in s  # nothing published: no figure rather than a made-up one


def test_samples_stay_bounded(monkeypatch):
    monkeypatch.setattr(timing, "MAX_SAMPLES", 10)
    t = StepTiming()
    for i in range(25):
        t.record(i, 0.0)
    assert len(t.compute) <= 10 and t.compute[-1] == 24
