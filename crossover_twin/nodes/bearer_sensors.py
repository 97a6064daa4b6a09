"""bearer_sensors: seeded MEMS-like bearer loggers fed by the twin's bearer motion.

* On start: the sensor layout (``sensors_file``, a sensors.yaml; or, when empty, a default
  placement on the site: both ends of every ``default_every_n``-th Down bearer, each sensor
  under its rail seat) is published latched on ``/site/sensor_layout``. Every sensor gets one
  emulated ADXL345 logger (:class:`~crossover_twin.core.sensors.mems.MemsLogger`) drawn from
  ``seed`` and its index, kept for the life of the node (bias, scale, tilt and clock stay).
* ``/twin/bearer_motion`` (published by track_simulator for the FINAL coupling iteration only,
  so once per passage; a repeated passage id is ignored): each sensor's logger records the
  bearer displacement where it is glued — the BearerMotion's ``sensor_displacement_m`` column
  of its id, which track_simulator reads through the track model (:func:`sensor_reading`);
  only a sensor the BearerMotion has no reading of is read from the rail seats (the line
  through them, a spline on a long bearer: off by up to ×4 near a long bearer's end), with a
  warning — with ``rest_s`` of rest before and after, and the samples
  go out as ``sensor_msgs/Imu`` on ``/site/sensors/<id>/imu`` (the site-bag contract: stamp =
  sample time on the logger clock, frame_id = sensor id, linear_acceleration.z in m/s², z up,
  gravity included). Samples are published paced at ``rate`` × real time (``rate`` <= 0: all
  at once), so 400 Hz streams reach subscribers as they would from site.

When the last sample of a passage has been published and every reader has acknowledged the
sensor streams (reliable QoS; at most :data:`ACK_WAIT_S`), one ``std_msgs/String`` (JSON,
:class:`Emitted`: the passage id, its samples in all and per sensor, the stamps of its first and
last sample) goes out on :data:`EMITTED_TOPIC` (events QoS): the launcher
waits for it before the next passage or shutdown, so nothing is cut off while still queued or
in flight (on a CPU-starved machine the recorder's last samples can arrive seconds after they
were published; stopped before, its bag lost them). It is a control topic, outside ``/site``
and ``/twin``, so it is not recorded.

Logger time: device time 0 is the node's start, so the clock drift of the emulation stays
small; stamps are ``start + device time``.

Parameters: ``site``, ``crop_x0_m``, ``crop_x1_m`` (as track_simulator), ``sensors_file`` (""),
``default_every_n`` (5), ``seed`` (1), ``range_g`` (4.0), ``rest_s`` (1.0), ``rate`` (1.0).
"""

from __future__ import annotations

import json
import time
from collections import deque
from typing import Any, NamedTuple

import numpy as np
from crossover_twin_msgs.msg import BearerMotion
from numpy.typing import NDArray
from rclpy.duration import Duration
from rclpy.node import Node
from sensor_msgs.msg import Imu
from std_msgs.msg import String

from crossover_twin.core.layout import SiteLayout
from crossover_twin.core.sensors.layout import (
    SensorLayout,
    SensorSpec,
    displacement_at_offset,
    seat_sensor_id,
)
from crossover_twin.core.sensors.mems import MemsLogger, MemsParams, draw_mems_device, logger_rng
from crossover_twin.errors import ConfigError, TwinError
from crossover_twin.io.site_bag import encode_imu, layout_to_yaml_text, read_layout_file
from crossover_twin.nodes import conversions as cv
from crossover_twin.nodes import qos, topics
from crossover_twin.nodes.graph import spin_node
from crossover_twin.nodes.params import declare_spec
from crossover_twin.nodes.track_simulator import site_layout

#: bearer_sensors reports here that every sample of a passage has been published
EMITTED_TOPIC = "/crossover_twin/bearer_sensors/emitted"


#: how long a passage's emitted note waits for every reader to acknowledge the sensor samples
#: (a reader that died stays matched until its lease ends and never acknowledges)
ACK_WAIT_S = 5.0


