"""Verification of the bearer sensors and the processing chain.

The truth is an analytic bogie double bowl (Winkler beam under every axle of a 4-coach train,
:mod:`crossover_twin.core.sensors.synthetic`) on a line of bearers, recorded by the seeded
ADXL345-like emulator with its default imperfections (noise, 3.9 mg quantisation, bias, 1 %
scale, tilt, clock offset and drift, dropouts), then processed as on site.
"""

from __future__ import annotations

import numpy as np
from scipy import fft as sfft

from crossover_twin.analysis.validation import Check, case
from crossover_twin.core.processing import model_to_measured, process_streams, summarise
from crossover_twin.core.processing.deflection import datum_from_cdf
from crossover_twin.core.processing.filters import (
    accel_to_displacement,
    bandpass_gain,
    displacement_noise_rms,
)
from crossover_twin.core.sensors.mems import G0, MemsParams
from crossover_twin.core.sensors.synthetic import bogie_train, double_bowl_campaign

AREA = "sensors"
SCALES = (2.2, 1.6, 2.8, 1.9, 3.0, 2.4, 1.7, 2.6)  # bowl multipliers: peaks 1.0-1.9 mm
# ±4 g: these bowls reach about 2.6 g (1 g + curvature v²·w'') and would saturate a ±2 g part.
MEMS = MemsParams(range_g=4.0)
SPACING_M = 5.2  # every 8th bearer: a 36 m array, crossed in 0.7 s at 50 m/s


def like_with_like_errors(n_passages: int = 3, seed: int = 11, statistic: str = "peak") -> dict[str, float]:
    """Relative error of the measured mean deflection against the like-with-like model value,
    per sensor; also the raw true peak and the like-with-like peak."""
    camp = double_bowl_campaign(
        n_sensors=len(SCALES),
        n_passages=n_passages,
        speed_m_s=50.0,
        seed=seed,
        scales=SCALES,
        mems=MEMS,
        spacing_m=SPACING_M,
    )
    summ = summarise(process_streams(camp.layout, camp.streams), camp.layout, statistic)
    out: dict[str, float] = {}
    for sid, per in camp.truth.items():
        lwl = np.mean([model_to_measured(0.0, camp.dt_s, w).value(statistic) for _, w in per])
        out[sid] = (summ[sid].mean_m - lwl) / lwl
    return out


@case(AREA, "peak recovered through emulator + chain vs like-with-like model")
def peak_like_with_like() -> list[Check]:
    checks = []
    for stat in ("peak", "axle_mean"):
        err = like_with_like_errors(statistic=stat)
        worst = max(err.values(), key=abs)
        checks.append(
            Check(
                AREA,
                f"bogie double bowl at 50 m/s, 8 bearers x 3 passages, statistic = {stat}",
                "like-with-like: the model's true motion through model_to_measured (within 5 %)",
                0.0,
                round(100 * worst, 2),
                "% (worst bearer)",
                "|error| <= 5 %",
                abs(worst) <= 0.05,
                note="default emulator imperfections (seeded); the max over many similar axles picks "
                "the largest noise excursion, so 'peak' reads a little high; 'axle_mean' does not",
                details={"mean_error_pct": round(100 * float(np.mean(list(err.values()))), 2)},
            )
        )
    return checks


def _fft_filtered_peak(
    w: np.ndarray, dt: float, span: tuple[float, float], fs: float = 400.0, pad_s: float = 4.0
) -> float:
    """Independent reference: the exact linear filter |H(f)|² applied in the frequency domain to
    the true displacement (no sampling, no time-domain filter or integration), datum and peak
    taken with the same rule: datum between the first and the last axle passing the bearer
    (``span``, analytic, [s from the record start]), peak over the whole record."""
    n_pad = int(pad_s / dt)
    x = np.concatenate((np.full(n_pad, w[0]), w, np.full(n_pad, w[-1])))
    n = sfft.next_fast_len(2 * x.size)
    spec = sfft.rfft(x - x.mean(), n)
    f = sfft.rfftfreq(n, dt)
    g = np.zeros_like(f)
    band = f < 0.5 * fs
    g[band] = bandpass_gain(f[band], fs)
    y = sfft.irfft(spec * g, n)[: x.size]
    act = slice(n_pad, n_pad + w.size)
    ya = y[act]
    tt = np.arange(w.size) * dt
    inner = ya[(tt >= span[0]) & (tt <= span[1])]
    return float(np.max(ya) - datum_from_cdf(inner))


@case(AREA, "bias of the 2 Hz high-pass on the peak deflection")
def highpass_bias() -> list[Check]:
    out = []
    train = bogie_train()
    for v in (50.0, 30.0):
        camp = double_bowl_campaign(n_sensors=1, n_passages=1, speed_m_s=v, seed=3, scales=(2.0,), ideal=True)
        _, w = next(iter(camp.truth.values()))[0]
        raw = float(w.max())
        lw = model_to_measured(0.0, camp.dt_s, w)
        ours = lw.peak_m
        # The campaign starts the leading axle 30 m before the (single) bearer.
        ref = _fft_filtered_peak(w, camp.dt_s, (30.0 / v, (30.0 + train.length_m) / v))
        bias, ref_bias = 100 * (ours / raw - 1), 100 * (ref / raw - 1)
        out.append(
            Check(
                AREA,
                f"filtered / raw true peak - 1, {len(train.axle_offsets_m)}-axle train at {v:.0f} m/s",
                "exact |H(f)|^2 in the frequency domain on the true motion",
                round(ref_bias, 2),
                round(bias, 2),
                "%",
                "±1 percentage point",
                abs(bias - ref_bias) <= 1.0,
                note="stated bias: the 2-40 Hz chain reads the peak this much low (negative) against "
                "the true motion; like-with-like comparison removes it",
                details={"raw_true_peak_mm": round(raw * 1e3, 4), "filtered_peak_mm": round(ours * 1e3, 4)},
            )
        )
    return out


