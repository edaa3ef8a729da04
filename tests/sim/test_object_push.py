"""The object is a body with a bounded motor, not a rail: contact pushes both ways, and a pushed object stays pushed.

The robot (4.9 kg on wheels of 4 N m) against the object (0.4 kg, a motor of at most 3 N, scenario defaults): the
base driven into the object shoves it at the base's own speed, and the object driven into the base stalls there,
the base not dragged along at the object's speed (a kinematic object dragged whatever it touched).
"""

from __future__ import annotations

import math

import pytest

from sim.object_motion import ScheduledPath
from sim.world import World

from .helpers import scenario

ARM_ASIDE = [-1.2, 0.0, 0.0]  # the arm swung to the right, clear of what is straight ahead of the base


def run(world: World, seconds: float, left: float = 0.0, right: float | None = None) -> list[tuple]:
    """Drive for ``seconds``; (robot state, truth) of every tick."""
    out = []
    for _ in range(round(seconds / world.scenario.clock.tick_s)):
        world.command_wheels(left, left if right is None else right)
        world.step()
        state, _, truth = world.observe()
        out.append((state, truth))
    return out


def upright(world: World) -> bool:
    pos, orn = world._p.getBasePositionAndOrientation(world._object)
    roll, pitch, _ = world._p.getEulerFromQuaternion(orn)
    return abs(pos[2] - world.geometry.object_size / 2.0) < 1e-3 and max(abs(roll), abs(pitch)) < 0.02


def test_the_base_driven_into_a_still_object_shoves_it_and_it_stays_where_it_was_shoved():
    sc = scenario(**{"robot.pose": [0.0, 0.0, 0.0], "object.pose": [0.60, 0.0, 90.0],
                     "object.legs": [[60.0, 0.0, 0.0]], "time_limit_s": 30.0})  # fmt: skip
    with World(sc) as world:
        world.command_arm(ARM_ASIDE, 0.0)
        drive = run(world, 5.0, 0.15)
        touching = [(s, t) for s, t in drive if t.object_x > 0.605]
        assert len(touching) > 20  # it was shoved for more than a second ...
        assert min(s.v for s, _ in touching) > 0.14  # ... at the base's speed: 3 N hardly holds back 4.9 kg
        assert all(t.object_speed == pytest.approx(s.v, abs=0.01) for s, t in touching[5:])
        shoved_to = drive[-1][1].object_x
        assert shoved_to > 0.75
        run(world, 1.5)  # the robot brakes to a stop (at a_max), then stands
        rest = run(world, 3.0)
        _, truth = rest[-1]
        assert truth.object_x > shoved_to  # it went on a little with the braking base, never back
        assert math.dist((truth.object_x, truth.object_y), (rest[0][1].object_x, rest[0][1].object_y)) < 1e-3
        assert truth.object_speed < 1e-3 and upright(world)
        assert abs(truth.object_y) < 0.01  # shoved square on: straight ahead


def test_an_object_shoved_off_its_path_carries_on_at_its_scheduled_speed_from_where_it_is():
    """Crossing the robot's front leftwards at 5 cm/s (away from the arm), it is shoved 20 cm off its line: it does
    not come back to the line, and once free it goes on at the schedule's speed and turn rate."""
    sc = scenario(**{"robot.pose": [0.0, 0.0, 0.0], "object.pose": [0.60, -0.6, 90.0],
                     "object.legs": [[60.0, 0.05, 0.0]], "time_limit_s": 40.0})  # fmt: skip
    path = ScheduledPath(sc.object_pose, sc.object_legs)
    with World(sc) as world:
        world.command_arm(ARM_ASIDE, 0.0)
        run(world, 8.0)
        run(world, 4.2, 0.15)  # the base meets it near 10.7 s and shoves it for a second or so
        run(world, 1.5)  # brakes to a stop
        free = run(world, 8.0)
        for _, truth in free[-40:]:
            assert truth.object_speed == pytest.approx(0.05, abs=2e-3)
            assert truth.object_turn_rate == pytest.approx(0.0, abs=0.01)
        first, last = free[0][1], free[-1][1]
        assert first.object_x > 0.70 and last.object_x > 0.70  # off its scheduled line x = 0.60, and stays off
        assert path.state(world.now).x == pytest.approx(0.60)  # (which the schedule, and the bound, still follow)
        assert last.object_y - first.object_y > 0.3  # going on along its own heading
        assert upright(world)


def test_the_object_driven_into_the_base_stalls_there_and_does_not_drag_it():
    sc = scenario(**{"robot.pose": [0.0, 0.0, 0.0], "object.pose": [0.0, 0.8, -90.0],
                     "object.legs": [[60.0, 0.15, 0.0]], "time_limit_s": 30.0})  # fmt: skip
    with World(sc) as world:
        world.command_arm([0.0, 0.0, 0.0], 0.0)
        ticks = run(world, 10.0)  # the schedule runs it 1.5 m: 1 m through where the robot stands
        state, truth = ticks[-1]
        assert math.hypot(state.x, state.y) < 2e-3 and abs(state.heading) < 0.01  # not dragged, not turned
        stalled = [t for _, t in ticks if t.stamp > 6.0]
        assert all(t.object_speed < 0.01 for t in stalled)  # it stands against the robot's side ...
        assert 0.14 <= truth.object_y < 0.2 and upright(world)  # ... outside the base (base box y <= 0.11)
