"""The object drives along its scenario legs: checked against an independent numerical solution of the model."""

from __future__ import annotations

import math

import numpy as np

from services.common.config import load_scenario
from sim.object_motion import ScheduledPath
from sim.world import World

from .helpers import scenario


def reference_path(pose, legs, t_end: float, tick_s: float = 0.05, per_tick: int = 20) -> dict[int, tuple]:
    """RK4 of x' = s cos h, y' = s sin h, h' = w with the leg's (s, w) at each time; the pose every tick."""
    dt = tick_s / per_tick
    x, y, h = pose
    bounds = np.cumsum([leg.duration for leg in legs])
    out = {0: (x, y, h)}
    for i in range(round(t_end / dt)):
        t = i * dt
        leg = legs[min(int(np.searchsorted(bounds, t + dt / 2, side="right")), len(legs) - 1)]
        s, w = leg.speed, leg.turn_rate

        def f(state, s=s, w=w):
            return np.array([s * math.cos(state[2]), s * math.sin(state[2]), w])

        q = np.array([x, y, h])
        k1 = f(q)
        k2 = f(q + dt / 2 * k1)
        k3 = f(q + dt / 2 * k2)
        k4 = f(q + dt * k3)
        x, y, h = q + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if (i + 1) % per_tick == 0:
            out[(i + 1) // per_tick] = (x, y, h)
    return out


def test_the_body_follows_the_paper_legs_within_1_mm_for_30_s_and_after():
    sc = scenario(time_limit_s=40.0)  # the legs last 30 s; the last one carries on
    ticks = 640
    ref = reference_path(sc.object_pose, sc.object_legs, ticks * sc.clock.tick_s, sc.clock.tick_s)
    worst = 0.0
    with World(sc) as world:
        for k in range(ticks + 1):
            if k:
                world.step()
            body = world._object_centre()
            _, _, truth = world.observe()
            x, y, h = ref[k]
            worst = max(worst, math.hypot(body[0] - x, body[1] - y), math.hypot(truth.object_x - x, truth.object_y - y))
            assert abs(math.remainder(truth.object_heading - h, 2 * math.pi)) < 1e-4
            assert abs(body[2] - sc.geometry.object_size / 2.0) < 1e-9  # on the floor
    assert worst < 1e-3, f"{worst * 1000:.3f} mm off the analytic path"


def test_speed_and_turn_rate_are_the_legs_and_the_last_leg_continues():
    sc = load_scenario()
    path = ScheduledPath(sc.object_pose, sc.object_legs)
    legs = sc.object_legs
    assert path.state(1.0).speed == legs[0].speed and path.state(1.0).turn_rate == legs[0].turn_rate
    assert path.state(9.0).turn_rate == legs[1].turn_rate
    late = path.state(100.0)
    assert late.speed == legs[-1].speed and late.turn_rate == legs[-1].turn_rate


def test_heading_stays_tangent_to_the_path():
    sc = load_scenario()
    path = ScheduledPath(sc.object_pose, sc.object_legs)
    for t in np.linspace(0.1, 35.0, 40):
        a, b = path.state(t - 1e-4), path.state(t + 1e-4)
        direction = math.atan2(b.y - a.y, b.x - a.x)
        assert abs(math.remainder(direction - path.state(t).heading, 2 * math.pi)) < 1e-6
