"""Filters and integration of the site processing chain (DESIGN §4, thesis §5.2.1).

The site team filtered the 400 Hz accelerations "using 4th order high and low pass Butterworth
filters with cut on and cut off frequencies of 2 and 40 Hz" and integrated twice (thesis
§5.2.1, after Le Pen/Milne et al.). We build exactly that: a 4th-order Butterworth high-pass at
2 Hz cascaded with a 4th-order Butterworth low-pass at 40 Hz, run forwards and backwards
(``sosfiltfilt``: zero phase, magnitude squared), then integrate twice with the trapezoid
rule, removing the straight-line trend after each integration (no drift, no phase). Every
path (measured, emulated, model) calls these functions; the numerics are the kernels of
:mod:`.kernels` (scipy's filter operations, one pass per record).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import NDArray
from scipy import fft as sfft
from scipy import signal

from crossover_twin.core.processing import kernels as kn


@lru_cache(maxsize=64)
def _bandpass_sos_cached(fs: float, f_lo: float, f_hi: float, order: int) -> NDArray[np.float64]:
    hp = signal.butter(order, f_lo, btype="highpass", fs=fs, output="sos")
    lp = signal.butter(order, f_hi, btype="lowpass", fs=fs, output="sos")
    sos = np.ascontiguousarray(np.vstack([hp, lp]), dtype=np.float64)
    sos.setflags(write=False)
    return sos


def bandpass_sos(fs: float, f_lo: float = 2.0, f_hi: float = 40.0, order: int = 4) -> NDArray[np.float64]:
    """Second-order sections of the HP(``f_lo``) × LP(``f_hi``) Butterworth pair at rate ``fs`` [Hz]."""
    if not 0.0 < f_lo < f_hi < 0.5 * fs:
        raise ValueError(f"band {f_lo}-{f_hi} Hz does not fit below Nyquist of fs = {fs} Hz")
    return _bandpass_sos_cached(float(fs), float(f_lo), float(f_hi), int(order)).copy()


@lru_cache(maxsize=64)
def _zero_phase_cached(
    fs: float, f_lo: float, f_hi: float, order: int
) -> tuple[NDArray[np.float64], NDArray[np.float64], int]:
    bandpass_sos(fs, f_lo, f_hi, order)  # validates the band (a refusal is not cached)
    sos = _bandpass_sos_cached(fs, f_lo, f_hi, order)
    ntaps = 2 * sos.shape[0] + 1 - min(int(np.sum(sos[:, 2] == 0)), int(np.sum(sos[:, 5] == 0)))
    zi = np.ascontiguousarray(signal.sosfilt_zi(sos), dtype=np.float64)
    zi.setflags(write=False)
    return sos, zi, 3 * ntaps


def zero_phase_setup(
    fs: float, f_lo: float = 2.0, f_hi: float = 40.0, order: int = 4
) -> tuple[NDArray[np.float64], NDArray[np.float64], int]:
    """(sos, steady-state initial state zi (n_sections, 2), odd-padding length) of the zero-phase
    band-pass, exactly as scipy's ``sosfiltfilt`` builds them (computed once per band; the
    arrays returned are the caller's)."""
    sos, zi, padlen = _zero_phase_cached(float(fs), float(f_lo), float(f_hi), int(order))
    return sos.copy(), zi.copy(), padlen


def _as_rows(x: NDArray[np.float64], axis: int) -> tuple[NDArray[np.float64], tuple[int, ...]]:
    """``x`` as C-contiguous float64 rows (m, n) along ``axis``, and the shape with that axis last."""
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 1:
        return np.ascontiguousarray(x).reshape(1, -1), x.shape
    xm = np.moveaxis(x, axis, -1)
    return np.ascontiguousarray(xm.reshape(-1, xm.shape[-1])), xm.shape


def _from_rows(rows: NDArray[np.float64], shape: tuple[int, ...], axis: int) -> NDArray[np.float64]:
    """The inverse of :func:`_as_rows`."""
    if len(shape) == 1:
        return rows[0]
    return np.moveaxis(rows.reshape(shape), -1, axis)


def _filtered(x: NDArray[np.float64], fs: float, f_lo: float, f_hi: float, order: int, axis: int,
              times: int) -> NDArray[np.float64]:
    """Zero-phase band-pass of ``x`` along ``axis``, then ``times`` detrended integrations."""
    sos, zi, padlen = zero_phase_setup(fs, f_lo, f_hi, order)
    rows, shape = _as_rows(x, axis)
    if rows.shape[1] <= padlen:
        raise ValueError(f"The length of the input vector x must be greater than padlen, which is {padlen}.")
    return _from_rows(kn.bandpass_integrate_rows_nb(rows, sos, zi, padlen, 1.0 / fs, times), shape, axis)


