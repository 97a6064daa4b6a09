"""ADXL345-like MEMS and geophone emulators, seat interpolation: data-sheet figures and physics."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from crossover_twin.core.processing.filters import geophone_response
from crossover_twin.core.sensors import (
    G0,
    IDEAL,
    DeviceDraw,
    GeophoneLogger,
    GeophoneParams,
    MemsLogger,
    MemsParams,
    SensorLayout,
    SensorSpec,
    displacement_at_offset,
    draw_mems_device,
    logger_rng,
)
from crossover_twin.errors import ConfigError


def test_rest_reads_one_g_quantised_at_3_9_mg() -> None:
    lg = MemsLogger(MemsParams(noise_density_g=0.0, dropouts_per_hour=0.0), IDEAL, np.random.default_rng(0))
    s = lg.rest(0.0, 2.0)
    assert s.stamp_s.size == 800  # 400 Hz ODR
    assert np.allclose(np.diff(s.stamp_s), 1 / 400)
    # 1 g / 3.9 mg = 256.4 -> 256 counts; value = counts * 3.9 mg
    assert np.all(s.counts == 256)
    assert np.allclose(s.value, 256 * 0.0039 * G0)


@pytest.mark.parametrize("rng_g", [2.0, 4.0, 8.0, 16.0])
def test_full_resolution_limits_and_saturation(rng_g: float) -> None:
    p = MemsParams(range_g=rng_g, noise_density_g=0.0, dropouts_per_hour=0.0)
    lo, hi = p.count_limits
    assert (lo, hi) == (-256 * rng_g, 256 * rng_g - 1)  # 10 bits at ±2 g ... 13 bits at ±16 g
    dt = 1e-4
    t = np.arange(0, 0.5, dt)
    amp_g = 2.0 * rng_g  # far beyond the range
    w = -amp_g * G0 / (2 * np.pi * 20) ** 2 * np.sin(2 * np.pi * 20 * t)  # acceleration ±amp_g
    s = MemsLogger(p, IDEAL, np.random.default_rng(0)).record(0.0, dt, w)
    assert s.counts.max() == hi and s.counts.min() == lo
    assert s.saturated.any() and np.all(s.saturated == ((s.counts == lo) | (s.counts == hi)))


def test_noise_rms_matches_density_times_sqrt_bandwidth() -> None:
    p = MemsParams(range_g=16.0, dropouts_per_hour=0.0)
    s = MemsLogger(p, IDEAL, np.random.default_rng(4)).rest(0.0, 60.0)
    rms_g = np.std(s.value) / G0
    expect = 430e-6 * np.sqrt(200.0)  # 6.1 mg, data sheet: < 2.2 LSB = 8.6 mg
    assert abs(rms_g - np.hypot(expect, 0.0039 / np.sqrt(12))) < 0.08 * expect
    assert rms_g < 2.2 * 0.0039


def test_seeded_campaign_is_reproducible() -> None:
    def run(seed: int) -> np.ndarray:
        rng = logger_rng(seed, 3)
        dev = draw_mems_device(rng)
        return MemsLogger(MemsParams(dropouts_per_hour=3600.0), dev, rng).rest(0.0, 5.0).value

    assert np.array_equal(run(7), run(7))
    assert not np.array_equal(run(7), run(8))


def test_bias_scale_tilt_applied_to_gravity() -> None:
    dev = DeviceDraw(bias_g=0.05, scale_error=0.02, tilt_rad=0.1)
    lg = MemsLogger(
        MemsParams(range_g=4.0, noise_density_g=0.0, dropouts_per_hour=0.0), dev, np.random.default_rng(0)
    )
    v = lg.rest(0.0, 1.0).value / G0
    expect = 1.02 * np.cos(0.1) + 0.05
    assert np.all(np.abs(v - expect) <= 0.0039 / 2 + 1e-12)


def test_clock_offset_and_drift_shift_stamps() -> None:
    dev = DeviceDraw(clock_offset_s=0.2, clock_drift=1e-4)
    lg = MemsLogger(MemsParams(noise_density_g=0.0, dropouts_per_hour=0.0), dev, np.random.default_rng(0))
    s = lg.rest(100.0, 101.0)
    # device time = offset + (1 + drift) * true time
    assert s.stamp_s[0] == pytest.approx(0.2 + 100.0 * (1 + 1e-4), abs=1 / 400)
    assert s.stamp_s.size in (400, 401)


def test_dropouts_remove_samples_in_bursts() -> None:
    lg = MemsLogger(
        MemsParams(dropouts_per_hour=3600.0, dropout_mean_samples=10), IDEAL, np.random.default_rng(1)
    )
    s = lg.rest(0.0, 100.0)
    gaps = np.diff(s.stamp_s) > 1.5 / 400
    assert 40 <= gaps.sum() <= 160  # ~100 bursts
    assert s.stamp_s.size < 40000


def test_antialias_attenuates_above_bandwidth() -> None:
    dt = 1e-4
    t = np.arange(0, 1.0, dt)
    p = MemsParams(range_g=16.0, noise_density_g=0.0, dropouts_per_hour=0.0)

    def amp(f: float) -> float:
        w = 1e-6 * np.sin(2 * np.pi * f * t) * (2 * np.pi * 20) ** 2 / (2 * np.pi * f) ** 2
        s = MemsLogger(p, IDEAL, np.random.default_rng(0)).record(0.0, dt, w, quantise=False)
        return float(np.std(s.value[200:]))

    # 20 Hz passes, 600 Hz (above ODR/2 = 200 Hz) is attenuated (by the 2nd-order model, ~ (200/600)^2)
    assert amp(600.0) < 0.15 * amp(20.0)


def test_geophone_response_at_natural_frequency() -> None:
    gp = GeophoneParams(noise_v_rms=0.0)
    dt = 1e-4
    t = np.arange(0, 8.0, dt)
    for f in (4.5, 20.0):
        vel_amp = 0.01
        w = -vel_amp / (2 * np.pi * f) * np.sin(2 * np.pi * f * t)  # upward velocity amp 0.01 m/s
        s = GeophoneLogger(gp, IDEAL, np.random.default_rng(0)).record(0.0, dt, w)
        got = np.std(s.value[s.stamp_s > 3.0]) * np.sqrt(2)
        assert s.stamp_s.size == pytest.approx(8.0 * 500, abs=1)
        expect = abs(geophone_response(np.array([f]), 4.5, 0.6)[0]) * vel_amp
        assert got == pytest.approx(expect, rel=0.03)
    # at f_n the magnitude is 1/(2 zeta)
    assert abs(geophone_response(np.array([4.5]), 4.5, 0.6)[0]) == pytest.approx(1 / 1.2)


def test_seat_interpolation_rigid_and_flexible() -> None:
    y = np.array([-0.75, 0.75])
    w = np.array([[1.0e-3, 2.0e-3]])
    assert displacement_at_offset(w, y, 0.0, flexible=False)[0] == pytest.approx(1.5e-3)
    assert displacement_at_offset(w, y, 1.25, flexible=False)[0] == pytest.approx(2.0e-3 + 0.5 / 1.5 * 1e-3)
    # flexible long bearer: through every seat, straight beyond the outer seats
    y4 = np.array([-2.0, -0.5, 0.5, 2.0])
    w4 = np.array([[1.0, 2.0, 2.5, 1.5]]) * 1e-3
    for yi, wi in zip(y4, w4[0], strict=True):
        assert displacement_at_offset(w4, y4, yi, flexible=True)[0] == pytest.approx(wi)
    a = displacement_at_offset(w4, y4, 2.5, flexible=True)[0]
    b = displacement_at_offset(w4, y4, 3.0, flexible=True)[0]
    c = displacement_at_offset(w4, y4, 2.0, flexible=True)[0]
    assert (b - a) == pytest.approx(a - c)  # linear beyond the end


def test_layout_validation() -> None:
    s = SensorSpec("D045_6ft", "down", 45, "6ft", 0.9, x_m=30.0)
    with pytest.raises(ConfigError, match="side"):
        SensorSpec("D045_x", "down", 45, "left", 0.9)
    with pytest.raises(ConfigError, match="sensor_id"):
        SensorSpec("../etc", "down", 45, "cess", 0.9)
    with pytest.raises(ConfigError, match="twice"):
        SensorLayout.of([s, s])


def test_input_rate_too_low_is_refused() -> None:
    lg = MemsLogger(MemsParams(), IDEAL, np.random.default_rng(0))
    with pytest.raises(ConfigError, match="^input rate = '500 Hz' is not allowed"):
        lg.record(0.0, 1 / 500, np.zeros(100))
    assert signal is not None
