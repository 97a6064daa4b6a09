"""Measured deflections as the calibrator sees them (from a site bag, live topics, or a campaign).

One row per sensor, one column per passage. Values are processed peak deflections [m, + down]
from the site chain; NaN where the passage is not usable at that sensor (an excluding quality
flag, not detected). The uncertainty of a sensor's mean is the spread over passages.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from crossover_twin.core.processing.matched import (
    DEFAULT_MATCHED,
    MatchedParams,
    MatchedReading,
    model_matched_reading,
    read_points,
)
from crossover_twin.core.processing.pipeline import PassageResult
from crossover_twin.core.sensors.layout import SensorLayout
from crossover_twin.errors import config_error

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SensorRecord:
    """Where a sensor is: ``line`` down|up, ``bearer`` number, ``side`` cess|6ft."""

    sensor_id: str
    line: str
    bearer: int
    side: str
    lateral_offset_m: float | None = None
    """y of the logger on its bearer [m] (sensors.yaml ``lateral_offset_m``); None: under the
    running-rail seat of its side."""


@dataclass(frozen=True)
class PassageInfo:
    """One passage: ``speed`` (m/s, e.g. 50), ``train`` consist name (e.g. ``class91+4xmk4``),
    ``line`` the track it ran on (``down`` or ``up``; the site-bag TrainPassage ``line``);
    ``speed_source`` where ``speed`` comes from: ``"event"`` (the passage's TrainPassage
    ``speed_m_per_s``), ``"array"`` (the sensor-array estimate, no event speed known) or
    ``"axles"`` (the array estimate corrected by the match of its axle spacing to a known
    consist, :mod:`crossover_twin.core.vehicle.identify`);
    ``array_speed`` the array estimate (m/s, NaN when it failed), kept for the report."""

    passage_id: int
    speed: float
    train: str
    line: str = "down"
    speed_source: str = "array"
    array_speed: float = float("nan")


@dataclass(frozen=True)
class Measurements:
    """Processed measurements of a campaign.

    ``peak`` (n_sensor, n_passage) m processed peak deflection, NaN = not usable;
    ``heavy_light`` (n_sensor, n_passage) -, ratio of the mean deflection under the first
    (heavy, locomotive) bogie pair to that under the following (light, coach) axles, NaN when
    the axles were not resolved; ``trough`` (n_sensor, n_passage) m largest upward movement
    from the datum (lift-off signature); ``flags`` per sensor: the quality flags seen.
    """

    sensors: tuple[SensorRecord, ...]
    passages: tuple[PassageInfo, ...]
    peak: FloatArray
    heavy_light: FloatArray
    trough: FloatArray
    flags: tuple[tuple[str, ...], ...]
    excluded: tuple[str, ...] = field(default=())  # sensor ids removed by a sensor_fault
    noise: FloatArray | None = None
    """(n_sensor,) m processed displacement noise rms of each sensor's quiet lead-in (median
    over passages; NaN where no window was found), e.g. 1e-5; None when not known."""
    n_below_floor: NDArray[np.int64] | None = None
    """(n_sensor,) -, how many of the sensor's passage windows the detector flagged
    below_noise_floor (peak < 5 x noise rms, not usable), e.g. 0 on a Down sensor, 5 of 6 on an
    Up sensor 0.08 mm from a Down train; None when not known (counted as 0)."""

    alias: FloatArray | None = None
    """(n_sensor,) m median over the sensor's usable windows of the estimated displacement folded
    into the band from above half its sample rate
    (:func:`~crossover_twin.core.processing.aliasing.folded_displacement_rms`), e.g. 2e-5 on
    quasi-static data, 0.5e-3 at a 2nd-order logger next to the crossing nose on dynamic data;
    None when not known."""
    n_aliasing: NDArray[np.int64] | None = None
    """(n_sensor,) -, how many of the sensor's usable windows the chain flagged ``aliasing``;
    None when not known (counted as 0)."""

    matched: FloatArray | None = None
    """(n_sensor, n_passage) m matched reading of every sensor at every passage
    (:mod:`crossover_twin.core.processing.matched`: the processed deflection read at the
    passage's known axle times minus its mid-vehicle rest instants, + down), INCLUDING the
    below-floor, not-detected and other-line windows the detector drops, e.g. 0.02e-3 on an Up
    sensor under a Down train; NaN where no reading was possible; None when not computed."""
    matched_sigma: FloatArray | None = None
    """(n_sensor, n_passage) m noise standard deviation of each matched reading, from the
    sensor's quiet lead-ins (not the passage spread), e.g. 0.014e-3; None when not computed."""
    matched_flags: tuple[tuple[str, ...], ...] | None = None
    """Per sensor: the flags of its matched readings (e.g. ``clock_unaligned``)."""

    def matched_mean(self, mask: NDArray[np.bool_] | None = None) -> tuple[FloatArray, FloatArray]:
        """(value, sigma) per sensor [m]: the inverse-variance weighted mean of its matched
        readings over the passages selected by ``mask`` (n_sensor, n_passage; None: all) and
        the noise sigma of that mean, 1/sqrt(Σ 1/σ²) (the √N fall of averaging); NaN where
        none. The readings scale with each passage's load (± a few %), which the mean keeps."""
        n = len(self.sensors)
        if self.matched is None or self.matched_sigma is None:
            return np.full(n, np.nan), np.full(n, np.nan)
        v, s = np.asarray(self.matched), np.asarray(self.matched_sigma)
        ok = np.isfinite(v) & np.isfinite(s) & (s > 0)
        if mask is not None:
            ok &= np.asarray(mask, dtype=bool)
        wgt = np.where(ok, 1.0 / np.where(ok, s, 1.0) ** 2, 0.0)
        sw = wgt.sum(axis=1)
        with np.errstate(all="ignore"):
            mean = np.where(sw > 0, np.sum(wgt * np.where(ok, v, 0.0), axis=1) / sw, np.nan)
            sig = np.where(sw > 0, 1.0 / np.sqrt(sw), np.nan)
        return np.asarray(mean, dtype=np.float64), np.asarray(sig, dtype=np.float64)

    def cross_line(self) -> NDArray[np.bool_]:
        """(n_sensor, n_passage) True where the passage ran on the other line than the sensor's
        (the readings the detector's peaks never use: a Down train under the Up sensors)."""
        sl = np.array([s.line for s in self.sensors])
        pl = np.array([p.line for p in self.passages])
        return np.asarray(sl[:, None] != pl[None, :], dtype=bool)

    def noise_floor(self, factor: float = 5.0) -> FloatArray:
        """(n_sensor,) m smallest processed peak the detector tells from noise: ``factor`` ×
        the sensor's noise rms, or × the site median where the sensor has none (a sensor that
        was never detected); 0 when no noise is known at all."""
        if self.noise is None:
            return np.zeros(len(self.sensors))
        nz = np.asarray(self.noise, dtype=np.float64)
        fin = nz[np.isfinite(nz)]
        med = float(np.median(fin)) if fin.size else 0.0
        return np.asarray(factor * np.where(np.isfinite(nz), nz, med))

    def __post_init__(self) -> None:
        n, m = len(self.sensors), len(self.passages)
        for name in ("peak", "heavy_light", "trough", "matched", "matched_sigma"):
            arr = getattr(self, name)
            if arr is not None and arr.shape != (n, m):
                raise ValueError(f"Measurements.{name} must be ({n}, {m})")

    @property
    def n_usable(self) -> NDArray[np.int64]:
        return np.asarray(np.sum(np.isfinite(self.peak), axis=1), dtype=np.int64)

    @property
    def noise_limited(self) -> NDArray[np.bool_]:
        """Sensors whose windows were below the noise floor in more passages than they were
        usable. Their mean is then the mean of the few windows whose peak plus noise happened to
        clear the floor: a selected sample biased upwards, with an error set by the noise
        (e.g. one window of six, 0.09 mm with a 0.02 mm noise rms), not by the model. They are
        not fitted and not scored, as the failure map already treats
        below_noise_floor."""
        if self.n_below_floor is None:
            return np.zeros(len(self.sensors), dtype=bool)
        return np.asarray(np.asarray(self.n_below_floor) > self.n_usable, dtype=bool)

    @property
    def aliasing(self) -> NDArray[np.bool_]:
        """Sensors flagged ``aliasing`` in most of their usable passages: their data carry
        content folded from above half the sample rate, estimated per sensor in :attr:`alias`.
        :meth:`sigma` takes that estimate in quadrature, so such a sensor weighs in the fit by
        what its data can say and is not explained by an effect."""
        if self.n_aliasing is None or self.alias is None:
            return np.zeros(len(self.sensors), dtype=bool)
        n_al = np.asarray(self.n_aliasing)
        return np.asarray((n_al > 0) & (2 * n_al > self.n_usable) & np.isfinite(self.alias), dtype=bool)

    @property
    def valid(self) -> NDArray[np.bool_]:
        """Sensors with at least one usable passage, not noise-limited and not excluded: the set
        both the calibration objective and the reported errors use."""
        ex = set(self.excluded)
        return np.asarray(
            (self.n_usable > 0)
            & ~self.noise_limited
            & np.array([s.sensor_id not in ex for s in self.sensors], dtype=bool),
            dtype=bool,
        )

    def mean(self) -> FloatArray:
        return row_nanmean(np.where(np.isfinite(self.peak), self.peak, np.nan))

    def spread(self) -> FloatArray:
        """Standard deviation over passages (m); 0 with a single passage."""
        s = row_nanstd(self.peak) if self.peak.shape[1] > 1 else np.zeros(len(self.sensors))
        return np.asarray(np.nan_to_num(s, nan=0.0))

    def sigma(self, rel_floor: float = 0.03, abs_floor: float = 2e-5) -> FloatArray:
        """Uncertainty of each sensor's mean (m): spread/√n with floors for the model error, and
        the estimated aliased displacement of the :attr:`aliasing` sensors (a bias common to
        their passages, which the spread does not hold)."""
        n = np.maximum(self.n_usable, 1)
        folded = np.where(self.aliasing, np.nan_to_num(self.alias) if self.alias is not None else 0.0, 0.0)
        return np.asarray(
            np.sqrt(
                (self.spread() / np.sqrt(n)) ** 2
                + (rel_floor * np.nan_to_num(self.mean())) ** 2
                + abs_floor**2
                + folded**2
            )
        )

    def index(self, line: str, bearer: int, side: str) -> int:
        for i, s in enumerate(self.sensors):
            if s.line == line and s.bearer == bearer and s.side == side:
                return i
        raise KeyError(f"no sensor at {line}/{bearer}/{side}")

    def swapped(self, line: str, bearer: int) -> Measurements:
        """The same data with the cess and 6ft sensors of one bearer exchanged (a label fault)."""
        i, j = self.index(line, bearer, "cess"), self.index(line, bearer, "6ft")
        order = np.arange(len(self.sensors))
        order[i], order[j] = j, i
        return replace(
            self,
            peak=self.peak[order],
            heavy_light=self.heavy_light[order],
            trough=self.trough[order],
            flags=tuple(self.flags[k] for k in order),
            noise=None if self.noise is None else np.asarray(self.noise)[order],
            n_below_floor=None if self.n_below_floor is None else np.asarray(self.n_below_floor)[order],
            alias=None if self.alias is None else np.asarray(self.alias)[order],
            n_aliasing=None if self.n_aliasing is None else np.asarray(self.n_aliasing)[order],
            matched=None if self.matched is None else np.asarray(self.matched)[order],
            matched_sigma=None if self.matched_sigma is None else np.asarray(self.matched_sigma)[order],
            matched_flags=None if self.matched_flags is None else tuple(self.matched_flags[k] for k in order),
        )

    def without(self, sensor_id: str) -> Measurements:
        return replace(self, excluded=tuple(sorted(set(self.excluded) | {sensor_id})))


def row_nanmean(a: FloatArray) -> FloatArray:
    """The mean of each row over its non-NaN entries (``np.nanmean(a, axis=1)``, the same sum
    and count), NaN for a row with none, without the "Mean of empty slice" warning: a sensor
    that no passage reached (outside a crop's passage window, all excluded) is a normal case
    here, and the warning in a node's log read like a fault (a CI log)."""
    x = np.asarray(a, dtype=float)
    miss = np.isnan(x)
    n = (~miss).sum(axis=1)
    tot = np.where(miss, 0.0, x).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.asarray(np.where(n > 0, tot / n, np.nan))


def row_nanstd(a: FloatArray) -> FloatArray:
    """The sample standard deviation (ddof 1) of each row over its non-NaN entries, as
    ``np.nanstd(a, axis=1, ddof=1)`` computes it; NaN for a row with fewer than two, without
    the "Degrees of freedom <= 0" warning (a sensor usable in one passage only)."""
    x = np.asarray(a, dtype=float)
    miss = np.isnan(x)
    n = (~miss).sum(axis=1)
    z = np.where(miss, 0.0, x)
    with np.errstate(invalid="ignore", divide="ignore"):
        avg = z.sum(axis=1, keepdims=True) / n[:, None]
        d = np.where(miss, 0.0, z - avg)
        var = (d * d).sum(axis=1) / (n - 1)
    return np.asarray(np.where(n > 1, np.sqrt(var), np.nan))


def from_passages(
    passages: Sequence[PassageResult],
    layout: SensorLayout,
    trains: Sequence[str] | str,
    heavy_axles: int = 4,
    lines: Sequence[str] | str = "down",
    cross_line: bool = True,
    speeds: Sequence[float] | None = None,
    matched: Mapping[str, Sequence[MatchedReading]] | None = None,
    events: Sequence[int] | None = None,
) -> Measurements:
    """Measurements from the processing chain's passages (``process_streams`` / a site bag).

    ``trains``: the consist name of each passage (or one name for all); ``lines``: the line
    each passage ran on (or one for all). The heavy/light ratio uses the first
    ``heavy_axles`` detected axles (the locomotive) against the others. Passages without a
    finite speed estimate are left out (the model needs the speed). ``cross_line=False``
    keeps a sensor's values only from the passages on its own line (with trains on both
    lines, a Down sensor under an Up train is mostly noise and would only inflate the spread).
    """
    sensors = tuple(SensorRecord(s.sensor_id, s.line, s.bearer, s.side, s.lateral_offset_m) for s in layout)
    names = [trains] * len(passages) if isinstance(trains, str) else list(trains)
    lns = [lines] * len(passages) if isinstance(lines, str) else list(lines)
    if len(names) != len(passages) or len(lns) != len(passages):
        raise config_error("trains, lines",
                           f"{len(names)} trains and {len(lns)} lines for {len(passages)} passages",
                           "one train name and one line per passage")
    for ln in lns:
        if ln not in ("down", "up"):
            raise config_error("passage line", ln, "down, up")
    known = [float("nan")] * len(passages) if speeds is None else [float(v) for v in speeds]
    if len(known) != len(passages):
        raise config_error("speeds", f"{len(known)} speeds for {len(passages)} passages",
                           "one speed (NaN = unknown) per passage")

    def _ok(v: float) -> bool:
        return bool(np.isfinite(v) and v > 0)

    # a passage without any speed cannot be modelled (the chain works in time): left out
    keep = [i for i, p in enumerate(passages) if _ok(known[i]) or _ok(p.speed.speed_m_s)]
    if passages and not keep:
        raise config_error(
            "passage speed", f"none of {len(passages)} passages has one",
            "a TrainPassage event with its speed, or an array estimate (sensors of one line on "
            "two or more bearers a few metres apart)")
    infos = tuple(
        PassageInfo(
            int(passages[i].index),
            known[i] if _ok(known[i]) else float(passages[i].speed.speed_m_s),
            names[i],
            lns[i],
            "event" if _ok(known[i]) else "array",
            float(passages[i].speed.speed_m_s),
        )
        for i in keep
    )
    ev_kept = None if events is None else [int(events[i]) for i in keep]
    if matched is not None and (events is None or len(events) != len(known)):
        raise config_error("events",
                           None if events is None else f"{len(events)} events for {len(known)} passages",
                           "the event index of each passage when matched is given")
    passages = [passages[i] for i in keep]
    lns = [lns[i] for i in keep]
    n, m = len(sensors), len(passages)
    peak = np.full((n, m), np.nan)
    hl = np.full((n, m), np.nan)
    tr = np.full((n, m), np.nan)
    nz = np.full((n, m), np.nan)
    al = np.full((n, m), np.nan)
    n_al = np.zeros(n, dtype=np.int64)
    flags: list[set[str]] = [set() for _ in sensors]
    nb = np.zeros(n, dtype=np.int64)
    for j, p in enumerate(passages):
        for i, s in enumerate(sensors):
            if not cross_line and s.line != lns[j]:
                continue
            w = p.windows.get(s.sensor_id)
            if w is None:
                flags[i].add("not_detected")
                continue
            flags[i].update(w.flags)
            nz[i, j] = float(w.noise_rms_m)
            if "below_noise_floor" in w.flags:
                nb[i] += 1
            if not w.usable:
                continue
            peak[i, j] = w.peak_m
            tr[i, j] = w.trough_m
            al[i, j] = float(getattr(w, "alias_m", np.nan))
            n_al[i] += "aliasing" in w.flags
            ax = np.asarray(w.axle_peaks_m, dtype=np.float64)
            if ax.size > heavy_axles + 1:
                hl[i, j] = float(np.mean(ax[:heavy_axles]) / np.mean(ax[heavy_axles:]))
    with np.errstate(all="ignore"):
        noise = np.asarray(
            [float(np.nanmedian(r)) if np.isfinite(r).any() else np.nan for r in nz], dtype=np.float64
        )
        alias = np.asarray(
            [float(np.nanmedian(r)) if np.isfinite(r).any() else np.nan for r in al], dtype=np.float64
        )
    mv = ms = None
    mf = None
    if matched is not None and ev_kept is not None:
        mv, ms = np.full((n, m), np.nan), np.full((n, m), np.nan)
        mfl: list[set[str]] = [set() for _ in sensors]
        for i, s in enumerate(sensors):
            rs = matched.get(s.sensor_id)
            for j, k in enumerate(ev_kept):
                if rs is None or not 0 <= k < len(rs):
                    mfl[i].add("no_data")
                    continue
                mv[i, j], ms[i, j] = rs[k].value_m, rs[k].sigma_m
                mfl[i].update(rs[k].flags)
        mf = tuple(tuple(sorted(f)) for f in mfl)
    return Measurements(
        sensors,
        infos,
        peak,
        hl,
        tr,
        tuple(tuple(sorted(f)) for f in flags),
        noise=noise,
        n_below_floor=nb,
        alias=alias,
        n_aliasing=n_al,
        matched=mv,
        matched_sigma=ms,
        matched_flags=mf,
    )


def model_matched(
    X: FloatArray,
    w: FloatArray,
    x_sensor_m: float,
    speed_m_s: float,
    axle_offsets: Sequence[float],
    fs_hz: float = 400.0,
    mparams: MatchedParams = DEFAULT_MATCHED,
    fs_sim_hz: float = 2000.0,
) -> float:
    """The matched reading [m, + down] of a model history: ``w`` (n_X,) m bearer deflection at
    front-axle positions ``X`` (n_X,) m (a :class:`~crossover_twin.core.calibration.forward.Sweep`
    row), the train running at ``speed_m_s`` with ``axle_offsets`` [m], the sensor at chainage
    ``x_sensor_m``. The history is put on a time axis (t = X / v, resampled at ``fs_sim_hz``
    as the campaign does) and read through the measurement's own path at the same instants."""
    X = np.asarray(X, dtype=np.float64)
    v = float(speed_m_s)
    dt = 1.0 / fs_sim_hz
    t = X[0] / v + dt * np.arange(int((X[-1] - X[0]) / v / dt) + 1)
    wt = np.interp(v * t, X, np.asarray(w, dtype=np.float64))
    times, wts, _, _ = read_points(x_sensor_m, 0.0, v, axle_offsets, mparams.rest_gap_m)
    return model_matched_reading(float(t[0]), dt, wt, times, wts, fs_hz=fs_hz, mparams=mparams)


def event_of(found: Sequence[PassageResult], t_events: Sequence[float]) -> list[int]:
    """Index of each processed passage's event: the last event (time ``t_events`` [s] on the
    streams' clock, when the front axle passed x = 0, ascending) before the passage's first
    onset, with 1 s margin for the logger clocks; -1 when there is none."""
    t0 = np.asarray(t_events, dtype=np.float64)
    out = []
    for p in found:
        k = int(np.searchsorted(t0, p.t_start_s + 1.0, side="right")) - 1
        out.append(max(k, 0) if t0.size else -1)
    return out


def lines_by_time(
    found: Sequence[PassageResult], t_events: Sequence[float], lines: Sequence[str]
) -> list[str]:
    """The line of each processed passage from the known passage events (:func:`event_of`);
    ``down`` when there are no events (a bag without TrainPassage messages)."""
    return [str(lines[k]) if k >= 0 and len(lines) else "down" for k in event_of(found, t_events)]


def speeds_by_time(
    found: Sequence[PassageResult], t_events: Sequence[float], speeds: Sequence[float]
) -> list[float]:
    """The event speed [m/s] of each processed passage (:func:`event_of`); NaN where there is
    no event or its speed is not a positive number (the array estimate is then used)."""
    out = []
    for k in event_of(found, t_events):
        v = float(speeds[k]) if 0 <= k < len(speeds) else float("nan")
        out.append(v if np.isfinite(v) and v > 0 else float("nan"))
    return out
