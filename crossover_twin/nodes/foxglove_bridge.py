"""foxglove_bridge: the live twin in Foxglove, over a WebSocket on this machine.

Every topic under ``prefixes`` (default ``/site/`` and ``/twin/``) is taken raw (CDR, no
deserialisation) and forwarded on a Foxglove channel of the same name with its ``ros2msg``
schema — the same schema text the recorder writes into MCAP — so Foxglove decodes the live
stream exactly as it decodes a recorded bag. New topics are found every
``discovery_period_s``, like the recorder does. Latched topics (transient_local: degradation,
track state, sensor layout, calibration report) keep their latest message, which goes out again
when a client subscribes, so a panel opened late still shows the current state.

Locked down by default: ``host`` is ``127.0.0.1`` and any address that is not a loopback one
is refused unless ``allow_remote`` is true (then say who can reach the port: the WebSocket has
no authentication; put it behind an SSH tunnel or a TLS proxy; docs/foxglove.md).

Parameters: ``host`` (127.0.0.1), ``port`` (8765; 0 picks a free port, logged), ``prefixes``,
``discovery_period_s`` (0.5), ``allow_remote`` (false), ``max_backlog`` (1024 messages per
client; a slow client loses the oldest data, never the twin).
"""

from __future__ import annotations

import ipaddress
import threading
import time
from typing import Any

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy

from crossover_twin.errors import ConfigError
from crossover_twin.io import bags
from crossover_twin.nodes import qos
from crossover_twin.nodes.graph import message_class, spin_node
from crossover_twin.nodes.params import declare_spec


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def ros2msg_schema(msgtype: str) -> str | None:
    """The ``ros2msg`` schema text of ``msgtype`` (as rosbags writes it into MCAP), or None when
    the type is not installed here."""
    store = bags.typestore()
    if not bags.ensure_type(msgtype, store):
        return None
    text, _ = store.generate_msgdef(msgtype, ros_version=2)
    return str(text)


class _Latch:
    """The latest message of each latched topic, sent again to a client that subscribes
    (called from the WebSocket server's thread)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._latest: dict[str, tuple[Any, bytes]] = {}

    def keep(self, topic: str, channel: Any, raw: bytes) -> None:
        with self._lock:
            self._latest[topic] = (channel, raw)

    def on_subscribe(self, client: Any, channel: Any) -> None:
        with self._lock:
            got = self._latest.get(channel.topic)
        if got is not None:
            got[0].log(got[1], log_time=time.time_ns())

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        pass


class FoxgloveBridge(Node):
    """Forwards the twin's and the site's topics to a Foxglove WebSocket server."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("foxglove_bridge", **kwargs)
        par = declare_spec(self, "foxglove_bridge")
        self.host = par["host"]
        port = par["port"]
        self.prefixes = [str(p) for p in par["prefixes"]]
        discovery = par["discovery_period_s"]
        allow_remote = bool(par["allow_remote"])
        backlog = par["max_backlog"]
        if not _is_loopback(self.host) and not allow_remote:
            raise ConfigError(f"host = {self.host!r} is not allowed (allowed: a loopback address such as "
                              "127.0.0.1; set allow_remote:=true to serve other machines)")

        import foxglove

        self._fg = foxglove
        self._latch = _Latch()
        try:
            self.server = foxglove.start_server(name="crossover_twin", host=self.host, port=port,
                                                message_backlog_size=backlog, server_listener=self._latch)
        except Exception as exc:  # the port is taken, the address is not ours, ...
            raise ConfigError(f"port = {port} on host {self.host!r} cannot be served ({exc}) "
                              "(allowed: a free port on an address of this machine)") from None
        self.port = int(self.server.port)
        self._channels: dict[str, Any] = {}
        self._skipped: set[str] = set()
        self.forwarded = 0
        self.get_logger().info(f"foxglove bridge on ws://{self.host}:{self.port} "
                               f"({', '.join(self.prefixes)})")
        self.create_timer(discovery, self._discover)
        self._discover()

    def _discover(self) -> None:
        for name, types in self.get_topic_names_and_types():
            if name in self._channels or name in self._skipped \
                    or not any(name.startswith(p) for p in self.prefixes):
                continue
            infos = self.get_publishers_info_by_topic(name)
            if not infos:
                continue  # subscribers only so far
            if len(types) != 1:
                self._skip(name, f"has {len(types)} types {types}")
                continue
            msgtype = types[0]
            cls = message_class(msgtype)
            schema = ros2msg_schema(msgtype) if cls is not None else None
            if cls is None or schema is None:
                self._skip(name, f"type {msgtype} is not installed here")
                continue
            channel = self._fg.Channel(name, message_encoding="cdr", schema=self._fg.Schema(
                name=msgtype, encoding="ros2msg", data=schema.encode("utf-8")))
            profile = qos.subscription_qos([i.qos_profile for i in infos])
            latched = profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
            self.create_subscription(
                cls, name, lambda raw, t=name, ch=channel, keep=latched: self._forward(t, ch, raw, keep),
                profile, raw=True)
            self._channels[name] = channel
            self.get_logger().info(f"forwarding {name} [{msgtype}]")

    def _forward(self, topic: str, channel: Any, raw: bytes, keep: bool) -> None:
        data = bytes(raw)
        if keep:
            self._latch.keep(topic, channel, data)
        channel.log(data, log_time=time.time_ns())
        self.forwarded += 1

    def _skip(self, name: str, why: str) -> None:
        self._skipped.add(name)
        self.get_logger().warning(f"not forwarding {name}: {why}")

    def destroy_node(self) -> None:
        try:
            self.server.stop()
        finally:
            super().destroy_node()


def main(args: list[str] | None = None) -> None:
    spin_node("foxglove_bridge", FoxgloveBridge, args)


if __name__ == "__main__":
    main()
