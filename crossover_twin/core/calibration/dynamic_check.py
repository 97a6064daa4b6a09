"""The calibrator's quasi-static surrogate checked against the full dynamic passage.

The calibrator predicts bearer deflections with :class:`~crossover_twin.core.calibration.forward.
QuasiStaticSurrogate`: the static solver under the moving axle loads, no inertia, no vehicle
dynamics, no S&C geometry. :func:`surrogate_vs_dynamic` runs the same train over the same
TrackModel with the coupled dynamic solver (:func:`crossover_twin.core.solver.passage.
simulate_passage`) and the surrogate, and returns both per Down rail seat, raw and through the
like-with-like chain (:func:`~crossover_twin.core.calibration.forward.chain_peak`), so a user
sees where and by how much the cheap model departs from the dynamic one at a given speed.

The surrogate's axle train is made from the dynamic model's static wheel loads (both wheels of
a wheelset summed) and offsets, so the two carry the same weight. Seats within ``margin_m`` of
a running rail's end are left out: the surrogate ramps the loads in over its end taper there
and the dynamic solver starts from a rigid run-in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crossover_twin.core.calibration.forward import (
    AxleTrain,
    ChainParams,
    QuasiStaticSurrogate,
    chain_peak,
    processed_peaks,
)
from crossover_twin.core.excitation import Excitation
from crossover_twin.core.solver.passage import (
    PassageOptions,
    PassageResult,
    running_rails_of,
    simulate_passage,
)
from crossover_twin.core.track.model import TrackModel
from crossover_twin.core.vehicle.model import TrainModel

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SurrogateCheck:
    """Peaks per rail seat of the passage's line (m, + down, relative to the gravity state)."""

    keys: list[tuple[str, int, str]]
    """(line, bearer, side) of each seat."""
    x: FloatArray
    """(n,) seat position along the line [m]."""
    raw_dynamic: FloatArray
    raw_surrogate: FloatArray
    processed_dynamic: FloatArray
    processed_surrogate: FloatArray
    speed_m_s: float
    train: AxleTrain

    def rel_pct(self, processed: bool = True, min_peak_m: float = 0.2e-3) -> FloatArray:
        """(surrogate − dynamic) / dynamic × 100 per seat; NaN where the dynamic peak is below
        ``min_peak_m`` (the chain's small peaks are noise-sized on site)."""
        d = self.processed_dynamic if processed else self.raw_dynamic
        s = self.processed_surrogate if processed else self.raw_surrogate
        out = np.full(d.size, np.nan)
        ok = d > min_peak_m
        out[ok] = (s[ok] - d[ok]) / d[ok] * 100.0
        return out


def axle_train_of(result_offsets: FloatArray, result_loads: FloatArray, name: str) -> AxleTrain:
    """The AxleTrain of a dynamic passage: wheels at the same offset are one axle (loads summed)."""
    axles: dict[float, float] = {}
    for o, p in zip(np.asarray(result_offsets, float), np.asarray(result_loads, float), strict=True):
        k = round(float(o), 6)
        axles[k] = axles.get(k, 0.0) + float(p)
    offs = sorted(axles)
    return AxleTrain(name, tuple(o - offs[0] for o in offs), tuple(axles[o] for o in offs))


def dynamic_seat_peaks(res: PassageResult, keys: list[tuple[str, int, str]],
                       chain: ChainParams) -> tuple[FloatArray, FloatArray]:
    """(raw, processed) peak deflection (m, + down, from the gravity state) of a dynamic
    passage at the rail seats ``keys``; processed = through the like-with-like chain, the
    history resampled at the logger rate with the chain's rest padding."""
    col = {k: j for j, k in enumerate(res.seat_keys)}
    cols = [col[k] for k in keys]
    W = np.asarray(res.seat_displacement, dtype=np.float64)[:, cols] - res.static_seat[cols]
    return W.max(axis=0), _chain_peaks(W, res.t_track, chain)


def dynamic_point_peaks(res: PassageResult, chain: ChainParams) -> tuple[FloatArray, FloatArray]:
    """(raw, processed) peak deflection (m, + down, from the gravity state) of a dynamic
    passage at the ``read_points`` it was run with (``res.point_displacement``), as
    :func:`dynamic_seat_peaks` processes them."""
    if res.point_displacement is None or res.static_point is None:
        raise ValueError("the passage was run without read_points")
    W = np.asarray(res.point_displacement, dtype=np.float64) - res.static_point
    return W.max(axis=0), _chain_peaks(W, res.t_track, chain)


def _chain_peaks(W: FloatArray, t: FloatArray, chain: ChainParams) -> FloatArray:
    """Processed peaks of the histories ``W`` (n_t, n) on the time base ``t``: resampled at the
    logger rate with the chain's rest padding, through the like-with-like chain."""
    tq = np.arange(t[0] - chain.pad_s, t[-1] + chain.pad_s, 1.0 / chain.fs)
    wt = np.stack([np.interp(tq, t, W[:, j], left=0.0, right=0.0) for j in range(W.shape[1])])
    return chain_peak(wt, chain)


def surrogate_vs_dynamic(
    track: TrackModel,
    train: TrainModel,
    speed_m_s: float,
    excitation: Excitation | None = None,
    options: PassageOptions | None = None,
    chain: ChainParams | None = None,
    dx: float = 0.05,
    margin_m: float = 3.0,
    line: str = "down",
) -> SurrogateCheck:
    """Run ``train`` over ``track`` at ``speed_m_s`` dynamically and quasi-statically on
    ``line`` (default the Down line), compared at that line's rail seats."""
    p = chain or ChainParams()
    res = simulate_passage(track, train, speed_m_s, excitation=excitation, options=options, line=line)
    si = track.seat_info
    rails = [track.rails[n] for n in running_rails_of(track, line)]
    x_lo = min(r.x_min for r in rails) + margin_m
    x_hi = max(r.x_max for r in rails) - margin_m
    rows = np.array([i for i in range(len(si.line))
                     if si.line[i] == line and x_lo <= float(si.x[i]) <= x_hi], dtype=np.int64)
    keys = [(str(si.line[i]), int(si.bearer[i]), str(si.side[i])) for i in rows]
    raw, processed = dynamic_seat_peaks(res, keys, p)
    at = axle_train_of(res.wheel_offset_m, res.static_wheel_load_N, "dynamic passage's train")
    sw = QuasiStaticSurrogate(track, rows, line=line, dx=dx).sweep(at, line=line)
    return SurrogateCheck(keys, np.asarray(si.x[rows], dtype=np.float64), raw,
                          np.asarray(sw.raw_peak, dtype=np.float64), processed,
                          processed_peaks(sw, speed_m_s, p), float(speed_m_s), at)
