"""Dead-sensor rule of the diagnosis's screening: a sensor without usable data is called dead only where a
working logger would have seen the model's movement (above the detector's noise floor)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from crossover_twin.core.calibration.data import Measurements, PassageInfo, SensorRecord
from crossover_twin.core.diagnosis.screening import dead_sensors as _dead_sensors
from crossover_twin.core.diagnosis.settings import DEFAULT

DEAD_MIN_M, DEAD_SNR = DEFAULT.dead_min_m, DEFAULT.dead_snr


def _meas(noise: np.ndarray | None) -> Measurements:
    sensors = tuple(SensorRecord(f"s{i}", "up", 10 + i, "cess") for i in range(4))
    passages = tuple(PassageInfo(j, 45.0, "t") for j in range(3))
    peak = np.full((4, 3), np.nan)
    peak[0] = 1e-3  # a working sensor
    flags = ((), ("not_detected",), ("not_detected",), ("below_noise_floor",))
    nan = np.full((4, 3), np.nan)
    return Measurements(sensors, passages, peak, nan, nan, flags, noise=noise)


def test_dead_needs_the_model_signal_above_the_noise_floor() -> None:
    # sensor 0 works, 1-3 have no usable passage; noise rms 0.03 mm (site median for 1, 2)
    m = _meas(np.array([3e-5, np.nan, np.nan, 3e-5]))
    floor = m.noise_floor()
    assert np.allclose(floor, 5 * 3e-5)
    need = max(DEAD_MIN_M, DEAD_SNR * 5 * 3e-5)
    pred = np.array([1e-3, 0.5 * need, 2.0 * need, 1.2 * need])
    got = [i for i, _ in _dead_sensors(SimpleNamespace(meas=m), SimpleNamespace(pred=pred))]  # type: ignore[arg-type]
    assert got == [2, 3]
    why = dict(_dead_sensors(SimpleNamespace(meas=m), SimpleNamespace(pred=pred)))  # type: ignore[arg-type]
    assert "noise floor" in why[2]


def test_without_noise_estimates_the_absolute_threshold_applies() -> None:
    m = _meas(None)
    pred = np.array([1e-3, 0.9 * DEAD_MIN_M, 1.1 * DEAD_MIN_M, 0.0])
    got = [i for i, _ in _dead_sensors(SimpleNamespace(meas=m), SimpleNamespace(pred=pred))]  # type: ignore[arg-type]
    assert got == [2]


def test_sensor_with_fewer_than_two_passages_gives_no_warning() -> None:
    # rows 2-3 have no usable passage: NaN, and no "Mean of empty slice" in a node's log; row 1
    # has one (spread 0, no "Degrees of freedom" warning); row 0 is numpy's mean and std
    import warnings

    rng = np.random.default_rng(3)
    m = _meas(None)
    peak = m.peak.copy()
    peak[0] = rng.normal(1e-3, 1e-5, 3)
    peak[0, 1] = np.nan
    m = Measurements(m.sensors, m.passages, peak, m.heavy_light, m.trough, m.flags)
    peak[1, 2] = 1e-3  # one usable passage: no spread
    m = Measurements(m.sensors, m.passages, peak, m.heavy_light, m.trough, m.flags)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got, spread = m.mean(), m.spread()
    assert got[0] == np.mean(peak[0, [0, 2]]) and got[1] == 1e-3 and np.isnan(got[2:]).all()
    assert spread[0] == np.std(peak[0, [0, 2]], ddof=1) and (spread[1:] == 0.0).all()
