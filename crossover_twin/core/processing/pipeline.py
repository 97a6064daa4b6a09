"""The site processing chain over a whole sensor array, live or on a finished bag.

:class:`SiteProcessor` holds one :class:`.channel.SensorChannel` per sensor. Feed it samples
in any chunks (live topics) or all at once (a bag); it groups the windows of all sensors that
overlap in time into passages of one train, estimates the train speed from the array and
keeps every per-sensor value with its quality flags. :func:`summarise` averages over passages
(excluding flagged values, and saying which and why). :func:`model_to_measured` passes a model
displacement history through exactly the same sampling and processing (like with like).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from crossover_twin.core.processing.channel import SensorChannel
from crossover_twin.core.processing.deflection import WindowResult, analyse_window
from crossover_twin.core.processing.params import DEFAULT_PARAMS, ProcessingParams
from crossover_twin.core.processing.speed import SpeedEstimate, estimate_speed
from crossover_twin.core.sensors.layout import SensorLayout
from crossover_twin.core.sensors.mems import G0, IDEAL, MemsLogger, MemsParams


@dataclass(frozen=True)
class PassageResult:
    """One train passage over the array."""

    index: int
    """Running number in order of start time, from 0."""
    t_start_s: float
    """First onset at any sensor [s, bag clock]."""
    t_end_s: float
    """Last activity at any sensor [s, bag clock]."""
    windows: Mapping[str, WindowResult]
    """Per sensor id: what that sensor saw."""
    speed: SpeedEstimate
    n_axles: int
    """Median number of axles detected over the usable windows (0 if none)."""


@dataclass
class SensorSummary:
    """Averages over passages for one sensor (values in m)."""

    sensor_id: str
    per_passage: list[tuple[int, WindowResult]] = field(default_factory=list)
    mean_m: float = float("nan")
    spread_m: float = float("nan")
    """Sample standard deviation over the used passages [m] (NaN with fewer than two)."""
    trough_mean_m: float = float("nan")
    trough_spread_m: float = float("nan")
    n_used: int = 0
    excluded: list[tuple[int, tuple[str, ...]]] = field(default_factory=list)
    """(passage index, flags) of every value left out of the mean."""


class SiteProcessor:
    """Process a sensor array in chunks; results do not depend on the chunking."""

    def __init__(self, layout: SensorLayout, params: ProcessingParams = DEFAULT_PARAMS) -> None:
        self.layout = layout
        self.p = params
        self.channels = {
            s.sensor_id: SensorChannel(s.sensor_id, s.sample_rate_hz, s.range_g, params) for s in layout
        }
        self._pending: list[WindowResult] = []
        self._done: list[PassageResult] = []
        self._count = 0

    def feed(self, sensor_id: str, t: NDArray[np.float64], a: NDArray[np.float64]) -> None:
        """Samples of one sensor: stamps [s] and upward acceleration [m/s², gravity included]."""
        self._pending += self.channels[sensor_id].feed(t, a)

    def poll(self) -> list[PassageResult]:
        """Passages that can no longer change (every sensor is past them)."""
        return self._group(final=False)

    def flush(self) -> list[PassageResult]:
        """End of data: close open windows and return the remaining passages."""
        for ch in self.channels.values():
            self._pending += ch.flush()
        return self._group(final=True)

    def _group(self, final: bool) -> list[PassageResult]:
        wins = sorted(self._pending, key=lambda w: (w.onset_s, w.sensor_id))
        clusters: list[list[WindowResult]] = []
        end = -np.inf
        for w in wins:
            if clusters and w.onset_s <= end:
                clusters[-1].append(w)
                end = max(end, w.end_s)
            else:
                clusters.append([w])
                end = w.end_s
        newest = max((ch.last_t for ch in self.channels.values()), default=-np.inf)
        out: list[PassageResult] = []
        remaining: list[WindowResult] = []
        for ci, cl in enumerate(clusters):
            c_end = max(w.end_s for w in cl)
            closed = (
                final
                or newest > c_end + self.p.group_timeout_s
                or all(ch.last_t > c_end and ch.active_onset > c_end for ch in self.channels.values())
            )
            # Keep time order: a cluster waits for every earlier one.
            if closed and not remaining:
                out.append(self._passage(cl))
            else:
                remaining += cl
            del ci
        self._pending = remaining
        self._done += out
        return out

    def _passage(self, cl: list[WindowResult]) -> PassageResult:
        wins: dict[str, WindowResult] = {}
        for w in cl:
            # Two windows of one sensor in one passage (a pause inside the train): keep the
            # larger, deterministic either way.
            if w.sensor_id not in wins or w.peak_m > wins[w.sensor_id].peak_m:
                wins[w.sensor_id] = w
        ids = [i for i in self.layout.ids if i in wins]
        timing = [
            wins[i]
            for i in ids
            if wins[i].trace.size
            and "missing_data" not in wins[i].flags
            and "truncated_window" not in wins[i].flags
        ]
        timing = self._loaded_line(timing)
        xs = [self.layout[w.sensor_id].x_m for w in timing]
        fs_set = {w.fs_hz for w in timing}
        if timing and len(fs_set) == 1 and all(x is not None for x in xs):
            speed = estimate_speed(
                [w.trace for w in timing],
                [w.grid_t0_s for w in timing],
                fs_set.pop(),
                [float(x) for x in xs if x is not None],
                self.p.speed_min_m_s,
            )
        else:
            speed = SpeedEstimate(float("nan"), "unknown", 0, float("nan"), ("speed_unavailable",))
        usable = [len(wins[i].axle_peaks_m) for i in ids if wins[i].usable]
        res = PassageResult(
            self._count,
            min(w.onset_s for w in cl),
            max(w.end_s for w in cl),
            {i: wins[i] for i in ids},
            speed,
            int(np.median(usable)) if usable else 0,
        )
        self._count += 1
        return res

    def _loaded_line(self, timing: list[WindowResult]) -> list[WindowResult]:
        """The windows of the line the train ran on, for the array speed: the line whose sensors
        deflect most (median peak). The other line's loggers see the train through the long
        bearers and the collars, their records shifted against their bearers' chainages (a
        Down train read fast by 1-6 % with the Up sensors of the 38-58 crop with voids, 0.3-0.5 %
        without them). All windows when that line has fewer than three chainages."""
        by_line: dict[str, list[WindowResult]] = {}
        for w in timing:
            by_line.setdefault(self.layout[w.sensor_id].line, []).append(w)
        if len(by_line) < 2:
            return timing
        line = max(by_line, key=lambda ln: float(np.median([w.peak_m for w in by_line[ln]])))
        own = by_line[line]
        xs = {round(float(x), 1) for w in own if (x := self.layout[w.sensor_id].x_m) is not None}
        return own if len(xs) >= 3 else timing

    @property
    def passages(self) -> list[PassageResult]:
        """All passages closed so far, in time order."""
        return list(self._done)


def process_streams(
    layout: SensorLayout,
    streams: Mapping[str, tuple[NDArray[np.float64], NDArray[np.float64]]],
    params: ProcessingParams = DEFAULT_PARAMS,
    chunk_s: float | None = None,
) -> list[PassageResult]:
    """Whole-record processing of ``{sensor_id: (t [s], a_up [m/s²])}``; with ``chunk_s`` the
    streams are fed in chunks of that duration, interleaved across sensors (live emulation)."""
    sp = SiteProcessor(layout, params)
    ids = [i for i in layout.ids if i in streams]
    if chunk_s is None:
        for i in ids:
            sp.feed(i, *streams[i])
    else:
        t_lo = min(float(streams[i][0][0]) for i in ids if streams[i][0].size)
        t_hi = max(float(streams[i][0][-1]) for i in ids if streams[i][0].size)
        edges = np.arange(t_lo, t_hi + chunk_s, chunk_s)
        cuts = {i: np.searchsorted(streams[i][0], edges, side="left") for i in ids}
        for k in range(edges.size):
            for i in ids:
                c = cuts[i]
                j0 = c[k]
                j1 = c[k + 1] if k + 1 < c.size else streams[i][0].size
                if j1 > j0:
                    sp.feed(i, streams[i][0][j0:j1], streams[i][1][j0:j1])
            sp.poll()
    sp.flush()
    return sp.passages


def summarise(
    passages: Sequence[PassageResult], layout: SensorLayout, statistic: str | int = "peak"
) -> dict[str, SensorSummary]:
    """Mean and spread of the deflection per sensor over passages, flagged values excluded.

    ``statistic``: ``"peak"`` (the largest downward movement per passage, as the site team
    reported), ``"axle_mean"`` (mean over detected axles) or an axle index (0 = first axle).
    """
    out = {s.sensor_id: SensorSummary(s.sensor_id) for s in layout}
    for ps in passages:
        for sid, w in ps.windows.items():
            if sid not in out:
                continue
            s = out[sid]
            s.per_passage.append((ps.index, w))
            val = w.value(statistic)
            if not w.usable or not np.isfinite(val):
                s.excluded.append((ps.index, w.flags if w.flags else ("no_value",)))
    for s in out.values():
        skip = {e[0] for e in s.excluded}
        used = [w for idx, w in s.per_passage if idx not in skip]
        vals = np.asarray([w.value(statistic) for w in used])
        tr = np.asarray([w.trough_m for w in used])
        s.n_used = int(vals.size)
        if vals.size:
            s.mean_m = float(vals.mean())
            s.trough_mean_m = float(tr.mean())
        if vals.size > 1:
            s.spread_m = float(vals.std(ddof=1))
            s.trough_spread_m = float(tr.std(ddof=1))
    return out


def ideal_mems(range_g: float = 16.0) -> MemsParams:
    """A perfect ADXL345-like sensor (no noise, bias, scale, tilt, clock error or dropouts); the
    large range keeps the model's peaks unclipped."""
    return MemsParams(range_g=range_g, noise_density_g=0.0, dropouts_per_hour=0.0)


