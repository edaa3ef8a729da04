"""The oracle lower bound (docs/architecture.md) on cases with a closed-form answer, and its admissibility."""

import math

import numpy as np
import pytest

from deploy.evaluation.closed_loop import DT, PAPER_LIMITS, Leg, Scenario, random_scenario, run_episode
from deploy.evaluation.oracle import lower_bound, wheel_distance
from services.common.geometry import RobotGeometry
from services.planner import make_planner

GEOMETRY = RobotGeometry()
V, A, B, R = PAPER_LIMITS.v_max, PAPER_LIMITS.a_max, PAPER_LIMITS.half_track, GEOMETRY.reach_max
T = np.arange(0.0, 60.0, 0.01)


def _still(x, y, heading):
    return T, np.tile([x, y], (len(T), 1)), np.full(len(T), heading)


def _time_for(distance, v0=0.0):
    """Closed form of S(T) = distance: ramp from v0 at A up to V, then cruise."""
    ramp = (V**2 - v0**2) / (2 * A)
    if distance <= ramp:
        return (-v0 + math.sqrt(v0**2 + 2 * A * distance)) / A
    return (V - v0) / A + (distance - ramp) / V


def test_wheel_distance_ramps_then_cruises():
    assert float(wheel_distance(1.0, 0.0, PAPER_LIMITS)) == pytest.approx(0.5 * A)
    assert float(wheel_distance(10.0, 0.0, PAPER_LIMITS)) == pytest.approx(V * 10 - V**2 / (2 * A))
    assert float(wheel_distance(10.0, V, PAPER_LIMITS)) == pytest.approx(V * 10)


@pytest.mark.parametrize("distance", [0.65, 1.0, 2.0])
def test_still_object_straight_ahead(distance):
    # already square to it (its heading +90 deg), and a still object is its own capture point
    bound = lower_bound(*_still(distance, 0.0, math.pi / 2), (0, 0, 0), 0.0, PAPER_LIMITS, GEOMETRY)
    assert bound == pytest.approx(_time_for(distance - R), abs=1e-3)


def test_still_object_behind_the_robot():
    # square to it too (heading 180 deg is a right angle to +90 deg): the same time as ahead
    bound = lower_bound(*_still(-1.5, 0.0, math.pi / 2), (0, 0, 0), 0.0, PAPER_LIMITS, GEOMETRY)
    assert bound == pytest.approx(_time_for(1.5 - R), abs=1e-3)
    # facing along the robot's heading: no turn is charged (the arm accepts any base heading)
    bound = lower_bound(*_still(-1.5, 0.0, 0.0), (0, 0, 0), 0.0, PAPER_LIMITS, GEOMETRY)
    assert bound == pytest.approx(_time_for(1.5 - R), abs=1e-3)
    # a capture test that asks for a right-angle heading within 45 deg charges the rest of the quarter turn
    bound = lower_bound(*_still(-1.5, 0.0, 0.0), (0, 0, 0), 0.0, PAPER_LIMITS, GEOMETRY, math.radians(45.0))
    assert bound == pytest.approx(_time_for(1.5 - R + B * math.radians(45.0)), abs=1e-3)


def test_within_reach_and_square_is_zero():
    assert lower_bound(*_still(0.5, 0.0, math.pi / 2), (0, 0, 0), 0.0, PAPER_LIMITS, GEOMETRY) == 0.0


@pytest.mark.parametrize(("speed", "v0"), [(0.05, 0.0), (0.12, 0.0), (0.12, 0.1)])
def test_object_moving_straight_away(speed, v0):
    d = 1.0
    xy = np.column_stack([d + speed * T, np.zeros_like(T)])
    bound = lower_bound(T, xy, np.zeros_like(T), (0, 0, 0), v0, PAPER_LIMITS, GEOMETRY)
    # need(T) = d + 5 cm + speed T - r = S(T) in the cruise phase (a tail capture: no turn charged)
    fixed = d + 0.05 - R
    expected = (fixed + (V - v0) ** 2 / (2 * A)) / (V - speed)
    assert expected > (V - v0) / A  # the closed form assumes the cruise phase
    assert bound == pytest.approx(expected, abs=1e-3)


def test_object_faster_than_the_robot_moving_away_is_never_caught():
    xy = np.column_stack([1.0 + 0.25 * T, np.zeros_like(T)])
    assert lower_bound(T, xy, np.zeros_like(T), (0, 0, 0), 0.0, PAPER_LIMITS, GEOMETRY) is None


def test_any_heading_allowance_drops_the_turn():
    bound = lower_bound(*_still(-1.5, 0.0, 0.0), (0, 0, 0), 0.0, PAPER_LIMITS, GEOMETRY, heading_allowance=math.pi)
    assert bound == pytest.approx(_time_for(1.5 - R), abs=1e-3)


@pytest.mark.parametrize("seed", [2000, 2001, 2002, 2003, 2004])
def test_closed_loop_capture_is_never_faster_than_the_bound(seed):
    scenario = random_scenario(seed)
    ep = run_episode(make_planner("intercept", PAPER_LIMITS, GEOMETRY), scenario, GEOMETRY)
    t = np.arange(0.0, scenario.time_limit, DT)
    xy, heading, _, _ = scenario.object_state(t)
    bound = lower_bound(t, xy, heading, scenario.robot_pose, 0.0, PAPER_LIMITS, GEOMETRY)
    assert ep.captured and bound is not None
    assert ep.capture_time >= bound


def test_bound_is_admissible_for_a_straight_run_at_full_speed():
    # the best case for any controller: object crossing the robot's heading, the robot just drives there
    scenario = Scenario((0, 0, 0), (1.2, -0.6, math.pi / 2), (Leg(100.0, 0.05, 0.0),))
    ep = run_episode(make_planner("intercept", PAPER_LIMITS, GEOMETRY), scenario, GEOMETRY)
    t = np.arange(0.0, 60.0, DT)
    xy, heading, _, _ = scenario.object_state(t)
    bound = lower_bound(t, xy, heading, scenario.robot_pose, 0.0, PAPER_LIMITS, GEOMETRY)
    assert ep.captured and 1.0 <= ep.capture_time / bound < 2.5


def test_hand_case_tail_capture_is_not_faster_than_the_bound():
    # issue 13: robot (0, 0, 0) at rest, object at (0.9, 0) moving straight away at 0.08 m/s; the intercept
    # planner catches it from behind at 4.75 s, which the former 45 deg heading term put below its 5.64 s bound
    scenario = Scenario((0, 0, 0), (0.9, 0.0, 0.0), (Leg(100.0, 0.08, 0.0),), time_limit=20.0)
    ep = run_episode(make_planner("intercept", PAPER_LIMITS, GEOMETRY), scenario, GEOMETRY)
    t = np.arange(0.0, 20.0, DT)
    xy, heading, _, _ = scenario.object_state(t)
    bound = lower_bound(t, xy, heading, scenario.robot_pose, 0.0, PAPER_LIMITS, GEOMETRY)
    # need(T) = 0.9 + 0.05 + 0.08 T - r = S(T) = V T - V^2 / (2 A) in the cruise phase
    assert bound == pytest.approx((0.95 - R + V**2 / (2 * A)) / (V - 0.08), abs=1e-3)
    assert ep.captured and bound <= ep.capture_time
