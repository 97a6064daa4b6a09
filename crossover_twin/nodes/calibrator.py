"""calibrator: ingests the bearer sensor streams, processes every passage, calibrates the
site model on them and publishes the DegradationState the twin runs on.

* ``/site/sensor_layout`` (latched): the layout; one ``/site/sensors/<id>/imu`` subscription
  per sensor is made from it (a new layout replaces the processor and drops the passages
  processed with the old one). A layout with sensors on bearers that are not in the
  calibrator's site (parameters ``site``, ``crop_x0_m``, ``crop_x1_m``) is rejected with an
  error: the calibrator would otherwise calibrate a different site than track_simulator runs.
* Imu samples are buffered per sensor and fed to
  :class:`~crossover_twin.core.processing.SiteProcessor` every ``poll_period_s`` (the chain's
  results do not depend on the chunking). Every passage it closes is logged (speed from the
  array, axles, per sensor the peak deflection in mm with its quality flags) and matched to a
  ``/site/train_passage`` event (nearest stamp within ``match_window_s``; its consist gives
  the axle loads). A passage whose event id was already used is a duplicate and is not
  counted twice; a passage with no event takes ``default_consist`` (or is skipped if "").
* End of run: the streaming detector closes a passage only when every sensor has been quiet
  for a while (or the next train comes). When no Imu sample has arrived for ``idle_close_s``
  (wall time), the open windows are closed (``SiteProcessor.flush``), so the last passage of a
  run is processed and calibrated without waiting for another train. A window closed this way
  while still active is flagged ``truncated_window`` (as at the end of a bag).
* Calibration: after every ``calibrate_every`` new passages,
  :func:`crossover_twin.core.diagnosis.api.calibrate_campaign` runs on the last
  ``max_passages`` of them (``auto`` adds effects, ``initial_degradation`` is its starting
  state; the model is ``site`` cropped as track_simulator's) in a worker thread, so the Imu
  callbacks keep being served. Its ``final_state`` goes out on ``/twin/degradation``
  (transient_local, reliable, latest wins) with ``revision`` = 1 + the highest revision seen
  on ``/twin/degradation`` or ``/twin/track_state`` (a restarted calibrator never goes back),
  ``source`` = ``calibrator: passages <ids>``; the report (steps with error per step, ranked
  diagnosis) goes out on ``/twin/calibration_report`` with the same revision. A calibration
  that fails is logged; nothing is published that was not computed.
* With ``bag`` set, that site bag is processed the same way at start (``read_site_bag``) and
  its passages join the calibration set.

Parameters: ``bag`` (""), ``poll_period_s`` (0.5), ``site`` ("default"), ``crop_x0_m`` /
``crop_x1_m`` (0/0 = whole site), ``calibrate_every`` (1; 0 = never calibrate),
``max_passages`` (10), ``auto`` (True), ``initial_degradation`` (""), ``default_consist`` (""),
``vehicles_file`` (""), ``match_window_s`` (30.0), ``idle_close_s`` (5.0; 0 = off),
``force_site`` (False: a ``bag`` whose sensors.yaml does not fit ``site`` is rejected with an
error, io/site_check.py).

Counters for tests and the launcher: ``n_calibrations``, ``used_passage_ids``, ``revision``.

Restarts: the calibrator keeps no state file. A restarted calibrator learns the current
revision from the latched ``/twin/degradation`` / ``/twin/track_state`` (so it never publishes
an older revision) and calibrates on the passages it processes from then on; the passages
before the restart are not re-counted (their Imu samples are gone). A launcher that wants the
calibration of the LAST passage of a run in its recording must wait, after that passage's
samples are out, for a ``/twin/calibration_report`` with a new ``degradation_revision``
(``idle_close_s`` + the calibration time; 1.2 s on the plain test track).
"""

from __future__ import annotations

import math
import time
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np
from crossover_twin_msgs.msg import CalibrationReport, DegradationState, TrackState, TrainPassage
from rclpy.node import Node
from sensor_msgs.msg import Imu
from std_msgs.msg import String

