"""`capture echo KEY`: decode and print live messages of any run (one line each, images summarised)."""

from __future__ import annotations

import queue
import signal

import msgspec

from messages import MessageError, decode, parse_key
from services.runtime.session import ZenohSettings, open_session


def format_message(key: str, payload: bytes) -> str:
    try:
        _, service, topic = parse_key(key)
        msg = decode(service, topic, payload)
    except (ValueError, MessageError) as exc:
        return f"{key}: undecodable: {exc}"
    data = msgspec.to_builtins(msg)
    if isinstance(data.get("image"), str | bytes) and data["image"]:
        data["image"] = f"<{len(msg.image)} bytes>"
    return f"{key} {msgspec.json.encode(data).decode()}"


def echo(key: str, settings: ZenohSettings, count: int = 0) -> int:
    lines: queue.SimpleQueue = queue.SimpleQueue()
    stop = {"flag": False}
    signal.signal(signal.SIGINT, lambda *_: stop.update(flag=True))
    session = open_session(settings)
    try:
        sub = session.declare_subscriber(key, lambda s: lines.put((str(s.key_expr), s.payload.to_bytes())))
        seen = 0
        while not stop["flag"] and (count == 0 or seen < count):
            try:
                k, payload = lines.get(timeout=0.2)
            except queue.Empty:
                continue
            print(format_message(k, payload), flush=True)
            seen += 1
        sub.undeclare()
    finally:
        session.close()
    return 0
