"""recorder: record every ``/site/...`` and ``/twin/...`` topic into a rosbag2 MCAP bag.

The graph is searched every ``discovery_period_s`` for new topics under ``prefixes``; each one
gets a raw subscription (CDR bytes, no deserialisation) with a QoS compatible with all its
publishers (transient_local when they all are, so latched values are recorded), and a
connection in the bag carrying the publishers' real offered QoS profiles and the RIHS01 type
hash. Messages are stamped with their DDS reception time (the node's clock under use_sim_time).

Throughput: the data subscriptions belong to a second node (``recorder_reader``) that is in no
executor; the recorder takes their messages itself every ``poll_period_s`` (default 20 ms),
topic by topic until each is empty (:meth:`Recorder.take_all`): per message one raw
``take_message`` (CDR bytes and the message info), the sequence-number check and one MCAP
record written into the pending chunk (io/bags.py), no executor callback and no other object.
Chunks are zstd-compressed when they reach 1 MiB or at each flush. 80 sensors x 400 Hz
(32 000 msg/s) cost about a third of a core (bench/bench_load.py, which also reports each
thread's share: the Python thread and Fast DDS's shared-memory receive thread). Gaps in the
publishers' sequence numbers are counted per topic (:meth:`Recorder.lost`) and logged: a
sample lost between the publisher and the bag is reported, not silent.

Stopping:
* SIGINT or SIGTERM: messages already delivered are drained, the bag is finalised (MCAP
  summary and metadata.yaml written) and, if
  ``/site/sensor_layout`` was recorded, its latest text is also written as ``sensors.yaml`` in
  the bag directory (the site-bag contract, DESIGN §6).
* SIGKILL: everything up to the last flush (every ``flush_period_s``) is in the .mcap on disk;
  ``crossover-twin record --recover BAGDIR`` turns it into a complete bag (io/bags.recover).

Parameters: ``output`` (bag directory to create; default ``bags/runs/rec-<UTC time>``),
``prefixes`` (default ``['/site/', '/twin/']``), ``discovery_period_s`` (0.5),
``flush_period_s`` (1.0), ``max_duration_s`` (0 = until stopped), ``poll_period_s`` (0.02),
``queue_depth`` (4000: messages each data subscription holds for the recorder, 10 s at 400 Hz;
samples are lost only when the recorder falls further behind than that).
"""

from __future__ import annotations

import os
import signal
import sys
import time
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from crossover_twin.errors import TwinError
from crossover_twin.io import bags
from crossover_twin.io.atomic import atomic_write_text
from crossover_twin.nodes import qos, topics
from crossover_twin.nodes.graph import message_class, report_matches, use_twin_dds_profile
from crossover_twin.nodes.params import declare_spec

#: the recorder's default ``prefixes``
DEFAULT_PREFIXES = (topics.SITE_PREFIX, topics.TWIN_PREFIX)


def wanted(topic: str, prefixes: tuple[str, ...]) -> bool:
    """Whether the recorder's ``prefixes`` take ``topic``."""
    return any(topic.startswith(p) for p in prefixes)


def skip_reason(types: list[str]) -> str | None:
    """Why a topic with these types cannot be recorded here; None when it can."""
    if len(types) != 1:
        return f"has {len(types)} types {types}"
    if message_class(types[0]) is None or not bags.ensure_type(types[0]):
        return f"type {types[0]} is not installed here"
    return None


def recordable(topic_types: list[tuple[str, list[str]]], prefixes: tuple[str, ...]) -> set[str]:
    """The topics of a graph (``get_topic_names_and_types``) the recorder records, once a
    publisher appears on each (the launcher waits for those subscriptions: graph.unrecorded)."""
    return {name for name, types in topic_types
            if wanted(name, prefixes) and skip_reason(list(types)) is None}


def default_output() -> Path:
    return Path("bags") / "runs" / datetime.now(UTC).strftime("rec-%Y%m%dT%H%M%SZ")