from crossover_twin.core import degradation as dg
from crossover_twin.core.calibration.forward import AxleTrain, intercity_train
from crossover_twin.core.layout import SiteLayout
from crossover_twin.core.processing import PassageResult, SiteProcessor, process_streams
from crossover_twin.core.sensors.layout import SensorLayout
from crossover_twin.errors import ConfigError, TwinError
from crossover_twin.io.degradation import load_degradation
from crossover_twin.io.site_bag import layout_from_yaml_text, read_site_bag
from crossover_twin.nodes import conversions as cv
from crossover_twin.nodes import qos, topics
from crossover_twin.nodes.graph import spin_node
from crossover_twin.nodes.track_simulator import site_layout


def describe(p: PassageResult) -> str:
    """One log line for a processed passage (peaks in mm, + down)."""
    parts = []
    for sid in sorted(p.windows):
        w = p.windows[sid]
        flags = f"[{','.join(w.flags)}]" if w.flags else ""
        parts.append(f"{sid}={w.peak_m * 1e3:.3f}{flags}")
    return (f"passage {p.index}: t {p.t_start_s:.2f}-{p.t_end_s:.2f} s, speed {p.speed.speed_m_s:.2f} m/s "
            f"({p.speed.direction}), {p.n_axles} axles; peak mm: {' '.join(parts)}")


def axle_train(consist: str, vehicles_file: str | None = None) -> AxleTrain:
    """The quasi-static AxleTrain of a consist: the campaigns' ``class91+Nxmk4`` names map to
    :func:`~crossover_twin.core.calibration.forward.intercity_train`; any other name is looked
    up in the vehicles file and its axles take the nominal static wheel loads (two per axle)."""
    if consist.endswith("xmk4"):
        try:
            n = int(consist.split("+")[-1].split("x")[0])
        except ValueError:
            n = -1
        t = intercity_train(n, loco=consist.startswith("class91+")) if n >= 0 else None
        if t is not None and t.name == consist:
            return t
    from crossover_twin.core.vehicle import build_train
    from crossover_twin.io.vehicles import get_consist

    c = get_consist(consist, vehicles_file)
    train = build_train(c)
    cess = np.nonzero(np.asarray(train.wheel_side) == 0)[0]
    offs = np.asarray(train.wheel_offset_m, dtype=np.float64)[cess]
    loads = [2.0 * c.vehicles[int(v)].static_wheel_load_N() for v in np.asarray(train.wheel_vehicle)[cess]]
    order = np.argsort(offs, kind="stable")
    o0 = float(offs.min())
    return AxleTrain(consist, tuple(float(offs[i] - o0) for i in order),
                     tuple(float(loads[i]) for i in order))


@dataclass(frozen=True)
class _Event:
    passage_id: int
    consist: str
    stamp_s: float
    line: str = "down"
    speed_m_s: float = float("nan")
    """The event's train speed [m/s]; the calibration uses it instead of the sensor array's
    estimate (NaN: unknown, the estimate is used)."""


