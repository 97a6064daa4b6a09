"""Detectability of a planned campaign: the smallest effect its loggers would name.

Before going to site, a campaign is a sensor layout, a number of passages on each line and the
loggers' noise. For every bearer side (a void) and every Down–Up collar (a loss of stiffness)
this module finds the smallest effect whose EXPECTED diagnosis score beats the threshold the
auto loop applies (the false-alarm threshold of :mod:`~crossover_twin.core.diagnosis.evidence`,
never below its ``min_score`` floor).

The expected score of an effect is its noise-free (Asimov) value, exact in the effect and
linearised in the stiffness: the campaign's peaks ``y`` are the as-designed model's, with the
passage spread the loggers' noise and the traffic's load variation give; the effect changes
them by ``d`` (an exact forward evaluation of the effect on the as-designed model). The
baseline's stiffness fit absorbs what the stiffness can explain, so what is left to score is

    J_base(d) = dᵀ W d − bᵀ A⁻¹ b,   b = Jᵀ W d,   A = Jᵀ W J + MᵀM,

with ``J`` the sensitivity of the peaks to ln k, ``W`` = diag(1/σ²) over the valid sensors (σ as
the calibration weighs them: spread over passages, model-form floor, logger gain) and ``M`` the
stiffness prior's rows; the expected score is ``J_base − p ln n`` (the loop's BIC penalty).
A noisy campaign adds about ``p`` to a true effect's score on average; that is left out, so
the limits are on the safe side. The failure map's gate (a candidate is proposed only where a
residual stands out) is not modelled.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from crossover_twin.core.calibration.data import Measurements, PassageInfo, SensorRecord
from crossover_twin.core.calibration.forward import AxleTrain
from crossover_twin.core.calibration.problem import CalibrationProblem
from crossover_twin.core.degradation import CONNECTION_PRESETS, ConnectionState, DegradationState, Void
from crossover_twin.core.diagnosis.evidence import EvidenceSettings, null_distribution
from crossover_twin.core.diagnosis.settings import DEFAULT
from crossover_twin.core.processing.filters import displacement_noise_rms
from crossover_twin.core.sensors.layout import SensorLayout
from crossover_twin.core.sensors.mems import G0, MemsParams
from crossover_twin.core.track.model import TrackModel
from crossover_twin.errors import config_error

if TYPE_CHECKING:  # pragma: no cover
    from crossover_twin.core.diagnosis.loop import LoopResult

FloatArray = NDArray[np.float64]

GAPS_M = (0.25e-3, 0.5e-3, 0.75e-3, 1.0e-3, 1.5e-3, 2.0e-3, 3.0e-3, 4.0e-3)
"""Void gaps tried [m], smallest first."""
COLLAR_FRACTIONS = (0.1, 0.01, 1e-3, 1e-4, 1e-5, 0.0)
"""Fractions of the rigid collar's stiffness left that are tried, the mildest loss first: 0.1
is the degraded preset (50 MN/mm), 0 the broken one; the collar stays far stiffer than the bed
down to ~1e-4 (50 kN/mm)."""
MIN_SCORE = DEFAULT.min_score
"""The auto loop's floor on a score (``DiagnosisSettings.min_score``)."""


@dataclass(frozen=True)
class Plan:
    """A planned campaign: ``n_passages`` trains alternating over ``lines`` at ``speed_m_s``,
    their axle loads varying by ``load_sigma`` (relative, per passage), the loggers ``mems``."""

    n_passages: int
    lines: tuple[str, ...] = ("down",)
    speed_m_s: float = 45.0
    load_sigma: float = 0.04
    mems: MemsParams = field(default_factory=MemsParams)

    def __post_init__(self) -> None:
        if not 1 <= self.n_passages <= 200:
            raise config_error("passages", self.n_passages, "1 to 200")
        if not self.lines or any(ln not in ("down", "up") for ln in self.lines):
            raise config_error("lines", ",".join(self.lines), "down, up or down,up")
        if not (math.isfinite(self.speed_m_s) and 1.0 <= self.speed_m_s <= 60.0):
            raise config_error("speed", self.speed_m_s, "1 to 60 m/s")

    def line_of(self, j: int) -> str:
        return self.lines[j % len(self.lines)]


