"""The recording of a run: every message of the run, with the wall time it reached the launcher.

File format (``recording.msgpack``): a stream of MessagePack arrays ``[wall_s, key, payload]`` where ``payload``
is the message exactly as it travelled. Camera images are the bulk of the traffic; unless images are asked for,
camera frames are recorded with their ``image`` emptied (everything else about the frame is kept).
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
            self._file.write(self._packer.pack([wall, key, payload]))
        if self.on_message is not None:
            self.on_message(wall, service, topic, payload)

    def close(self) -> None:
        self._sub.undeclare()
        with self._lock:
            self._file.close()


def _strip_image(service: str, payload: bytes) -> bytes:
    try:
        frame = decode(service, "camera", payload)
    except MessageError:
        return payload  # keep a malformed frame as it came: it is evidence
    return encode(msgspec.structs.replace(frame, image=b""))


def read_recording(path: Path) -> Iterator[tuple[float, str, bytes]]:
    with Path(path).open("rb") as f:
        yield from msgpack.Unpacker(f, raw=False)


class Recording:
    """A decoded recording: messages per topic in arrival order, with their arrival wall times."""

    def __init__(self, path: Path, skip: tuple[str, ...] = (), keep_images: bool = False):
        self.by_topic: dict[str, list[Message]] = defaultdict(list)
        self.walls: dict[str, list[float]] = defaultdict(list)
        self.undecodable = 0
        for wall, key, payload in read_recording(path):
            _, service, topic = parse_key(key)
            if topic in skip:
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
