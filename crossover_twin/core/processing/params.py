"""Settings of the site processing chain, with their defaults in one place."""

from __future__ import annotations

from dataclasses import dataclass

# Flags that exclude a passage at a sensor from the averages (the output lists them).
EXCLUDING_FLAGS = frozenset(
    {
        "saturated",
        "clipped",
        "missing_data",
        "truncated_window",
        "clock_jump",
        "below_noise_floor",
    }
)
# Flags that are reported but keep the value.
INFORMATIVE_FLAGS = frozenset({"aliasing", "dropouts", "frequency_limit", "no_axles", "not_detected"})


@dataclass(frozen=True)
class ProcessingParams:
    """The chain of DESIGN §4 and its detection/quality thresholds."""

    f_low_hz: float = 2.0
    """High-pass (cut-on) corner [Hz], thesis §5.2.1."""
    f_high_hz: float = 40.0
    """Low-pass (cut-off) corner [Hz], thesis §5.2.1."""
    order: int = 4
    """Order of each Butterworth (high-pass and low-pass), thesis §5.2.1."""
    detect_on_m_s2: float = 0.15
    """Band-passed rms acceleration that starts a passage [m/s²]; the ADXL345 z noise in 2–40 Hz
    is 430 µg/√Hz × √38 Hz ≈ 0.026 m/s², so this is about 6× the noise."""
    detect_off_m_s2: float = 0.08
    """Rms below which the sensor counts as quiet again [m/s²] (hysteresis)."""
    detect_tau_s: float = 0.10
    """Time constant of the rms envelope [s]."""
    hold_s: float = 2.5
    """Quiet time that ends a passage [s]; longer than the gap between bogies at 10 m/s."""
    pre_s: float = 3.0
    """Samples kept before the onset for filtering and the noise estimate [s]."""
    post_s: float = 2.5
    """Samples kept after the last activity [s] (at most ``hold_s``)."""
    min_active_s: float = 0.3
    """Shorter bursts are not passages (knocks, maintenance) [s]."""
    jump_s: float = 1.0
    """A gap between consecutive stamps above this is a clock jump / stream break [s]."""
    max_missing_fraction: float = 0.01
    """Missing samples in a window above this fraction exclude it ("missing_data") [-]."""
    max_gap_s: float = 0.05
    """A single gap longer than this in a window excludes it ("missing_data") [s]."""
    noise_floor_factor: float = 5.0
    """A peak below this many times the quiet-time displacement rms is "below_noise_floor" [-]."""
    hf_limit_fraction: float = 0.5
    """Share of acceleration power above ``f_high_hz`` that flags "frequency_limit" [-]."""
    antialias_order: int = 2
    """Order of the loggers' internal low-pass at half the sample rate, for the aliasing estimate
    (:mod:`.aliasing`): 2, the ADXL345 model of the emulated loggers (an assumption)."""
    alias_limit: float = 0.2
    """An estimated folded displacement above this fraction of the peak flags "aliasing" [-]
    (quasi-static data: 0.02-0.09; dynamic S&C data through 2nd-order loggers: 0.5 median)."""
    datum_search_fraction: float = 0.6
    """The at-rest level is searched among this least-downward share of samples [-]."""
    axle_min_height: float = 0.3
    """An axle peak must reach this fraction of the passage peak [-]."""
    axle_min_prominence: float = 0.15
    """... and stand out by this fraction of the passage peak [-]."""
    axle_min_separation_s: float = 0.015
    """Minimum time between two axle peaks [s] (2.6 m wheelbase at 60 m/s = 0.043 s)."""
    speed_min_m_s: float = 2.0
    """Slowest train the array speed search considers [m/s]."""
    group_timeout_s: float = 30.0
    """Live mode: a passage is closed when the newest data are this far past its end even if a
    sensor has gone silent [s]."""

    def __post_init__(self) -> None:
        if not 0.0 < self.f_low_hz < self.f_high_hz:
            raise ValueError(f"band {self.f_low_hz}-{self.f_high_hz} Hz is not a band")
        if self.post_s > self.hold_s:
            raise ValueError("post_s must not exceed hold_s")
        if self.detect_off_m_s2 > self.detect_on_m_s2:
            raise ValueError("detect_off_m_s2 must not exceed detect_on_m_s2")
        if not (isinstance(self.antialias_order, int) and 1 <= self.antialias_order <= 16):
            raise ValueError(f"antialias_order = {self.antialias_order!r} is not allowed (allowed: 1 to 16)")
        if not self.alias_limit > 0:
            raise ValueError(f"alias_limit = {self.alias_limit!r} is not allowed (allowed: > 0)")


DEFAULT_PARAMS = ProcessingParams()
"""The chain as the site team ran it (thesis §5.2.1) with our detection thresholds."""
