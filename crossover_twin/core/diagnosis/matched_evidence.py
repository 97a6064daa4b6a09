"""Does the data below the detector floor identify an effect? (the broken-joint question)

The calibrator's objective (problem.py) fits the detector's processed PEAKS of each sensor under
its own line's trains. The matched readings (:mod:`crossover_twin.core.processing.matched`)
add what the detector drops: every sensor read at every passage's known axle times, with its
noise sigma, in particular the other line's sensors under a train (an Up sensor under a Down
train moves 0.01-0.05 mm, below its 0.12-0.22 mm floor). This module measures what those
readings are worth for one candidate effect at one place, without changing the objective:

    J(θ, effect) = |peak residuals + smoothness + prior|²  (problem.residuals, as diagnosis)
                 + Σ_cross ((model matched − measured matched) / σ)²   (use_matched=True)

refitted (penalised Gauss–Newton, finite-difference sensitivities) over the stiffnesses within
``span`` bearers of the place on both lines, with and without the effect; score = J0 − J1 −
BIC penalty (p ln n, n = the data terms), the same score diagnosis gives a candidate. The
model's matched readings use the nominal train (the calibrator does not know a passage's load
factor, ±4 %: far below σ on readings of 0.01-0.05 mm).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crossover_twin.core.calibration.matched_rows import matched_mask, model_matched_all
from crossover_twin.core.calibration.problem import K_MAX, K_MIN, CalibrationProblem
from crossover_twin.core.degradation import DegradationState
from crossover_twin.core.diagnosis.hidden import HiddenCase, case_campaign, case_problem
from crossover_twin.core.diagnosis.objective import penalty
from crossover_twin.core.layout import SiteLayout
from crossover_twin.core.scenario import Campaign

FloatArray = NDArray[np.float64]

__all__ = ["Evidence", "case_problem_matched", "evidence", "matched_mask", "model_matched_all"]


def case_problem_matched(
    case: HiddenCase, site: SiteLayout, n_passages: int | None = None, seed: int | None = None
) -> tuple[CalibrationProblem, Campaign]:
    """The hidden case's campaign and calibration problem as ``hidden.case_problem`` builds them
    (same crop, sensors, train, lines, event speeds, ``cross_line``), plus the matched readings
    of every sensor at every passage (``Measurements.matched``); ``n_passages`` / ``seed``
    override the case's. Returns (problem, campaign)."""
    cc = case_campaign(case, site, n_passages, seed)
    return case_problem(case, site, matched=True, cc=cc), cc.campaign


@dataclass
class Evidence:
    """One candidate's evidence (see the module docstring): J and its parts at the refitted θ
    without (``0``) and with (``1``) the effect; ``n`` data terms; ``score`` = J0 − J1 − penalty."""

    j0: float
    j1: float
    j0_matched: float
    j1_matched: float
    n: int
    penalty: float
    score: float
    n_matched: int


def _local(prob: CalibrationProblem, bearer: int, span: int) -> NDArray[np.int64]:
    """Stiffness parameters of both lines within ``span`` bearer numbers of ``bearer``."""
    return np.asarray([i for i, k in enumerate(prob.keys) if abs(k[1] - bearer) <= span], dtype=np.int64)


def evidence(
    prob: CalibrationProblem,
    theta: FloatArray,
    extra: DegradationState,
    bearer: int,
    use_matched: bool = True,
    span: int = 2,
    gn_steps: int = 3,
    n_params: int = 1,
) -> Evidence:
    """Score of adding ``extra`` (one effect, ``n_params`` parameters) near ``bearer`` from the
    calibrated ``theta``, with the local stiffnesses refitted with and without it."""
    m = prob.meas
    th0 = prob.theta_initial()
    mask = matched_mask(m) if use_matched else np.zeros(m.peak.shape, dtype=bool)
    y = np.where(mask, m.matched if m.matched is not None else np.nan, 0.0)
    sg = np.where(mask, m.matched_sigma if m.matched_sigma is not None else 1.0, 1.0)
    idx = _local(prob, bearer, span)
    lo, hi = math.log(K_MIN), math.log(K_MAX)

    def resid(th: FloatArray, ex: DegradationState | None) -> tuple[FloatArray, float]:
        ev = prob.evaluate(th, extra=ex)
        r = prob.residuals(ev.pred, th, th0)
        if not mask.any():
            return r, 0.0
        rm = ((model_matched_all(prob, ev, mask) - y) / sg)[mask]
        return np.r_[r, rm], float(rm @ rm)

    def refit(ex: DegradationState | None) -> tuple[float, float]:
        th = np.array(theta, dtype=np.float64)
        r, jm = resid(th, ex)
        for _ in range(gn_steps):
            h = 1e-3
            Jc = np.empty((r.size, idx.size))
            for c, k in enumerate(idx):
                tp = th.copy()
                tp[k] += h
                Jc[:, c] = (resid(tp, ex)[0] - r) / h
            # Levenberg-Marquardt step, kept only while J falls
            A = Jc.T @ Jc
            g = Jc.T @ r
            for mu in (1e-3, 1e-1, 1e1):
                step = -np.linalg.solve(A + mu * np.diag(np.diag(A) + 1e-12), g)
                tn = th.copy()
                tn[idx] = np.clip(th[idx] + step, lo, hi)
                rn, jmn = resid(tn, ex)
                if rn @ rn < r @ r:
                    th, r, jm = tn, rn, jmn
                    break
            else:
                break
        return float(r @ r), jm

    j0, j0m = refit(None)
    j1, j1m = refit(extra)
    n = int(np.count_nonzero(m.valid)) + int(np.count_nonzero(mask))
    pen = penalty(n, n_params)
    return Evidence(j0, j1, j0m, j1m, n, pen, j0 - j1 - pen, int(np.count_nonzero(mask)))