@dataclass(frozen=True)
class Limit:
    """The smallest detectable effect at one place: ``value`` (a void's gap [m]; a collar's
    vertical stiffness [N/m] at or below which its loss is detected), None when even the largest
    effect tried is not detected; ``score`` its expected score; ``largest_score`` the expected
    score of the largest effect tried."""

    kind: str
    line: str
    bearer: int
    side: str | None
    value: float | None
    score: float
    largest_score: float


@dataclass
class Detectability:
    """The limits of a plan: ``voids`` per bearer side, ``collars`` per joint, the ``threshold``
    they are held to and how it was set, and the campaign's data count ``n``."""

    voids: list[Limit]
    collars: list[Limit]
    threshold: float
    threshold_source: str
    n: int
    n_evaluations: int
    sigma_noise_m: float
    null: dict[str, object] = field(default_factory=dict)
    """The effect-free null the threshold came from (empty when evidence is off)."""

    def as_dict(self) -> dict[str, object]:
        """The JSON form: gaps in mm, collar stiffness in kN/mm (the rigid collar is 500 000)."""

        def lim(L: Limit, scale: float, key: str) -> dict[str, object]:
            return {
                "line": L.line,
                "bearer": L.bearer,
                **({"side": L.side} if L.side else {}),
                key: None if L.value is None else round(L.value * scale, 4),
                "expected_score": round(L.score, 2),
                "largest_tried_score": round(L.largest_score, 2),
            }

        return {
            "threshold": round(self.threshold, 3),
            "threshold_source": self.threshold_source,
            "n_sensors_scored": self.n,
            "displacement_noise_mm": round(self.sigma_noise_m * 1e3, 5),
            "voids": [lim(L, 1e3, "smallest_gap_mm") for L in self.voids],
            "collars": [lim(L, 1e-6, "detected_at_or_below_kN_per_mm") for L in self.collars],
            "gaps_tried_mm": [round(g * 1e3, 3) for g in GAPS_M],
            "collar_kN_per_mm_tried": [
                round(f * CONNECTION_PRESETS["rigid"][0] * 1e-6, 3) for f in COLLAR_FRACTIONS
            ],
            "n_evaluations": self.n_evaluations,
            "null": self.null,
            "method": "expected (noise-free) diagnosis score of each effect, exact in the effect, "
            "the baseline's stiffness fit linearised; see core/diagnosis/detectability.py",
        }


def planning_problem(
    model: TrackModel, sensors: SensorLayout, train: AxleTrain, plan: Plan, span: int = 2
) -> CalibrationProblem:
    """The calibration problem of the planned campaign on the as-designed ``model``: each
    sensor's peaks are the model's under its own line's trains, spread over the passages by the
    loggers' displacement noise and the load variation (``load_sigma`` of the peak), below the
    detector's floor (5 × noise) left out as the detector leaves them; ``span`` bearers on each
    side of a measured one have their stiffness as a parameter."""
    recs = tuple(SensorRecord(s.sensor_id, s.line, s.bearer, s.side, s.lateral_offset_m) for s in sensors)
    passages = tuple(
        PassageInfo(j, plan.speed_m_s, train.name, plan.line_of(j), "event") for j in range(plan.n_passages)
    )
    n, m = len(recs), len(passages)
    noise = displacement_noise_rms(plan.mems.noise_density_g * G0, plan.mems.odr_hz)
    ones = np.ones((n, m))
    seed = Measurements(
        recs,
        passages,
        ones * 1e-3,
        ones * np.nan,
        ones * 0.0,
        tuple(() for _ in recs),
        noise=np.full(n, noise),
    )
    first = CalibrationProblem(model, seed, {train.name: train}, neighbour_span=span)
    pred = np.asarray(first.evaluate(first.theta_initial()).per_passage)
    # a one-line campaign keeps the other line's loggers' peaks under its trains, a two-line
    # campaign each logger's own line only (as the calibrator reads them)
    one_line = len(set(plan.lines)) == 1
    own = np.array([[one_line or s.line == p.line for p in passages] for s in recs], dtype=bool)
    peak = np.where(own & (pred > 5.0 * noise), pred, np.nan)
    for i in range(n):
        js = np.flatnonzero(np.isfinite(peak[i]))
        if js.size > 1:
            # a deterministic zero-mean pattern of unit spread: the mean stays the model's
            e = np.arange(js.size, dtype=np.float64)
            e = (e - e.mean()) / e.std()
            spread = np.hypot(noise, plan.load_sigma * peak[i, js])
            peak[i, js] = peak[i, js] + spread * e
    meas = replace(seed, peak=peak, trough=np.zeros((n, m)), n_below_floor=np.zeros(n, dtype=np.int64))
    return first.fresh(meas=meas)


