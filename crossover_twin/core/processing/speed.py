"""Train speed from the sensor array: time delays between bearers of known chainage.

Each sensor's deflection trace of a passage is cross-correlated with its neighbour's along the
line (small spacing, so the delay is unambiguous even for a train of identical coaches); the
median of the neighbour speeds is the first estimate. Every sensor's delay to a reference
sensor is then searched near the delay that estimate predicts, refined to a fraction of a
sample (parabola through the correlation peak), and the speed is the least-squares slope of
chainage against delay (outliers beyond 3 median absolute deviations are dropped once).

The fit assumes every sensor sees the same history shifted by its chainage / speed, so the
pipeline gives it the loaded line's sensors only (``SiteProcessor._loaded_line``: the other
line's loggers see the train through the long bearers and collars, shifted against their
chainages). Where the
influence lines are skewed that reads fast: on a short cropped model site (Down 40-54, 11 m)
2-5 % after the model's crop-end load ramp was cut to 1.5 m (19 % with the old 6 m ramp), 6-14 %
with three voids inside that crop; 0.1-0.2 % on the full site. The calibrator therefore uses a
passage's TrainPassage event speed when the bag has one and this estimate only as the fallback
(``calibration.data.from_passages(speeds=)``, ``PassageInfo.speed_source``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import fft as sfft

from crossover_twin.core.processing import kernels as kn


@dataclass(frozen=True)
class SpeedEstimate:
    speed_m_s: float
    """Train speed [m/s], > 0; NaN when it could not be estimated."""
    direction: str
    """``"down"`` (+x, the Down line's direction of travel), ``"up"`` (−x) or ``"unknown"``."""
    n_sensors: int
    """Sensors used in the final fit."""
    residual_m: float
    """Rms residual of chainage against delay [m]."""
    flags: tuple[str, ...] = ()


def _xcorr(spec: NDArray[np.complex128], pairs: list[tuple[int, int]], nfft: int) -> NDArray[np.float64]:
    """Cross-correlations ``c[k, lag] = sum a[n] b[n - lag]`` (lag modulo ``nfft``) of the record
    pairs (a, b) = ``pairs[k]`` from their real FFTs ``spec`` (rows, length ``nfft``: the record
    length plus the largest |lag| wanted, so those lags have no wrap-around), one inverse
    transform for all pairs."""
    ia = np.fromiter((p[0] for p in pairs), dtype=np.int64, count=len(pairs))
    ib = np.fromiter((p[1] for p in pairs), dtype=np.int64, count=len(pairs))
    return np.asarray(sfft.irfft(kn.cross_spectra_nb(spec, ia, ib), nfft, axis=1))


def _peak_lags(
    cc: NDArray[np.float64], lo: list[int], hi: list[int]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per correlation row of ``cc``: the lag (samples, fractional) maximising it for lag in
    [lo, hi] (parabola through the peak), and the correlation there."""
    return kn.peak_lags_nb(cc, np.asarray(lo, dtype=np.int64), np.asarray(hi, dtype=np.int64))


def estimate_speed(
    traces: list[NDArray[np.float64]],
    t0s: list[float],
    fs: float,
    x_m: list[float],
    speed_min_m_s: float = 2.0,
) -> SpeedEstimate:
    """Speed of one passage from per-sensor deflection traces.

    ``traces[i]`` [m] starts at ``t0s[i]`` [s] on a grid of 1/``fs``; ``x_m[i]`` is the sensor's
    chainage along the Down line [m].
    """
    nan = float("nan")
    ok = [i for i, tr in enumerate(traces) if tr.size > 8 and np.all(np.isfinite(tr)) and np.isfinite(x_m[i])]
    if len({round(x_m[i], 1) for i in ok}) < 3:
        return SpeedEstimate(nan, "unknown", len(ok), nan, ("speed_unavailable",))
    t_start = min(t0s[i] for i in ok)
    t_end = max(t0s[i] + (traces[i].size - 1) / fs for i in ok)
    n = int(round((t_end - t_start) * fs)) + 1
    x = np.asarray([x_m[i] for i in ok])
    order = np.argsort(x, kind="stable")
    max_lag = n - 1
    pairs: list[tuple[int, int]] = []
    lims: list[int] = []
    prev = order[0]
    for j in order[1:]:
        dx = x[j] - x[prev]
        if dx < 0.1:
            continue
        pairs.append((int(j), int(prev)))
        lims.append(min(max_lag, int(np.ceil(dx / speed_min_m_s * fs))))
        prev = j
    # the FFT just long enough for the largest lag searched (no wrap-around into it); the rows
    # are laid out that long, zero beyond the record, so the transforms pad nothing
    nfft = sfft.next_fast_len(n + max(lims), real=True) if pairs else n
    grid = np.zeros((len(ok), nfft))
    for r, i in enumerate(ok):
        k0 = int(round((t0s[i] - t_start) * fs))
        # Shift by the sub-sample part of the start so every row is on the common grid.
        tt = t_start + (k0 + np.arange(traces[i].size)) / fs
        src_t = t0s[i] + np.arange(traces[i].size) / fs
        row = np.interp(tt, src_t, traces[i], left=0.0, right=0.0)
        grid[r, k0 : k0 + row.size] = row[: max(0, min(row.size, n - k0))]
    rec = grid[:, :n]
    rec -= rec.mean(axis=1, keepdims=True)
    e = np.einsum("ij,ij->i", rec, rec)
    pair_v = []
    if pairs:
        # every row's spectrum once, each row taking part in up to two correlations
        spec = sfft.rfft(grid, axis=1)
        lags, _ = _peak_lags(_xcorr(spec, pairs, nfft), [-lim for lim in lims], lims)
        for (j, prev), lag in zip(pairs, lags.tolist(), strict=True):
            if abs(lag) > 0.25:
                pair_v.append(float(x[j] - x[prev]) * fs / lag)
    if not pair_v:
        return SpeedEstimate(nan, "unknown", len(ok), nan, ("speed_unavailable",))
    v0 = float(np.median(pair_v))
    ref = int(order[len(order) // 2])
    taus, xs = [], []
    windows: list[tuple[int, int, int]] = []
    for r in range(len(ok)):
        pred = (x[r] - x[ref]) / v0 * fs
        half = 0.2 * abs(pred) + 0.05 * fs
        lo, hi = int(np.floor(pred - half)), int(np.ceil(pred + half))
        lo, hi = max(lo, -max_lag), min(hi, max_lag)
        if lo <= hi:
            windows.append((r, lo, hi))
    if windows:
        need = n + max(max(-lo, hi, 0) for _, lo, hi in windows)
        if need > nfft:  # the first spectra are long enough for these lags (the usual case)
            nfft = sfft.next_fast_len(need, real=True)
            spec = sfft.rfft(grid, nfft, axis=1)
        cr = _xcorr(spec, [(r, ref) for r, _, _ in windows], nfft)
        lags, peaks = _peak_lags(cr, [lo for _, lo, _ in windows], [hi for _, _, hi in windows])
        for (r, _, _), lag, peak in zip(windows, lags.tolist(), peaks.tolist(), strict=True):
            norm = float(np.sqrt(float(e[r] * e[ref])))
            rho = peak / norm if norm > 0 else 0.0
            if rho > 0.3:
                taus.append(lag / fs)
                xs.append(x[r] - x[ref])
    tau_a, x_a = np.asarray(taus), np.asarray(xs)
    flags: list[str] = []
    for it in range(3):
        if tau_a.size < 3 or np.ptp(tau_a) <= 0:
            return SpeedEstimate(nan, "unknown", int(tau_a.size), nan, ("speed_unavailable",))
        slope, icpt = np.polyfit(tau_a, x_a, 1)
        res = x_a - (slope * tau_a + icpt)
        mad = float(np.median(np.abs(res - np.median(res))))
        bad = np.abs(res) > max(3.0 * 1.4826 * mad, 0.5)
        if not bad.any() or it == 2:
            break
        flags.append("speed_outliers_dropped")
        tau_a, x_a = tau_a[~bad], x_a[~bad]
    rms = float(np.sqrt(np.mean(res**2)))
    return SpeedEstimate(
        float(abs(slope)), "down" if slope > 0 else "up", int(tau_a.size), rms, tuple(sorted(set(flags)))
    )