@case(AREA, "train speed from the sensor array")
def speed_from_array() -> Check:
    speeds = (50.0, 42.0, 35.0)
    camp = double_bowl_campaign(
        n_sensors=8, n_passages=3, speed_m_s=speeds, seed=5, scales=SCALES, mems=MEMS, spacing_m=SPACING_M
    )
    ps = process_streams(camp.layout, camp.streams)
    est = [p.speed.speed_m_s for p in ps]
    errs = [abs(e - v) / v for e, v in zip(est, speeds, strict=False)] if len(est) == 3 else [1.0]
    worst = max(errs)
    return Check(
        AREA,
        f"speed of 3 passages (50, 42, 35 m/s) over 8 bearers {SPACING_M} m apart",
        "train speed set in the emulation",
        0.0,
        round(100 * worst, 3),
        "% (worst passage)",
        "|error| <= 2 %",
        worst <= 0.02 and all(p.speed.direction == "down" for p in ps),
        details={f"passage_{i}_m_s": round(e, 3) for i, e in enumerate(est)},
    )


@case(AREA, "saturation is flagged and excluded, never used")
def saturation_flagged() -> list[Check]:
    ring, f_ring = 0.5e-3, 30.0
    a_ring = (2 * np.pi * f_ring) ** 2 * ring  # reference: peak ringing acceleration [m/s²]
    out = []
    for rng_g in (2.0, 16.0):
        camp = double_bowl_campaign(
            n_sensors=3,
            n_passages=2,
            seed=7,
            scales=(1.0, 1.2, 1.4),
            ring_amp_m=ring,
            mems=MemsParams(range_g=rng_g),
            spacing_m=SPACING_M,
        )
        ps = process_streams(camp.layout, camp.streams)
        summ = summarise(ps, camp.layout)
        wins = [w for p in ps for w in p.windows.values()]
        flagged = sum("saturated" in w.flags for w in wins)
        excluded = sum(len(s.excluded) for s in summ.values())
        expect = (a_ring + G0) > rng_g * G0  # +1 g at rest plus the upward peak
        ok = (flagged == len(wins) == excluded) if expect else (flagged == 0 and excluded == 0)
        out.append(
            Check(
                AREA,
                f"±{rng_g:.0f} g sensor, bearer ringing {ring * 1e3:.1f} mm at {f_ring:.0f} Hz "
                f"({a_ring / G0:.2f} g peak)",
                "saturates when 1 g + peak dynamic acceleration > range",
                "all windows" if expect else "none",
                f"{flagged}/{len(wins)} flagged, {excluded} excluded",
                "windows",
                "exact",
                bool(ok and len(wins) == 6),
            )
        )
    return out


@case(AREA, "live chunks give the same results as the whole bag")
def chunked_equals_whole() -> Check:
    camp = double_bowl_campaign(
        n_sensors=5,
        n_passages=2,
        seed=9,
        scales=SCALES[:5],
        spacing_m=SPACING_M,
        mems=MemsParams(range_g=4.0, dropouts_per_hour=600.0),
    )
    streams = dict(camp.streams)
    t, a = streams["D041_cess"]
    a = a.copy()
    a[::997] = np.nan  # NaN samples in one stream
    streams["D041_cess"] = (t, a)
    whole = process_streams(camp.layout, streams)
    worst = 0.0
    same = True
    for chunk in (0.1, 0.37, 2.9):
        part = process_streams(camp.layout, streams, chunk_s=chunk)
        same &= len(part) == len(whole)
        for pw, pc in zip(whole, part, strict=False):
            same &= pw.windows.keys() == pc.windows.keys() and repr(pw.speed) == repr(pc.speed)
            for k in pw.windows:
                a_, b_ = pw.windows[k], pc.windows[k]
                same &= a_.flags == b_.flags and a_.axle_times_s == b_.axle_times_s
                worst = max(worst, abs(a_.peak_m - b_.peak_m), abs(a_.datum_m - b_.datum_m))
    return Check(
        AREA,
        "5 bearers x 2 passages with dropouts and NaN, chunks of 0.1, 0.37, 2.9 s",
        "whole-record processing",
        0.0,
        worst,
        "m (largest difference)",
        "identical (0)",
        bool(same and worst == 0.0),
    )


@case(AREA, "displacement noise floor of the chain")
def noise_floor() -> Check:
    p = MemsParams()
    rng = np.random.default_rng(2)
    fs = p.odr_hz
    vals = []
    for _ in range(20):
        a = G0 + rng.normal(0.0, p.noise_rms_g * G0, int(20 * fs))
        d = accel_to_displacement(a, fs)
        vals.append(np.std(d[int(fs) : -int(fs)]))
    ref = displacement_noise_rms(p.noise_density_g * G0, fs)
    ours = float(np.mean(vals))
    return Check(
        AREA,
        "rms displacement of ADXL345 z noise (430 µg/√Hz) after 2-40 Hz and double integration",
        "∫ S_a |H(f)|² / (2πf)⁴ df",
        round(ref * 1e3, 5),
        round(ours * 1e3, 5),
        "mm",
        "±10 %",
        abs(ours - ref) <= 0.10 * ref,
    )
