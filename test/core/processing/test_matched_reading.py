"""Matched readings (core/processing/matched.py) on synthetic loggers with known motion:
the reading of a noise-free record equals the model path's, the stated sigma is the scatter
of the noise, averaging shrinks it, and a logger's clock offset is measured and undone."""

from __future__ import annotations

import numpy as np
import pytest

from crossover_twin.core.calibration.forward import intercity_train
from crossover_twin.core.processing.matched import (
    DEFAULT_MATCHED,
    matched_readings,
    model_matched_reading,
    read_points,
)
from crossover_twin.core.sensors.layout import SensorLayout, SensorSpec
from crossover_twin.core.sensors.mems import IDEAL, DeviceDraw, MemsLogger, MemsParams

TRAIN = intercity_train(4)
FS_SIM = 2000.0
X_S = 3.0  # m, chainage of the sensor


def _motion(t: np.ndarray, t_ev: float, v: float, amp: float) -> np.ndarray:
    """Bearer deflection [m, + down]: a bell-shaped influence line (1 m wide) under each axle."""
    x_front = v * (t - t_ev)
    d = x_front[:, None] - X_S - np.asarray(TRAIN.offsets)[None, :]
    return np.asarray(amp * np.sum(np.exp(-0.5 * (d / 1.0) ** 2), axis=1))


def _campaign(
    n: int, amp: float, device: DeviceDraw, noise_g: float, seed: int = 0
) -> tuple[SensorLayout, dict[str, tuple[np.ndarray, np.ndarray]], list[float], list[float]]:
    """``n`` passages 12 s apart at 35-55 m/s over one logger."""
    rng = np.random.default_rng(seed)
    p = MemsParams(range_g=4.0, noise_density_g=noise_g, dropouts_per_hour=0.0)
    lg = MemsLogger(p, device, np.random.default_rng(seed + 1))
    te, vs, ts, as_ = [], [], [], []
    t_cur = 0.0
    for _ in range(n):
        v = float(rng.uniform(35.0, 55.0))
        t_ev = t_cur + 8.0
        t0, t1 = t_ev - 1.0, t_ev + (X_S + TRAIN.length + 20.0) / v
        r = lg.rest(t_cur, t0, quantise=noise_g > 0)
        tt = t0 + np.arange(int((t1 - t0) * FS_SIM)) / FS_SIM
        s = lg.record(t0, 1.0 / FS_SIM, _motion(tt, t_ev, v, amp), quantise=noise_g > 0)
        ts += [r.stamp_s, s.stamp_s]
        as_ += [r.value, s.value]
        te.append(t_ev)
        vs.append(v)
        t_cur = float(tt[-1] + 1.0 / FS_SIM)
    r = lg.rest(t_cur, t_cur + 8.0, quantise=noise_g > 0)
    ts.append(r.stamp_s)
    as_.append(r.value)
    layout = SensorLayout.of([SensorSpec("S", "down", 1, "cess", 0.0, 400.0, 4.0, "mems", X_S)])
    return layout, {"S": (np.concatenate(ts), np.concatenate(as_))}, te, vs


def _model(t_ev: float, v: float, amp: float) -> float:
    t0, t1 = t_ev - 1.0, t_ev + (X_S + TRAIN.length + 20.0) / v
    tt = t0 + np.arange(int((t1 - t0) * FS_SIM)) / FS_SIM
    times, wts, _, _ = read_points(X_S, t_ev, v, TRAIN.offsets, DEFAULT_MATCHED.rest_gap_m)
    return model_matched_reading(t0, 1.0 / FS_SIM, _motion(tt, t_ev, v, amp), times, wts)


def test_noise_free_reading_equals_the_model_path() -> None:
    lay, st, te, vs = _campaign(3, 0.05e-3, IDEAL, 0.0)
    r = matched_readings(lay, st, te, vs, TRAIN.offsets)["S"]
    for k in range(3):
        ref = _model(te[k], vs[k], 0.05e-3)
        assert ref > 0.02e-3  # the reading sees the axles (the rest instants are near 0)
        # same logger filter, same chain, same instants (no quantiser: an undithered 2-LSB
        # signal would be distorted by it): equal up to the resampling of the two records
        assert r[k].value_m == pytest.approx(ref, rel=0.02)
        assert abs(r[k].shift_s) < 1e-3


def test_sigma_is_the_scatter_of_the_noise_and_averaging_shrinks_it() -> None:
    # no motion at all: every reading is noise; 40 passages, ADXL345 noise density
    lay, st, te, vs = _campaign(40, 0.0, IDEAL, 430e-6)
    r = matched_readings(lay, st, te, vs, TRAIN.offsets)["S"]
    val = np.array([x.value_m for x in r])
    sig = np.array([x.sigma_m for x in r])
    assert np.all(np.isfinite(val)) and np.all(sig > 0)
    z = val / sig
    # the stated sigma is the spread of the readings: std of z is 1 (40 samples: ±0.3)
    assert 0.7 < float(np.std(z)) < 1.35
    assert abs(float(np.mean(z))) < 0.5
    # reading over ~20 axles beats the per-sample noise rms (correlated by the double
    # integration, so by less than sqrt(20))
    assert float(np.median(sig)) < 0.8 * float(r[0].noise_rms_m)
    # nothing was clear enough to measure the clock on: flagged, read at offset 0
    assert all("clock_unaligned" in x.flags for x in r)


def test_clock_offset_is_measured_and_undone() -> None:
    dev = DeviceDraw(clock_offset_s=0.008)
    lay, st, te, vs = _campaign(3, 0.3e-3, dev, 430e-6)
    r = matched_readings(lay, st, te, vs, TRAIN.offsets)["S"]
    assert r[0].shift_s == pytest.approx(0.008, abs=5e-4)
    for k in range(3):
        ref = _model(te[k], vs[k], 0.3e-3)
        assert abs(r[k].value_m - ref) < 4.0 * r[k].sigma_m
        assert "clock_unaligned" not in r[k].flags
