"""The turn a cold guess starts with (services/common/capture_model.py: ``turn_time``, ``fastest_turn``): the least
time to turn and stop from a yaw rate, and the direction that ends first, against a simulated time-optimal turn."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deploy.evaluation.closed_loop import PAPER_LIMITS
from services.common.capture_model import fastest_turn, turn_time
from services.planner.moving.ocp import straight_guess

W, A = PAPER_LIMITS.turn_rate_max, PAPER_LIMITS.turn_accel_max  # 1.33 rad/s, 1 rad/s^2


def simulated_turn(angle: float, rate: float, dt: float = 1e-4) -> float:
    """Time a time-optimal feedback turn takes: the rate commanded towards the fastest that can still stop at the
    target, sign(e) min(W, sqrt(2 A |e|)), reached at most at A."""
    e, w, t = angle, rate, 0.0
    while abs(e) > 1e-4 or abs(w) > 1e-3:
        want = math.copysign(min(W, math.sqrt(2 * A * abs(e))), e)
        w += max(-A * dt, min(A * dt, want - w))
        e -= w * dt
        t += dt
        assert t < 30.0
    return t


def test_from_rest_the_turn_is_the_triangle_or_the_trapezoid():
    assert turn_time(0.5, 0.0, W, A) == pytest.approx(2 * math.sqrt(0.5 / A))  # never reaches W
    assert turn_time(-math.pi, 0.0, W, A) == pytest.approx(W / A + math.pi / W)  # accelerate, cruise, brake
    assert turn_time(2.0, W, W, A) == pytest.approx(2.0 / W + W / (2 * A))  # already at full rate: cruise, brake


@settings(max_examples=40, deadline=None)
@given(angle=st.floats(-2 * math.pi, 2 * math.pi).filter(lambda a: abs(a) > 0.05), rate=st.floats(-W, W))
def test_the_turn_time_is_that_of_a_simulated_time_optimal_turn(angle, rate):
    assert turn_time(angle, rate, W, A) == pytest.approx(simulated_turn(angle, rate), abs=0.02)


def test_a_robot_spinning_the_long_way_keeps_turning_that_way():
    """The object found behind (seed 1211): 2.9 rad to the right or 3.4 to the left, the robot spinning left at
    full rate. Turning back costs the stop and the extra angle (5.5 s); going on, 2.5 s."""
    right = -2.92
    left = right + 2 * math.pi
    assert fastest_turn(right, W, W, A) == pytest.approx(left)
    assert turn_time(left, W, W, A) < turn_time(right, W, W, A) - 2.0
    assert fastest_turn(right, 0.0, W, A) == pytest.approx(right)  # at rest: the short way
    assert fastest_turn(right, -0.5, W, A) == pytest.approx(right)  # spinning that way already
    assert fastest_turn(0.3, W, W, A) == pytest.approx(0.3)  # a little ahead of the spin: the short way


def test_the_cold_guess_turns_with_the_spin():
    """straight_guess from a robot spinning left (wheels -0.2 / +0.2 m/s) towards an object behind it and a
    little to its right turns left; from rest, right."""
    target = np.array([-1.0, -0.3])

    def turned(u):
        state = np.array([0.0, 0.0, 0.0, -u, u])
        guess = straight_guess(0.0, state, lambda _t: target, 4.0, 12, PAPER_LIMITS)
        return guess.X[-1, 2]

    bearing = math.atan2(target[1], target[0])
    assert turned(PAPER_LIMITS.v_max) == pytest.approx(bearing + 2 * math.pi)
    assert turned(0.0) == pytest.approx(bearing)


def test_no_turn_takes_no_time_and_a_spin_past_the_target_comes_back():
    assert turn_time(0.0, 0.0, W, A) == 0.0
    assert fastest_turn(0.0, 0.0, W, A) == 0.0
    # spinning at full rate 0.1 rad short of the target: braking takes W^2 / 2A = 0.89 rad, so it comes back
    assert turn_time(0.1, W, W, A) == pytest.approx(simulated_turn(0.1, W), abs=0.02)
