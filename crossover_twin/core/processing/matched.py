"""Matched readings: a sensor's processed deflection READ at known axle times (not detected).

The detector (:mod:`.deflection`) only reports a passage at a sensor whose motion clears its
noise floor (5 × the quiet-time displacement rms); smaller motions are ``below_noise_floor`` or
never detected. But the train's axle times are known without that sensor: the passage event
gives the time ``t_ev`` [s] the front axle passed x = 0 and the speed ``v`` [m/s], and the
calibrator knows the train's axle offsets ``o_k`` [m behind the front axle], so axle ``k``
stands over a sensor at chainage ``x_s`` at ``t_k = t_ev + (x_s + o_k) / v``. A linear reading
of the processed displacement at those instants then averages the noise down instead of
thresholding it away.

Reading (same chain as the detector: resample onto the 1/fs grid, 2–40 Hz zero-phase
band-pass, double integration, + down)::

    r = mean_k w(t_k) − mean_j w(τ_j)

``τ_j`` are rest instants: the middle of every inter-axle gap of at least ``rest_gap_m``
(mid-vehicle), where the bearer is near rest; subtracting them replaces the detector's CDF
datum (a mode search that needs a signal above the noise) and, being local, cancels most of the
low-frequency displacement noise the double integration makes. ``r`` is linear in the data, so
its noise is ``σ² = cᵀ C c`` with ``c`` the reading's weights (+1/K, −1/J) and
``C_ij = R(t_i − t_j)`` the autocovariance of the processed noise, estimated from quiet lead-ins
(pooled over a sensor's passages: the logger noise is stationary) and set to 0 beyond
``max_lag_s``. A model history is read through exactly the same path
(:func:`model_matched_reading`: ideal logger, same segment, same instants) — like with like.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crossover_twin.core.processing.filters import accel_to_displacement
from crossover_twin.core.processing.params import DEFAULT_PARAMS, ProcessingParams
from crossover_twin.core.sensors.layout import SensorLayout
from crossover_twin.core.sensors.mems import IDEAL, MemsLogger, MemsParams

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class MatchedParams:
    """Settings of the matched reading (defaults in one place)."""

    rest_gap_m: float = 6.0
    """Inter-axle gaps at least this long get a rest instant at their middle [m]; the
    intercity train's mid-loco (7.2 m) and mid-coach (13.4 m) gaps, not the 4.4–5 m
    inter-vehicle gaps."""
    pre_s: float = 3.0
    """Record processed before the first axle reaches the sensor [s] (filter settling)."""
    post_s: float = 2.5
    """... and after the last axle [s]."""
    quiet_s: float = 4.0
    """Length of the quiet lead-in whose processed noise gives the autocovariance [s]."""
    quiet_margin_s: float = 1.0
    """The lead-in ends this long before the front axle reaches the sensor [s] (45 m at 45 m/s:
    the bearer is still at rest)."""
    max_lag_s: float = 1.0
    """Autocovariance lags beyond this are taken as 0 [s] (the 2 Hz high-pass decorrelates the
    processed noise within ~0.5 s; longer lags of a 4 s record are estimator noise)."""
    edge_s: float = 0.25
    """Trimmed from each end of a processed quiet segment (filter edge effects) [s]."""
    max_shift_s: float = 0.025
    """Largest logger clock offset searched [s] (the loggers' residual offset is σ 5 ms after
    synchronisation, :class:`crossover_twin.core.sensors.mems.MemsParams`)."""
    shift_step_s: float = 0.0005
    """Step of the clock-offset search [s] (refined by a parabola through the best three)."""
    align_snr: float = 10.0
    """A passage whose reading exceeds this many sigma times its noise sets the sensor's clock
    offset [-]; a sensor with none is read at offset 0 and flagged ``clock_unaligned``."""


DEFAULT_MATCHED = MatchedParams()


@dataclass(frozen=True)
class MatchedReading:
    """One passage read at one sensor.

    ``value_m`` [m, + down] the reading r (e.g. 0.05e-3 on an Up sensor under a Down train),
    NaN when the data did not cover the instants; ``sigma_m`` [m] its noise standard deviation
    (e.g. 8e-6), NaN when no quiet lead-in was found; ``noise_rms_m`` [m] processed noise rms of
    the lead-in(s) behind ``sigma_m``; ``n_axles``, ``n_rest`` instants used; ``flags``:
    ``missing_data`` (too many dropouts in the segment), ``no_quiet`` (no lead-in),
    ``no_data``, ``clock_unaligned`` (no passage clear enough to measure the logger's clock
    offset: read at offset 0); ``shift_s`` [s] the logger clock offset the instants were
    shifted by (device clock minus event clock, e.g. 0.004)."""

    value_m: float
    sigma_m: float
    noise_rms_m: float
    n_axles: int
    n_rest: int
    flags: tuple[str, ...] = ()
    shift_s: float = 0.0


def read_points(
    x_sensor_m: float,
    t_front_s: float,
    speed_m_s: float,
    offsets_m: Sequence[float] | FloatArray,
    rest_gap_m: float,
) -> tuple[FloatArray, FloatArray, int, int]:
    """Instants [s] and weights of the reading at a sensor at chainage ``x_sensor_m`` for a
    train whose front axle passes x = 0 at ``t_front_s`` at ``speed_m_s`` (towards +x), axles
    ``offsets_m`` behind it. Returns (times, weights, n_axles, n_rest)."""
    o = np.sort(np.asarray(offsets_m, dtype=np.float64))
    gaps = np.diff(o)
    mids = 0.5 * (o[:-1] + o[1:])[gaps >= rest_gap_m]
    ta = t_front_s + (x_sensor_m + o) / speed_m_s
    tr = t_front_s + (x_sensor_m + mids) / speed_m_s
    w = np.r_[np.full(ta.size, 1.0 / ta.size), np.full(tr.size, -1.0 / tr.size) if tr.size else np.zeros(0)]
    return (
        np.asarray(np.r_[ta, tr], dtype=np.float64),
        np.asarray(w, dtype=np.float64),
        int(ta.size),
        int(tr.size),
    )


def processed_segment(
    t: FloatArray, a: FloatArray, t0: float, t1: float, fs: float, params: ProcessingParams = DEFAULT_PARAMS
) -> tuple[FloatArray, FloatArray, int, float]:
    """The chain's displacement [m, + down] of the samples stamped in [t0, t1]: resampled onto the
    1/fs grid from the first stamp, band-passed, integrated twice. Returns (grid times, w,
    missing samples, longest gap [s]); empty arrays when fewer than 8 samples fall inside."""
    i0 = int(np.searchsorted(t, t0, side="left"))
    i1 = int(np.searchsorted(t, t1, side="right"))
    ts, as_ = t[i0:i1], a[i0:i1]
    if ts.size < 8:
        return np.zeros(0), np.zeros(0), 0, float("inf")
    n = int(round((float(ts[-1]) - float(ts[0])) * fs)) + 1
    tg = float(ts[0]) + np.arange(n) / fs
    n_missing = int(n - np.unique(np.rint((ts - ts[0]) * fs)).size)
    gap = float(np.max(np.diff(ts)) - 1.0 / fs) if ts.size > 1 else 0.0
    ag = np.interp(tg, ts, as_)
    w = -accel_to_displacement(ag, fs, params.f_low_hz, params.f_high_hz, params.order)
    return tg, np.asarray(w, dtype=np.float64), n_missing, max(gap, 0.0)


def read(tg: FloatArray, w: FloatArray, times: FloatArray, weights: FloatArray) -> float:
    """Σ weights · w(times), w linearly interpolated on its grid; NaN when an instant is outside."""
    if tg.size < 2 or times.min() < tg[0] or times.max() > tg[-1]:
        return float("nan")
    return float(np.dot(weights, np.interp(times, tg, w)))


def quiet_autocov(
    t: FloatArray,
    a: FloatArray,
    t0: float,
    t1: float,
    fs: float,
    params: ProcessingParams = DEFAULT_PARAMS,
    mparams: MatchedParams = DEFAULT_MATCHED,
) -> FloatArray | None:
    """Biased autocovariance [m²] of the processed displacement noise of the quiet samples in
    [t0, t1], lags 0 … max_lag_s at 1/fs (None when the segment is too short: less than
    max_lag_s + 2 edges + 0.5 s)."""
    tg, w, _, _ = processed_segment(t, a, t0, t1, fs, params)
    e = int(mparams.edge_s * fs)
    L = int(mparams.max_lag_s * fs)
    if w.size < 2 * e + L + int(0.5 * fs):
        return None
    x = w[e:-e] - np.mean(w[e:-e])
    n = x.size
    nf = 1 << int(np.ceil(np.log2(2 * n)))
    f = np.fft.rfft(x, nf)
    r = np.fft.irfft(f * np.conj(f), nf)[: L + 1] / n
    return np.asarray(r, dtype=np.float64)


def reading_sigma(R: FloatArray, fs: float, times: FloatArray, weights: FloatArray) -> float:
    """Noise standard deviation [m] of Σ weights · w(times) for stationary noise of
    autocovariance ``R`` (lags 0, 1/fs, …; 0 beyond); the linear interpolation between grid
    samples is ignored (it can only lower the variance by less than the within-sample share)."""
    lag = np.abs(times[:, None] - times[None, :]) * fs
    C = np.interp(lag, np.arange(R.size, dtype=np.float64), R, right=0.0)
    v = float(weights @ C @ weights)
    return float(np.sqrt(max(v, 0.0)))


def model_matched_reading(
    t0_s: float,
    dt_s: float,
    w_down_m: FloatArray,
    times: FloatArray,
    weights: FloatArray,
    *,
    fs_hz: float = 400.0,
    params: ProcessingParams = DEFAULT_PARAMS,
    mparams: MatchedParams = DEFAULT_MATCHED,
) -> float:
    """The matched reading [m, + down] of a model (or noise-free truth) displacement history
    ``w_down_m`` at step ``dt_s`` from ``t0_s`` (bearer at rest before and after): recorded by
    an ideal logger at ``fs_hz`` (as :func:`.pipeline.model_to_measured`), processed over the
    same segment and read at the same instants as the measurement."""
    w = np.asarray(w_down_m, dtype=np.float64).ravel()
    lo = float(times.min()) - mparams.pre_s - 1.0
    hi = float(times.max()) + mparams.post_s + 1.0
    n_pre = max(int(np.ceil((t0_s - lo) / dt_s)), 0)
    n_post = max(int(np.ceil((hi - (t0_s + (w.size - 1) * dt_s)) / dt_s)), 0)
    wp = np.concatenate((np.full(n_pre, w[0]), w, np.full(n_post, w[-1])))
    st, sa = _ideal_record(t0_s - n_pre * dt_s, dt_s, wp, fs_hz)
    tg, wg, _, _ = processed_segment(
        st,
        sa,
        float(times.min()) - mparams.pre_s,
        float(times.max()) + mparams.post_s,
        fs_hz,
        params,
    )
    return read(tg, wg, times, weights)


def _curve(
    tg: FloatArray, w: FloatArray, times: FloatArray, weights: FloatArray, shifts: FloatArray
) -> FloatArray:
    """Reading at every clock shift (NaN where the shifted instants leave the record)."""
    if tg.size < 2:
        return np.full(shifts.size, np.nan)
    q = times[None, :] + shifts[:, None]
    out = np.interp(q, tg, w) @ weights
    bad = (q.min(axis=1) < tg[0]) | (q.max(axis=1) > tg[-1])
    return np.asarray(np.where(bad, np.nan, out), dtype=np.float64)


def _best_shift(total: FloatArray, shifts: FloatArray) -> float:
    """Shift of the largest summed reading, refined by a parabola through the best three."""
    j = int(np.nanargmax(total))
    if 0 < j < total.size - 1 and np.isfinite(total[j - 1]) and np.isfinite(total[j + 1]):
        y0, y1, y2 = total[j - 1], total[j], total[j + 1]
        den = y0 - 2.0 * y1 + y2
        if den < 0:
            return float(shifts[j] + 0.5 * (y0 - y2) / den * (shifts[1] - shifts[0]))
    return float(shifts[j])


def _ideal_record(t0_s: float, dt_s: float, w: FloatArray, fs_hz: float) -> tuple[FloatArray, FloatArray]:
    """Stamps [s] and upward acceleration [m/s²] of an ideal logger (the emulated MEMS's
    anti-alias filter and sample instants, no noise or errors) on the motion ``w`` [m, + down]."""
    lg = MemsLogger(
        MemsParams(range_g=16.0, odr_hz=fs_hz, noise_density_g=0.0, dropouts_per_hour=0.0),
        IDEAL,
        np.random.default_rng(0),
    )
    s = lg.record(t0_s, dt_s, w, quantise=False)
    return np.asarray(s.stamp_s, dtype=np.float64), np.asarray(s.value, dtype=np.float64)


def chain_delay(
    speed_m_s: float,
    axle_offsets: Sequence[float] | FloatArray,
    fs_hz: float = 400.0,
    params: ProcessingParams = DEFAULT_PARAMS,
    mparams: MatchedParams = DEFAULT_MATCHED,
) -> float:
    """Shift [s] at which the reading of a perfectly clocked logger is largest: the logger's
    anti-alias filter is causal and delays the record (≈ 1.6 ms measured for the emulated
    ADXL345 at 400 Hz), so the largest reading is not at the nominal instants even with an exact
    clock. Found on a symmetric stand-in (a 1 m-wide bell under each axle) at this speed; the
    clock offset of a logger is its best shift minus this."""
    v = float(speed_m_s)
    o = np.asarray(axle_offsets, dtype=np.float64)
    dt = 1.0 / 2000.0
    t = np.arange(-mparams.pre_s - 1.0, (float(o.max()) + 20.0) / v + mparams.post_s + 1.0, dt)
    d = v * t[:, None] - o[None, :]
    w = np.asarray(1e-3 * np.sum(np.exp(-0.5 * d**2), axis=1), dtype=np.float64)
    ts, a = _ideal_record(float(t[0]), dt, w, fs_hz)
    times, wts, _, _ = read_points(0.0, 0.0, v, o, mparams.rest_gap_m)
    tg, wg, _, _ = processed_segment(
        ts, a, float(times.min()) - mparams.pre_s, float(times.max()) + mparams.post_s, fs_hz, params
    )
    shifts = np.arange(
        -mparams.max_shift_s, mparams.max_shift_s + 0.5 * mparams.shift_step_s, mparams.shift_step_s
    )
    return _best_shift(_curve(tg, wg, times, wts, shifts), shifts)


def matched_readings(
    layout: SensorLayout,
    streams: Mapping[str, tuple[FloatArray, FloatArray]],
    t_events: Sequence[float],
    speeds: Sequence[float],
    axle_offsets: Sequence[float] | Sequence[Sequence[float]],
    params: ProcessingParams = DEFAULT_PARAMS,
    mparams: MatchedParams = DEFAULT_MATCHED,
) -> dict[str, list[MatchedReading]]:
    """Every sensor read at every passage event: ``{sensor_id: [reading per event]}``.

    ``t_events`` [s] time the front axle passed x = 0 (ascending, the event clock),
    ``speeds`` [m/s] each event's speed, ``axle_offsets`` [m] the train's axles behind its front
    axle: one train for all events, or one sequence per event (mixed traffic). A sensor's noise
    autocovariance is pooled over the quiet lead-ins before each of its passages (after the
    previous train has left it).

    Logger clock: the processed deflection is sharp in time (the 2–40 Hz band keeps the
    per-axle detail: a 10 ms clock offset at 45 m/s lowers a Down cess reading by a third,
    measured), so each logger's clock offset is measured once, on its passages whose reading
    at the best shift exceeds ``align_snr`` × sigma (the shift of the largest summed reading
    over those passages, searched over ±``max_shift_s``, less the chain's own delay
    :func:`chain_delay`), and applied to all its readings. A
    sensor with no such passage is read at offset 0 and flagged ``clock_unaligned`` (its
    readings are then biased low by the unknown offset). Sensors without a chainage (``x_m``
    None) or a stream get ``no_data`` readings."""
    te = [float(x) for x in t_events]
    vs = [float(x) for x in speeds]
    if len(te) != len(vs):
        raise ValueError("matched_readings needs one speed per event")
    per_event = len(axle_offsets) > 0 and not np.isscalar(axle_offsets[0])
    offs = [np.asarray(x, dtype=np.float64) for x in axle_offsets] if per_event else (
        [np.asarray(axle_offsets, dtype=np.float64)] * len(te))
    if len(offs) != len(te):
        raise ValueError("matched_readings needs one train's axle offsets per event")
    nan_r = MatchedReading(float("nan"), float("nan"), float("nan"), 0, 0, ("no_data",))
    shifts = np.arange(
        -mparams.max_shift_s, mparams.max_shift_s + 0.5 * mparams.shift_step_s, mparams.shift_step_s
    )
    i0 = int(np.argmin(np.abs(shifts)))
    cache: dict[tuple[float, float, tuple[float, ...]], float] = {}

    def delay_of(v: float, fs: float, o: FloatArray) -> float:
        key = (round(v, 1), fs, tuple(o.tolist()))
        if key not in cache:
            cache[key] = chain_delay(key[0], o, fs, params, mparams)
        return cache[key]

    out: dict[str, list[MatchedReading]] = {}
    for s in layout:
        st = streams.get(s.sensor_id)
        if st is None or s.x_m is None:
            out[s.sensor_id] = [nan_r] * len(te)
            continue
        t, a = np.asarray(st[0], dtype=np.float64), np.asarray(st[1], dtype=np.float64)
        fs = float(s.sample_rate_hz)
        pts: list[tuple[FloatArray, FloatArray, int, int] | None] = []
        for tk, vk, o in zip(te, vs, offs, strict=True):
            ok = np.isfinite(vk) and vk > 0 and np.isfinite(tk)
            pts.append(read_points(float(s.x_m), tk, vk, o, mparams.rest_gap_m) if ok else None)
        # pooled noise autocovariance over the lead-ins
        Rs = []
        prev_end = -np.inf
        for p in pts:
            if p is None:
                continue
            times, _, na, _ = p
            q1 = float(times[:na].min()) - mparams.quiet_margin_s
            q0 = max(q1 - mparams.quiet_s, prev_end + mparams.quiet_margin_s)
            R = quiet_autocov(t, a, q0, q1, fs, params, mparams) if q1 > q0 else None
            if R is not None:
                Rs.append(R)
            prev_end = float(times[:na].max())
        Rp = np.mean(np.vstack(Rs), axis=0) if Rs else None
        Row = tuple[tuple[FloatArray, FloatArray, int, int], float, FloatArray | None, list[str]]
        rows: list[Row | None] = []
        for p in pts:
            if p is None:
                rows.append(None)
                continue
            times, wts, na, nr = p
            lo, hi = float(times.min()) - mparams.pre_s, float(times.max()) + mparams.post_s
            tg, w, n_missing, gap = processed_segment(t, a, lo, hi, fs, params)
            flags = []
            if tg.size == 0:
                flags.append("no_data")
            elif n_missing > params.max_missing_fraction * tg.size or gap > params.max_gap_s:
                flags.append("missing_data")
            if Rp is None:
                flags.append("no_quiet")
            sig = reading_sigma(Rp, fs, times, wts) if Rp is not None else float("nan")
            curve = _curve(tg, w, times, wts, shifts) if not flags or flags == ["no_quiet"] else None
            rows.append((p, sig, curve, flags))
        # the logger's clock offset from its clear passages
        total = np.zeros(shifts.size)
        n_clear = 0
        delays = []
        for r, vk, o in zip(rows, vs, offs, strict=True):
            if r is None or r[2] is None or not np.isfinite(r[1]) or not np.isfinite(r[2]).all():
                continue
            c = r[2]
            if np.nanmax(c) > mparams.align_snr * r[1]:
                total += c / np.nanmax(c)
                n_clear += 1
                delays.append(delay_of(vk, fs, o))
        # the logger's clock offset: its best shift less the chain's own delay at those speeds
        clock = _best_shift(total, shifts) - float(np.mean(delays)) if n_clear else 0.0
        res = []
        for r in rows:
            if r is None:
                res.append(nan_r)
                continue
            (times, wts, na, nr), sig, curve, flags = r
            if not n_clear:
                flags = [*flags, "clock_unaligned"]
            val = float("nan")
            if curve is not None:
                val = float(np.interp(clock, shifts, curve)) if np.isfinite(curve).all() else curve[i0]
            if not np.isfinite(val):
                flags = [*flags, "no_data"]
            rms = float(np.sqrt(Rp[0])) if Rp is not None else float("nan")
            res.append(MatchedReading(val, sig, rms, na, nr, tuple(sorted(set(flags))), clock))
        out[s.sensor_id] = res
    return out