class Emitted(NamedTuple):
    """What bearer_sensors published of one passage (an :data:`EMITTED_TOPIC` note)."""

    passage_id: int
    samples: int
    """Imu samples published for the passage, its rest before and after included."""
    first_ns: int
    """Stamp of its earliest sample [ns] (the passages' stamps never overlap)."""
    last_ns: int
    """Stamp of its latest sample [ns]."""
    per_sensor: dict[str, int]
    """Samples published per sensor id."""


def emitted_text(e: Emitted) -> str:
    return json.dumps({"passage_id": int(e.passage_id), "samples": int(e.samples),
                       "first_ns": int(e.first_ns), "last_ns": int(e.last_ns),
                       "per_sensor": {str(k): int(v) for k, v in e.per_sensor.items()}}, sort_keys=True)


def parse_emitted(text: str) -> Emitted | None:
    """The :class:`Emitted` of an :data:`EMITTED_TOPIC` message, None if malformed."""
    try:
        d = json.loads(text)
        return Emitted(int(d["passage_id"]), int(d["samples"]), int(d["first_ns"]), int(d["last_ns"]),
                       {str(k): int(v) for k, v in dict(d["per_sensor"]).items()})
    except (ValueError, TypeError, KeyError, AttributeError):
        return None


class _Block:
    """One passage's samples waiting to be published: the CDR rows of each sensor (built once,
    :func:`~crossover_twin.io.site_bag.encode_imu`) and the order they go out in (by due wall
    time; at equal times sensor by sensor), as arrays; ``publish_due`` sends those due and
    keeps its place. No object per sample but the bytes handed to ``publish``."""

    def __init__(self, pid: int, rows: list[NDArray[np.uint8]], pubs: list[Any],
                 due: NDArray[np.int64], sensor: list[int], row: list[int]) -> None:
        self.pid, self.rows, self.pubs = pid, rows, pubs
        self.due, self.sensor, self.row = due, sensor, row
        self.size = int(due.size)
        self.cursor = 0

    @classmethod
    def of(cls, pid: int, rows: list[NDArray[np.uint8]], pubs: list[Any],
           dues: list[NDArray[np.int64]]) -> _Block:
        """``rows[k]``, ``dues[k]``: sensor k's samples and their due wall times [ns]."""
        due = np.concatenate(dues) if dues else np.zeros(0, dtype=np.int64)
        sensor = np.concatenate([np.full(d.size, k, dtype=np.int64) for k, d in enumerate(dues)]) \
            if dues else np.zeros(0, dtype=np.int64)
        row = np.concatenate([np.arange(d.size) for d in dues]) if dues else np.zeros(0, dtype=np.int64)
        order = np.argsort(due, kind="stable")
        return cls(pid, rows, pubs, due[order], sensor[order].tolist(), row[order].tolist())

    @property
    def finished(self) -> bool:
        return self.cursor >= self.size

    def publish_due(self, now_ns: int) -> int:
        """Publish every sample due by ``now_ns`` not yet published; returns how many. A publish
        that raises leaves the block after the last sample sent (none is sent twice)."""
        c = done = self.cursor
        k = int(np.searchsorted(self.due, now_ns, side="right"))
        rows, pubs, sensor, row = self.rows, self.pubs, self.sensor, self.row
        try:
            for i in range(c, k):
                s = sensor[i]
                pubs[s].publish(rows[s][row[i]].tobytes())
                done = i + 1
        finally:
            self.cursor = done
        return done - c


def sensor_reading(bm: dict[str, Any], s: SensorSpec, flexible: bool) -> tuple[NDArray[np.float64], str]:
    """(displacement history [m, down], how) of sensor ``s`` in a decoded BearerMotion ``bm``:
    its own reading where it is glued ("glued") when the message has one, else from the rail
    seats of its bearer at its lateral offset ("seats"), else rest ("none": no seat of its
    bearer in the message)."""
    if s.sensor_id in bm["sensor_id"]:
        return np.asarray(bm["sensor_displacement_m"][:, bm["sensor_id"].index(s.sensor_id)]), "glued"
    m = (bm["line"] == s.line) & (bm["bearer"] == s.bearer)
    if not np.any(m):
        return np.zeros(bm["displacement_m"].shape[0]), "none"
    w = displacement_at_offset(bm["displacement_m"][:, m], bm["y"][m], s.lateral_offset_m, flexible)
    return w, "seats"


