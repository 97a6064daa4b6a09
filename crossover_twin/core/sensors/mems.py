"""Emulation of the bearer loggers: an ADXL345-like MEMS accelerometer (the X16 loggers of the
site's second campaign, thesis §5.2.1) and a 4.5 Hz geophone (first campaign, thesis §5.1.1).

Sources of the numbers (ADXL345 data sheet, Analog Devices, Rev. E, unless stated):

* ranges ±2/±4/±8/±16 g, selectable; power-on default ±2 g (DATA_FORMAT = 0) -> our default;
* full resolution: 256 LSB/g typ. (230–282 min–max) = 3.9 mg/LSB in every range, i.e.
  10 bits at ±2 g up to 13 bits at ±16 g; output counts clip at -256·R … 256·R-1 for range R g;
* output data rate 400 Hz as programmed on site (thesis §5.2.1); "bandwidth = ODR/2" (data
  sheet, BW_RATE register) = 200 Hz. The data sheet does not publish the internal filter; we
  model it as a causal 2nd-order Butterworth low-pass at ODR/2 followed by point sampling, so
  content above 200 Hz aliases partially, as it does on the real part (an assumption);
* noise density 430 µg/√Hz on z, 290 µg/√Hz on x/y (data sheet, noise performance section,
  Allan deviation figure); at 400 Hz ODR it quotes < 2.2 LSB rms on z; 430 µg/√Hz × √200 Hz
  = 6.1 mg = 1.6 LSB rms, consistent;
* 0 g offset on z ±80 mg typ., ±250 mg max (x/y ±40 mg typ., ±150 mg max): we draw the bias
  from N(0, 80 mg) truncated at ±250 mg;
* scale: the 230–282 LSB/g spread is ±10 %. Loggers are normally calibrated before a campaign
  by turning them in gravity (±1 g), which leaves a residual we take as σ = 1 % (an assumption,
  not a data-sheet figure); ``scale_sigma = 0.033`` reproduces an uncalibrated part (±10 % ≈ 3σ);
* tilt of the glued bracket σ = 2° (assumption); gravity is reported on the sensing axis, so a
  level sensor at rest reads +1 g on z (z up, gravity included, as the site-bag contract says);
* clock: the loggers are synchronised at deployment and their real-time clocks then drift; we
  take a residual offset σ = 5 ms and a drift σ = 2 ppm (a temperature-compensated RTC;
  a plain 32.768 kHz crystal is ±20 ppm) — assumptions. The array speed estimate needs the
  sensors on one time base to a few ms: a 70 m array crossed at 50 m/s in 1.4 s gives 2 % of
  speed for 28 ms of clock error (hand-set clocks, σ ≈ 0.5 s, make the array speed useless);
* dropouts: bursts of lost samples (SD-card write stalls), a Poisson rate per hour (assumption).

Geophone (first campaign): velocity transducer, natural frequency 4.5 Hz, damping
ζ = 0.6 of critical (usual shunt damping, assumption), 500 Hz acquisition (thesis §5.1.1).
Its output is velocity with the instrument's 2nd-order high-pass response s²/(s²+2ζω_n s+ω_n²)
(see :func:`crossover_twin.core.processing.filters.geophone_response`), sensitivity 28.8 V/(m/s)
(typical 4.5 Hz element, assumption) digitised by a 16-bit ±5 V converter behind a 4th-order
anti-alias filter at 0.4·fs (assumption).

Every random draw comes from a ``numpy.random.Generator`` the caller seeds, so a campaign is
reproducible: :func:`logger_rng` derives one independent stream per sensor from a campaign seed.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from crossover_twin.errors import config_error

G0 = 9.80665
"""Standard gravity [m/s²]; the loggers report in g, the bags in m/s²."""


@dataclass(frozen=True)
class MemsParams:
    """ADXL345-like accelerometer on the vertical (z) axis. Defaults: the X16 loggers on site."""

    range_g: float = 2.0
    """Full scale [g]: 2, 4, 8 or 16; e.g. 2 (power-on default)."""
    lsb_g: float = 0.0039
    """Full-resolution scale factor [g/LSB], 3.9 mg typ."""
    odr_hz: float = 400.0
    """Output data rate [Hz], 400 on site."""
    antialias_order: int = 2
    """Order of the internal low-pass modelled at bandwidth = ODR/2 (assumption)."""
    noise_density_g: float = 430e-6
    """Noise density on z [g/√Hz], 430 µg/√Hz typ."""
    bias_sigma_g: float = 0.080
    """Spread of the 0 g offset on z [g], 80 mg typ."""
    bias_max_g: float = 0.250
    """Bound of the 0 g offset on z [g], 250 mg max."""
    scale_sigma: float = 0.01
    """Residual relative scale error after a ±1 g calibration [-], e.g. 0.01 (assumption)."""
    scale_max: float = 0.10
    """Bound of the scale error [-]: 230–282 LSB/g is ±10 %."""
    tilt_sigma_rad: float = 0.035
    """Spread of the sensing-axis tilt from vertical [rad], about 2° (assumption)."""
    clock_offset_sigma_s: float = 0.005
    """Spread of the logger clock offset after synchronisation [s] (assumption)."""
    clock_drift_sigma_ppm: float = 2.0
    """Spread of the logger clock rate error [ppm] (compensated RTC, assumption)."""
    dropouts_per_hour: float = 6.0
    """Mean number of dropout bursts per hour of recording (assumption)."""
    dropout_mean_samples: float = 8.0
    """Mean length of a dropout burst [samples] (geometric distribution)."""

    def __post_init__(self) -> None:
        if self.range_g not in (2.0, 4.0, 8.0, 16.0):
            raise config_error("MemsParams.range_g", self.range_g, "an ADXL345 range: 2, 4, 8 or 16 g")
        if not (self.odr_hz > 0 and self.lsb_g > 0 and self.noise_density_g >= 0):
            bad = next(f for f, ok in (("odr_hz", self.odr_hz > 0), ("lsb_g", self.lsb_g > 0),
                                       ("noise_density_g", self.noise_density_g >= 0)) if not ok)
            raise config_error(f"MemsParams.{bad}", getattr(self, bad),
                               ">= 0" if bad == "noise_density_g" else "> 0")

    @property
    def bandwidth_hz(self) -> float:
        """Bandwidth [Hz] = ODR/2 (data sheet)."""
        return 0.5 * self.odr_hz

    @property
    def count_limits(self) -> tuple[int, int]:
        """Lowest and highest output count (full resolution: 10 bits at ±2 g … 13 bits at ±16 g)."""
        n = int(round(256 * self.range_g))
        return -n, n - 1

    @property
    def noise_rms_g(self) -> float:
        """White-noise rms at the output [g] = density × √bandwidth (1.6 LSB at 400 Hz)."""
        return self.noise_density_g * float(np.sqrt(self.bandwidth_hz))


@dataclass(frozen=True)
class GeophoneParams:
    """4.5 Hz moving-coil geophone and its acquisition (first campaign, 500 Hz)."""

    natural_hz: float = 4.5
    """Natural frequency [Hz]."""
    damping: float = 0.6
    """Damping ratio [-] (shunted coil, assumption)."""
    fs_hz: float = 500.0
    """Acquisition rate [Hz] (thesis §5.1.1)."""
    sensitivity_v_per_m_s: float = 28.8
    """Coil sensitivity [V/(m/s)] (assumption)."""
    adc_range_v: float = 5.0
    """Converter full scale ± [V]; clipping beyond."""
    adc_bits: int = 16
    """Converter resolution [bits]."""
    noise_v_rms: float = 20e-6
    """Electronic noise at the converter input [V rms] (assumption)."""
    antialias_order: int = 4
    """Order of the acquisition anti-alias Butterworth at 0.4·fs (assumption)."""
    clock_offset_sigma_s: float = 0.005
    """Spread of the logger clock offset after synchronisation [s]."""
    clock_drift_sigma_ppm: float = 2.0
    """Spread of the logger clock rate error [ppm]."""


@dataclass(frozen=True)
class DeviceDraw:
    """The imperfections of one physical logger, drawn once per device."""

    bias_g: float = 0.0
    """0 g offset on the sensing axis [g], e.g. 0.05."""
    scale_error: float = 0.0
    """Relative sensitivity error [-], e.g. 0.01 (reads 1 % high)."""
    tilt_rad: float = 0.0
    """Sensing axis from vertical [rad], e.g. 0.03."""
    clock_offset_s: float = 0.0
    """Device clock minus true time at t = 0 [s], e.g. 0.3."""
    clock_drift: float = 0.0
    """Device clock rate error [-], e.g. 2e-5 (device runs fast)."""


IDEAL = DeviceDraw()
"""A perfect logger: used by the like-with-like path."""


def logger_rng(seed: int, index: int) -> np.random.Generator:
    """Independent, reproducible random stream for sensor ``index`` of a campaign ``seed``."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index), 0x5E45]))


