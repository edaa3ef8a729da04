"""`capture run --foxglove [PORT]`: the run's channels served live over the Foxglove WebSocket protocol.

foxglove-sdk's server (subprotocol ``foxglove.sdk.v1``) in its own logging context, so nothing else in the
process reaches it. The recorder hands it every channel message it writes (deploy/channels.py makes both), so
the live view shows exactly the recording's channels, advertised as they first appear; the server sends a
channel's messages only to clients subscribed to it, so an idle viewer costs nearly nothing. Open it in Foxglove
with *Open connection* -> ``ws://127.0.0.1:PORT``. Bound to 127.0.0.1 unless ``--foxglove-host`` says otherwise.
"""

from __future__ import annotations

import foxglove
from foxglove import Channel, Context, Schema

from .channels import ChannelSpec


class LiveViewError(RuntimeError):
    """The server could not start (the port is taken, the address is not this host's)."""


class LiveView:
    def __init__(self, host: str, port: int, name: str = "capture"):
        """Start the server on ``host:port`` (port 0: any free port, see :attr:`port`)."""
        self._context = Context()
        try:
            self._server = foxglove.start_server(name=name, host=host, port=port, context=self._context)
        except Exception as exc:  # the sdk raises its own error type for a bind failure
            raise LiveViewError(f"--foxglove: cannot serve on {host}:{port}: {exc}") from exc
        self.host = host
        self._channels: dict[str, Channel] = {}

    @property
    def port(self) -> int:
        return self._server.port

    def advertise(self, specs: list[ChannelSpec]) -> None:
        """Advertise channels before their first message: a client connecting while channels appear can miss
        one (the sdk then refuses its subscription), so a run advertises all it will fill at its start."""
        for spec in specs:
            self._channel(spec)

    def put(self, spec: ChannelSpec, log_ns: int, data: bytes) -> None:
        """One channel message (a channel not advertised yet is advertised with it)."""
        self._channel(spec).log(data, log_time=log_ns)

    def _channel(self, spec: ChannelSpec) -> Channel:
        channel = self._channels.get(spec.topic)
        if channel is None:
            schema = Schema(name=spec.schema_name, encoding="jsonschema" if spec.schema else "", data=spec.schema)
            channel = Channel(
                spec.topic,
                schema=schema,
                message_encoding=spec.encoding,
                context=self._context,
                metadata=dict(spec.metadata),
            )
            self._channels[spec.topic] = channel
        return channel

    def close(self) -> None:
        for channel in self._channels.values():
            channel.close()
        self._server.stop()
