"""Shared set-up for the world's tests: small scenarios built from the paper's, in model camera mode."""

from __future__ import annotations

import math

from services.common.config import Scenario, load_scenario, with_overrides
from services.common.planar import advance_arc
from sim.world import World


def scenario(**overrides) -> Scenario:
    """The paper's scenario with dotted-key overrides; camera in model mode unless asked otherwise."""
    changes = {"camera.mode": "model", **overrides}
    return with_overrides(load_scenario(), **changes)


def drive(world: World, commands) -> tuple[float, float]:
    """Send per-tick wheel commands; return the worst position (m) and heading (rad) gap to eq. 3.

    The unicycle model (eq. 3) is integrated exactly over each tick from the wheel speeds the world says it
    applied (after clipping), which eq. 1-2 turn into v and omega.
    """
    x, y, h = world.scenario.robot_pose
    wheel_base, tick_s = world.geometry.wheel_base, world.scenario.clock.tick_s
    worst_pos = worst_heading = 0.0
    for left, right in commands:
        world.command_wheels(left, right)
        world.step()
        state, _, truth = world.observe()
        v = (truth.wheel_left + truth.wheel_right) / 2.0
        omega = (truth.wheel_right - truth.wheel_left) / wheel_base
        x, y, h = advance_arc(x, y, h, v, omega, tick_s)
        worst_pos = max(worst_pos, math.hypot(state.x - x, state.y - y))
        worst_heading = max(worst_heading, abs(math.remainder(state.heading - h, 2 * math.pi)))
    return worst_pos, worst_heading
