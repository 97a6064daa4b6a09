"""Diagnosis and the add-an-effect loop.

Diagnosis ranks (effect, place, parameter) candidates by score = J(before) − J(after) −
p·ln n, J the PENALISED misfit of :func:`objective` (deflection χ² with σ from the spread over
passages and the 3 % model-form floor, plus the smoothness/prior χ² of ln k), p the effect's
parameter count, n the number of valid sensors (BIC penalty; decision C8). Candidates are
limited to the failure map's hot spots (failing sensors, sides at the stiffness bound, else
the worst residuals). Each is screened on the current factorisation (Woodbury) over its grid
at a "neutral" local stiffness (what the baseline would have without absorbing the effect),
the best are refitted (penalised Gauss–Newton on the stiffnesses within 2 bearers; the same
refit without the effect is the reference), and the leading one's parameter is profiled. Data
effects: a cess/6ft swap is scored by the misfit drop of exchanging the records; a sensor with
no usable data where the model expects > 0.2 mm is flagged dead (not fitted). The evidence
sentence names the error drop, the score per parameter, the bound, the 6ft/cess asymmetry,
the heavy/light axle ratio (load non-proportionality) and the quality flags.

Session 5 (S5-VOIDS, docs/decisions.md): a candidate within NB_SPAN bearers of an applied void
is refitted together with that void's gap (and so is its no-effect reference), and the refitted
gap replaces the applied one when the candidate is added; with ``run_loop(lookahead=True)``, when
no single effect clears the threshold, the two best neighbouring places are fitted as a pair and
scored by the weaker member's evidence given the other (the single-effect evidence of adjacent
voids is not additive); the recalibration after an addition on a whole site refits both lines.

Session 7 (S7-PASS, issue #7 "consistency across passages"): the leading candidates (and their
competitors at the same places) are re-scored with the passage-consistency term
(:mod:`~crossover_twin.core.calibration.consistency`): the χ² of each sensor's per-passage
deviations from its own mean against the model's (``Evaluation.per_passage``, one load factor per
passage), orthogonal to the mean part of J, which is unchanged; the BIC n grows by the deviation
terms. The evidence sentence says what it contributed ("consistent over N passages: ...").

:func:`run_loop` is the product: baseline calibration (bounded least squares), failure map,
diagnosis; then each ``--add`` effect, or with ``auto`` the best candidate while its score
beats the campaign's effect-free null at the stated false-alarm rate (parametric bootstrap,
:mod:`~crossover_twin.core.calibration.evidence`; ``min_score`` 10 as a floor, or alone with
the evidence off); after each addition the stiffness is recalibrated, the step recorded, and
(if more may follow) the diagnosis repeated. Each added effect's record carries the 90 %
profile-likelihood interval of its parameter and the places that explain the data almost as
well (:func:`effect_interval`, :func:`effect_places`), and the final fit the 90 % interval of
every calibrated stiffness (:func:`stiffness_intervals`; :mod:`~crossover_twin.core.calibration.
uncertainty`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import partial

import numpy as np
from numpy.typing import NDArray

from crossover_twin.core.calibration.consistency import Consistency, consistency
from crossover_twin.core.calibration.data import Measurements
from crossover_twin.core.calibration.evidence import (
    FAST_REFINE,
    EvidenceSettings,
    NullDistribution,
    null_distribution,
    settings_of,
)
from crossover_twin.core.calibration.failure import FailureMap, failure_map
from crossover_twin.core.calibration.matched_rows import MatchedRows, matched_rows
from crossover_twin.core.calibration.prior import fixed_matrix
from crossover_twin.core.calibration.problem import (
    K_MAX,
    K_MIN,
    LAM_PRIOR,
    LAM_SMOOTH,
    CalibrationProblem,
    Evaluation,
    MethodResult,
    _bounds_flags,
    bounded_lsq,
)
from crossover_twin.core.calibration.uncertainty import (
    CHI2_90,
    PLACE_MIN_WEIGHT,
    LaplaceIntervals,
    laplace_intervals,
    place_weights,
    profile_interval,
)
from crossover_twin.core.degradation import DegradationState
from crossover_twin.core.effects import Effect, Place, all_effects

FloatArray = NDArray[np.float64]

# what a candidate's model may raise when it is numerically not viable (singular, non-finite,
# a bound crossed; SolverError is a RuntimeError, numpy's LinAlgError a ValueError); a coding
# error (NameError, TypeError, ...) must not be taken for a rejected candidate
_NOT_VIABLE = (ArithmeticError, ValueError, RuntimeError)


@dataclass
class Candidate:
    effect: Effect
    place: Place
    values: tuple[float, ...]
    score: float
    err_before: float
    err_after: float
    evidence: str = ""
    theta: FloatArray | None = field(default=None, repr=False)
    linear: bool = False  # score and value from the linearised screening (not yet re-solved)
    probe: float = float("nan")  # the parameter value of the linearised screening's column
    screen_score: float = float("nan")  # the score at the neutral θ, before the local refit
    j_ref: float = float("nan")  # penalised misfit J of the reference (no candidate, same local refit)
    j_fit: float = float("nan")  # J with the candidate after its local refit: score = j_ref − j_fit − p ln n
    partner: Candidate | None = None
    """A second effect added together with this one (a pair, decision S5-VOIDS-4): ``score`` is
    then the weaker member's score given the other, both at the pair's joint refit."""
    nb_gaps: dict[int, float] = field(default_factory=dict)
    """Refitted gaps (m) of already applied neighbour voids, by index in ``Applied.state.voids``:
    taken over when this candidate is added (decision S5-VOIDS-3)."""
    matched: MatchedScore | None = None
    """Set when the candidate was re-scored with the cross-line matched readings (S6-JOINT)."""
    passages: PassageScore | None = None
    """Set when the candidate was re-scored with the passage-consistency term (S7-PASS)."""
    ref_eval: Evaluation | None = field(default=None, repr=False)
    """The model evaluation of the reference that set ``j_ref`` (the same local refit without the
    candidate, or the diagnosis's starting point when that was lower), kept and cleared as
    ``fit_eval``."""
    fit_eval: Evaluation | None = field(default=None, repr=False)
    """The model evaluation at ``theta`` of the local refit that set ``j_fit`` (with any refitted
    neighbour gaps), kept within one :func:`diagnose` call for the passage re-scoring and
    cleared before it returns (an evaluation holds the sweeps: ~10 MB on the full site)."""

    def as_dict(self) -> dict[str, object]:
        out: dict[str, object] = {
            "effect": self.effect.name,
            "line": self.place.line,
            "bearers": list(self.place.bearers) or None,
            "side": self.place.side,
            "score": round(self.score, 2),
            "evidence": self.evidence,
            "params": self.effect.params_dict(self.values)
            or ({"fault": self.place.detail} if self.effect.data_effect else None),
        }
        if self.partner is not None:
            out["together_with"] = self.partner.as_dict()
        if self.matched is not None:
            out["peak_only_score"] = (
                round(self.matched.peak_score, 2) if np.isfinite(self.matched.peak_score) else None
            )
            out["cross_line_readings"] = self.matched.n_readings
        if self.passages is not None:
            out["passage_consistency"] = {
                "chi2_ref": round(self.passages.chi2_ref, 2),
                "chi2_fit": round(self.passages.chi2_fit, 2),
                "n_terms": self.passages.n_terms,
                "n_passages": self.passages.n_passages,
                "sigma_mm": round(self.passages.sigma * 1e3, 4),
            }
        return out


@dataclass(frozen=True)
class MatchedScore:
    """A candidate's re-scoring with the cross-line matched readings (decision S6-JOINT): the
    peak-only score it had (NaN: proposed by the readings themselves), the readings' χ² near the
    place at the reference's and the candidate's local refit, how many readings were near the
    place and how many were added to the BIC data count."""

    peak_score: float
    chi2_ref: float
    chi2_fit: float
    n_near: int
    n_readings: int


@dataclass(frozen=True)
class PassageScore:
    """A candidate's re-scoring with the passage-consistency term (decision S7-PASS,
    :mod:`~crossover_twin.core.calibration.consistency`): the χ² of the per-passage deviations
    at the candidate's reference (the model its ``j_ref`` came from: the same local refit
    without the candidate, or the diagnosis's starting point) and with the candidate at its
    local refit, both with the σ of the diagnosis's starting point; ``n_terms`` the deviation
    terms added to the BIC data count, ``n_passages`` the passages (load factors fitted),
    ``sigma`` m the per-record σ, ``before`` the score without the term, ``sensor`` /
    ``sensor_drop`` the sensor whose χ² fell most and by how much (negative: rose), e.g.
    ``D047_6ft`` 2.1."""

    chi2_ref: float
    chi2_fit: float
    n_terms: int
    n_passages: int
    sigma: float
    before: float
    sensor: str
    sensor_drop: float


@dataclass
class Step:
    name: str
    effects_added: list[dict[str, object]]
    mean_abs_error_pct: float
    rms_error_mm: float
    n_full_solves: int
    wall_s: float
    n_lowrank: int = 0

    def as_dict(self) -> dict[str, object]:
        return {
            "name": self.name,
            "effects_added": self.effects_added,
            "mean_abs_error_pct": round(self.mean_abs_error_pct, 3),
            "rms_error_mm": round(self.rms_error_mm, 5),
            "n_full_solves": self.n_full_solves,
            "n_lowrank_solves": self.n_lowrank,
            "wall_s": round(self.wall_s, 2),
        }


GAP_SCALE = 1e-3  # m, natural step of a refitted neighbour gap (forward difference: a quarter)
GAP_MAX = 0.01  # m, the void effect's upper bound
NB_SPAN = 2  # bearers: an applied void this close to a candidate has its gap refitted with it
LOWRANK_MAX = 64  # changed springs beyond which diagnosis refactorises instead of Woodbury
LOWRANK_MAX_SITE = 128
"""The same on a whole site (more than LOCAL_RECAL_MIN_PARAMS stiffness parameters; decision
S6-LOOP-3): there a factorisation and its surrogate cost more than a rank-128 Woodbury step, and
the local refits of a multi-bearer candidate (adjacent_track_support's 7 bearers) and the
recalibration's both-line span each took a full solve at 64 (27 of the first full-site
diagnosis's evaluations). Measured on the bench campaign: a Woodbury evaluation of 113 changed
springs differs from the full solve by 3.2e-5 relative (peak and Jacobian), as one of 39 springs
does (1.8e-5). On a cropped site the factorisation is cheap and 128 was slower (soft adjacent
track case: 22.3 s against 13.9 s), so 64 stays there."""


def _lowrank_max(prob: CalibrationProblem) -> int:
    """Diagnosis's low-rank limit for this problem: LOWRANK_MAX_SITE on a whole site."""
    n_params = len(getattr(prob, "keys", ()))  # a stand-in problem without stiffness keys: small
    return LOWRANK_MAX_SITE if n_params > LOCAL_RECAL_MIN_PARAMS else LOWRANK_MAX


LOWRANK_MAX_JOINT = 128
"""The same for the fits that move applied voids' gaps or two candidates at once (S5-VOIDS):
their ~8-9 springs per void come on top of the local stiffness step (~50 springs), which
pushed most of them just past 64 into a full factorisation (measured: 39 against 6 full solves
in one full-site diagnosis round)."""
REFIT_STOP = 0.02
"""χ² units: a local refit stops once an accepted Gauss-Newton step lowered the penalised misfit J
by less than this (decision S6-LOOP-2), 500 times below the add threshold (10). Assumed, not
measured: the step after such a fall falls less still (every measured second step of a refit
without freed gaps fell by less than 0.25 on the bench)."""
SCREEN_WALK = True
"""Decision S6-LOOP-1: the exact re-solve of a linearly screened candidate over its 1-parameter
grid walks from the grid value nearest the linear estimate (that one and its neighbours, then
outwards while the best sits at an end of what was solved) instead of solving every grid value:
the same best value whenever the grid profile is unimodal."""
HL_SIGMA = 0.03  # absolute uncertainty floor of a heavy/light axle deflection ratio [-]
DEAD_MIN_M = 0.2e-3  # m: a sensor with no usable passage where the model expects more is dead
DEAD_SNR = 3.0  # -, ... and more than this many times the detector's noise floor (5 x noise rms)


def objective(
    prob: CalibrationProblem,
    ev: Evaluation,
    theta: FloatArray,
    meas: Measurements | None = None,
    use_heavy_light: bool = False,
) -> tuple[float, int]:
    """Penalised misfit J = χ²(deflections) + χ²(heavy/light axle ratios) + χ²(smoothness and
    prior of ln k), and the number n of data terms. σ of a deflection: spread over passages/√n
    with the MODEL_REL floor; of a ratio: its spread/√n with HL_SIGMA. The ratio term carries
    the load non-proportionality (stiffness cannot change it, a closing gap does); the prior
    term is the cost of explaining a local softness by stiffness alone. The ratio term is OFF by
    default (decision C8): measured cess ratios exceed the model's by ~0.2 on a CONTROL site
    (the per-axle peaks of the detector are not the model's), a bias far above its σ."""
    m = meas or prob.meas
    v = m.valid
    r = (ev.pred[v] - m.mean()[v]) / prob.sigma(m)[v]  # MODEL_REL floor and the gain prior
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
    sig = np.sqrt((np.nan_to_num(sd[ok]) / np.sqrt(np.maximum(cnt[ok], 1))) ** 2 + HL_SIGMA**2)
    rr = (ev.heavy_light[ok] - hl[ok]) / sig
    out += float(np.sum(rr * rr))
    n += int(ok.sum())
    return out, n


def penalty(n: int, p: int) -> float:
    """BIC complexity penalty of ``p`` added parameters over ``n`` data terms."""
    return p * math.log(max(n, 2))


@dataclass
class Applied:
    """The effects added so far: a state fragment, load fields and data edits."""

    state: DegradationState = field(default_factory=DegradationState)
    fields: list[Callable[[FloatArray], FloatArray]] = field(default_factory=list)
    records: list[dict[str, object]] = field(default_factory=list)

    def load_field(self) -> Callable[[FloatArray], FloatArray] | None:
        if not self.fields:
            return None
        fs = list(self.fields)
        if len(fs) == 1:
            return fs[0]
        if any(getattr(f, "speed_dependent", False) for f in fs):  # a weld dip among them
            from crossover_twin.core.effects.weld_dip import combine

            return combine(fs)

        def comb(x: FloatArray) -> FloatArray:
            out = np.ones_like(x)
            for f in fs:
                out = out * f(x)
            return out

        return comb


def _local_params(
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


def _penalised_system(
    prob: CalibrationProblem, ev: Evaluation, theta: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """(residuals, Jacobian in θ) of the penalised problem at ``ev``/``theta``: the data rows
    over the data σ (:meth:`CalibrationProblem.sigma`: the MODEL_REL floor and the gain prior),
    the stiffness prior's rows (:meth:`CalibrationProblem.prior_matrix`: the chosen prior, or the
    fixed smoothness pairs and weak prior), as :meth:`CalibrationProblem.residuals` orders them."""
    assert ev.jac is not None
    v = prob.meas.valid
    sig = prob.sigma()
    r = prob.residuals(ev.pred, theta, prob.theta_initial())
    pm = getattr(prob, "prior_matrix", None)  # a stand-in problem without one: the fixed prior
    M = pm() if pm is not None else fixed_matrix(prob.pairs, len(prob.keys), LAM_SMOOTH, LAM_PRIOR)
    Jfull = np.vstack([ev.jac[v] / sig[v][:, None], M])
    return r, Jfull


def _gn_local(
    prob: CalibrationProblem, ev: Evaluation, theta: FloatArray, idx: NDArray[np.int64], damp: float = 0.1
) -> FloatArray:
    """One damped Gauss–Newton step of the penalised problem (data + smoothness + prior) on the
    parameters ``idx`` (others fixed), within the stiffness bounds."""
    r, Jfull = _penalised_system(prob, ev, theta)
    J = Jfull[:, idx]
    A = J.T @ J + damp * np.eye(idx.size)
    step = -np.linalg.solve(A, J.T @ r)
    th = theta.copy()
    th[idx] = np.clip(th[idx] + np.clip(step, -1.5, 1.5), math.log(K_MIN), math.log(K_MAX))
    return th


def _gn_local_extra(
    prob: CalibrationProblem,
    ev: Evaluation,
    theta: FloatArray,
    idx: NDArray[np.int64],
    p: FloatArray,
    eval_p: Callable[[FloatArray], Evaluation],
    scale: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    damp: float = 0.1,
) -> tuple[FloatArray, FloatArray]:
    """One damped Gauss–Newton step of the penalised problem on the stiffnesses ``idx`` AND
    effect parameters ``p`` (SI, e.g. void gaps in m; their columns by a forward difference of
    ``scale``/4 through ``eval_p(p)``, which evaluates the model at θ with those values).
    ``scale`` is a parameter's natural step (gap 1 mm, load increment 0.1): it sets the damping
    and clips a step to ±scale; values stay within ``lo``..``hi``."""
    r, Jfull = _penalised_system(prob, ev, theta)
    th0 = prob.theta_initial()
    cols = [Jfull[:, idx]]
    for k in range(p.size):
        q = p.copy()
        h = 0.25 * scale[k] if p[k] + 0.25 * scale[k] <= hi[k] else -0.25 * scale[k]
        q[k] += h
        cols.append(((prob.residuals(eval_p(q).pred, theta, th0) - r) / h)[:, None])
    J = np.hstack(cols)
    sc = np.r_[np.ones(idx.size), scale]
    Jn = J * sc
    A = Jn.T @ Jn + damp * np.eye(J.shape[1])
    step = -np.linalg.solve(A, Jn.T @ r) * sc
    th = theta.copy()
    th[idx] = np.clip(th[idx] + np.clip(step[: idx.size], -1.5, 1.5), math.log(K_MIN), math.log(K_MAX))
    p_new = np.clip(p + np.clip(step[idx.size :], -scale, scale), lo, hi)
    return th, p_new


def _without_voids(state: DegradationState, keys: set[tuple[str, int, str]]) -> DegradationState:
    """``state`` without its voids at the (line, bearer, side) ``keys``."""
    return replace(state, voids=tuple(v for v in state.voids if (v.line, v.bearer, v.side) not in keys))


def _rvec(prob: CalibrationProblem, ev: Evaluation, theta: FloatArray) -> FloatArray:
    """The penalised residual vector whose squared norm is :func:`objective` (no ratio term)."""
    return prob.residuals(ev.pred, theta, prob.theta_initial())


def _candidate_eval(
    prob: CalibrationProblem,
    eff: Effect,
    place: Place,
    th: FloatArray,
    applied: Applied,
    vals: tuple[float, ...],
    screen: bool = False,
) -> Evaluation | None:
    """The candidate's evaluation at ``th``; ``screen``: a speed-dependent field (a weld dip's)
    may run each passage group at one speed node, its median speed (decision S7-WELD-SCREEN:
    the screening ranks; the refits and the re-scoring use every node)."""
    extra = applied.state.merged(eff.state(place, vals))
    lf = eff.load_field(prob.base.layout, place, vals)
    comb = Applied(extra, applied.fields + ([lf] if lf is not None else [])).load_field()
    if screen and getattr(comb, "speed_dependent", False):
        comb = replace(comb, screening=True)  # type: ignore[type-var]
    try:
        return prob.evaluate(th, extra=extra, load_field=comb, max_lowrank=_lowrank_max(prob))
    except _NOT_VIABLE:  # a candidate that makes the model singular is simply not it
        return None


def _screen_grid(
    prob: CalibrationProblem,
    eff: Effect,
    place: Place,
    th_n: FloatArray,
    applied: Applied,
    j0: float,
    n: int,
    e0: float,
    grid: list[tuple[float, ...]],
    cache: dict[bytes, tuple[FloatArray, float]],
) -> Candidate | None:
    """The best of ``grid`` at the neutral θ, each value solved exactly (on the current
    factorisation where it changes at most LOWRANK_MAX springs)."""
    best: Candidate | None = None
    for vals in grid:
        key = th_n.tobytes() + repr((eff.name, place, vals)).encode()
        if key not in cache:
            ev = _candidate_eval(prob, eff, place, th_n, applied, vals, screen=True)
            if ev is None:
                continue
            cache[key] = (_rvec(prob, ev, th_n), prob.errors(ev.pred)[0])
        r, e1 = cache[key]
        c = Candidate(eff, place, vals, j0 - float(r @ r) - penalty(n, eff.n_params), e0, e1)
        c.theta = th_n
        if best is None or c.score > best.score:
            best = c
    return best


def _screen_walk(
    prob: CalibrationProblem,
    eff: Effect,
    place: Place,
    th_n: FloatArray,
    applied: Applied,
    j0: float,
    n: int,
    e0: float,
    start: float,
    cache: dict[bytes, tuple[FloatArray, float]],
) -> Candidate | None:
    """:func:`_screen_grid` over a 1-parameter grid by a walk (decision S6-LOOP-1): the grid
    value nearest ``start`` and its neighbours, then outwards one value at a time while the best
    sits at an end of what was solved (and that end is not the grid's). The same best value as
    the whole grid when the score is unimodal over it; a value that is not viable counts as
    solved (as the grid skips it)."""
    grid = sorted(v[0] for v in eff.grid())
    k0 = int(np.argmin([abs(v - start) for v in grid]))
    lo_k, hi_k = max(k0 - 1, 0), min(k0 + 1, len(grid) - 1)
    done: dict[int, Candidate | None] = {}
    while True:
        for k in range(lo_k, hi_k + 1):
            if k not in done:
                done[k] = _screen_grid(prob, eff, place, th_n, applied, j0, n, e0, [(grid[k],)], cache)
        have = [k for k in sorted(done) if done[k] is not None]
        if not have:
            return None
        kb = max(have, key=lambda k: done[k].score)  # type: ignore[union-attr]
        if kb == have[0] and lo_k > 0:
            lo_k -= 1
        elif kb == have[-1] and hi_k < len(grid) - 1:
            hi_k += 1
        else:
            return done[kb]


def _screen_linear(
    prob: CalibrationProblem,
    eff: Effect,
    place: Place,
    th_n: FloatArray,
    applied: Applied,
    j0: float,
    n: int,
    e0: float,
    rvec: Callable[[FloatArray], FloatArray],
    cache: dict[bytes, tuple[FloatArray, float]],
) -> Candidate | None:
    """Linearised screening of a one-parameter effect: ONE sensitivity column d = r(p) − r(p0)
    (finite difference from the neutral value p0 to the probe p, the grid's middle value by
    distance from p0, on the current factorisation), the Gauss-Newton step along it,
    a* = clip(−d·r0 / d·d, 0, a_max) (a_max: the grid's farthest value), and the predicted
    misfit |r0 + a* d|². Score = J0 − min(predicted, exact at the probe) − p ln n; the value
    p0 + a*(p − p0) (or the probe when that was better)."""
    spec = eff.params[0]
    p0 = spec.origin
    by_dist = sorted(spec.grid, key=lambda v: abs(v - p0))
    probe = by_dist[len(by_dist) // 2]
    if probe == p0:
        return _screen_grid(prob, eff, place, th_n, applied, j0, n, e0, eff.grid(), cache)
    cp = _screen_grid(prob, eff, place, th_n, applied, j0, n, e0, [(probe,)], cache)
    if cp is None:
        return None
    r0 = rvec(th_n)
    rp = cache[th_n.tobytes() + repr((eff.name, place, (probe,))).encode()][0]
    d = rp - r0
    dd = float(d @ d)
    a_max = max(abs(v - p0) for v in spec.grid) / abs(probe - p0)
    a = float(np.clip(-float(d @ r0) / dd, 0.0, a_max)) if dd > 0 else 0.0
    rl = r0 + a * d
    jl = float(rl @ rl)
    jp = float(rp @ rp)
    c = cp
    c.linear, c.probe = True, probe
    if jl < jp and a > 0:
        lo, hi = min(spec.lo, spec.hi), max(spec.lo, spec.hi)
        c.values = (float(np.clip(p0 + a * (probe - p0), lo, hi)),)
        c.score = j0 - jl - penalty(n, eff.n_params)
    return c


def _evidence(c: Candidate, fmap: FailureMap, n: int) -> str:
    rows = [r for r in fmap.rows if r.bearer in c.place.bearers and (c.place.line in (None, r.line))]
    parts = [
        f"{c.effect.describe(c.place, c.values)}: mean |error| {c.err_before:.1f}% -> {c.err_after:.1f}%, "
        f"score {c.score:.1f} (penalised misfit drop) for {c.effect.n_params} parameter(s) over {n} sensors"
    ]
    if len(c.place.bearers) > 1 and c.place.line is not None and fmap.stiffness:
        # a block effect: what the baseline's stiffness map made of the zone (a ramp for a step)
        km = fmap.stiffness_of(c.place.line)
        inside = [k for (b, _s), k in km.items() if b in c.place.bearers]
        lo_b, hi_b = min(c.place.bearers), max(c.place.bearers)
        outside = [
            k
            for (b, _s), k in km.items()
            if b not in c.place.bearers and min(abs(b - lo_b), abs(b - hi_b)) <= 4
        ]
        if inside and outside:
            parts.append(
                f"calibrated {c.place.line} bed {min(inside) / 1e6:.0f}-{max(inside) / 1e6:.0f} kN/mm over "
                f"{lo_b}-{hi_b} against {float(np.median(outside)) / 1e6:.0f} kN/mm around it: the stiffness "
                "map's smooth ramp for what the effect describes as a step"
            )
    hl_bias: dict[tuple[str, str], float] = {}
    for key in {(r.line, r.side) for r in fmap.rows}:
        q = [
            r.heavy_light_meas / r.heavy_light_model
            for r in fmap.rows
            if (r.line, r.side) == key
            and r.valid
            and np.isfinite(r.heavy_light_meas)
            and np.isfinite(r.heavy_light_model)
            and r.heavy_light_model > 0
        ]
        if len(q) >= 3:
            hl_bias[key] = float(np.median(q))
    for r in rows:
        if c.place.side not in (None, r.side):
            continue
        bits = []
        if r.at_lower:
            bits.append("stiffness at the 5 kN/mm bound")
        if np.isfinite(r.heavy_light_meas) and np.isfinite(r.heavy_light_model) and r.heavy_light_model > 0:
            # against the line and side's own median measured/model ratio: the detector's per-axle
            # peaks are biased against the model's by ~0.2-0.3 on a sound site (decision C8), a
            # bias common to the sensors of a side that says nothing about a gap
            d = r.heavy_light_meas / r.heavy_light_model / hl_bias.get((r.line, r.side), 1.0) - 1.0
            if abs(d) > 0.08:
                bits.append(
                    f"heavy/light axle ratio {r.heavy_light_meas:.2f} measured vs {r.heavy_light_model:.2f}"
                    f" model, {d * 100:+.0f} % against the {r.line} {r.side} sensors' median"
                    f" ({'non-proportional to load: a gap closes first' if d < 0 else 'stiffening'})"
                )
        if np.isfinite(r.asym_meas) and np.isfinite(r.asym_model) and abs(r.asym_meas - r.asym_model) > 0.15:
            bits.append(f"6ft/cess {r.asym_meas:.2f} measured vs {r.asym_model:.2f} model")
        if r.flags:
            bits.append("flags " + ",".join(r.flags))
        if bits:
            parts.append(f"{r.sensor_id}: " + "; ".join(bits))
    return ". ".join(parts)


def _neutral(prob: CalibrationProblem, theta: FloatArray, place: Place) -> FloatArray:
    """θ with the stiffness within one bearer of ``place`` replaced by the median of the same
    line and side 2–4 bearers away: the stiffness the baseline would have WITHOUT absorbing a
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


def _dead_sensors(prob: CalibrationProblem, ev: Evaluation) -> list[tuple[int, str]]:
    """Sensors with no usable passage although the model expects a clear signal there: more
    than DEAD_MIN_M and more than DEAD_SNR × the detector's noise floor (5 × the noise rms of
    the sensor's quiet lead-in, or of the site's median sensor when it was never detected). A
    sensor whose expected movement is below that would not be seen by a working logger either
    (e.g. Up bearers under a Down train) and is not called dead."""
    m = prob.meas
    ex = set(m.excluded)
    floor = m.noise_floor()
    out = []
    for i, s in enumerate(m.sensors):
        if s.sensor_id in ex or m.n_usable[i] > 0:
            continue
        need = max(DEAD_MIN_M, DEAD_SNR * float(floor[i]))
        if np.isfinite(ev.pred[i]) and ev.pred[i] > need:
            fl = ",".join(m.flags[i]) or "none"
            out.append(
                (
                    i,
                    f"no usable passage (flags {fl}) where the model expects {ev.pred[i] * 1e3:.2f} mm"
                    + (
                        f", {ev.pred[i] / float(floor[i]):.0f}x the detector noise floor "
                        f"{float(floor[i]) * 1e3:.3f} mm"
                        if floor[i] > 0
                        else " (noise floor unknown)"
                    ),
                )
            )
    return out


PAIR_LOG: list[tuple[str, str, float, list[float]]] = []  # (a, b, J, free gaps) of the last pair search
PAIR_SPAN = 4  # bearers: two candidate places this close may interact (tried as a pair)


def _descend(
    prob: CalibrationProblem,
    ev_at: Callable[..., Evaluation],
    th: FloatArray,
    p: FloatArray,
    idx: NDArray[np.int64],
    scale: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    steps: int,
) -> tuple[float, FloatArray, FloatArray, Evaluation]:
    """Up to ``steps`` damped Gauss–Newton steps (:func:`_gn_local_extra`) on the stiffnesses
    ``idx`` and the effect parameters ``p``, each kept only while the penalised misfit falls.
    ``ev_at(θ, p, jac=False)`` evaluates the model. Returns (J, θ, p, evaluation) at the last
    accepted point."""
    ev = ev_at(th, p, True)
    j_cur = objective(prob, ev, th)[0]
    for k in range(steps):
        at_th: Callable[[FloatArray], Evaluation] = partial(ev_at, th)
        th_new, p_new = _gn_local_extra(prob, ev, th, idx, p, at_th, scale, lo, hi)
        ev_new = ev_at(th_new, p_new)
        j_new = objective(prob, ev_new, th_new)[0]
        if not j_new < j_cur:
            break
        tiny = j_cur - j_new < REFIT_STOP  # converged: the next step would fall less still
        if k < steps - 1 and not tiny:  # sensitivities only where another step follows (same point: cached)
            ev_new = ev_at(th_new, p_new, True)
        th, p, ev, j_cur = th_new, p_new, ev_new, j_new
        if tiny:
            break
    return j_cur, th, p, ev


def _joint_refit(
    prob: CalibrationProblem,
    applied: Applied,
    members: list[Candidate],
    values: list[float],
    free: tuple[int, ...],
    idx: NDArray[np.int64],
    start: FloatArray,
    steps: int,
) -> tuple[float, FloatArray, Evaluation, list[float], list[float]]:
    """Penalised Gauss-Newton on the stiffnesses ``idx``, the one continuous parameter of each
    of ``members`` (starting at ``values``) and the gaps of the applied voids ``free`` (indices
    into ``applied.state.voids``), ``steps`` steps kept while J falls. Returns J, θ, the
    evaluation, the members' values and the free gaps."""
    lay = prob.base.layout
    nf = len(free)
    p = np.array([applied.state.voids[i].gap for i in free] + list(values), dtype=np.float64)
    scale = np.array(
        [GAP_SCALE] * nf + [(m.effect.params[0].hi - m.effect.params[0].lo) / 10.0 for m in members]
    )
    lo = np.array([0.0] * nf + [m.effect.params[0].lo for m in members])
    hi = np.array([GAP_MAX] * nf + [m.effect.params[0].hi for m in members])

    def ev_at(th: FloatArray, q: FloatArray, jac: bool = False) -> Evaluation:
        vs = list(applied.state.voids)
        for k, i in enumerate(free):
            vs[i] = replace(vs[i], gap=float(q[k]))
        st = replace(applied.state, voids=tuple(vs))
        fields = list(applied.fields)
        for k, m in enumerate(members):
            val = (float(q[nf + k]),)
            st = st.merged(m.effect.state(m.place, val))
            lf = m.effect.load_field(lay, m.place, val)
            if lf is not None:
                fields.append(lf)
        comb = Applied(st, fields).load_field()
        return prob.evaluate(th, jac=jac, extra=st, load_field=comb, max_lowrank=LOWRANK_MAX_JOINT)

    saved = prob.state
    prob.state = _without_voids(
        saved,
        {
            (applied.state.voids[i].line, applied.state.voids[i].bearer, applied.state.voids[i].side)
            for i in free
        },
    )
    try:
        j_cur, th, p, ev = _descend(prob, ev_at, start.copy(), p, idx, scale, lo, hi, steps)
    finally:
        prob.state = saved
    return j_cur, th, ev, [float(x) for x in p[nf:]], [float(x) for x in p[:nf]]


def _pair_candidate(
    prob: CalibrationProblem,
    theta: FloatArray,
    applied: Applied,
    refined: list[Candidate],
    j0: float,
    n: int,
    steps: int,
) -> Candidate | None:
    """Two interacting effects added together (decision S5-VOIDS-4). The single-effect scores
    of neighbouring effects are not additive: each one alone is partly absorbed by the
    stiffness map and by the other's unexplained residual. The two best candidate places
    (refined singles, at most PAIR_SPAN bearers apart, up to two effect types each) are fitted
    jointly (:func:`_joint_refit`; applied voids next to them have their gaps refitted too) and
    the best pair is scored as its WEAKER member's evidence given the other:
    min over members of J(other alone, same refit) − J(pair) − p ln n. So a pair is only
    added when each of its effects, with the other present, clears the same threshold as a
    single effect."""
    PAIR_LOG.clear()  # the last search only (a long-running calibrator node must not accumulate)
    places: dict[tuple[str, tuple[int, ...], str | None], list[Candidate]] = {}
    for c in refined:
        if c.effect.n_params != 1 or not c.effect.params[0].continuous or c.place.line is None:
            continue
        key = (c.place.line, c.place.bearers, c.place.side)
        if len(places.setdefault(key, [])) < 2:
            places[key].append(c)
    keys = list(places)[:2]
    if len(keys) < 2:
        return None
    (la, ba, _), (lb, bb, _) = keys
    if la != lb or min(abs(x - y) for x in ba for y in bb) > PAIR_SPAN:
        return None
    union = Place(la, tuple(sorted(set(ba) | set(bb))), None)
    idx = _local_params(prob, union)
    if idx.size == 0:
        return None
    free = tuple(
        i
        for i, v in enumerate(applied.state.voids)
        if v.line == la and any(abs(v.bearer - b) <= NB_SPAN for b in union.bearers)
    )
    start = _neutral(prob, _neutral(prob, theta, places[keys[0]][0].place), places[keys[1]][0].place)
    Fit = tuple[float, FloatArray, Evaluation, list[float], list[float]]
    best: tuple[float, Candidate, Candidate, Fit] | None = None
    for a in places[keys[0]]:
        for b in places[keys[1]]:
            try:
                r = _joint_refit(prob, applied, [a, b], [a.values[0], b.values[0]], free, idx, start, steps)
            except _NOT_VIABLE:
                continue
            PAIR_LOG.append(
                (a.effect.describe(a.place, (r[3][0],)), b.effect.describe(b.place, (r[3][1],)), r[0], r[4])
            )
            if best is None or r[0] < best[0]:
                best = (r[0], a, b, r)
    if best is None:
        return None
    jp, a, b, (_, thp, evp, vals, gaps) = best
    try:
        # each member alone, the other removed, from the pair's fit (same refit, same freedom)
        ja = _joint_refit(prob, applied, [a], [vals[0]], free, idx, thp, steps)[0]
        jb = _joint_refit(prob, applied, [b], [vals[1]], free, idx, thp, steps)[0]
        jr = _joint_refit(prob, applied, [], [], free, idx, theta, steps)[0]
    except _NOT_VIABLE:
        return None
    pen = penalty(n, 1)
    cond_a, cond_b = jb - jp - pen, ja - jp - pen  # a given b, b given a
    partner = Candidate(b.effect, b.place, (vals[1],), cond_b, a.err_before, prob.errors(evp.pred)[0])
    c = Candidate(a.effect, a.place, (vals[0],), min(cond_a, cond_b), a.err_before, prob.errors(evp.pred)[0])
    c.partner, c.theta = partner, thp
    c.j_ref, c.j_fit = min(j0, jr), jp
    c.nb_gaps = {i: g for i, g in zip(free, gaps, strict=True)}
    desc_nb = ", ".join(
        f"{applied.state.voids[i].bearer} {applied.state.voids[i].gap * 1e3:.1f} -> {g * 1e3:.1f} mm"
        for i, g in c.nb_gaps.items()
    )
    c.evidence = (
        f"{a.effect.describe(a.place, (vals[0],))} together with {b.effect.describe(b.place, (vals[1],))}: "
        f"penalised misfit {min(j0, jr):.1f} -> {jp:.1f} for 2 parameters (pair score "
        f"{min(j0, jr) - jp - 2 * pen:.1f}); each given the other: {cond_a:.1f} and {cond_b:.1f} "
        f"(alone {a.score:.1f} and {b.score:.1f}: not additive, the stiffness map absorbs one alone)"
        + (f"; applied neighbour voids refitted: {desc_nb}" if desc_nb else "")
        + f"; mean |error| {a.err_before:.2f}% -> {c.err_after:.2f}%"
    )
    return c


MATCHED_RESCORE = 3
"""Leading physical candidates (by their peak-only score) re-scored with the cross-line matched
readings (decision S6-JOINT)."""
MATCHED_JOINTS = 2
"""Joints the matched readings point at (best screening drop) proposed as connection candidates,
each with a void at the same bearer's Down 6ft end as its competitor."""
MATCHED_SPAN = 2
"""Bearers: the matched re-scoring refits the stiffnesses of BOTH lines within this span (a
joint couples the Down and Up parts of the bearer)."""
MATCHED_NEAR = 4
"""Bearers: the readings of sensors this close to the place are the ones whose χ² is compared
(the refit moves the stiffness within MATCHED_SPAN; beyond MATCHED_SPAN + 2 the readings do not
change; the BIC data count takes ALL readings)."""
MATCHED_SCREEN_NEAR = 0
"""Bearers: the readings compared when the joints are screened: the bearer's own four sensors
(the broken collar's largest cross-line terms, D047 cess and 6ft under Up trains, U047 under
Down trains, decision S5-JOINT-5; the neighbours' ±0.006 mm follow in the re-scoring)."""

Refit = Callable[..., tuple[float, FloatArray, Evaluation]]


def _matched_rescore(
    prob: CalibrationProblem,
    theta: FloatArray,
    applied: Applied,
    effects: dict[str, Effect],
    trials: list[Candidate],
    rows: MatchedRows,
    ev0: Evaluation,
    j0: float,
    n: int,
    e0: float,
    refit: Refit,
    nb_voids: Callable[[Place], tuple[int, ...]],
    gaps_of_last: Callable[[], list[float]],
    n_rescore: int,
    n_joints: int,
) -> tuple[Candidate, float] | None:
    """Re-score candidates with the cross-line matched readings as extra data rows (S6-JOINT).

    The readings are 0.01-0.05 mm against σ 0.011-0.019 mm per passage and one model reading
    costs ~2.3 ms, so they are not in the stiffness objective: each re-scored candidate and its
    no-effect reference get the diagnosis's local refit (``refit``: penalised Gauss-Newton on
    the PEAK rows, here on both lines' stiffnesses within MATCHED_SPAN bearers) and then the
    readings' χ² near the place (MATCHED_NEAR) at each refitted θ:

        score = (J_ref + χ²_ref) − (J_fit + χ²_fit) − p ln(n + n_readings)

    (the readings barely move the stiffness: it is set by the 0.4-1.1 mm peaks). Re-scored:
    the leading ``n_rescore`` physical candidates; connections at the ``n_joints`` joints with
    the largest screening drop of J + χ² near the joint (each grid value at the neutral θ, no
    refit: a broken collar's own-line signature is absorbed by the baseline's stiffness map, so
    the failure map offers no place for it, S4-CALIBID-2), and at each of those joints the
    competitor at the same place, a void under its Down 6ft end (the own-line signature a
    void also gives; the local stiffness softening is the reference itself). Candidates are
    updated in place or appended to ``trials``. Returns the peak-only leader and its score."""
    lay = prob.base.layout
    phys = [t for t in trials if not t.effect.data_effect]
    peak_lead = (phys[0], phys[0].score) if phys else None
    n_all = n + rows.n
    todo: list[Candidate] = [t for t in phys if np.isfinite(t.j_fit)][:n_rescore]
    have = {
        (t.effect.name, t.place.line, t.place.bearers, t.place.side): t for t in phys if t.partner is None
    }

    def take(c: Candidate) -> None:
        """Re-score ``c``, or the peak-scored trial at the same effect and place if there is one."""
        old = have.get((c.effect.name, c.place.line, c.place.bearers, c.place.side))
        if old is None:
            trials.append(c)
            have[(c.effect.name, c.place.line, c.place.bearers, c.place.side)] = c
            old = c
        if not any(t is old for t in todo):
            todo.append(old)

    def screen(
        eff: Effect, place: Place, mk: NDArray[np.bool_], grid: list[tuple[float, ...]] | None = None
    ) -> Candidate | None:
        """The best value of ``grid`` (default the effect's) at ``place`` by J + χ² (readings
        ``mk``) at the neutral θ, no refit; score = that drop against no effect at the same θ
        − penalty."""
        th_n = _neutral(prob, theta, place)
        ev_n = prob.evaluate(
            th_n, extra=applied.state, load_field=applied.load_field(), max_lowrank=_lowrank_max(prob)
        )
        r_n = _rvec(prob, ev_n, th_n)
        base = float(r_n @ r_n) + rows.chi2(prob, ev_n, mk)
        best: Candidate | None = None
        for vals in eff.grid() if grid is None else grid:
            ev = _candidate_eval(prob, eff, place, th_n, applied, vals)
            if ev is None:
                continue
            r = _rvec(prob, ev, th_n)
            drop = base - float(r @ r) - rows.chi2(prob, ev, mk)
            c = Candidate(eff, place, vals, drop - penalty(n_all, eff.n_params), e0, prob.errors(ev.pred)[0])
            c.theta = th_n
            if best is None or c.score > best.score:
                best = c
        return best

    conn, void = effects.get("connection"), effects.get("void")
    if conn is not None and n_joints > 0:
        # every joint at the grid's farthest value from an intact collar (broken), then the best
        # few over the whole grid (one model reading costs ~2.3 ms: 4 sensors x the other line's
        # passages per evaluation here)
        spec = conn.params[0]
        far: list[tuple[float, ...]] = [(max(spec.grid, key=lambda v: abs(v - spec.origin)),)]
        props = []
        for b in lay.joints():
            mk = rows.near((b,), MATCHED_SCREEN_NEAR)
            if not mk.any():
                continue
            c = screen(conn, Place("down", (b,), None), mk, far)
            if c is not None:
                props.append(c)
        props.sort(key=lambda c: -c.score)
        for c0 in props[:n_joints]:
            c = screen(conn, c0.place, rows.near(c0.place.bearers, MATCHED_SCREEN_NEAR)) or c0
            c.screen_score = c.score
            take(c)
            vp = Place("down", c.place.bearers, "6ft")
            if void is None or ("void", "down", vp.bearers, "6ft") in have:
                if void is not None:
                    take(have[("void", "down", vp.bearers, "6ft")])
                continue
            try:
                prob.meas.index("down", vp.bearers[0], "6ft")
            except KeyError:
                continue
            vc = screen(void, vp, rows.near(vp.bearers, MATCHED_SCREEN_NEAR))
            if vc is not None:
                vc.screen_score = vc.score
                take(vc)
    ref_cache: dict[bytes, tuple[float, float, Evaluation]] = {}
    for c in todo:
        place = c.place
        idx = _local_params(prob, place, span=MATCHED_SPAN, both_lines=True)
        if idx.size == 0:
            continue
        mk = rows.near(place.bearers, MATCHED_NEAR)
        free = nb_voids(place)
        extra = applied.state.merged(c.effect.state(place, c.values))
        lf = c.effect.load_field(lay, place, c.values)
        comb = Applied(extra, applied.fields + ([lf] if lf is not None else [])).load_field()
        try:
            key = idx.tobytes() + repr(free).encode() + mk.tobytes()
            if key not in ref_cache:
                jr, _, evr = refit(applied.state, applied.load_field(), idx, theta, free)
                cands = [(jr, rows.chi2(prob, evr, mk), evr), (j0, rows.chi2(prob, ev0, mk), ev0)]
                ref_cache[key] = min(cands, key=lambda t: t[0] + t[1])
            jr, xr, ev_r = ref_cache[key]
            jf, thf, evf = refit(extra, comb, idx, c.theta if c.theta is not None else theta, free)
            gaps = gaps_of_last()
            xf = rows.chi2(prob, evf, mk)
        except _NOT_VIABLE:
            continue
        peak = c.score if c in phys and np.isfinite(c.j_fit) else math.nan
        c.matched = MatchedScore(peak, xr, xf, int(np.count_nonzero(mk)), rows.n)
        c.score = (jr + xr) - (jf + xf) - penalty(n_all, c.effect.n_params)
        c.j_ref, c.j_fit = jr + xr, jf + xf
        c.err_after, c.theta, c.linear, c.fit_eval = prob.errors(evf.pred)[0], thf, False, evf
        c.ref_eval = ev_r
        if free:
            c.nb_gaps = {free[k]: g for k, g in enumerate(gaps)}
    return peak_lead


def _matched_words(c: Candidate, n: int) -> str:
    """What the cross-line matched readings said about one re-scored candidate."""
    m = c.matched
    assert m is not None
    peak = (
        f"peaks alone score {m.peak_score:.1f}"
        if np.isfinite(m.peak_score)
        else "no place from the peaks (proposed by the readings)"
    )
    return (
        f"cross-line matched readings (the other line's trains, below the detector floor): "
        f"chi2 of the {m.n_near} near the place {m.chi2_ref:.1f} -> {m.chi2_fit:.1f} "
        f"({m.chi2_ref - m.chi2_fit:+.1f}); {peak}, with the readings {c.score:.1f} "
        f"(penalty over {n} + {m.n_readings} data)"
    )


def _decided_words(lead: Candidate, peak_lead: tuple[Candidate, float] | None, decide_at: float) -> str:
    """What the cross-line matched readings did to the leading candidate."""
    m = lead.matched
    assert m is not None
    if peak_lead is None:
        before = "the peaks alone gave no candidate"
    elif peak_lead[0] is not lead:
        before = (
            f"the peaks' leader was {peak_lead[0].effect.describe(peak_lead[0].place, peak_lead[0].values)}"
            f" ({peak_lead[1]:.1f})"
        )
    else:
        before = f"{m.peak_score:.1f} from the peaks alone"
    if lead.score <= decide_at:
        return f"the cross-line readings lead here but not above {decide_at:g} ({lead.score:.1f}; {before})"
    if peak_lead is None or peak_lead[0] is not lead or not m.peak_score > decide_at:
        return f"the cross-line readings decided it: {before}"
    return f"the cross-line readings agree with the peaks ({before})"


PASS_RESCORE = 3
"""Leading physical candidates (after the peak and matched-reading scores) re-scored with the
passage-consistency term (decision S7-PASS), plus every refitted candidate at one of their places
(a void and a weld dip at the same bearer are ranked by the same evidence)."""
PASS_LOAD_STEP = 0.05
"""Relative load step [-] of the second evaluation that gives the model's load elasticity
d ln p / d ln(load) per sensor (every axle load × 1.05, the campaigns' passenger load varies
±4 %): 1 on a linear support, 0.81 at a voided end whose gap closes under the train (measured,
void 2.5 mm at Down 47 6ft on the crop)."""
PASSAGES = True
"""Default of ``diagnose(passages=)`` / ``run_loop(passages=)`` (decision S7-PASS). Measured
with the current (speed-independent) weld dip: the 7 hidden cases name the same effects with
it as without; of 8 void/weld-dip comparisons at one place (crops at 4 and 10 passages, the
full-site bench) it moved 7 towards the truth by 1.2-5.5 and one away (void case at 10 passages:
by 3.6, the weld dip still named); no extra model solve (the refits' own evaluations are
re-used; full-site bench 34 full solves with and without it)."""
PASS_ELASTICITY = False
"""Default of ``diagnose(passage_elasticity=)``: the model's load elasticity in the term. Off:
the model gets it right (0.807 against the truth's 0.810 at the voided end, validation case),
but against the per-record σ (0.027-0.041 mm) a 0.19 elasticity under ±4 % loads is worth
≤ 1.6 in χ² at the voided end over 10 passages (0.06-0.09 at its neighbours), and it costs one
more evaluation per re-scored candidate (full-site bench: 37 full solves against 34, CPU
59.2 s against 48.5 s; it changed no name and no ranking there)."""


class _FreshField:
    """A load field that is a NEW object (so the problem's evaluation store, which compares load
    fields by identity, never mixes the scaled-load evaluation with a nominal one) and applies
    ``f`` as it would (factor 1 where ``f`` is None; ``rail_side`` kept)."""

    def __init__(self, f: Callable[[FloatArray], FloatArray] | None) -> None:
        self.f = f
        self.rail_side = getattr(f, "rail_side", None)

    def __call__(self, x: FloatArray) -> FloatArray:
        return np.ones_like(x) if self.f is None else np.asarray(self.f(x), dtype=np.float64)


def _elasticity(
    prob: CalibrationProblem,
    ev: Evaluation,
    theta: FloatArray,
    extra: DegradationState,
    comb: Callable[[FloatArray], FloatArray] | None,
    step: float = PASS_LOAD_STEP,
    max_lowrank: int | None = None,
) -> FloatArray:
    """(n_sensor,) -, the model's load elasticity of each sensor's processed peak at ``theta``
    with ``extra``/``comb``: ln(p(1 + step)/p(1))/ln(1 + step), every axle load of every train
    scaled (one more evaluation, low-rank where the nominal one was); NaN where not defined."""
    saved = prob.trains
    prob.trains = {k: t.scaled(1.0 + step) for k, t in saved.items()}
    try:
        ev2 = prob.evaluate(
            theta,
            extra=extra,
            load_field=_FreshField(comb),
            max_lowrank=_lowrank_max(prob) if max_lowrank is None else max_lowrank,
        )
    finally:
        prob.trains = saved
    with np.errstate(all="ignore"):
        el = np.log(ev2.pred / ev.pred) / math.log(1.0 + step)
    return np.asarray(np.where(np.isfinite(el), el, np.nan), dtype=np.float64)


def _passage_rescore(
    prob: CalibrationProblem,
    theta: FloatArray,
    applied: Applied,
    trials: list[Candidate],
    ev0: Evaluation,
    n: int,
    n_rescore: int,
    elasticity: bool,
) -> Consistency | None:
    """Re-score the leading physical candidates with the passage-consistency term (S7-PASS):

        score += (X_ref − X_fit) − [p ln(n' + n_terms) − p ln n']

    X the χ² of :func:`~crossover_twin.core.calibration.consistency.consistency` (per-passage
    deviations from each sensor's mean, a load factor per passage, the model's load elasticity
    with ``elasticity``) at the candidate's reference (``Candidate.ref_eval``: the model its
    ``j_ref`` came from; the effects applied so far at ``theta`` where none is kept, which also
    sets σ for every candidate) and at the candidate's local refit; n' the data count of its
    score so far (n, plus the matched readings when it was re-scored with them). The mean part
    of J is unchanged. Returns the reference's term (None when the campaign has no deviation terms)."""
    lay = prob.base.layout
    lf0 = applied.load_field()
    el0 = _elasticity(prob, ev0, theta, applied.state, lf0) if elasticity else None
    ref = consistency(prob.meas, ev0.per_passage, el0)
    if ref.n_terms == 0:
        return None
    phys = [t for t in trials if not t.effect.data_effect and t.partner is None]
    done = [t for t in phys if np.isfinite(t.j_fit) and t.theta is not None]
    todo = done[:n_rescore]
    for t in done[n_rescore:]:
        # a competitor at a place of the leading ones (the same line and bearer)
        if any(
            t.place.line == c.place.line and set(t.place.bearers) & set(c.place.bearers)
            for c in todo[:n_rescore]
        ):
            todo.append(t)
    sid = [s.sensor_id for s in prob.meas.sensors]
    for c in todo:
        assert c.theta is not None
        extra = applied.state.merged(c.effect.state(c.place, c.values))
        lf = c.effect.load_field(lay, c.place, c.values)
        comb = Applied(extra, applied.fields + ([lf] if lf is not None else [])).load_field()
        saved = prob.state
        if c.nb_gaps:
            # the refit's model: the neighbour voids at their refitted gaps (out of the problem's
            # own state meanwhile: coinciding voids take the larger gap)
            vs = list(extra.voids)
            keys = set()
            for i, g in c.nb_gaps.items():
                v = applied.state.voids[i]
                keys.add((v.line, v.bearer, v.side))
                vs = [replace(w, gap=float(g)) if w == v else w for w in vs]
            extra = replace(extra, voids=tuple(vs))
            prob.state = _without_voids(saved, keys)
        try:
            ev = c.fit_eval
            if ev is None:
                ev = prob.evaluate(c.theta, extra=extra, load_field=comb, max_lowrank=LOWRANK_MAX_JOINT)
            el = (
                _elasticity(prob, ev, c.theta, extra, comb, max_lowrank=LOWRANK_MAX_JOINT)
                if elasticity
                else None
            )
        except _NOT_VIABLE:
            continue
        finally:
            prob.state = saved
        fit = consistency(prob.meas, ev.per_passage, el, sigma=ref.sigma, mask=ref.mask)
        own = ref
        if c.ref_eval is not None and c.ref_eval is not ev0:
            # the reference of THIS score: the same local refit without the candidate (its
            # stiffness change moves the chain's per-passage pattern too); σ stays the diagnosis's
            el_r = el0
            if elasticity:
                try:
                    el_r = _elasticity(prob, c.ref_eval, c.ref_eval.theta, applied.state, lf0)
                except _NOT_VIABLE:
                    pass
            own = consistency(prob.meas, c.ref_eval.per_passage, el_r, sigma=ref.sigma, mask=ref.mask)
        n_prev = n + (c.matched.n_readings if c.matched is not None else 0)
        p = c.effect.n_params
        before = c.score
        drop = own.per_sensor - fit.per_sensor
        k = int(np.argmax(np.abs(drop)))
        c.passages = PassageScore(
            own.chi2, fit.chi2, ref.n_terms, ref.n_load, ref.sigma, before, sid[k], float(drop[k])
        )
        c.score = before + (own.chi2 - fit.chi2) - (penalty(n_prev + ref.n_terms, p) - penalty(n_prev, p))
        c.j_ref, c.j_fit = c.j_ref + own.chi2, c.j_fit + fit.chi2
    return ref


def _passage_words(c: Candidate) -> str:
    """What the passage-consistency term said about one re-scored candidate."""
    ps = c.passages
    assert ps is not None
    d = ps.chi2_ref - ps.chi2_fit
    return (
        f"consistent over {ps.n_passages} passages: chi2 of the {ps.n_terms} per-passage deviations "
        f"(one load factor per passage, sigma {ps.sigma * 1e3:.3f} mm) {ps.chi2_ref:.1f} -> "
        f"{ps.chi2_fit:.1f} ({d:+.1f}; most at {ps.sensor}, {ps.sensor_drop:+.1f}); score "
        f"{ps.before:.1f} without, {c.score:.1f} with it"
    )


REFINE = 4
"""Default of ``diagnose(refine=)``: the leading physical candidates re-solved over their grid and
refitted."""


def diagnose(
    prob: CalibrationProblem,
    theta: FloatArray,
    fmap: FailureMap,
    applied: Applied,
    effects: dict[str, Effect] | None = None,
    refine: int = REFINE,
    max_places: int = 3,
    gn_steps: int = 2,
    screening: str = "linear",
    profile: str = "walk",
    n_profile: int = 1,
    free_neighbours: bool = True,
    pairs: bool = True,
    pair_below: float | None = 10.0,
    matched: bool = True,
    matched_rescore: int = MATCHED_RESCORE,
    matched_joints: int = MATCHED_JOINTS,
    decide_at: float = 10.0,
    passages: bool = PASSAGES,
    passage_rescore: int = PASS_RESCORE,
    passage_elasticity: bool = PASS_ELASTICITY,
) -> list[Candidate]:
    """Ranked candidates (best first) at the calibrated θ with the effects already applied.

    Score = J(no effect, local stiffness refit) − J(effect, its best grid value, local
    stiffness refit) − p·ln n (:func:`objective`; p the effect's parameter count). The local
    refit (``gn_steps`` penalised Gauss–Newton steps on the stiffnesses within 2 bearers) is
    given to both sides, so only what stiffness cannot explain counts. Data effects: a swap is
    scored by the misfit drop when the two records are exchanged (− ln n); a sensor without
    usable data where the model expects a clear signal is reported as dead (flagged, not
    fitted), with score = number of passages.

    ``matched`` (decision S6-JOINT): when the measurements carry usable cross-line matched
    readings (:func:`~crossover_twin.core.calibration.matched_rows.matched_rows`), the leading
    ``matched_rescore`` physical candidates, connections at the ``matched_joints`` joints the
    readings point at and a void at each such joint's Down 6ft end are re-scored with those
    readings as extra data rows (:func:`_matched_rescore`).

    ``passages`` (decision S7-PASS): the leading ``passage_rescore`` physical candidates (and
    their competitors at the same places) are re-scored with the passage-consistency term
    (:func:`_passage_rescore`; ``passage_elasticity``: with the model's load elasticity from a
    second evaluation at 1.05 × the axle loads)."""
    effects = effects or all_effects()
    lay = prob.base.layout
    lf0 = applied.load_field()
    ev0 = prob.evaluate(theta, extra=applied.state, load_field=lf0)
    j0, n = objective(prob, ev0, theta)
    e0 = prob.errors(ev0.pred)[0]
    trials: list[Candidate] = []
    cache: dict[bytes, tuple[FloatArray, float]] = {}  # (θ, candidate state) -> (residuals, error %)

    def rvec(th: FloatArray) -> FloatArray:
        """Penalised residuals at θ with the effects applied so far (no candidate)."""
        key = th.tobytes()
        if key not in cache:
            ev = prob.evaluate(th, extra=applied.state, load_field=lf0, max_lowrank=_lowrank_max(prob))
            cache[key] = (_rvec(prob, ev, th), prob.errors(ev.pred)[0])
        return cache[key][0]

    for eff in effects.values():
        if not eff.screened:
            continue
        if eff.data_effect:
            for place in eff.places(lay, fmap)[:8]:
                if place.detail == "exclude" and place.bearers and place.side is not None:
                    i = prob.meas.index(str(place.line), place.bearers[0], place.side)
                    if not prob.meas.valid[i]:
                        continue  # not fitted already (no usable data, or noise-limited)
                    flagged = bool(set(prob.meas.flags[i]) & _EXCLUDING_FLAGS)
                    if not flagged:
                        continue  # an outlier without a quality flag is not called a fault
                m2 = eff.edit_measurements(prob.meas, place, ())
                j1, _ = objective(prob, ev0, theta, m2)
                y2, v2 = m2.mean(), m2.valid
                e1 = float(np.mean(np.abs(ev0.pred[v2] - y2[v2]) / y2[v2]) * 100)
                trials.append(Candidate(eff, place, (), j0 - j1 - penalty(n, 1), e0, e1))
            for i, why in _dead_sensors(prob, ev0):
                s = prob.meas.sensors[i]
                c = Candidate(
                    eff,
                    Place(s.line, (s.bearer,), s.side, "dead"),
                    (),
                    float(len(prob.meas.passages)),
                    e0,
                    e0,
                )
                c.evidence = f"{s.sensor_id}: {why}: dead or detached sensor, excluded (not fitted)"
                trials.append(c)
            continue
        for place in eff.places(lay, fmap)[:max_places]:
            th_n = _neutral(prob, theta, place)
            sc: Candidate | None
            if screening == "linear" and eff.n_params == 1 and eff.params[0].continuous:
                sc = _screen_linear(prob, eff, place, th_n, applied, j0, n, e0, rvec, cache)
            else:
                sc = _screen_grid(prob, eff, place, th_n, applied, j0, n, e0, eff.grid(), cache)
            if sc is not None:
                trials.append(sc)
    trials.sort(key=lambda c: -c.score)
    if screening == "linear":
        # the top few physical candidates are re-solved exactly over their grid (as the grid
        # screening, the probe reused): the linearised score only decides which are the top few.
        # Measured on the bench truth (S4-CALIBID): taking the Gauss-Newton value itself into
        # the refit instead let a continuous weld dip (0.29) outscore the grid-valued void at
        # Down 48 6ft, which the grid screening names; the leading candidate's value is made
        # continuous by the profile below, for every effect alike.
        for c in [t for t in trials if not t.effect.data_effect][:refine]:
            if not c.linear or c.theta is None:
                continue
            if SCREEN_WALK and c.effect.n_params == 1:
                v0 = c.values[0]
                exact = _screen_walk(prob, c.effect, c.place, c.theta, applied, j0, n, e0, v0, cache)
            else:
                grid = c.effect.grid()
                exact = _screen_grid(prob, c.effect, c.place, c.theta, applied, j0, n, e0, grid, cache)
            if exact is not None:
                c.values, c.score, c.err_after, c.linear = exact.values, exact.score, exact.err_after, False
    trials.sort(key=lambda c: -c.score)

    def refit(
        extra: DegradationState,
        comb: Callable[[FloatArray], FloatArray] | None,
        idx: NDArray[np.int64],
        start: FloatArray,
        free: tuple[int, ...] = (),
    ) -> tuple[float, FloatArray, Evaluation]:
        """``gn_steps`` penalised Gauss-Newton steps on the stiffnesses ``idx`` and, with
        ``free``, on the gaps of those voids of ``extra`` (already applied neighbours, decision
        S5-VOIDS-3; their gaps are in ``last_gaps`` afterwards): a step is kept only while J
        falls (a gap is non-linear in contact)."""
        th = start.copy()
        if not free:
            ev = prob.evaluate(
                th, jac=gn_steps > 0, extra=extra, load_field=comb, max_lowrank=_lowrank_max(prob)
            )
            j_cur = objective(prob, ev, th)[0]
            for k in range(gn_steps):
                th = _gn_local(prob, ev, th, idx)
                ev = prob.evaluate(th, extra=extra, load_field=comb, max_lowrank=_lowrank_max(prob))
                j_new = objective(prob, ev, th)[0]
                # stop once converged (S6-LOOP-2: a fall below REFIT_STOP; a rise still steps on,
                # as before); the sensitivities only where another step follows (same point: the
                # Jacobian on the cached evaluation, the same numbers as computing it with it)
                done = k == gn_steps - 1 or 0.0 <= j_cur - j_new < REFIT_STOP
                j_cur = j_new
                if done:
                    break
                ev = prob.evaluate(th, jac=True, extra=extra, load_field=comb, max_lowrank=_lowrank_max(prob))
            return j_cur, th, ev
        gaps = np.array([extra.voids[i].gap for i in free])

        def with_gaps(g: FloatArray) -> DegradationState:
            vs = list(extra.voids)
            for i, gi in zip(free, g, strict=True):
                vs[i] = replace(vs[i], gap=float(gi))
            return replace(extra, voids=tuple(vs))

        def ev_at(t: FloatArray, g: FloatArray, jac: bool = False) -> Evaluation:
            return prob.evaluate(
                t, jac=jac, extra=with_gaps(g), load_field=comb, max_lowrank=LOWRANK_MAX_JOINT
            )

        # the problem's own state carries the applied voids too (run_loop merges them in) and
        # coinciding voids take the LARGER gap: take the freed ones out of it meanwhile
        freed = {(extra.voids[i].line, extra.voids[i].bearer, extra.voids[i].side) for i in free}
        saved = prob.state
        prob.state = _without_voids(saved, freed)
        try:
            m = gaps.size
            j_cur, th, gaps, ev = _descend(
                prob, ev_at, th, gaps, idx, np.full(m, GAP_SCALE), np.zeros(m), np.full(m, GAP_MAX), gn_steps
            )
        finally:
            prob.state = saved
        last_gaps[:] = [float(g) for g in gaps]
        return j_cur, th, ev

    last_gaps: list[float] = []

    def nb_voids(place: Place) -> tuple[int, ...]:
        """Applied voids of the same line within NB_SPAN bearers of ``place`` (not at it)."""
        if not free_neighbours or place.line is None:
            return ()
        return tuple(
            i
            for i, v in enumerate(applied.state.voids)
            if v.line == place.line
            and any(0 < abs(v.bearer - b) <= NB_SPAN for b in place.bearers)
            and not (v.bearer in place.bearers and v.side == place.side)
        )

    refit0: dict[bytes, float] = {}
    refit0_ev: dict[bytes, Evaluation] = {}
    # each refined candidate's own refit (decision S6-LOOP-4): the profile below solves the
    # leader's value again from the same start with the same freedom; that refit is this one
    Memo = tuple[tuple[float, ...], bytes, tuple[int, ...], tuple[float, FloatArray, Evaluation], list[float]]
    refit1: dict[int, Memo] = {}
    for c in [t for t in trials if not t.effect.data_effect][:refine]:
        c.screen_score = c.score
        extra = applied.state.merged(c.effect.state(c.place, c.values))
        lf = c.effect.load_field(lay, c.place, c.values)
        comb = Applied(extra, applied.fields + ([lf] if lf is not None else [])).load_field()
        idx = _local_params(prob, c.place)
        if idx.size == 0:
            continue
        free = nb_voids(c.place)
        try:
            start = c.theta if c.theta is not None else theta
            j1, th1, ev1 = refit(extra, comb, idx, start, free)
            refit1[id(c)] = (c.values, start.tobytes(), free, (j1, th1, ev1), list(last_gaps))
            if free:
                c.nb_gaps = {free[k]: g for k, g in enumerate(last_gaps)}
            key = idx.tobytes() + repr(free).encode()
            if key not in refit0:
                r0 = refit(applied.state, lf0, idx, theta, free)
                refit0[key], refit0_ev[key] = r0[0], r0[2]
            j0r = refit0[key]
        except _NOT_VIABLE:
            continue
        c.score = min(j0, j0r) - j1 - penalty(n, c.effect.n_params)
        c.j_ref, c.j_fit = min(j0, j0r), j1
        c.ref_eval = refit0_ev[key] if j0r < j0 else ev0
        c.err_after, c.theta, c.fit_eval = prob.errors(ev1.pred)[0], th1, ev1
    trials.sort(key=lambda c: -c.score)
    # the leading physical candidates (``n_profile`` of them, decision S5-VOIDS-2): profile each
    # one's parameter over its grid WITH the local refit, then a parabolic step between the best
    # grid neighbours (a continuous estimate). Profiling only the leader compared an optimised
    # leader against runners-up held at the value chosen at the neutral θ: on the full-site
    # bench truth the void at Down 48 6ft was scored at its screened 1.0 mm (score 5.7) where
    # its refitted optimum is 2.0 mm.

    def profile_one(top: Candidate) -> None:
        idx = _local_params(prob, top.place)
        if idx.size == 0 or top.theta is None:
            return
        free = nb_voids(top.place)
        key0 = idx.tobytes() + repr(free).encode()
        j0r = min(j0, refit0.get(key0, j0))
        ev_ref = refit0_ev[key0] if refit0.get(key0, j0) < j0 else ev0
        gaps_at: dict[float, dict[int, float]] = {}

        memo = refit1.get(id(top))

        def at(v: float) -> tuple[float, FloatArray, Evaluation] | None:
            start = _neutral(prob, theta, top.place)
            if memo is not None and memo[0] == (v,) and memo[1] == start.tobytes() and memo[2] == free:
                # the same refit as the refit phase's (same value, start and freed gaps): its result
                last_gaps[:] = memo[4]
                out = memo[3]
            else:
                extra = applied.state.merged(top.effect.state(top.place, (v,)))
                lf = top.effect.load_field(lay, top.place, (v,))
                comb = Applied(extra, applied.fields + ([lf] if lf is not None else [])).load_field()
                try:
                    out = refit(extra, comb, idx, start, free)
                except _NOT_VIABLE:
                    return None
            if free:
                gaps_at[v] = {free[k]: g for k, g in enumerate(last_gaps)}
            return out

        grid = sorted(top.effect.params[0].grid)
        if profile == "walk":
            # start at the grid value nearest the screened one and its neighbours, walk while
            # the minimum sits at an end of what was solved (same minimum on a unimodal profile)
            done: dict[int, tuple[float, FloatArray, Evaluation] | None] = {}
            k0 = int(np.argmin([abs(v - top.values[0]) for v in grid]))
            lo_k, hi_k = max(k0 - 1, 0), min(k0 + 1, len(grid) - 1)
            while True:
                for k in range(lo_k, hi_k + 1):
                    if k not in done:
                        done[k] = at(grid[k])
                have = [k for k in sorted(done) if done[k] is not None]
                if not have:
                    break
                kb = min(have, key=lambda k: done[k][0])  # type: ignore[index]
                if kb == have[0] and lo_k > 0:
                    lo_k -= 1
                elif kb == have[-1] and hi_k < len(grid) - 1:
                    hi_k += 1
                else:
                    break
            prof = [(grid[k], done[k]) for k in sorted(done)]
        else:
            prof = [(v, at(v)) for v in grid]
        ok = [(v, r) for v, r in prof if r is not None]
        if len(ok) < 3:
            return
        k = int(np.argmin([r[0] for _, r in ok]))
        best_v, best_r = ok[k]
        if 0 < k < len(ok) - 1:
            (x0, r0), (x1, r1), (x2, r2) = ok[k - 1], ok[k], ok[k + 1]
            f0, f1, f2 = r0[0], r1[0], r2[0]
            den = (x0 - x1) * (x0 - x2) * (x1 - x2)
            qa = (x2 * (f1 - f0) + x1 * (f0 - f2) + x0 * (f2 - f1)) / den
            qb = (x2 * x2 * (f0 - f1) + x1 * x1 * (f2 - f0) + x0 * x0 * (f1 - f2)) / den
            if qa > 0:
                xv = float(np.clip(-qb / (2 * qa), x0, x2))
                rv = at(xv)
                if rv is not None and rv[0] < best_r[0]:
                    best_v, best_r = xv, rv
        top.values = (best_v,)
        if free:
            top.nb_gaps = gaps_at.get(best_v, {})
        top.score = j0r - best_r[0] - penalty(n, 1)
        top.j_ref, top.j_fit = j0r, best_r[0]
        top.ref_eval = ev_ref
        top.err_after, top.theta, top.fit_eval = prob.errors(best_r[2].pred)[0], best_r[1], best_r[2]

    for top in [t for t in trials if not t.effect.data_effect][:n_profile]:
        if top.effect.n_params == 1 and top.effect.params[0].continuous:
            profile_one(top)
    trials.sort(key=lambda c: -c.score)
    rows = matched_rows(prob.meas, rel=prob.reading_rel) if matched else None
    peak_lead: tuple[Candidate, float] | None = None
    if rows is not None:
        peak_lead = _matched_rescore(
            prob,
            theta,
            applied,
            effects,
            trials,
            rows,
            ev0,
            j0,
            n,
            e0,
            refit,
            nb_voids,
            lambda: list(last_gaps),
            matched_rescore,
            matched_joints,
        )
        trials.sort(key=lambda c: -c.score)
    if passages and passage_rescore > 0:
        _passage_rescore(prob, theta, applied, trials, ev0, n, passage_rescore, passage_elasticity)
        trials.sort(key=lambda c: -c.score)
    best_single = max((t.score for t in trials if not t.effect.data_effect), default=-math.inf)
    if pairs and (pair_below is None or best_single <= pair_below):
        # the look-ahead when no single effect clears the threshold (a greedy search that stalls):
        # two interacting effects fitted together (S5-VOIDS-4); skipped otherwise for its cost
        pc = _pair_candidate(
            prob,
            theta,
            applied,
            [t for t in trials if not t.effect.data_effect and np.isfinite(t.j_fit)],
            j0,
            n,
            gn_steps,
        )
        if pc is not None:
            trials.append(pc)
            trials.sort(key=lambda c: -c.score)
    for c in trials:
        if not c.evidence:
            c.evidence = _evidence(c, fmap, n)
            if c.matched is not None:
                c.evidence += ". " + _matched_words(c, n)
            if c.passages is not None:
                c.evidence += ". " + _passage_words(c)
    lead = next((t for t in trials if not t.effect.data_effect), None)
    if rows is not None and lead is not None and lead.matched is not None:
        lead.evidence += ". " + _decided_words(lead, peak_lead, decide_at)
    for c in trials:
        c.fit_eval = c.ref_eval = None
    return trials


_EXCLUDING_FLAGS = frozenset({"saturated", "clipped", "missing_data", "below_noise_floor", "clock_jump"})


PROFILE_STEPS = 4
"""Damped Gauss–Newton steps of each profile point's local refit (:func:`effect_interval`), each
kept while J falls, stopped once a step falls by less than REFIT_STOP."""
PROFILE_EVALS = 15
"""Most profile points (local refits) per effect parameter, the estimate included."""


def effect_interval(
    prob: CalibrationProblem,
    applied: Applied,
    c: Candidate,
    others: tuple[Candidate, ...] = (),
    max_evals: int = PROFILE_EVALS,
    theta: FloatArray | None = None,
) -> tuple[dict[str, list[float]], dict[str, object]] | None:
    """The 90 % profile-likelihood interval of the parameter of candidate ``c`` (a physical
    effect with one continuous parameter; None otherwise), before it is applied: the parameter
    held at each trial value, the stiffnesses within 2 bearers (:func:`_local_params`, those of
    the diagnosis's refit) and the gaps of the applied voids refitted with it (``c.nb_gaps``)
    refitted by up to PROFILE_STEPS damped Gauss–Newton steps (:func:`_descend`; each point
    starts at the nearest point already solved, the first at ``c.theta``, or ``theta``, the
    current calibration, for a candidate without a refit such as a given ``--add``), with the effects
    applied so far and ``others`` (a pair's partner) held at their values; the interval is where
    the candidate's scored misfit rises by CHI2_90 (2.71) above the profile's minimum
    (:func:`~crossover_twin.core.calibration.uncertainty.profile_interval`), clipped at the
    parameter's bounds. That misfit is what its score compares: the penalised misfit J of
    :func:`objective` (peaks and stiffness prior), plus the χ² of the cross-line matched
    readings near the place when the candidate was re-scored with them (``c.matched``; the
    refit then takes both lines' stiffnesses within MATCHED_SPAN, as that re-scoring does) and
    the passage-consistency χ² when it was re-scored with that (``c.passages``, at its σ).

    Returns ``(interval, info)``: ``interval`` {parameter at the report's units: [lo, hi]}
    (e.g. ``{"gap_mm": [1.6, 2.6]}``), ``info`` the level, the rise, the profile's minimum
    (``estimate``, ``j_min``), the misfit at the candidate's own value (``j_at_value``) and
    whether that value lies in the interval (``value_in_interval``: False when the profile
    found a value that explains the data better by more than the rise), how each end was set
    (``ends``: ``rise``, ``bound`` or ``open``), ``bound_reached`` ("lower", "upper"), the
    refits done and the wall time."""
    eff = c.effect
    if eff.data_effect or eff.n_params != 1 or not eff.params[0].continuous:
        return None
    rows = matched_rows(prob.meas, rel=prob.reading_rel) if c.matched else None
    if rows is not None:
        idx = _local_params(prob, c.place, span=MATCHED_SPAN, both_lines=True)
        near = rows.near(c.place.bearers, MATCHED_NEAR)
    else:
        idx = _local_params(prob, c.place)
    if idx.size == 0:
        return None
    pass_sigma = c.passages.sigma if c.passages is not None else None

    def scored(j: float, ev: Evaluation) -> float:
        """J and the re-scoring terms the candidate's score holds."""
        if rows is not None:
            j += rows.chi2(prob, ev, near)
        if pass_sigma is not None:
            j += consistency(prob.meas, ev.per_passage, None, sigma=pass_sigma).chi2
        return j
    t0 = time.perf_counter()
    spec = eff.params[0]
    lay = prob.base.layout
    fixed = applied.state
    fields = list(applied.fields)
    for o in others:
        fixed = fixed.merged(o.effect.state(o.place, o.values))
        lf_o = o.effect.load_field(lay, o.place, o.values)
        if lf_o is not None:
            fields.append(lf_o)
    free = tuple(sorted(i for i in c.nb_gaps if i < len(applied.state.voids)))
    gaps0 = np.array([c.nb_gaps[i] for i in free], dtype=np.float64)
    nf = len(free)

    def ev_at(v: float, th: FloatArray, q: FloatArray, jac: bool = False) -> Evaluation:
        vs = list(fixed.voids)
        for k, i in enumerate(free):
            vs[i] = replace(vs[i], gap=float(q[k]))
        st = replace(fixed, voids=tuple(vs)).merged(eff.state(c.place, (v,)))
        lf = eff.load_field(lay, c.place, (v,))
        comb = Applied(st, fields + ([lf] if lf is not None else [])).load_field()
        return prob.evaluate(th, jac=jac, extra=st, load_field=comb, max_lowrank=LOWRANK_MAX_JOINT)

    at = c.theta if c.theta is not None else theta
    th_start = np.array(prob.theta_initial() if at is None else at, dtype=np.float64)
    solved: dict[float, tuple[FloatArray, FloatArray]] = {}

    def profile(v: float) -> float:
        near = min(solved, key=lambda u: abs(u - v)) if solved else None
        th, q = solved[near] if near is not None else (th_start, gaps0)
        try:
            j, th1, q1, ev1 = _descend(
                prob,
                partial(ev_at, v),
                th.copy(),
                q.copy(),
                idx,
                np.full(nf, GAP_SCALE),
                np.zeros(nf),
                np.full(nf, GAP_MAX),
                PROFILE_STEPS,
            )
            out = scored(j, ev1)
        except _NOT_VIABLE:
            return math.inf
        solved[v] = (th1, q1)
        return out

    saved = prob.state
    # the problem's own state carries the applied voids; coinciding voids take the LARGER gap:
    # the freed ones are out of it meanwhile (as in the diagnosis's refit)
    freed = {(v.line, v.bearer, v.side) for v in (applied.state.voids[i] for i in free)}
    prob.state = _without_voids(saved, freed)
    try:
        x_hat = float(np.clip(c.values[0], spec.lo, spec.hi))
        pi = profile_interval(
            profile, x_hat, spec.lo, spec.hi, (spec.hi - spec.lo) / 10.0, CHI2_90, max_evals=max_evals
        )
    finally:
        prob.state = saved
    (name,) = eff.params_dict((pi.x_min,)).keys()
    lo_v = eff.params_dict((pi.lo,))[name]
    hi_v = eff.params_dict((pi.hi,))[name]
    reached = [s for s, e in (("lower", pi.lo_end), ("upper", pi.hi_end)) if e == "bound"]
    info: dict[str, object] = {
        "level": 0.9,
        "delta_j": round(CHI2_90, 3),
        "method": "profile likelihood: the parameter fixed, the stiffnesses within 2 bearers "
        + ("of both lines " if rows is not None else "")
        + "refitted; the misfit of its score: J"
        + (" + the cross-line readings' chi2" if rows is not None else "")
        + (" + the passage-consistency chi2" if pass_sigma is not None else ""),
        "estimate": eff.params_dict((pi.x_min,)),
        "estimate_si": float(pi.x_min),
        "j_min": round(pi.j_min, 3),
        "j_at_value": round(dict(pi.points)[x_hat], 3),
        "value_in_interval": bool(pi.lo <= x_hat <= pi.hi),
        "ends": {name: [pi.lo_end, pi.hi_end]},
        "bound_reached": reached,
        "n_refits": pi.n_evals,
        "wall_s": round(time.perf_counter() - t0, 2),
    }
    return {name: [lo_v, hi_v]}, info


def effect_places(c: Candidate, ranking: list[Candidate]) -> list[dict[str, object]] | None:
    """The places that explain the data almost as well as candidate ``c``: the candidates of the
    same effect class in ``ranking`` (the round's diagnosis; one per place, its best score; pairs
    only against pairs), weighted ∝ exp(score/2) normalised over them
    (:func:`~crossover_twin.core.calibration.uncertainty.place_weights`, a BIC-style posterior
    over places), those of weight ≥ PLACE_MIN_WEIGHT, heaviest first; ``c`` is always among
    them. None for a rule (a dead-sensor flag's score is no misfit drop)."""
    if _is_rule(c):
        return None

    def key(t: Candidate) -> tuple[object, ...]:
        return (t.place.line, t.place.bearers, t.place.side, t.place.detail)

    best: dict[tuple[object, ...], Candidate] = {key(c): c}
    for t in ranking:
        if t is c or t.effect.name != c.effect.name or _is_rule(t):
            continue
        if (t.partner is None) != (c.partner is None) or key(t) == key(c):
            continue
        if key(t) not in best or t.score > best[key(t)].score:
            best[key(t)] = t
    cands = list(best.values())
    w = place_weights([t.score for t in cands])
    order = sorted(range(len(cands)), key=lambda i: -w[i])
    return [
        {
            "line": cands[i].place.line,
            "bearers": list(cands[i].place.bearers),
            "side": cands[i].place.side,
            "weight": round(float(w[i]), 3),
            "score": round(float(cands[i].score), 2),
        }
        for i in order
        if w[i] >= PLACE_MIN_WEIGHT or cands[i] is c
    ]


def stiffness_intervals(prob: CalibrationProblem, theta: FloatArray) -> LaplaceIntervals:
    """The 90 % interval of every calibrated trackbed stiffness at the fit ``theta`` (with the
    problem's state and load field, i.e. the effects added): the Laplace approximation of the
    posterior of θ = ln k, covariance (Aᵀ A)⁻¹ with A the penalised system's Jacobian
    (:func:`_penalised_system`: the data rows J/σ at the fit, one more Jacobian on its
    factorisation, and the prior's rows M), k in exp(θ ± 1.645 σ) clipped at K_MIN/K_MAX. The
    effects' own parameters are held at their values (the intervals are conditional on them)."""
    t0 = time.perf_counter()
    ev = prob.evaluate(theta, jac=True, max_lowrank=0)
    _r, A = _penalised_system(prob, ev, theta)
    out = laplace_intervals(A, theta, K_MIN, K_MAX)
    return replace(out, wall_s=time.perf_counter() - t0)


@dataclass
class LoopResult:
    steps: list[Step]
    diagnosis: list[Candidate]
    failure: FailureMap
    applied: Applied
    theta: FloatArray
    evaluation: Evaluation
    baseline: MethodResult  # the stiffness-only baseline calibration (first step)
    final_state: DegradationState
    meas: Measurements
    history: list[tuple[str, FailureMap]] = field(default_factory=list)
    diagnoses: list[list[Candidate]] = field(default_factory=list)  # one ranking per round
    null: NullDistribution | None = None
    """The campaign's effect-free null and the add threshold taken from it
    (:mod:`~crossover_twin.core.calibration.evidence`); None when the evidence is off or the
    loop was not automatic."""
    stiffness: LaplaceIntervals | None = None
    """The 90 % interval of each calibrated stiffness (``prob.keys`` order) at the final fit
    (:func:`stiffness_intervals`); None when not computed (``run_loop(intervals=False)``)."""
    hypotheses: dict[str, object] = field(default_factory=dict)
    """The rough-bed against effects comparison of
    :func:`~crossover_twin.core.calibration.hypotheses.auto_loop` (empty when not made)."""


def _is_rule(c: Candidate) -> bool:
    """A candidate whose score is not a misfit drop: a dead-sensor flag (score = its passages)."""
    return bool(c.effect.data_effect and c.place.detail == "dead")


def _add_evidence(c: Candidate, null: NullDistribution | None, min_score: float) -> dict[str, object]:
    """The ``evidence`` entry of an automatically added effect's record: against the null when
    there is one, else the fixed ``min_score`` rule (a dead-sensor flag always is)."""
    if null is not None and not _is_rule(c):
        return null.evidence(c.score)
    why = (
        "dead-sensor flag (its score is the passage count, not a misfit drop): the min_score rule"
        if _is_rule(c)
        else "evidence off: the fixed min_score rule, no stated false-alarm rate"
    )
    return {
        "score": round(c.score, 3),
        "threshold": min_score,
        "p_value": None,
        "n_bootstrap": 0,
        "false_alarm_rate": None,
        "method": why,
    }


def _apply(prob: CalibrationProblem, applied: Applied, c: Candidate) -> None:
    lay = prob.base.layout
    if c.effect.data_effect:
        prob.meas = c.effect.edit_measurements(prob.meas, c.place, c.values)
    else:
        if c.nb_gaps:
            # the neighbour voids' gaps refitted together with this candidate (S5-VOIDS-3)
            vs = list(applied.state.voids)
            for i, g in c.nb_gaps.items():
                old = vs[i]
                vs[i] = replace(old, gap=float(g))
                for j, rec in enumerate(applied.records):
                    if (rec["effect"], rec["line"], rec["side"], rec["bearers"]) == (
                        "void",
                        old.line,
                        old.side,
                        [old.bearer],
                    ):
                        # a new dict: the earlier step's effects_added keeps the value it added
                        applied.records[j] = {**rec, "params": {"gap_mm": round(float(g) * 1e3, 4)}}
            applied.state = replace(applied.state, voids=tuple(vs))
        applied.state = applied.state.merged(c.effect.state(c.place, c.values))
        lf = c.effect.load_field(lay, c.place, c.values)
        if lf is not None:
            applied.fields.append(lf)
            weld = getattr(c.effect, "weld", None)
            if weld is not None:
                applied.state = applied.state.merged(DegradationState(welds=(weld(lay, c.place, c.values),)))
    rec = c.as_dict()
    rec.pop("score", None)
    rec.pop("evidence", None)
    applied.records.append(rec)


LOCAL_RECAL_MIN_PARAMS = 120
"""Above this many stiffness parameters (a whole site, not a cropped stretch) the
recalibration after adding an effect refits only the stiffnesses within LOCAL_RECAL_SPAN
bearers of it (decision C13): the effect is local and the others sit at their optimum."""
LOCAL_RECAL_SPAN = 4


def recalibrate_local(
    prob: CalibrationProblem, theta: FloatArray, place: Place, max_steps: int = 5
) -> MethodResult:
    """Penalised Gauss–Newton on the stiffnesses within LOCAL_RECAL_SPAN bearers of ``place``
    (the rest fixed), each step on the last factorisation (Woodbury: low-rank) and kept only
    while the penalised misfit J falls; then ONE full solve at the result (exact evaluation,
    new reference factorisation) for the failure map."""
    t0 = time.perf_counter()
    n0 = prob.n_full_solves
    # both lines (S5-VOIDS-6): a Down 6ft void on a joined bearer continues over the Up part's
    # first body across the collar, and the collar couples the two parts: with the Down
    # stiffnesses alone, the recalibration after the voids at Down 47/48 left the Up 6ft sensors
    # of 46-48 at +22-29 % (from 1-5 %), and the mean |error| did not fall although J did
    idx = _local_params(prob, place, span=LOCAL_RECAL_SPAN, both_lines=True)
    th = np.asarray(theta, dtype=np.float64).copy()
    ev = prob.evaluate(th, jac=True, max_lowrank=_lowrank_max(prob))
    j_cur = objective(prob, ev, th)[0]
    hist = [prob.errors(ev.pred)[0]]
    for _ in range(max_steps if idx.size else 0):
        th_new = _gn_local(prob, ev, th, idx)
        ev_new = prob.evaluate(th_new, max_lowrank=_lowrank_max(prob))
        j_new = objective(prob, ev_new, th_new)[0]
        if not j_new < j_cur - 1e-3 * max(1.0, abs(j_cur)):
            break
        # accepted: its sensitivities for the next step (same point: no new solve)
        ev_new = prob.evaluate(th_new, jac=True, max_lowrank=_lowrank_max(prob))
        th, ev, j_cur = th_new, ev_new, j_new
        hist.append(prob.errors(ev.pred)[0])
    prob._cache = {}  # the final evaluation is a full solve (and the next reference)
    ev = prob.evaluate(th, max_lowrank=0)
    hist.append(prob.errors(ev.pred)[0])
    atl, ath = _bounds_flags(th)
    return MethodResult(
        "local_gauss_newton", th, ev, hist, prob.n_full_solves - n0, time.perf_counter() - t0, atl, ath
    )


def screen_max(
    pr: CalibrationProblem,
    res: MethodResult,
    refine: int = REFINE,
    lookahead: bool = False,
    matched: bool = True,
    passages: bool = PASSAGES,
    min_score: float = 10.0,
) -> float:
    """The largest misfit score of the first round of :func:`run_loop` on ``pr`` from its
    baseline fit ``res``: the failure map and the diagnosis with the loop's options (``refine``
    leading candidates refitted); −inf when it offers no candidate. A dead-sensor flag does not
    count (its score is a passage count). The statistic of the evidence's null."""
    fm = failure_map(pr, res.evaluation, res)
    d = diagnose(
        pr,
        res.theta,
        fm,
        Applied(),
        refine=refine,
        pairs=lookahead,
        pair_below=min_score,
        matched=matched,
        decide_at=min_score,
        passages=passages,
    )
    return max((c.score for c in d if not _is_rule(c)), default=-math.inf)


def run_loop(
    prob: CalibrationProblem,
    adds: list[Candidate] | None = None,
    auto: bool = False,
    min_score: float = 10.0,
    max_effects: int = 4,
    progress: Callable[[str], None] | None = None,
    lookahead: bool = False,
    matched: bool = True,
    passages: bool = PASSAGES,
    evidence: str | EvidenceSettings | None = None,
    n_bootstrap: int | None = None,
    false_alarm_rate: float | None = None,
    seed: int | None = None,
    intervals: bool = True,
    prior: str = "marginal_likelihood",
) -> LoopResult:
    """Baseline calibration, failure map, diagnosis, effects added one at a time.

    ``prior``: the baseline's stiffness prior (:func:`~crossover_twin.core.calibration.problem.bounded_lsq`:
    ``"marginal_likelihood"`` chosen from the data, or ``"fixed"``); every later step keeps it.

    The add rule of ``auto``: with ``evidence`` on (``"bootstrap"`` or ``"fast"``, or an
    :class:`~crossover_twin.core.calibration.evidence.EvidenceSettings`; None: its default mode)
    the best candidate is added while its score beats the campaign's effect-free null at
    ``false_alarm_rate`` (default 5 %), from ``n_bootstrap`` replicates drawn with ``seed``
    (:func:`~crossover_twin.core.calibration.evidence.null_distribution`, computed once after
    the baseline), and ``min_score`` as a floor; ``"off"``: while it exceeds ``min_score``.
    Each automatically added effect's record gets ``evidence`` (score, threshold, p_value,
    n_bootstrap, false_alarm_rate, method); the null is ``LoopResult.null``. ``lookahead``:
    when no single effect clears ``min_score``, try two interacting ones together (S5-VOIDS-4;
    off by default: after S5-VOIDS-6 it changed nothing on the measured cases and it costs one
    pair search in the last round, ~20 s on the full site). ``matched``: the diagnosis
    re-scores its leading candidates with the cross-line matched readings when the
    measurements carry usable ones (decision S6-JOINT; nothing changes without them).
    ``passages``: the diagnosis re-scores its leading candidates with the passage-consistency
    term. ``intervals``: each added effect's record gets ``interval`` (the
    90 % profile-likelihood interval of its parameter, :func:`effect_interval`, with
    ``interval_info``) and, when the diagnosis proposed it, ``places`` (:func:`effect_places`);
    the final fit's stiffness intervals are ``LoopResult.stiffness``
    (:func:`stiffness_intervals`)."""
    say = progress or (lambda s: None)
    ev_settings = settings_of(evidence, n_bootstrap, false_alarm_rate, seed)  # checked before any solve
    steps: list[Step] = []
    applied = Applied()
    base_state = prob.state
    t0 = time.perf_counter()
    n0 = prob.n_full_solves
    say("baseline calibration (bounded least squares)")
    res = bounded_lsq(prob, prior=prior)
    e, rms = prob.errors(res.evaluation.pred)
    steps.append(
        Step(
            "baseline: trackbed stiffness",
            [],
            e,
            rms,
            prob.n_full_solves - n0,
            time.perf_counter() - t0,
            prob.n_lowrank,
        )
    )
    theta = res.theta
    res0 = res  # the stiffness-only baseline, kept for the report
    fmap = failure_map(prob, res.evaluation, res)
    history = [("baseline", fmap)]

    screen = partial(
        screen_max,
        refine=FAST_REFINE if ev_settings.mode == "fast" else REFINE,
        lookahead=lookahead,
        matched=matched,
        passages=passages,
        min_score=min_score,
    )

    null: NullDistribution | None = None
    if auto and ev_settings.on:
        say(f"evidence: {ev_settings.replicates} effect-free replicates ({ev_settings.mode})")
        null = null_distribution(prob, res0, ev_settings, screen, min_score, progress=progress)
    add_at = null.applied if null is not None else min_score
    say("diagnosis")

    def rediagnose(theta: FloatArray, fmap: FailureMap) -> list[Candidate]:
        # the loop's one diagnosis call, after the baseline and after each addition
        out = diagnose(
            prob,
            theta,
            fmap,
            applied,
            pairs=lookahead,
            pair_below=add_at,
            matched=matched,
            decide_at=add_at,
            passages=passages,
        )
        if null is not None and out and not _is_rule(out[0]):
            out[0].evidence += ". " + null.words(out[0].score)
        return out

    def passes(c: Candidate) -> bool:
        if null is None or _is_rule(c):
            return c.score > min_score
        return null.passes(c.score)

    diag = rediagnose(theta, fmap)
    first_diag = diag
    diagnoses = [diag]
    queue = list(adds or [])
    while True:
        given = bool(queue)
        if queue:
            c = queue.pop(0)
        elif auto and diag and passes(diag[0]) and len(applied.records) < max_effects:
            c = diag[0]
        else:
            break
        t1 = time.perf_counter()
        n1, l1 = prob.n_full_solves, prob.n_lowrank
        vs0 = applied.state.voids
        refitted = "; ".join(
            f"void {vs0[i].line} {vs0[i].bearer} {vs0[i].side} gap refitted "
            f"{vs0[i].gap * 1e3:.1f} -> {g * 1e3:.1f} mm"
            for i, g in c.nb_gaps.items()
            if abs(g - vs0[i].gap) > 0.05e-3  # what the one-decimal mm print can show
        )
        added = [c] + ([c.partner] if c.partner is not None else [])
        # each member's interval before it is applied (the diagnosis's frame: the effects so far
        # in the problem's state, the member as the extra), the other member held at its value
        uncertain: list[dict[str, object]] = []
        for a in added:
            u: dict[str, object] = {}
            if intervals:
                if a.effect.n_params:
                    say(f"interval of {a.effect.describe(a.place, a.values)}")
                got = effect_interval(prob, applied, a, tuple(b for b in added if b is not a), theta=theta)
                if got is not None:
                    u["interval"], u["interval_info"] = got
                    info = got[1]
                    if not given and not info["value_in_interval"]:
                        # the profile found a value that explains the data better by more than
                        # the interval's rise (a grid value of the screening, e.g. a degraded
                        # collar's 0.1 where the data say broken): the effect is added there
                        old = a.effect.describe(a.place, a.values)
                        est = info.pop("estimate_si")
                        assert isinstance(est, float)
                        a.values = (est,)
                        info["moved_from"] = old
                        info["value_in_interval"] = True
                        say(f"{old}: the profile's minimum explains the data better; added at "
                            f"{a.effect.describe(a.place, a.values)}")
                    info.pop("estimate_si", None)
                if not given:
                    u["places"] = effect_places(a, diag)
            uncertain.append(u)
        _apply(prob, applied, c)
        applied.records[-1].update(uncertain[0])
        if not given:
            applied.records[-1]["evidence"] = _add_evidence(c, null, min_score)
        if c.partner is not None:
            _apply(prob, applied, c.partner)
            applied.records[-1].update(uncertain[1])
            if not given:
                applied.records[-1]["evidence"] = _add_evidence(c.partner, null, min_score)
        what = " + ".join(a.effect.describe(a.place, a.values) for a in added) + (
            f" ({refitted})" if refitted else ""
        )
        say(f"added {what}; recalibrating")
        prob.state = base_state.merged(applied.state)
        prob.load_field = applied.load_field()
        th_start = np.array(c.theta if c.theta is not None else theta, dtype=np.float64)
        # an effect that SETS trackbed stiffness (e.g. adjacent_track_support's softened block)
        # starts the recalibration there: those supports are parameters, and θ governs them
        for a in added:
            for t in a.effect.state(a.place, a.values).trackbed:
                j = prob.key_index.get((t.line, t.bearer, t.side))
                if j is not None:
                    th_start[j] = math.log(t.k)
        where = c.place
        if c.partner is not None:
            both = tuple(sorted(set(c.place.bearers) | set(c.partner.place.bearers)))
            where = Place(c.place.line, both, None)
        if len(prob.keys) > LOCAL_RECAL_MIN_PARAMS:
            res = recalibrate_local(prob, th_start, where)
        else:
            # the baseline's prior (chosen from the data, or the fixed one) for every step: the
            # loop's objective J stays the one its scores were computed in
            res = bounded_lsq(prob, theta0=th_start, prior=prob.stiffness_prior or "fixed")
        theta = res.theta
        e, rms = prob.errors(res.evaluation.pred)
        steps.append(
            Step(
                f"+ {what}",
                applied.records[-len(added) :],
                e,
                rms,
                prob.n_full_solves - n1,
                time.perf_counter() - t1,
                prob.n_lowrank - l1,
            )
        )
        fmap = failure_map(prob, res.evaluation, res)
        history.append((steps[-1].name, fmap))
        if queue or (auto and len(applied.records) < max_effects):
            diag = rediagnose(theta, fmap)
            diagnoses.append(diag)
    stiffness = None
    if intervals:
        say("stiffness intervals (Laplace approximation at the final fit)")
        stiffness = stiffness_intervals(prob, theta)
    final_state = prob.state_at(theta)
    return LoopResult(
        steps,
        first_diag,
        fmap,
        applied,
        theta,
        res.evaluation,
        res0,
        final_state,
        prob.meas,
        history,
        diagnoses,
        null,
        stiffness,
    )
