"""player: replay a bag into its topics at the recorded times.

Every topic of the bag gets a publisher of its recorded type with the QoS offered when it was
recorded (metadata.yaml ``offered_qos_profiles``; the twin's profile for that topic when the bag
has none), so latched topics (degradation state, sensor layout) stay latched for late joiners.
Messages go out as the raw CDR bytes from the bag, so the header stamps are the recorded ones.

Timing: message i is published when ``(t_i - t_first) / rate`` has elapsed on the monotonic
clock since playback started, checked every ``tick_s`` (all messages due in one tick go out in
bag order). With ``loop`` the bag starts again after ``max(duration / rate, 0.1 s)``.

Parameters: ``bag`` (required), ``rate`` (1.0, > 0), ``loop`` (false), ``wait_for_subscribers``
(0: before starting, wait until every publisher has at least this many matched subscriptions),
``wait_timeout_s`` (10.0: then start anyway, with a warning), ``tick_s`` (0.002).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from crossover_twin.errors import BagError, ConfigError, TwinError
from crossover_twin.io import bags
from crossover_twin.nodes import qos
from crossover_twin.nodes.graph import message_class, use_twin_dds_profile
from crossover_twin.nodes.params import declare_spec

_MIN_LOOP_PERIOD_NS = 100_000_000


class Player(Node):
    """Publishes a bag's messages at their recorded times (scaled by ``rate``)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("player", **kwargs)
        par = declare_spec(self, "player")
        self.bag = Path(par["bag"])
        self.rate = par["rate"]
        self.loop = bool(par["loop"])
        self.wait_for = par["wait_for_subscribers"]
        self.wait_timeout_s = par["wait_timeout_s"]
        tick = par["tick_s"]
        if not par["bag"] or str(self.bag) == ".":
            raise ConfigError("bag = '' is not allowed (allowed: a rosbag2 directory)")

        self._pubs: dict[str, Any] = {}
        for info in bags.bag_topics(self.bag):
            cls = message_class(info.msgtype)
            if cls is None:
                self.get_logger().warning(f"not replaying {info.name}: type {info.msgtype} is not installed")
                continue
            ours = qos.profile_for_topic(info.name)
            profile = qos.from_bag_qos(info.qos_profiles[0], fallback_depth=ours.depth) \
                if info.qos_profiles else ours
            self._pubs[info.name] = self.create_publisher(cls, info.name, profile)
        self._t_first, self._t_last = bags.bag_time_range(self.bag)

        self.done = False
        self.error: str | None = None
        self.published = 0
        self.loops_done = 0
        self._waiting_since = time.monotonic()
        self._playing = False
        self._t0_wall_ns = 0
        self._it: Iterator[tuple[str, str, int, bytes]] | None = None
        self._next: tuple[str, str, int, bytes] | None = None
        self.get_logger().info(
            f"playing {self.bag}: {len(self._pubs)} topics, {(self._t_last - self._t_first) / 1e9:.3f} s, "
            f"rate {self.rate}, loop {self.loop}")
        self.create_timer(tick, self._tick)

    @property
    def topics(self) -> list[str]:
        return sorted(self._pubs)

    def _subscribers_ready(self) -> bool:
        return all(p.get_subscription_count() >= self.wait_for for p in self._pubs.values())

    def _start_pass(self, t0_wall_ns: int | None) -> None:
        self._it = bags.read_raw(self.bag, topics=list(self._pubs))
        self._next = next(self._it, None)
        # the clock starts once the bag is open and its first message read (opening takes tens
        # of ms on a busy machine; started before, the first messages went out in a burst)
        self._t0_wall_ns = time.monotonic_ns() if t0_wall_ns is None else t0_wall_ns

    def _tick(self) -> None:
        if self.done:
            return
        if not self._playing:
            if self.wait_for and not self._subscribers_ready():
                if time.monotonic() - self._waiting_since < self.wait_timeout_s:
                    return
                self.get_logger().warning(
                    f"starting without {self.wait_for} subscriber(s) on every topic "
                    f"(waited {self.wait_timeout_s} s)")
            self._playing = True
            self._start_pass(None)
        while True:
            due = self._t_first + int((time.monotonic_ns() - self._t0_wall_ns) * self.rate)
            try:
                while self._next is not None and self._next[2] <= due:
                    topic, _, _, raw = self._next
                    self._pubs[topic].publish(raw)
                    self.published += 1
                    self._next = next(self._it, None) if self._it is not None else None
            except BagError as exc:
                # A damaged bag ends the playback with one clear line, never a crash of the graph.
                self.error = str(exc)
                self.done = True
                self.get_logger().error(f"playback stopped after {self.published} messages: {exc}")
                return
            if self._next is not None:
                return
            self.loops_done += 1
            if not self.loop:
                self.done = True
                self.get_logger().info(f"playback finished: {self.published} messages")
                return
            period = max(int((self._t_last - self._t_first) / self.rate), _MIN_LOOP_PERIOD_NS)
            # the next pass starts one bag length after this one; what of it is due already
            # goes out in this tick, not one tick late
            self._start_pass(self._t0_wall_ns + period)

def run(node_kwargs: dict[str, Any] | None = None, args: list[str] | None = None,
        linger_s: float = 0.5) -> int:
    """Play until the bag ends (or forever with loop; SIGINT stops). Returns messages published.

    ``linger_s`` keeps the node alive a little after the last message so that reliable
    deliveries complete before the publishers are destroyed. A bag damaged part-way raises
    BagError after the node is cleaned up (what could be read was published).
    """
    use_twin_dds_profile()  # config/fastdds.xml: 100 ms heartbeat
    rclpy.init(args=args)
    node: Player | None = None
    executor = SingleThreadedExecutor()
    try:
        node = Player(**(node_kwargs or {}))
        executor.add_node(node)
        while rclpy.ok() and not node.done:
            executor.spin_once(timeout_sec=0.1)
        end = time.monotonic() + linger_s
        while rclpy.ok() and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        published = node.published if node is not None else 0
        error = node.error if node is not None else None
        if node is not None:
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()
    if error:
        raise BagError(error)
    return published


def main(args: list[str] | None = None) -> None:
    try:
        run(args=args)
    except TwinError as exc:
        print(f"player: error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None


if __name__ == "__main__":
    main()
