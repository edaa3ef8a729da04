"""MessagePack codec for the typed messages.

``encode`` writes a struct as a MessagePack map; ``decode`` validates against the topic's type (types.py range-checks
every field) and raises one :class:`MessageError` that names the topic, the sender (when the payload says it) and
the bad field. It raises nothing else, whatever the bytes: a receiver catches MessageError and runs on. A message's
``source`` must be the service its key names, so the sender a receiver counts and the recording keeps is the key's
(which secured mode authenticates: docs/architecture.md, "Secured mode").
"""

from __future__ import annotations

import re

import msgspec

from .keys import message_type
from .types import Message

_encoder = msgspec.msgpack.Encoder()
_decoders: dict[str, msgspec.msgpack.Decoder] = {}
_any = msgspec.msgpack.Decoder()
_AT = re.compile(r"\s*-\s*at\s*`([^`]*)`\s*$")


class MessageError(ValueError):
    """A payload that does not decode or validate as its topic's message type."""

    def __init__(self, topic: str, reason: str, field: str = "$", source: str = "?"):
        self.topic, self.reason, self.field, self.source = topic, reason, field, source
        super().__init__(f"bad message on {topic} from {source}: {reason} (field {field})")


def encode(msg: Message) -> bytes:
    return _encoder.encode(msg)


def decode(service: str, topic: str, data: bytes) -> Message:
    """Decode the payload of ``<service>/<topic>``; MessageError on any problem."""
    dec = _decoders.get(topic)
    if dec is None:
        try:
            kind = message_type(topic)
        except ValueError as exc:
            raise MessageError(f"{service}/{topic}", str(exc), "$", _sender(data)) from None
        dec = _decoders[topic] = msgspec.msgpack.Decoder(kind)
    try:
        msg = dec.decode(data)
    except Exception as exc:  # DecodeError, ValidationError and whatever a hostile payload finds besides
        reason, field = _split(str(exc))
        raise MessageError(f"{service}/{topic}", reason, field, _sender(data)) from None
    if msg.source != service:
        raise MessageError(
            f"{service}/{topic}", f"source {msg.source!r} is not the key's service", "$.source", msg.source
        )
    return msg


def _split(text: str) -> tuple[str, str]:
    m = _AT.search(text)
    if not m:
        return text, "$"
    return text[: m.start()], m.group(1)


def _sender(data: bytes) -> str:
    """Best effort: the ``source`` field of an undecodable payload, for the log line."""
    try:
        obj = _any.decode(data)
    except Exception:
        return "?"
    src = obj.get("source") if isinstance(obj, dict) else None
    return src[:64] if isinstance(src, str) else "?"  # a name, not a flood for the log