def model_to_measured(
    t0_s: float,
    dt_s: float,
    w_down_m: NDArray[np.float64],
    *,
    fs_hz: float = 400.0,
    params: ProcessingParams = DEFAULT_PARAMS,
    sensor_id: str = "model",
    logger: bool = True,
) -> WindowResult:
    """Pass a model bearer displacement through the measurement chain (like with like).

    ``w_down_m``: displacement at the sensor position [m, + down] at the solver step ``dt_s``
    [s], first value at ``t0_s``. The record is extended at both ends with its end values
    (bearer at rest) long enough for the detector, sampled by an ideal logger at ``fs_hz``
    (same internal anti-alias filter and sample instants as the emulated MEMS), then run
    through the same detector, window, band-pass, double integration, datum and peak as the
    measurements. Returns the processed :class:`WindowResult` (``peak_m`` is what a site
    measurement of this motion would report).

    ``logger=False`` leaves the logger out: the displacement is sampled at the ``fs_hz`` grid
    and its acceleration taken by the fourth-order central difference (:func:`exact_acceleration`),
    so the chain sees the motion itself, without the emulated anti-alias filter and its sampling
    (the reference of the like-with-like tests: the emulated logger's 2nd-order
    anti-alias filter lets acceleration content above ``fs_hz``/2 fold into the 2-40 Hz band).
    """
    w = np.asarray(w_down_m, dtype=np.float64).ravel()
    p = params
    n_pre = int(np.ceil((p.pre_s + 1.0) / dt_s))
    n_post = int(np.ceil((p.hold_s + p.post_s + 1.0) / dt_s))
    wp = np.concatenate((np.full(n_pre, w[0]), w, np.full(n_post, w[-1])))
    start = t0_s - n_pre * dt_s
    if not logger:
        tg = start + np.arange(int(np.floor((wp.size - 1) * dt_s * fs_hz)) + 1) / fs_hz
        ws = np.interp(tg, start + dt_s * np.arange(wp.size), wp)
        acc = G0 - exact_acceleration(ws, 1.0 / fs_hz)
        ch0 = SensorChannel(sensor_id, fs_hz, None, p)
        wins0 = ch0.feed(tg, acc) + ch0.flush()
        return _one_window(wins0, tg, acc, t0_s, w.size, dt_s, fs_hz, p, sensor_id)
    mp = ideal_mems()
    lg = MemsLogger(
        MemsParams(range_g=mp.range_g, odr_hz=fs_hz, noise_density_g=0.0, dropouts_per_hour=0.0),
        IDEAL,
        np.random.default_rng(0),
    )
    s = lg.record(start, dt_s, wp, quantise=False)
    ch = SensorChannel(sensor_id, fs_hz, None, p)
    wins = ch.feed(s.stamp_s, s.value) + ch.flush()
    return _one_window(wins, s.stamp_s, s.value, t0_s, w.size, dt_s, fs_hz, p, sensor_id)


