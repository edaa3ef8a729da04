"""Driving: the physics robot against the unicycle model (paper eq. 3) and the limits the world enforces."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.world import WheelLimiter, World

from .helpers import drive, scenario

TICKS_5S = 100  # 5 s at the default 50 ms tick


@pytest.mark.parametrize(
    ("name", "left", "right"),
    [("straight", 0.20, 0.20), ("arc", 0.12, 0.20), ("tight arc", 0.20, 0.05), ("turn in place", -0.15, 0.15)],
)
def test_pose_follows_the_unicycle_model_for_5_s(name, left, right):
    with World(scenario(**{"robot.pose": [0.3, -0.2, 30.0]})) as world:
        gap_pos, gap_heading = drive(world, [(left, right)] * TICKS_5S)
    assert gap_pos < 0.02, f"{name}: {gap_pos * 1000:.1f} mm from eq. 3"
    assert gap_heading < math.radians(2.0), f"{name}: {math.degrees(gap_heading):.2f} deg from eq. 3"


def test_reversing_and_changing_commands_follow_the_unicycle_model():
    rng = np.random.default_rng(3)
    commands = [tuple(rng.uniform(-0.2, 0.2, 2)) for _ in range(TICKS_5S)]
    with World(scenario()) as world:
        gap_pos, gap_heading = drive(world, commands)
    assert gap_pos < 0.02 and gap_heading < math.radians(2.0)


def test_limits_hold_under_commands_of_ten_times_v_max():
    sc = scenario()
    v_max, dv = sc.v_max, sc.a_max * sc.clock.tick_s
    rng = np.random.default_rng(5)
    commands = [tuple(rng.choice([-10.0, 10.0], 2) * v_max) for _ in range(TICKS_5S)]
    applied = [(0.0, 0.0)]
    with World(sc) as world:
        for left, right in commands:
            world.command_wheels(left, right)
            world.step()
            state, _, truth = world.observe()
            applied.append((truth.wheel_left, truth.wheel_right))
            assert abs(state.v) <= v_max * 1.01  # measured by the physics, not just commanded
            assert max(abs(state.wheel_left), abs(state.wheel_right)) <= v_max * 1.02
        assert state.clipped == len(commands)
    u = np.array(applied)
    assert np.abs(u).max() <= v_max + 1e-12
    assert np.abs(u.mean(axis=1)).max() <= v_max + 1e-12
    assert np.abs(np.diff(u, axis=0)).max() <= dv + 1e-12  # each wheel, hence v too: |a| <= a_max


def test_limiter_keeps_the_curvature_and_counts_only_clipped_commands():
    lim = WheelLimiter(v_max=0.2, a_max=0.15, tick_s=0.05)
    assert lim.apply(0.005, 0.0075) == (0.005, 0.0075) and lim.clipped == 0
    lim = WheelLimiter(v_max=0.2, a_max=100.0, tick_s=0.05)
    left, right = lim.apply(0.4, 0.8)  # too fast: both scaled, ratio (curvature) kept
    assert right == pytest.approx(0.2) and left / right == pytest.approx(0.5) and lim.clipped == 1


def test_acceleration_limit_ramps_speed_from_the_previous_applied_value():
    lim = WheelLimiter(v_max=0.2, a_max=0.15, tick_s=0.05)
    speeds = [lim.apply(0.2, 0.2)[0] for _ in range(30)]
    assert speeds[0] == pytest.approx(0.0075) and speeds[-1] == pytest.approx(0.2)
    assert np.diff(speeds).max() <= 0.0075 + 1e-12


def test_a_non_finite_command_stops_the_wheels_and_counts():
    lim = WheelLimiter(v_max=0.2, a_max=100.0, tick_s=0.05)
    lim.apply(0.1, 0.1)
    assert lim.apply(math.nan, 0.1) == (0.0, 0.0) and lim.clipped == 1
