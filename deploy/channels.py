"""The channels a run is shown on, one list for the recording (deploy/recorder.py) and the live view
(deploy/live_view.py): each bus message in, its channel messages out.

Per bus key ``capture/<run>/<service>/<topic>`` (metadata ``key``):

- ``/<service>/<topic>/msgpack``: message encoding ``msgpack``, no schema, the payload exactly as it travelled;
- ``/<service>/<topic>``: ``json`` with a ``jsonschema`` generated from the topic's msgspec type (bytes are
  base64 strings, ``contentEncoding: base64``), when the payload decodes;
- ``/<service>/camera/image``: rendered frames' pixels as ``foxglove.RawImage`` (rgb8, ``frame_id`` camera).

And the 3D scene drawn from them (deploy/scene.py, ``SCENE_CHANNELS``; metadata ``from``: the bus topics):
``/tf`` (``foxglove.FrameTransforms``: world -> base -> camera), ``/scene/robot``, ``/scene/object``,
``/scene/estimate``, ``/scene/plan`` (``foxglove.SceneUpdate``).

Publish time is the message's sim ``stamp`` in ns (the arrival time for a payload that does not decode).
"""

from __future__ import annotations

import base64
import json
import logging
from dataclasses import dataclass

import msgspec

from messages import TOPICS, Message, parse_key, topic_key
from services.common.geometry import RobotGeometry

from .foxglove_schemas import SCHEMAS
from .scene import SCENE_CHANNELS, Scene, time_of

log = logging.getLogger("capture.channels")

MSGPACK_SUFFIX = "/msgpack"
IMAGE_SUFFIX = "/image"
RAW_IMAGE = "foxglove.RawImage"


@dataclass(frozen=True)
class ChannelSpec:
    """One channel: topic, message encoding, schema (name and JSON text; both empty: schemaless), metadata."""

    topic: str
    encoding: str
    schema_name: str
    schema: bytes
    metadata: tuple[tuple[str, str], ...]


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
    return {
        "timestamp": time_of(frame.stamp),
        "frame_id": "camera",
        "width": frame.width,
        "height": frame.height,
        "encoding": "rgb8",
        "step": frame.width * 3,
        "data": base64.b64encode(frame.image).decode("ascii"),
    }


def _schema_text(schema: dict) -> bytes:
    return json.dumps(schema).encode()


class Channels:
    """Bus messages -> ``(spec, publish_ns, data)`` channel messages. Not thread-safe (the scene remembers the
    latest robot state; the recorder calls it under its lock). Scene channels appear with their first message."""

    def __init__(self, geometry: RobotGeometry | None = None, publishers: dict[str, str] | None = None):
        """``publishers``: topic -> its service (the graph's): only they move the scene (None: any service)."""
        self.scene = Scene(geometry or RobotGeometry())
        self.publishers = publishers
        self.undrawn = 0  # messages the scene could not draw
        self._specs: dict[tuple[str, str], ChannelSpec] = {}

    def spec(self, key: str, kind: str) -> ChannelSpec:
        """The channel of bus ``key`` for ``kind`` msgpack | json | image."""
        found = self._specs.get((key, kind))
        if found is None:
            _, service, topic = parse_key(key)
            base, meta = f"/{service}/{topic}", (("key", key),)
            if kind == "msgpack":
                found = ChannelSpec(base + MSGPACK_SUFFIX, "msgpack", "", b"", meta)
            elif kind == "image":
                found = ChannelSpec(base + IMAGE_SUFFIX, "json", RAW_IMAGE, _schema_text(SCHEMAS[RAW_IMAGE]), meta)
            else:
                kind_type = TOPICS[topic]
                name = f"capture.{kind_type.__name__}"
                found = ChannelSpec(base, "json", name, _schema_text(json_schema(kind_type)), meta)
            self._specs[key, kind] = found
        return found

    def scene_spec(self, channel: str) -> ChannelSpec:
        found = self._specs.get((channel, "scene"))
        if found is None:
            name, topics = SCENE_CHANNELS[channel]
            found = ChannelSpec(channel, "json", name, _schema_text(SCHEMAS[name]), (("from", ",".join(topics)),))
            self._specs[channel, "scene"] = found
        return found

    def expected(self, run_id: str, images: bool) -> list[ChannelSpec]:
        """Every channel a run of the graph's publishers fills (the image channel with ``images``), so a live
        view can advertise them all before the first message."""
        if self.publishers is None:
            raise ValueError("the expected channels need the graph's publishers")
        keys = {topic: topic_key(run_id, service, topic) for topic, service in self.publishers.items()}
        specs = [self.spec(key, kind) for key in keys.values() for kind in ("msgpack", "json")]
        if images and "camera" in keys:
            specs.append(self.spec(keys["camera"], "image"))
        return specs + [self.scene_spec(channel) for channel in SCENE_CHANNELS]

    def messages(self, key: str, payload: bytes, msg: Message | None, log_ns: int):
        """The channel messages of one bus message: its raw bytes first, then (decoded) its JSON, its image,
        and the scene it moves. ``log_ns`` is the publish time of a payload that does not decode."""
        pub_ns = stamp_ns(msg.stamp) if msg is not None else log_ns
        out = [(self.spec(key, "msgpack"), pub_ns, payload)]
        if msg is None:
            return out
        out.append((self.spec(key, "json"), pub_ns, msgspec.json.encode(msg)))
        if getattr(msg, "encoding", None) == "rgb8" and msg.image:
            out.append((self.spec(key, "image"), pub_ns, msgspec.json.encode(raw_image(msg))))
        _, service, topic = parse_key(key)
        if self.publishers is None or self.publishers.get(topic) == service:  # a stranger's message is evidence
            out += [
                (self.scene_spec(channel), pub_ns, msgspec.json.encode(body))
                for channel, body in self._draw(topic, msg)
            ]
        return out

    def _draw(self, topic: str, msg: Message) -> list[tuple[str, dict]]:
        """The scene's messages; a message the scene cannot draw is still recorded (counted, logged once)."""
        try:
            return self.scene.update(topic, msg)
        except Exception as exc:
            if not self.undrawn:
                log.warning(
                    "the scene cannot draw a %s message (%s: %s); it is recorded", topic, type(exc).__name__, exc
                )
            self.undrawn += 1
            return []
