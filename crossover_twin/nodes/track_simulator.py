"""track_simulator: the detailed track of the site, its degradation state, and its answer to
the wheel–rail forces of each coupling iteration.

* On start: loads the site (parameter ``site``, a built-in name or a path; optionally cropped
  to ``crop_x0_m``..``crop_x1_m`` for small test graphs), builds the TrackModel, reloads the
  latest DegradationState from ``state_file`` if that file exists (else ``initial_degradation``,
  a degradation YAML, or as built), and publishes ``/twin/track_state`` (latched).
* ``/twin/degradation`` (latched, reliable; latest wins): a state with a revision higher than
  the current one is validated against the site, applied (``TrackModel.with_degradation``),
  persisted atomically to ``state_file`` and a new TrackState is published. A state that does
  not fit the site is logged and ignored, never applied.
* ``/twin/wheel_rail_forces``: :class:`~crossover_twin.core.solver.cosim.TrackSide` integrates
  the detailed track under them and ``/twin/rail_deflection`` goes back (same passage id and
  iteration). The FINAL forces of a passage (bit 31 of ``iteration``, see :mod:`.conversions`)
  are its last iteration's again, whose integration is re-used; for them the bearer
  displacement under every rail seat goes out on ``/twin/bearer_motion``, stamped with the passage's stamp.

Sensors read where they are glued: ``/site/sensor_layout`` (latched, from bearer_sensors or a
site) gives the sensors; every passage then also records the bearer displacement at each
sensor's point (:meth:`~crossover_twin.core.track.model.TrackModel.sensor_points`: its bearer at
its lateral offset, a long bearer through its element's Timoshenko interpolation), sent with the
BearerMotion as ``sensor_id`` / ``sensor_displacement_m``: the reading
``simulate_passage(read_points=)`` gives. A layout with a sensor off its bearer is logged and
ignored (the bearer motion then carries the rail seats only).

Revisions change only between passages: the forces carry the degradation revision whose
TrackState vehicle_contact started the passage on, and every iteration of that passage is
integrated on the track of that revision, even when a newer one was applied meanwhile (the
last :data:`KEPT_REVISIONS` revisions' models are kept). The deflection and the bearer motion
carry the same revision. Forces of a revision no longer held (e.g. after a restart) are
answered on the current one, and the deflection says so: vehicle_contact then runs the passage
again from its first guess on that revision.

Idempotency (passage ids): a repeated (passage, iteration, final) is not integrated again —
the cached answer is re-published (vehicle_contact re-sends forces it got no answer to, e.g.
after this node was restarted), and ``/twin/bearer_motion`` goes out at most ONCE per passage
id: the ids already published are kept in the state file, so a restarted track_simulator does
not publish a passage's bearer motion a second time (bearer_sensors and the calibrator would
otherwise count it twice).

State file (the interface for restarts, e.g. the launcher's restart policy and the kill -9
tests): YAML written atomically (:mod:`crossover_twin.io.atomic`) after every applied
DegradationState and every published BearerMotion, with keys ``revision`` (int),
``source`` (str), ``degradation`` (a degradation file's content, kN/mm units as in
config/*.yaml) and ``motion_published`` (the last 1000 passage ids). At start-up it is
loaded if it exists, BEFORE the latched ``/twin/degradation`` arrives, so the node comes back
with the latest state; a latched message with a revision not above the file's is ignored.
Path: parameter ``state_file``; "" = ``$CROSSOVER_TWIN_RUN_DIR/track_simulator.state.yaml``
when that environment variable names the run directory (the launcher sets it), else no state
file (logged); "none" = never. The run directory must be PER RUN (restarts within a run share
it; a new run gets a new one): passage ids restart at 1 in every run, and a state file from an
earlier run would make this node skip the new run's bearer motion as "already published".

Parameters: ``site`` ("default"), ``crop_x0_m``/``crop_x1_m`` (0/0 = whole site), ``state_file``
(see above), ``initial_degradation`` (""), ``record_interval_s`` (1e-3: interval of the
bearer-motion histories; the MEMS emulator needs <= 1.25e-3).
"""

from __future__ import annotations

import os
import time
from collections import OrderedDict
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from crossover_twin_msgs.msg import (
    BearerMotion,
    DegradationState,
    RailDeflection,
    TrackState,
    TrainPassage,
    WheelRailForces,
)
from rclpy.node import Node
from std_msgs.msg import String

