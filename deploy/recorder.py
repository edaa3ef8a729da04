"""The recording of a run: every message of the run, with the wall time it reached the launcher, as MCAP.

File (``recording.mcap``, one source of truth: the report reads it back). The channels are deploy/channels.py's
(the live view serves the same): per bus key ``capture/<run>/<service>/<topic>`` its raw MessagePack channel
``/<service>/<topic>/msgpack`` (exact: replay and the report read these), its JSON channel ``/<service>/<topic>``
(schema generated from the msgspec type, so Foxglove decodes it), rendered frames as ``foxglove.RawImage``; and
the 3D scene (``/tf``, ``/scene/robot``, ``/scene/object``, ``/scene/estimate``, ``/scene/plan``).

Log time is the wall time of arrival (ns since the epoch), publish time the message's sim ``stamp`` in ns. The
sequence number on a key's channels is its publisher's (``Message.seq``, its count on that topic from 1), so a
message lost on the way shows as a gap (``sequence_gaps``, the report's ``messages.recording_gaps``); on the
scene's channels it counts per channel from 1. Metadata ``capture`` holds the run id and the wall origin ``t0_ns``.
Camera images are the bulk of the traffic; unless images are asked for, camera frames are recorded with their
``image`` emptied (everything else about the frame is kept).

Everything that reached the run's keys is recorded, strangers' messages included: they are evidence (a payload
that does not decode goes on its msgpack channel only; only the graph's publishers move the scene). Reading it
back, :class:`Recording` keeps only messages that decode and come from the topic's publisher in the graph; the
rest is counted (``undecodable``, ``foreign``), never raised, so no payload can cost a run its report. A run
killed mid-write leaves a file without its summary; :func:`read_recording` reads it linearly and stops at the cut.
"""

from __future__ import annotations

import contextlib
import logging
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

from .channels import Channels, ChannelSpec

RECORDING = "recording.mcap"
log = logging.getLogger("capture.recorder")

CHUNK_BYTES = 256 * 1024  # what a killed run can lose at most; a disk-full error shows within a chunk


class McapSink:
    """Writes bus messages, as their channels' messages, into an MCAP file; not thread-safe (the Recorder holds
    its lock around it). ``live``: also handed every channel message (the live view)."""

    def __init__(self, stream, run_id: str, t0_ns: int, compression: CompressionType = CompressionType.LZ4,
                 channels: Channels | None = None, live=None):  # fmt: skip
        self.t0_ns = t0_ns
        self.channels = channels or Channels()
        self.live = live
        self._writer = Writer(stream, chunk_size=CHUNK_BYTES, compression=compression)
        self._writer.start(profile="", library="capture")
        self._writer.add_metadata("capture", {"run_id": run_id, "t0_ns": str(t0_ns)})
        self._schemas: dict[str, int] = {"": 0}  # name -> id; 0: schemaless (msgpack)
        self._ids: dict[str, int] = {}  # channel topic -> id
        self._seq: dict[int, int] = defaultdict(int)
        self.written: dict[str, int] = defaultdict(int)  # key -> messages written on its msgpack channel

    def _channel(self, spec: ChannelSpec) -> int:
        cid = self._ids.get(spec.topic)
        if cid is None:
            if spec.schema_name not in self._schemas:
                self._schemas[spec.schema_name] = self._writer.register_schema(
                    spec.schema_name, "jsonschema", spec.schema
                )
            schema_id = self._schemas[spec.schema_name]
            cid = self._writer.register_channel(spec.topic, spec.encoding, schema_id, dict(spec.metadata))
            self._ids[spec.topic] = cid
        return cid

    def write(self, wall_s: float, key: str, payload: bytes, msg: Message | None) -> None:
        """One bus message: its raw bytes, and when it decoded (``msg``) its JSON, image and scene."""
        log_ns = self.t0_ns + round(wall_s * 1e9)
        for spec, pub_ns, data in self.channels.messages(key, payload, msg, log_ns):
            cid = self._channel(spec)
            self._seq[cid] += 1
            # a key's own channels carry its publisher's number (when stamped); the scene's, drawn from several
            # keys, their own count
            own = msg is not None and msg.seq > 0 and ("key", key) in spec.metadata
            seq = msg.seq if own else self._seq[cid]
            self._writer.add_message(cid, log_time=log_ns, data=data, publish_time=pub_ns, sequence=seq)
            if self.live is not None:
                self._show(spec, log_ns, data)
        self.written[key] += 1

    def _show(self, spec: ChannelSpec, log_ns: int, data: bytes) -> None:
        try:
            self.live.put(spec, log_ns, data)
        except Exception as exc:  # a viewer must never cost the run its recording
            log.warning("live view stopped: %s", exc)
            self.live = None

    def finish(self) -> None:
        self._writer.finish()


class Recorder:
    def __init__(self, session, run_id: str, path: Path, images: bool, on_message: Callable | None = None,
                 channels: Channels | None = None, live=None):  # fmt: skip
        """``channels``: the channel maker (the run's geometry and publishers); ``live``: a LiveView to feed."""
        self.path = Path(path)
        self.images = images
        self.on_message = on_message
        self._lock = threading.Lock()
        self._file = self.path.open("wb")
        self.t0 = time.monotonic()
        self._sink = McapSink(self._file, run_id, time.time_ns(), channels=channels, live=live)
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


def sequence_gaps(seqs: list[int]) -> int:
    """Messages missing from one publisher's topic, by their sequence numbers in arrival order (zenoh keeps a
    publisher's order).

    A publisher counts from 1; a restarted one counts from 1 again, which starts a new run. Missing = what each
    run skipped from 1 to its highest number (a repeat or an unstamped 0 is not counted).
    """
    missing, run = 0, set()
    for seq in seqs:
        if seq <= 0:
            continue
        if seq == 1 and run:  # a restart: the publisher counts again
            missing += max(run) - len(run)
            run = set()
        run.add(seq)
    if run:
        missing += max(run) - len(run)
    return missing
