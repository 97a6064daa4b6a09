"""Analytic bearer motion for examples and verification: bogie-like double bowls.

A rail on a Winkler foundation under a point load Q deflects as
w(ξ) = Q β / (2 k) · e^(−β|ξ|) (cos β|ξ| + sin β|ξ|), β = (k / 4EI)^¼ (Hetényi). A train is a
list of axles; a bearer at chainage x sees the sum of the bowls of all axles passing at speed
v: two close axles of a bogie give the "double bowl". This is quasi-static (no inertia) and is
what the track solver's output looks like to first order; it needs no solver, so the sensor
chain can be built and verified on its own. An optional decaying ringing after each axle
(bearer bounce, e.g. at a crossing nose) adds the high accelerations that saturate a ±2 g
sensor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crossover_twin.core.sensors.layout import SensorLayout, SensorSpec
from crossover_twin.core.sensors.mems import IDEAL, MemsLogger, MemsParams, draw_mems_device, logger_rng
from crossover_twin.errors import config_error


@dataclass(frozen=True)
class BowlTrack:
    """Winkler-beam stand-in for the track under one rail."""

    ei_n_m2: float = 4.9e6
    """Rail bending stiffness [N·m²]; 56E1: 210 GPa × 23.5e-6 m⁴ ≈ 4.9e6."""
    k_n_m2: float = 6.2e7
    """Foundation modulus per unit length of rail [N/m²]; 40 kN/mm per sleeper end / 0.65 m ≈ 6.2e7."""

    @property
    def beta_per_m(self) -> float:
        """β = (k / 4EI)^¼ [1/m], ≈ 1.33 for the defaults."""
        return float((self.k_n_m2 / (4.0 * self.ei_n_m2)) ** 0.25)

    def peak_m(self, wheel_load_n: float) -> float:
        """Deflection under one isolated wheel load [m, + down]: Qβ/2k."""
        return wheel_load_n * self.beta_per_m / (2.0 * self.k_n_m2)


@dataclass(frozen=True)
class Train:
    """Axles of a train: offsets behind the leading axle and wheel loads."""

    axle_offsets_m: tuple[float, ...]
    """Distance of each axle behind the first [m], increasing, first = 0."""
    wheel_loads_n: tuple[float, ...]
    """Static wheel load per axle [N], e.g. 60e3 for a 12 t axle."""

    @property
    def length_m(self) -> float:
        return float(self.axle_offsets_m[-1])


def bogie_train(
    n_vehicles: int = 4,
    vehicle_length_m: float = 23.0,
    bogie_centres_m: float = 16.0,
    wheelbase_m: float = 2.6,
    wheel_load_n: float = 60e3,
) -> Train:
    """A rake of identical bogie vehicles (Mark IV-like proportions by default)."""
    off: list[float] = []
    end_to_bogie = 0.5 * (vehicle_length_m - bogie_centres_m)
    for v in range(n_vehicles):
        front = v * vehicle_length_m
        for bc in (end_to_bogie, end_to_bogie + bogie_centres_m):
            off += [front + bc - 0.5 * wheelbase_m, front + bc + 0.5 * wheelbase_m]
    off_a = np.asarray(off) - off[0]
    return Train(tuple(float(o) for o in off_a), tuple(float(wheel_load_n) for _ in off))


def bowl_shape(xi: NDArray[np.float64], beta: float) -> NDArray[np.float64]:
    """Normalised Winkler deflection e^(−β|ξ|)(cos β|ξ| + sin β|ξ|); 1 under the load."""
    u = beta * np.abs(xi)
    return np.asarray(np.exp(-u) * (np.cos(u) + np.sin(u)), dtype=np.float64)


def bearer_history(
    t: NDArray[np.float64],
    x_bearer_m: float,
    train: Train,
    speed_m_s: float,
    x_front_at_t0_m: float,
    track: BowlTrack = BowlTrack(),
    scale: float = 1.0,
    ring_amp_m: float = 0.0,
    ring_hz: float = 30.0,
    ring_zeta: float = 0.15,
) -> NDArray[np.float64]:
    """Displacement of a bearer [m, + down] at times ``t`` [s].

    The leading axle is at ``x_front_at_t0_m + speed·t``; ``scale`` multiplies the bowl (a softer
    or stiffer support than the reference track); ``ring_amp_m`` adds, behind each axle, a
    decaying oscillation of that amplitude at ``ring_hz`` (bearer bounce).
    """
    t = np.asarray(t, dtype=np.float64)
    beta = track.beta_per_m
    w = np.zeros_like(t)
    for off, q in zip(train.axle_offsets_m, train.wheel_loads_n, strict=True):
        xi = x_bearer_m - (x_front_at_t0_m - off + speed_m_s * t)
        w += scale * q * beta / (2.0 * track.k_n_m2) * bowl_shape(xi, beta)
        if ring_amp_m > 0.0:
            tau = -xi / speed_m_s  # time since the axle passed the bearer
            wd = 2.0 * np.pi * ring_hz
            ring = np.where(
                tau > 0.0, np.exp(-ring_zeta * wd * tau) * np.sin(wd * np.sqrt(1 - ring_zeta**2) * tau), 0.0
            )
            w += ring_amp_m * ring
    return w


@dataclass(frozen=True)
class SyntheticCampaign:
    """Emulated recordings of a bowl-shaped train passing a line of bearer sensors."""

    layout: SensorLayout
    streams: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]]
    """Per sensor: (device stamps [s], z acceleration [m/s², up, gravity included])."""
    truth: dict[str, list[tuple[float, NDArray[np.float64]]]]
    """Per sensor: per passage (true start time [s], displacement [m, + down] at step ``dt_s``)."""
    dt_s: float
    speeds_m_s: tuple[float, ...]
    passage_starts_s: tuple[float, ...]
    """True time each passage's motion record starts [s]."""


