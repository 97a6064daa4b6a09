"""Dynamic correction of the quasi-static surrogate (``calibrate --dynamic``).

The calibrator's forward model is quasi-static (:class:`~crossover_twin.core.calibration.forward.
QuasiStaticSurrogate`). Measured by :mod:`~crossover_twin.core.calibration.dynamic_check`, it
misses the dynamics of a real train over S&C: at 45 m/s the switch and nose bearers move up to
1.5–1.9× their quasi-static deflection (impact loads), the others a few per cent more. On such
data the calibrator reads the impact as a soft or voided trackbed (a dynamic-truth control
campaign of the crossing panel gets a spurious void at the nose).

The correction: one coupled dynamic passage (:func:`~crossover_twin.core.solver.passage.
simulate_passage`, rigid-body vehicles carrying the AxleTrain's static loads, the site's S&C
wheel trajectories of that line) per grid speed and per line with passages on the calibrator's
own model, and the factor per sensor

    f_j(v) = processed dynamic peak / processed quasi-static peak

through the same like-with-like chain; a passage at speed v gets its own line's f linearly
interpolated between that line's grid speeds (a Down and an Up train load a sensor differently:
an Up logger is at the Up rail under an Up train, across the collar from a Down one). The
factors multiply the surrogate's predicted processed peaks and are
held fixed while the stiffness map and effects are fitted (like the chain's processed/raw
ratio): they are a property of the vehicle–track dynamics at the site, which a local stiffness
change alters only to second order. Sensors whose quasi-static processed peak is below
``min_peak_m`` keep f = 1 (a ratio of noise-sized numbers).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crossover_twin.core.calibration.dynamic_check import dynamic_point_peaks
from crossover_twin.core.calibration.forward import (
    AxleTrain,
    ChainParams,
    QuasiStaticSurrogate,
    processed_peaks,
)
from crossover_twin.core.calibration.problem import CalibrationProblem
from crossover_twin.core.solver.passage import PassageOptions, simulate_passage, site_excitation_for
from crossover_twin.core.track.model import ReadPoints, TrackModel
from crossover_twin.core.vehicle.params import Consist, consist_for

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class DynamicFactors:
    """``factor`` (n_sensor, n_speed) at ``speeds`` (m/s, ascending) for trains on ``line``."""

    speeds: FloatArray
    factor: FloatArray
    cpu_s: float
    line: str = "down"

    def at(self, speed: float) -> FloatArray:
        """Factors per sensor at ``speed`` (m/s), linear between the grid speeds, constant beyond."""
        if self.speeds.size == 1:
            return np.asarray(self.factor[:, 0], dtype=np.float64)
        return np.asarray([np.interp(speed, self.speeds, row) for row in self.factor], dtype=np.float64)


@dataclass(frozen=True)
class LineFactors:
    """The :class:`DynamicFactors` of each line with passages (``by_line``: line → factors)."""

    by_line: Mapping[str, DynamicFactors]

    @property
    def speeds(self) -> FloatArray:
        """The grid speeds of every dynamic passage run (m/s), line by line (Down first)."""
        return np.concatenate([self.by_line[ln].speeds for ln in self.lines])

    @property
    def factor(self) -> FloatArray:
        """(n_sensor, n_passages run) the factors of every dynamic passage, as :attr:`speeds`."""
        return np.hstack([self.by_line[ln].factor for ln in self.lines])

    @property
    def cpu_s(self) -> float:
        """CPU time of the dynamic passages [s]."""
        return float(sum(f.cpu_s for f in self.by_line.values()))

    @property
    def lines(self) -> list[str]:
        return sorted(self.by_line, key=lambda ln: (ln != "down", ln))

    def said(self) -> str:
        """e.g. ``"down at 35.0, 55.0 m/s; up at 40.0 m/s"``."""
        return "; ".join(f"{ln} at {', '.join(f'{v:.1f}' for v in self.by_line[ln].speeds)} m/s"
                         for ln in self.lines)


def speed_grid(speeds: Sequence[float], step: float = 7.5) -> FloatArray:
    """Grid speeds covering ``speeds`` (m/s) at most ``step`` apart (e.g. 35–55 → 35, 41.7, 48.3, 55)."""
    lo, hi = float(min(speeds)), float(max(speeds))
    n = max(1, int(np.ceil((hi - lo) / step)) + 1) if hi > lo else 1
    return np.linspace(lo, hi, n) if n > 1 else np.array([lo])


def dynamic_factors(
    model: TrackModel,
    points: ReadPoints | NDArray[np.int64],
    train: AxleTrain,
    consist: Consist,
    speeds: Sequence[float],
    chain: ChainParams | None = None,
    sandc: bool = True,
    dt_s: float = 1e-4,
    dx: float = 0.1,
    min_peak_m: float = 0.05e-3,
    line: str = "down",
) -> DynamicFactors:
    """The factors on ``model`` (the calibrator's) for the sensors at ``points`` (each where it
    is glued, ``model.sensor_points(...)``, or rows of ``model.seat``; see the module
    docstring) of trains on ``line`` (the dynamic passage and the quasi-static sweep both on
    that line's running rails); ``consist`` is made to carry ``train``'s static axle loads."""
    import time

    from crossover_twin.core.vehicle import build_train

    t0 = time.process_time()
    p = chain or ChainParams()
    grid = np.asarray(sorted(float(v) for v in speeds), dtype=np.float64)
    veh = build_train(consist_for(train, consist))
    exc = site_excitation_for(model, use_sandc=sandc, line=line)
    pts = points if isinstance(points, ReadPoints) else model.seat_points(points)
    sur = QuasiStaticSurrogate(model, pts, line=line, dx=dx)
    sw = sur.sweep(train, line=line)
    out = np.ones((pts.n, grid.size))
    for k, v in enumerate(grid):
        res = simulate_passage(model, veh, float(v), excitation=exc, options=PassageOptions(dt_s=dt_s),
                               read_points=pts, line=line)
        _, dyn = dynamic_point_peaks(res, p)
        qs = processed_peaks(sw, float(v), p)
        ok = qs > min_peak_m
        out[ok, k] = dyn[ok] / qs[ok]
    return DynamicFactors(grid, out, time.process_time() - t0, line)


def passage_factors(df: DynamicFactors | LineFactors, speeds: Sequence[float],
                    lines: Sequence[str]) -> FloatArray:
    """(n_sensor, n_passage) factors of passages at ``speeds`` on ``lines``: each passage its
    own line's factors (1 for a line ``df`` has none for)."""
    by_line = df.by_line if isinstance(df, LineFactors) else {df.line: df}
    n = next(iter(by_line.values())).factor.shape[0]
    out = np.ones((n, len(speeds)))
    for j, (v, ln) in enumerate(zip(speeds, lines, strict=True)):
        if ln in by_line:
            out[:, j] = by_line[ln].at(float(v))
    return out


def correct_problem(prob: CalibrationProblem, train: AxleTrain, consist: Consist) -> LineFactors | None:
    """Set ``prob.dyn_factor`` from the dynamic passages of ``consist`` (carrying ``train``'s
    loads) on the problem's initial model, per line at grid speeds covering that line's
    passages; None (and nothing set) when it has no passage."""
    m = prob.meas
    by_line: dict[str, DynamicFactors] = {}
    model = None
    for line in ("down", "up"):
        v_line = [p.speed for p in m.passages if p.line == line]
        if not v_line:
            continue
        model = model or prob.model_at(prob.theta_initial())
        by_line[line] = dynamic_factors(model, model.sensor_points(m.sensors), train, consist,
                                        [float(v) for v in speed_grid(v_line)], chain=prob.chain,
                                        dx=prob.dx, line=line)
    if not by_line:
        return None
    lf = LineFactors(by_line)
    prob.dyn_factor = passage_factors(lf, [p.speed for p in m.passages], [p.line for p in m.passages])
    return lf


@dataclass(frozen=True)
class DynamicChoice:
    """Whether the data ask for the dynamic correction: the stiffness baseline fitted with and
    without it (the fixed neighbour prior, the stated model-form σ, the same sensors), and the
    penalised misfit J = χ² + prior terms of each. The two models have the same parameters; the
    correction is ``applied`` when it lowers J by more than ``min_gain``, the floor an added
    effect's score must pass (an unmodelled void or collar also leaves misfit that the factors
    may lower a little by chance)."""

    factors: LineFactors
    applied: bool
    misfit_static: float
    """Penalised misfit of the quasi-static baseline [χ² units]."""
    misfit_dynamic: float
    """Penalised misfit of the dynamically corrected baseline [χ² units]."""
    n_data: int
    """Data terms of the misfits (valid sensors)."""
    min_gain: float
    """The fall of J the correction had to exceed [χ² units]."""

    def summary(self) -> str:
        """One line: what was chosen and on which misfits."""
        return (
            f"dynamic correction {'applied' if self.applied else 'left off'}: misfit "
            f"{self.misfit_dynamic:.1f} with it, {self.misfit_static:.1f} without (needs a fall > "
            f"{self.min_gain:g}); {self.factors.speeds.size} dynamic passage(s): {self.factors.said()}, "
            f"{self.factors.cpu_s:.1f} s CPU"
        )


def _baseline_misfit(prob: CalibrationProblem, factor: FloatArray | None) -> float:
    """J of the stiffness baseline of ``prob`` with the factors ``factor`` (None: quasi-static),
    fitted under the fixed prior at the stated model-form σ."""
    from crossover_twin.core.calibration.problem import bounded_lsq

    q = prob.fresh()
    q.dyn_factor = factor
    rel = q.model_rel_max
    fit = bounded_lsq(q, prior="fixed", sigma_rel=rel)
    r = q.residuals(fit.evaluation.pred, fit.theta, q.theta_initial(), sigma_rel=rel)
    return float(r @ r)


def choose_dynamic(
    prob: CalibrationProblem, train: AxleTrain, consist: Consist, min_gain: float
) -> DynamicChoice | None:
    """Compute the dynamic factors (:func:`correct_problem`) and keep them on ``prob`` only when
    the corrected baseline's penalised misfit is lower by more than ``min_gain``
    (:class:`DynamicChoice`); None (nothing set) when the problem has no passage. Data from
    trains at speed over S&C carry the impact load at the switch and the nose, which the
    quasi-static model reads as a voided or soft bed; data made by a quasi-static model (or
    trains at walking pace) do not, and the factors would then be an error of their own."""
    df = correct_problem(prob, train, consist)
    if df is None:
        return None
    factor = prob.dyn_factor
    j_static = _baseline_misfit(prob, None)
    j_dynamic = _baseline_misfit(prob, factor)
    applied = j_static - j_dynamic > min_gain
    if not applied:
        prob.dyn_factor = None
    return DynamicChoice(df, applied, j_static, j_dynamic, int(prob.meas.valid.sum()), float(min_gain))
