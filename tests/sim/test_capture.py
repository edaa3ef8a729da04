"""Capture is physical: only an object between the closed fingers, touching both, is caught."""

from __future__ import annotations

import math

import pytest

from sim.world import World

from .helpers import scenario

READY_GRASP_X = 0.47  # the grasp point in the ready pose, robot at the origin facing +x (grasp_offset)


def approach(close_at: float | None, legs, pose, time_limit: float = 6.0, gripper: float = 0.0) -> World:
    """Robot parked at the origin facing +x, arm ready; the object comes along ``legs``; close at ``close_at``."""
    sc = scenario(
        **{"robot.pose": [0.0, 0.0, 0.0], "object.pose": pose, "object.legs": legs, "time_limit_s": time_limit}
    )
    world = World(sc)
    assert world.geometry.grasp_offset == pytest.approx(READY_GRASP_X)
    while not world.done:
        if close_at is not None and world.now >= close_at:
            world.command_arm([0.0, 0.0, 0.0], gripper)
        world.step()
    return world


def in_robot_frame(state, truth) -> tuple[float, float]:
    dx, dy = truth.object_x - state.x, truth.object_y - state.y
    c, s = math.cos(state.heading), math.sin(state.heading)
    return (c * dx + s * dy, -s * dx + c * dy)


# the object drives 0.33 m from 0.80 m ahead into the open fingers and stops with its centre on the grasp point
INTO_THE_FINGERS = {"legs": [[3.3, 0.1, 0.0], [30.0, 0.0, 0.0]], "pose": [0.80, 0.0, 180.0]}


def test_object_driven_between_open_fingers_then_closed_on_is_caught():
    world = approach(close_at=3.4, **INTO_THE_FINGERS)
    with world:
        events = world.events()
        state, _, truth = world.observe()
        assert world.captured and world.end_reason == "captured" and truth.captured
        assert [e.kind for e in events] == ["start", "capture", "end"]
        capture, end = events[1], events[2]
        assert capture.x == pytest.approx(READY_GRASP_X, abs=0.01) and capture.y == pytest.approx(0.0, abs=0.01)
        assert end.reason == "captured" and end.captured and 3.4 < capture.stamp < 3.8
        assert state.gripper == pytest.approx(world.geometry.object_size, abs=2e-3)  # fingers stopped on it


def test_a_caught_object_stops_its_own_motion_and_rides_with_the_robot():
    legs = [[3.3, 0.1, 0.0], [30.0, 0.1, 0.0]]  # it would carry on through the palm if not held
    with approach(close_at=3.25, legs=legs, pose=[0.80, 0.0, 180.0]) as world:
        assert world.captured
        state, _, before = world.observe()
        held_at = in_robot_frame(state, before)
        assert abs(held_at[0] - READY_GRASP_X) < 0.03 and abs(held_at[1]) < 0.005  # between the fingers
        for _ in range(40):
            world.command_wheels(0.10, 0.15)
            world.step()
        state, _, after = world.observe()
        assert math.dist(in_robot_frame(state, after), held_at) < 0.005  # still in the hand
        assert math.dist((before.object_x, before.object_y), (after.object_x, after.object_y)) > 0.1  # carried
        assert state.gripper == pytest.approx(world.geometry.object_size, abs=2e-3)


def test_gripper_left_open_is_not_a_capture():
    with approach(close_at=3.4, gripper=0.11, **INTO_THE_FINGERS) as world:
        assert not world.captured and world.end_reason == "time limit"
        assert [e.kind for e in world.events()] == ["start", "end"]


def test_gripper_closed_before_the_object_arrives_is_not_a_capture():
    with approach(close_at=0.0, **INTO_THE_FINGERS) as world:
        assert not world.captured


def test_object_hitting_the_base_is_not_a_capture():
    """The object runs into the robot's side with the gripper closing: it stalls there, nothing is caught (the
    robot is not shoved: the object pushes with no more than its motor's few newtons, tests/sim/test_object_push)."""
    legs = [[30.0, 0.15, 0.0]]
    with approach(close_at=0.0, legs=legs, pose=[0.0, 0.8, -90.0]) as world:
        _, _, truth = world.observe()
        assert not world.captured and not truth.captured
        assert truth.object_y < 0.2 and truth.object_speed < 0.01  # it stopped against the robot's side


def test_base_driving_into_the_object_is_not_a_capture():
    with World(scenario(**{"robot.pose": [0.0, 0.0, 0.0], "object.pose": [0.45, 0.3, -90.0],
                           "object.legs": [[30.0, 0.0, 0.0]], "time_limit_s": 4.0})) as world:  # fmt: skip
        world.command_arm([1.2, 0.0, 0.0], 0.0)  # arm swung aside, gripper closed
        while not world.done:
            world.command_wheels(0.2, 0.2)
            world.step()
        assert not world.captured