def default_layout(site: SiteLayout, every_n: int, range_g: float) -> SensorLayout:
    """Both ends of every ``every_n``-th Down bearer (by number), each under its rail seat."""
    if every_n < 1:
        raise ConfigError(f"default_every_n = {every_n} is not allowed (allowed: >= 1)")
    out = []
    for b in site.bearers:
        if b.line != "down" or b.number % every_n:
            continue
        for rail, y in b.seats:
            if rail in ("down_cess", "down_6ft"):
                side = rail.removeprefix("down_")
                sid = seat_sensor_id("down", b.number, side)
                out.append(
                    SensorSpec(sid, "down", b.number, side, float(y), 400.0, range_g, "mems", float(b.x))
                )
    if not out:
        raise ConfigError(f"site {site.name!r}: default placement finds no Down bearer seat")
    return SensorLayout.of(out)


class BearerSensors(Node):
    """Emulated MEMS loggers on the bearers, driven by /twin/bearer_motion."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("bearer_sensors", **kwargs)
        par = declare_spec(self, "bearer_sensors")
        self.site = site_layout(par["site"], par["crop_x0_m"], par["crop_x1_m"])
        sf = par["sensors_file"]
        if sf:
            self.layout = read_layout_file(sf)
        else:
            self.layout = default_layout(self.site, par["default_every_n"], par["range_g"])
        self.rest_s = par["rest_s"]
        self.rate = par["rate"]
        seed = par["seed"]
        self.flexible = {(b.line, b.number): b.kind == "long" and self.site.params.flexible_long_bearers
                         for b in self.site.bearers}
        self.loggers: list[MemsLogger] = []
        for k, s in enumerate(self.layout):
            p = MemsParams(range_g=s.range_g)
            r = logger_rng(seed, k)
            self.loggers.append(MemsLogger(p, draw_mems_device(r, p), r))
        self.origin_ns = time.time_ns()
        self.cursor_s = 0.0  # device time up to which every logger has recorded
        self._seen: set[int] = set()
        self._queue: deque[_Block] = deque()  # the passages still publishing, in arrival order
        self._total: dict[int, Emitted] = {}  # what each passage queued
        self._acking: dict[int, tuple[Emitted, float]] = {}  # published passages: (note, deadline)
        self.n_published = 0

        self.pub_layout = self.create_publisher(String, topics.SENSOR_LAYOUT, qos.STATE)
        self.pub_emitted = self.create_publisher(String, EMITTED_TOPIC, qos.EVENTS)
        self.pub_imu = {s.sensor_id: self.create_publisher(Imu, topics.imu_topic(s.sensor_id), qos.SENSOR)
                        for s in self.layout}
        self.pub_layout.publish(String(data=layout_to_yaml_text(self.layout, self.site.name)))
        self.create_subscription(BearerMotion, topics.BEARER_MOTION, self.on_motion, qos.BULK)
        self.create_timer(0.02, self._emit)
        self.get_logger().info(f"{len(self.layout)} sensors: {', '.join(self.layout.ids)}")

    def on_motion(self, msg: Any) -> None:
        try:
            bm = cv.bearer_motion_from_msg(msg)
        except TwinError as exc:
            self.get_logger().error(f"bearer_motion dropped: {exc}")
            return
        pid = bm["passage_id"]
        if pid in self._seen:
            self.get_logger().info(f"passage {pid} already emitted: ignored")
            return
        self._seen.add(pid)
        w_all = bm["displacement_m"]
        dt = bm["dt_s"]
        t_first = (bm["stamp_ns"] - self.origin_ns) * 1e-9 + bm["t0_s"]  # device time of row 0
        t_first = max(t_first, self.cursor_s + self.rest_s)
        t_end = t_first + w_all.shape[0] * dt
        blocks = []
        n_missing = 0
        from_seats = []
        for k, s in enumerate(self.layout):
            lg = self.loggers[k]
            w, how = sensor_reading(bm, s, self.flexible.get((s.line, s.bearer), False))
            n_missing += how == "none"
            if how == "seats":
                from_seats.append(s.sensor_id)
            parts = [lg.rest(max(self.cursor_s, t_first - self.rest_s), t_first), lg.record(t_first, dt, w),
                     lg.rest(t_end, t_end + self.rest_s)]
            t = np.concatenate([p.stamp_s for p in parts])
            a = np.concatenate([p.value for p in parts])
            blocks.append((s.sensor_id, t, a))
        self.cursor_s = t_end + self.rest_s
        if n_missing:
            self.get_logger().warning(f"passage {pid}: {n_missing} sensors on bearers without seats in the "
                                      "bearer motion (they record rest)")
        if from_seats:
            self.get_logger().warning(
                f"passage {pid}: {len(from_seats)} sensors have no reading where they are glued in the "
                f"bearer motion (track_simulator has not got the sensor layout?): read from the rail "
                f"seats ({', '.join(from_seats[:5])}{' ...' if len(from_seats) > 5 else ''})")
        now = time.time_ns()
        t_ref = t_first - self.rest_s
        per_sensor: dict[str, int] = {}
        first, last = 2**63 - 1, -(2**63)
        rows, pubs, dues = [], [], []
        for sid, t, a in blocks:
            stamps = self.origin_ns + np.rint(t * 1e9).astype(np.int64)
            per_sensor[sid] = int(t.size)
            if t.size:
                first, last = min(first, int(stamps.min())), max(last, int(stamps.max()))
            rows.append(encode_imu(stamps, sid, a))
            pubs.append(self.pub_imu[sid])
            dues.append(now + (np.rint((t - t_ref) / self.rate * 1e9).astype(np.int64) if self.rate > 0
                               else np.zeros(t.size, dtype=np.int64)))
        block = _Block.of(pid, rows, pubs, dues)
        n = block.size
        self._total[pid] = Emitted(pid, n, first if n else 0, last if n else 0, per_sensor)
        if n == 0:
            self._done(pid)
        else:
            self._queue.append(block)
        peak = float(w_all.max()) if w_all.size else float("nan")
        self.get_logger().info(f"passage {pid}: {n} samples queued for {len(blocks)} sensors "
                               f"(peak bearer displacement {peak * 1e3:.4f} mm)")

    def _emit(self) -> None:
        now = time.time_ns()
        for block in list(self._queue):
            self.n_published += block.publish_due(now)
            if block.finished:
                self._queue.remove(block)
                self._done(block.pid)
        if self._acking:
            self._announce()

    def _done(self, pid: int) -> None:
        note = self._total.pop(pid, Emitted(pid, 0, 0, 0, {}))
        self._acking[pid] = (note, time.monotonic() + ACK_WAIT_S)
        self._announce()

    def _announce(self) -> None:
        """The emitted note of each published passage, once every reader has acknowledged the
        sensor streams (checked without waiting), or when more samples are due (the streams
        cannot settle then) or :data:`ACK_WAIT_S` has passed (said in the log)."""
        acked = all(p.wait_for_all_acked(Duration(seconds=0)) for p in self.pub_imu.values())
        for pid, (note, deadline) in list(self._acking.items()):
            late = time.monotonic() > deadline
            if not (acked or self._queue or late):
                continue
            del self._acking[pid]
            n = note.samples
            self.pub_emitted.publish(String(data=emitted_text(note)))
            if acked:
                self.get_logger().info(f"passage {pid}: all {n} samples published and acknowledged")
            elif self._queue:
                self.get_logger().info(f"passage {pid}: all {n} samples published (the next passage's "
                                       "are streaming: acknowledgement not awaited)")
            else:
                self.get_logger().warning(f"passage {pid}: all {n} samples published, not acknowledged "
                                          f"by every reader within {ACK_WAIT_S:.0f} s (a reader is "
                                          "behind, or gone and still matched)")


def main(args: list[str] | None = None) -> None:
    spin_node("bearer_sensors", BearerSensors, args)


if __name__ == "__main__":
    main()
