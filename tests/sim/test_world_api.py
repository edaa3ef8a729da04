"""The World's interface as the world node uses it: clock, events, echoes, the end of an episode, images."""

from __future__ import annotations

import sys

import cv2
import pytest

from messages.types import CameraFrame, Event, RobotState, Truth
from sim.world import World

from .helpers import scenario


def test_clock_events_and_time_limit():
    sc = scenario(time_limit_s=1.0)
    with World(sc, source="world-test") as world:
        assert (world.tick, world.now, world.done, world.end_reason) == (0, 0.0, False, "")
        start = world.events()
        assert [e.kind for e in start] == ["start"] and start[0].tick == 0 and start[0].source == "world-test"
        assert world.events() == []
        while not world.done:
            world.step()
        assert world.tick == 20 and world.now == pytest.approx(1.0) and world.end_reason == "time limit"
        (end,) = world.events()
        assert isinstance(end, Event) and end.kind == "end" and end.reason == "time limit" and not end.captured


def test_observe_returns_the_messages_of_the_current_tick():
    with World(scenario()) as world:
        world.step()
        state, frame, truth = world.observe()
        assert isinstance(state, RobotState) and isinstance(frame, CameraFrame) and isinstance(truth, Truth)
        assert state.tick == frame.tick == truth.tick == 1 and state.stamp == frame.stamp == world.now
        assert world.observe()[0] is state  # computed once per tick


def test_wheel_command_stamps_are_echoed_and_clipping_counted():
    with World(scenario()) as world:
        world.command_wheels(0.005, 0.005, exposure_stamp=0.0, received_stamp=0.02)
        world.step()
        state, _, truth = world.observe()
        assert (state.cmd_exposure_stamp, state.cmd_received_stamp, state.clipped) == (0.0, 0.02, 0)
        assert (truth.wheel_left, truth.wheel_right) == (0.005, 0.005)
        world.command_wheels(1.0, 1.0, exposure_stamp=0.05, received_stamp=0.07)
        world.step()
        state = world.observe()[0]
        assert (state.cmd_exposure_stamp, state.clipped) == (0.05, 1)


def test_overview_image_is_written(tmp_path):
    with World(scenario()) as world:
        for _ in range(20):
            world.command_wheels(0.2, 0.15)
            world.step()
        world.save_overview(tmp_path / "overview.png")
    img = cv2.imread(str(tmp_path / "overview.png"))
    assert img is not None and img.shape == (480, 640, 3) and img.std() > 10


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="X11 displays are a Linux matter")
def test_gui_without_a_display_raises_instead_of_ending_the_process(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    with pytest.raises(RuntimeError, match="display"):
        World(scenario(), gui=True)


def test_the_scene_files_are_gone_once_the_bodies_are_loaded(monkeypatch):
    """The URDFs and textures live only while the bodies load: a world killed mid-episode (the failure tests'
    kill -9) leaves no folder behind, and neither does one whose construction fails."""
    import os
    import tempfile

    import sim.world as world_module

    made = []
    real_mkdtemp = tempfile.mkdtemp

    def recording_mkdtemp(*args, **kwargs):
        made.append(real_mkdtemp(*args, **kwargs))
        return made[-1]

    monkeypatch.setattr(world_module.tempfile, "mkdtemp", recording_mkdtemp)
    with World(scenario()) as world:
        world.step()
        assert len(made) == 1 and not os.path.exists(made[0])

    def broken_robot(self, files):
        raise RuntimeError("the robot's URDF is bad")

    monkeypatch.setattr(World, "_load_robot", broken_robot)
    with pytest.raises(RuntimeError, match="URDF"):
        World(scenario())
    assert len(made) == 2 and not os.path.exists(made[1])
