"""The site-bag contract (DESIGN §6): write and read bags of bearer sensor data.

A site bag is a rosbag2 directory (``metadata.yaml`` + one ``.mcap`` file, CDR, zstd-compressed
chunks) holding

* ``/site/sensors/<sensor_id>/imu`` — ``sensor_msgs/msg/Imu``, one message per sample:
  ``header.stamp`` = sample time (log time = the same), ``header.frame_id`` = sensor_id,
  ``linear_acceleration`` in m/s², z up, gravity included (+9.81 at rest on z),
  ``orientation_covariance[0] = -1`` and ``angular_velocity_covariance[0] = -1`` (not measured);
  QoS reliable, volatile, keep-last 1000;
* ``/site/sensor_layout`` — ``std_msgs/msg/String`` carrying the text of ``sensors.yaml``, one
  message at the start, QoS reliable + transient_local + keep-last 1 (latched);
* optionally ``/site/train_passage`` — ``crossover_twin_msgs/msg/TrainPassage`` events, QoS
  reliable, volatile, keep-last 100;
* ``sensors.yaml`` — the same layout as a file inside the bag directory (it wins if both exist
  and differ; the difference is reported).

Reading never crashes on bad content: a missing/corrupt/truncated bag or a missing layout is a
one-line :class:`~crossover_twin.errors.BagError`; unknown topics or types, sensors that are not
in the layout, out-of-order or duplicate stamps, clock jumps and NaN samples are reported in
:attr:`SiteBag.issues` and handled by the processing chain's flags. See docs/site-bag-format.md.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import struct
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import Reader, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin

from crossover_twin.core.sensors.layout import KINDS, LINES, SENSOR_ID_RE, SIDES, SensorLayout, SensorSpec
from crossover_twin.errors import BagError, ConfigError, TwinError, config_error, shown
from crossover_twin.io.atomic import atomic_write_text
from crossover_twin.io.imu_bulk import (
    ImuSamples,
    decode_imu_rows,
    imu_layout,
    read_imu_channels,
    read_summary,
)
from crossover_twin.io.yaml_text import parse_yaml

SENSORS_YAML = "sensors.yaml"
LAYOUT_TOPIC = "/site/sensor_layout"
PASSAGE_TOPIC = "/site/train_passage"
IMU_TYPE = "sensor_msgs/msg/Imu"
STRING_TYPE = "std_msgs/msg/String"
PASSAGE_TYPE = "crossover_twin_msgs/msg/TrainPassage"
LAYOUT_FORMAT = "crossover_twin/sensors"
LAYOUT_VERSION = 1


def imu_topic(sensor_id: str) -> str:
    return f"/site/sensors/{sensor_id}/imu"


def sensor_id_of(topic: str) -> str | None:
    parts = topic.split("/")
    if (
        len(parts) == 5
        and parts[0] == ""
        and parts[1] == "site"
        and parts[2] == "sensors"
        and parts[4] == "imu"
    ):
        return parts[3]
    return None


# --- QoS as recorded in metadata.yaml ----------------------------------------------------------

_INF = QosTime(sec=2147483647, nsec=4294967295)


def _qos(depth: int, durability: QosDurability) -> Qos:
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=depth,
        reliability=QosReliability.RELIABLE,
        durability=durability,
        deadline=_INF,
        lifespan=_INF,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=_INF,
        avoid_ros_namespace_conventions=False,
    )


QOS_SENSOR = _qos(1000, QosDurability.VOLATILE)
QOS_LATCHED = _qos(1, QosDurability.TRANSIENT_LOCAL)
QOS_EVENTS = _qos(100, QosDurability.VOLATILE)


# --- sensors.yaml -------------------------------------------------------------------------------

_SENSOR_KEYS = {
    "id",
    "line",
    "bearer",
    "side",
    "lateral_offset_m",
    "sample_rate_hz",
    "range_g",
    "kind",
    "x_m",
}


def layout_from_yaml_text(text: str, source: str = SENSORS_YAML) -> SensorLayout:
    """Parse and validate a ``sensors.yaml`` text; errors name the source, field and value."""
    doc = parse_yaml(text, source)
    if not isinstance(doc, dict):
        raise config_error("<document>", type(doc).__name__, "a mapping with 'sensors'", source)
    fmt = doc.get("format", LAYOUT_FORMAT)
    if fmt != LAYOUT_FORMAT:
        raise config_error("format", fmt, LAYOUT_FORMAT, source)
    ver = doc.get("version", LAYOUT_VERSION)
    if ver != LAYOUT_VERSION:
        raise config_error("version", ver, str(LAYOUT_VERSION), source)
    unknown = set(doc) - {"format", "version", "sensors", "site", "site_fingerprint", "notes"}
    if unknown:
        raise config_error(
            str(sorted(unknown, key=str)[0]),
            doc[sorted(unknown, key=str)[0]],
            "keys format, version, site, site_fingerprint, notes, sensors",
            source,
        )
    _check_fingerprint(doc.get("site_fingerprint"), source)
    items = doc.get("sensors")
    if not isinstance(items, list) or not items:
        raise config_error("sensors", items, "a non-empty list of sensors", source)
    specs = []
    for i, it in enumerate(items):
        f = f"sensors[{i}]"
        if not isinstance(it, dict):
            raise config_error(f, it, "a mapping", source)
        bad = set(it) - _SENSOR_KEYS
        if bad:
            k = sorted(bad, key=str)[0]
            raise config_error(f"{f}.{k}", it[k], "keys " + ", ".join(sorted(_SENSOR_KEYS)), source)
        for k in ("id", "line", "bearer", "side", "lateral_offset_m"):
            if k not in it:
                raise config_error(f"{f}.{k}", None, "required", source)
        sid = it["id"]
        if not isinstance(sid, str) or not SENSOR_ID_RE.match(sid):
            raise config_error(f"{f}.id", sid, "a letter then letters, digits or '_' (max 64)", source)
        if it["line"] not in LINES:
            raise config_error(f"{f}.line", it["line"], "down, up", source)
        if it["side"] not in SIDES:
            raise config_error(f"{f}.side", it["side"], "cess, 6ft", source)
        if it.get("kind", "mems") not in KINDS:
            raise config_error(f"{f}.kind", it.get("kind"), "mems, geophone", source)
        b = it["bearer"]
        if isinstance(b, bool) or not isinstance(b, int) or not -1000 <= b <= 10000:
            raise config_error(f"{f}.bearer", b, "an integer bearer number, -1000 to 10000", source)

        def num(
            key: str,
            lo: float,
            hi: float,
            default: float | None,
            allowed: str,
            _it: dict[str, Any] = it,
            _f: str = f,
        ) -> float | None:
            v = _it.get(key, default)
            if v is None and key in _it and key != "x_m":
                raise config_error(f"{_f}.{key}", v, allowed, source)  # present but empty
            if v is None:
                return None
            if (
                isinstance(v, bool)
                or not isinstance(v, int | float)
                or not math.isfinite(v)
                or not lo <= v <= hi
            ):
                raise config_error(f"{_f}.{key}", v, allowed, source)
            return float(v)

        y = num("lateral_offset_m", -20.0, 20.0, None, "a number of metres, -20 to 20")
        fs = num("sample_rate_hz", 50.0, 10000.0, 400.0, "50 to 10000 Hz")
        rg = num("range_g", 0.5, 200.0, 2.0, "0.5 to 200 g (ADXL345: 2, 4, 8, 16)")
        x = num("x_m", -1e5, 1e5, None, "a chainage in metres along the Down line")
        assert y is not None and fs is not None and rg is not None
        specs.append(SensorSpec(sid, it["line"], int(b), it["side"], y, fs, rg, it.get("kind", "mems"), x))
    try:
        return SensorLayout.of(specs)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None


_FINGERPRINT_KEYS = {"name": str, "bearers": int, "sha256": str}


def _check_fingerprint(fp: object, source: str) -> None:
    """``site_fingerprint``: absent, or ``{name, bearers, sha256}`` (io/site_check.py)."""
    if fp is None:
        return
    if not isinstance(fp, dict) or set(fp) != set(_FINGERPRINT_KEYS):
        raise config_error("site_fingerprint", fp, "a mapping with keys name, bearers, sha256", source)
    for k, typ in _FINGERPRINT_KEYS.items():
        v = fp[k]
        if isinstance(v, bool) or not isinstance(v, typ):
            raise config_error(f"site_fingerprint.{k}", v, f"a {typ.__name__}", source)
    if not re.fullmatch(r"[0-9a-f]{16,64}", fp["sha256"]):
        raise config_error("site_fingerprint.sha256", fp["sha256"], "16 to 64 hex digits", source)


def site_record_from_yaml_text(
    text: str, source: str = SENSORS_YAML
) -> tuple[str | None, dict[str, Any] | None]:
    """The site a ``sensors.yaml`` text was laid out for: (``site`` name, ``site_fingerprint``),
    each ``None`` when absent (bags written before the fingerprint was recorded)."""
    doc = parse_yaml(text, source)
    if not isinstance(doc, dict):
        return None, None
    _check_fingerprint(doc.get("site_fingerprint"), source)
    site = doc.get("site")
    return (str(site) if site is not None else None), doc.get("site_fingerprint")


def layout_to_yaml_text(
    layout: SensorLayout, site: str | None = None, site_fingerprint: Mapping[str, Any] | None = None
) -> str:
    """The ``sensors.yaml`` text of a layout (stable key order, one sensor per block); with the
    site it was laid out for (a name, and the fingerprint of its bearer layout) when given."""
    rows = []
    for s in layout:
        d: dict[str, Any] = {
            "id": s.sensor_id,
            "line": s.line,
            "bearer": s.bearer,
            "side": s.side,
            "lateral_offset_m": round(s.lateral_offset_m, 6),
            "sample_rate_hz": s.sample_rate_hz,
            "range_g": s.range_g,
            "kind": s.kind,
        }
        if s.x_m is not None:
            d["x_m"] = round(s.x_m, 6)
        rows.append(d)
    doc: dict[str, Any] = {"format": LAYOUT_FORMAT, "version": LAYOUT_VERSION}
    if site:
        doc["site"] = site
    if site_fingerprint:
        doc["site_fingerprint"] = dict(site_fingerprint)
    doc["sensors"] = rows
    head = (
        "# Sensor layout of a site bag (crossover_twin, docs/site-bag-format.md).\n"
        "# lateral_offset_m: y from the Down-line centreline [m], + towards the 6ft;\n"
        "# x_m: chainage of the bearer along the Down line [m]; range_g: full scale [g].\n"
    )
    return head + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=120)


def read_layout_file(path: str | os.PathLike[str]) -> SensorLayout:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p}: cannot read sensor layout: {exc.__class__.__name__}") from None
    return layout_from_yaml_text(text, str(p))


# --- Imu CDR, vectorised -------------------------------------------------------------------------


def encode_imu(stamp_ns: NDArray[np.int64], frame_id: str, accel: NDArray[np.float64]) -> NDArray[np.uint8]:
    """CDR bytes of Imu messages, one row per sample (shape (n, L)).

    ``accel``: (n,) z-only or (n, 3) [m/s²]; orientation (0, 0, 0, 1) with covariance[0] = -1,
    angular velocity 0 with covariance[0] = -1, acceleration covariance 0.
    """
    stamp_ns = np.asarray(stamp_ns, dtype=np.int64)
    n = stamp_ns.size
    acc = np.asarray(accel, dtype=np.float64)
    if acc.ndim == 1:
        acc = np.column_stack((np.zeros(n), np.zeros(n), acc))
    if acc.shape != (n, 3):
        raise BagError(f"{frame_id}: acceleration has shape {acc.shape}, expected ({n},) or ({n}, 3)")
    start, total = imu_layout(frame_id)
    fid = frame_id.encode("utf-8")
    row = np.zeros(total, dtype=np.uint8)
    row[:4] = (0, 1, 0, 0)
    row[12:16] = np.frombuffer(np.uint32(len(fid) + 1).tobytes(), np.uint8)
    row[16 : 16 + len(fid)] = np.frombuffer(fid, np.uint8)
    floats = np.zeros(37)
    floats[3] = 1.0  # orientation.w
    floats[4] = -1.0  # orientation_covariance[0]: orientation not estimated
    floats[16] = -1.0  # angular_velocity_covariance[0]: not measured
    row[start:] = np.frombuffer(floats.tobytes(), np.uint8)
    out = np.tile(row, (n, 1))
    sec = np.floor_divide(stamp_ns, 1_000_000_000)
    if n and (sec.min() < -(2**31) or sec.max() >= 2**31):
        raise BagError(f"{frame_id}: stamps outside the int32 seconds of builtin_interfaces/Time")
    out[:, 4:8] = sec.astype("<i4").view(np.uint8).reshape(n, 4)
    out[:, 8:12] = (stamp_ns - sec * 1_000_000_000).astype("<u4").view(np.uint8).reshape(n, 4)
    out[:, start + 200 : start + 224] = acc.astype("<f8").view(np.uint8).reshape(n, 24)
    return out


# --- writing ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PassageEvent:
    """A known train passage (``/site/train_passage``)."""

    t_ns: int
    """Time the leading axle passes x = 0 of the site [ns since epoch]."""
    passage_id: int
    """Unique id of the passage (idempotency key), e.g. 17."""
    consist: str
    """Consist name (config/vehicles.yaml), e.g. "manchester"."""
    speed_m_per_s: float
    """Train speed [m/s], > 0, e.g. 50.0."""
    direction: int = 1
    """+1 towards +x (the Down line's direction), -1 towards -x."""
    line: str = "down"
    """Track the train runs on: "down" or "up"."""
    axle_loads_n: tuple[float, ...] = ()
    """Static axle loads [N], leading axle first; empty = from the consist."""


def _passage_type_store() -> Any | None:
    """The typestore with crossover_twin_msgs when its TrainPassage definition is available."""
    try:
        from crossover_twin.io.bags import typestore

        store = typestore()
    except Exception:  # no msg_defs in this install: bags are written without passage events
        return None
    return store if PASSAGE_TYPE in store.fielddefs else None


class SiteBagWriter:
    """Write a site bag incrementally; it appears at ``path`` only when :meth:`close` succeeds.

    Call :meth:`write_samples` in roughly increasing time (blocks of a few seconds per sensor are
    fine), :meth:`write_passage` for known passages, then :meth:`close`. An exception inside a
    ``with`` block removes the partial bag.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        layout: SensorLayout,
        *,
        site: str | None = None,
        site_fingerprint: Mapping[str, Any] | None = None,
        compress: bool = True,
        custom_data: Mapping[str, str] | None = None,
        passage_events: bool = True,
    ) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f"{self.path}: output bag exists already (choose a new directory)")
        self.layout = layout
        self.layout_text = layout_to_yaml_text(layout, site, site_fingerprint)
        self._tmp_parent = self.path.parent / f".{self.path.name}.partial-{os.getpid()}"
        if self._tmp_parent.exists():
            shutil.rmtree(self._tmp_parent)
        self._tmp_parent.mkdir(parents=True)
        self._tmp = self._tmp_parent / self.path.name
        self._w = Writer(self._tmp, version=9, storage_plugin=StoragePlugin.MCAP)
        if compress:
            self._w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._w.set_custom_data("crossover_twin.site_bag_version", str(LAYOUT_VERSION))
        for k, v in (custom_data or {}).items():
            self._w.set_custom_data(k, str(v))
        self._w.open()
        from rosbags.typesys import Stores, get_typestore

        self._std = get_typestore(Stores.ROS2_JAZZY)
        self._conns: dict[str, Any] = {}
        for s in layout:
            self._conns[s.sensor_id] = self._w.add_connection(
                imu_topic(s.sensor_id), IMU_TYPE, typestore=self._std, offered_qos_profiles=[QOS_SENSOR]
            )
        self._layout_conn = self._w.add_connection(
            LAYOUT_TOPIC, STRING_TYPE, typestore=self._std, offered_qos_profiles=[QOS_LATCHED]
        )
        self._pstore = _passage_type_store() if passage_events else None
        self._pconn = None
        if self._pstore is not None:
            self._pconn = self._w.add_connection(
                PASSAGE_TOPIC, PASSAGE_TYPE, typestore=self._pstore, offered_qos_profiles=[QOS_EVENTS]
            )
        self._t_min: int | None = None
        self.skipped_passages = 0
        self.counts: dict[str, int] = {s.sensor_id: 0 for s in layout}

    @property
    def writes_passages(self) -> bool:
        """False when the TrainPassage type is not available here (events are then skipped)."""
        return self._pconn is not None

    def write_samples(self, sensor_id: str, stamp_ns: NDArray[np.int64], accel: NDArray[np.float64]) -> None:
        """Samples of one sensor: stamps [ns since epoch] and acceleration [m/s², (n,) z or (n, 3)]."""
        if sensor_id not in self._conns:
            raise BagError(f"{self.path}: sensor {sensor_id!r} is not in the layout")
        stamp_ns = np.asarray(stamp_ns, dtype=np.int64)
        if stamp_ns.size == 0:
            return
        if stamp_ns.min() < 0:
            raise BagError(
                f"{self.path}: {sensor_id}: stamp {int(stamp_ns.min())} ns is before 1970 (not allowed)"
            )
        rows = encode_imu(stamp_ns, sensor_id, accel)
        buf = memoryview(rows.tobytes())
        width = rows.shape[1]
        conn, write = self._conns[sensor_id], self._w.write
        for i, t in enumerate(stamp_ns.tolist()):
            write(conn, t, buf[i * width : (i + 1) * width])
        self.counts[sensor_id] += stamp_ns.size
        tmin = int(stamp_ns.min())
        self._t_min = tmin if self._t_min is None else min(self._t_min, tmin)

    def write_interleaved(self, blocks: Mapping[str, tuple[NDArray[np.int64], NDArray[np.float64]]]) -> None:
        """Samples of several sensors for one time block, written in time order."""
        enc, ts, who, idx = [], [], [], []
        for k, (sid, (t, a)) in enumerate(blocks.items()):
            if sid not in self._conns:
                raise BagError(f"{self.path}: sensor {sid!r} is not in the layout")
            t = np.asarray(t, dtype=np.int64)
            if t.size == 0:
                continue
            if t.min() < 0:
                raise BagError(f"{self.path}: {sid}: stamp {int(t.min())} ns is before 1970 (not allowed)")
            enc.append((sid, encode_imu(t, sid, a)))
            ts.append(t)
            who.append(np.full(t.size, len(enc) - 1))
            idx.append(np.arange(t.size))
            self.counts[sid] += t.size
            del k
        if not ts:
            return
        t_all, w_all, i_all = np.concatenate(ts), np.concatenate(who), np.concatenate(idx)
        order = np.argsort(t_all, kind="stable")
        bufs = [(self._conns[sid], memoryview(r.tobytes()), r.shape[1]) for sid, r in enc]
        write = self._w.write
        for t, w, i in zip(t_all[order].tolist(), w_all[order].tolist(), i_all[order].tolist(), strict=True):
            conn, buf, width = bufs[w]
            write(conn, t, buf[i * width : (i + 1) * width])
        tmin = int(t_all.min())
        self._t_min = tmin if self._t_min is None else min(self._t_min, tmin)

    def write_passage(self, ev: PassageEvent) -> None:
        if self._pconn is None or self._pstore is None:
            self.skipped_passages += 1
            return
        cls = self._pstore.types[PASSAGE_TYPE]
        header = self._pstore.types["std_msgs/msg/Header"]
        time_t = self._pstore.types["builtin_interfaces/msg/Time"]
        sec, nsec = divmod(int(ev.t_ns), 1_000_000_000)
        msg = cls(
            header=header(stamp=time_t(sec=sec, nanosec=nsec), frame_id="site"),
            passage_id=int(ev.passage_id),
            consist=ev.consist,
            speed_m_per_s=float(ev.speed_m_per_s),
            direction=int(ev.direction),
            line=ev.line,
            axle_loads_n=np.asarray(ev.axle_loads_n, dtype=np.float64),
        )
        self._w.write(self._pconn, int(ev.t_ns), self._pstore.serialize_cdr(msg, PASSAGE_TYPE))

    def close(self) -> Path:
        """Write the latched layout, finalise the MCAP and metadata, add sensors.yaml, move in place."""
        std = self._std
        t0 = self._t_min if self._t_min is not None else 0
        msg = std.types[STRING_TYPE](data=self.layout_text)
        self._w.write(self._layout_conn, t0, std.serialize_cdr(msg, STRING_TYPE))
        self._w.close()
        atomic_write_text(self._tmp / SENSORS_YAML, self.layout_text)
        os.chmod(self._tmp / SENSORS_YAML, 0o644)
        if self.path.exists():
            self.abort()
            raise BagError(f"{self.path}: output bag appeared while writing (not overwritten)")
        os.replace(self._tmp, self.path)
        shutil.rmtree(self._tmp_parent, ignore_errors=True)
        return self.path

    def abort(self) -> None:
        try:
            self._w.close()
        except Exception:  # the partial bag is removed either way
            pass
        shutil.rmtree(self._tmp_parent, ignore_errors=True)

    def __enter__(self) -> SiteBagWriter:
        return self

    def __exit__(self, exc_type: object, *rest: object) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def write_site_bag(
    path: str | os.PathLike[str],
    layout: SensorLayout,
    streams: Mapping[str, tuple[NDArray[np.int64], NDArray[np.float64]]],
    passages: Iterable[PassageEvent] = (),
    *,
    site: str | None = None,
    site_fingerprint: Mapping[str, Any] | None = None,
    block_s: float = 5.0,
    compress: bool = True,
) -> Path:
    """Write a whole campaign held in memory: ``{sensor_id: (stamp_ns, accel)}``."""
    with SiteBagWriter(path, layout, site=site, site_fingerprint=site_fingerprint, compress=compress) as w:
        t_lo = min((int(t[0]) for t, _ in streams.values() if len(t)), default=0)
        t_hi = max((int(t[-1]) for t, _ in streams.values() if len(t)), default=0)
        step = int(block_s * 1e9)
        cuts = {
            sid: np.searchsorted(np.asarray(t), np.arange(t_lo, t_hi + step + 1, step))
            for sid, (t, _) in streams.items()
        }
        n_blocks = (t_hi - t_lo) // step + 1
        for b in range(int(n_blocks)):
            blk = {}
            for sid, (t, a) in streams.items():
                i0, i1 = cuts[sid][b], cuts[sid][b + 1]
                if i1 > i0:
                    blk[sid] = (np.asarray(t)[i0:i1], np.asarray(a)[i0:i1])
            w.write_interleaved(blk)
        for ev in passages:
            w.write_passage(ev)
    return Path(path)


# --- reading ------------------------------------------------------------------------------------


@dataclass
class SiteBag:
    """A site bag in memory, ready for :mod:`crossover_twin.core.processing`."""

    path: Path
    layout: SensorLayout
    layout_source: str
    """``"sensors.yaml"`` or ``"/site/sensor_layout"``."""
    t0_ns: int
    """Time origin of :attr:`streams` [ns since epoch] (the earliest sample)."""
    streams: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]]
    """Per sensor in the layout: (time [s] from ``t0_ns``, z acceleration [m/s², up, gravity in])."""
    passages: list[PassageEvent] = field(default_factory=list)
    issues: dict[str, Any] = field(default_factory=dict)
    """What was odd in the bag (never silently ignored): unknown_topics, sensors_not_in_layout,
    sensors_without_data, out_of_order, clock_jumps_backward, clock_jumps_forward (gaps > 1 s),
    duplicate_stamps, frame_id_mismatch, layout_mismatch, nan_samples (NaN or inf), undecodable."""
    site: str | None = None
    """The site name the layout was written for (``site`` of sensors.yaml), if recorded."""
    site_fingerprint: dict[str, Any] | None = None
    """The fingerprint of that site's bearer layout (io/site_check.py), if recorded."""


def _check_metadata(path: Path) -> None:
    """metadata.yaml must parse and name only files inside the bag directory (no ``..``, no ``/``)."""
    src = str(path / "metadata.yaml")
    try:
        text = (path / "metadata.yaml").read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise BagError(f"{src}: cannot read ({type(exc).__name__})") from None
    doc = parse_yaml(text, src, BagError)
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise BagError(f"{src}: rosbag2_bagfile_information = {type(info).__name__} is not allowed "
                       "(allowed: a mapping)")
    names = [("relative_file_paths", p) for p in info.get("relative_file_paths") or []]
    names += [("files.path", f.get("path")) for f in info.get("files") or [] if isinstance(f, dict)]
    for fld, name in names:
        if not isinstance(name, str) or not name or name != Path(name).name or name in (".", ".."):
            raise BagError(
                f"{src}: {fld} = {shown(name)} is not allowed (allowed: a file name inside the bag directory)"
            )


def _open(path: Path) -> Reader:
    if not path.exists():
        raise BagError(f"{path}: bag does not exist")
    if not path.is_dir():
        raise BagError(f"{path}: a site bag is a rosbag2 directory (metadata.yaml + .mcap), not a file")
    if not (path / "metadata.yaml").is_file():
        hint = (
            " (an interrupted recording? `crossover-twin record --recover` rebuilds it)"
            if any(path.glob("*.mcap"))
            else ""
        )
        raise BagError(f"{path}: not a rosbag2 directory, metadata.yaml is missing{hint}")
    _check_metadata(path)
    try:
        r = Reader(path)
        r.open()
    except Exception as exc:
        raise BagError(
            f"{path}: cannot open bag: {' '.join(str(exc).split()) or type(exc).__name__}"
        ) from None
    return r


def _layout_from_topic(r: Reader, path: Path) -> str | None:
    conns = [c for c in r.connections if c.topic == LAYOUT_TOPIC and c.msgtype == STRING_TYPE]
    if not conns:
        return None
    from rosbags.typesys import Stores, get_typestore

    std = get_typestore(Stores.ROS2_JAZZY)
    text = None
    for _, _, raw in r.messages(connections=conns):
        text = std.deserialize_cdr(raw, STRING_TYPE).data  # latest wins
    return text


def _read_imu_bulk(path: Path, imu_conns: Mapping[int, tuple[str, Any]],
                   slow: Callable[[bytes], tuple[int, float, str] | None]) -> dict[str, ImuSamples] | None:
    """The wanted Imu channels read chunk by chunk (:func:`read_imu_channels`), or None when the
    bag is not one indexed MCAP file with one Imu channel per sensor (then read per message)."""
    try:
        from rosbags.rosbag2.storage_mcap import decompress
    except ImportError:
        return None
    meta = path / "metadata.yaml"
    doc = parse_yaml(meta.read_text(encoding="utf-8"), str(meta), BagError)
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        return None
    files = [f for f in info.get("relative_file_paths") or [] if isinstance(f, str)]
    if len(files) != 1 or not files[0].endswith(".mcap") or not (path / files[0]).is_file():
        return None
    want = {c.topic: sid for sid, c in imu_conns.values()}
    if len(want) != len(imu_conns):
        return None  # a sensor on two connections: the message reader merges them
    with open(path / files[0], "rb") as fh:
        try:
            summary = read_summary(fh)
        except (ValueError, struct.error, UnicodeDecodeError):
            return None
    if summary is None:
        return None
    channels: dict[int, str] = {}
    for cid, (topic, encoding, schema_id) in summary.channels.items():
        if topic in want:
            if encoding != "cdr" or summary.schemas.get(schema_id) != IMU_TYPE:
                return None
            channels[cid] = want[topic]
    if len(channels) != len(want):
        return None
    return read_imu_channels(path / files[0], channels, slow, decompress)


def _read_imu_messages(r: Reader, imu_conns: Mapping[int, tuple[str, Any]],
                       slow: Callable[[bytes], tuple[int, float, str] | None],
                       per_message: bool) -> dict[str, ImuSamples]:
    """The wanted Imu samples through the rosbags reader, message by message; decoded in blocks
    of equal layout by array reads (:func:`decode_imu_rows`), or each with ``slow`` when
    ``per_message``."""
    out = {sid: ImuSamples() for sid, _ in imu_conns.values()}
    pending: dict[str, list[bytes]] = {sid: [] for sid in out}

    def drain(sid: str) -> None:
        raws = pending[sid]
        if not raws:
            return
        s = out[sid]
        total = imu_layout(sid)[1]
        log = np.zeros(len(raws), dtype=np.int64)
        if not per_message and all(len(x) == total for x in raws):
            buf = np.frombuffer(b"".join(raws), dtype=np.uint8)
            decode_imu_rows(buf, np.arange(len(raws), dtype=np.int64) * total, sid, slow, s, log)
        else:
            ts, zs = [], []
            for raw in raws:
                m = slow(raw)
                if m is None:
                    s.undecodable += 1
                    continue
                if m[2] != sid:
                    s.frame_mismatch += 1
                ts.append(m[0])
                zs.append(m[1])
            s.stamp_ns.append(np.asarray(ts, dtype=np.int64))
            s.accel_z.append(np.asarray(zs, dtype=np.float64))
        pending[sid] = []

    conns = [c for _, c in imu_conns.values()]
    if conns:
        by_id = {cid: sid for cid, (sid, _) in imu_conns.items()}
        for c, _, raw in r.messages(connections=conns):
            sid = by_id[c.id]
            lst = pending[sid]
            lst.append(bytes(raw))
            if len(lst) >= 20000:
                drain(sid)
        for sid in pending:
            drain(sid)
    return out


def read_site_bag(
    path: str | os.PathLike[str], *, sensors: Iterable[str] | None = None, per_message: bool = False
) -> SiteBag:
    """Read a site bag (layout, sample streams, passage events), reporting every oddity.

    ``sensors``: read only these sensor ids (default: every sensor in the layout).
    The Imu samples are read chunk by chunk into arrays (:mod:`crossover_twin.io.imu_bulk`);
    ``per_message`` reads and decodes them one message at a time with the generic CDR decoder
    instead (the reference the bulk read is tested and timed against; same result).
    """
    path = Path(path)
    r = _open(path)
    try:
        return _read(r, path, sensors, per_message)
    except TwinError:
        raise
    except Exception as exc:
        raise BagError(
            f"{path}: bag is corrupt or truncated: {' '.join(str(exc).split()) or type(exc).__name__}"
        ) from None
    finally:
        r.close()


def _read(r: Reader, path: Path, only: Iterable[str] | None, per_message: bool = False) -> SiteBag:
    issues: dict[str, Any] = {}
    file_text = None
    f = path / SENSORS_YAML
    if f.is_file():
        try:
            file_text = f.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):
            raise BagError(f"{f}: cannot read the sensor layout") from None
    topic_text = _layout_from_topic(r, path)
    if file_text is None and topic_text is None:
        raise BagError(
            f"{path}: no sensor layout: {SENSORS_YAML} is missing and the bag has no {LAYOUT_TOPIC} topic"
        )
    if file_text is not None:
        layout = layout_from_yaml_text(file_text, str(f))
        source = SENSORS_YAML
        if topic_text is not None:
            try:
                other = layout_from_yaml_text(topic_text, LAYOUT_TOPIC)
                if other != layout:
                    issues["layout_mismatch"] = (
                        f"{LAYOUT_TOPIC} differs from {SENSORS_YAML}; {SENSORS_YAML} used"
                    )
            except ConfigError as exc:
                issues["layout_mismatch"] = f"{LAYOUT_TOPIC} is invalid ({exc}); {SENSORS_YAML} used"
    else:
        assert topic_text is not None
        layout = layout_from_yaml_text(topic_text, f"{path}:{LAYOUT_TOPIC}")
        source = LAYOUT_TOPIC
        issues["layout_source"] = f"{SENSORS_YAML} missing; layout taken from {LAYOUT_TOPIC}"

    wanted = set(layout.ids) if only is None else set(only) & set(layout.ids)
    imu_conns, unknown, not_in_layout, passage_conns = {}, {}, set(), []
    for c in r.connections:
        sid = sensor_id_of(c.topic)
        if sid is not None:
            if c.msgtype != IMU_TYPE:
                unknown[c.topic] = c.msgtype
            elif sid not in layout:
                not_in_layout.add(sid)
            elif sid in wanted:
                imu_conns[c.id] = (sid, c)
        elif c.topic == LAYOUT_TOPIC and c.msgtype == STRING_TYPE:
            continue
        elif c.topic == PASSAGE_TOPIC and c.msgtype == PASSAGE_TYPE:
            passage_conns.append(c)
        else:
            unknown[c.topic] = c.msgtype
    if unknown:
        issues["unknown_topics"] = dict(sorted(unknown.items()))
    if not_in_layout:
        issues["sensors_not_in_layout"] = sorted(not_in_layout)

    from rosbags.typesys import Stores, get_typestore

    std = get_typestore(Stores.ROS2_JAZZY)

    def slow(raw: bytes) -> tuple[int, float, str] | None:
        try:
            m = std.deserialize_cdr(raw, IMU_TYPE)
        except Exception:  # one bad message is counted, not fatal
            return None
        return (int(m.header.stamp.sec) * 1_000_000_000 + int(m.header.stamp.nanosec),
                float(m.linear_acceleration.z), str(m.header.frame_id))

    samples = None if per_message else _read_imu_bulk(path, imu_conns, slow)
    if samples is None:
        samples = _read_imu_messages(r, imu_conns, slow, per_message)
    parts = {sid: list(zip(s.stamp_ns, s.accel_z, strict=True)) for sid, s in samples.items()}
    mismatch = {sid: s.frame_mismatch for sid, s in samples.items() if s.frame_mismatch}
    undecodable = {sid: s.undecodable for sid, s in samples.items() if s.undecodable}

    streams_ns: dict[str, tuple[NDArray[np.int64], NDArray[np.float64]]] = {}
    ooo, jumps, nans, dups, fwd = {}, {}, {}, {}, {}
    for sid, blocks in parts.items():
        if not blocks:
            continue
        t = np.concatenate([b[0] for b in blocks])
        a = np.concatenate([b[1] for b in blocks])
        n_nan = int(np.count_nonzero(~np.isfinite(a)))
        if n_nan:
            nans[sid] = n_nan
        d = np.diff(t)
        n_back = int(np.count_nonzero(d < 0))
        big_back = int(np.count_nonzero(d < -1_000_000_000))
        n_dup = int(np.count_nonzero(d == 0))
        if n_dup:
            dups[sid] = n_dup
        n_fwd = int(np.count_nonzero(d > 1_000_000_000))
        if n_fwd:
            fwd[sid] = n_fwd
        if big_back:
            # A clock that jumped back: keep arrival order; the processing drops what goes backwards.
            jumps[sid] = big_back
        elif n_back:
            ooo[sid] = n_back
            o = np.argsort(t, kind="stable")
            t, a = t[o], a[o]
        streams_ns[sid] = (t, a)
    for k, v in (
        ("out_of_order", ooo),
        ("clock_jumps_backward", jumps),
        ("clock_jumps_forward", fwd),
        ("duplicate_stamps", dups),
        ("nan_samples", nans),
        ("frame_id_mismatch", mismatch),
        ("undecodable", undecodable),
    ):
        if v:
            issues[k] = v
    missing = sorted(wanted - set(streams_ns))
    if missing:
        issues["sensors_without_data"] = missing

    passages: list[PassageEvent] = []
    if passage_conns:
        pstore = _passage_type_store()
        if pstore is None:
            issues["passages_skipped"] = f"{PASSAGE_TYPE} definition not available here"
        else:
            for _, t_ns, raw in r.messages(connections=passage_conns):
                try:
                    m = pstore.deserialize_cdr(raw, PASSAGE_TYPE)
                except Exception:  # a bad event is reported, the samples are still usable
                    issues["undecodable_passages"] = issues.get("undecodable_passages", 0) + 1
                    continue
                passages.append(
                    PassageEvent(
                        int(t_ns),
                        int(m.passage_id),
                        str(m.consist),
                        float(m.speed_m_per_s),
                        int(m.direction),
                        str(m.line),
                        tuple(float(x) for x in np.asarray(m.axle_loads_n)),
                    )
                )

    t0 = min((int(v[0][0]) for v in streams_ns.values() if v[0].size), default=0)
    streams = {sid: ((t - t0) * 1e-9, a) for sid, (t, a) in streams_ns.items()}
    site, fingerprint = site_record_from_yaml_text(
        file_text if file_text is not None else str(topic_text), SENSORS_YAML
    )
    return SiteBag(path, layout, source, t0, streams, passages, issues, site, fingerprint)