def _base_operator(
    prob: CalibrationProblem, theta: FloatArray | None = None
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_], FloatArray]:
    """(the mean predictions at ``theta`` (default θ0), the Cholesky factor of A, the valid mask,
    √W·J)."""
    th0 = prob.theta_initial() if theta is None else theta
    ev = prob.evaluate(th0, jac=True)
    assert ev.jac is not None
    v = prob.meas.valid
    w = 1.0 / prob.sigma()[v]
    Jw = np.asarray(ev.jac)[v] * w[:, None]
    M = prob.prior_matrix()
    A = Jw.T @ Jw + M.T @ M
    return np.asarray(ev.pred), np.asarray(np.linalg.cholesky(A), dtype=np.float64), v, Jw


def expected_score(
    d: FloatArray, chol: FloatArray, v: NDArray[np.bool_], Jw: FloatArray, w: FloatArray, p: int, n: int
) -> float:
    """``J_base(d) − p ln n`` (module docstring) for the change ``d`` [m] of the mean peaks."""
    dw = d[v] * w
    b = Jw.T @ dw
    z = np.linalg.solve(chol, b)
    return float(dw @ dw - z @ z) - p * math.log(max(n, 2))


def _smallest(
    values: Sequence[float], score_of: Callable[[float], float], threshold: float
) -> tuple[float | None, float, float]:
    """The first of ``values`` (ordered from the smallest effect) whose score reaches
    ``threshold``, by bisection (scores grow with the effect), its score, the last one's."""
    top = score_of(values[-1])
    if top < threshold:
        return None, top, top
    lo, hi, s_hi = -1, len(values) - 1, top
    while hi - lo > 1:
        mid = (lo + hi) // 2
        s = score_of(values[mid])
        if s >= threshold:
            hi, s_hi = mid, s
        else:
            lo = mid
    return float(values[hi]), s_hi, top


def _collar_limits(
    prob: CalibrationProblem,
    joints: Sequence[int],
    change: Callable[[DegradationState], FloatArray],
    chol: FloatArray,
    v: NDArray[np.bool_],
    Jw: FloatArray,
    w: FloatArray,
    n: int,
    threshold: float,
) -> list[Limit]:
    """The smallest detectable loss of each collar of ``joints`` (:data:`COLLAR_FRACTIONS`);
    ``change`` gives the mean peaks' change of an added state."""
    kv0, kr0 = CONNECTION_PRESETS["rigid"]
    out = []
    for b in joints:

        def collar_score(f: float, b: int = b) -> float:
            st = ConnectionState(b, None, f * kv0, f * kr0) if f > 0 else ConnectionState(b, "broken")
            return expected_score(change(DegradationState(connections=(st,))), chol, v, Jw, w, 1, n)

        val, sc, top = _smallest(COLLAR_FRACTIONS, collar_score, threshold)
        out.append(Limit("collar", "down", int(b), None, None if val is None else val * kv0, sc, top))
    return out


def campaign_collar_limits(
    prob: CalibrationProblem, theta: FloatArray, threshold: float, span: int = 2
) -> list[Limit]:
    """The collar limits of a calibrated campaign: ``prob`` (its measurements, σ and state, e.g.
    the added effects), linearised at its fitted ``theta``, held to the loop's ``threshold``;
    every collar with a valid sensor of either line within ``span`` bearers. A collar whose
    limit lies below the degraded preset (:data:`CONNECTION_PRESETS`) could be degraded without
    this campaign naming it."""
    pred0, chol, v, Jw = _base_operator(prob, theta)
    w = 1.0 / prob.sigma()[v]
    n = int(v.sum())
    seen = {(s.line, s.bearer) for s, ok in zip(prob.meas.sensors, v, strict=True) if ok}
    lay = prob.base.layout
    joints = [
        b for b in lay.joints()
        if any((ln, b + d) in seen for ln in ("down", "up") for d in range(-span, span + 1))
    ]

    def change(extra: DegradationState) -> FloatArray:
        return np.asarray(prob.evaluate(theta, extra=extra).pred) - pred0

    return _collar_limits(prob, joints, change, chol, v, Jw, w, n, threshold)


