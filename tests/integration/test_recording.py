"""A recorded run opens as MCAP with the plain ``mcap`` reader: every channel decodes and nothing is missing."""

from __future__ import annotations

import base64
import collections
import json

import pytest
from mcap.reader import make_reader

from deploy.recorder import RECORDING
from messages import decode, parse_key

from .conftest import run_capture, scenario_file

pytestmark = pytest.mark.slow


def test_a_rendered_run_records_every_message_as_json_and_msgpack_and_frames_as_raw_images(tmp_path):
    path = scenario_file(tmp_path, {"time_limit_s = 90.0": "time_limit_s = 2.0"})  # rendered camera, images kept
    proc, report = run_capture(tmp_path / "run", str(path), "--no-optimum")
    assert proc.returncode == 0, proc.stderr + proc.stdout
    raw = collections.Counter()  # (service, topic) -> msgpack messages
    as_json = collections.Counter()
    images = 0
    with (tmp_path / "run" / RECORDING).open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count > 0  # finished: indexes, statistics
        seqs = collections.defaultdict(list)
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            seqs[channel.id].append(message.sequence)
            _, service, topic = parse_key(channel.metadata["key"])
            if channel.message_encoding == "msgpack":
                msg = decode(service, topic, message.data)  # the project's codec validates it
                assert message.publish_time == round(msg.stamp * 1e9)
                raw[service, topic] += 1
                continue
            assert channel.message_encoding == "json" and schema.encoding == "jsonschema"
            body, spec = json.loads(message.data), json.loads(schema.data)
            assert set(spec["required"]) <= set(body), (channel.topic, set(spec["required"]) - set(body))
            if schema.name == "foxglove.RawImage":
                assert channel.topic == f"/{service}/camera/image"
                assert body["encoding"] == "rgb8" and body["step"] == 3 * body["width"]
                assert len(base64.b64decode(body["data"])) == body["height"] * body["step"]
                images += 1
            else:
                assert channel.topic == f"/{service}/{topic}" and schema.name.startswith("capture.")
                as_json[service, topic] += 1
    assert as_json == raw  # every message decoded also went out as JSON
    assert images == raw["world", "camera"] > 0
    assert all(s == list(range(1, len(s) + 1)) for s in seqs.values())  # per channel, none lost or repeated
    for service, row in report["messages"]["services"].items():
        published = sum(n for (s, _), n in raw.items() if s == service)
        assert published == row["published"], service
    assert sum(raw.values()) == report["messages"]["published"]
