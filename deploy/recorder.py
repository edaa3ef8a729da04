"""The recording of a run: every message of the run, with the wall time it reached the launcher, as MCAP.

File (``recording.mcap``, one source of truth: the report reads it back). Per bus key
``capture/<run>/<service>/<topic>`` three kinds of channel, each with the key in its metadata (``key``):

- ``/<service>/<topic>``: message encoding ``json``, schema encoding ``jsonschema`` generated from the topic's
  msgspec type (``msgspec.json.schema``; bytes fields are base64 strings, ``contentEncoding: base64``), so
  Foxglove decodes it;
- ``/<service>/<topic>/msgpack``: message encoding ``msgpack``, the payload exactly as it travelled (replay and
  the report read these, so they are exact);
- ``/<service>/camera/image``: camera frames with pixels also as ``foxglove.RawImage`` (JSON, ``rgb8``).

Log time is the wall time of arrival (ns since the epoch), publish time the message's sim ``stamp`` in ns, and the
sequence number counts per channel from 1. Metadata ``capture`` holds the run id and the wall origin ``t0_ns``.
Camera images are the bulk of the traffic; unless images are asked for, camera frames are recorded with their
``image`` emptied (everything else about the frame is kept).

Everything that reached the run's keys is recorded, strangers' messages included: they are evidence (a payload
that does not decode goes on its msgpack channel only). Reading it back, :class:`Recording` keeps only messages
that decode and come from the topic's publisher in the graph; the rest is counted (``undecodable``, ``foreign``),
never raised, so no payload can cost a run its report. A run killed mid-write leaves a file without its summary;
:func:`read_recording` reads it linearly and stops at the cut.
"""

from __future__ import annotations

import base64
import contextlib
import json
import threading
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from pathlib import Path

import msgspec
from mcap.records import Channel, Metadata
from mcap.records import Message as McapMessage
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from messages import TOPICS, Message, MessageError, decode, encode, parse_key, run_keys

RECORDING = "recording.mcap"
MSGPACK_SUFFIX = "/msgpack"
IMAGE_SUFFIX = "/image"
CHUNK_BYTES = 256 * 1024  # what a killed run can lose at most; a disk-full error shows within a chunk

#: Foxglove's RawImage schema (https://docs.foxglove.dev/docs/sdk/schemas/raw-image), JSON flavour
RAW_IMAGE_SCHEMA = {
    "title": "foxglove.RawImage",
    "type": "object",
    "properties": {
        "timestamp": {
            "type": "object",
            "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0}},
        },
        "frame_id": {"type": "string"},
        "width": {"type": "integer", "minimum": 0},
        "height": {"type": "integer", "minimum": 0},
        "encoding": {"type": "string"},
        "step": {"type": "integer", "minimum": 0},
        "data": {"type": "string", "contentEncoding": "base64"},
    },
    "required": ["timestamp", "frame_id", "width", "height", "encoding", "step", "data"],
}


def json_schema(kind: type) -> dict:
    """The JSON schema of a msgspec type with the type itself at the top (Foxglove reads the top-level
    ``properties``), other definitions kept under ``$defs``."""
    full = msgspec.json.schema(kind)
    defs = dict(full.get("$defs", {}))
    top = defs.pop(kind.__name__, full)
    return {**top, **({"$defs": defs} if defs else {})}


def stamp_ns(stamp: float) -> int:
    return max(0, round(stamp * 1e9))


def raw_image(frame) -> dict:
    """A rendered CameraFrame as a foxglove.RawImage message (``frame_id`` camera, rgb8 rows of width * 3)."""
    ns = stamp_ns(frame.stamp)
    return {
        "timestamp": {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000},
        "frame_id": "camera",
        "width": frame.width,
        "height": frame.height,
        "encoding": "rgb8",
        "step": frame.width * 3,
        "data": base64.b64encode(frame.image).decode("ascii"),
    }


class McapSink:
    """Writes bus messages into an MCAP file; not thread-safe (the Recorder holds its lock around it)."""

    def __init__(self, stream, run_id: str, t0_ns: int, compression: CompressionType = CompressionType.LZ4):
        self.t0_ns = t0_ns
        self._writer = Writer(stream, chunk_size=CHUNK_BYTES, compression=compression)
        self._writer.start(profile="", library="capture")
        self._writer.add_metadata("capture", {"run_id": run_id, "t0_ns": str(t0_ns)})
        self._schemas: dict[str, int] = {}
        self._channels: dict[tuple[str, str], int] = {}  # (key, kind) -> channel id
        self._seq: dict[int, int] = defaultdict(int)
        self.written: dict[str, int] = defaultdict(int)  # key -> messages written on its msgpack channel

    def _schema(self, name: str, schema: dict | None) -> int:
        if name not in self._schemas:
            if schema is None:
                self._schemas[name] = 0  # schemaless (msgpack)
            else:
                data = json.dumps(schema).encode()
                self._schemas[name] = self._writer.register_schema(name, "jsonschema", data)
        return self._schemas[name]

    def _channel(self, key: str, kind: str) -> int:
        cid = self._channels.get((key, kind))
        if cid is None:
            _, service, topic = parse_key(key)
            base = f"/{service}/{topic}"
            if kind == "msgpack":
                topic_name, encoding, schema_id = base + MSGPACK_SUFFIX, "msgpack", self._schema("", None)
            elif kind == "image":
                schema_id = self._schema("foxglove.RawImage", RAW_IMAGE_SCHEMA)
                topic_name, encoding = base + IMAGE_SUFFIX, "json"
            else:
                kind_type = TOPICS[topic]
                topic_name, encoding = base, "json"
                schema_id = self._schema(f"capture.{kind_type.__name__}", json_schema(kind_type))
            cid = self._writer.register_channel(topic_name, encoding, schema_id, {"key": key})
            self._channels[(key, kind)] = cid
        return cid

    def _put(self, key: str, kind: str, log_ns: int, pub_ns: int, data: bytes) -> None:
        cid = self._channel(key, kind)
        self._seq[cid] += 1
        self._writer.add_message(cid, log_time=log_ns, data=data, publish_time=pub_ns, sequence=self._seq[cid])

    def write(self, wall_s: float, key: str, payload: bytes, msg: Message | None) -> None:
        """One bus message: its raw bytes, and when it decoded (``msg``) its JSON and, for frames, its image."""
        log_ns = self.t0_ns + round(wall_s * 1e9)
        pub_ns = stamp_ns(msg.stamp) if msg is not None else log_ns
        self._put(key, "msgpack", log_ns, pub_ns, payload)
        self.written[key] += 1
        if msg is None:
            return
        self._put(key, "json", log_ns, pub_ns, msgspec.json.encode(msg))
        if getattr(msg, "encoding", None) == "rgb8" and msg.image:
            self._put(key, "image", log_ns, pub_ns, json.dumps(raw_image(msg)).encode())

    def finish(self) -> None:
        self._writer.finish()