class Recorder(Node):
    """Raw subscriptions to every matching topic, written into one bag."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("recorder", **kwargs)
        par = declare_spec(self, "recorder")
        out = par["output"]
        self.output = Path(out) if out else default_output()
        self.prefixes = tuple(str(p) for p in par["prefixes"])
        discovery = par["discovery_period_s"]
        flush = par["flush_period_s"]
        self.max_duration_s = par["max_duration_s"]
        self.poll_period_s = par["poll_period_s"]
        self.queue_depth = par["queue_depth"]

        # Receive time stamps the messages. On the system clock time.time_ns() is the same clock
        # as Node.get_clock() at a fiftieth of the cost (0.2 against 9 us per message here).
        self._sim_time = bool(self.get_parameter("use_sim_time").value)
        if self._sim_time:
            self._now_ns: Callable[[], int] = lambda: self.get_clock().now().nanoseconds
        else:
            self._now_ns = time.time_ns
        # the data subscriptions' node: in no executor, polled by take_all()
        self._reader = rclpy.create_node("recorder_reader", context=self.context)
        self._taken: list[tuple[str, Any, int]] = []  # (topic, rclpy subscription handle, last seq)
        self._lost: dict[str, int] = {}
        # CROSSOVER_TWIN_RECORDER_TAKE=callback: one executor callback per message instead
        # (slower; bench/bench_recorder.py measures both)
        self._callbacks = os.environ.get("CROSSOVER_TWIN_RECORDER_TAKE", "") == "callback"
        self.done = False      # stop requested (signal, max_duration_s, write error)
        self.failed = False    # writing failed: nothing more goes into the bag
        self._started = time.monotonic()
        self._subs: dict[str, Any] = {}
        self._skipped: set[str] = set()
        self._layout_raw: bytes | None = None
        self._last_logged = 0
        # zstd chunks: a recording with the sensor layout is a site bag (docs/site-bag-format.md)
        self._bag = bags.BagWriter(self.output, custom_data={"producer": "crossover_twin recorder"},
                                   compress=True).open()
        self.get_logger().info(f"recording {', '.join(self.prefixes)} into {self.output}")
        self.create_timer(discovery, self._discover)
        self.create_timer(flush, self._flush)
        self._discover()

    # --- graph discovery ---------------------------------------------------------------------
    def _discover(self) -> None:
        if self.max_duration_s and time.monotonic() - self._started >= self.max_duration_s:
            self.done = True
            return
        for name, types in self.get_topic_names_and_types():
            if name in self._subs or name in self._skipped or not wanted(name, self.prefixes):
                continue
            why = skip_reason(list(types))
            if why is not None:
                self._skip(name, why)
                continue
            msgtype = types[0]
            cls = message_class(msgtype)
            infos = self.get_publishers_info_by_topic(name)
            if not infos:
                continue  # only subscribers so far: look again when a publisher appears
            offered = [i.qos_profile for i in infos]
            self._bag.add_topic(name, msgtype, [qos.to_bag_qos(p) for p in offered])
            profile = qos.subscription_qos(offered)
            if self._callbacks:  # one executor callback per message: bench_recorder's baseline
                sub = self.create_subscription(cls, name, lambda data, t=name: self._on_message(t, data),
                                               profile, raw=True)
            else:
                # a deep reader queue: DDS keeps receiving while this process is short of CPU
                profile.depth = max(profile.depth, self.queue_depth)
                sub = self._reader.create_subscription(cls, name, lambda _: None, profile, raw=True)
                self._taken.append((name, sub, 0))
            self._subs[name] = sub
            self.get_logger().info(f"recording {name} [{msgtype}]")

    def _skip(self, name: str, why: str) -> None:
        self._skipped.add(name)
        self.get_logger().warning(f"not recording {name}: {why}")

    # --- data --------------------------------------------------------------------------------
    def take_all(self) -> int:
        """Take every message waiting on every data subscription into the bag; returns how many.

        Per message: one ``take_message`` (the CDR bytes and the message info), the sequence-gap
        check and one MCAP record written into the pending chunk; nothing else is built. A write
        error (e.g. disk full) stops the recording: what is in the bag stays, and is finalised.
        """
        if self.failed or not self._bag.is_open:
            return 0
        n = 0
        write = self._bag.write_raw
        sim_now = self._now_ns if self._sim_time else None
        lost = self._lost
        taken = self._taken
        try:
            for k in range(len(taken)):
                topic, sub, last = taken[k]
                handle, cls = sub.handle, sub.msg_type
                take = handle.take_message
                seq0, data = last, None
                with handle:
                    while (got := take(cls, True)) is not None:
                        data, info = got
                        seq = info.get("publication_sequence_number") or 0
                        if seq:
                            if last and seq > last + 1:
                                lost[topic] = lost.get(topic, 0) + seq - last - 1
                            last = seq
                        t = sim_now() if sim_now else info.get("received_timestamp") or time.time_ns()
                        write(topic, t, data)
                        n += 1
                if last != seq0:
                    taken[k] = (topic, sub, last)
                if data is not None and topic == topics.SENSOR_LAYOUT:
                    self._layout_raw = bytes(data)
        except Exception as exc:  # e.g. disk full: stop and finalise what we have, do not crash
            self.get_logger().error(f"recording into {self.output} failed: {exc}; stopping the recording")
            self.done = self.failed = True
        return n

    def lost(self) -> dict[str, int]:
        """Samples missing between publisher and bag per topic (gaps in publication sequence
        numbers; one publisher per topic assumed: with several, counts are not meaningful)."""
        return dict(self._lost)

    def _on_message(self, topic: str, data: bytes, t_ns: int | None = None) -> None:
        if not self._bag.is_open or self.failed:
            return
        try:
            self._bag.write_raw(topic, self._now_ns() if t_ns is None else t_ns, data)
        except Exception as exc:  # e.g. disk full: stop and finalise what we have, do not crash
            self.get_logger().error(f"cannot write to {self.output}: {exc}; stopping the recording")
            self.done = self.failed = True
            return
        if topic == topics.SENSOR_LAYOUT:
            self._layout_raw = bytes(data)

    def _flush(self) -> None:
        if self._bag.is_open and not self.failed:
            try:
                self._bag.flush()
            except OSError as exc:
                self.get_logger().error(f"cannot flush {self.output}: {exc}; stopping the recording")
                self.done = self.failed = True
                return
            n = sum(self._bag.counts().values())
            if n != self._last_logged:
                # After this line, all n messages are on disk (what a SIGKILL cannot take away).
                lost = sum(self._lost.values())
                self.get_logger().info(f"flushed: {n} messages on {len(self._subs)} topics"
                                       + (f"; {lost} lost before the recorder" if lost else ""))
                self._last_logged = n

    def counts(self) -> dict[str, int]:
        return self._bag.counts()

    def total(self) -> int:
        return sum(self._bag.counts().values())

    def close(self) -> Path:
        """Finalise the bag (idempotent); write sensors.yaml if a layout was recorded."""
        if self._bag.is_open:
            self._bag.close()
            if self._layout_raw is not None:
                self._write_layout()
            n = sum(self._bag.counts().values())
            lost = sum(self._lost.values())
            self.get_logger().info(f"bag finalised: {self.output} ({n} messages, {lost} lost before the "
                                   "recorder)")
        return self.output

    def _write_layout(self) -> None:
        from rclpy.serialization import deserialize_message
        from std_msgs.msg import String

        try:
            text = deserialize_message(self._layout_raw, String).data
        except Exception as exc:  # a bad layout message must not lose the bag
            self.get_logger().error(f"sensor layout not written: {exc}")
            return
        atomic_write_text(self.output / "sensors.yaml", text)


def _executor() -> Any:
    """rclpy's EventsExecutor when available (several times less overhead per message than the
    SingleThreadedExecutor, which matters at tens of thousands of messages per second), else
    the SingleThreadedExecutor. CROSSOVER_TWIN_EXECUTOR=single forces the latter."""
    if os.environ.get("CROSSOVER_TWIN_EXECUTOR", "") != "single":
        try:
            from rclpy.experimental import EventsExecutor

            return EventsExecutor()
        except ImportError:
            pass
    return SingleThreadedExecutor()


def run(node_kwargs: dict[str, Any] | None = None, args: list[str] | None = None) -> Path:
    """Run a recorder until SIGINT/SIGTERM or max_duration_s; returns the finalised bag path.

    SIGINT/SIGTERM only set a flag (the executor wakes within 0.2 s), so a signal never lands in
    the middle of writing a record and the bag is always finalised cleanly. Messages already
    delivered are drained first (until 0.3 s without any, at most 3 s).
    """
    use_twin_dds_profile()  # config/fastdds.xml: 100 ms heartbeat
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node: Recorder | None = None
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}

    def _stop(signum: int, frame: object) -> None:
        if node is not None:
            node.done = True

    for s in previous:
        signal.signal(s, _stop)
    executor = _executor()
    try:
        node = Recorder(**(node_kwargs or {}))
        report_matches(node, also=(node._reader,))
        executor.add_node(node)
        poll = node.poll_period_s
        while rclpy.ok() and not node.done:
            executor.spin_once(timeout_sec=poll)
            node.take_all()
        # Drain: take what DDS has already delivered to our readers before finalising, until
        # the topics have been quiet for 0.3 s (at most 3 s).
        last, quiet_since, end = node.total(), time.monotonic(), time.monotonic() + 3.0
        while rclpy.ok() and not node.failed and time.monotonic() < end \
                and time.monotonic() - quiet_since < 0.3:
            executor.spin_once(timeout_sec=0.01)
            node.take_all()
            if node.total() != last:
                last, quiet_since = node.total(), time.monotonic()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
        out = node.close() if node is not None else Path()
        if node is not None:
            executor.remove_node(node)
            node._reader.destroy_node()
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()
    return out


def main(args: list[str] | None = None) -> None:
    try:
        run(args=args)
    except TwinError as exc:
        print(f"recorder: error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None


if __name__ == "__main__":
    main()
