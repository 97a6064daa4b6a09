"""numba kernels of the site processing chain: arrays and scalars in, arrays out.

The one home of the chain's numerics, used by the measured path (:mod:`.filters`,
:mod:`.deflection`) and by the calibration's fused chain
(:mod:`crossover_twin.core.calibration._kernels`): the biquad cascade in scipy's operation order
(direct form II transposed, section by section, so the values are scipy ``sosfilt``'s), the
zero-phase band-pass with odd padding (scipy ``sosfiltfilt``), the twice-integrated
displacement (trapezoid rule, linear detrend), the datum from the cumulative distribution and
the streaming detector.

numba's on-disk cache keys a kernel on its own source file only: after editing a kernel here,
the caches of kernels in other modules that call it (``calibration/_kernels.py``) are stale
until their ``__pycache__`` entries are removed (a fresh checkout has none).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray


@njit(cache=True)
def ingest_nb(
    t: NDArray[np.float64], a: NDArray[np.float64], last_t: float, tol: float, keep: NDArray[np.bool_]
) -> tuple[float, int, int, int]:
    """Mark the samples that advance the clock by more than ``tol`` [s] among those whose stamp
    and value are both finite (the others are not kept and not compared); returns (new last
    time, non-finite, duplicates, out-of-order). ``keep`` is written in place."""
    n_nan = 0
    n_dup = 0
    n_ooo = 0
    for i in range(t.size):
        ti = t[i]
        if not (np.isfinite(ti) and np.isfinite(a[i])):
            keep[i] = False
            n_nan += 1
        elif ti > last_t + tol:
            keep[i] = True
            last_t = ti
        elif ti >= last_t - tol:
            keep[i] = False
            n_dup += 1
        else:
            keep[i] = False
            n_ooo += 1
    return last_t, n_nan, n_dup, n_ooo


@njit(cache=True)
def gaps_and_jumps_nb(
    t: NDArray[np.float64], prev_t: float, first_ever: bool, jump_s: float, gap_s: float, fs: float
) -> tuple[int, float, NDArray[np.int64]]:
    """Forward steps of the stamps ``t`` (the first from ``prev_t``; not counted when
    ``first_ever``): (steps above ``gap_s`` and at most ``jump_s``, the samples they miss at rate
    ``fs``, the indices of the steps above ``jump_s``)."""
    n_gaps = 0
    missing = 0.0
    jumps = np.empty(t.size, dtype=np.int64)
    n_j = 0
    prev = prev_t
    for i in range(t.size):
        d = t[i] - prev
        prev = t[i]
        if i == 0 and first_ever:
            continue
        if d > jump_s:
            jumps[n_j] = i
            n_j += 1
        elif d > gap_s:
            n_gaps += 1
            missing += np.rint(d * fs) - 1.0
    return n_gaps, missing, jumps[:n_j]


@njit(cache=True)
def hysteresis(
    t: NDArray[np.float64],
    rms: NDArray[np.float64],
    thr_on: float,
    thr_off: float,
    hold_s: float,
    min_active_s: float,
    state: NDArray[np.float64],
    events: NDArray[np.float64],
) -> int:
    """Passage on/off detector with hold time.

    ``state`` = [active (0/1), onset time, last active time] is updated in place, so calling it
    chunk by chunk gives the same events as one call. Each event row is
    (onset, last active, time it was closed). Returns the number of events written.
    """
    active = state[0] > 0.5
    onset = state[1]
    last = state[2]
    n_ev = 0
    for i in range(t.size):
        ti = t[i]
        r = rms[i]
        if not active:
            if r > thr_on:
                active = True
                onset = ti
                last = ti
        else:
            if r > thr_off:
                last = ti
            elif ti - last > hold_s:
                if last - onset >= min_active_s:
                    events[n_ev, 0] = onset
                    events[n_ev, 1] = last
                    events[n_ev, 2] = ti
                    n_ev += 1
                active = False
    state[0] = 1.0 if active else 0.0
    state[1] = onset
    state[2] = last
    return n_ev


LANES = 4
"""Records filtered together by :func:`cascade_lanes_nb` (independent recursions side by side)."""


@njit(cache=True, inline="always")
def cascade_lanes_nb(Xe: NDArray[np.float64], i: int, xv: NDArray[np.float64], z: NDArray[np.float64],
                     sos: NDArray[np.float64]) -> None:
    """Sample ``i`` of the LANES records ``Xe[:, lane]`` through the biquad cascade ``sos``
    with the per-lane states ``z`` (n_sections, 2, LANES), in place (direct form II
    transposed, section by section: scipy's operation order). ``xv``: a LANES scratch row."""
    for lane in range(LANES):
        xv[lane] = Xe[i, lane]
    for s in range(sos.shape[0]):
        b0 = sos[s, 0]
        b1 = sos[s, 1]
        b2 = sos[s, 2]
        a1c = sos[s, 4]
        a2c = sos[s, 5]
        for lane in range(LANES):
            xs = xv[lane]
            yc = b0 * xs + z[s, 0, lane]
            z[s, 0, lane] = b1 * xs - a1c * yc + z[s, 1, lane]
            z[s, 1, lane] = b2 * xs - a2c * yc
            xv[lane] = yc
    for lane in range(LANES):
        Xe[i, lane] = xv[lane]


_States4 = tuple[float, float, float, float, float, float, float, float]
"""The 8 states (z0, z1 of each section) of a four-section cascade."""


@njit(inline="always")
def _sos4(sos: NDArray[np.float64]) -> tuple[float, ...]:
    """The 20 coefficients (b0, b1, b2, a1, a2 of each section) of a four-section cascade."""
    return (sos[0, 0], sos[0, 1], sos[0, 2], sos[0, 4], sos[0, 5],
            sos[1, 0], sos[1, 1], sos[1, 2], sos[1, 4], sos[1, 5],
            sos[2, 0], sos[2, 1], sos[2, 2], sos[2, 4], sos[2, 5],
            sos[3, 0], sos[3, 1], sos[3, 2], sos[3, 4], sos[3, 5])


@njit(inline="always")
def _biquad4(xs: float, c: tuple[float, ...], q: _States4) -> tuple[float, _States4]:
    """One sample through the four-section cascade (direct form II transposed, scipy's
    operation order): ``c`` from :func:`_sos4`, ``q`` the 8 states (z0, z1 of each section);
    returns (output, new states). Inlined, the coefficients and states stay in registers."""
    z00, z01, z10, z11, z20, z21, z30, z31 = q
    yc = c[0] * xs + z00
    z00 = c[1] * xs - c[3] * yc + z01
    z01 = c[2] * xs - c[4] * yc
    xs = yc
    yc = c[5] * xs + z10
    z10 = c[6] * xs - c[8] * yc + z11
    z11 = c[7] * xs - c[9] * yc
    xs = yc
    yc = c[10] * xs + z20
    z20 = c[11] * xs - c[13] * yc + z21
    z21 = c[12] * xs - c[14] * yc
    xs = yc
    yc = c[15] * xs + z30
    z30 = c[16] * xs - c[18] * yc + z31
    z31 = c[17] * xs - c[19] * yc
    return yc, (z00, z01, z10, z11, z20, z21, z30, z31)


@njit(cache=True)
def _cascade4_nb(x: NDArray[np.float64], lo: int, hi: int, step: int, sos: NDArray[np.float64],
                 z: NDArray[np.float64]) -> None:
    """:func:`_cascade_nb` for four sections (the chain's 4th-order high-pass and low-pass), the
    coefficients and states held in registers: the same operations, 1.5x faster."""
    c = _sos4(sos)
    q: _States4 = (z[0, 0], z[0, 1], z[1, 0], z[1, 1], z[2, 0], z[2, 1], z[3, 0], z[3, 1])
    i = lo if step > 0 else hi - 1
    for _ in range(hi - lo):
        xs = x[i]
        yc, q = _biquad4(xs, c, q)
        x[i] = yc
        i += step
    z[0, 0], z[0, 1], z[1, 0], z[1, 1], z[2, 0], z[2, 1], z[3, 0], z[3, 1] = q


@njit(cache=True)
def _cascade_nb(x: NDArray[np.float64], lo: int, hi: int, step: int, sos: NDArray[np.float64],
                z: NDArray[np.float64]) -> None:
    """``x[lo:hi]`` (``step`` 1) or ``x[hi-1:lo-1:-1]`` (``step`` -1) through the cascade
    ``sos`` with state ``z`` (n_sections, 2), in place: scipy ``sosfilt``'s operations."""
    ns = sos.shape[0]
    if ns == 4:
        _cascade4_nb(x, lo, hi, step, sos, z)
        return
    i = lo if step > 0 else hi - 1
    for _ in range(hi - lo):
        xn = x[i]
        for s in range(ns):
            yc = sos[s, 0] * xn + z[s, 0]
            z[s, 0] = sos[s, 1] * xn - sos[s, 4] * yc + z[s, 1]
            z[s, 1] = sos[s, 2] * xn - sos[s, 5] * yc
            xn = yc
        x[i] = xn
        i += step


@njit(cache=True)
def _filtfilt_row_nb(x: NDArray[np.float64], sos: NDArray[np.float64], zi: NDArray[np.float64], padlen: int,
                     xe: NDArray[np.float64], out: NDArray[np.float64]) -> None:
    """``out = sosfiltfilt(sos, x, padtype='odd', padlen=padlen)`` with scipy's steady-state
    ``zi`` (n_sections, 2); ``xe``: scratch of x.size + 2·padlen."""
    n = x.size
    x0 = x[0]
    xn1 = x[n - 1]
    for i in range(padlen):  # odd extension (scipy odd_ext)
        xe[i] = 2.0 * x0 - x[padlen - i]
        xe[padlen + n + i] = 2.0 * xn1 - x[n - 2 - i]
    for i in range(n):
        xe[padlen + i] = x[i]
    ne = n + 2 * padlen
    z = zi * xe[0]
    _cascade_nb(xe, 0, ne, 1, sos, z)
    z = zi * xe[ne - 1]
    _cascade_nb(xe, 0, ne, -1, sos, z)
    for i in range(n):
        out[i] = xe[padlen + i]


@njit(cache=True)
def _integrate_detrend_row_nb(y: NDArray[np.float64], dx: float) -> None:
    """In place: ``y ← detrend(cumulative_trapezoid(y, dx=dx, initial=0), 'linear')`` (the
    trapezoid sums in scipy's order; the least-squares line in centred form)."""
    n = y.size
    prev = y[0]
    acc = 0.0
    y[0] = 0.0
    for i in range(1, n):
        cur = y[i]
        acc += dx * (cur + prev) / 2.0
        prev = cur
        y[i] = acc
    if n < 2:
        y[0] = 0.0
        return
    c = 0.5 * (n - 1)
    sy = 0.0
    sty = 0.0
    stt = 0.0
    for i in range(n):
        tc = i - c
        sy += y[i]
        sty += tc * y[i]
        stt += tc * tc
    mean = sy / n
    slope = sty / stt
    for i in range(n):
        y[i] -= mean + slope * (i - c)


@njit(cache=True)
def bandpass_integrate_rows_nb(X: NDArray[np.float64], sos: NDArray[np.float64], zi: NDArray[np.float64],
                               padlen: int, dx: float, times: int) -> NDArray[np.float64]:
    """Each row of ``X`` (m, n), n > padlen: zero-phase band-pass (:func:`_filtfilt_row_nb`),
    then ``times`` times trapezoid integration at step ``dx`` with a linear detrend after each."""
    m, n = X.shape
    out = np.empty((m, n))
    xe = np.empty(n + 2 * padlen)
    for r in range(m):
        row = out[r]
        _filtfilt_row_nb(X[r], sos, zi, padlen, xe, row)
        for _ in range(times):
            _integrate_detrend_row_nb(row, dx)
    return out


@njit(cache=True)
def integrate_rows_nb(X: NDArray[np.float64], dx: float, times: int) -> NDArray[np.float64]:
    """Each row of ``X`` (m, n) integrated ``times`` times (trapezoid, linear detrend after each)."""
    out = X.copy()
    for r in range(out.shape[0]):
        for _ in range(times):
            _integrate_detrend_row_nb(out[r], dx)
    return out


@njit(cache=True)
def datum_cdf_nb(act: NDArray[np.float64], search_fraction: float, bandwidth: float) -> float:
    """The datum of :func:`crossover_twin.core.processing.deflection.datum_from_cdf` for one
    finite record: the steepest rise of the empirical CDF among the least-downward
    ``search_fraction`` of the samples (400 bins over the range, Gaussian smoothing of
    ``bandwidth`` × range, parabolic refinement). Without a full sort: the counts are those
    of the sorted samples against the bin edges, the order statistic is found by sorting the one
    bin that holds its rank, and each smoothed count is summed in ascending source bin."""
    n = act.size
    if n < 10:
        return float(np.median(act)) if n else np.nan
    lo = act[0]
    hi = act[0]
    for i in range(1, n):
        v = act[i]
        if v < lo:
            lo = v
        if v > hi:
            hi = v
    span = hi - lo
    if span <= 0.0:
        return float(lo)
    nb = 400
    h = span / nb
    edges = lo + h * np.arange(nb + 1)
    # histogram without sorting: the bin from the division, corrected against the same edges
    # the searchsorted rule compares with (bin i holds edges[i] <= v < edges[i + 1]; values at
    # or above edges[nb] go to the last bin)
    counts = np.zeros(nb)
    binof = np.empty(n, dtype=np.int64)
    for i in range(n):
        v = act[i]
        b = min(max(int((v - lo) / h), 0), nb - 1)
        while b > 0 and v < edges[b]:
            b -= 1
        while b < nb - 1 and v >= edges[b + 1]:
            b += 1
        binof[i] = b
        counts[b] += 1.0
    # the order statistic ws[k] of the sorted samples: sort only the bin that holds rank k
    k = int(search_fraction * (n - 1))
    cum = 0
    bk = nb - 1
    for b in range(nb):
        c = int(counts[b])
        if cum + c > k:
            bk = b
            break
        cum += c
    sub = np.empty(int(counts[bk]))
    q = 0
    for i in range(n):
        if binof[i] == bk:
            sub[q] = act[i]
            q += 1
    sub.sort()
    limit = sub[k - cum]
    sig = bandwidth * nb
    half = int(np.ceil(4 * sig))
    ker = np.exp(-0.5 * (np.arange(-half, half + 1) / sig) ** 2)
    # smoothed counts of the bins whose centre is at most ``limit`` (a prefix of the bins):
    # four bins at a time, each accumulated in its own order (ascending source bin) from the
    # zero-padded counts (an out-of-range bin adds exactly +0)
    dens = np.full(nb, -1.0)
    n_use = 0
    while n_use < nb and 0.5 * (edges[n_use] + edges[n_use + 1]) <= limit:
        n_use += 1
    cp = np.zeros(nb + 2 * half + 4)
    cp[half : half + nb] = counts
    for i in range(0, n_use, 4):
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        s3 = 0.0
        for m in range(2 * half + 1):
            km = ker[2 * half - m]
            s0 += cp[i + m] * km
            s1 += cp[i + 1 + m] * km
            s2 += cp[i + 2 + m] * km
            s3 += cp[i + 3 + m] * km
        dens[i] = s0
        if i + 1 < n_use:
            dens[i + 1] = s1
        if i + 2 < n_use:
            dens[i + 2] = s2
        if i + 3 < n_use:
            dens[i + 3] = s3
    best = -np.inf
    j = 0
    for i in range(nb):
        if dens[i] > best:
            best = dens[i]
            j = i
    centre_j = 0.5 * (edges[j] + edges[j + 1])
    if 0 < j < nb - 1 and dens[j - 1] >= 0 and dens[j + 1] >= 0:
        y0, y1, y2 = dens[j - 1], dens[j], dens[j + 1]
        den = y0 - 2 * y1 + y2
        if den < 0:
            return float(centre_j + 0.5 * (y0 - y2) / den * h)
    return float(centre_j)


@njit(cache=True)
def _envelope4_nb(a: NDArray[np.float64], sos: NDArray[np.float64], z: NDArray[np.float64],
                  alpha: float, env_z: NDArray[np.float64]) -> NDArray[np.float64]:
    """:func:`detector_envelope_nb` for four sections in one pass (the operations of
    :func:`_cascade4_nb` and of the smoother, sample by sample)."""
    c = _sos4(sos)
    q: _States4 = (z[0, 0], z[0, 1], z[1, 0], z[1, 1], z[2, 0], z[2, 1], z[3, 0], z[3, 1])
    a1 = alpha - 1.0
    ez = env_z[0]
    y = np.empty(a.size)
    for i in range(a.size):
        xs = a[i]
        yc, q = _biquad4(xs, c, q)
        p = yc * yc
        ms = p * alpha + ez
        ez = p * 0.0 - ms * a1
        y[i] = np.sqrt(ms) if ms > 0.0 else (0.0 if ms <= 0.0 else ms)
    z[0, 0], z[0, 1], z[1, 0], z[1, 1], z[2, 0], z[2, 1], z[3, 0], z[3, 1] = q
    env_z[0] = ez
    return y


@njit(cache=True)
def detector_envelope_nb(a: NDArray[np.float64], sos: NDArray[np.float64], z: NDArray[np.float64],
                         alpha: float, env_z: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rms envelope of the band-passed record: ``y = sosfilt(sos, a, zi=z)``, then the
    one-pole smoother ``lfilter([alpha], [1, alpha - 1], y², zi=env_z)`` and ``√max(·, 0)``
    (scipy's operations in their order). ``z`` (n_sections, 2) and ``env_z`` (1,) are the
    filters' states, updated in place so that chunks give the same envelope as one call."""
    if sos.shape[0] == 4:
        return _envelope4_nb(a, sos, z, alpha, env_z)
    y = a.copy()
    _cascade_nb(y, 0, y.size, 1, sos, z)
    a1 = alpha - 1.0
    ez = env_z[0]
    for i in range(y.size):
        p = y[i] * y[i]
        ms = p * alpha + ez
        ez = p * 0.0 - ms * a1
        y[i] = np.sqrt(ms) if ms > 0.0 else (0.0 if ms <= 0.0 else ms)
    env_z[0] = ez
    return y


@njit(cache=True)
def cross_spectra_nb(
    spec: NDArray[np.complex128], ia: NDArray[np.int64], ib: NDArray[np.int64]
) -> NDArray[np.complex128]:
    """Row k: ``spec[ia[k]] * conj(spec[ib[k]])`` (the cross spectra of record pairs), one pass."""
    n_pairs = ia.size
    n_bins = spec.shape[1]
    out = np.empty((n_pairs, n_bins), dtype=np.complex128)
    for k in range(n_pairs):
        a = spec[ia[k]]
        b = spec[ib[k]]
        o = out[k]
        for j in range(n_bins):
            o[j] = a[j] * np.conj(b[j])
    return out


@njit(cache=True)
def peak_lags_nb(
    cc: NDArray[np.float64], lo: NDArray[np.int64], hi: NDArray[np.int64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per row of the circular correlations ``cc`` (rows of length nfft, lag modulo nfft): the
    lag in [lo[k], hi[k]] of the largest value (the first if tied), refined by the parabola
    through it and its neighbours when they lie in the range and the parabola opens downwards;
    and that largest value. Returns (lags [samples, fractional], values)."""
    nfft = cc.shape[1]
    m = cc.shape[0]
    lags = np.empty(m)
    vals = np.empty(m)
    for r in range(m):
        row = cc[r]
        best = -np.inf
        k = 0
        n = hi[r] - lo[r] + 1
        for i in range(n):
            v = row[(lo[r] + i) % nfft]
            if v > best or i == 0:
                best = v
                k = i
        frac = 0.0
        if 0 < k < n - 1:
            y0 = row[(lo[r] + k - 1) % nfft]
            y2 = row[(lo[r] + k + 1) % nfft]
            den = y0 - 2.0 * best + y2
            if den < 0.0:
                frac = 0.5 * (y0 - y2) / den
        lags[r] = float(lo[r] + k) + frac
        vals[r] = best
    return lags, vals


@njit(cache=True)
def local_maxima_nb(x: NDArray[np.float64], use_height: bool, hmin: float) -> NDArray[np.int64]:
    """Indices of the local maxima of ``x`` (a flat top counts once, at its middle sample,
    rounded down), in increasing order, those below ``hmin`` left out when ``use_height``:
    scipy ``find_peaks``'s first two steps."""
    n = x.size
    out = np.empty(max(n // 2, 1), dtype=np.int64)
    m = 0
    i = 1
    i_max = n - 1
    while i < i_max:
        if x[i - 1] < x[i]:
            i_ahead = i + 1
            while i_ahead < i_max and x[i_ahead] == x[i]:
                i_ahead += 1
            if x[i_ahead] < x[i]:
                mid = (i + i_ahead - 1) // 2
                if not use_height or hmin <= x[mid]:
                    out[m] = mid
                    m += 1
                i = i_ahead
        i += 1
    return out[:m]


@njit(cache=True)
def peaks_by_distance_prominence_nb(
    x: NDArray[np.float64], peaks: NDArray[np.int64], by_height: NDArray[np.int64], distance: int, pmin: float
) -> NDArray[np.int64]:
    """The ``peaks`` of ``x`` (increasing) kept by scipy ``find_peaks``'s distance rule (from the
    highest, as ``by_height`` = ``argsort(x[peaks])`` orders them, each kept peak removes the
    others closer than ``distance`` samples), then those whose prominence (height above the
    higher of the lowest points on each side before a higher sample or the end) is at least
    ``pmin``."""
    n_p = peaks.size
    keep = np.ones(n_p, dtype=np.bool_)
    for i in range(n_p - 1, -1, -1):
        j = by_height[i]
        if not keep[j]:
            continue
        k = j - 1
        while 0 <= k and peaks[j] - peaks[k] < distance:
            keep[k] = False
            k -= 1
        k = j + 1
        while k < n_p and peaks[k] - peaks[j] < distance:
            keep[k] = False
            k += 1
    out = np.empty(n_p, dtype=np.int64)
    m = 0
    i_max = x.size - 1
    for q in range(n_p):
        if not keep[q]:
            continue
        pk = peaks[q]
        xp = x[pk]
        left_min = xp
        i = pk
        while 0 <= i and x[i] <= xp:
            if x[i] < left_min:
                left_min = x[i]
            i -= 1
        right_min = xp
        i = pk
        while i <= i_max and x[i] <= xp:
            if x[i] < right_min:
                right_min = x[i]
            i += 1
        if pmin <= xp - max(left_min, right_min):
            out[m] = pk
            m += 1
    return out[:m]
