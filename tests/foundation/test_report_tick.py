"""The report's planner_tick_ms: the planner's per-step computing time, a wall-clock key."""

from types import SimpleNamespace

import pytest

from deploy.report import WALL_CLOCK_KEYS, _planner_tick_ms


def test_planner_tick_ms_percentiles_and_wall_clock():
    plans = [SimpleNamespace(compute_ms=float(ms)) for ms in range(1, 101)] + [SimpleNamespace(compute_ms=None)]
    out = _planner_tick_ms(plans)
    assert out["p50"] == pytest.approx(50.5) and out["p99"] == pytest.approx(99.01) and out["max"] == 100.0
    assert out["steps"] == 100
    assert _planner_tick_ms([SimpleNamespace(compute_ms=None)]) is None
    assert "planner_tick_ms" in WALL_CLOCK_KEYS  # excluded from the same-seed determinism check
