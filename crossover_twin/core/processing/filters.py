"""Filters and integration of the site processing chain (DESIGN §4, thesis §5.2.1).

The site team filtered the 400 Hz accelerations "using 4th order high and low pass Butterworth
filters with cut on and cut off frequencies of 2 and 40 Hz" and integrated twice (thesis
§5.2.1, after Le Pen/Milne et al.). We build exactly that: a 4th-order Butterworth high-pass at
2 Hz cascaded with a 4th-order Butterworth low-pass at 40 Hz, run forwards and backwards
(``sosfiltfilt``: zero phase, magnitude squared), then integrate twice with the trapezoid
rule, removing the straight-line trend after each integration (no drift, no phase). Every
path (measured, emulated, model) calls these functions.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import NDArray
from scipy import fft as sfft
from scipy import integrate, signal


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


def bandpass_zero_phase(
    x: NDArray[np.float64], fs: float, f_lo: float = 2.0, f_hi: float = 40.0, order: int = 4, axis: int = 0
) -> NDArray[np.float64]:
    """Zero-phase band-pass of ``x`` along ``axis`` (forward–backward, gain |H|²)."""
    return np.asarray(signal.sosfiltfilt(bandpass_sos(fs, f_lo, f_hi, order), x, axis=axis), dtype=np.float64)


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
    y = np.asarray(x, dtype=np.float64)
    for _ in range(times):
        y = integrate.cumulative_trapezoid(y, dx=1.0 / fs, axis=axis, initial=0.0)
        y = signal.detrend(y, axis=axis, type="linear")
    return np.asarray(y, dtype=np.float64)


def accel_to_displacement(
    a_up: NDArray[np.float64], fs: float, f_lo: float = 2.0, f_hi: float = 40.0, order: int = 4, axis: int = 0
) -> NDArray[np.float64]:
    """Upward acceleration [m/s²] (gravity may be included) → band-passed upward displacement [m]."""
    af = bandpass_zero_phase(a_up, fs, f_lo, f_hi, order, axis=axis)
    return integrate_detrended(af, fs, 2, axis=axis)


def velocity_to_displacement(
    v_up: NDArray[np.float64], fs: float, f_lo: float = 2.0, f_hi: float = 40.0, order: int = 4, axis: int = 0
) -> NDArray[np.float64]:
    """Upward velocity [m/s] (geophone, response already corrected) → upward displacement [m]."""
    vf = bandpass_zero_phase(v_up, fs, f_lo, f_hi, order, axis=axis)
    return integrate_detrended(vf, fs, 1, axis=axis)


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
