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
  counted twice. A passage with no event (or one without a consist) is identified from the
  array as ``calibrate`` does (io/traffic.py: its axle spacing matched to the consists of
  ``vehicles_file``, else its measured spacing); one whose axles the array does not resolve
  takes ``default_consist``, or is left out if that is "". Each calibration logs, per
  passage, its train and how it was found (event, matched, measured, assumed).
* End of run: the streaming detector closes a passage only when every sensor has been quiet
  for a while (or the next train comes). When no Imu sample has arrived for ``idle_close_s``
  (wall time), the open windows are closed (``SiteProcessor.flush``), so the last passage of a
  run is processed and calibrated without waiting for another train. A window closed this way
  while still active is flagged ``truncated_window`` (as at the end of a bag).
* Calibration: after every ``calibrate_every`` new passages,
  :func:`crossover_twin.api.calibrate_campaign` runs on the last ``max_passages`` of them
  (``auto`` adds effects, ``initial_degradation`` is its starting state, ``dynamic`` the mode of
  the dynamic correction as ``calibrate --dynamic``, its choice logged; the model is ``site``
  cropped as track_simulator's) in a worker process
  (:class:`CalibrationWorker`), so the Imu callbacks keep being served and a shutdown
  (SIGINT / SIGTERM) ends a calibration in progress at once: the worker is killed at the
  signal, and the process ends within :data:`STOP_WITHIN_S` of it even when its main thread is
  busy (processing a passage, a numba compile, DDS teardown; nodes/graph.py ``StopWatch``).
  Its ``final_state`` goes out on ``/twin/degradation`` (transient_local, reliable, latest
  wins) with ``revision`` = 1 + the highest revision seen on ``/twin/degradation`` or
  ``/twin/track_state`` (a restarted calibrator never goes back),
  ``source`` = ``calibrator: passages <ids>``; the report (steps with error per step, ranked
  diagnosis) goes out on ``/twin/calibration_report`` with the same revision. A calibration
  that fails (or cannot start) is logged and nothing is published that was not computed; its
  outcome, failed or not, goes out at once on ``topics.CALIBRATION_STATUS``
  (``conversions.CalibrationStatus``: the passages, ok, revision, the one-line reason), so the
  launcher waiting for it goes on instead of waiting out its timeout.
* With ``bag`` set, that site bag is processed the same way at start (``read_site_bag``) and
  its passages join the calibration set.

Parameters: ``bag`` (""), ``poll_period_s`` (0.5), ``site`` ("default"), ``crop_x0_m`` /
``crop_x1_m`` (0/0 = whole site), ``calibrate_every`` (1; 0 = never calibrate),
``max_passages`` (10), ``auto`` (True), ``dynamic`` ("auto": on | off | auto),
``initial_degradation`` (""), ``default_consist`` (""),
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
import multiprocessing as mp
import os
import signal
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from crossover_twin_msgs.msg import CalibrationReport, DegradationState, TrackState, TrainPassage
from rclpy.node import Node
from sensor_msgs.msg import Imu
from std_msgs.msg import String

from crossover_twin.core import degradation as dg
from crossover_twin.core.calibration.forward import AxleTrain
from crossover_twin.core.layout import SiteLayout
from crossover_twin.core.processing import PassageResult, SiteProcessor, process_streams
from crossover_twin.core.sensors.layout import SensorLayout
from crossover_twin.errors import TwinError
from crossover_twin.io.degradation import load_degradation
from crossover_twin.io.site_bag import layout_from_yaml_text, read_site_bag
from crossover_twin.io.traffic import passage_notes
from crossover_twin.io.vehicles import axle_train
from crossover_twin.nodes import conversions as cv
from crossover_twin.nodes import qos, topics
from crossover_twin.nodes.graph import spin_node
from crossover_twin.nodes.params import declare_spec
from crossover_twin.nodes.track_simulator import site_layout

#: seconds from SIGINT / SIGTERM within which the calibrator's process has ended, whatever its
#: main thread is doing (nodes/graph.py StopWatch); the launcher waits longer before SIGTERM
STOP_WITHIN_S = 1.0


def describe(p: PassageResult) -> str:
    """One log line for a processed passage (peaks in mm, + down)."""
    parts = []
    for sid in sorted(p.windows):
        w = p.windows[sid]
        flags = f"[{','.join(w.flags)}]" if w.flags else ""
        parts.append(f"{sid}={w.peak_m * 1e3:.3f}{flags}")
    return (f"passage {p.index}: t {p.t_start_s:.2f}-{p.t_end_s:.2f} s, speed {p.speed.speed_m_s:.2f} m/s "
            f"({p.speed.direction}), {p.n_axles} axles; peak mm: {' '.join(parts)}")



def _calibrate(meas: Any, site: SiteLayout, init: dg.DegradationState | None, auto: bool,
               trains: dict[str, AxleTrain], dynamic: str = "auto") -> dict[str, Any]:
    """One calibration, as the picklable summary the node publishes (``dynamic``: the mode of
    the dynamic correction, as ``calibrate --dynamic``)."""
    from crossover_twin.api import calibrate_campaign

    t0 = time.perf_counter()
    loop = calibrate_campaign(meas, site, init, auto=auto, trains=trains, dynamic=dynamic)
    state = loop.final_state
    state.validate(site)
    return {"state": state, "steps": [s.as_dict() for s in loop.steps],
            "diagnosis": [c.as_dict() for c in loop.diagnosis[:12]],
            "added": [(e.get("effect"), e.get("bearers"), e.get("side"))
                      for s in loop.steps for e in s.effects_added],
            "dynamic": str(loop.dynamic.get("said", "")),
            "wall_s": time.perf_counter() - t0}


def _worker_main(conn: Any) -> None:
    """The worker process: calibrations in, summaries (or one-line errors) out, until the pipe
    closes. SIGINT is the node's to handle: the node terminates this process."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        import ctypes

        try:  # die with the node, even when it is SIGKILLed (PR_SET_PDEATHSIG)
            ctypes.CDLL(None).prctl(1, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        try:
            out: tuple[bool, Any] = (True, _calibrate(*job))
        except (TwinError, ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
            out = (False, f"{type(exc).__name__}: {exc}")
        try:
            conn.send(out)
        except (BrokenPipeError, OSError):
            return


class CalibrationWorker:
    """One persistent worker process (spawned, so no DDS state is forked) that runs the
    calibrations; :meth:`stop` terminates it, mid-calibration too."""

    def __init__(self) -> None:
        self._proc: Any = None
        self._conn: Any = None
        self.busy = False
        self.started_pid = 0
        """pid of the worker process started last (0: none yet)."""

    def submit(self, job: tuple[Any, ...]) -> None:
        if self._proc is None or not self._proc.is_alive():
            ctx = mp.get_context("spawn")
            self._conn, child = ctx.Pipe()
            self._proc = ctx.Process(target=_worker_main, args=(child,), name="calibrate", daemon=True)
            self._proc.start()
            child.close()
            self.started_pid = int(self._proc.pid)
        self._conn.send(job)
        self.busy = True

    def result(self) -> tuple[bool, Any] | None:
        """(ok, summary or error text) once the calibration is done; None while it runs."""
        if not self.busy:
            return None
        try:
            if self._conn.poll():
                self.busy = False
                out: tuple[bool, Any] = self._conn.recv()
                return out
        except (EOFError, OSError):
            pass
        else:
            if self._proc.is_alive():
                return None
        self.busy = False
        code = self._proc.exitcode
        self._proc = None
        how = (f"signal {-code} ({signal.Signals(-code).name})" if code is not None and code < 0
               else f"exit code {code}")
        return False, f"the calibration worker process died ({how})"

    def kill_now(self) -> None:
        """SIGKILL the worker process, from any thread (a calibration in progress is dropped)."""
        proc = self._proc
        if proc is not None and proc.pid:
            try:
                os.kill(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass

    def stop(self) -> None:
        if self._proc is not None and self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(1.0)
            if self._proc.is_alive():
                self._proc.kill()
                self._proc.join(1.0)
        if self._conn is not None:
            self._conn.close()
        self._proc = self._conn = None
        self.busy = False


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
        par = declare_spec(self, "calibrator")
        period = par["poll_period_s"]
        self.calibrate_every = par["calibrate_every"]
        self.max_passages = par["max_passages"]
        self.match_window_s = par["match_window_s"]
        self.idle_close_s = par["idle_close_s"]
        self.auto = bool(par["auto"])
        self.dynamic = str(par["dynamic"])
        self.default_consist = par["default_consist"]
        self.vehicles_file = par["vehicles_file"] or None
        self.site: SiteLayout = site_layout(par["site"], par["crop_x0_m"], par["crop_x1_m"])
        init = par["initial_degradation"]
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
        self._library: dict[str, AxleTrain] | None = None
        self._worker = CalibrationWorker()
        self._job_ids: list[int | None] = []

        self.pub_deg = self.create_publisher(DegradationState, topics.DEGRADATION, qos.STATE)
        self.pub_report = self.create_publisher(CalibrationReport, topics.CALIBRATION_REPORT, qos.STATE)
        self.pub_status = self.create_publisher(String, topics.CALIBRATION_STATUS, qos.EVENTS)
        self.create_subscription(String, topics.SENSOR_LAYOUT, self.on_layout, qos.STATE)
        self.create_subscription(TrainPassage, topics.TRAIN_PASSAGE, self.on_passage, qos.EVENTS)
        self.create_subscription(DegradationState, topics.DEGRADATION, self.on_degradation, qos.STATE)
        self.create_subscription(TrackState, topics.TRACK_STATE, self.on_track_state, qos.STATE)
        self.create_timer(period, self.poll)
        bag = par["bag"]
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
        # no consist event: the train is identified from the array when the calibration starts
        consist = ev.consist if ev is not None and ev.consist else ""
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
        if (not self._worker.busy and self.calibrate_every > 0 and self.n_new >= self.calibrate_every
                and self.calib_set):
            self._start()

    # --- calibration --------------------------------------------------------------------------

    def _train(self, consist: str) -> AxleTrain:
        if consist not in self._trains:
            self._trains[consist] = axle_train(consist, self.vehicles_file)
        return self._trains[consist]

    def _campaign(self, passages: list[PassageResult], consists: list[str], lines: list[str],
                  speeds: list[float]) -> Any:
        """The passages' measurements with each train from its event's consist, else identified
        from the array as ``calibrate`` does (io/traffic.py), and the indices of the passages
        kept: a passage the array does not resolve takes ``default_consist``, or is left out
        when that is ""."""
        from crossover_twin.core.calibration.forward import intercity_train
        from crossover_twin.core.track.assembly import build_track
        from crossover_twin.io.traffic import passage_campaign
        from crossover_twin.io.vehicles import axle_trains

        assert self.calib_layout is not None
        if self._library is None:
            self._library = axle_trains(self.vehicles_file)
        default = self._train(self.default_consist) if self.default_consist else intercity_train(4)
        library = {default.name: default, **self._library}
        return passage_campaign(passages, self.calib_layout, lambda: build_track(self.site), consists,
                                lines, speeds, library, default, resolve=self._train,
                                keep_assumed=bool(self.default_consist))

    def _status(self, ids: list[int | None], ok: bool, reason: str = "") -> None:
        """The outcome of one calibration for the launcher (``topics.CALIBRATION_STATUS``)."""
        self.pub_status.publish(String(data=cv.calibration_status_text(
            cv.CalibrationStatus(tuple(ids), ok, self.revision, reason))))

    def _start(self) -> None:
        if self.calib_layout is None:
            return
        ids = [c[2] for c in self.calib_set]
        passages = [c[0] for c in self.calib_set]
        names = [c[1] for c in self.calib_set]
        lines = [c[3] for c in self.calib_set]
        speeds = [c[4] for c in self.calib_set]
        try:
            data, kept = self._campaign(passages, names, lines, speeds)
            for j in sorted(set(range(len(passages))) - set(kept)):
                self.get_logger().warning(
                    f"processed passage {passages[j].index}: no train_passage event within "
                    f"{self.match_window_s} s, the array resolved no axle spacing and no default_consist: "
                    "not calibrated on")
            ids, passages = [ids[j] for j in kept], [passages[j] for j in kept]
            meas, trains = data.meas, data.traffic.trains
            for line in passage_notes(data.traffic, [int(p.index) for p in passages],
                                      ["?" if i is None else str(i) for i in ids]):
                self.get_logger().info(line)
        except (TwinError, ValueError) as exc:
            self.get_logger().error(f"calibration not started: {exc}")
            self.n_new = 0
            self._status(ids, False, f"not started: {exc}")
            return
        self.n_new = 0
        if not np.any(np.isfinite(meas.peak)):
            why = f"none of the {len(passages)} passages has a usable value (all windows flagged)"
            self.get_logger().warning(f"calibration not started: {why}")
            self._status(ids, False, f"not started: {why}")
            return
        self._job_ids = ids
        n_event = sum(1 for q in meas.passages if q.speed_source == "event")
        self.get_logger().info(f"calibrating on {len(passages)} passages (ids {self._job_ids}; speeds: "
                               f"{n_event} from the passage events, {len(meas.passages) - n_event} "
                               "from the sensor array)")
        pid = self._worker.started_pid
        self._worker.submit((meas, self.site, self.init_state, self.auto, trains, self.dynamic))
        if self._worker.started_pid != pid:
            self.get_logger().info(f"calibration worker process pid {self._worker.started_pid}")

    def _collect(self) -> None:
        out = self._worker.result()
        if out is None:
            return
        ok, res = out
        if not ok:
            self.get_logger().error(f"calibration failed: {res}")
            self._status(self._job_ids, False, str(res))
            return
        state, steps, wall = res["state"], res["steps"], res["wall_s"]
        self.n_calibrations += 1
        self.revision += 1
        ids = ",".join("?" if i is None else str(i) for i in self._job_ids)
        source = f"calibrator: passages {ids}"
        report = {"steps": steps, "diagnosis": res["diagnosis"],
                  "final": {"mean_abs_error_pct": steps[-1]["mean_abs_error_pct"] if steps else math.nan}}
        self.pub_deg.publish(cv.degradation_to_msg(state, self.revision, source))
        self.pub_report.publish(cv.calibration_report_to_msg(report, self.revision))
        self._status(self._job_ids, True)
        errs = " -> ".join(f"{s['mean_abs_error_pct']:.2f}" for s in steps)
        self.get_logger().info(
            f"calibration {self.n_calibrations}: degradation revision {self.revision} published "
            f"({len(state.trackbed)} trackbed, {len(state.voids)} voids, "
            f"{len(state.connections)} connections; "
            f"effects {res['added']}), "
            f"mean |error| % {errs}, {wall:.1f} s")
        if res.get("dynamic"):
            self.get_logger().info(str(res["dynamic"]))

    def stop_now(self) -> None:
        """At SIGINT / SIGTERM, from the stop watcher's thread: the calibration is dropped."""
        self._worker.kill_now()

    def destroy_node(self) -> None:
        self._worker.stop()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    spin_node("calibrator", Calibrator, args, stop_within_s=STOP_WITHIN_S)


if __name__ == "__main__":
    main()
