"""A recorded run opens as MCAP with the plain ``mcap`` reader: every channel decodes (its JSON validates against
its schema), nothing is missing, and the 3D scene is there. ``check_recording`` also checks the paper run of
tests/integration/test_capture_run.py."""

from __future__ import annotations

import base64
import collections
import json
from pathlib import Path

import jsonschema
import pytest
from mcap.reader import make_reader

from deploy.recorder import RECORDING
from deploy.scene import SCENE_CHANNELS
from messages import decode, parse_key

from .conftest import run_capture, scenario_file

pytestmark = pytest.mark.slow


def check_recording(run: Path, report: dict) -> collections.Counter:
    """Every message of ``run``'s recording decodes (msgpack with the project's codec, JSON against its channel's
    schema), per-channel sequence numbers (a key's: its publisher's) run 1, 2, ... and the msgpack messages per
    service are what it published. Returns the messages per channel topic."""
    raw = collections.Counter()  # (service, topic) -> msgpack messages
    as_json = collections.Counter()
    per_channel = collections.Counter()
    validators: dict[int, jsonschema.protocols.Validator] = {}
    with (run / RECORDING).open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count > 0  # finished: indexes, statistics
        seqs = collections.defaultdict(list)
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            seqs[channel.id].append(message.sequence)
            per_channel[channel.topic] += 1
            if channel.message_encoding == "msgpack":
                _, service, topic = parse_key(channel.metadata["key"])
                msg = decode(service, topic, message.data)  # the project's codec validates it
                assert message.publish_time == round(msg.stamp * 1e9)
                raw[service, topic] += 1
                continue
            assert channel.message_encoding == "json" and schema.encoding == "jsonschema"
            if schema.id not in validators:
                spec = json.loads(schema.data)
                jsonschema.Draft202012Validator.check_schema(spec)
                validators[schema.id] = jsonschema.Draft202012Validator(spec)
            body = json.loads(message.data)
            validators[schema.id].validate(body)
            if channel.topic in SCENE_CHANNELS:
                assert schema.name == SCENE_CHANNELS[channel.topic][0]
            elif schema.name == "foxglove.RawImage":
                _, service, _ = parse_key(channel.metadata["key"])
                assert channel.topic == f"/{service}/camera/image"
                assert body["encoding"] == "rgb8" and body["step"] == 3 * body["width"]
                assert len(base64.b64decode(body["data"])) == body["height"] * body["step"]
            else:
                _, service, topic = parse_key(channel.metadata["key"])
                assert channel.topic == f"/{service}/{topic}" and schema.name.startswith("capture.")
                as_json[service, topic] += 1
    assert as_json == raw  # every message decoded also went out as JSON
    assert all(s == list(range(1, len(s) + 1)) for s in seqs.values())  # per channel, none lost or repeated
    for service, row in report["messages"]["services"].items():
        published = sum(n for (s, _), n in raw.items() if s == service)
        assert published == row["published"], service
    assert sum(raw.values()) == report["messages"]["published"]
    assert report["messages"]["recording_gaps"] == 0  # by the publishers' own sequence numbers
    # the scene: a transform per robot state and per camera frame, one update per message it is drawn from
    assert set(SCENE_CHANNELS) <= set(per_channel), set(SCENE_CHANNELS) - set(per_channel)
    assert per_channel["/tf"] == raw["world", "robot_state"] + raw["world", "camera"]
    assert per_channel["/scene/robot"] == raw["world", "robot_state"]
    assert per_channel["/scene/object"] == raw["world", "truth"]
    assert per_channel["/scene/estimate"] == raw["estimator", "estimate"]
    assert per_channel["/scene/plan"] == raw["planner", "plan"]
    return per_channel


def test_a_rendered_run_records_every_message_as_json_and_msgpack_and_frames_as_raw_images(tmp_path):
    path = scenario_file(tmp_path, {"time_limit_s = 90.0": "time_limit_s = 2.0"})  # rendered camera, images kept
    proc, report = run_capture(tmp_path / "run", str(path), "--no-optimum")
    assert proc.returncode == 0, proc.stderr + proc.stdout
    per_channel = check_recording(tmp_path / "run", report)
    assert per_channel["/world/camera/image"] == per_channel["/world/camera/msgpack"] > 0
