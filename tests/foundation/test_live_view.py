"""The live view (deploy/live_view.py): a WebSocket client speaking the Foxglove protocol sees the recording's
channels advertised, subscribes to one and receives its messages byte for byte."""

from __future__ import annotations

import asyncio
import json
import struct
import threading
import time

import msgspec
import pytest
from websockets.asyncio.client import connect

from deploy.channels import Channels
from deploy.live_view import LiveView, LiveViewError
from messages import decode
from services.common.geometry import RobotGeometry

from .wire_samples import PUBLISHER, valid

SUBPROTOCOL = "foxglove.sdk.v1"  # what foxglove-sdk 0.30's server speaks
MESSAGE_DATA = 0x01  # binary opcode: u32 subscription id, u64 log time (ns), payload


async def first_message(
    url: str, topic: str, advertised: set[str] = frozenset(), timeout: float = 10.0
) -> tuple[dict, dict[str, dict], int, bytes]:
    """Connect, wait until ``topic`` and ``advertised`` are advertised, subscribe to ``topic`` and return
    (serverInfo, the channels advertised by topic, the log time and the payload of the first message)."""
    async with asyncio.timeout(timeout), connect(url, subprotocols=[SUBPROTOCOL], max_size=None) as ws:
        assert ws.subprotocol == SUBPROTOCOL
        info, channels = None, {}
        while not {topic, *advertised} <= set(channels):
            text = await ws.recv()
            if isinstance(text, str):
                op = json.loads(text)
                if op["op"] == "serverInfo":
                    info = op
                elif op["op"] == "advertise":
                    channels.update({c["topic"]: c for c in op["channels"]})
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": channels[topic]["id"]}]}))
        while True:
            frame = await ws.recv()
            if isinstance(frame, bytes) and frame[0] == MESSAGE_DATA:
                sub, log_ns = struct.unpack_from("<IQ", frame, 1)
                assert sub == 7
                return info, channels, log_ns, frame[13:]


def _feed(live: LiveView, stop: threading.Event) -> dict[str, bytes]:
    """Samples through the channel list into the live view until ``stop``."""
    channels = Channels(RobotGeometry(), PUBLISHER)
    sent: dict[str, bytes] = {}
    while not stop.is_set():
        for topic in ("robot_state", "estimate", "plan", "truth"):
            body = valid(topic)
            payload = msgspec.msgpack.encode(body)
            key = f"capture/r1/{body['source']}/{topic}"
            for spec, _, data in channels.messages(key, payload, decode(body["source"], topic, payload), 0):
                live.put(spec, 1_000, data)
                sent[spec.topic] = data
        time.sleep(0.01)
    return sent


def test_a_foxglove_client_subscribes_to_a_scene_channel_and_receives_its_messages():
    live = LiveView("127.0.0.1", 0)
    expected = Channels(RobotGeometry(), PUBLISHER).expected("r1", images=True)
    live.advertise(expected)  # as a run does at its start, before any client can see half of them
    stop = threading.Event()
    sent: dict[str, bytes] = {}
    feeder = threading.Thread(target=lambda: sent.update(_feed(live, stop)))
    feeder.start()
    try:
        url = f"ws://127.0.0.1:{live.port}"
        info, advertised, log_ns, data = asyncio.run(first_message(url, "/scene/estimate", {s.topic for s in expected}))
    finally:
        stop.set()
        feeder.join()
        live.close()
    assert info["name"] == "capture"
    assert log_ns == 1_000 and data == sent["/scene/estimate"]
    estimate = advertised["/scene/estimate"]
    assert (estimate["encoding"], estimate["schemaName"], estimate["schemaEncoding"]) == (
        "json", "foxglove.SceneUpdate", "jsonschema")  # fmt: skip
    raw = advertised["/estimator/estimate/msgpack"]
    assert raw["encoding"] == "msgpack" and raw["metadata"]["key"] == "capture/r1/estimator/estimate"
    assert advertised["/estimator/estimate"]["schemaName"] == "capture.Estimate"
    assert advertised["/world/camera/image"]["schemaName"] == "foxglove.RawImage"  # advertised, not yet sent
    assert {"/tf", "/scene/robot", "/scene/object", "/scene/plan"} <= set(advertised) == {s.topic for s in expected}


def test_a_taken_port_is_a_clear_error():
    live = LiveView("127.0.0.1", 0)
    try:
        with pytest.raises(LiveViewError, match=f"cannot serve on 127.0.0.1:{live.port}"):
            LiveView("127.0.0.1", live.port)
    finally:
        live.close()


def test_capture_run_refuses_a_taken_port_or_no_port_before_anything_starts(tmp_path, capsys):
    from deploy.cli import main

    live = LiveView("127.0.0.1", 0)
    port = live.port
    try:
        assert main(["run", "--out", str(tmp_path / "run"), "--foxglove", str(port)]) == 2
    finally:
        live.close()
    assert f"--foxglove: cannot serve on 127.0.0.1:{port}: " in capsys.readouterr().err
    assert not (tmp_path / "run" / "report.json").exists()
    with pytest.raises(SystemExit) as exit_:
        main(["run", "--foxglove", "70000"])
    assert exit_.value.code == 2 and "70000 is not a TCP port" in capsys.readouterr().err
