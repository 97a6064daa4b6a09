"""Tables out of any twin or site bag, for notebooks and for ``crossover-twin analyze``.

>>> from crossover_twin.analysis import open_bag
>>> bag = open_bag("bags/examples/site_example")
>>> bag.topics()                 # name, type, count, rate_hz, first/last stamp
>>> bag.passages()               # id, t_s, line, speed, consist, n_axles
>>> bag.bearer_deflections()     # passage, line, bearer, side, peak_mm, source
>>> bag.degradation_states()     # t_s, revision, source, counts, entries
>>> bag.calibration_errors()     # t_s, step, name, mean_abs_error_pct, rms_error_mm

Three kinds of bag are understood, and a bag may be several at once:

* **site bags** (DESIGN §6: ``/site/sensors/<id>/imu`` + sensors.yaml): bearer deflections are
  the measured ones, processed by :mod:`crossover_twin.core.processing` exactly as the calibrator
  does (band-pass, double integration, passage and axle detection, datum); passages come from
  ``/site/train_passage`` when present, else from the detection;
* **twin recordings** (``crossover-twin up --record``): passages from ``/site/train_passage``,
  model bearer deflections from ``/twin/bearer_motion`` (peak movement from the position at the
  first sample, i.e. before the train arrives), plus the measured ones when the recording also
  holds emulated sensor streams;
* **run logs** (:mod:`crossover_twin.analysis.runlog`, ``twin_log`` of the demo):
  ``/twin/degradation`` and ``/twin/calibration_report`` over time.

A table is a :class:`Table`: named numpy columns of equal length, with ``.to_csv()``,
``.rows()``, ``.to_records()`` (a numpy structured array) and ``.to_pandas()`` when pandas is
installed (it is not a dependency). Lengths and deflections in tables are mm, speeds m/s, times
s from the bag's first message (``TwinBag.start_ns``), as the column names say. Deflection is
positive downwards.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from crossover_twin.errors import BagError
from crossover_twin.io import bags as _bags
from crossover_twin.nodes import topics as T

__all__ = ["Table", "TwinBag", "open_bag"]

_IMU_TYPE = "sensor_msgs/msg/Imu"
# TrainPassage.direction of a detected passage's travel direction (SpeedEstimate.direction):
# +1 towards +x (the Down line's direction), -1 towards -x, 0 unknown.
_DIRECTION_SIGN = {"down": 1, "up": -1}


# --- the table ------------------------------------------------------------------------------


class Table:
    """Columns of equal length, in order. ``t["speed_m_per_s"]`` is a numpy array."""

    def __init__(self, columns: Mapping[str, Sequence[Any] | np.ndarray], name: str = "table") -> None:
        self.name = name
        self.columns: dict[str, np.ndarray] = {}
        n: int | None = None
        for k, v in columns.items():
            a = np.asarray(v)
            if a.dtype.kind == "U" and a.size == 0:
                a = a.astype(object)
            if a.ndim != 1:
                raise ValueError(f"column {k!r} of {name} is not one-dimensional (shape {a.shape})")
            if n is not None and a.size != n:
                raise ValueError(f"column {k!r} of {name} has {a.size} rows, the others {n}")
            n = a.size
            self.columns[k] = a
        self._n = n or 0

    @classmethod
    def from_rows(cls, rows: Sequence[Mapping[str, Any]], names: Sequence[str], name: str = "table") -> Table:
        return cls({k: [r[k] for r in rows] for k in names}, name)

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, col: str) -> np.ndarray:
        return self.columns[col]

    def __contains__(self, col: object) -> bool:
        return col in self.columns

    @property
    def names(self) -> list[str]:
        return list(self.columns)

    def rows(self) -> list[dict[str, Any]]:
        """One dict per row, with plain Python values (JSON-ready; NaN stays NaN)."""
        cols = {k: v.tolist() for k, v in self.columns.items()}
        return [{k: cols[k][i] for k in cols} for i in range(self._n)]

    def __iter__(self) -> Iterator[dict[str, Any]]:
        return iter(self.rows())

    def where(self, mask: np.ndarray) -> Table:
        """The rows where ``mask`` is True."""
        return Table({k: v[mask] for k, v in self.columns.items()}, self.name)

    def to_records(self) -> np.ndarray:
        """A numpy structured array (text columns as fixed-width unicode)."""
        dt = []
        for k, v in self.columns.items():
            if v.dtype == object:
                width = max((len(str(x)) for x in v), default=1)
                dt.append((k, f"U{max(width, 1)}"))
            else:
                dt.append((k, v.dtype))
        out = np.empty(self._n, dtype=dt)
        for k, v in self.columns.items():
            out[k] = v.astype(str) if v.dtype == object else v
        return out

    def to_csv(self, path: str | os.PathLike[str] | None = None) -> str:
        """CSV text (header + rows); also written atomically to ``path`` when given."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(self.names)
        for r in self.rows():
            w.writerow(["" if isinstance(v, float) and math.isnan(v) else v for v in r.values()])
        text = buf.getvalue()
        if path is not None:
            from crossover_twin.io.atomic import atomic_write_text

            atomic_write_text(path, text)
        return text

    def to_pandas(self) -> Any:
        """A pandas DataFrame (needs pandas, which crossover_twin does not depend on)."""
        try:
            import pandas as pd
        except ImportError:
            raise BagError(
                "to_pandas() needs pandas (pip install pandas); use .to_records() or .to_csv()"
            ) from None
        return pd.DataFrame(self.columns)

    def format(self, max_rows: int = 20) -> str:
        """A plain-text rendering (what ``print(table)`` shows)."""

        def cell(v: Any) -> str:
            if isinstance(v, float):
                return "nan" if math.isnan(v) else f"{v:.4g}"
            return str(v)

        rows = self.rows()
        shown = rows[:max_rows]
        body = [[cell(r[k]) for k in self.names] for r in shown]
        widths = [max([len(k)] + [len(b[i]) for b in body]) for i, k in enumerate(self.names)]
        lines = ["  ".join(k.ljust(w) for k, w in zip(self.names, widths, strict=True))]
        lines += ["  ".join(c.ljust(w) for c, w in zip(b, widths, strict=True)) for b in body]
        if len(rows) > max_rows:
            lines.append(f"... {len(rows) - max_rows} more rows")
        if not rows:
            lines.append("(no rows)")
        return "\n".join(lines)

    def __repr__(self) -> str:
        return f"<{self.name}: {self._n} rows>\n{self.format()}"


