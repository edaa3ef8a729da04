"""deploy/bench_speed.py's table: the ratio is the whole system's factor over the world's, per camera."""

from __future__ import annotations

from deploy.bench_speed import print_results


def test_the_table_gives_each_cameras_ratio_and_the_services_breakdown(capsys):
    timing = {"planner": {"compute_p50": 2.5, "compute_p99": 9.0, "wait_p50": 4.0, "wait_p99": 8.0}}
    runs = {
        "model": {"realtime_factor": 12.0, "capture_time_s": 22.3, "timing_ms": timing},
        "render": {"realtime_factor": 4.0, "capture_time_s": 22.2, "timing_ms": {}},
    }
    print_results({"model": 30.0, "render": 20.0}, runs)
    out = capsys.readouterr().out
    assert "40%" in out and "20%" in out  # 12 / 30 and 4 / 20
    assert "planner" in out and "2.50" in out and "9.00" in out
