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


def test_the_process_cpu_from_the_first_step_to_the_last_is_reported(monkeypatch):
    """cpu_total_s spans the first step's start to the last step's end (start-up before it is not counted),
    per step on average in cpu_per_step_ms."""
    cpu = iter([3.0, 3.010, 3.025, 3.040])  # start-up used 3 s; steps and what lies between use 40 ms
    monkeypatch.setattr(timing.time, "process_time", lambda: next(cpu))
    t = StepTiming()
    assert "cpu_total_s" not in t.summary()  # no step yet: no figure
    for _ in range(3):
        t.finished(t.started())
    s = t.summary()
    assert s["cpu_total_s"] == pytest.approx(0.040) and s["cpu_per_step_ms"] == pytest.approx(40.0 / 3)


def test_the_cpu_figure_is_this_process_s_cpu_not_its_wall_time():
    """A step that sleeps costs next to no CPU; one that computes costs what it computes."""
    import time

    t = StepTiming()
    t.finished(t.started())
    t.finished(t.started())
    time.sleep(0.2)  # between steps: waiting for a tick
    start, spun = t.started(), time.process_time()
    while time.process_time() - spun < 0.05:
        pass
    t.finished(start)
    s = t.summary()
    assert 0.05 <= s["cpu_total_s"] < 0.15


def test_the_cpu_per_step_counts_every_step_beyond_the_bounded_samples(monkeypatch):
    monkeypatch.setattr(timing, "MAX_SAMPLES", 10)
    cpu = iter(range(100))  # one CPU second per mark
    monkeypatch.setattr(timing.time, "process_time", lambda: float(next(cpu)))
    t = StepTiming()
    for _ in range(25):
        t.record(0.001, 0.0)  # the realtime world's path: the first record starts the count
    s = t.summary()
    assert len(t.compute) <= 10 and s["cpu_total_s"] == 24.0 and s["cpu_per_step_ms"] == 1000.0