# --- the bag --------------------------------------------------------------------------------


@dataclass(frozen=True)
class _TopicStats:
    name: str
    msgtype: str
    count: int
    first_ns: int
    last_ns: int


def open_bag(path: str | os.PathLike[str]) -> TwinBag:
    """Open a rosbag2 directory (MCAP storage) for analysis; one-line BagError if it cannot be.

    The ``.mcap`` file of a bag directory opens its directory. A bare ``.mcap`` without
    ``metadata.yaml`` opens too, but without measured deflections (the site chain needs the bag
    directory with its sensor layout)."""
    p = Path(path)
    if p.is_file() and p.suffix == ".mcap" and (p.parent / "metadata.yaml").is_file():
        p = p.parent
    return TwinBag(p)


class TwinBag:
    """One bag, read lazily; each table is computed once and cached."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._info = _bags.bag_topics(self.path)  # raises the one-line BagError on a bad bag
        self._types = {t.name: t.msgtype for t in self._info}

    # ---- what is in it
    @property
    def topic_names(self) -> list[str]:
        return [t.name for t in self._info]

    def has(self, topic: str) -> bool:
        return any(t.name == topic and t.count > 0 for t in self._info)

    @property
    def imu_topics(self) -> list[str]:
        return [t.name for t in self._info if t.msgtype == _IMU_TYPE and T.sensor_id_of(t.name)]

    @property
    def kinds(self) -> list[str]:
        """Which kinds of content the bag holds: "site" (sensor streams), "twin" (model
        topics of the node graph), "runlog" (calibration reports/degradation only)."""
        out = []
        if self.imu_topics:
            out.append("site")
        if self.has(T.BEARER_MOTION) or self.has(T.WHEEL_RAIL_FORCES) or self.has(T.TRACK_STATE):
            out.append("twin")
        if self.has(T.CALIBRATION_REPORT) and "twin" not in out:
            out.append("runlog")
        return out

    @cached_property
    def _stats(self) -> list[_TopicStats]:
        fast = _indexed_stats(self.path)
        if fast is not None:
            return [_TopicStats(t.name, t.msgtype, *fast.get(t.name, (0, 0, 0))) for t in self._info]
        return self._scanned_stats()

    def _scanned_stats(self) -> list[_TopicStats]:
        """Count and first/last log time per topic by reading every message (no MCAP index)."""
        first: dict[str, int] = {}
        last: dict[str, int] = {}
        count: dict[str, int] = {}
        for topic, _type, t_ns, _raw in _bags.read_raw(self.path):
            if topic not in first:
                first[topic] = t_ns
            last[topic] = t_ns
            count[topic] = count.get(topic, 0) + 1
        return [
            _TopicStats(t.name, t.msgtype, count.get(t.name, 0), first.get(t.name, 0), last.get(t.name, 0))
            for t in self._info
        ]

    @cached_property
    def start_ns(self) -> int:
        """Log time of the first message [ns since epoch] (0 for an empty bag)."""
        firsts = [s.first_ns for s in self._stats if s.count]
        return min(firsts) if firsts else 0

    def _rel(self, t_ns: int) -> float:
        return (t_ns - self.start_ns) * 1e-9

    def _messages(self, topic: str) -> list[tuple[int, Any]]:
        if not self.has(topic):
            return []
        return [(t, m) for _, t, m in _bags.read_messages(self.path, [topic])]

    # ---- tables
    def _sample_rates(self) -> dict[str, float]:
        """Sample rate of each sensor topic of a site bag from its sample stamps [Hz]: one over
        the median step, so idle gaps between triggered records do not lower it."""
        if not (self.imu_topics and self._has_layout()):
            return {}
        import numpy as np

        from crossover_twin.io.site_bag import imu_topic

        sb, _ = self._processed
        out = {}
        for sid, (t, _a) in sb.streams.items():
            dt = np.diff(t)
            dt = dt[dt > 0]
            if dt.size:
                out[imu_topic(sid)] = 1.0 / float(np.median(dt))
        return out

    def topics(self) -> Table:
        """name, type, count, rate_hz, log_rate_hz, first/last stamp (first_s/last_s: from the
        bag start; first_ns/last_ns: log time since epoch). ``log_rate_hz`` is (count−1)/span of
        the log times (NaN for fewer than 2 messages); ``rate_hz`` is the same except for the
        sensor topics of a site bag, where it is the sample rate from the sample stamps (one
        over the median step: idle gaps between records do not count)."""
        rows = []
        samples = self._sample_rates()
        for s in self._stats:
            span = (s.last_ns - s.first_ns) * 1e-9
            rate = (s.count - 1) / span if s.count > 1 and span > 0 else math.nan
            rows.append(
                {
                    "name": s.name,
                    "type": s.msgtype,
                    "count": s.count,
                    "rate_hz": samples.get(s.name, rate),
                    "log_rate_hz": rate,
                    "first_s": self._rel(s.first_ns) if s.count else math.nan,
                    "last_s": self._rel(s.last_ns) if s.count else math.nan,
                    "first_ns": s.first_ns,
                    "last_ns": s.last_ns,
                }
            )
        return Table.from_rows(
            rows,
            ["name", "type", "count", "rate_hz", "log_rate_hz", "first_s", "last_s", "first_ns", "last_ns"],
            "topics",
        )

    @cached_property
    def _events(self) -> list[dict[str, Any]]:
        out = []
        for t_ns, m in self._messages(T.TRAIN_PASSAGE):
            stamp = int(m.header.stamp.sec) * 1_000_000_000 + int(m.header.stamp.nanosec)
            out.append(
                {
                    "passage_id": int(m.passage_id),
                    "stamp_ns": stamp or t_ns,
                    "log_ns": t_ns,
                    "consist": str(m.consist),
                    "speed_m_per_s": float(m.speed_m_per_s),
                    "direction": int(m.direction),
                    "line": str(m.line),
                    "n_loads": len(m.axle_loads_n),
                }
            )
        return out

    @cached_property
    def _processed(self) -> Any:
        """(SiteBag, SiteProcessor) of the sensor streams, processed as the calibrator does."""
        from crossover_twin.core.processing import SiteProcessor
        from crossover_twin.io.site_bag import read_site_bag

        sb = read_site_bag(self.path)
        sp = SiteProcessor(sb.layout)
        for sid, (t, a) in sb.streams.items():
            sp.feed(sid, t, a)
        sp.flush()
        return sb, sp

    @cached_property
    def _detected(self) -> list[dict[str, Any]]:
        """Detected passages: t_ns (start), ps (PassageResult), passage (the id of the nearest
        /site/train_passage event within 5 s, else the detection index)."""
        if not (self.imu_topics and self._has_layout()):
            return []
        sb, sp = self._processed
        out = []
        for ps in sp.passages:
            t = sb.t0_ns + int(ps.t_start_s * 1e9)
            pid = int(ps.index)
            if self._events:
                ev = min(self._events, key=lambda e: abs(e["stamp_ns"] - t))
                if abs(ev["stamp_ns"] - t) < 5e9:
                    pid = ev["passage_id"]
            out.append({"t_ns": t, "ps": ps, "passage": pid})
        return out

    def _has_layout(self) -> bool:
        if not self.path.is_dir():
            return False
        return (self.path / "sensors.yaml").is_file() or self.has(T.SENSOR_LAYOUT)

    def passages(self) -> Table:
        """One row per train passage: passage_id, t_s (from the bag start), line, speed_m_per_s,
        consist, direction, n_axles, n_axles_detected, source ("event": /site/train_passage;
        "detected": found in the sensor streams of a bag without events).

        direction: +1 towards +x, -1 towards -x (TrainPassage.direction); 0 for a detected
        passage whose direction the speed fit could not tell.

        n_axles: the number of axle loads in the event, else the consist's axle count
        (config/vehicles.yaml), else the detected count (-1: unknown). n_axles_detected: what the
        processing chain found in the sensor streams for the nearest detected passage within 5 s
        (-1 when the bag has no sensor streams or nothing was detected there)."""
        detected = self._detected
        rows = []
        if self._events:
            for ev in self._events:
                n_det = -1
                if detected:
                    near = min(detected, key=lambda d: abs(d["t_ns"] - ev["stamp_ns"]))
                    if abs(near["t_ns"] - ev["stamp_ns"]) < 5e9:
                        n_det = int(near["ps"].n_axles)
                n_axles = ev["n_loads"] or _consist_axles(ev["consist"])
                if n_axles < 0:
                    n_axles = n_det
                rows.append(
                    {
                        "passage_id": ev["passage_id"],
                        "t_s": self._rel(ev["stamp_ns"]),
                        "line": ev["line"],
                        "speed_m_per_s": ev["speed_m_per_s"],
                        "consist": ev["consist"],
                        "direction": ev["direction"],
                        "n_axles": n_axles,
                        "n_axles_detected": n_det,
                        "source": "event",
                    }
                )
        else:
            for d in detected:
                ps = d["ps"]
                rows.append(
                    {
                        "passage_id": int(ps.index),
                        "t_s": self._rel(d["t_ns"]),
                        "line": "",
                        "speed_m_per_s": float(ps.speed.speed_m_s),
                        "consist": "",
                        "direction": _DIRECTION_SIGN.get(ps.speed.direction, 0),
                        "n_axles": int(ps.n_axles),
                        "n_axles_detected": int(ps.n_axles),
                        "source": "detected",
                    }
                )
        rows.sort(key=lambda r: r["t_s"])
        names = [
            "passage_id",
            "t_s",
            "line",
            "speed_m_per_s",
            "consist",
            "direction",
            "n_axles",
            "n_axles_detected",
            "source",
        ]
        return Table.from_rows(rows, names, "passages")

    def bearer_deflections(self) -> Table:
        """One row per (passage, sensor or rail seat): passage, line, bearer, side, peak_mm
        (+ down), used, source, sensor_id.

        source "measured": the site chain's peak deflection of a sensor in a detected passage
        (``passage`` = the matching /site/train_passage id, else the detection index; ``used``
        False where a quality flag excludes it, as in the calibrator). source "model":
        /twin/bearer_motion, peak of (displacement − displacement at the first sample) per rail
        seat (``passage`` = passage_id)."""
        rows: list[dict[str, Any]] = []
        if self.imu_topics and self._has_layout():
            from crossover_twin.core.processing import EXCLUDING_FLAGS

            sb, _sp = self._processed
            spec = {s.sensor_id: s for s in sb.layout}
            for d in self._detected:
                ps = d["ps"]
                for sid, w in ps.windows.items():
                    s = spec[sid]
                    val = float(w.value("peak"))
                    used = bool(w.usable and math.isfinite(val) and not (set(w.flags) & EXCLUDING_FLAGS))
                    rows.append(
                        {
                            "passage": d["passage"],
                            "line": s.line,
                            "bearer": int(s.bearer),
                            "side": s.side,
                            "peak_mm": val * 1e3,
                            "used": used,
                            "source": "measured",
                            "sensor_id": sid,
                        }
                    )
        for _t, m in self._messages(T.BEARER_MOTION):
            ns, nseat = int(m.n_steps), int(m.n_seats)
            if ns == 0 or nseat == 0 or len(m.displacement_m) != ns * nseat:
                continue
            w = np.asarray(m.displacement_m, dtype=np.float64).reshape(ns, nseat)
            peak = (w - w[0]).max(axis=0)
            for j in range(nseat):
                rows.append(
                    {
                        "passage": int(m.passage_id),
                        "line": str(m.line[j]),
                        "bearer": int(m.bearer[j]),
                        "side": str(m.side[j]),
                        "peak_mm": float(peak[j]) * 1e3,
                        "used": True,
                        "source": "model",
                        "sensor_id": "",
                    }
                )
        return Table.from_rows(
            rows,
            ["passage", "line", "bearer", "side", "peak_mm", "used", "source", "sensor_id"],
            "bearer_deflections",
        )

    def degradation_states(self) -> Table:
        """One row per /twin/degradation message: t_s, revision, source, n_voids,
        n_connections, n_trackbed, n_usp, n_welds, entries (the non-trackbed entries in words,
        e.g. "void down 45 6ft 3 mm; connection 47 broken"), trackbed_mean_kN_per_mm."""
        rows = []
        for t_ns, m in self._messages(T.DEGRADATION):
            words = [f"void {v.line} {v.bearer} {v.side} {v.gap_m * 1e3:.3g} mm" for v in m.voids]
            for c in m.connections:
                if c.state == "explicit":
                    words.append(
                        f"connection {c.bearer} {c.vertical_n_per_m * 1e-6:.3g} MN/m "
                        f"{c.roll_nm_per_rad * 1e-6:.3g} MNm/rad"
                    )
                else:
                    words.append(f"connection {c.bearer} {c.state}")
            words += [f"usp {u.line} {u.bearer} {u.type}" for u in m.usp]
            words += [f"weld {w.line} {w.rail} x={w.x_m:.2f} m {w.depth_m * 1e3:.3g} mm" for w in m.welds]
            k = [float(t.k_n_per_m) for t in m.trackbed]
            rows.append(
                {
                    "t_s": self._rel(t_ns),
                    "revision": int(m.revision),
                    "source": str(m.source),
                    "n_voids": len(m.voids),
                    "n_connections": len(m.connections),
                    "n_trackbed": len(m.trackbed),
                    "n_usp": len(m.usp),
                    "n_welds": len(m.welds),
                    "entries": "; ".join(words),
                    "trackbed_mean_kN_per_mm": float(np.mean(k)) * 1e-6 if k else math.nan,
                }
            )
        return Table.from_rows(
            rows,
            [
                "t_s",
                "revision",
                "source",
                "n_voids",
                "n_connections",
                "n_trackbed",
                "n_usp",
                "n_welds",
                "entries",
                "trackbed_mean_kN_per_mm",
            ],
            "degradation_states",
        )

    def degradation_entries(self) -> Table:
        """The same messages in long form, one row per entry: t_s, revision, kind (void,
        connection, trackbed, usp, weld), line, bearer, side, value, unit, text."""
        rows = []
        for t_ns, m in self._messages(T.DEGRADATION):
            base = {"t_s": self._rel(t_ns), "revision": int(m.revision)}

            def add(
                kind: str,
                line: str,
                bearer: int,
                side: str,
                value: float,
                unit: str,
                text: str,
                base: dict[str, Any] = base,
            ) -> None:
                rows.append(
                    {
                        **base,
                        "kind": kind,
                        "line": line,
                        "bearer": bearer,
                        "side": side,
                        "value": value,
                        "unit": unit,
                        "text": text,
                    }
                )

            for v in m.voids:
                add("void", v.line, int(v.bearer), v.side, v.gap_m * 1e3, "mm", "")
            for c in m.connections:
                add(
                    "connection",
                    "",
                    int(c.bearer),
                    "",
                    float(c.vertical_n_per_m) * 1e-6,
                    "MN/m",
                    str(c.state),
                )
            for t in m.trackbed:
                add("trackbed", t.line, int(t.bearer), t.side, float(t.k_n_per_m) * 1e-6, "kN/mm", "")
            for u in m.usp:
                add("usp", u.line, int(u.bearer), "", math.nan, "", str(u.type))
            for w in m.welds:
                add("weld", w.line, -1, w.rail, float(w.depth_m) * 1e3, "mm", f"x={w.x_m:.3f} m")
        return Table.from_rows(
            rows,
            ["t_s", "revision", "kind", "line", "bearer", "side", "value", "unit", "text"],
            "degradation_entries",
        )

    def calibration_errors(self) -> Table:
        """One row per calibration step: t_s (first report that holds the step), step (0 =
        baseline), name, mean_abs_error_pct, rms_error_mm, n_full_solves, wall_s (values from
        the latest report holding the step)."""
        seen: dict[tuple[int, str], dict[str, Any]] = {}
        for t_ns, m in self._messages(T.CALIBRATION_REPORT):
            for i, s in enumerate(m.steps):
                key = (i, str(s.name))
                row = {
                    "t_s": self._rel(t_ns),
                    "step": i,
                    "name": str(s.name),
                    "mean_abs_error_pct": float(s.mean_abs_error_pct),
                    "rms_error_mm": float(s.rms_error_m) * 1e3,
                    "n_full_solves": int(s.n_full_solves),
                    "wall_s": float(s.wall_s),
                }
                if key in seen:
                    row["t_s"] = seen[key]["t_s"]
                seen[key] = row
        rows = sorted(seen.values(), key=lambda r: (r["t_s"], r["step"]))
        return Table.from_rows(
            rows,
            ["t_s", "step", "name", "mean_abs_error_pct", "rms_error_mm", "n_full_solves", "wall_s"],
            "calibration_errors",
        )

    def summary(self) -> dict[str, Any]:
        """Every table as JSON-ready rows (what ``analyze --json`` writes)."""
        return {
            "bag": str(self.path),
            "kinds": self.kinds,
            "start_ns": self.start_ns,
            "topics": self.topics().rows(),
            "passages": self.passages().rows(),
            "bearer_deflections": self.bearer_deflections().rows(),
            "degradation_states": self.degradation_states().rows(),
            "calibration_errors": self.calibration_errors().rows(),
        }


def _indexed_stats(path: Path) -> dict[str, tuple[int, int, int]] | None:
    """{topic: (count, first_ns, last_ns)} from the MCAP summary and message indexes, without
    reading the messages (a 50 MB bag in ~0.1 s instead of ~20 s). None when the bag is not a
    single indexed MCAP file (then the caller reads every message)."""
    files = sorted(path.glob("*.mcap")) if path.is_dir() else []
    if len(files) != 1:
        return None
    try:
        from mcap.reader import make_reader
        from mcap.records import MessageIndex
        from mcap.stream_reader import StreamReader

        with files[0].open("rb") as fh:
            summ = make_reader(fh).get_summary()
            if summ is None or summ.statistics is None or not summ.chunk_indexes:
                return None

            def times(offset: int) -> list[int]:
                fh.seek(offset)
                rec = next(StreamReader(fh, skip_magic=True).records)
                if not isinstance(rec, MessageIndex):
                    raise ValueError("not a message index")
                return [int(t) for t, _ in rec.records]

            by_start = sorted(summ.chunk_indexes, key=lambda c: c.message_start_time)
            by_end = sorted(summ.chunk_indexes, key=lambda c: c.message_end_time, reverse=True)
            out: dict[str, tuple[int, int, int]] = {}
            for cid, ch in summ.channels.items():
                n = int(summ.statistics.channel_message_counts.get(cid, 0))
                if n == 0:
                    out[ch.topic] = (0, 0, 0)
                    continue
                first = last = None
                for ci in by_start:  # chunks may overlap in time: stop once none can be earlier
                    if first is not None and ci.message_start_time > first:
                        break
                    if cid in ci.message_index_offsets:
                        t = min(times(ci.message_index_offsets[cid]))
                        first = t if first is None else min(first, t)
                for ci in by_end:
                    if last is not None and ci.message_end_time < last:
                        break
                    if cid in ci.message_index_offsets:
                        t = max(times(ci.message_index_offsets[cid]))
                        last = t if last is None else max(last, t)
                if first is None or last is None:
                    return None
                out[ch.topic] = (n, first, last)
            return out
    except Exception:  # any surprise in the index: fall back to reading the messages
        return None


def _consist_axles(name: str) -> int:
    """Axles of a consist in the shipped vehicles file (-1 if unknown)."""
    try:
        from crossover_twin.io.vehicles import get_consist

        c = get_consist(name)
    except Exception:  # an unknown consist name in someone else's bag is not an error here
        return -1
    return int(sum(v.n_axles() for v in c.vehicles))