def _one_window(
    wins: list[WindowResult],
    t: NDArray[np.float64],
    a: NDArray[np.float64],
    t0_s: float,
    n: int,
    dt_s: float,
    fs_hz: float,
    p: ProcessingParams,
    sensor_id: str,
) -> WindowResult:
    """The passage window of a model record (stamps ``t`` [s], upward acceleration ``a``
    [m/s²]) from the detector's ``wins``; one window over the record when the motion was not
    detected or split in several bursts."""
    wins = [x for x in wins if "truncated_window" not in x.flags] or wins
    if len(wins) == 1:
        return wins[0]
    on = wins[0].onset_s if wins else t0_s
    end = wins[-1].end_s if wins else t0_s + (n - 1) * dt_s
    flags = ("not_detected",) if not wins else ()
    return analyse_window(sensor_id, t, a, on, end, fs_hz, None, p, flags)


def exact_acceleration(w: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
    """d²w/dt² of a record sampled at step ``dt`` [s] by the fourth-order central difference
    (-w[k-2] + 16 w[k-1] - 30 w[k] + 16 w[k+1] - w[k+2]) / (12 dt²): relative gain error
    θ⁴/90 (θ = 2π f dt), i.e. 1e-4 at 20 Hz and 0.2 % at 40 Hz for 400 Hz samples (the
    three-point difference: 0.8 % and 3.3 %); the two samples at each end are 0 (the record
    starts and ends at rest)."""
    w = np.asarray(w, dtype=np.float64)
    a = np.zeros_like(w)
    if w.size >= 5:
        a[2:-2] = (-w[:-4] + 16.0 * w[1:-3] - 30.0 * w[2:-2] + 16.0 * w[3:-1] - w[4:]) / (12.0 * dt * dt)
    return a


def model_to_measured_many(
    t0_s: float,
    dt_s: float,
    w_down_m: NDArray[np.float64],
    *,
    fs_hz: float = 400.0,
    params: ProcessingParams = DEFAULT_PARAMS,
) -> NDArray[np.float64]:
    """Like-with-like peak deflection [m, + down] for each column of ``w_down_m`` (n_t, n_sensors)."""
    w = np.atleast_2d(np.asarray(w_down_m, dtype=np.float64))
    if w.shape[0] == 1 and w.shape[1] > 1 and w_down_m.ndim == 1:
        w = w.T
    return np.asarray(
        [model_to_measured(t0_s, dt_s, w[:, j], fs_hz=fs_hz, params=params).peak_m for j in range(w.shape[1])]
    )
