"""Synthetic campaigns from a hidden truth: the data the calibrator must explain.

The truth model is the site with a TRUTH DegradationState on a FINER mesh than the
calibrator's (4 rail elements per bearer spacing against 2) and a smaller position step
(0.05 m against 0.1 m). Each passage has its own speed and load factor (passenger loading)
unless fixed. Bearer motion is QUASI-STATIC by default (the static solver under the moving axle
loads, exact nonlinear supports), so the truth and the calibrator share the quasi-static
physics but not the mesh, the step, the sampling, the sensor imperfections nor the processing
path. With ``CampaignSpec.dynamic`` (:class:`DynamicTruth`) the bearer motion comes from the
coupled dynamic passage instead (:func:`crossover_twin.core.solver.passage.simulate_passage`:
rigid-body vehicles, Hertz contact, track inertia and damping, the S&C wheel trajectories and
the truth's weld dips), on the same fine mesh, each passage on its own line's running rails
(the S&C trajectories of that line: the Down switch and nose passed facing, the Up nose trailing):
the calibrator's quasi-static surrogate then meets physics it does not have. The motion under each sensor is
then recorded by an emulated ADXL345 logger (noise, bias, scale, tilt, clock, dropouts,
quantisation, range) and can be written as a site bag, or processed in memory.

Sensor faults are data effects applied here: ``swap`` exchanges the cess and 6ft records of
a bearer; ``dead`` records a sensor that does not move (noise only); ``noisy`` multiplies the
noise density by 30; ``saturate`` drops the range to ±2 g and adds a bearer-bounce ringing
that clips it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy import signal

from crossover_twin.core.calibration.forward import AxleTrain, QuasiStaticSurrogate
from crossover_twin.core.layout import SiteLayout
from crossover_twin.core.sensors.layout import SensorLayout, SensorSpec, seat_sensor_id
from crossover_twin.core.sensors.mems import MemsLogger, MemsParams, draw_mems_device, logger_rng
from crossover_twin.core.track.model import ReadPoints, TrackModel
from crossover_twin.core.vehicle.params import Consist, consist_for
from crossover_twin.errors import config_error

FloatArray = NDArray[np.float64]
FAULT_KINDS = ("swap", "dead", "noisy", "saturate")


@dataclass(frozen=True)
class SensorFault:
    """A data fault: ``kind`` swap|dead|noisy|saturate at (``line``, ``bearer``, ``side``);
    ``swap`` ignores the side (both sensors of the bearer)."""

    kind: str
    line: str
    bearer: int
    side: str = "cess"


@dataclass(frozen=True)
class DynamicTruth:
    """Bearer motion of a campaign from the coupled dynamic passage (see the module docstring).

    ``consist``: the vehicles, front first, each with 4 axles; their body masses are set so the
    static axle loads equal the campaign's AxleTrain (the nominal train the calibrator is told),
    times the passage's load factor (passenger load on the body). ``sandc``: the S&C wheel
    trajectories at the layout's switch toe and nose. ``dt_s``: the time step (s), e.g. 1e-4
    (the passage solver's converged step)."""

    consist: Consist
    sandc: bool = True
    dt_s: float = 1e-4

    def __post_init__(self) -> None:
        if not self.consist.vehicles or any(v.kind != "car" for v in self.consist.vehicles):
            raise config_error("DynamicTruth.consist", self.consist.name, "a consist of cars (4 axles each)")
        if not (np.isfinite(self.dt_s) and 1e-6 <= self.dt_s <= 5e-4):
            raise config_error("DynamicTruth.dt_s", self.dt_s, "1e-6 to 5e-4 s")


@dataclass(frozen=True)
class CampaignSpec:
    """How a campaign is run. Speeds in m/s, times in s."""

    n_passages: int = 10
    seed: int = 1
    speed: float | None = None  # m/s; None: uniform in [speed_lo, speed_hi] per passage
    speed_lo: float = 35.0  # m/s
    speed_hi: float = 55.0  # m/s
    load_sigma: float = 0.04  # -, std of the per-passage load factor (passenger load)
    dx: float = 0.05  # m, truth position step (calibrator: 0.1)
    gap_s: float = 8.0  # s of rest between passages
    mems: MemsParams = field(default_factory=lambda: MemsParams(range_g=4.0))
    faults: tuple[SensorFault, ...] = ()
    t_origin_s: float = 10.0  # s, time of the first passage's front axle at x = 0
    lines: tuple[str, ...] = ("down",)  # lines the trains run on, e.g. ("down", "up")
    line_choice: str = "alternate"  # "alternate": lines[i % n]; "random": seeded draw per passage
    dynamic: DynamicTruth | None = None  # None: quasi-static bearer motion

    def __post_init__(self) -> None:
        if not self.lines or any(ln not in ("down", "up") for ln in self.lines):
            raise config_error("CampaignSpec.lines", self.lines, "down, up (at least one)")
        if self.line_choice not in ("alternate", "random"):
            raise config_error("CampaignSpec.line_choice", self.line_choice, "alternate, random")

    def line_of(self, i: int, rng: np.random.Generator | None = None) -> str:
        """The line of passage ``i`` (``rng`` is drawn from only for ``random`` with 2 lines)."""
        if len(self.lines) == 1:
            return self.lines[0]
        if self.line_choice == "random" and rng is not None:
            return self.lines[int(rng.integers(len(self.lines)))]
        return self.lines[i % len(self.lines)]


@dataclass
class Campaign:
    """A recorded campaign: per-sensor streams (true-time stamps on the device clock, s; z
    acceleration m/s², up, gravity included) and the passages (time of x = 0, speed, load);
    ``lines`` the line of each passage (down|up). Every train runs towards +x."""

    layout: SensorLayout
    streams: dict[str, tuple[FloatArray, FloatArray]]
    passages: list[tuple[float, float, float]]  # (t at x=0 s, speed m/s, load factor)
    train: AxleTrain
    truth_peaks: FloatArray  # (n_sensor, n_passage) m raw quasi-static peaks
    lines: list[str] = field(default_factory=list)  # line of each passage, e.g. ["down", "up"]
    trains: list[str] = field(default_factory=list)  # consist of each passage, e.g. ["class91+4xmk4"]


LOGGER_INSET_M = 0.15
"""Default distance of a logger from the end of its bearer [m]: site teams glue the loggers on
the top face near the bearer ends, clear of the baseplates (a logger body is ~0.1 m long)."""


def logger_offset(model: TrackModel, line: str, bearer: int, side: str, inset_m: float | None) -> float:
    """Lateral offset y [m] of a logger on the ``side`` end of a bearer, ``inset_m`` in from
    that end (None: under the running-rail seat of that side). The side's end is the bearer end
    beyond its rail seat, seen from the line centre."""
    si = model.seat_info
    y_seat = float(si.y[si.index(line, bearer, side)])
    if inset_m is None:
        return y_seat
    b = model.layout.bearer(line, int(bearer))
    outward = y_seat >= model.layout.centre_y(line)
    y_end = b.y_max if outward else b.y_min
    inset = min(float(inset_m), abs(y_end - y_seat))  # never inside the rail seat
    return y_end - inset if outward else y_end + inset


def sensors_for(
    model: TrackModel,
    which: Sequence[tuple[str, int, str]],
    range_g: float = 4.0,
    inset_m: float | None = LOGGER_INSET_M,
) -> SensorLayout:
    """A SensorLayout with one logger per (line, bearer, side) of ``model``, ``inset_m`` in from
    that side's bearer end (:func:`logger_offset`; None: under the rail seat)."""
    if inset_m is not None and not (np.isfinite(inset_m) and 0.0 <= inset_m <= 2.0):
        raise config_error("logger inset", inset_m, "0 to 2 m from the bearer end")
    si = model.seat_info
    out = []
    for line, bearer, side in which:
        i = si.index(line, bearer, side)
        sid = seat_sensor_id(line, int(bearer), side)
        y = logger_offset(model, line, int(bearer), side, inset_m)
        out.append(SensorSpec(sid, line, int(bearer), side, y, 400.0, range_g, "mems", float(si.x[i])))
    return SensorLayout.of(out)


def default_sensor_places(
    model: TrackModel, down: tuple[int, int] = (1, 117), up_measured: bool = True
) -> list[tuple[str, int, str]]:
    """Every Down bearer in ``down`` on both sides, plus the jointed (measured) Up bearers."""
    si = model.seat_info
    keys = []
    joints = set(model.layout.joints())
    for line, b, side in zip(si.line, si.bearer, si.side, strict=True):
        if line == "down" and down[0] <= b <= down[1]:
            keys.append((str(line), int(b), str(side)))
        elif line == "up" and up_measured and int(b) in joints:
            keys.append((str(line), int(b), str(side)))
    return sorted(set(keys), key=lambda k: (k[0], k[1], k[2]))


def _ringing(
    t: FloatArray, times: FloatArray, amp_m: float, f_hz: float = 60.0, tau: float = 0.03
) -> FloatArray:
    """Decaying bearer bounce after each axle (m): what saturates a ±2 g logger at a nose."""
    out = np.zeros_like(t)
    for ta in times:
        m = t >= ta
        dt = t[m] - ta
        out[m] += amp_m * np.exp(-dt / tau) * np.sin(2 * np.pi * f_hz * dt)
    return out


def run_campaign(
    truth: TrackModel, layout: SensorLayout, train: AxleTrain | Sequence[AxleTrain], spec: CampaignSpec
) -> Campaign:
    """Simulate the campaign (see the module docstring). ``train``: one train for every passage,
    or a sequence of trains run in turn (passage i carries ``train[i % len(train)]``: mixed
    traffic)."""
    trains = [train] if isinstance(train, AxleTrain) else list(train)
    if not trains:
        raise config_error("run_campaign train", "[]", "an AxleTrain or a non-empty sequence of them")
    train = trains[0]
    sensors = list(layout)
    # each logger is read where it is glued on its bearer (its lateral offset)
    glued = truth.sensor_points(sensors)
    # swap faults: the logger labelled cess sits on the 6ft and vice versa
    order = np.arange(len(sensors))
    for f in spec.faults:
        if f.kind not in FAULT_KINDS:
            raise config_error("SensorFault.kind", f.kind, f"one of {', '.join(FAULT_KINDS)}")
        if f.kind == "swap":
            i = [k for k, s in enumerate(sensors) if (s.line, s.bearer, s.side) == (f.line, f.bearer, "cess")]
            j = [k for k, s in enumerate(sensors) if (s.line, s.bearer, s.side) == (f.line, f.bearer, "6ft")]
            if i and j:
                order[i[0]], order[j[0]] = order[j[0]], order[i[0]]
    src = ReadPoints(sp.csr_matrix(glued.rows[order]), glued.x[order])
    sur = QuasiStaticSurrogate(truth, src, line=spec.lines[0], dx=spec.dx)
    for ln in spec.lines:
        sur.running_rails(ln)  # a line without its two running rails fails here, not mid-campaign
    rng = np.random.default_rng(np.random.SeedSequence([spec.seed, 0xCA11]))
    fault_of = {(f.line, f.bearer, f.side): f.kind for f in spec.faults if f.kind != "swap"}
    loggers = []
    for k, s in enumerate(sensors):
        kind = fault_of.get((s.line, s.bearer, s.side))
        p = spec.mems
        if kind == "noisy":
            p = replace(p, noise_density_g=p.noise_density_g * 30.0)
        if kind == "saturate":
            p = replace(p, range_g=2.0)
        r = logger_rng(spec.seed, k)
        loggers.append((MemsLogger(p, draw_mems_device(r, p), r), kind))
    chunks: list[list[tuple[FloatArray, FloatArray]]] = [[] for _ in sensors]
    passages: list[tuple[float, float, float]] = []
    lines: list[str] = []
    names: list[str] = []
    truth_pk = np.zeros((len(sensors), spec.n_passages))
    t_cursor = 0.0
    t_next = spec.t_origin_s
    fs_sim = 2000.0
    for pi in range(spec.n_passages):
        train = trains[pi % len(trains)]
        v = float(spec.speed) if spec.speed is not None else float(rng.uniform(spec.speed_lo, spec.speed_hi))
        lf = float(np.clip(1.0 + spec.load_sigma * rng.standard_normal(), 0.8, 1.2))
        line = spec.line_of(pi, rng)
        if spec.dynamic is None:
            sw = sur.sweep(train.scaled(lf), line=line)
            X_hist, w_hist, peak = sw.X, sw.w, sw.raw_peak
        else:
            X_hist, w_hist = _dynamic_motion(truth, train, spec.dynamic, lf, v, src, line)
            peak = w_hist.max(axis=1)
        truth_pk[:, pi] = peak
        # X = 0 is the front axle at the site origin; time of sample = t_next + X / v
        t_first = t_next + float(X_hist[0]) / v
        dt = 1.0 / fs_sim
        t_sim: FloatArray = np.asarray(
            t_first + dt * np.arange(int((X_hist[-1] - X_hist[0]) / v / dt) + 1), dtype=np.float64
        )
        xq = v * (t_sim - t_next)
        for k, (lg, kind) in enumerate(loggers):
            if t_first > t_cursor:
                rest = lg.rest(t_cursor, t_first)
                chunks[k].append((rest.stamp_s, rest.value))
            w = np.interp(xq, X_hist, w_hist[k])
            if kind == "dead":
                w = np.zeros_like(w)
            if kind == "saturate":
                axle_t = t_next + (float(glued.x[k]) + np.asarray(train.offsets)) / v
                w = w + _ringing(t_sim, axle_t, 0.6e-3 / (2 * np.pi * 60.0) ** 2 * 9.81 * 3.0)
            smp = lg.record(t_first, dt, w)
            chunks[k].append((smp.stamp_s, smp.value))
        passages.append((t_next, v, lf))
        lines.append(line)
        names.append(train.name)
        t_cursor = float(t_sim[-1] + dt)
        t_next = t_cursor + spec.gap_s + (-float(X_hist[0])) / v
    streams = {}
    for k, s in enumerate(sensors):
        lg, _ = loggers[k]
        tail = lg.rest(t_cursor, t_cursor + spec.gap_s)
        chunks[k].append((tail.stamp_s, tail.value))
        t = np.concatenate([c[0] for c in chunks[k]])
        a = np.concatenate([c[1] for c in chunks[k]])
        streams[s.sensor_id] = (t, a)
    return Campaign(layout, streams, passages, trains[0], truth_pk, lines, names)


def _dynamic_motion(truth: TrackModel, train: AxleTrain, dyn: DynamicTruth, lf: float, v: float,
                    points: ReadPoints, line: str = "down") -> tuple[FloatArray, FloatArray]:
    """(X, w): front-axle positions (m, X = 0 at the site origin) and the bearer deflection at
    each of ``points`` relative to the gravity state (m, + down), of one dynamic passage on
    ``line`` (see DynamicTruth)."""
    from crossover_twin.core.solver.passage import PassageOptions, simulate_passage, site_excitation_for
    from crossover_twin.core.vehicle import build_train

    model = build_train(consist_for(train, dyn.consist, lf))
    exc = site_excitation_for(truth, use_sandc=dyn.sandc, line=line)
    # every step recorded, then low-passed and decimated to the campaign's 2 kHz: the impact
    # and sleeper-passing content reaches kHz, and plain sub-sampling of the steps folded it
    # into the 2-40 Hz band the loggers' double integration amplifies (measured: every sensor
    # of a cropped campaign flagged frequency_limit, Up bearers read 0.5-1.3 mm for ~0.1 mm)
    res = simulate_passage(truth, model, v, excitation=exc,
                           options=PassageOptions(dt_s=dyn.dt_s, record_every=1), read_points=points,
                           line=line)
    assert res.point_displacement is not None and res.static_point is not None
    w = np.asarray(res.point_displacement, dtype=np.float64) - res.static_point
    X = np.interp(res.t_track, res.t_wheel, res.x_front) - float(np.min(res.wheel_offset_m))
    q = int(round(5e-4 / dyn.dt_s))
    if q > 1:
        w = signal.decimate(w, q, ftype="fir", axis=0, zero_phase=True)
        X = X[::q]
    return np.asarray(X, dtype=np.float64), np.ascontiguousarray(w.T)


def crop_layout(layout: SiteLayout, x0: float, x1: float, name: str | None = None) -> SiteLayout:
    """The part of a site with bearers in [x0, x1] (m): a small site for fast tests.

    Rails that keep fewer than two seats are removed with their seats."""
    keep = [b for b in layout.bearers if x0 <= b.x <= x1]
    count: dict[str, int] = {}
    for b in keep:
        for r, _ in b.seats:
            count[r] = count.get(r, 0) + 1
    rails = tuple(r for r in layout.rails if count.get(r.name, 0) >= 2)
    names = {r.name for r in rails}
    bearers = tuple(replace(b, seats=tuple(s for s in b.seats if s[0] in names)) for b in keep)
    lines = {b.line for b in bearers}
    line_y = tuple(ly for ly in layout.line_y if ly[0] in lines)
    return replace(
        layout, name=name or f"{layout.name}[{x0:g}:{x1:g}]", rails=rails, bearers=bearers, line_y=line_y
    )
