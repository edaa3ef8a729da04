"""Fault gates: sim-time release in lockstep, seeded drops, duplication."""

import pytest

from services.runtime.faults import FaultGate

TICK = 0.05


def test_no_fault_releases_in_the_arrival_tick():
    g = FaultGate(1, "estimator", "detection")
    assert not g.active
    assert [g.release_ticks(k * TICK, k, TICK) for k in range(5)] == [[k] for k in range(5)]


def test_delay_is_released_at_first_tick_after_stamp_plus_delay():
    g = FaultGate(1, "estimator", "detection", delay_s=0.2)
    for k in range(100):
        (rel,) = g.release_ticks(k * TICK, k, TICK)
        assert rel == k + 4  # exactly 200 ms at 50 ms ticks, despite floating-point tick stamps
    g = FaultGate(1, "estimator", "detection", delay_s=0.07)
    assert g.release_ticks(0.0, 0, TICK) == [2]  # 70 ms -> the first tick at or after it, 100 ms


def test_drop_half_is_seeded_and_reproducible():
    def count(seed):
        g = FaultGate(seed, "estimator", "detection", drop=0.5)
        return sum(1 for k in range(1000) if not g.release_ticks(k * TICK, k, TICK)), g.counters.dropped

    n, counted = count(7)
    assert n == counted
    assert 450 <= n <= 550
    assert count(7) == (n, counted)
    assert count(8) != count(7)


def test_gates_differ_per_receiver_and_topic():
    a = FaultGate(7, "estimator", "detection", drop=0.5)
    b = FaultGate(7, "planner", "estimate", drop=0.5)
    pa = [bool(a.holds()) for _ in range(64)]
    pb = [bool(b.holds()) for _ in range(64)]
    assert pa != pb


def test_jitter_bounds_and_duplicates():
    g = FaultGate(3, "world", "wheel_cmd", delay_s=0.1, jitter_s=0.05, duplicate=0.3)
    holds = [h for _ in range(2000) for h in g.holds()]
    assert min(holds) >= 0.05 - 1e-12 and max(holds) <= 0.15 + 1e-12
    assert len(holds) - 2000 == g.counters.duplicated
    assert 0.25 < g.counters.duplicated / 2000 < 0.35


def test_realtime_release_in_wall_time():
    g = FaultGate(3, "estimator", "detection", delay_s=0.2)
    assert g.release_times(10.0) == [pytest.approx(10.2)]
