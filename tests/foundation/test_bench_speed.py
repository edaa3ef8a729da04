"""deploy/bench_speed.py's table: the ratio is the whole system's factor over the world's, per camera."""

from __future__ import annotations

from deploy.bench_speed import print_results


def test_the_table_gives_each_cameras_ratio_and_the_services_breakdown(capsys):
    timing = {"planner": {"compute_p50": 2.5, "compute_p99": 9.0, "wait_p50": 4.0, "wait_p99": 8.0}}
    cpu = {"per_tick_ms": {"planner": 3.25, "launcher": 1.5}, "total_per_tick_ms": 4.75, "cores": 2,
           "realtime_factor_bound": 21.05}  # fmt: skip
    runs = {
        "model": {"realtime_factor": 12.0, "capture_time_s": 22.3, "timing_ms": timing, "cpu": cpu},
        "render": {"realtime_factor": 4.0, "capture_time_s": 22.2, "timing_ms": {}},
    }
    print_results({"model": 30.0, "render": 20.0}, runs)
    out = capsys.readouterr().out
    assert "40%" in out and "20%" in out  # 12 / 30 and 4 / 20
    assert "planner" in out and "2.50" in out and "9.00" in out and "3.25" in out  # its cpu per tick
    assert "cpu per tick 4.8 ms (launcher 1.5) on 2 cores: at most 21.1x real time" in out
    assert "70% of the world alone" in out  # 21.05 / 30
    assert "cpu: not reported" in out  # the render run had no figure
