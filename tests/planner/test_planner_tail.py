"""The tail chase (tail.py): when it is chosen, what it commands, and that it catches a receding object."""

import math

import numpy as np
import pytest

from deploy.evaluation.closed_loop import PAPER_LIMITS, Leg, Scenario, perfect_forecast, run_episode
from services.common.forecast import ObjectPath
from services.common.geometry import RobotGeometry
from services.planner import make_planner
from services.planner.intercept.tail import tail_chase, tail_grasp_offset, tail_time
from services.planner.types import RobotSnapshot

G = RobotGeometry()
AT_REST = RobotSnapshot(0.0, 0.0, 0.0, 0.0, 0.0)


def _path(scenario: Scenario, now: float = 0.0) -> ObjectPath:
    return ObjectPath.from_forecast(perfect_forecast(scenario, now), now + 60.0).after(now)


def test_tail_time_of_a_receding_object_is_the_straight_line_bound():
    # 1 m ahead, straight away at 0.15 m/s, robot facing it: |o(T)| - 0.42 = 0.2 T  =>  T = 0.58 / 0.05
    path = _path(Scenario((0, 0, 0), (1.0, 0.0, 0.0), (Leg(100.0, 0.15, 0.0),)))
    expected = (1.0 - tail_grasp_offset(G)) / (PAPER_LIMITS.v_max - 0.15)
    assert tail_time(0.0, AT_REST, path, PAPER_LIMITS, G) == pytest.approx(expected, abs=0.1)


@pytest.mark.parametrize("heading", [math.pi, math.pi / 2])
def test_no_tail_chase_of_an_object_coming_at_the_robot_or_crossing(heading):
    path = _path(Scenario((0, 0, 0), (1.0, 0.0, heading), (Leg(100.0, 0.15, 0.0),)))
    assert tail_time(0.0, AT_REST, path, PAPER_LIMITS, G) == math.inf


def test_tail_law_matches_the_objects_speed_once_the_gap_is_closed():
    path = _path(Scenario((0, 0, 0), (tail_grasp_offset(G), 0.0, 0.0), (Leg(100.0, 0.12, 0.0),)))
    cmd = tail_chase(0.0, RobotSnapshot(0.0, 0.0, 0.0, 0.12, 0.0), path, PAPER_LIMITS, G)
    assert cmd.gap == pytest.approx(0.0, abs=1e-9)
    assert cmd.v == pytest.approx(0.12, abs=1e-3) and abs(cmd.omega) < 1e-6
    far = tail_chase(0.0, AT_REST, _path(Scenario((0, 0, 0), (2.0, 0.3, 0.0), (Leg(100.0, 0.12, 0.0),))),
                     PAPER_LIMITS, G)  # fmt: skip
    assert far.v == pytest.approx(PAPER_LIMITS.v_max) and far.omega > 0.0  # flat out, turning towards it


def test_intercept_catches_a_receding_object_over_its_tail_soon_after_the_bound():
    # the paper's situation: 0.15 m/s against the robot's 0.20, moving straight away from 1.2 m
    scenario = Scenario((0, 0, 0), (1.2, 0.0, 0.0), (Leg(100.0, 0.15, 0.0),), time_limit=60.0)
    ep = run_episode(make_planner("intercept", PAPER_LIMITS, G), scenario, G, record=True)
    assert ep.captured and ep.worst_violation <= 1e-9 and ep.min_gap > 0.1
    bound = (1.2 - G.reach_max) / (PAPER_LIMITS.v_max - 0.15)  # straight line, no acceleration phase
    assert ep.capture_time < 1.35 * bound
    # it drove after the object (no overtaking manoeuvre): the robot stayed behind it throughout
    robot_x = np.array([r[1] for r in ep.robot_path])
    object_x = np.array([o[0] for o in ep.object_path])
    assert np.all(robot_x < object_x)


def test_tail_chase_aims_at_the_object_itself_once_it_is_at_the_finger_tips():
    # a turning object: any lead would aim the gripper's axis beside it, and a finger tip would strike its face
    turning = Scenario((0, 0, 0), (0.52, 0.02, 0.0), (Leg(100.0, 0.1, math.radians(15.0)),))
    cmd = tail_chase(0.0, RobotSnapshot(0.0, 0.0, 0.0, 0.1, 0.0), _path(turning), PAPER_LIMITS, G)
    assert cmd.aim_t == pytest.approx(0.0) and cmd.aim_xy == pytest.approx([0.52, 0.02], abs=1e-6)
    far = Scenario((0, 0, 0), (1.2, 0.0, 0.0), (Leg(100.0, 0.1, math.radians(15.0)),))
    assert tail_chase(0.0, AT_REST, _path(far), PAPER_LIMITS, G).aim_t > 0.5  # far out it cuts the corner