def _trunc_normal(rng: np.random.Generator, sigma: float, bound: float) -> float:
    if sigma <= 0.0:
        return 0.0
    for _ in range(100):
        v = float(rng.normal(0.0, sigma))
        if abs(v) <= bound:
            return v
    return float(np.clip(v, -bound, bound))


def draw_mems_device(rng: np.random.Generator, p: MemsParams = MemsParams()) -> DeviceDraw:
    """Draw one logger's bias, scale error, tilt and clock."""
    return DeviceDraw(
        bias_g=_trunc_normal(rng, p.bias_sigma_g, p.bias_max_g),
        scale_error=_trunc_normal(rng, p.scale_sigma, p.scale_max),
        tilt_rad=abs(float(rng.normal(0.0, p.tilt_sigma_rad))),
        clock_offset_s=float(rng.normal(0.0, p.clock_offset_sigma_s)),
        clock_drift=float(rng.normal(0.0, p.clock_drift_sigma_ppm)) * 1e-6,
    )


def draw_geophone_device(rng: np.random.Generator, p: GeophoneParams = GeophoneParams()) -> DeviceDraw:
    """Draw one geophone logger's clock (the element's own errors are not modelled)."""
    return DeviceDraw(
        clock_offset_s=float(rng.normal(0.0, p.clock_offset_sigma_s)),
        clock_drift=float(rng.normal(0.0, p.clock_drift_sigma_ppm)) * 1e-6,
    )


