"""The mission end to end: five processes on zenoh catch the object physically, within the robot's limits."""

from __future__ import annotations

import itertools

import pytest

from deploy.recorder import Recording

from .conftest import run_capture, scenario_file
from .test_recording import check_recording

pytestmark = pytest.mark.slow

MODEL = {'mode = "render"': 'mode = "model"'}
PAPER_LEGS = "legs = [[8.0, 0.16, 4.0], [8.0, 0.16, -6.0], [8.0, 0.14, 3.0], [6.0, 0.16, 0.0]]"


def test_paper_scenario_is_caught_physically_within_the_limits(tmp_path):
    path = scenario_file(tmp_path, MODEL)
    proc, report = run_capture(tmp_path / "run", str(path), "--planner", "intercept", "--no-images")
    assert proc.returncode == 0, proc.stderr + proc.stdout
    assert report["captured"] and report["end_reason"] == "captured", report["why_not_captured"]
    assert "captured at" in proc.stdout and report["why_not_captured"] is None
    assert report["capture_time_s"] < 40.0 and report["time_ratio"] < 2.0
    # the one real run here that computes its optimum (the others say --no-optimum): judged against it
    assert report["lower_bound_s"] <= report["optimum_s"] and report["optimum"] is not None
    assert report["optimality_ratio"] == pytest.approx(report["capture_time_s"] / report["optimum_s"])
    assert 0.95 < report["optimality_ratio"] < 1.5  # the intercept planner on the paper's case: 22 s against 21
    assert report["min_base_gap_m"] > 0.0  # the base never touched the object

    truth = sorted(Recording(tmp_path / "run" / "recording.mcap", skip=("camera",))["truth"], key=lambda t: t.tick)
    tick_s, v_max, a_max = 0.05, 0.20, 0.15
    assert truth[-1].captured and not truth[0].captured
    # the wheels as the world drove them: never beyond v_max, never changed by more than a_max per tick
    for a, b in itertools.pairwise(truth):
        assert max(abs(b.wheel_left), abs(b.wheel_right)) <= v_max + 1e-9
        assert max(abs(b.wheel_left - a.wheel_left), abs(b.wheel_right - a.wheel_right)) <= a_max * tick_s + 1e-9
    # and the body as physics moved it, until the fingers closed on the object (contact forces there)
    caught = next(t.tick for t in truth if t.captured)
    free = [t for t in truth if t.tick < caught - 5]
    assert max(abs(t.robot_v) for t in free) <= v_max * 1.02
    assert max(abs(b.robot_v - a.robot_v) for a, b in itertools.pairwise(free)) <= a_max * tick_s * 1.2
    phases = [s.phase for s in Recording(tmp_path / "run" / "recording.mcap", skip=("camera",))["capture_status"]]
    assert "reach" in phases and "grasp" in phases
    check_recording(tmp_path / "run", report)  # opens in Foxglove: every channel decodes, the scene is there


def test_object_faster_than_the_robot_and_moving_away_is_not_caught_and_says_why(tmp_path):
    path = scenario_file(
        tmp_path,
        {
            **MODEL,
            "time_limit_s = 90.0": "time_limit_s = 15.0",
            PAPER_LEGS: "legs = [[60.0, 0.30, 0.0]]",
        },
    )
    proc, report = run_capture(tmp_path / "run", str(path), "--no-images")
    assert proc.returncode == 0, proc.stderr + proc.stdout
    assert report["status"] == 0 and not report["captured"] and report["end_reason"] == "time limit"
    assert report["lower_bound_s"] is None
    why = report["why_not_captured"]
    assert "0.30 m/s" in why and "0.20 m/s" in why and "oracle" in why
    assert f"why: {why}" in proc.stdout
    assert report["limits"]["wheel_max_seen"] <= 0.20 + 1e-9
