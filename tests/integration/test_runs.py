"""Real multi-process runs of the whole system (five OS processes on zenoh), lockstep unless said otherwise."""

from __future__ import annotations

import pytest

from deploy.report import WALL_CLOCK_KEYS

from .conftest import run_capture, scenario_file

pytestmark = pytest.mark.slow

DROP = '[faults."capture/estimate"]\ndrop = 0.5\n'


def _without_wall_clock(report: dict) -> dict:
    return {k: v for k, v in report.items() if k not in WALL_CLOCK_KEYS}


def test_lockstep_twice_same_seed_gives_identical_reports(tmp_path):
    path = scenario_file(tmp_path, {'mode = "render"': 'mode = "model"'}, DROP)
    reports = []
    for i in range(2):
        proc, report = run_capture(tmp_path / f"run{i}", str(path), "--time-limit", "15", "--no-images")
        assert proc.returncode == 0, proc.stderr + proc.stdout
        reports.append(report)
    a, b = reports
    assert _without_wall_clock(a) == _without_wall_clock(b)
    assert a["ticks"] > 100 and a["perception"]["frames"] > 100
    assert a["estimator"]["pos_rmse_m"] is not None
    # the seeded drop on capture/estimate: about half, and exactly the same count both times
    received = a["messages"]["services"]["capture"]["by_topic"]["received"]["estimate"]
    dropped = a["messages"]["services"]["capture"]["by_topic"]["dropped_by_faults"]["estimate"]
    assert 0.4 * received < dropped < 0.6 * received
    assert sorted(a["messages"]["answered"]) == ["capture", "estimator", "perception", "planner", "world"]
    assert a["messages"]["rejected"] == 0
    assert (tmp_path / "run0" / "trajectory.png").stat().st_size > 10_000


def test_lockstep_with_the_solves_in_the_tick_is_as_repeatable(tmp_path):
    """``[planner] lockstep_solve = "in_tick"``: no solver thread, each command waiting for its solve (the
    default, off the tick, is the test above: the next tick waits for the solver's thread,
    services/planner/solve_worker.py, so a seed gives one report either way)."""
    path = scenario_file(tmp_path, {'mode = "render"': 'mode = "model"'}, '[planner]\nlockstep_solve = "in_tick"\n')
    reports = []
    for i in range(2):
        proc, report = run_capture(tmp_path / f"run{i}", str(path), "--time-limit", "6", "--no-images", "--no-optimum")
        assert proc.returncode == 0, proc.stderr + proc.stdout
        reports.append(report)
    a, b = reports
    assert _without_wall_clock(a) == _without_wall_clock(b) and a["ticks"] > 100
    assert a["timing_ms"]["planner"]["steps"] == a["ticks"] and a["messages"]["rejected"] == 0


def test_delay_on_detection_shows_up_as_that_latency(tmp_path):
    path = scenario_file(
        tmp_path, {'mode = "render"': 'mode = "model"'}, '[faults."estimator/detection"]\ndelay_ms = 200.0\n'
    )
    proc, report = run_capture(tmp_path / "run", str(path), "--time-limit", "8", "--no-images")
    assert proc.returncode == 0, proc.stderr
    lat = report["latency_ms"]
    assert lat["samples"] > 50
    assert 200.0 - 1e-6 <= lat["p50"] <= 250.0 + 1e-6  # 200 ms within one 50 ms tick
    assert lat["p99"] <= 250.0 + 1e-6


def test_without_faults_lockstep_latency_is_zero(tmp_path):
    path = scenario_file(tmp_path, {'mode = "render"': 'mode = "model"'})
    proc, report = run_capture(tmp_path / "run", str(path), "--time-limit", "4", "--no-images")
    assert proc.returncode == 0, proc.stderr
    assert report["latency_ms"]["p50"] == 0.0 and report["latency_ms"]["p99"] == 0.0


@pytest.mark.alone
def test_realtime_run_completes_with_a_latency_figure(tmp_path):
    path = scenario_file(tmp_path, {'mode = "lockstep"': 'mode = "realtime"', "rate = 1.0": "rate = 2.0"})
    proc, report = run_capture(tmp_path / "run", str(path), "--time-limit", "6", "--no-images")
    assert proc.returncode == 0, proc.stderr
    assert report["clock"] == "realtime" and report["sim_s"] >= 5.9
    lat = report["latency_ms"]
    # a command is actuated at the first physics substep after it arrived: never sooner than one substep
    # (1/240 s) after its exposure (how much later is the machine's speed, not asserted)
    assert lat["samples"] > 10 and lat["p50"] >= 1000.0 / 240.0 - 1e-6 and lat["p99"] >= lat["p50"]
    hops = report["latency_wall_ms"]
    assert hops["camera->wheel_cmd"]["samples"] > 10 and hops["camera->wheel_cmd"]["p50"] > 0.0
    assert 1.2 < report["realtime_factor"] < 2.5


def test_a_custom_graph_wires_every_service(tmp_path):
    """`capture run --graph X`: the launcher starts X's modules and every service wires its edges from X (here the
    world no longer takes arm commands, so its own subscriptions must come from the file, not the default)."""
    from services.runtime.graph import GRAPH_FILE

    text = GRAPH_FILE.read_text()
    old = 'subscribes = ["planner/wheel_cmd", "capture/arm_cmd", "perception/pan_tilt_cmd"]'
    assert old in text
    graph = tmp_path / "graph.toml"
    graph.write_text(text.replace(old, 'subscribes = ["planner/wheel_cmd", "perception/pan_tilt_cmd"]'))
    path = scenario_file(tmp_path, {'mode = "render"': 'mode = "model"'})
    proc, report = run_capture(tmp_path / "run", str(path), "--time-limit", "3", "--no-images", "--graph", str(graph))
    assert proc.returncode == 0, proc.stderr + proc.stdout
    world = report["messages"]["services"]["world"]["by_topic"]["received"]
    assert set(world) == {"wheel_cmd", "pan_tilt_cmd"}
    assert report["messages"]["services"]["capture"]["published"] > 0


def test_a_stress_sweep_shares_its_baseline_and_reports_every_setting(tmp_path):
    """`capture stress`: 100 ms on wheel_cmd with the handling on and off, and the baseline once: 3 runs."""
    import json
    import subprocess

    from .conftest import ROOT, capture_cmd, processes_with

    out = tmp_path / "stress"
    proc = subprocess.run(
        capture_cmd("stress", "--episodes", "1", "--camera-mode", "model", "--time-limit", "4", "--links",
                    "wheel_cmd", "--delays", "0,100", "--handling", "all,none", "--no-optimum", "--quiet",
                    "--jobs", "1", "--out", str(out)),
        cwd=ROOT, capture_output=True, text=True, timeout=400,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr + proc.stdout
    report = json.loads((out / "stress.json").read_text())
    assert report["episodes_run"] == 3
    rows = {(r["setting"], r["handling"]): r for r in report["rows"]}
    assert rows[("wheel_cmd delay_ms=0", "none")]["run"] == rows[("baseline", "all")]["run"] == "baseline"
    assert rows[("wheel_cmd delay_ms=100", "all")]["run"] != rows[("wheel_cmd delay_ms=100", "none")]["run"]
    assert all(r["episodes"] == 1 for r in report["rows"])
    assert (out / "stress.png").stat().st_size > 10_000
    assert not processes_with(str(out))
