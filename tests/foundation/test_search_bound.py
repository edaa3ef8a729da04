"""deploy/search_bound.py: the problem from the moment of first detection is the same object, re-timed."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from deploy.evaluation.closed_loop import Scenario as LoopScenario
from deploy.search_bound import _closed_loop, found_start, legs_from, main, summary
from services.common.config import ObjectLeg, load_scenario

LEGS = (ObjectLeg(2.0, 0.1, 0.0), ObjectLeg(3.0, 0.15, 0.3), ObjectLeg(4.0, 0.05, -0.2))


def test_legs_from_cuts_the_current_leg_and_keeps_the_rest():
    assert legs_from(LEGS, 0.0) == LEGS
    assert legs_from(LEGS, 3.5) == (ObjectLeg(1.5, 0.15, 0.3), LEGS[2])
    assert legs_from(LEGS, 20.0) == (LEGS[2],)  # past the end the last leg goes on


@pytest.mark.parametrize("t_found", [0.0, 1.3, 2.0, 4.9, 11.0])
def test_the_object_from_the_found_moment_is_the_same_object(t_found):
    scenario = dataclasses.replace(load_scenario(), object_legs=LEGS, object_pose=(0.3, 1.2, math.radians(80.0)))
    problem = found_start(scenario, (0.5, -0.2, 1.0), t_found)
    whole = LoopScenario(scenario.robot_pose, scenario.object_pose, LEGS)
    later = np.array([0.0, 0.7, 2.5, 6.0])
    xy_new, h_new, s_new, _ = problem.object_state(later)
    xy_old, h_old, s_old, _ = whole.object_state(later + t_found)
    np.testing.assert_allclose(xy_new, xy_old, atol=1e-9)
    np.testing.assert_allclose(np.cos(h_new - h_old), 1.0, atol=1e-12)
    np.testing.assert_allclose(s_new, s_old)
    assert problem.robot_pose == (0.5, -0.2, 1.0)


def test_the_summary_splits_the_ratio_into_search_and_after():
    rows = [{"episode": f"e{i}", "t_found": 1.0, "t_from_found": 4.0, "optimum_s": 4.0, "capture_time_s": 6.0,
             "optimality_ratio": 1.5, "search_bound": 1.25} for i in range(3)]  # fmt: skip
    text = summary(rows)
    assert "search bound          1.250" in text and "actual / bound        1.200" in text and "e0" in text


def test_the_summary_adds_the_closed_loop_rows_and_counts_their_misses():
    rows = [{"episode": f"e{i}", "t_found": 1.0, "t_from_found": 4.0, "optimum_s": 4.0, "capture_time_s": 6.0,
             "optimality_ratio": 1.5, "search_bound": 1.25, "legs_ratio": 1.3, "model_ratio": 1.4 if i else None,
             "legs_min_base_gap_m": 0.1 + i, "model_min_base_gap_m": 0.05}
            for i in range(3)]  # fmt: skip
    text = summary(rows)
    assert "+ planner             1.300" in text
    assert "+ legs unknown (1 missed)1.400" in text
    assert "closest base gap: legs 0.100 m, model 0.050 m" in text


def test_the_closed_loop_from_the_detection_catches_and_respects_the_problem():
    """The planner driven from the found moment catches a near object, no sooner than the problem's own optimum
    allows, under either forecast; they tell the planner the same about a straight object and differ once the
    object's next leg turns (the model forecast does not know it)."""
    from deploy.optimum import optimum

    base = dataclasses.replace(load_scenario(), object_pose=(0.9, 0.3, math.radians(90.0)))
    times = {}
    for shape, legs in (("straight", (ObjectLeg(30.0, 0.08, 0.0),)),
                        ("turning", (ObjectLeg(1.5, 0.08, 0.0), ObjectLeg(30.0, 0.08, 0.4)))):  # fmt: skip
        scenario = dataclasses.replace(base, object_legs=legs)
        problem = found_start(scenario, (0.0, 0.0, 0.3), 0.5)
        best = optimum(problem, scenario.limits, scenario.geometry, dt=scenario.clock.tick_s).time_s
        for forecast in ("legs", "model"):
            t, gap = _closed_loop(scenario, problem, forecast)
            times[shape, forecast] = t
            assert t is not None and t >= best - scenario.clock.tick_s and gap > 0.0
    assert times["straight", "legs"] == times["straight", "model"]
    assert times["turning", "legs"] != times["turning", "model"]


def test_a_folder_without_episodes_is_refused_by_name(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        main([str(tmp_path)])
    assert info.value.code == 2 and str(tmp_path) in capsys.readouterr().err


def test_the_problem_from_the_detection_starts_moving_as_the_robot_was():
    """The robot at the detection is most often spinning in its search: the problem keeps its twist."""
    problem = found_start(load_scenario(), (0.5, -0.2, 1.0), 1.5, (0.05, 1.3))
    assert problem.robot_twist == (0.05, 1.3)
    assert found_start(load_scenario(), (0.5, -0.2, 1.0), 1.5).robot_twist == (0.0, 0.0)
