"""The building blocks: unicycle integration, CSC paths, speed profiles, the reach model, the forecast path."""

import math

import numpy as np
import pytest

from deploy.evaluation.closed_loop import PAPER_LIMITS, Leg, Scenario, perfect_forecast
from services.common.forecast import ObjectPath
from services.common.geometry import RobotGeometry
from services.common.planar import advance_arc, wrap
from services.planner.intercept.dubins import csc
from services.planner.intercept.profile import chain_time
from services.planner.intercept.reach import chain_at, chain_poses, evaluate
from services.planner.intercept.tracking import Reference
from services.planner.stages.capture_pose import capture_point, grasp_point
from services.planner.types import RobotSnapshot

GEOMETRY = RobotGeometry()


def test_advance_arc_is_exact_for_a_circle():
    # a quarter circle of radius 0.5 from the origin heading +x ends at (0.5, 0.5) heading +y
    x, y, h = advance_arc(0.0, 0.0, 0.0, 0.1, 0.2, math.pi / 2 / 0.2)
    assert (float(x), float(y), float(h)) == pytest.approx((0.5, 0.5, math.pi / 2))
    x, y, h = advance_arc(1.0, 2.0, 0.3, 0.1, 0.0, 2.0)  # straight limit
    assert (float(x), float(y)) == pytest.approx((1.0 + 0.2 * math.cos(0.3), 2.0 + 0.2 * math.sin(0.3)))


def test_csc_paths_end_in_the_goal_pose():
    rng = np.random.default_rng(5)
    for _ in range(200):
        start, goal = rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3)
        s1, s2 = rng.choice([-1.0, 1.0], 2)
        r1, r2 = rng.choice([1e-3, 0.15, 0.3, 0.6], 2)
        p = csc(*start, *goal, s1, r1, s2, r2)
        if not p.valid:
            continue
        x, y, h = advance_arc(*start, 1.0, s1 / r1, r1 * p.a1)
        x, y, h = advance_arc(x, y, h, 1.0, 0.0, p.l)
        x, y, h = advance_arc(x, y, h, 1.0, s2 / r2, r2 * p.a3)
        assert (float(x), float(y)) == pytest.approx(tuple(goal[:2]), abs=1e-9)
        assert float(wrap(h - goal[2])) == pytest.approx(0.0, abs=1e-9)


def test_profile_of_one_straight_is_the_trapezoid():
    # 1 m from rest to rest at 0.2 m/s, 0.15 m/s^2: 2 ramps of 4/3 s covering 0.2667 m, cruise 0.7333 m
    t, u = chain_time(np.array([[1.0]]), np.array([[0.2]]), np.array([[0.15]]), 0.0)
    assert float(t[0]) == pytest.approx(2 * 0.2 / 0.15 + (1 - 0.2**2 / 0.15) / 0.2)
    assert u[0].tolist() == pytest.approx([0.0, 0.0])


def _path(scenario, now=0.0):
    return ObjectPath.from_forecast(perfect_forecast(scenario, now), now + 60).after(now)


def test_forecast_path_is_kept_then_extended_straight_along_its_last_heading():
    scenario = Scenario((0, 0, 0), (1.0, 0.0, 0.5), (Leg(100.0, 0.1, 0.2),))
    path = _path(scenario)
    xy, heading = path.at(np.array([5.0, 12.0]))  # within the 12 s forecast: the forecast itself
    true_xy, true_heading, _, _ = scenario.object_state(np.array([5.0, 12.0]))
    assert xy == pytest.approx(true_xy, abs=1e-3)
    assert heading == pytest.approx(true_heading, abs=1e-3)
    # past it: on along the heading at 12 s, at the forecast's speed, no further turn
    far_xy, far_heading = path.at(30.0)
    assert far_heading == pytest.approx(true_heading[1], abs=1e-3)
    expected = true_xy[1] + 0.1 * 18.0 * np.array([np.cos(true_heading[1]), np.sin(true_heading[1])])
    assert far_xy == pytest.approx(expected, abs=2e-3)


def test_reach_chains_end_in_the_capture_pose_and_the_reference_too():
    scenario = Scenario((0, 0, 0), (1.5, 0.5, 2.0), (Leg(100.0, 0.1, 0.1),))
    path = _path(scenario)
    robot = RobotSnapshot(0.0, 0.0, 0.3, 0.1, 0.2)
    cands = evaluate(np.array([6.0, 9.0]), path, robot, PAPER_LIMITS, GEOMETRY.capture_offset)
    for i in range(2):
        for j in np.flatnonzero(np.isfinite(cands.time[i]))[::17]:
            chain = chain_at(cands, i, j)
            end = chain_poses(chain, np.array([1e6]))[0]
            assert grasp_point(end[0], end[1], end[2], GEOMETRY.capture_offset) == pytest.approx(chain.capture_xy)
            assert float(wrap(end[2] - chain.psi)) == pytest.approx(0.0, abs=1e-9)
            xy, h = path.at(chain.t_capture)
            assert chain.capture_xy == pytest.approx(capture_point(xy, h, path.speed))
            ref = Reference.from_chain(chain, PAPER_LIMITS.half_track)
            assert ref.xy[-1] == pytest.approx(end[:2]) and ref.t_go[0] == pytest.approx(chain.time - chain.delay)


def test_perfect_forecast_follows_the_legs():
    scenario = Scenario((0, 0, 0), (0.0, 0.0, 0.0), (Leg(2.0, 0.1, 0.0), Leg(5.0, 0.1, math.pi / 10)))
    f = perfect_forecast(scenario, 1.0)
    assert f.path_t[0] == 1.0 and f.path_t[-1] >= 11.0 and np.diff(f.path_t) == pytest.approx(0.1)
    # straight for the first 2 s, then a quarter turn in 5 s: at t = 7 s the heading is 90 deg
    _, heading, _, _ = scenario.object_state(7.0)
    assert float(heading[0]) == pytest.approx(math.pi / 2)
    assert f.path_xy[10] == pytest.approx([0.2, 0.0])  # t = 2 s
