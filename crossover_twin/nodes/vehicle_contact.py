"""vehicle_contact: the train on an equivalent track, and the coupling iteration of a passage.

* ``/twin/track_state`` (latched): the composite stiffness per rail seat; the equivalent track
  (:func:`~crossover_twin.core.solver.cosim.equivalent_track_model`) is fitted to it once per
  TrackState, at the first passage that needs it.
* ``/site/train_passage`` (events): a new passage id is queued (a repeated id is ignored, so a
  replayed or duplicated event is not computed twice); passages run one at a time. The train
  (consist from ``vehicles_file``) runs on the equivalent track
  (:class:`~crossover_twin.core.solver.cosim.VehicleSide`) and its contact forces go out on
  ``/twin/wheel_rail_forces`` (iteration 0).
* ``/twin/rail_deflection`` for the current passage and iteration: the iterate's interface
  residual (:func:`~crossover_twin.core.solver.cosim.interface_residual`: the detailed rail
  deflection under the wheels against the rail the wheels ran on here) is computed, logged and
  sent with the next iteration, which is computed with that deflection. When the residual and
  the force change are below ``tolerance`` (converged) or ``max_iterations`` is reached, the
  same forces go out again marked FINAL (bit 31 of ``iteration``, :mod:`.conversions`) with
  their own residual, and the deflection answering them (track_simulator re-uses its
  integration of those forces) closes the passage.

A passage of the same consist at the same speed as an earlier one starts from where that
one's coupling ended (its per-wheel correction: ``VehicleSide.first_guess(warm)``, kept in
memory for the last 8 such pairs): on the same revision, with its forces as the reference of
the first guess's force change, so a repeated passage converges after one run of each half;
after a revision change, the correction alone (at least one more iteration). A restarted
vehicle_contact has no such memory and starts that passage cold; an answer track_simulator
cached for the warm first guess then gives one inconsistent correction, which the later
iterations (answered afresh) correct, and the passage's result carries its own residual.

Revisions change only between passages: a passage runs every iteration on the TrackState it
started on (a TrackState arriving meanwhile waits for the next passage), and its forces carry
that degradation revision, on which track_simulator integrates the detailed track. A deflection
answered on another revision (track_simulator no longer holds the passage's) is not used: the
passage is run again from its first guess once the TrackState of that revision is here.

Only forward passages on the Down line are computed (as the core solvers); others are logged
and skipped. A failing solve is logged and the passage dropped; the node keeps running.

Restarts and idempotency (passage ids): the passage ids seen, the queue and the passage in
progress are kept in a state file (YAML, written atomically on every change: keys ``seen``
— the last 1000 ids —, ``pending`` — a list of ``{passage_id, consist, speed_m_s, direction,
line, stamp_ns}``, the one in progress first — and ``done``). A restarted vehicle_contact
reloads it, so a passage in progress when it was killed is run again from its first guess (the
deterministic solve gives the same forces) and a passage already done or queued is not
counted twice. Under ``crossover-twin up`` a restarted vehicle_contact starts nothing until
the launcher's go-ahead names its pid (``nodes/graph.LaunchGate`` on the track state): before
that its forces writer may not have matched the recorder yet. While waiting for
track_simulator's answer it re-sends the current forces every
``answer_timeout_s`` (a restarted track_simulator answers them; one that already answered
re-sends its cached answer). Path: parameter ``state_file``; "" =
``$CROSSOVER_TWIN_RUN_DIR/vehicle_contact.state.yaml`` when that variable is set, else no
file; "none" = never. The run directory must be per run (see track_simulator): a state file
from an earlier run would re-run its pending passages and ignore the new run's ids as seen.

The site (parameters ``site``, ``crop_x0_m``, ``crop_x1_m``: the same as track_simulator's).
When it is set, the equivalent track takes the site (``equivalent_track_model(site_detail=
"line")``: the running-rail sections with their zone factors — switch and crossing: the rail
mass and bending stiffness under the wheel, which set the impact forces —, the line's bearers
and joints as on site and the diverging rails; trackbed fitted to the TrackState) and, with
``sandc_excitation`` (default true), the train runs over the S&C
wheel trajectories of the site (switch transfer, wing-rail dip, nose:
:func:`~crossover_twin.core.solver.passage.site_excitation_for`, exactly the excitation the
fused passage uses; the degradation's weld dips are NOT included: vehicle_contact sees only the
TrackState). ``site`` "" = neither (plain 56E1 rails, no S&C excitation: the session-2 graph).
The site is read once, at the first passage.

Parameters: ``vehicles_file`` ("" = config/vehicles.yaml), ``dt_s`` (1e-4), ``tolerance`` (0.01),
``max_iterations`` (6), ``record_interval_s`` (1e-3), ``state_file`` (""), ``answer_timeout_s``
(60.0; 0 = never re-send), ``site`` (""), ``crop_x0_m`` (0.0), ``crop_x1_m`` (0.0; x1 <= x0:
the whole site), ``sandc_excitation`` (true), ``equivalent_detail`` ("line"; "joints" or
"rails" fit faster and agree less seat by seat: see ``equivalent_track_model``).
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import yaml
from crossover_twin_msgs.msg import RailDeflection, TrackState, TrainPassage, WheelRailForces
from rclpy.node import Node

from crossover_twin.core import degradation as dg
from crossover_twin.core.excitation import Excitation
from crossover_twin.core.layout import SiteLayout
from crossover_twin.core.solver.cosim import (
    CosimOptions,
    EquivalentTrack,
    MovingForces,
    VehicleSide,
    WarmStart,
    equivalent_track_model,
)
from crossover_twin.core.track.model import TrackModel
from crossover_twin.core.vehicle import build_train
from crossover_twin.core.vehicle.model import TrainModel
from crossover_twin.errors import ConfigError, TwinError
from crossover_twin.io.atomic import atomic_write_text
from crossover_twin.io.vehicles import get_consist
from crossover_twin.nodes import conversions as cv
from crossover_twin.nodes import qos, topics
from crossover_twin.nodes.graph import LaunchGate, spin_node
from crossover_twin.nodes.params import declare_spec
from crossover_twin.nodes.track_simulator import default_state_file, read_state_doc, site_layout


def site_inputs(site: str, crop: tuple[float, float] = (0.0, 0.0), sandc: bool = True,
                welds: tuple[dg.WeldDip, ...] = ()) -> tuple[SiteLayout, Excitation]:
    """(layout, excitation) of the vehicle side for ``site`` cropped to ``crop`` (x1 <= x0: all):
    the layout whose running-rail sections the equivalent track takes, and the wheels'
    excitation — the S&C trajectories of the site when ``sandc`` plus the Down-line ``welds``
    (exactly :func:`~crossover_twin.core.solver.passage.site_excitation_for` of the site with
    those weld dips, as the fused passage and ``cosimulate`` use)."""
    from crossover_twin.core.solver.passage import site_excitation_for
    from crossover_twin.core.track.assembly import build_track
    from crossover_twin.nodes.track_simulator import site_layout

    layout = site_layout(site, *crop)
    track = build_track(layout)
    if welds:
        track = track.with_degradation(dg.DegradationState(welds=tuple(welds)))
    return layout, site_excitation_for(track, use_sandc=sandc)


def weld_excitation(x_min: float, x_max: float, welds: tuple[dg.WeldDip, ...]) -> Excitation | None:
    """The Down-line weld dips alone over [x_min, x_max] (m), for a vehicle side without a site;
    None when there is none."""
    from crossover_twin.core.excitation import site_excitation
    from crossover_twin.core.solver.passage import down_weld_rows

    rows = down_weld_rows(welds)
    return site_excitation(x_min - 1.0, x_max + 1.0, welds=rows) if rows else None


@dataclass
class _Active:
    passage_id: int
    vehicle: VehicleSide
    forces: MovingForces
    final: bool
    started: float
    revision: int
    residuals: list[float] = field(default_factory=list)
    passage: dict[str, Any] = field(default_factory=dict)
    sent: float = 0.0


class VehicleContact(Node):
    """Runs the vehicle half of every passage and drives the coupling iteration."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("vehicle_contact", **kwargs)
        par = declare_spec(self, "vehicle_contact")
        self.site = par["site"]
        self.crop = (par["crop_x0_m"], par["crop_x1_m"])
        if self.site:  # a crop that keeps no bearer is one line now, not at the first passage
            site_layout(self.site, *self.crop)
        self.sandc = bool(par["sandc_excitation"])
        self.detail = par["equivalent_detail"]
        self.layout: SiteLayout | None = None
        self.excitation: Excitation | None = None
        self._site_loaded = False
        self.welds: tuple[dg.WeldDip, ...] = ()  # of the latest TrackState (its degradation)
        self._x_range = (0.0, 0.0)  # seats of the latest TrackState [m]
        self.vehicles_file = par["vehicles_file"] or None
        self.answer_timeout_s = par["answer_timeout_s"]
        self.state_file = default_state_file(par["state_file"], "vehicle_contact")
        dt = par["dt_s"]
        rec = max(1, int(round(par["record_interval_s"] / dt)))
        self.options = CosimOptions(dt_s=dt, record_every=rec, tolerance=par["tolerance"],
                                    max_iterations=par["max_iterations"])
        self.equivalent: EquivalentTrack | None = None
        self.eq_model: TrackModel | None = None
        self.revision = -1
        self._warm: dict[tuple[str, float], tuple[int, WarmStart]] = {}
        """(consist, speed) → (revision, where its last passage's coupling ended)."""
        self._trains: dict[str, TrainModel] = {}
        self._seen: set[int] = set()
        self._queue: deque[dict[str, Any]] = deque()
        self.active: _Active | None = None
        self.done: list[int] = []
        if self.state_file is not None and self.state_file.exists():
            self._load_state(self.state_file)
        self.pub_forces = self.create_publisher(WheelRailForces, topics.WHEEL_RAIL_FORCES, qos.BULK)
        # Under the launcher, the track state (which starts the work: a reloaded pending passage
        # is sent with the first one) waits for the go-ahead, so a restarted vehicle_contact does
        # not send forces before its writer has matched every reader (the recorder).
        self.create_subscription(TrackState, topics.TRACK_STATE, LaunchGate(self, self.on_track_state),
                                 qos.STATE)
        self.create_subscription(TrainPassage, topics.TRAIN_PASSAGE, self.on_passage, qos.EVENTS)
        self.create_subscription(RailDeflection, topics.RAIL_DEFLECTION, self.on_deflection, qos.BULK)
        if self.answer_timeout_s > 0.0:
            self.create_timer(min(1.0, self.answer_timeout_s), self._resend)

    # --- state file ---------------------------------------------------------------------------

    def _load_state(self, path: Any) -> None:
        doc = read_state_doc(path)
        try:
            self._seen = {int(i) for i in doc.get("seen") or []}
            self.done = [int(i) for i in doc.get("done") or []]
            pend = []
            for p in doc.get("pending") or []:
                pend.append({"passage_id": int(p["passage_id"]), "consist": str(p["consist"]),
                             "speed_m_s": float(p["speed_m_s"]), "direction": int(p["direction"]),
                             "line": str(p["line"]), "stamp_ns": int(p["stamp_ns"]),
                             "axle_loads_n": np.zeros(0)})
        except (TypeError, ValueError, KeyError) as exc:
            raise ConfigError(f"{path}: state file entry not allowed ({exc})") from None
        self._queue.extend(pend)
        self.get_logger().info(f"reloaded {len(self._seen)} seen passage ids, {len(pend)} pending "
                               f"({[p['passage_id'] for p in pend]}) from {path}")

    def persist(self) -> None:
        if self.state_file is None:
            return
        a = self.active
        pend = ([a.passage] if a is not None and a.passage else []) + list(self._queue)
        doc = {"seen": sorted(self._seen)[-1000:], "done": self.done[-1000:],
               "pending": [{k: p[k] for k in ("passage_id", "consist", "speed_m_s", "direction", "line",
                                              "stamp_ns")} for p in pend]}
        try:
            atomic_write_text(self.state_file, yaml.safe_dump(doc, sort_keys=False))
        except OSError as exc:
            self.get_logger().error(f"cannot persist state to {self.state_file}: {exc.strerror}")

    def _resend(self) -> None:
        a = self.active
        if a is None or time.monotonic() - a.sent < self.answer_timeout_s:
            return
        self.get_logger().warning(f"passage {a.passage_id} iteration {a.forces.iteration}: no answer in "
                                  f"{self.answer_timeout_s} s: forces re-sent")
        a.sent = time.monotonic()
        self.pub_forces.publish(cv.forces_to_msg(a.forces, a.passage_id, a.final, a.revision))

    # --- callbacks ----------------------------------------------------------------------------

    def on_track_state(self, msg: Any) -> None:
        try:
            st, rev = cv.track_state_from_msg(msg)
            eq = st.equivalent("down")
        except TwinError as exc:
            self.get_logger().error(f"track_state dropped: {exc}")
            return
        self.equivalent, self.eq_model, self.revision = eq, None, rev
        welds = cv.welds_from_msg(msg.welds)
        if welds != self.welds or not self._site_loaded:
            self.welds, self._site_loaded = welds, False  # the excitation is rebuilt with them
            self._x_range = (float(np.min(st.x)), float(np.max(st.x))) if st.x.size else (0.0, 0.0)
        self.get_logger().info(f"track_state revision {rev}: {st.k.size} seats")
        self._next()

    def on_passage(self, msg: Any) -> None:
        try:
            p = cv.passage_from_msg(msg)
        except TwinError as exc:
            self.get_logger().error(f"train_passage dropped: {exc}")
            return
        pid = p["passage_id"]
        if pid in self._seen:
            self.get_logger().info(f"passage {pid} already seen: ignored")
            return
        self._seen.add(pid)
        while len(self._seen) > 1000:
            self._seen.discard(min(self._seen))
        if p["line"] != "down" or p["direction"] != 1:
            self.get_logger().error(f"passage {pid}: only forward passages on the down line are "
                                    f"computed (got line {p['line']}, direction {p['direction']})")
            return
        if p["axle_loads_n"].size:
            self.get_logger().warning(f"passage {pid}: axle_loads_n ignored, loads come from the consist")
        self._queue.append(p)
        self.persist()
        self._next()

    def on_deflection(self, msg: Any) -> None:
        a = self.active
        if a is None or int(msg.passage_id) != a.passage_id:
            return
        try:
            d = cv.deflection_from_msg(msg)
        except TwinError as exc:
            self.get_logger().error(f"rail_deflection dropped: {exc}")
            return
        if d["iteration"] != a.forces.iteration:
            return  # an answer to an earlier iteration (or a duplicate)
        if d["revision"] != a.revision:
            self.get_logger().warning(
                f"passage {a.passage_id} iteration {a.forces.iteration}: answered on degradation revision "
                f"{d['revision']}, the passage runs on {a.revision}: run again from its first guess")
            self._queue.appendleft(a.passage)
            self.active = None
            if d["revision"] > self.revision:
                self.equivalent = None  # wait for that revision's TrackState
            self.persist()
            self._next()
            return
        if d["final"] != a.final:
            return
        if a.final:
            v = a.vehicle
            self.get_logger().info(
                f"passage {a.passage_id} done on revision {a.revision}: {v.iteration} iterations, "
                f"converged {v.converged}, "
                f"interface residuals {[float(f'{r:.3g}') for r in a.residuals]}, "
                f"peak contact force {float(a.forces.force_n.max()) / 1e3:.2f} kN, "
                f"{time.monotonic() - a.started:.1f} s")
            self.done = [*self.done, a.passage_id][-1000:]
            key = (str(a.passage["consist"]), float(a.passage["speed_m_s"]))
            self._warm.pop(key, None)
            self._warm[key] = (a.revision, v.warm_start())
            while len(self._warm) > 8:
                self._warm.pop(next(iter(self._warm)))
            self.active = None
            self.persist()
            self._next()
            return
        try:
            forces = a.vehicle.update(d["deflection_m"])
        except TwinError as exc:
            self.get_logger().error(f"passage {a.passage_id} iteration {a.forces.iteration + 1}: {exc}")
            self.active = None
            self.persist()
            self._next()
            return
        v = a.vehicle
        if forces is None:
            how = "converged" if v.converged else ("NOT converged: the forces stalled" if v.stalled
                                                   else "NOT converged: iterations exhausted")
            self.get_logger().info(
                f"passage {a.passage_id} iteration {v.iteration}: interface residual {v.residual:.5f}, "
                f"force change {v.change:.5f} (tolerance {self.options.tolerance}): {how}")
            self._publish(a, v.result(), final=True)
            return
        self._publish(a, forces)

    # --- work ---------------------------------------------------------------------------------

    def _train(self, consist: str) -> TrainModel:
        if consist not in self._trains:
            self._trains[consist] = build_train(get_consist(consist, self.vehicles_file))
        return self._trains[consist]

    def _load_site(self) -> None:
        """The site's layout (rail sections of the equivalent) and the wheels' excitation (S&C
        trajectories and the weld dips of the latest TrackState), rebuilt when the welds change."""
        if self._site_loaded:
            return
        self._site_loaded = True
        n_welds = sum(w.line == "down" for w in self.welds)
        if not self.site:
            self.excitation = weld_excitation(*self._x_range, self.welds)
            if n_welds:
                self.get_logger().info(f"excitation: {n_welds} Down weld dip(s) of the track state")
            return
        self.layout, self.excitation = site_inputs(self.site, self.crop, self.sandc, self.welds)
        feats = [f for f in ("switch_toe", "nose") if self.layout.feature(f) is not None]
        self.get_logger().info(f"site {self.site!r}: equivalent from the site (detail {self.detail}); "
                               f"S&C excitation {'on' if self.sandc else 'off'} (features {feats}); "
                               f"{n_welds} Down weld dip(s) of the track state")

    def _warm_for(self, p: dict[str, Any]) -> WarmStart | None:
        """The last passage's end of the same consist at the same speed: with its forces when it
        ran on the current revision, its correction alone when the track changed since."""
        kept = self._warm.get((str(p["consist"]), float(p["speed_m_s"])))
        if kept is None:
            return None
        rev, warm = kept
        return warm if rev == self.revision else warm.without_forces()

    def _publish(self, a: _Active, forces: MovingForces, final: bool = False) -> None:
        v = a.vehicle
        forces = replace(forces, t0_s=cv.passage_t0(forces.x0_m, forces.speed_m_s))
        a.forces, a.final, a.sent = forces, final, time.monotonic()
        if final:
            a.residuals = list(v.history)
        elif forces.iteration > 0:
            self.get_logger().info(f"passage {a.passage_id} iteration {forces.iteration}: residual of "
                                   f"iteration {forces.iteration - 1} {forces.residual:.5f} (interface); "
                                   f"forces changed {v.change:.5f} from it "
                                   f"(tolerance {self.options.tolerance})")
        self.pub_forces.publish(cv.forces_to_msg(forces, a.passage_id, a.final, a.revision))

    def _next(self) -> None:
        while self.active is None and self._queue and self.equivalent is not None:
            p = self._queue.popleft()
            pid = p["passage_id"]
            t0 = time.monotonic()
            try:
                self._load_site()
                if self.eq_model is None:
                    self.eq_model = equivalent_track_model(self.equivalent, site=self.layout,
                                                           site_detail=self.detail)
                veh = VehicleSide(self._train(p["consist"]), self.equivalent, p["speed_m_s"], self.options,
                                  excitation=self.excitation, model=self.eq_model)
                forces = veh.first_guess(self._warm_for(p))
            except TwinError as exc:
                self.get_logger().error(f"passage {pid} dropped: {exc}")
                self.persist()
                continue
            self.active = _Active(pid, veh, forces, False, t0, self.revision, passage=p)
            self.persist()
            warm = " (from the last such passage's correction)" if veh.warm_started else ""
            self.get_logger().info(f"passage {pid}: {p['consist']} at {p['speed_m_s']:.1f} m/s, "
                                   f"{veh.n_steps} steps, first guess in {time.monotonic() - t0:.2f} s{warm}")
            self._publish(self.active, forces)


def main(args: list[str] | None = None) -> None:
    spin_node("vehicle_contact", VehicleContact, args)


if __name__ == "__main__":
    main()