def double_bowl_campaign(
    n_sensors: int = 8,
    n_passages: int = 3,
    speed_m_s: float | tuple[float, ...] = 50.0,
    seed: int = 1,
    spacing_m: float = 1.95,
    x0_m: float = 20.0,
    first_bearer: int = 40,
    scales: tuple[float, ...] | None = None,
    ring_amp_m: float = 0.0,
    mems: MemsParams | None = None,
    dt_s: float = 2e-4,
    quiet_s: float = 15.0,
    train: Train | None = None,
    ideal: bool = False,
) -> SyntheticCampaign:
    """A seeded campaign on ``n_sensors`` cess-side bearers ``spacing_m`` apart from ``x0_m``.

    Each passage: ``quiet_s`` at rest, then the train (default 4 bogie coaches) runs from 30 m
    before the first sensor to 30 m beyond the last at ``speed_m_s`` (one value or one per
    passage). ``scales`` multiplies each bearer's bowl (support softness); ``ideal`` uses perfect
    loggers (no noise, bias, clock error, dropouts; quantisation kept).
    """
    train = train or bogie_train()
    mp = mems or MemsParams()
    speeds = (speed_m_s,) * n_passages if isinstance(speed_m_s, int | float) else tuple(speed_m_s)
    if len(speeds) != n_passages:
        raise config_error("speed_m_s", f"{len(speeds)} speeds for {n_passages} passages",
                           "one speed per passage")
    specs = [
        SensorSpec(
            f"D{first_bearer + j:03d}_cess",
            "down",
            first_bearer + j,
            "cess",
            -1.1,
            sample_rate_hz=mp.odr_hz,
            range_g=mp.range_g,
            x_m=x0_m + spacing_m * j,
        )
        for j in range(n_sensors)
    ]
    layout = SensorLayout.of(specs)
    sc = scales if scales is not None else tuple(1.0 + 0.4 * np.sin(1.3 * j) for j in range(n_sensors))
    x_last = x0_m + spacing_m * (n_sensors - 1)
    starts, t = [], 0.0
    durations = []
    for v in speeds:
        t += quiet_s
        starts.append(t)
        dur = (train.length_m + (x_last - x0_m) + 60.0) / v
        durations.append(dur)
        t += dur
    t_end = t + quiet_s
    streams, truth = {}, {}
    for i, s in enumerate(specs):
        rng = logger_rng(seed, i)
        dev = IDEAL if ideal else draw_mems_device(rng, mp)
        p = (
            MemsParams(range_g=mp.range_g, odr_hz=mp.odr_hz, noise_density_g=0.0, dropouts_per_hour=0.0)
            if ideal
            else mp
        )
        lg = MemsLogger(p, dev, rng)
        parts, tr = [], []
        t_prev = 0.0
        for st, v, dur in zip(starts, speeds, durations, strict=True):
            parts.append(lg.rest(t_prev, st))
            tt = np.arange(0.0, dur, dt_s)
            assert s.x_m is not None
            w = bearer_history(tt, s.x_m, train, v, x0_m - 30.0, scale=float(sc[i]), ring_amp_m=ring_amp_m)
            tr.append((st, w))
            parts.append(lg.record(st, dt_s, w))
            t_prev = st + tt.size * dt_s
        parts.append(lg.rest(t_prev, t_end))
        streams[s.sensor_id] = (
            np.concatenate([q.stamp_s for q in parts]),
            np.concatenate([q.value for q in parts]),
        )
        truth[s.sensor_id] = tr
    return SyntheticCampaign(layout, streams, truth, dt_s, speeds, tuple(starts))