class Recorder:
    def __init__(self, session, run_id: str, path: Path, images: bool, on_message: Callable | None = None):
        self.path = Path(path)
        self.images = images
        self.on_message = on_message
        self._lock = threading.Lock()
        self._file = self.path.open("wb")
        self.t0 = time.monotonic()
        self._sink = McapSink(self._file, run_id, time.time_ns())
        self.failure: str | None = None  # set once the recording cannot be written (disk full, gone read-only)
        self._sub = session.declare_subscriber(run_keys(run_id), self._record)

    @property
    def written(self) -> dict[str, int]:
        """Messages recorded per bus key (completeness: equals what its publisher published)."""
        return dict(self._sink.written)

    def _record(self, sample) -> None:
        key = str(sample.key_expr)
        payload = sample.payload.to_bytes()
        wall = time.monotonic() - self.t0
        try:
            _, service, topic = parse_key(key)
        except ValueError:
            return  # liveliness and stats keys are not data
        msg = None
        if topic in TOPICS:
            with contextlib.suppress(MessageError):  # a payload that does not decode is kept raw: evidence
                msg = decode(service, topic, payload)
        if msg is not None and topic == "camera" and not self.images and msg.image:
            msg = msgspec.structs.replace(msg, image=b"")
            payload = encode(msg)
        with self._lock:
            if self._file.closed:
                return
            try:
                self._sink.write(wall, key, payload, msg)
            except OSError as exc:  # the supervisor ends the run on it (exit 1), within a poll
                self.failure = f"cannot write the recording {self.path}: {exc.strerror or exc}"
                self._close_quietly(finish=False)
        if self.on_message is not None:
            self.on_message(wall, service, topic, payload)

    def close(self) -> None:
        self._sub.undeclare()
        with self._lock:
            self._close_quietly()

    def _close_quietly(self, finish: bool = True) -> None:
        try:
            if finish and not self._file.closed:
                self._sink.finish()  # the summary: indexes and statistics
            self._file.close()
        except OSError as exc:  # the last chunk could not be flushed
            self.failure = self.failure or f"cannot write the recording {self.path}: {exc.strerror or exc}"
            self._file.close()


def read_recording(path: Path) -> Iterator[tuple[float, str, bytes]]:
    """``(wall_s, key, payload)`` of every msgpack channel message in file order; a truncated or corrupt tail
    (a run killed mid-write) ends the stream."""
    channels: dict[int, str] = {}
    t0_ns: int | None = None
    try:
        with Path(path).open("rb") as f:
            for record in StreamReader(f).records:
                if isinstance(record, Metadata) and record.name == "capture":
                    t0_ns = int(record.metadata.get("t0_ns", 0))
                elif isinstance(record, Channel) and record.message_encoding == "msgpack":
                    channels[record.id] = record.metadata.get("key", "")
                elif isinstance(record, McapMessage) and record.channel_id in channels:
                    t0_ns = record.log_time if t0_ns is None else t0_ns
                    yield (record.log_time - t0_ns) / 1e9, channels[record.channel_id], record.data
    except Exception:  # a cut or corruption (the reader raises several kinds) ends the recording
        return


class Recording:
    """A decoded recording: messages per topic in arrival order, with their arrival wall times."""

    def __init__(
        self,
        path: Path,
        skip: tuple[str, ...] = (),
        keep_images: bool = False,
        publishers: dict[str, str] | None = None,
    ):
        """``publishers``: topic -> the service that publishes it (the graph's); None accepts any service."""
        self.by_topic: dict[str, list[Message]] = defaultdict(list)
        self.walls: dict[str, list[float]] = defaultdict(list)
        self.undecodable = 0  # records or payloads that do not decode
        self.foreign = 0  # well-formed messages on a topic from a service that does not publish it
        for wall, key, payload in read_recording(path):
            try:
                _, service, topic = parse_key(key)
            except ValueError:
                self.undecodable += 1
                continue
            if topic in skip:
                continue
            if publishers is not None and publishers.get(topic) != service:
                self.foreign += 1
                continue
            try:
                msg = decode(service, topic, payload)
            except MessageError:
                self.undecodable += 1
                continue
            if topic == "camera" and not keep_images and msg.image:
                msg = msgspec.structs.replace(msg, image=b"")  # evaluation needs the frame's facts, not pixels
            self.by_topic[topic].append(msg)
            self.walls[topic].append(wall)

    def __getitem__(self, topic: str) -> list[Message]:
        return self.by_topic.get(topic, [])