from crossover_twin.core import degradation as dg
from crossover_twin.core.layout import SiteLayout
from crossover_twin.core.scenario import crop_layout
from crossover_twin.core.solver.cosim import CosimOptions, TrackResponse, TrackSide
from crossover_twin.core.track.assembly import build_track
from crossover_twin.core.track.model import ReadPoints, TrackModel
from crossover_twin.errors import ConfigError, TwinError
from crossover_twin.io.atomic import atomic_write_text
from crossover_twin.io.degradation import degradation_to_dict, load_degradation, parse_degradation
from crossover_twin.io.site import load_site
from crossover_twin.io.site_bag import layout_from_yaml_text
from crossover_twin.io.yaml_text import parse_yaml
from crossover_twin.nodes import conversions as cv
from crossover_twin.nodes import qos, topics
from crossover_twin.nodes.graph import LaunchGate, spin_node
from crossover_twin.nodes.params import declare_spec


def site_layout(site: str, crop_x0_m: float = 0.0, crop_x1_m: float = 0.0) -> SiteLayout:
    """The site of the graph (a name or a path), cropped to [x0, x1] m when x1 > x0."""
    layout = load_site(site)
    if crop_x1_m > crop_x0_m:
        layout = crop_layout(layout, float(crop_x0_m), float(crop_x1_m))
        if not layout.bearers:
            raise ConfigError(
                f"crop_x0_m..crop_x1_m = {crop_x0_m}..{crop_x1_m} m keeps no bearer of {site!r}")
    return layout


KEPT_REVISIONS = 3
"""Degradation revisions whose track model is kept for the passages still running on them."""

RUN_DIR_ENV = "CROSSOVER_TWIN_RUN_DIR"
"""Environment variable naming the run directory; default home of the nodes' state files."""


def default_state_file(param: str, name: str) -> Path | None:
    """The state file of node ``name``: the parameter's path, "" = ``$CROSSOVER_TWIN_RUN_DIR/
    <name>.state.yaml`` if that variable is set (else None), "none" = None."""
    if param.strip().lower() == "none":
        return None
    if param:
        return Path(param)
    run_dir = os.environ.get(RUN_DIR_ENV, "")
    return Path(run_dir) / f"{name}.state.yaml" if run_dir else None


def read_state_doc(path: Path) -> dict[str, Any]:
    """The YAML mapping of a state file (ConfigError naming the file when unreadable)."""
    try:
        doc = parse_yaml(path.read_text(encoding="utf-8"), str(path))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read state file ({exc.strerror})") from None
    except yaml.YAMLError:
        raise ConfigError(f"{path}: not valid YAML") from None
    if not isinstance(doc, dict):
        raise ConfigError(f"{path}: state file must be a mapping")
    return doc


def read_motion_published(path: Path) -> list[int]:
    """Passage ids whose BearerMotion a state file records as published ([] if none)."""
    ids = read_state_doc(path).get("motion_published") or []
    if not isinstance(ids, list) or not all(isinstance(i, int) and not isinstance(i, bool) for i in ids):
        raise ConfigError(f"{path}: motion_published = {ids!r} is not allowed (allowed: a list of integers)")
    return [int(i) for i in ids]


def read_state_file(path: Path, layout: SiteLayout) -> tuple[dg.DegradationState, int]:
    """(state, revision) from a state file written by :func:`write_state_file`."""
    try:
        doc = parse_yaml(path.read_text(encoding="utf-8"), str(path))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read state file ({exc.strerror})") from None
    except yaml.YAMLError:
        raise ConfigError(f"{path}: not valid YAML") from None
    if not isinstance(doc, dict) or "revision" not in doc or "degradation" not in doc:
        raise ConfigError(f"{path}: state file needs keys revision and degradation")
    rev = doc["revision"]
    if not isinstance(rev, int) or isinstance(rev, bool) or rev < 0:
        raise ConfigError(f"{path}: revision = {rev!r} is not allowed (allowed: an integer >= 0)")
    state = parse_degradation(doc["degradation"], str(path), layout)
    src = doc.get("source")
    return dg.DegradationState(state.voids, state.connections, state.trackbed, state.usp, state.welds,
                               str(src) if src else None), rev


def write_state_file(path: Path, state: dg.DegradationState, revision: int,
                     motion_published: list[int] | None = None) -> None:
    doc = {"revision": int(revision), "source": state.source or "",
           "degradation": degradation_to_dict(state),
           "motion_published": [int(i) for i in (motion_published or [])][-1000:]}
    atomic_write_text(path, yaml.safe_dump(doc, sort_keys=False, default_flow_style=None))


