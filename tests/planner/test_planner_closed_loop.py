"""Closed-loop capture in the small simulator (deploy/evaluation/closed_loop.py): perfect forecast, commands
applied exactly."""

import math

import pytest

from deploy.evaluation.closed_loop import PAPER_LIMITS, Leg, Scenario, random_scenario, run_episode
from services.common.geometry import RobotGeometry
from services.planner import make_planner

GEOMETRY = RobotGeometry()
SEEDS = range(1000, 1012)  # not the evaluation's seeds 0..99


def _run(name, scenario):
    return run_episode(make_planner(name, PAPER_LIMITS, GEOMETRY), scenario, GEOMETRY)


def test_intercept_catches_random_feasible_objects():
    episodes = [_run("intercept", random_scenario(seed)) for seed in SEEDS]
    caught = sum(ep.captured for ep in episodes)
    assert caught >= 0.95 * len(episodes), [(s, ep.captured) for s, ep in zip(SEEDS, episodes)]
    assert all(ep.worst_violation <= 1e-9 for ep in episodes)
    # the base kept clear of the object throughout (the planner keeps 5 cm; allow for the tracking)
    assert min(ep.min_gap for ep in episodes) >= 0.04


def test_intercept_catches_a_still_object_behind_it():
    ep = _run("intercept", Scenario((0, 0, 0), (-1.2, 0.3, 1.0), (Leg(100.0, 0.0, 0.0),), time_limit=40.0))
    assert ep.captured and ep.min_gap > 0.04


def test_intercept_catches_the_object_crossing_ahead():
    ep = _run("intercept", Scenario((0, 0, math.pi / 2), (-1.0, 1.0, 0.0), (Leg(100.0, 0.16, 0.0),), 40.0))
    assert ep.captured and ep.capture_time < 15.0


def test_escaping_object_is_not_caught_and_nothing_breaks():
    # faster than the robot and moving away: the planner keeps trying within its limits
    ep = _run("intercept", Scenario((0, 0, 0), (1.0, 0.0, 0.0), (Leg(100.0, 0.25, 0.0),), time_limit=15.0))
    assert not ep.captured and ep.worst_violation <= 1e-9


@pytest.mark.parametrize("name", ["paper", "pursuit", "pn"])
def test_other_planners_run_clean(name):
    # their rates are measured by deploy/bench_planner.py; here: within the limits, base kept out of the object
    ep = _run(name, Scenario((0, 0, 0), (1.0, 0.8, -2.0), (Leg(100.0, 0.08, 0.05),), time_limit=30.0))
    assert ep.worst_violation <= 1e-9 and ep.min_gap > 0.0
