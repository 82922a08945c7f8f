"""The live view's Foxglove side, without ROS: serialized CDR messages to a WebSocket server.

`LiveView` owns a foxglove-sdk WebSocket server (its own ``foxglove.Context``, so two views in
one process never share channels) and one channel per ROS topic: message encoding ``cdr``,
schema encoding ``ros2msg``, schema name ``pkg/msg/Type`` and the schema text the bags embed
(`lf_sim.bag.msgdefs.MessageDefinitions`), so Foxglove decodes the live messages as it decodes
a recorded bag. The messages are the bytes rclpy received (never deserialized).

Latched topics (transient-local publishers, e.g. ``/sim/status`` and ``/world/markers``): the
last messages of each are kept, and a client that subscribes to such a channel gets them again
(`LiveView.replay_latched`), as a late ROS subscriber would. The server broadcasts them to every
client subscribed to the channel at that moment (the SDK logs to the server, not to one client),
so an earlier client sees a latched message twice; both copies are the same message.

The node around it is `lf_sim.nodes.foxglove_bridge`.
"""

from __future__ import annotations

import collections
import ipaddress
import threading
from typing import Any, Deque

from lf_nav.errors import InputError

__all__ = ["DEFAULT_HOST", "DEFAULT_PORT", "LATCHED_DEPTH", "LiveView", "is_loopback",
           "parse_port"]

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
#: Messages kept per latched topic for clients that subscribe later.
LATCHED_DEPTH = 10


def parse_port(text: str) -> int:
    """``--port`` as an integer in [0, 65535] (0: a free port, chosen by the system).

    Raises
    ------
    InputError
        Naming the flag, the rule and the value.
    """
    try:
        port = int(text)
    except (TypeError, ValueError):
        port = -1
    if not 0 <= port <= 65535:
        raise InputError(f"--port must be an integer in [0, 65535] (0: any free port), got "
                         f"{text!r}")
    return port


def is_loopback(host: str) -> bool:
    """True when ``host`` is ``localhost`` or an address of the loopback range."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class LiveView:
    """A Foxglove WebSocket server with one ``cdr`` / ``ros2msg`` channel per topic.

    Parameters
    ----------
    host : str
        Address to listen on (default loopback only).
    port : int
        TCP port; 0 picks a free one (`port` tells which).
    name : str
        Server name shown by Foxglove.

    Raises
    ------
    InputError
        The server cannot listen on ``host:port`` (unknown host, port in use, no permission).
    """

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, *,
                 name: str = "lf") -> None:
        import foxglove
        from foxglove.websocket import Capability, ServerListener

        view = self

        class _Listener(ServerListener):
            def on_subscribe(self, client: Any, channel: Any) -> None:
                view._subscribed(channel.id)

        self.context = foxglove.Context()
        self.channels: dict[str, Any] = {}
        self._latched: dict[str, Deque[tuple[bytes, int]]] = {}
        self._by_id: dict[int, str] = {}
        self._pending: set[int] = set()
        self._lock = threading.Lock()
        try:
            self.server = foxglove.start_server(
                name=name, host=host, port=port, context=self.context,
                server_listener=_Listener(), capabilities=[Capability.Time])
        except RuntimeError as e:
            raise InputError(f"--host {host} --port {port}: cannot listen there "
                             f"({str(e).removeprefix('FoxgloveError: ')})") from None
        self.host = host

    @property
    def port(self) -> int:
        """The TCP port the server listens on."""
        return int(self.server.port)

    @property
    def url(self) -> str:
        """``ws://HOST:PORT``, what Foxglove's "Foxglove WebSocket" connection asks for."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    def add_channel(self, topic: str, msgtype: str, msgdef: str, *,
                    latched: bool = False) -> None:
        """Advertise ``topic`` with the ``ros2msg`` schema ``msgdef`` of type ``msgtype``.

        ``latched``: keep its last `LATCHED_DEPTH` messages for clients that subscribe later.
        Adding a topic twice is a no-op.
        """
        from foxglove import Channel, Schema
        if topic in self.channels:
            return
        schema = Schema(name=msgtype, encoding="ros2msg", data=msgdef.encode("utf-8"))
        channel = Channel(topic, schema=schema, message_encoding="cdr", context=self.context)
        with self._lock:
            self.channels[topic] = channel
            self._by_id[channel.id()] = topic
            if latched:
                self._latched[topic] = collections.deque(maxlen=LATCHED_DEPTH)

    def log(self, topic: str, data: bytes, log_time_ns: int) -> None:
        """Send one serialized message to the clients subscribed to ``topic``.

        Parameters
        ----------
        topic : str
            A topic added with `add_channel`.
        data : bytes
            The CDR-serialized message, as received.
        log_time_ns : int
            Foxglove's log time of the message [ns] (the bridge gives its ROS time at receive).
        """
        data = bytes(data)
        kept = self._latched.get(topic)
        if kept is not None:
            with self._lock:
                kept.append((data, log_time_ns))
        self.channels[topic].log(data, log_time=max(0, int(log_time_ns)))

    def has_subscribers(self, topic: str) -> bool:
        """True when a client is subscribed to ``topic`` (False for a topic not added yet)."""
        channel = self.channels.get(topic)
        return channel is not None and channel.has_sinks()

    def _subscribed(self, channel_id: int) -> None:
        """A client subscribed (called from the server's thread): replay latched messages."""
        with self._lock:
            if self._by_id.get(channel_id) in self._latched:
                self._pending.add(channel_id)

    def replay_latched(self) -> int:
        """Send the kept messages of the latched channels subscribed to since the last call.

        Called periodically from the node's thread, not from the server's callback, so that the
        new subscription is in place when the messages go out. Returns how many were sent.
        """
        with self._lock:
            todo = [(self._by_id[c], list(self._latched[self._by_id[c]]))
                    for c in self._pending]
            self._pending.clear()
        for topic, kept in todo:
            for data, t in kept:
                self.channels[topic].log(data, log_time=max(0, t))
        return sum(len(kept) for _, kept in todo)

    def broadcast_time(self, time_ns: int) -> None:
        """Tell the clients the current time [ns] (the Time capability: sim time on /clock)."""
        self.server.broadcast_time(max(0, int(time_ns)))

    def stop(self) -> None:
        """Close every channel and stop the server (clients are disconnected). Idempotent."""
        for channel in self.channels.values():
            channel.close()
        self.channels.clear()
        self.server.stop()
