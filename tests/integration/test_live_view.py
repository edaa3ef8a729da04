"""`capture run --foxglove PORT`: while the run goes, a Foxglove WebSocket client receives the recording's channels."""

from __future__ import annotations

import asyncio
import json
import subprocess

import pytest
from mcap.reader import make_reader

from deploy.channels import Channels
from deploy.recorder import RECORDING
from services.common.geometry import RobotGeometry
from services.runtime.graph import load_graph
from services.runtime.session import free_tcp_port
from tests.foundation.test_live_view import first_message

from .conftest import ROOT, capture_cmd, processes_with, scenario_file

pytestmark = [pytest.mark.slow, pytest.mark.alone]


async def _first_message_once_up(url: str, topic: str, advertised: set[str], timeout: float = 60.0):
    """The server comes up once the run has loaded its scenario: retry the connection until then."""
    async with asyncio.timeout(timeout):
        while True:
            try:
                return await first_message(url, topic, advertised)
            except OSError:  # refused: not listening yet
                await asyncio.sleep(0.2)


def test_a_client_receives_the_run_live_on_the_recordings_channels(tmp_path):
    path = scenario_file(tmp_path, {'mode = "render"': 'mode = "model"', 'mode = "lockstep"': 'mode = "realtime"'})
    port, out = free_tcp_port(), tmp_path / "run"
    cmd = capture_cmd("run", str(path), "--time-limit", "4", "--no-optimum", "--out", str(out), "--foxglove", str(port))
    # the channel topics do not name the run: every one the run will fill, advertised from its start
    expected = {spec.topic for spec in Channels(RobotGeometry(), load_graph().publishers).expected("r", False)}
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        url = f"ws://127.0.0.1:{port}"
        _, advertised, _, data = asyncio.run(_first_message_once_up(url, "/scene/robot", expected))
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:  # SIGTERM: the launcher stops its children, then exits
            proc.terminate()
            try:
                proc.communicate(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.communicate()
    assert proc.returncode == 0, stderr + stdout
    assert f"live view on ws://127.0.0.1:{port}" in stderr
    robot = json.loads(data)["entities"][0]
    assert robot["id"] == "robot" and robot["frame_id"] == "base"
    with (out / RECORDING).open("rb") as f:
        summary = make_reader(f).get_summary()
    recorded = {c.topic: c for c in summary.channels.values()}
    recorded_schemas = {i: s.name for i, s in summary.schemas.items()}
    assert set(recorded) == set(advertised) == expected  # the same channels, as the same schemas
    for topic, channel in recorded.items():
        assert advertised[topic]["encoding"] == channel.message_encoding
        assert advertised[topic]["schemaName"] == (recorded_schemas[channel.schema_id] if channel.schema_id else "")
        assert advertised[topic]["metadata"] == dict(channel.metadata)
    assert not processes_with(str(out)), "a process of the run survived it"
