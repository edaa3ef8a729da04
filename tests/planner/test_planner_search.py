"""Search: with nothing tracked the base turns on the spot towards where the object was last known."""

import math
from dataclasses import replace

import numpy as np
import pytest

from deploy.evaluation.closed_loop import PAPER_LIMITS, Leg, Scenario, perfect_forecast
from services.common.geometry import RobotGeometry
from services.common.planar import advance_arc
from services.planner.registry import PLANNERS, make_planner
from services.planner.stages import frame
from services.planner.stages.search_turn import SearchTurn
from services.planner.types import RobotSnapshot

GEOMETRY = RobotGeometry()
FULL_TURN = PAPER_LIMITS.v_max / PAPER_LIMITS.half_track  # 1.33 rad/s: both wheels at v_max, opposite ways


def _forecast_at(x, y, status="tracking"):
    scenario = Scenario((0.0, 0.0, 0.0), (x, y, 0.0), (Leg(30.0, 0.1, 0.0),))
    return replace(perfect_forecast(scenario, 0.0), status=status)


@pytest.mark.parametrize("name", sorted(PLANNERS))
def test_every_planner_turns_left_at_the_full_rate_with_nothing_ever_seen(name):
    planner = make_planner(name, PAPER_LIMITS, GEOMETRY)
    robot = RobotSnapshot(0.0, 0.0, 0.0, 0.0, 0.0)
    for k in range(60):
        cmd = planner.plan(0.05 * k, 0.05, robot, None)
        assert cmd.mode == "search"
        assert max(abs(cmd.wheel_left), abs(cmd.wheel_right)) <= PAPER_LIMITS.v_max + 1e-12
        robot = RobotSnapshot(0.0, 0.0, robot.heading + cmd.omega * 0.05, cmd.v, cmd.omega)
    assert robot.v == pytest.approx(0.0, abs=1e-12)
    assert robot.omega == pytest.approx(FULL_TURN)  # reached through the wheel acceleration limit


@pytest.mark.parametrize("name", sorted(PLANNERS))
@pytest.mark.parametrize(("y", "sign"), [(1.5, 1.0), (-1.5, -1.0)])
def test_a_lost_object_is_searched_for_on_its_side(name, y, sign):
    planner = make_planner(name, PAPER_LIMITS, GEOMETRY)
    robot = RobotSnapshot(0.0, 0.0, 0.0, 0.0, 0.0)
    planner.plan(0.0, 0.05, robot, _forecast_at(0.5, y))  # seen on that side ...
    cmd = planner.plan(0.05, 0.05, robot, _forecast_at(0.5, y, status="lost"))  # ... then lost
    assert cmd.mode == "search"
    assert math.copysign(1.0, cmd.omega) == sign and abs(cmd.v) < 1e-12


def test_no_turn_with_the_object_last_known_within_the_fingers_sweep():
    turn = SearchTurn(PAPER_LIMITS, GEOMETRY)
    turn.saw(_forecast_at(0.5, 0.2))  # 0.54 m: inside reach_max + margin
    robot = RobotSnapshot(0.0, 0.0, 0.0, 0.1, 0.5)
    assert turn.direction(robot) == 0.0
    cmd = turn.command(robot, 0.05)
    assert cmd.mode == "search" and abs(cmd.v) < robot.v and abs(cmd.omega) < robot.omega  # braking
    far = RobotSnapshot(-1.0, 0.0, 0.0, 0.0, 0.0)  # the same object 1.5 m away: turn towards it
    assert turn.direction(far) == 1.0
    behind_right = RobotSnapshot(1.5, 1.0, np.radians(30.0), 0.0, 0.0)  # object behind and to the right
    assert turn.direction(behind_right) == -1.0


@pytest.mark.parametrize("name", sorted(PLANNERS))
@pytest.mark.parametrize("guarded", [True, False])
def test_an_object_lost_near_the_base_does_not_walk_into_it(monkeypatch, name, guarded):
    """Lost 0.4 m ahead (too near to turn, so the search stands), coming straight at the base at 0.1 m/s: the
    last forecast, coasted, guards the base and the robot backs out of its way; without it the object hits."""
    if not guarded:
        monkeypatch.setattr(frame, "LOST_GUARD", -1.0)
    planner = make_planner(name, PAPER_LIMITS, GEOMETRY)
    scenario = Scenario((0.0, 0.0, 0.0), (0.4, 0.0, math.pi), (Leg(30.0, 0.1, 0.0),))
    robot = RobotSnapshot(0.0, 0.0, 0.0, 0.0, 0.0)
    planner.plan(0.0, 0.05, robot, perfect_forecast(scenario, 0.0))  # seen once, then lost
    gaps = []
    for k in range(1, 60):
        t = 0.05 * k
        cmd = planner.plan(t, 0.05, robot, None)
        assert cmd.mode == "search"
        x, y, h = advance_arc(robot.x, robot.y, robot.heading, cmd.v, cmd.omega, 0.05)
        robot = RobotSnapshot(float(x), float(y), float(h), cmd.v, cmd.omega)
        obj = advance_arc(0.4, 0.0, math.pi, 0.1, 0.0, t + 0.05)[:2]
        gaps.append(float(GEOMETRY.base_gap(robot.x, robot.y, robot.heading, np.array(obj))))
    assert (min(gaps) > 0.0) is guarded
