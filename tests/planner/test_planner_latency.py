"""Command-latency compensation: the link's latency from what the world reports, the state where the next command
takes effect predicted from the commands in flight, and what that buys in the closed loop."""

import math
from dataclasses import replace

import numpy as np
import pytest

from deploy.evaluation.closed_loop import PAPER_LIMITS, random_scenario, run_episode
from services.common.geometry import RobotGeometry
from services.common.latency import LinkLatency
from services.common.planar import advance_arc
from services.common.wheels import body_speeds, limit_wheels
from services.planner import make_planner
from services.planner.stages.in_flight import InFlightWheels
from services.planner.types import RobotSnapshot

T = 0.05


def test_the_latency_is_the_median_of_distinct_reports():
    link = LinkLatency(window=5)
    assert link.seconds == 0.0
    link.observe(None, 1.0)
    for sent, applied in ((0.0, 0.10), (0.0, 0.10), (0.05, 0.15), (0.10, 0.35), (0.15, 0.25)):
        link.observe(sent, applied)
    assert link.seconds == pytest.approx(0.10)  # samples 0.10, 0.10, 0.25, 0.10: the repeat was one command


def _world(n_delay: int, commands, start: RobotSnapshot):
    """The world's own law: the command sent n ticks ago, through the limiter, on the arc (states per tick)."""
    left, right = start.v - start.omega * PAPER_LIMITS.half_track, start.v + start.omega * PAPER_LIMITS.half_track
    x, y, h = start.x, start.y, start.heading
    states, wish = [start], (left, right)
    for j in range(len(commands)):
        if j - n_delay >= 0:
            wish = commands[j - n_delay]
        left, right = limit_wheels(*wish, left, right, PAPER_LIMITS.v_max, PAPER_LIMITS.a_max * T)
        v, w = body_speeds(left, right, PAPER_LIMITS.half_track)
        x, y, h = advance_arc(x, y, h, v, w, T)
        states.append(RobotSnapshot(x, y, h, v, w))
    return states


@pytest.mark.parametrize("n_delay", [0, 1, 2, 5])
def test_the_prediction_is_where_the_world_puts_the_robot(n_delay):
    rng = np.random.default_rng(n_delay)
    commands = [tuple(rng.uniform(-0.2, 0.2, 2)) for _ in range(60)]
    states = _world(n_delay, commands, RobotSnapshot(0.0, 0.0, 0.3, 0.0, 0.0))
    in_flight = InFlightWheels(PAPER_LIMITS, T)
    for j in range(40):
        in_flight_before = in_flight
        predicted, t_eff = in_flight_before.predict(states[j], j * T, j * T, n_delay * T,
                                                    applied_stamp=(j - 1 - n_delay) * T)  # fmt: skip
        want = states[j + n_delay]
        assert t_eff == pytest.approx((j + n_delay) * T)
        assert (predicted.x, predicted.y, predicted.heading, predicted.v, predicted.omega) == pytest.approx(
            (want.x, want.y, want.heading, want.v, want.omega), abs=1e-12
        )
        in_flight.sent(j * T, *commands[j])


def test_without_latency_the_prediction_is_the_measurement():
    robot = RobotSnapshot(0.3, -0.2, 1.0, 0.1, 0.2)
    predicted, t_eff = InFlightWheels(PAPER_LIMITS, T).predict(robot, 2.0, 2.0, 0.0)
    assert predicted == robot and t_eff == 2.0


@pytest.mark.slow
def test_compensation_keeps_captures_under_a_250_ms_command_delay():
    """Closed loop, perfect forecast, wheel commands 250 ms late: with the prediction the intercept planner
    catches what it catches without delay; without it, it loses some. A 40 s limit is three times the slowest
    compensated capture, and keeps the uncompensated misses from running to 120 s."""
    geometry = RobotGeometry()
    caught = {}
    scenarios = [replace(random_scenario(s), time_limit=40.0) for s in range(30, 36)]
    for mode, delay, comp in (("none", 0.0, True), ("on", 0.25, True), ("off", 0.25, False)):
        eps = [run_episode(make_planner("intercept", PAPER_LIMITS, geometry), scenario, geometry,
                           command_delay=delay, compensation=comp) for scenario in scenarios]  # fmt: skip
        caught[mode] = [e.capture_time for e in eps]
    n = {m: sum(t is not None for t in ts) for m, ts in caught.items()}
    assert n["on"] >= n["none"] - 1 and n["on"] > n["off"], n
    both = [(a, b) for a, b in zip(caught["none"], caught["on"]) if a is not None and b is not None]
    assert np.median([b / a for a, b in both]) < 1.15, both
    assert math.isfinite(sum(b for _, b in both))