def limits_after(loop: LoopResult, prob: CalibrationProblem) -> tuple[list[Limit], float]:
    """The collar limits of a calibrated campaign after the auto loop (:func:`campaign_collar_limits`
    on ``prob`` with the loop's measurements, final state and model-form σ, at its fitted θ),
    held to the threshold the loop applied (its null's, else ``min_score``); and that threshold."""
    fin = prob.fresh(meas=loop.meas, state=loop.final_state)  # its model-form σ as chosen
    threshold = float(loop.null.applied) if loop.null is not None else MIN_SCORE
    return campaign_collar_limits(fin, np.asarray(loop.theta), threshold), threshold


def planning_threshold(
    prob: CalibrationProblem, settings: EvidenceSettings
) -> tuple[float, dict[str, object]]:
    """The score an effect must beat on the planned campaign ``prob``: the false-alarm
    threshold of its effect-free null (``settings``, the auto loop's evidence), at least the
    loop's ``min_score``; and the null's summary (``NullDistribution.as_dict``)."""
    from crossover_twin.core.calibration.problem import bounded_lsq
    from crossover_twin.core.diagnosis.loop import screen_max

    # a plan assumes the stated model-form σ: the site's own model error is not known before
    # its data are (the calibrator chooses it from them, core/calibration/problem.py)
    base = bounded_lsq(prob, sigma_rel=prob.model_rel_max)
    null = null_distribution(prob, base, settings, screen_max, MIN_SCORE)
    return float(null.applied), null.as_dict()


def detectability(
    model: TrackModel,
    sensors: SensorLayout,
    train: AxleTrain,
    plan: Plan,
    evidence: EvidenceSettings | None = None,
    span: int = 2,
    progress: Callable[[str], None] | None = None,
) -> Detectability:
    """The limits of ``plan`` (module docstring): every bearer side within ``span`` bearers of a
    sensor of its line, every collar of the site. ``evidence``: the false-alarm setting of the
    threshold (:func:`planning_threshold`; default the loop's); mode ``off`` holds the limits to
    the ``min_score`` floor alone."""
    say = progress or (lambda s: None)
    prob = planning_problem(model, sensors, train, plan, span)
    settings = evidence or EvidenceSettings()
    null: dict[str, object] = {}
    if settings.on:
        say(f"threshold: {settings.replicates} effect-free replicates of the planned campaign")
        threshold, null = planning_threshold(prob, settings)
        source = (
            f"false-alarm rate {settings.false_alarm_rate:g} per campaign from {settings.replicates} "
            f"effect-free replicates ({settings.mode}), at least min_score {MIN_SCORE:g}"
        )
    else:
        threshold, source = MIN_SCORE, f"min_score {MIN_SCORE:g} (evidence off)"
    pred0, chol, v, Jw = _base_operator(prob)
    w = 1.0 / prob.sigma()[v]
    n = int(v.sum())
    th0 = prob.theta_initial()
    count = [0]

    def change(extra: DegradationState) -> FloatArray:
        count[0] += 1
        return np.asarray(prob.evaluate(th0, extra=extra).pred) - pred0

    lay = model.layout
    # the bearer sides the calibration has as parameters: those within ``span`` of a sensor
    sides = sorted(prob.keys, key=lambda k: (k[0], lay.bearer(k[0], k[1]).x, k[2] != "cess"))
    voids = []
    for k, (ln, b, sd) in enumerate(sides):
        if k % 20 == 0:
            say(f"voids: {k} of {len(sides)} bearer sides")

        def void_score(g: float, ln: str = ln, b: int = b, sd: str = sd) -> float:
            return expected_score(change(DegradationState(voids=(Void(ln, b, sd, g),))), chol, v, Jw, w, 1, n)

        val, sc, top = _smallest(GAPS_M, void_score, threshold)
        voids.append(Limit("void", ln, b, sd, val, sc, top))
    collars = _collar_limits(prob, lay.joints(), change, chol, v, Jw, w, n, threshold)
    noise = float(np.nanmedian(np.asarray(prob.meas.noise))) if prob.meas.noise is not None else float("nan")
    return Detectability(voids, collars, float(threshold), source, n, count[0], noise, null)