@dataclass(frozen=True)
class Samples:
    """Output of a logger for one recording call."""

    stamp_s: NDArray[np.float64]
    """Sample times on the device clock [s] (what the logger writes), increasing."""
    value: NDArray[np.float64]
    """MEMS: acceleration on z [m/s², z up, gravity included, +9.81 at rest];
    geophone: velocity [m/s, up] (instrument response not removed)."""
    counts: NDArray[np.int32]
    """Raw converter counts of ``value``."""
    saturated: NDArray[np.bool_]
    """True where the converter was at its limit (the value is clipped)."""


def second_derivative(w: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
    """d²w/dt² by central differences; zero at the two ends (the record starts and ends at rest)."""
    w = np.asarray(w, dtype=np.float64)
    a = np.zeros_like(w)
    if w.shape[0] >= 3:
        a[1:-1] = (w[2:] - 2.0 * w[1:-1] + w[:-2]) / (dt * dt)
    return a


def first_derivative(w: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
    """dw/dt by central differences (one-sided at the ends)."""
    w = np.asarray(w, dtype=np.float64)
    if w.shape[0] < 2:
        return np.zeros_like(w)
    return np.asarray(np.gradient(w, dt, axis=0), dtype=np.float64)


def antialias_sos(fs_in: float, f_c: float, order: int) -> NDArray[np.float64]:
    """Causal Butterworth low-pass at ``f_c`` [Hz] for an input sampled at ``fs_in`` [Hz]."""
    if fs_in < 4.0 * f_c:
        raise config_error(
            "input rate", f"{fs_in:.0f} Hz",
            f"at least {4 * f_c:.0f} Hz to emulate a {f_c:.0f} Hz sensor bandwidth: use a smaller solver step"
        )
    return _butter_sos(float(fs_in), float(f_c), int(order)).copy()  # sosfilt wants a writable buffer


@lru_cache(maxsize=64)
def _butter_sos(fs_in: float, f_c: float, order: int) -> NDArray[np.float64]:
    """The filter design, once per (rate, cut-off, order): a logger record designs the same
    filter every call (scipy's butter takes ~0.5 ms; a matched calibration reads thousands of records).
    Read-only here; :func:`antialias_sos` hands out copies."""
    sos = np.asarray(signal.butter(order, f_c, btype="lowpass", fs=fs_in, output="sos"), dtype=np.float64)
    sos.flags.writeable = False
    return sos


class _Logger:
    """Clock, sample instants and dropouts shared by the MEMS and geophone loggers.

    Sample k is taken at device time k / rate; its true time is
    (k / rate - clock_offset) / (1 + clock_drift). Recording calls must come in time order and
    never emit a sample twice (half-open intervals [t0, t1)).
    """

    def __init__(
        self,
        rate_hz: float,
        device: DeviceDraw,
        rng: np.random.Generator,
        dropouts_per_hour: float,
        dropout_mean_samples: float,
    ) -> None:
        self.rate = float(rate_hz)
        self.device = device
        self.rng = rng
        self.dropouts_per_hour = dropouts_per_hour
        self.dropout_mean = dropout_mean_samples
        self._next_k: int | None = None

    def _instants(self, t0: float, t1: float) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        d = self.device
        k0 = int(np.ceil((t0 * (1.0 + d.clock_drift) + d.clock_offset_s) * self.rate - 1e-9))
        k1 = int(np.ceil((t1 * (1.0 + d.clock_drift) + d.clock_offset_s) * self.rate - 1e-9))
        if self._next_k is not None:
            k0 = max(k0, self._next_k)
        k = np.arange(k0, max(k0, k1), dtype=np.int64)
        if k.size:
            self._next_k = int(k[-1]) + 1
        t_true = (k / self.rate - d.clock_offset_s) / (1.0 + d.clock_drift)
        return k, t_true

    def _keep_mask(self, n: int, duration_s: float) -> NDArray[np.bool_]:
        keep = np.ones(n, dtype=bool)
        lam = self.dropouts_per_hour * duration_s / 3600.0
        if lam <= 0.0 or n == 0:
            return keep
        for _ in range(int(self.rng.poisson(lam))):
            start = int(self.rng.integers(0, n))
            length = int(self.rng.geometric(1.0 / max(self.dropout_mean, 1.0)))
            keep[start : start + length] = False
        return keep


class MemsLogger(_Logger):
    """An ADXL345-like logger on one bearer: feed it the bearer displacement, get its samples.

    >>> lg = MemsLogger(MemsParams(), IDEAL, np.random.default_rng(0))
    >>> s = lg.rest(0.0, 1.0)          # one second at rest: 400 samples of about +1 g
    """

    def __init__(self, params: MemsParams, device: DeviceDraw, rng: np.random.Generator) -> None:
        super().__init__(params.odr_hz, device, rng, params.dropouts_per_hour, params.dropout_mean_samples)
        self.p = params
        self.ideal = device == IDEAL and params.noise_density_g == 0.0

    def _finish(
        self, k: NDArray[np.int64], f_sense: NDArray[np.float64], quantise: bool, duration_s: float
    ) -> Samples:
        d, p = self.device, self.p
        g = (1.0 + d.scale_error) * f_sense / G0 + d.bias_g
        if p.noise_density_g > 0.0:
            g = g + self.rng.normal(0.0, p.noise_rms_g, size=g.shape)
        lo, hi = p.count_limits
        if quantise:
            c = np.clip(np.rint(g / p.lsb_g), lo, hi)
            counts = c.astype(np.int32)
            sat = (counts <= lo) | (counts >= hi)
            value = counts * (p.lsb_g * G0)
        else:
            counts = np.clip(np.rint(g / p.lsb_g), lo, hi).astype(np.int32)
            sat = (g <= lo * p.lsb_g) | (g >= hi * p.lsb_g)
            value = g * G0
        keep = self._keep_mask(k.size, duration_s)
        return Samples(
            stamp_s=(k / self.rate)[keep],
            value=np.asarray(value, dtype=np.float64)[keep],
            counts=counts[keep],
            saturated=sat[keep],
        )

    def record(self, t0: float, dt: float, w_down: NDArray[np.float64], *, quantise: bool = True) -> Samples:
        """Samples while the bearer moves.

        ``w_down``: displacement at the sensor [m, + down] at the solver's step ``dt`` [s], first
        value at true time ``t0`` [s]; the bearer is taken at rest before the first and after the
        last value. The call covers true times [t0, t0 + n·dt).
        """
        w = np.asarray(w_down, dtype=np.float64)
        n = w.size
        if n < 3:
            raise config_error("displacement samples", n, "at least 3")
        fs_in = 1.0 / dt
        a_down = second_derivative(w, dt)
        # Specific force along the tilted sensing axis, dynamic part filtered from rest.
        ct = float(np.cos(self.device.tilt_rad))
        dyn = signal.sosfilt(antialias_sos(fs_in, self.p.bandwidth_hz, self.p.antialias_order), -a_down * ct)
        k, t_true = self._instants(t0, t0 + n * dt)
        ti = (t_true - t0) / dt
        dyn_s = np.interp(ti, np.arange(n, dtype=np.float64), dyn, left=0.0, right=float(dyn[-1]))
        return self._finish(k, G0 * ct + dyn_s, quantise, n * dt)

    def rest(self, t0: float, t1: float, *, quantise: bool = True) -> Samples:
        """Samples while the bearer is at rest, true times [t0, t1)."""
        k, _ = self._instants(t0, t1)
        ct = float(np.cos(self.device.tilt_rad))
        return self._finish(k, np.full(k.size, G0 * ct), quantise, t1 - t0)


class GeophoneLogger(_Logger):
    """A 4.5 Hz geophone and its 500 Hz acquisition on one bearer."""

    def __init__(self, params: GeophoneParams, device: DeviceDraw, rng: np.random.Generator) -> None:
        super().__init__(params.fs_hz, device, rng, 0.0, 1.0)
        self.p = params

    def _finish(self, k: NDArray[np.int64], volts: NDArray[np.float64]) -> Samples:
        p = self.p
        v = volts + (self.rng.normal(0.0, p.noise_v_rms, size=volts.shape) if p.noise_v_rms > 0 else 0.0)
        lsb = 2.0 * p.adc_range_v / 2**p.adc_bits
        lo, hi = -(2 ** (p.adc_bits - 1)), 2 ** (p.adc_bits - 1) - 1
        counts = np.clip(np.rint(v / lsb), lo, hi).astype(np.int32)
        sat = (counts <= lo) | (counts >= hi)
        return Samples(
            stamp_s=k / self.rate, value=counts * lsb / p.sensitivity_v_per_m_s, counts=counts, saturated=sat
        )

    def record(self, t0: float, dt: float, w_down: NDArray[np.float64]) -> Samples:
        """Samples while the bearer moves (``w_down`` [m, + down] at step ``dt`` from ``t0``)."""
        w = np.asarray(w_down, dtype=np.float64)
        n = w.size
        fs_in = 1.0 / dt
        v_up = -first_derivative(w, dt)
        wn = 2.0 * np.pi * self.p.natural_hz
        b, a = signal.bilinear([1.0, 0.0, 0.0], [1.0, 2.0 * self.p.damping * wn, wn * wn], fs=fs_in)
        out = signal.lfilter(b, a, v_up) * self.p.sensitivity_v_per_m_s
        out = signal.sosfilt(antialias_sos(fs_in, 0.4 * self.p.fs_hz, self.p.antialias_order), out)
        k, t_true = self._instants(t0, t0 + n * dt)
        vs = np.interp(
            (t_true - t0) / dt, np.arange(n, dtype=np.float64), out, left=0.0, right=float(out[-1])
        )
        return self._finish(k, vs)

    def rest(self, t0: float, t1: float) -> Samples:
        """Samples at rest, true times [t0, t1)."""
        k, _ = self._instants(t0, t1)
        return self._finish(k, np.zeros(k.size))
