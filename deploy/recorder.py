"""The recording of a run: every message of the run, with the wall time it reached the launcher.

File format (``recording.msgpack``): a stream of MessagePack arrays ``[wall_s, key, payload]`` where ``payload``
is the message exactly as it travelled. Camera images are the bulk of the traffic; unless images are asked for,
camera frames are recorded with their ``image`` emptied (everything else about the frame is kept).

Everything that reached the run's keys is recorded, strangers' messages included: they are evidence. Reading it
back, :class:`Recording` keeps only messages that decode and come from the topic's publisher in the graph; the
rest is counted (``undecodable``, ``foreign``), never raised, so no payload can cost a run its report.
"""

from __future__ import annotations

import threading
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from pathlib import Path

import msgpack
import msgspec

from messages import Message, MessageError, decode, encode, parse_key, run_keys


class Recorder:
    def __init__(self, session, run_id: str, path: Path, images: bool, on_message: Callable | None = None):
        self.path = Path(path)
        self.images = images
        self.on_message = on_message
        self._lock = threading.Lock()
        self._file = self.path.open("wb")
        self._packer = msgpack.Packer()
        self.t0 = time.monotonic()
        self.failure: str | None = None  # set once the recording cannot be written (disk full, gone read-only)
        self._sub = session.declare_subscriber(run_keys(run_id), self._record)

    def _record(self, sample) -> None:
        key = str(sample.key_expr)
        payload = sample.payload.to_bytes()
        wall = time.monotonic() - self.t0
        try:
            _, service, topic = parse_key(key)
        except ValueError:
            return  # liveliness and stats keys are not data
        if topic == "camera" and not self.images:
            payload = _strip_image(service, payload)
        with self._lock:
            if self._file.closed:
                return
            try:
                self._file.write(self._packer.pack([wall, key, payload]))
            except OSError as exc:  # the supervisor ends the run on it (exit 1), within a poll
                self.failure = f"cannot write the recording {self.path}: {exc.strerror or exc}"
                self._close_quietly()
        if self.on_message is not None:
            self.on_message(wall, service, topic, payload)

    def close(self) -> None:
        self._sub.undeclare()
        with self._lock:
            self._close_quietly()

    def _close_quietly(self) -> None:
        try:
            self._file.close()
        except OSError as exc:  # the last buffer could not be flushed
            self.failure = self.failure or f"cannot write the recording {self.path}: {exc.strerror or exc}"


def _strip_image(service: str, payload: bytes) -> bytes:
    try:
        frame = decode(service, "camera", payload)
    except MessageError:
        return payload  # keep a malformed frame as it came: it is evidence
    return encode(msgspec.structs.replace(frame, image=b""))


def read_recording(path: Path) -> Iterator[tuple[float, str, bytes]]:
    with Path(path).open("rb") as f:
        yield from msgpack.Unpacker(f, raw=False)


def _records(path: Path) -> Iterator:
    """The recording's records; a truncated or corrupt tail (a run killed mid-write) ends the stream."""
    try:
        yield from read_recording(path)
    except (ValueError, msgpack.UnpackException, OSError):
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
        for record in _records(path):
            try:
                wall, key, payload = record
                _, service, topic = parse_key(key)
                wall = float(wall)
            except (TypeError, ValueError):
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
