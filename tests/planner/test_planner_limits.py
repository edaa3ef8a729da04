"""Every command within the limits (eq. 1-2, 5, 26-27), for the shared limiter and for every planner."""

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deploy.evaluation.closed_loop import PAPER_LIMITS, limit_violation, perfect_forecast, random_scenario
from messages.codec import decode, encode
from services.common.geometry import RobotGeometry, RobotLimits
from services.common.wheels import limit, wheel_speeds
from services.planner import PLANNERS, make_planner
from services.planner.node import _plan
from services.planner.stages.command import SPOT_SPEED, command
from services.planner.types import RobotSnapshot

GEOMETRY = RobotGeometry()
TOL = 1e-9


def _random_robot(rng, limits):
    """A measured state the robot can be in: both wheels within v_max."""
    b = limits.half_track
    left, right = rng.uniform(-limits.v_max, limits.v_max, 2)
    return RobotSnapshot(
        x=rng.uniform(-2, 2), y=rng.uniform(-2, 2), heading=rng.uniform(-math.pi, math.pi),
        v=(left + right) / 2, omega=(right - left) / (2 * b),
    )  # fmt: skip


def _check(cmd, robot, limits, dt):
    assert limit_violation(cmd, robot, limits, dt) <= TOL, (cmd, robot)


def test_limiter_keeps_speed_wheel_and_acceleration_limits():
    rng = np.random.default_rng(11)
    for _ in range(2000):
        limits = RobotLimits(rng.uniform(0.1, 0.5), rng.uniform(0.05, 1.0), rng.uniform(0.2, 0.5))
        robot = _random_robot(rng, limits)
        dt = rng.uniform(0.01, 0.2)
        v, omega = limit(rng.normal(0, 1), rng.normal(0, 5), robot.v, robot.omega, limits, dt)
        left, right = wheel_speeds(v, omega, limits.half_track)
        assert abs(v) <= limits.v_max + TOL
        assert abs(left) <= limits.v_max + TOL and abs(right) <= limits.v_max + TOL
        assert abs(v - robot.v) <= limits.a_max * dt + TOL
        for w, w0 in zip((left, right), wheel_speeds(robot.v, robot.omega, limits.half_track)):
            assert abs(w - w0) <= limits.a_max * dt + TOL


def test_limiter_keeps_the_curvature_of_a_reachable_wish():
    robot = RobotSnapshot(0, 0, 0, 0.1, 0.25)
    v, omega = limit(0.1, 0.25, robot.v, robot.omega, PAPER_LIMITS, 0.05)
    assert (v, omega) == pytest.approx((0.1, 0.25))
    v, omega = limit(0.4, 1.0, 0.2, 0.5, PAPER_LIMITS, 1.0)  # too fast: scaled down
    assert omega / v == pytest.approx(2.5)


def test_limiter_survives_a_broken_wish():
    v, omega = limit(float("nan"), float("inf"), 0.1, 0.0, PAPER_LIMITS, 0.05)
    assert math.isfinite(v) and math.isfinite(omega) and v < 0.1


@pytest.mark.parametrize("name", sorted(PLANNERS))
def test_planners_stay_within_limits_on_random_inputs(name):
    rng = np.random.default_rng(7)
    planner = make_planner(name, PAPER_LIMITS, GEOMETRY)
    for k in range(60):
        robot = _random_robot(rng, PAPER_LIMITS)
        scenario = random_scenario(int(rng.integers(1_000_000)))
        forecast = perfect_forecast(scenario, float(rng.uniform(0, 20)))
        # the object somewhere around the robot
        shift = np.array([robot.x, robot.y]) + rng.uniform(-1.5, 1.5, 2) - forecast.path_xy[0]
        status = ["tracking", "tentative", "coasting", "none", "lost"][k % 5]
        forecast = replace(forecast, path_xy=forecast.path_xy + shift, status=status)
        cmd = planner.plan(forecast.stamp, 0.05, robot, forecast if k % 7 else None)
        _check(cmd, robot, PAPER_LIMITS, 0.05)
        assert cmd.wheel_left == pytest.approx(cmd.v - cmd.omega * PAPER_LIMITS.half_track)
        assert cmd.wheel_right == pytest.approx(cmd.v + cmd.omega * PAPER_LIMITS.half_track)
        if forecast.status in ("none", "lost") or k % 7 == 0:
            assert cmd.mode == "search"
            assert abs(cmd.v) <= abs(robot.v) + TOL  # decelerating to a stop


def test_unknown_planner_is_named():
    with pytest.raises(ValueError, match="nosuch"):
        make_planner("nosuch", PAPER_LIMITS, GEOMETRY)
    assert set(PLANNERS) == {"paper", "pursuit", "pn", "intercept", "moving"}


WHEEL = st.floats(-PAPER_LIMITS.v_max, PAPER_LIMITS.v_max)


@settings(max_examples=300, deadline=None)
@given(left=WHEEL, right=WHEEL, wish_v=st.floats(-1, 1), wish_omega=st.floats(-5, 5),
       creep=st.floats(-5e-3, 5e-3))  # fmt: skip
def test_every_limited_command_makes_a_plan_the_wire_accepts(left, right, wish_v, wish_omega, creep):
    """Near standstill too: a 1e-6 m/s creep with a turn gave a curvature past the Plan message's bound, the step
    raised and the tick's command was lost (seen 10 times on the 200-episode bench)."""
    b = PAPER_LIMITS.half_track
    robot = RobotSnapshot(0.0, 0.0, 0.0, (left + right) / 2, (right - left) / (2 * b))
    for v in (wish_v, robot.v + creep):  # a wish, and one that creeps within a tick's reach of the robot's speed
        cmd = command("curve", v, wish_omega, robot, PAPER_LIMITS, 0.05)
        plan = decode("planner", "plan", encode(_plan(1, 0.05, "planner", "moving", cmd)))
        assert abs(plan.curvature) <= PAPER_LIMITS.turn_rate_max / SPOT_SPEED + TOL
        if abs(cmd.v) >= SPOT_SPEED:
            assert plan.curvature == pytest.approx(cmd.omega / cmd.v)
        else:
            assert plan.curvature == 0.0


def test_a_creeping_turn_is_a_turn_on_the_spot():
    robot = RobotSnapshot(0.0, 0.0, 0.0, 0.0, 1.1)
    cmd = command("rotate", 1.05e-6, 1.1, robot, PAPER_LIMITS, 0.05)  # the 200-bench's case: -1.05e6 1/m
    assert 1e-6 < cmd.v < 1.1e-6
    assert cmd.curvature == 0.0
    decode("planner", "plan", encode(_plan(1, 0.05, "planner", "moving", cmd)))
