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


def test_cpu_per_tick_sums_the_processes_and_bounds_the_realtime_factor():
    """The report's cpu: each service's CPU per step, the launcher's per tick (its clocks), their sum, and
    tick x cores / sum, the fastest any overlap of that work can run."""
    from pathlib import Path

    from deploy.launcher import RunResult
    from deploy.report import cpu_per_tick

    stats = {"planner": SimpleNamespace(timing={"cpu_per_step_ms": 20.0}),
             "world": SimpleNamespace(timing={"cpu_per_step_ms": 8.0}),
             "perception": SimpleNamespace(timing={})}  # fmt: skip  # a service that never stepped: no figure
    result = RunResult(0, "", "r1", Path("."), stats=stats, launcher_cpu_s=0.6, clocks=101)
    cpu = cpu_per_tick(result, 0.05, cores=2)
    assert cpu["per_tick_ms"] == pytest.approx({"planner": 20.0, "world": 8.0, "launcher": 6.0})
    assert cpu["total_per_tick_ms"] == pytest.approx(34.0) and cpu["cores"] == 2
    assert cpu["realtime_factor_bound"] == pytest.approx(50.0 * 2 / 34.0)
    assert cpu_per_tick(RunResult(1, "", "r1", Path(".")), 0.05) is None  # nothing ran
    assert "cpu" in WALL_CLOCK_KEYS
