"""The penalised misfit every diagnosis score compares, and the local frame of a candidate.

J = χ²(deflections) + χ²(stiffness prior of ln k) [+ χ²(heavy/light axle ratios)], with the data
σ of :meth:`~crossover_twin.core.calibration.problem.CalibrationProblem.sigma`; a score is a drop
of J less the BIC penalty p·ln n of the effect's p parameters over n data terms.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from crossover_twin.core.calibration.data import Measurements
from crossover_twin.core.calibration.prior import fixed_matrix
from crossover_twin.core.calibration.problem import (
    LAM_PRIOR,
    LAM_SMOOTH,
    CalibrationProblem,
    Evaluation,
)
from crossover_twin.core.degradation import DegradationState
from crossover_twin.core.diagnosis.settings import DEFAULT, DiagnosisSettings
from crossover_twin.core.effects import Place

FloatArray = NDArray[np.float64]


def objective(
    prob: CalibrationProblem,
    ev: Evaluation,
    theta: FloatArray,
    meas: Measurements | None = None,
    use_heavy_light: bool = False,
    hl_sigma: float = DEFAULT.hl_sigma,
) -> tuple[float, int]:
    """Penalised misfit J = χ²(deflections) + χ²(heavy/light axle ratios) + χ²(smoothness and
    prior of ln k), and the number n of data terms. σ of a deflection: the problem's data σ (the
    spread over passages/√n, the model-form floor and the gain prior); of a ratio: its spread/√n
    with ``hl_sigma``. The ratio term carries the load non-proportionality (stiffness cannot
    change it, a closing gap does); the prior term is the cost of explaining a local softness by
    stiffness alone. The ratio term is off by default: measured cess ratios exceed the model's by
    ~0.2 on a control site (the detector's per-axle peaks are not the model's), a bias far above
    its σ."""
    m = meas or prob.meas
    v = m.valid
    r = (ev.pred[v] - m.mean()[v]) / prob.sigma(m)[v]
    out = float(np.sum(r * r))
    n = int(v.sum())
    th0 = prob.theta_initial()
    reg = prob.residuals(ev.pred, theta, th0)[n:]
    out += float(np.sum(reg * reg))
    if not use_heavy_light:
        return out, n
    with np.errstate(all="ignore"):
        cnt = np.sum(np.isfinite(m.heavy_light), axis=1)
        hl = np.where(cnt > 0, np.nanmean(np.where(cnt[:, None] > 0, m.heavy_light, 0.0), axis=1), np.nan)
        sd = np.where(cnt > 1, np.nanstd(np.where(cnt[:, None] > 1, m.heavy_light, 0.0), axis=1), 0.0)
    ok = v & np.isfinite(hl) & np.isfinite(ev.heavy_light) & (cnt > 0)
    sig = np.sqrt((np.nan_to_num(sd[ok]) / np.sqrt(np.maximum(cnt[ok], 1))) ** 2 + hl_sigma**2)
    rr = (ev.heavy_light[ok] - hl[ok]) / sig
    out += float(np.sum(rr * rr))
    n += int(ok.sum())
    return out, n


def penalty(n: int, p: int) -> float:
    """BIC complexity penalty of ``p`` added parameters over ``n`` data terms."""
    return p * math.log(max(n, 2))


def residual_vector(prob: CalibrationProblem, ev: Evaluation, theta: FloatArray) -> FloatArray:
    """The penalised residual vector whose squared norm is :func:`objective` (no ratio term)."""
    return prob.residuals(ev.pred, theta, prob.theta_initial())


def penalised_system(
    prob: CalibrationProblem, ev: Evaluation, theta: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """(residuals, Jacobian in θ) of the penalised problem at ``ev``/``theta``: the data rows
    over the data σ, then the stiffness prior's rows
    (:meth:`~crossover_twin.core.calibration.problem.CalibrationProblem.prior_matrix`: the chosen
    prior, or the fixed smoothness pairs and weak prior), as the problem's residuals order them."""
    assert ev.jac is not None
    v = prob.meas.valid
    sig = prob.sigma()
    r = prob.residuals(ev.pred, theta, prob.theta_initial())
    pm = getattr(prob, "prior_matrix", None)  # a stand-in problem without one: the fixed prior
    M = pm() if pm is not None else fixed_matrix(prob.pairs, len(prob.keys), LAM_SMOOTH, LAM_PRIOR)
    Jfull = np.vstack([ev.jac[v] / sig[v][:, None], M])
    return r, Jfull


def local_params(
    prob: CalibrationProblem, place: Place, span: int = 2, both_lines: bool = False
) -> NDArray[np.int64]:
    """Indices of the stiffness parameters within ``span`` bearers of ``place``: of its line (an
    Up place, or ``both_lines``: of both lines, the bearer numbers of joined bearers coincide)."""
    out = []
    for i, (line, b, _s) in enumerate(prob.keys):
        if place.line in (None, line) or place.line == "up" or both_lines:
            if any(abs(b - pb) <= span for pb in place.bearers):
                out.append(i)
    return np.asarray(out, dtype=np.int64)


def neutral(prob: CalibrationProblem, theta: FloatArray, place: Place) -> FloatArray:
    """θ with the stiffness within one bearer of ``place`` replaced by the median of the same
    line and side 2–4 bearers away: the stiffness the baseline would have without absorbing a
    local effect there (where a candidate is screened and its local refit starts)."""
    th = theta.copy()
    for i, (line, b, side) in enumerate(prob.keys):
        if place.line not in (None, line) or not any(abs(b - pb) <= 1 for pb in place.bearers):
            continue
        ref = [
            theta[j]
            for j, (l2, b2, s2) in enumerate(prob.keys)
            if l2 == line and s2 == side and 2 <= min(abs(b2 - pb) for pb in place.bearers) <= 4
        ]
        if ref:
            th[i] = float(np.median(ref))
    return th


def lowrank_max(prob: CalibrationProblem, settings: DiagnosisSettings = DEFAULT) -> int:
    """The low-rank limit of a candidate's evaluation on this problem: ``lowrank_max_site`` on a
    whole site (more than ``local_recal_min_params`` stiffness parameters), else ``lowrank_max``."""
    n_params = len(getattr(prob, "keys", ()))  # a stand-in problem without stiffness keys: small
    return settings.lowrank_max_site if n_params > settings.local_recal_min_params else settings.lowrank_max


def with_gaps(
    state: DegradationState, free: Sequence[int], gaps: Sequence[float] | FloatArray
) -> DegradationState:
    """``state`` with its voids at the indices ``free`` given the gaps ``gaps`` [m] (in order)."""
    vs = list(state.voids)
    for i, g in zip(free, gaps, strict=True):
        vs[i] = replace(vs[i], gap=float(g))
    return replace(state, voids=tuple(vs))


def without_voids(state: DegradationState, keys: set[tuple[str, int, str]]) -> DegradationState:
    """``state`` without its voids at the (line, bearer, side) ``keys``."""
    return replace(state, voids=tuple(v for v in state.voids if (v.line, v.bearer, v.side) not in keys))