class TrackSimulator(Node):
    """Holds the TrackModel and its DegradationState; answers wheel–rail forces."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("track_simulator", **kwargs)
        par = declare_spec(self, "track_simulator")
        self.layout = site_layout(par["site"], par["crop_x0_m"], par["crop_x1_m"])
        self.state_file = default_state_file(par["state_file"], "track_simulator")
        if self.state_file is None:
            self.get_logger().info("no state file (parameter state_file, or $CROSSOVER_TWIN_RUN_DIR): "
                                   "a restart starts from initial_degradation")
        self.record_interval_s = par["record_interval_s"]
        self.base: TrackModel = build_track(self.layout)
        state, rev = dg.DegradationState(), 0
        init = par["initial_degradation"]
        self.motion_published: list[int] = []
        if self.state_file is not None and self.state_file.exists():
            state, rev = read_state_file(self.state_file, self.layout)
            self.motion_published = read_motion_published(self.state_file)
            self.get_logger().info(f"reloaded degradation revision {rev} from {self.state_file} "
                                   f"({len(self.motion_published)} passages already published)")
        elif init:
            state = load_degradation(init, self.layout)
        self.revision = rev
        self.state = state
        self.model = self.base.with_degradation(state if self._nonempty(state) else None)
        self._models: OrderedDict[int, TrackModel] = OrderedDict([(rev, self.model)])
        """revision -> its track model (the last KEPT_REVISIONS)."""
        self._sides: dict[tuple[int, float, int], TrackSide] = {}
        self.sensor_ids: tuple[str, ...] = ()
        self._points: ReadPoints | None = None  # where the sensors of the layout read
        self._stamps: OrderedDict[int, int] = OrderedDict()
        self._answered: OrderedDict[tuple[int, int, bool, int], Any] = OrderedDict()
        # the latest integrations by (passage, iteration, revision): the FINAL forces of a passage
        # are those of its last iteration again, whose integration is re-used
        self._responses: OrderedDict[tuple[int, int, int], tuple[Any, TrackResponse]] = OrderedDict()
        """(passage, iteration, final, revision) -> the RailDeflection message sent (last 8 kept)."""

        self.pub_state = self.create_publisher(TrackState, topics.TRACK_STATE, qos.STATE)
        self.pub_defl = self.create_publisher(RailDeflection, topics.RAIL_DEFLECTION, qos.BULK)
        self.pub_motion = self.create_publisher(BearerMotion, topics.BEARER_MOTION, qos.BULK)
        self.create_subscription(DegradationState, topics.DEGRADATION, self.on_degradation, qos.STATE)
        # forces wait for the launcher's go-ahead when started by `crossover-twin up` (LaunchGate)
        self.create_subscription(WheelRailForces, topics.WHEEL_RAIL_FORCES,
                                 LaunchGate(self, self.on_forces), qos.BULK)
        self.create_subscription(TrainPassage, topics.TRAIN_PASSAGE, self.on_passage, qos.EVENTS)
        self.create_subscription(String, topics.SENSOR_LAYOUT, self.on_layout, qos.STATE)
        self.publish_track_state()

    @staticmethod
    def _nonempty(s: dg.DegradationState) -> bool:
        return bool(s.voids or s.connections or s.trackbed or s.usp or s.welds)

    def track_side(self, dt_s: float, revision: int | None = None) -> TrackSide:
        """The track side of ``revision`` (default: the current one) for step ``dt_s``; the
        revision must be one of ``self._models``."""
        rev = self.revision if revision is None else revision
        rec = max(1, int(round(self.record_interval_s / dt_s)))
        key = (rev, float(dt_s), rec)
        if key not in self._sides:
            # one track side per revision held (a revision's step and interval do not change)
            self._sides = {k: v for k, v in self._sides.items() if k[0] != rev and k[0] in self._models}
            self._sides[key] = TrackSide(self._models[rev], CosimOptions(dt_s=dt_s, record_every=rec),
                                         read_points=self._points)
        return self._sides[key]

    def persist(self) -> None:
        """Write the state file (atomic); a failure is logged, the node keeps running."""
        if self.state_file is None:
            return
        try:
            write_state_file(self.state_file, self.state, self.revision, self.motion_published)
        except (OSError, TwinError) as exc:
            self.get_logger().error(f"cannot persist state to {self.state_file}: {exc}")

    def publish_track_state(self) -> None:
        t0 = time.perf_counter()
        st = self.track_side(CosimOptions().dt_s).composite_stiffness()
        welds = self.state.welds if self.state is not None else ()
        self.pub_state.publish(cv.track_state_to_msg(st, self.revision, welds=welds))
        self.get_logger().info(f"track_state: revision {self.revision}, {st.k.size} seats "
                               f"({time.perf_counter() - t0:.2f} s)")

    # --- callbacks ----------------------------------------------------------------------------

    def on_passage(self, msg: Any) -> None:
        self._stamps[int(msg.passage_id)] = cv.stamp_to_ns(msg.header.stamp)
        while len(self._stamps) > 1000:
            self._stamps.popitem(last=False)

    def on_layout(self, msg: Any) -> None:
        try:
            layout = layout_from_yaml_text(msg.data, topics.SENSOR_LAYOUT)
            points = self.base.sensor_points(layout)  # the mesh is the same for every revision
        except TwinError as exc:
            self.get_logger().error(f"sensor_layout not used (bearer motion at the rail seats only): {exc}")
            return
        ids = tuple(s.sensor_id for s in layout)
        if ids == self.sensor_ids:
            return
        self.sensor_ids, self._points, self._sides = ids, points, {}
        self.get_logger().info(f"sensor layout: {len(ids)} sensors read where they are glued")

    def on_degradation(self, msg: Any) -> None:
        try:
            state, rev = cv.degradation_from_msg(msg)
            if rev <= self.revision:
                self.get_logger().info(f"degradation revision {rev} ignored (current {self.revision})")
                return
            state.validate(self.layout)
            model = self.base.with_degradation(state if self._nonempty(state) else None)
        except TwinError as exc:
            self.get_logger().error(f"degradation revision {msg.revision} rejected: {exc}")
            return
        self.state, self.revision, self.model = state, rev, model
        self._models[rev] = model
        while len(self._models) > KEPT_REVISIONS:
            self._models.popitem(last=False)
        self.persist()
        self.get_logger().info(f"degradation revision {rev} applied ({len(state.voids)} voids, "
                               f"{len(state.connections)} connections, {len(state.trackbed)} trackbed)")
        self.publish_track_state()

    def on_forces(self, msg: Any) -> None:
        try:
            forces, pid, final = cv.forces_from_msg(msg)
        except TwinError as exc:
            self.get_logger().error(f"wheel_rail_forces dropped: {exc}")
            return
        rev = int(msg.degradation_revision)
        key = (pid, forces.iteration, final, rev)
        if key in self._answered:
            self.get_logger().info(f"passage {pid} iteration {forces.iteration} already answered: "
                                   "answer re-sent")
            self.pub_defl.publish(self._answered[key])
            return
        if rev not in self._models:
            self.get_logger().warning(
                f"passage {pid} iteration {forces.iteration}: forces on degradation revision {rev}, "
                f"which this node no longer holds (it holds {list(self._models)}): answered on revision "
                f"{self.revision}, the passage is run again on it")
            rev = self.revision
            final = False  # not the passage's result: its iterations ran on another revision
        t0 = time.perf_counter()
        rkey = (pid, forces.iteration, rev)
        kept = self._responses.get(rkey)
        if kept is not None and np.array_equal(kept[0], forces.force_n):
            resp = kept[1]
        else:
            try:
                ts = self.track_side(forces.dt_s, rev)
                resp = ts.respond(forces)
            except TwinError as exc:
                self.get_logger().error(f"passage {pid} iteration {forces.iteration}: {exc}")
                return
            self._responses[rkey] = (forces.force_n, resp)
            while len(self._responses) > 2:
                self._responses.popitem(last=False)
        answer = cv.deflection_to_msg(resp, forces, pid, final, rev, forces.residual)
        self._answered[key] = answer
        while len(self._answered) > 8:
            self._answered.popitem(last=False)
        self.pub_defl.publish(answer)
        wall = time.perf_counter() - t0
        peak = float(resp.seat_displacement_m.max()) if resp.seat_displacement_m.size else float("nan")
        self.get_logger().info(
            f"passage {pid} iteration {forces.iteration}{' (final)' if final else ''}: revision {rev}, "
            f"{forces.n_samples} steps in {wall:.2f} s, residual {forces.residual:.4g}, "
            f"peak bearer displacement {peak * 1e3:.4f} mm")
        if final and pid in self.motion_published:
            self.get_logger().info(f"passage {pid}: bearer motion already published: not again")
        elif final:
            stamp = self._stamps.get(pid)
            if stamp is None:
                self.get_logger().warning(f"passage {pid}: no TrainPassage seen, stamping bearer motion now")
                stamp = time.time_ns()
            ids = self.sensor_ids if resp.point_displacement_m is not None else ()
            self.pub_motion.publish(cv.bearer_motion_to_msg(resp, self._models[rev].seat_info, pid, rev,
                                                            forces.t0_s, stamp, sensor_ids=ids))
            self.motion_published = [*self.motion_published, pid][-1000:]
            self.persist()


def main(args: list[str] | None = None) -> None:
    spin_node("track_simulator", TrackSimulator, args)


if __name__ == "__main__":
    main()
