"""Opening a zenoh session from typed settings.

Multicast scouting is off unless asked for (docs/architecture.md, "Dataflow"): on a single host the launcher's
router is the rendezvous and every service connects to it; across hosts the endpoints are given as flags.
"""

from __future__ import annotations

import json
import socket
from dataclasses import dataclass
from typing import Literal

import zenoh

Mode = Literal["peer", "client", "router"]


@dataclass(frozen=True)
class ZenohSettings:
    mode: Mode = "peer"
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    multicast: bool = False

    def __post_init__(self):
        if self.mode not in ("peer", "client", "router"):
            raise ValueError(f"zenoh mode must be peer, client or router, got {self.mode!r}")
        for ep in (*self.connect, *self.listen):
            if "/" not in ep:
                raise ValueError(f"zenoh endpoint {ep!r} must look like tcp/127.0.0.1:7447")
        if self.mode == "client" and not self.connect and not self.multicast:
            raise ValueError("a zenoh client needs --connect (or multicast scouting) to find a router")

    def config(self) -> zenoh.Config:
        cfg = zenoh.Config()
        cfg.insert_json5("mode", json.dumps(self.mode))
        cfg.insert_json5("scouting/multicast/enabled", json.dumps(self.multicast))
        if self.connect:
            cfg.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
        if self.listen:
            cfg.insert_json5("listen/endpoints", json.dumps(list(self.listen)))
        elif self.mode == "peer":
            # A peer listens by default on every interface; keep it on loopback unless told otherwise.
            cfg.insert_json5("listen/endpoints", json.dumps(["tcp/127.0.0.1:0"]))
        return cfg


def open_session(settings: ZenohSettings) -> zenoh.Session:
    return zenoh.open(settings.config())


def free_tcp_port(host: str = "127.0.0.1") -> int:
    """A port free right now on ``host`` (the router binds it a moment later)."""
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]
