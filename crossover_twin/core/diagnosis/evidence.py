"""Evidence with a stated false-alarm rate: the diagnosis's score against its effect-free null.

The diagnosis scores a candidate effect by its penalised misfit drop (score = χ² drop − p ln n
plus the re-scoring terms, :mod:`~crossover_twin.core.diagnosis.pipeline`). A fixed
threshold on that score says nothing about how often the screening finds a candidate that high
on data with no effect at all. This module measures it, per campaign, by PARAMETRIC BOOTSTRAP:

1. the null model is the fitted baseline (stiffness only): its per-passage predictions
   ``p_ij`` (:attr:`Evaluation.per_passage`, each passage at its own speed and train);
2. a replicate campaign is ``y*_ij = p_ij (1 + γ_i) + ε_ij`` at every record the real campaign
   has (the same usable/NaN pattern, flags, noise floors and exclusions, so the same sensors
   are valid), with each sensor's gain ``γ_i ~ N(0, gain_sigma²)`` shared by its passages
   (the problem's gain prior, :attr:`CalibrationProblem.gain_sigma`) and per-passage noise
   ``ε_ij ~ N(0, s_i²)``; ``s_i`` is the campaign's own passage spread of that sensor about
   the model's per-passage pattern (:func:`noise_model`), so a replicate's spread, and with it
   the data σ of the objective (:meth:`CalibrationProblem.sigma0`, :meth:`~CalibrationProblem.
   sigma`), is what the campaign's is; the cross-line matched readings, where the campaign has
   usable ones, are the baseline's model readings with the same gain and their own noise σ;
3. each replicate is screened as the real campaign is in the first round of the auto loop:
   the baseline refit (under the stiffness prior the campaign's own baseline chose, started at
   its θ), the failure map, and the same diagnosis (same options); the replicate's statistic
   is the LARGEST candidate score (sensor-dead flags excepted: their score is a passage count,
   not a misfit drop), −inf when the screening offers no candidate;
4. the threshold at false-alarm rate α is an order statistic of the ``B`` replicate maxima,
   ``M_(k)`` with ``k = ⌈(B + 1)(1 − α)⌉``: an effect-free campaign's own maximum, exchangeable
   with the replicates', exceeds it with probability ``(B + 1 − k)/(B + 1) ≤ α`` (exact for a
   continuous statistic). With ``B + 1 < 1/α`` no order statistic reaches α and the largest
   replicate is the threshold at the rate ``1/(B + 1)``, which the report states
   (``achieved_rate``). The p-value of a score ``s`` is ``(1 + #{M_b ≥ s})/(1 + B)``; an effect
   is added when ``s`` exceeds the threshold, i.e. ``p ≤ α``.

Modes (``EvidenceSettings.mode``): ``bootstrap`` refits each replicate's baseline by the
bounded least squares of the campaign's own baseline (started at its θ, its chosen prior) and
screens it with the campaign's diagnosis, 39 replicates by default; ``fast`` refits by
FAST_STEPS damped Gauss–Newton steps from the campaign's θ, the first with the campaign's
Jacobian (the replicates change only the measured values, so the Jacobian at the baseline is
every replicate's; a tried step is one factorisation, on which the screening then runs
low-rank), refits only the FAST_REFINE leading candidates in the replicate's diagnosis, and
runs 19 replicates by default; ``off`` keeps the fixed ``min_score`` rule. The mode and what it
did are in every evidence record (``method``). The threshold is one per campaign, from the
baseline round: on an effect-free campaign that round decides whether anything is added, so the
campaign's false-alarm rate is the stated one; later rounds are held to the same threshold.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from crossover_twin.core.calibration.data import Measurements
from crossover_twin.core.calibration.matched_rows import matched_mask, matched_rows, model_matched_all
from crossover_twin.core.calibration.problem import (
    ABS_FLOOR,
    K_MAX,
    K_MIN,
    CalibrationProblem,
    Evaluation,
    MethodResult,
    _bounds_flags,
    bounded_lsq,
)
from crossover_twin.errors import config_error

FloatArray = NDArray[np.float64]

MODES = ("bootstrap", "fast", "off")
DEFAULT_MODE = "fast"
"""The mode of ``run_loop`` and ``calibrate --auto`` unless one is given. Measured (one BLAS
thread, shared machine): a replicate costs 0.2-0.5 s on the hidden-effect crops (4 passages;
the whole 19-replicate null 1.6 s on the void crop) and 2.4-11.9 s, mean 5.2 s, on the full
default site (control campaign, 6 passages, 290 sensors): 99 s for the 19 replicates, the auto
loop 122 s against 36 s without. ``bootstrap`` (least-squares refits, every refined candidate,
39 replicates): 1.3 s per replicate on the void crop, not measured on the full site (each
least-squares refit there takes several factorisations)."""
FALSE_ALARM_RATE = 0.05
"""Default false-alarm rate per campaign [-]: 5 %."""
N_BOOTSTRAP = {"bootstrap": 39, "fast": 19}
"""Default replicates per mode: 39 puts the 5 % threshold at the second largest replicate
maximum (k = 38), 19 at the largest (k = 19, the smallest B that reaches 5 %)."""
N_BOOTSTRAP_MAX = 10_000
FAST_REFINE = 2
"""``fast``: the leading physical candidates a replicate's diagnosis refits (the diagnosis's own
default is 4); the others keep their screening score."""
SEED = 0
"""Default seed of the replicates (a run is reproducible; another seed, another draw)."""


@dataclass(frozen=True)
class EvidenceSettings:
    """How the add rule of the auto loop is calibrated. ``mode`` one of MODES; ``n_bootstrap``
    replicates (None: the mode's N_BOOTSTRAP); ``false_alarm_rate`` α per campaign, 0 < α < 1;
    ``seed`` of the replicates' draws."""

    mode: str = DEFAULT_MODE
    n_bootstrap: int | None = None
    false_alarm_rate: float = FALSE_ALARM_RATE
    seed: int = SEED

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise config_error("evidence", self.mode, ", ".join(MODES))
        n = self.n_bootstrap
        if n is not None and not (
            isinstance(n, (int, np.integer)) and not isinstance(n, bool) and 1 <= n <= N_BOOTSTRAP_MAX
        ):
            raise config_error("n_bootstrap", n, f"an integer 1 ... {N_BOOTSTRAP_MAX}")
        a = self.false_alarm_rate
        if not (isinstance(a, (int, float)) and math.isfinite(a) and 0.0 < a < 1.0):
            raise config_error("false_alarm_rate", a, "a number between 0 and 1 (exclusive), e.g. 0.05")
        sd = self.seed
        if not (isinstance(sd, (int, np.integer)) and not isinstance(sd, bool) and sd >= 0):
            raise config_error("seed", self.seed, "an integer >= 0")

    @property
    def on(self) -> bool:
        return self.mode != "off"

    @property
    def replicates(self) -> int:
        """The number of replicates this setting runs (0 when off)."""
        if not self.on:
            return 0
        return int(self.n_bootstrap) if self.n_bootstrap is not None else N_BOOTSTRAP[self.mode]

    def refine(self, default: int) -> int:
        """The leading candidates a replicate's diagnosis refits: FAST_REFINE in ``fast``, else
        the loop's own ``default``."""
        return min(FAST_REFINE, default) if self.mode == "fast" else default


def settings_of(
    evidence: str | EvidenceSettings | None,
    n_bootstrap: int | None = None,
    false_alarm_rate: float | None = None,
    seed: int | None = None,
) -> EvidenceSettings:
    """An :class:`EvidenceSettings` from a mode name or a settings object (None: the default
    mode), the other arguments overriding where given; bad values give the one-line error."""
    base = (
        evidence
        if isinstance(evidence, EvidenceSettings)
        else EvidenceSettings(mode=DEFAULT_MODE if evidence is None else evidence)
    )
    kw: dict[str, object] = {}
    if n_bootstrap is not None:
        kw["n_bootstrap"] = n_bootstrap
    if false_alarm_rate is not None:
        kw["false_alarm_rate"] = false_alarm_rate
    if seed is not None:
        kw["seed"] = seed
    return replace(base, **kw) if kw else base  # type: ignore[arg-type]


# -- the threshold and the p-value --------------------------------------------------------------


def order_statistic(n: int, alpha: float) -> tuple[int, float]:
    """(k, achieved rate): the 1-based rank k of the ``n`` sorted replicate maxima whose value is
    the threshold at false-alarm rate ``alpha``, ``k = ⌈(n + 1)(1 − α)⌉`` capped at ``n``, and
    the rate that rank gives, ``(n + 1 − k)/(n + 1)`` (≤ α unless n + 1 < 1/α)."""
    k = min(n, math.ceil((n + 1) * (1.0 - alpha) - 1e-9))
    k = max(k, 1)
    return k, (n + 1 - k) / (n + 1)


def threshold_of(maxima: FloatArray, alpha: float) -> tuple[float, int, float]:
    """(threshold, k, achieved rate) of the replicate ``maxima`` at false-alarm rate ``alpha``
    (:func:`order_statistic`); −inf replicates (no candidate) count as the smallest."""
    m = np.sort(np.asarray(maxima, dtype=np.float64))
    if m.size == 0:
        return math.inf, 0, 0.0
    k, rate = order_statistic(int(m.size), alpha)
    return float(m[k - 1]), k, rate


def p_value(score: float, maxima: FloatArray) -> float:
    """``(1 + #{M_b ≥ score}) / (1 + B)``: the bootstrap p-value of a score against the ``B``
    replicate maxima (never 0: the campaign itself counts as one draw of the null)."""
    m = np.asarray(maxima, dtype=np.float64)
    return float((1 + int(np.count_nonzero(m >= score))) / (1 + m.size))


@dataclass(frozen=True)
class NullDistribution:
    """The replicate maxima of one campaign and the threshold taken from them.

    ``maxima`` (B,) the largest candidate score of each replicate (−inf: no candidate);
    ``threshold`` the order statistic ``M_(k)`` at ``false_alarm_rate`` (−inf when that
    replicate had no candidate), ``achieved_rate`` the rate it gives; ``floor`` the loop's
    ``min_score``, ``applied`` the add threshold max(threshold, floor); ``method`` a sentence
    saying how the null was made; ``wall_s`` its cost, ``n_full_solves`` the factorisations."""

    mode: str
    maxima: FloatArray
    false_alarm_rate: float
    threshold: float
    k: int
    achieved_rate: float
    floor: float
    seed: int
    method: str
    wall_s: float
    n_full_solves: int = 0
    per_replicate_s: FloatArray = field(default_factory=lambda: np.zeros(0), repr=False)

    @property
    def n_bootstrap(self) -> int:
        return int(self.maxima.size)

    @property
    def applied(self) -> float:
        return max(self.threshold, self.floor)

    def p_value(self, score: float) -> float:
        return p_value(score, self.maxima)

    def passes(self, score: float) -> bool:
        """The add rule: the score beats the threshold (and the floor)."""
        return bool(score > self.applied)

    def evidence(self, score: float) -> dict[str, object]:
        """The ``evidence`` entry of an added effect's record."""
        return {
            "score": _num(score),
            "threshold": _num(self.applied),
            "bootstrap_threshold": _num(self.threshold),
            "min_score": _num(self.floor),
            "p_value": round(self.p_value(score), 4),
            "n_bootstrap": self.n_bootstrap,
            "false_alarm_rate": self.false_alarm_rate,
            "achieved_false_alarm_rate": round(self.achieved_rate, 4),
            "order_statistic": f"{self.k} of {self.n_bootstrap}",
            "method": self.method,
        }

    def as_dict(self) -> dict[str, object]:
        """The campaign's null for report.json: the evidence fields without a score, the sorted
        replicate maxima (None: no candidate) and the cost."""
        return {
            "mode": self.mode,
            "threshold": _num(self.applied),
            "bootstrap_threshold": _num(self.threshold),
            "min_score": _num(self.floor),
            "n_bootstrap": self.n_bootstrap,
            "false_alarm_rate": self.false_alarm_rate,
            "achieved_false_alarm_rate": round(self.achieved_rate, 4),
            "order_statistic": f"{self.k} of {self.n_bootstrap}",
            "seed": self.seed,
            "method": self.method,
            "replicate_max_scores": [_num(x) for x in np.sort(self.maxima)],
            "wall_s": round(self.wall_s, 2),
            "n_full_solves": self.n_full_solves,
        }

    def words(self, score: float) -> str:
        """One sentence for the evidence text of a candidate."""
        return (
            f"against the effect-free null ({self.n_bootstrap} {self.mode} replicates): p = "
            f"{self.p_value(score):.3f}, add threshold {self.applied:.1f} at a false-alarm rate "
            f"{self.achieved_rate * 100:.1f} % per campaign (stated {self.false_alarm_rate * 100:g} %)"
        )


def _num(x: float) -> float | None:
    x = float(x)
    return round(x, 3) if math.isfinite(x) else None


# -- the null model --------------------------------------------------------------------------------


@dataclass(frozen=True)
class NoiseModel:
    """The campaign's noise and gain model around the fitted baseline.

    ``per_passage`` (n_sensor, n_passage) m the baseline's per-passage predictions (the null's
    expected records); ``sigma`` (n_sensor,) m the per-passage noise σ of each sensor;
    ``gain_sigma`` the sensors' gain prior [-]; ``usable`` (n_sensor, n_passage) the records
    the campaign has; ``matched_model`` / ``matched_use`` the baseline's model matched readings
    where the diagnosis uses them (None when the campaign has no usable ones)."""

    per_passage: FloatArray
    sigma: FloatArray
    gain_sigma: float
    usable: NDArray[np.bool_]
    matched_model: FloatArray | None = None
    matched_use: NDArray[np.bool_] | None = None


def passage_sigma(meas: Measurements, per_passage: FloatArray) -> FloatArray:
    """(n_sensor,) m each sensor's per-passage noise σ: the standard deviation over its usable
    passages of the measured deviations from its mean less the model's (the part of the
    passage-to-passage spread the model's speeds and trains do not explain),
    ``√(Σ_j d_ij² / (n_i − 1))``, ``d_ij = (y_ij − ȳ_i) − (p_ij − p̄_i)``. A sensor with one
    usable passage takes its quiet lead-in noise rms (``Measurements.noise``), else the median
    of the others, never below ABS_FLOOR / 10."""
    y = np.asarray(meas.peak, dtype=np.float64)
    use = np.isfinite(y) & np.isfinite(per_passage)
    n = use.sum(axis=1)
    yc = np.where(use, y, 0.0)
    pc = np.where(use, per_passage, 0.0)
    with np.errstate(all="ignore"):
        ym = yc.sum(axis=1) / np.maximum(n, 1)
        pm = pc.sum(axis=1) / np.maximum(n, 1)
        d = np.where(use, (y - ym[:, None]) - (per_passage - pm[:, None]), 0.0)
        s = np.where(n >= 2, np.sqrt((d * d).sum(axis=1) / np.maximum(n - 1, 1)), np.nan)
    fin = s[np.isfinite(s)]
    pooled = float(np.median(fin)) if fin.size else ABS_FLOOR
    if meas.noise is not None:
        nz = np.asarray(meas.noise, dtype=np.float64)
        s = np.where(np.isfinite(s), s, np.where(np.isfinite(nz), nz, pooled))
    s = np.where(np.isfinite(s), s, pooled)
    return np.asarray(np.maximum(s, 0.1 * ABS_FLOOR), dtype=np.float64)


def noise_model(prob: CalibrationProblem, ev: Evaluation) -> NoiseModel:
    """The null model of ``prob``'s campaign at the baseline evaluation ``ev``."""
    m = prob.meas
    pp = np.asarray(ev.per_passage, dtype=np.float64)
    mm = mu = None
    if matched_rows(m) is not None:
        mu = matched_mask(m)
        mm = model_matched_all(prob, ev, mu)
    return NoiseModel(pp, passage_sigma(m, pp), float(prob.gain_sigma), np.isfinite(m.peak), mm, mu)


def simulate(meas: Measurements, nm: NoiseModel, rng: np.random.Generator) -> Measurements:
    """One replicate campaign of the null (module docstring, step 2): ``meas`` with its peaks,
    and its used cross-line matched readings, drawn from ``nm``; everything else kept."""
    n_s, n_p = meas.peak.shape
    g = np.asarray(rng.normal(0.0, nm.gain_sigma, n_s) if nm.gain_sigma > 0 else np.zeros(n_s))
    eps = rng.normal(0.0, 1.0, (n_s, n_p)) * nm.sigma[:, None]
    peak = np.where(nm.usable, nm.per_passage * (1.0 + g)[:, None] + eps, np.nan)
    out = replace(meas, peak=np.asarray(peak, dtype=np.float64))
    if nm.matched_model is not None and nm.matched_use is not None and meas.matched_sigma is not None:
        e2 = rng.normal(0.0, 1.0, (n_s, n_p)) * np.nan_to_num(np.asarray(meas.matched_sigma))
        mt = np.where(nm.matched_use, nm.matched_model * (1.0 + g)[:, None] + e2, np.asarray(meas.matched))
        out = replace(out, matched=np.asarray(mt, dtype=np.float64))
    return out


def replicate_problem(prob: CalibrationProblem, meas: Measurements) -> CalibrationProblem:
    """``prob`` with the measurements ``meas`` (same sensors and passages): the same model,
    trains, state, stiffness prior and options, its own evaluation store and counters (the
    campaign's store is not touched)."""
    return prob.fresh(meas=meas)


FAST_STEPS = 2
"""``fast``: Gauss–Newton iterations of a replicate's baseline refit."""
FAST_DAMP = (0.0, 1e-2, 1e-1, 1.0)
"""``fast``: the Marquardt damping tried in turn until a step lowers the penalised misfit."""


def _gauss_newton_refit(
    pr: CalibrationProblem, theta: FloatArray, jac: FloatArray, per_passage: FloatArray
) -> MethodResult:
    """The ``fast`` baseline refit of a replicate: FAST_STEPS damped Gauss–Newton iterations of
    the penalised problem (data rows over the replicate's σ, the campaign's stiffness prior)
    from the campaign's θ, the first with the campaign's Jacobian ``jac`` (n_sensor, n_param)
    and prediction (the mean of ``per_passage`` over the usable records: no solve), each step
    clipped to the stiffness bounds and kept only when it lowers the misfit (else the next
    damping of FAST_DAMP, ``(JᵀJ + μ diag JᵀJ) δ = −Jᵀr``). Every tried step is one full solve;
    the last accepted one is the replicate's reference factorisation."""
    t0 = time.perf_counter()
    m = pr.meas
    v = m.valid
    use = np.isfinite(m.peak)
    th0 = pr.theta_initial()
    sig = pr.sigma()
    M = pr.prior_matrix()
    lo, hi = math.log(K_MIN) + 1e-9, math.log(K_MAX) - 1e-9
    pred = np.where(use, per_passage, 0.0).sum(axis=1) / np.maximum(use.sum(axis=1), 1)
    th = np.asarray(theta, dtype=np.float64).copy()
    r = pr.residuals(pred, th, th0)
    j_cur = float(r @ r)
    J = np.vstack([jac[v] / sig[v][:, None], M])
    ev: Evaluation | None = None
    for it in range(FAST_STEPS):
        if it > 0:
            assert ev is not None
            ev = pr.evaluate(th, jac=True, max_lowrank=0)  # the accepted point: its factorisation
            assert ev.jac is not None
            J = np.vstack([ev.jac[v] / sig[v][:, None], M])
        A = J.T @ J
        g = J.T @ r
        moved = False
        for mu in FAST_DAMP:
            step = np.linalg.solve(A + mu * np.diag(np.diag(A)) + 1e-12 * np.eye(A.shape[0]), -g)
            th_new = np.clip(th + step, lo, hi)
            ev_new = pr.evaluate(th_new, max_lowrank=0)
            r_new = pr.residuals(ev_new.pred, th_new, th0)
            j_new = float(r_new @ r_new)
            if j_new < j_cur:
                th, r, j_cur, ev, moved = th_new, r_new, j_new, ev_new, True
                break
        if not moved:
            break
    if ev is None:
        ev = pr.evaluate(th, max_lowrank=0)
    atl, ath = _bounds_flags(th)
    e = pr.errors(ev.pred)[0]
    return MethodResult(
        "gauss_newton",
        th,
        ev,
        [e],
        pr.n_full_solves,
        time.perf_counter() - t0,
        atl,
        ath,
        prior=pr.stiffness_prior,
    )


Screen = Callable[[CalibrationProblem, MethodResult], float]
"""The screening of one replicate: (replicate problem, its baseline fit) → the largest
candidate score (−inf when none)."""


def null_distribution(
    prob: CalibrationProblem,
    base: MethodResult,
    settings: EvidenceSettings,
    screen: Screen,
    floor: float,
    progress: Callable[[str], None] | None = None,
) -> NullDistribution:
    """The campaign's null (module docstring): ``settings.replicates`` replicates of the baseline
    ``base`` (the campaign's stiffness-only fit on ``prob``), each refitted (``bootstrap``: the
    bounded least squares; ``fast``: one Gauss–Newton step) and screened by ``screen``; replicate
    ``b`` draws from ``SeedSequence([seed, b])``, so a replicate does not depend on how many
    are run. ``floor`` is the loop's ``min_score``."""
    t0 = time.perf_counter()
    say = progress or (lambda s: None)
    n = settings.replicates
    ev = base.evaluation
    nm = noise_model(prob, ev)
    chosen = prob.stiffness_prior
    prior: object = chosen if chosen is not None else "fixed"
    jac = None
    if settings.mode == "fast":
        jev = prob.evaluate(base.theta, jac=True, max_lowrank=0)  # the baseline's own point: cached
        assert jev.jac is not None
        jac = np.asarray(jev.jac)
    maxima = np.full(n, -math.inf)
    per = np.zeros(n)
    solves = 0
    for b in range(n):
        t1 = time.perf_counter()
        rng = np.random.default_rng(np.random.SeedSequence([int(settings.seed), b]))
        pr = replicate_problem(prob, simulate(prob.meas, nm, rng))
        if jac is not None:
            res = _gauss_newton_refit(pr, base.theta, jac, nm.per_passage)
        else:
            res = bounded_lsq(pr, theta0=base.theta, prior=prior)  # type: ignore[arg-type]
        maxima[b] = screen(pr, res)
        solves += pr.n_full_solves
        per[b] = time.perf_counter() - t1
        say(f"evidence: replicate {b + 1}/{n}, largest score {maxima[b]:.1f}")
    thr, k, rate = threshold_of(maxima, settings.false_alarm_rate)
    refit = (
        f"{FAST_STEPS} damped Gauss-Newton steps from the campaign's fit (the first with its Jacobian)"
        if settings.mode == "fast"
        else "bounded least squares from the campaign's fit"
    )
    diag = (
        f"the same diagnosis with only its {FAST_REFINE} leading candidates refitted"
        if settings.mode == "fast"
        else "the same diagnosis"
    )
    small = (
        " (too few replicates for the stated rate: the largest replicate)"
        if rate > settings.false_alarm_rate
        else ""
    )
    method = (
        f"parametric bootstrap ({settings.mode}): {n} effect-free replicates of the fitted baseline "
        f"(per-sensor gain N(0, {prob.gain_sigma:g}^2) over its passages, per-passage noise from the "
        f"campaign's own passage spread), each baseline refitted by {refit} under the campaign's "
        f"stiffness prior and screened by {diag}; threshold = order statistic {k} of {n} "
        f"of the replicates' largest candidate score{small}, false-alarm rate {rate * 100:.1f} % per "
        f"campaign; min_score {floor:g} as a floor"
    )
    return NullDistribution(
        settings.mode,
        maxima,
        float(settings.false_alarm_rate),
        thr,
        k,
        rate,
        float(floor),
        int(settings.seed),
        method,
        time.perf_counter() - t0,
        solves,
        per,
    )


__all__ = [
    "DEFAULT_MODE",
    "FALSE_ALARM_RATE",
    "MODES",
    "N_BOOTSTRAP",
    "EvidenceSettings",
    "NoiseModel",
    "NullDistribution",
    "noise_model",
    "null_distribution",
    "order_statistic",
    "p_value",
    "passage_sigma",
    "replicate_problem",
    "settings_of",
    "simulate",
    "threshold_of",
]
