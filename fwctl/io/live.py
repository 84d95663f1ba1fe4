"""Live view: stream an artifact as it is written to the Foxglove app over its WebSocket protocol
(``foxglove.websocket.v1``), with the official ``foxglove-sdk`` (``pip install 'fwctl[live]'``).

:class:`FoxgloveLive` runs the SDK's WebSocket server; :class:`TeeWriter` stands in for the MCAP
writer of an :class:`fwctl.io.mcap.ArtifactWriter` and sends every schema, channel and message to
the server as well as to the file, so the live view carries exactly the topics, schemas and
messages of the file (log time = flight time). Open Foxglove, "Open connection", and give
``ws://localhost:<port>``.
"""

from __future__ import annotations

from typing import Any

from fwctl.errors import ConfigError

DEFAULT_LIVE_PORT = 8765  # the Foxglove app's default WebSocket port


class FoxgloveLive:
    """The Foxglove WebSocket server of a live view on ``host``:``port`` (0: any free port;
    :attr:`port` is the one bound)."""

    def __init__(self, port: int = DEFAULT_LIVE_PORT, host: str = "127.0.0.1"):
        try:
            import foxglove
        except ImportError:
            raise ConfigError("--live needs the foxglove-sdk package (pip install 'fwctl[live]')") from None
        self._fox = foxglove
        try:
            self.server = foxglove.start_server(name="fwctl", host=host, port=int(port))
        except Exception as exc:  # the SDK raises its own error types for a port in use
            raise ConfigError(f"cannot start the live view on {host}:{port} ({exc})") from None
        self._schemas: dict[int, tuple[str, str, bytes]] = {}
        self._channels: dict[int, Any] = {}

    @property
    def port(self) -> int:
        return int(self.server.port)

    def register_schema(self, schema_id: int, name: str, encoding: str, data: bytes) -> None:
        self._schemas[schema_id] = (name, encoding, bytes(data))

    def register_channel(self, channel_id: int, topic: str, message_encoding: str, schema_id: int) -> None:
        name, encoding, data = self._schemas[schema_id]
        schema = self._fox.Schema(name=name, encoding=encoding, data=data)
        self._channels[channel_id] = self._fox.Channel(topic, message_encoding=message_encoding, schema=schema)

    def log(self, channel_id: int, log_time_ns: int, data: bytes) -> None:
        channel = self._channels.get(channel_id)
        if channel is not None:
            channel.log(bytes(data), log_time=int(log_time_ns))

    def close(self) -> None:
        """Stop the server (idempotent)."""
        if self.server is not None:
            for channel in self._channels.values():
                channel.close()
            self.server.stop()
            self.server = None


class TeeWriter:
    """An ``mcap.writer.Writer`` whose schemas, channels and messages also go to a live view."""

    def __init__(self, writer: Any, live: FoxgloveLive):
        self._writer = writer
        self._live = live

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema_id = self._writer.register_schema(name, encoding, data)
        self._live.register_schema(schema_id, name, encoding, data)
        return schema_id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int, metadata=None) -> int:
        channel_id = self._writer.register_channel(topic, message_encoding, schema_id, metadata or {})
        self._live.register_channel(channel_id, topic, message_encoding, schema_id)
        return channel_id

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0) -> None:
        self._writer.add_message(channel_id, log_time, data, publish_time, sequence)
        self._live.log(channel_id, log_time, data)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._writer, name)