def bandpass_zero_phase(
    x: NDArray[np.float64], fs: float, f_lo: float = 2.0, f_hi: float = 40.0, order: int = 4, axis: int = 0
) -> NDArray[np.float64]:
    """Zero-phase band-pass of ``x`` along ``axis`` (forward–backward, gain |H|²): scipy
    ``sosfiltfilt`` (odd padding, steady-state start) in its operation order, so the same values."""
    return _filtered(x, fs, f_lo, f_hi, order, axis, 0)


def bandpass_gain(
    f: NDArray[np.float64], fs: float, f_lo: float = 2.0, f_hi: float = 40.0, order: int = 4
) -> NDArray[np.float64]:
    """Gain of the zero-phase band-pass at frequencies ``f`` [Hz] (|H(f)|², no phase)."""
    _, h = signal.sosfreqz(bandpass_sos(fs, f_lo, f_hi, order), worN=np.asarray(f, dtype=np.float64), fs=fs)
    return np.asarray(np.abs(h) ** 2, dtype=np.float64)


def displacement_noise_rms(noise_density_ms2: float, fs: float, f_lo: float = 2.0, f_hi: float = 40.0,
                           order: int = 4) -> float:
    """RMS [m] of the chain's displacement from white acceleration noise of density
    ``noise_density_ms2`` [m/s²/√Hz] sampled at ``fs`` [Hz]: ``√∫ S_a |H(f)|² / (2πf)⁴ df`` over
    0.2 Hz … fs/2, H the zero-phase band-pass (e.g. 430 µg/√Hz at 400 Hz: 0.025 mm)."""
    f = np.linspace(0.2, 0.5 * fs, 100000)
    s_a = float(noise_density_ms2) ** 2
    integrand = s_a * bandpass_gain(f, fs, f_lo, f_hi, order) / (2 * np.pi * f) ** 4
    return float(np.sqrt(np.trapezoid(integrand, f)))


def integrate_detrended(x: NDArray[np.float64], fs: float, times: int, axis: int = 0) -> NDArray[np.float64]:
    """Integrate ``x`` ``times`` times along ``axis`` (trapezoid rule), removing the best-fit
    straight line after each integration.

    ``x`` must already be band-limited (no DC). The unknown integration constants of a finite
    record (initial velocity, initial position) appear as a constant and a ramp; the linear
    detrend removes them, so nothing drifts. The result's origin is arbitrary: the datum is
    fixed afterwards from the cumulative distribution (:mod:`.deflection`). (Integrating in the
    frequency domain instead was tried and rejected: the record's end-to-end velocity step
    leaks into the bins just below the high-pass corner, where 1/ω² amplifies it — twice the
    theoretical displacement noise.)
    """
    rows, shape = _as_rows(x, axis)
    return _from_rows(kn.integrate_rows_nb(rows, 1.0 / fs, int(times)), shape, axis)


def accel_to_displacement(
    a_up: NDArray[np.float64], fs: float, f_lo: float = 2.0, f_hi: float = 40.0, order: int = 4, axis: int = 0
) -> NDArray[np.float64]:
    """Upward acceleration [m/s²] (gravity may be included) → band-passed upward displacement [m]."""
    return _filtered(a_up, fs, f_lo, f_hi, order, axis, 2)


def velocity_to_displacement(
    v_up: NDArray[np.float64], fs: float, f_lo: float = 2.0, f_hi: float = 40.0, order: int = 4, axis: int = 0
) -> NDArray[np.float64]:
    """Upward velocity [m/s] (geophone, response already corrected) → upward displacement [m]."""
    return _filtered(v_up, fs, f_lo, f_hi, order, axis, 1)


def geophone_response(f: NDArray[np.float64], f_n: float, zeta: float) -> NDArray[np.complex128]:
    """Velocity-to-output response of a moving-coil geophone, normalised to 1 well above ``f_n``:
    H(s) = s² / (s² + 2ζω_n s + ω_n²)."""
    s = 2j * np.pi * np.asarray(f, dtype=np.float64)
    wn = 2.0 * np.pi * f_n
    return np.asarray(s * s / (s * s + 2.0 * zeta * wn * s + wn * wn), dtype=np.complex128)


def correct_geophone(
    v_meas: NDArray[np.float64], fs: float, f_n: float, zeta: float, f_min: float
) -> NDArray[np.float64]:
    """Undo the geophone's 2nd-order high-pass response in the frequency domain.

    Bins below ``f_min`` [Hz] (where the inverse would amplify noise by (f_n/f)²) are zeroed;
    the 2 Hz band-pass that follows removes them anyway.
    """
    v = np.asarray(v_meas, dtype=np.float64)
    n = v.size
    nfft = sfft.next_fast_len(2 * n, real=True)
    spec = sfft.rfft(v - v.mean(), n=nfft)
    f = sfft.rfftfreq(nfft, d=1.0 / fs)
    inv = np.zeros(f.size, dtype=np.complex128)
    keep = f >= f_min
    inv[keep] = 1.0 / geophone_response(f[keep], f_n, zeta)
    return np.asarray(sfft.irfft(spec * inv, n=nfft)[:n], dtype=np.float64)