class Calibrator(Node):
    """Live processing of the Imu streams, calibration, DegradationState out."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("calibrator", **kwargs)
        self.declare_parameter("bag", "")
        self.declare_parameter("poll_period_s", 0.5)
        self.declare_parameter("site", "default")
        self.declare_parameter("crop_x0_m", 0.0)
        self.declare_parameter("crop_x1_m", 0.0)
        self.declare_parameter("calibrate_every", 1)
        self.declare_parameter("max_passages", 10)
        self.declare_parameter("auto", True)
        self.declare_parameter("initial_degradation", "")
        self.declare_parameter("default_consist", "")
        self.declare_parameter("vehicles_file", "")
        self.declare_parameter("match_window_s", 30.0)
        self.declare_parameter("idle_close_s", 5.0)
        self.declare_parameter("force_site", False)
        period = float(self.get_parameter("poll_period_s").value)
        if not 0.0 < period <= 60.0:
            raise ConfigError(f"poll_period_s = {period} is not allowed (allowed: 0 to 60 s)")
        self.calibrate_every = int(self.get_parameter("calibrate_every").value)
        if not 0 <= self.calibrate_every <= 1000:
            raise ConfigError(f"calibrate_every = {self.calibrate_every} is not allowed (allowed: 0 to 1000)")
        self.max_passages = int(self.get_parameter("max_passages").value)
        if not 1 <= self.max_passages <= 1000:
            raise ConfigError(f"max_passages = {self.max_passages} is not allowed (allowed: 1 to 1000)")
        self.match_window_s = float(self.get_parameter("match_window_s").value)
        if not (math.isfinite(self.match_window_s) and self.match_window_s > 0.0):
            raise ConfigError(f"match_window_s = {self.match_window_s} is not allowed (allowed: > 0 s)")
        self.idle_close_s = float(self.get_parameter("idle_close_s").value)
        if not (math.isfinite(self.idle_close_s) and 0.0 <= self.idle_close_s <= 3600.0):
            raise ConfigError(f"idle_close_s = {self.idle_close_s} is not allowed (allowed: 0 to 3600 s)")
        self.auto = bool(self.get_parameter("auto").value)
        self.default_consist = str(self.get_parameter("default_consist").value or "")
        self.vehicles_file = str(self.get_parameter("vehicles_file").value or "") or None
        self.site: SiteLayout = site_layout(str(self.get_parameter("site").value),
                                            float(self.get_parameter("crop_x0_m").value),
                                            float(self.get_parameter("crop_x1_m").value))
        init = str(self.get_parameter("initial_degradation").value or "")
        self.init_state: dg.DegradationState | None = load_degradation(init, self.site) if init else None

        self.layout: SensorLayout | None = None
        self.calib_layout: SensorLayout | None = None
        """Layout of the passages in ``calib_set`` (the live layout, or the bag's)."""
        self.processor: SiteProcessor | None = None
        self.results: list[PassageResult] = []
        """Every passage closed by the processor (also those not calibrated on)."""
        # (passage, consist, passage id, line, event speed m/s or NaN)
        self.calib_set: list[tuple[PassageResult, str, int | None, str, float]] = []
        """(passage, consist, event id) of the passages the calibration uses, in time order."""
        self.used_passage_ids: set[int] = set()
        self.n_new = 0
        self.n_samples = 0
        self.n_out_of_order = 0
        self.n_calibrations = 0
        self.revision = 0
        self._events: list[_Event] = []
        self._subs: list[Any] = []
        self._buf: dict[str, tuple[list[float], list[float]]] = {}
        self._last: dict[str, float] = {}
        self._last_sample_wall = math.inf
        self._open_data = False
        self._trains: dict[str, AxleTrain] = {}
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="calibrate")
        self._job: Future[Any] | None = None
        self._job_ids: list[int | None] = []

        self.pub_deg = self.create_publisher(DegradationState, topics.DEGRADATION, qos.STATE)
        self.pub_report = self.create_publisher(CalibrationReport, topics.CALIBRATION_REPORT, qos.STATE)
        self.create_subscription(String, topics.SENSOR_LAYOUT, self.on_layout, qos.STATE)
        self.create_subscription(TrainPassage, topics.TRAIN_PASSAGE, self.on_passage, qos.EVENTS)
        self.create_subscription(DegradationState, topics.DEGRADATION, self.on_degradation, qos.STATE)
        self.create_subscription(TrackState, topics.TRACK_STATE, self.on_track_state, qos.STATE)
        self.create_timer(period, self.poll)
        bag = str(self.get_parameter("bag").value or "")
        if bag:
            self.process_bag(bag)

    # --- inputs -------------------------------------------------------------------------------

    def process_bag(self, path: str) -> None:
        try:
            sb = read_site_bag(path)
        except TwinError as exc:
            self.get_logger().error(f"bag {path}: {exc}")
            return
        if not bool(self.get_parameter("force_site").value):
            from crossover_twin.io.site import load_site
            from crossover_twin.io.site_check import check_bag_site

            try:
                check_bag_site(path, sb.layout, sb.site_fingerprint, self.site,
                               full_site=load_site(str(self.get_parameter("site").value)),
                               option="force_site:=true")
            except TwinError as exc:
                self.get_logger().error(f"bag rejected: {exc}")
                return
        if sb.issues:
            self.get_logger().warning(f"bag {path}: issues {sorted(sb.issues)}")
        # the bag's streams are on its own clock (s from t0_ns), its events too
        bag_events = [_Event(int(ev.passage_id), str(ev.consist or ""), (ev.t_ns - sb.t0_ns) * 1e-9,
                             str(ev.line or "down"), float(ev.speed_m_per_s)) for ev in sb.passages]
        live_events, self._events = self._events, bag_events
        self.calib_layout = sb.layout
        for p in process_streams(sb.layout, sb.streams):
            self.get_logger().info(f"bag {path}: {describe(p)}")
            self._accept(p)
        self._events = live_events

    def on_passage(self, msg: Any) -> None:
        try:
            p = cv.passage_from_msg(msg)
        except TwinError as exc:
            self.get_logger().error(f"train_passage dropped: {exc}")
            return
        if any(e.passage_id == p["passage_id"] for e in self._events):
            return
        self._events.append(_Event(p["passage_id"], p["consist"], p["stamp_ns"] * 1e-9, p["line"],
                                   p["speed_m_s"]))
        del self._events[:-1000]

    def on_degradation(self, msg: Any) -> None:
        self.revision = max(self.revision, int(msg.revision))

    def on_track_state(self, msg: Any) -> None:
        self.revision = max(self.revision, int(msg.degradation_revision))

    def on_layout(self, msg: Any) -> None:
        try:
            layout = layout_from_yaml_text(msg.data, topics.SENSOR_LAYOUT)
        except TwinError as exc:
            self.get_logger().error(f"sensor_layout rejected: {exc}")
            return
        if self.layout is not None and layout == self.layout:
            return
        known = {(b.line, b.number) for b in self.site.bearers}
        missing = sorted({(s.line, s.bearer) for s in layout} - known)
        if missing:
            # e.g. `up --site X` given to bearer_sensors but not to the calibrator: calibrating
            # another site's bearers would publish a state that does not describe this one
            more = " ..." if len(missing) > 5 else ""
            self.get_logger().error(
                f"sensor_layout rejected: sensors on bearers {missing[:5]}{more} "
                f"are not in the calibrator's site {self.site.name!r} (set its site / crop_x0_m / crop_x1_m "
                "as track_simulator's)")
            return
        for s in self._subs:
            self.destroy_subscription(s)
        if self.calib_layout is not None:
            self.calib_set.clear()
            self.n_new = 0
        self.layout, self.processor = layout, SiteProcessor(layout)
        self.calib_layout = layout
        self._buf = {s.sensor_id: ([], []) for s in layout}
        self._subs = [self.create_subscription(Imu, topics.imu_topic(s.sensor_id),
                                               lambda m, sid=s.sensor_id: self.on_imu(sid, m), qos.SENSOR)
                      for s in layout]
        self.get_logger().info(f"sensor layout: {len(layout)} sensors")

    def on_imu(self, sensor_id: str, msg: Any) -> None:
        t = cv.stamp_to_ns(msg.header.stamp) * 1e-9
        last = self._last.get(sensor_id, -np.inf)
        if t <= last:  # out of order or duplicate: dropped and counted, never fed back in time
            self.n_out_of_order += 1
            return
        self._last[sensor_id] = t
        tb, ab = self._buf[sensor_id]
        tb.append(t)
        ab.append(float(msg.linear_acceleration.z))
        self.n_samples += 1
        self._last_sample_wall = time.monotonic()
        self._open_data = True

    # --- processing ---------------------------------------------------------------------------

    def _match(self, p: PassageResult) -> _Event | None:
        lo, hi = p.t_start_s - self.match_window_s, p.t_end_s + self.match_window_s
        mid = 0.5 * (p.t_start_s + p.t_end_s)
        near = [e for e in self._events if lo <= e.stamp_s <= hi]
        return min(near, key=lambda e: abs(e.stamp_s - mid)) if near else None

    def _accept(self, p: PassageResult) -> None:
        self.results.append(p)
        ev = self._match(p)
        if ev is not None and ev.passage_id in self.used_passage_ids:
            self.get_logger().info(f"passage {ev.passage_id} already counted: ignored")
            return
        consist = ev.consist if ev is not None and ev.consist else self.default_consist
        if not consist:
            self.get_logger().warning(f"processed passage {p.index}: no train_passage event within "
                                      f"{self.match_window_s} s and no default_consist: not calibrated on")
            return
        if ev is not None:
            self.used_passage_ids.add(ev.passage_id)
        self.calib_set.append((p, consist, ev.passage_id if ev is not None else None,
                               ev.line if ev is not None else "down",
                               ev.speed_m_s if ev is not None else float("nan")))
        del self.calib_set[:-self.max_passages]
        self.n_new += 1

    def poll(self) -> None:
        self._collect()
        if self.processor is not None:
            for sid, (tb, ab) in self._buf.items():
                if tb:
                    self.processor.feed(sid, np.asarray(tb), np.asarray(ab))
                    tb.clear()
                    ab.clear()
            closed = self.processor.poll()
            if (not closed and self._open_data and self.idle_close_s > 0.0
                    and time.monotonic() - self._last_sample_wall > self.idle_close_s):
                closed = self.processor.flush()
                self._open_data = False
                if closed:
                    self.get_logger().info(f"no Imu sample for {self.idle_close_s} s: open passages closed")
            for p in closed:
                self.get_logger().info(describe(p) + f" ({self.n_samples} samples so far, "
                                       f"{self.n_out_of_order} out of order)")
                self._accept(p)
        if (self._job is None and self.calibrate_every > 0 and self.n_new >= self.calibrate_every
                and self.calib_set):
            self._start()

    # --- calibration --------------------------------------------------------------------------

    def _train(self, consist: str) -> AxleTrain:
        if consist not in self._trains:
            self._trains[consist] = axle_train(consist, self.vehicles_file)
        return self._trains[consist]

    def _start(self) -> None:
        from crossover_twin.core.calibration.data import from_passages
        from crossover_twin.core.diagnosis.api import calibrate_campaign

        if self.calib_layout is None:
            return
        passages = [c[0] for c in self.calib_set]
        names = [c[1] for c in self.calib_set]
        lines = [c[3] for c in self.calib_set]
        speeds = [c[4] for c in self.calib_set]
        try:
            trains = {n: self._train(n) for n in set(names)}
            meas = from_passages(passages, self.calib_layout, names, lines=lines,
                                 cross_line=len(set(lines)) == 1, speeds=speeds)
        except (TwinError, ValueError) as exc:
            self.get_logger().error(f"calibration not started: {exc}")
            self.n_new = 0
            return
        self.n_new = 0
        if not np.any(np.isfinite(meas.peak)):
            self.get_logger().warning(f"calibration not started: none of the {len(passages)} passages has a "
                                      "usable value (all windows flagged)")
            return
        self._job_ids = [c[2] for c in self.calib_set]
        site, init, auto = self.site, self.init_state, self.auto

        def work() -> Any:
            t0 = time.perf_counter()
            loop = calibrate_campaign(meas, site, init, auto=auto, trains=trains)
            return loop, time.perf_counter() - t0

        n_event = sum(1 for q in meas.passages if q.speed_source == "event")
        self.get_logger().info(f"calibrating on {len(passages)} passages (ids {self._job_ids}; speeds: "
                               f"{n_event} from the passage events, {len(meas.passages) - n_event} "
                               "from the sensor array)")
        self._job = self._pool.submit(work)

    def _collect(self) -> None:
        job = self._job
        if job is None or not job.done():
            return
        self._job = None
        try:
            loop, wall = job.result()
            state = loop.final_state
            state.validate(self.site)
        except (TwinError, ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
            self.get_logger().error(f"calibration failed: {exc}")
            return
        self.n_calibrations += 1
        self.revision += 1
        ids = ",".join("?" if i is None else str(i) for i in self._job_ids)
        source = f"calibrator: passages {ids}"
        steps = [s.as_dict() for s in loop.steps]
        report = {"steps": steps, "diagnosis": [c.as_dict() for c in loop.diagnosis[:12]],
                  "final": {"mean_abs_error_pct": steps[-1]["mean_abs_error_pct"] if steps else math.nan}}
        self.pub_deg.publish(cv.degradation_to_msg(state, self.revision, source))
        self.pub_report.publish(cv.calibration_report_to_msg(report, self.revision))
        errs = " -> ".join(f"{s['mean_abs_error_pct']:.2f}" for s in steps)
        added = [e for s in loop.steps for e in s.effects_added]
        self.get_logger().info(
            f"calibration {self.n_calibrations}: degradation revision {self.revision} published "
            f"({len(state.trackbed)} trackbed, {len(state.voids)} voids, "
            f"{len(state.connections)} connections; "
            f"effects {[(e.get('effect'), e.get('bearers'), e.get('side')) for e in added]}), "
            f"mean |error| % {errs}, {wall:.1f} s")

    def destroy_node(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    spin_node("calibrator", Calibrator, args)


if __name__ == "__main__":
    main()
