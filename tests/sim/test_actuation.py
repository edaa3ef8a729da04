"""Commands applied on arrival (realtime): World.step(before_substep) against the per-tick hold of lockstep."""

from __future__ import annotations

import pytest

from sim.world import WheelLimiter, World

from .helpers import scenario

TICKS = 20


def _truths(world: World, hook=None, ticks: int = TICKS) -> list:
    out = []
    for _ in range(ticks):
        world.command_wheels(0.15, 0.2)
        world.command_arm([0.3, -0.2, 0.1], 0.02)
        world.step(hook)
        out.append(world.observe()[2])
    return out


def test_a_hook_that_commands_nothing_changes_nothing():
    """Lockstep's step and a realtime step that receives nothing are the same physics, bit for bit."""
    with World(scenario()) as a, World(scenario()) as b:
        assert _truths(a) == _truths(b, lambda i, stamp: None)


def test_a_wheel_command_takes_effect_at_the_substep_it_arrives():
    sc = scenario(**{"robot.a_max": 100.0})  # no ramp: the command's effect is its arrival time alone
    n = round(sc.clock.physics_hz * sc.clock.tick_s)
    moved = {}
    for arrive in (0, n // 2, None):
        with World(sc) as world:

            def hook(i, stamp, arrive=arrive, world=world):
                if i == arrive:
                    world.command_wheels(0.2, 0.2, exposure_stamp=0.0, received_stamp=stamp)

            world.step(hook)
            robot = world.observe()[0]
            moved[arrive] = robot.x - sc.robot_pose[0], robot.y - sc.robot_pose[1]
            if arrive is not None:
                assert robot.cmd_received_stamp == pytest.approx(arrive * sc.clock.tick_s / n)
    dist = {k: (dx * dx + dy * dy) ** 0.5 for k, (dx, dy) in moved.items()}
    assert dist[None] < 1e-4 < dist[n // 2] < dist[0], dist  # later arrival, less driving within the tick


def test_commands_within_a_tick_keep_the_acceleration_limit():
    """Many commands within one tick: the limiter allows a_max times the time since the last one, no more."""
    lim = WheelLimiter(v_max=0.2, a_max=0.15, tick_s=0.05)
    speeds = [lim.apply(0.2, 0.2, share=1 / 12)[0] for _ in range(12)]
    assert speeds[-1] == pytest.approx(0.15 * 0.05)  # a whole tick's worth of speed-up, in 12 steps
