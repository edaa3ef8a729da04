"""Opening a zenoh session from typed settings.

Multicast scouting is off unless asked for (docs/architecture.md, "Dataflow"): on a single host the launcher's
router is the rendezvous and every service connects to it; across hosts the endpoints are given as flags.

Secured mode (deploy/security.py) adds mutual TLS: ``tls`` names the run CA and this session's certificate and
key, and ``enable_mtls`` is set on both sides (a client without it would not present its certificate). The
router alone also carries the run's ``access_control`` block.
"""

from __future__ import annotations

import json
import socket
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import zenoh

Mode = Literal["peer", "client", "router"]


@dataclass(frozen=True)
class TlsFiles:
    """PEM files: the run CA, this session's certificate and its private key."""

    ca: str
    cert: str
    key: str

    def config(self, mode: str) -> dict:
        """zenoh's ``transport/link/tls``: a router presents its certificate when listening, a client when
        connecting, a peer both."""
        sides = {"router": ("listen",), "client": ("connect",), "peer": ("listen", "connect")}[mode]
        tls = {"root_ca_certificate": self.ca, "enable_mtls": True, "verify_name_on_connect": True}
        for side in sides:
            tls |= {f"{side}_certificate": self.cert, f"{side}_private_key": self.key}
        return tls


@dataclass(frozen=True)
class ZenohSettings:
    mode: Mode = "peer"
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    multicast: bool = False
    tls: TlsFiles | None = None
    access_control: str = ""  # JSON of zenoh's access_control block (the secured router only)

    def __post_init__(self):
        if self.mode not in ("peer", "client", "router"):
            raise ValueError(f"zenoh mode must be peer, client or router, got {self.mode!r}")
        for ep in (*self.connect, *self.listen):
            if "/" not in ep:
                raise ValueError(f"zenoh endpoint {ep!r} must look like tcp/127.0.0.1:7447")
        if self.mode == "client" and not self.connect and not self.multicast:
            raise ValueError("a zenoh client needs --connect (or multicast scouting) to find a router")
        if self.tls is not None:
            for what, path in (("CA", self.tls.ca), ("certificate", self.tls.cert), ("key", self.tls.key)):
                if not Path(path).is_file():
                    raise ValueError(f"TLS {what} {path!r} is not a readable file")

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
            cfg.insert_json5("listen/endpoints", json.dumps(["tls/127.0.0.1:0" if self.tls else "tcp/127.0.0.1:0"]))
        if self.tls is not None:
            cfg.insert_json5("transport/link/tls", json.dumps(self.tls.config(self.mode)))
        if self.access_control:
            cfg.insert_json5("access_control", self.access_control)
        return cfg


def open_session(settings: ZenohSettings) -> zenoh.Session:
    return zenoh.open(settings.config())


def free_tcp_port(host: str = "127.0.0.1") -> int:
    """A port free right now on ``host`` (the router binds it a moment later)."""
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]
