"""The add-an-effect loop: baseline calibration, failure map, diagnosis, effects added one at a
time.

:func:`run_loop` is the product. The baseline is the stiffness-only calibration (bounded least
squares under the chosen prior). Then each given effect (``adds``), or with ``auto`` the
diagnosis's best candidate while its score beats the campaign's effect-free null at the stated
false-alarm rate (:mod:`.evidence`; ``min_score`` as a floor, or alone with the evidence off), is
added; after each addition the stiffness is recalibrated, the step recorded and, if more may
follow, the diagnosis repeated. Each added effect's record carries the 90 % profile-likelihood
interval of its parameter and the places that explain the data almost as well
(:mod:`.intervals`); the final fit carries the 90 % interval of every calibrated stiffness.
After the last addition the gaps of the added voids are refitted together with the stiffness
(``DiagnosisSettings.joint_refit``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from crossover_twin.core.calibration.data import Measurements
from crossover_twin.core.calibration.failure import FailureMap, failure_map
from crossover_twin.core.calibration.problem import (
    CalibrationProblem,
    Evaluation,
    MethodResult,
    ModelEdit,
    _bounds_flags,
    bounded_lsq,
)
from crossover_twin.core.degradation import DegradationState, Void
from crossover_twin.core.diagnosis.candidates import Applied, Candidate, Step, is_rule
from crossover_twin.core.diagnosis.evidence import (
    EvidenceSettings,
    NullDistribution,
    null_distribution,
    settings_of,
)
from crossover_twin.core.diagnosis.intervals import effect_interval, effect_places, stiffness_intervals
from crossover_twin.core.diagnosis.objective import (
    local_params,
    lowrank_max,
    objective,
    with_gaps,
    without_voids,
)
from crossover_twin.core.diagnosis.pipeline import diagnose
from crossover_twin.core.diagnosis.refit import GapModel, descend, gn_local
from crossover_twin.core.diagnosis.settings import DEFAULT, DiagnosisSettings
from crossover_twin.core.diagnosis.uncertainty import LaplaceIntervals
from crossover_twin.core.effects import REGISTRY, Place

FloatArray = NDArray[np.float64]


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
    """The campaign's effect-free null and the add threshold taken from it (:mod:`.evidence`);
    None when the evidence is off or the loop was not automatic."""
    stiffness: LaplaceIntervals | None = None
    """The 90 % interval of each calibrated stiffness (``prob.keys`` order) at the final fit
    (:func:`~.intervals.stiffness_intervals`); None when not computed (``intervals=False``)."""
    hypotheses: dict[str, object] = field(default_factory=dict)
    """The rough-bed against effects comparison of :func:`~.hypotheses.auto_loop` (empty when
    not made)."""
    dynamic: dict[str, object] = field(default_factory=dict)
    """What was chosen of the dynamic correction before the loop ran (``crossover_twin.api``
    ``dynamic_correction``: mode, applied, the misfits with and without); empty when not made."""
    rejected: list[dict[str, object]] = field(default_factory=list)
    """Candidates the auto loop tried and took back because the mean |error| the report shows
    rose after the recalibration (:data:`ERROR_RISE_TOLERANCE`), each with its score, the errors
    before and after, and why the score and that error disagree."""


ERROR_RISE_TOLERANCE = 1e-3
"""Relative rise of the shown mean |error| beyond which an automatically added effect is taken
back (round-off of the recalibration lies below it)."""


def add_evidence(c: Candidate, null: NullDistribution | None, min_score: float) -> dict[str, object]:
    """The ``evidence`` entry of an automatically added effect's record: against the null when
    there is one, else the fixed ``min_score`` rule (a dead-sensor flag always is)."""
    if null is not None and not is_rule(c):
        return null.evidence(c.score)
    why = (
        "dead-sensor flag (its score is the passage count, not a misfit drop): the min_score rule"
        if is_rule(c)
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


def _resized_records(
    records: list[dict[str, object]], void: Void, gap: float, **extra: object
) -> list[dict[str, object]]:
    """Each record of the applied one-bearer ``void`` replaced by a new dict at ``gap`` [m] (with
    ``extra`` keys): the earlier steps' ``effects_added`` keep the value they added. Returns the
    new records."""
    out = []
    for j, rec in enumerate(records):
        if (rec.get("effect"), rec.get("line"), rec.get("side"), rec.get("bearers")) == (
            "void", void.line, void.side, [void.bearer]
        ):
            records[j] = {**rec, "params": {"gap_mm": round(float(gap) * 1e3, 4)}, **extra}
            out.append(records[j])
    return out


def apply_candidate(prob: CalibrationProblem, applied: Applied, c: Candidate) -> None:
    """Add ``c`` to ``applied`` through its effect's :meth:`~crossover_twin.core.effects.base.
    Effect.apply` (a data effect edits ``prob.meas``, a structure edit joins ``prob.model_edits``),
    the refitted gaps of the neighbour voids freed with it taken over, and record it."""
    lay = prob.base.layout
    edit = c.effect.apply(lay, c.place, c.values)
    if edit.measurements is not None:
        prob.meas = edit.measurements(prob.meas)
    if c.nb_gaps:
        vs = list(applied.state.voids)
        for i, g in c.nb_gaps.items():
            _resized_records(applied.records, vs[i], g)
            vs[i] = replace(vs[i], gap=float(g))
        applied.state = replace(applied.state, voids=tuple(vs))
    applied.state = applied.state.merged(edit.state)
    if edit.load_field is not None:
        applied.fields.append(edit.load_field)
    if edit.model_edit is not None:
        prob.model_edits = prob.model_edits + (edit.model_edit,)
    rec = c.as_dict()
    rec.pop("score", None)
    rec.pop("evidence", None)
    applied.records.append(rec)


def recalibrate_local(
    prob: CalibrationProblem,
    theta: FloatArray,
    place: Place,
    max_steps: int = 5,
    settings: DiagnosisSettings = DEFAULT,
) -> MethodResult:
    """Penalised Gauss–Newton on both lines' stiffnesses within ``local_recal_span`` bearers of
    ``place`` (the rest fixed), each step on the last factorisation (Woodbury) and kept only while
    J falls; then one full solve at the result (exact evaluation, new reference factorisation)
    for the failure map. Both lines: a Down 6ft void on a joined bearer continues over the Up
    part's first body across the collar, and the collar couples the two parts."""
    t0 = time.perf_counter()
    n0 = prob.n_full_solves
    idx = local_params(prob, place, span=settings.local_recal_span, both_lines=True)
    th = np.asarray(theta, dtype=np.float64).copy()
    lr = lowrank_max(prob, settings)
    ev = prob.evaluate(th, jac=True, max_lowrank=lr)
    j_cur = objective(prob, ev, th)[0]
    hist = [prob.errors(ev.pred)[0]]
    for _ in range(max_steps if idx.size else 0):
        th_new = gn_local(prob, ev, th, idx)
        ev_new = prob.evaluate(th_new, max_lowrank=lr)
        j_new = objective(prob, ev_new, th_new)[0]
        if not j_new < j_cur - 1e-3 * max(1.0, abs(j_cur)):
            break
        # accepted: its sensitivities for the next step (same point: no new solve)
        ev_new = prob.evaluate(th_new, jac=True, max_lowrank=lr)
        th, ev, j_cur = th_new, ev_new, j_new
        hist.append(prob.errors(ev.pred)[0])
    prob._cache = {}  # the final evaluation is a full solve (and the next reference)
    ev = prob.evaluate(th, max_lowrank=0)
    hist.append(prob.errors(ev.pred)[0])
    atl, ath = _bounds_flags(th)
    return MethodResult(
        "local_gauss_newton", th, ev, hist, prob.n_full_solves - n0, time.perf_counter() - t0, atl, ath
    )


def screen_max(pr: CalibrationProblem, res: MethodResult, settings: DiagnosisSettings = DEFAULT) -> float:
    """The largest misfit score of the first round of :func:`run_loop` on ``pr`` from its baseline
    fit ``res``: the failure map and the diagnosis with ``settings``; −inf when it offers no
    candidate. A dead-sensor flag does not count (its score is a passage count). The statistic of
    the evidence's null."""
    fm = failure_map(pr, res.evaluation, res)
    d = diagnose(pr, res.theta, fm, Applied(), settings)
    return max((c.score for c in d if not is_rule(c)), default=-math.inf)


class _Screen:
    """:func:`screen_max` with fixed settings: the evidence's statistic of one replicate."""

    def __init__(self, settings: DiagnosisSettings) -> None:
        self.settings = settings

    def __call__(self, pr: CalibrationProblem, res: MethodResult) -> float:
        return screen_max(pr, res, self.settings)


def _passes(c: Candidate, null: NullDistribution | None, min_score: float) -> bool:
    """Whether the auto loop adds ``c``: above the null's threshold, or ``min_score`` without one
    (a dead-sensor flag always by ``min_score``)."""
    if null is None or is_rule(c):
        return c.score > min_score
    return null.passes(c.score)


def _rediagnose(
    prob: CalibrationProblem,
    theta: FloatArray,
    fmap: FailureMap,
    applied: Applied,
    settings: DiagnosisSettings,
    null: NullDistribution | None,
) -> list[Candidate]:
    """The loop's diagnosis round: after the baseline and after each addition; the leader's
    evidence gets the null's words."""
    add_at = null.applied if null is not None else settings.min_score
    out = diagnose(prob, theta, fmap, applied, settings, threshold=add_at)
    if null is not None and out and not is_rule(out[0]):
        out[0].evidence += ". " + null.words(out[0].score)
    return out


def _uncertainty(
    prob: CalibrationProblem,
    applied: Applied,
    added: list[Candidate],
    ranking: list[Candidate],
    theta: FloatArray,
    given: bool,
    settings: DiagnosisSettings,
    say: Callable[[str], None],
) -> list[dict[str, object]]:
    """Each added member's interval before it is applied (the diagnosis's frame: the effects so
    far in the problem's state, the member as the extra, the other member held at its value) and,
    when the diagnosis proposed it, its places. A proposed value outside its own interval (the
    profile found one that explains the data better by more than the rise, e.g. a degraded
    collar's grid value where the data say broken) moves to the profile's minimum."""
    out: list[dict[str, object]] = []
    for a in added:
        u: dict[str, object] = {}
        if a.effect.n_params:
            say(f"interval of {a.effect.describe(a.place, a.values)}")
        got = effect_interval(
            prob, applied, a, tuple(b for b in added if b is not a), theta=theta, settings=settings
        )
        if got is not None:
            u["interval"], u["interval_info"] = got
            info = got[1]
            est = info.pop("estimate_si")
            if not given and not info["value_in_interval"]:
                assert isinstance(est, float)
                old = a.effect.describe(a.place, a.values)
                a.values = (est,)
                info["moved_from"] = old
                info["value_in_interval"] = True
                say(
                    f"{old}: the profile's minimum explains the data better; added at "
                    f"{a.effect.describe(a.place, a.values)}"
                )
        if not given:
            u["places"] = effect_places(a, ranking)
        out.append(u)
    return out


@dataclass
class _Snapshot:
    """What an addition changes, to take it back: the effects applied, the problem's
    measurements, state, load field and model edits."""

    applied: Applied
    meas: Measurements
    state: DegradationState
    load_field: Callable[[FloatArray], FloatArray] | None
    model_edits: tuple[ModelEdit, ...]

    @classmethod
    def of(cls, prob: CalibrationProblem, applied: Applied) -> _Snapshot:
        copy = Applied(applied.state, list(applied.fields), list(applied.records))
        return cls(copy, prob.meas, prob.state, prob.load_field, prob.model_edits)

    def restore(self, prob: CalibrationProblem) -> Applied:
        prob.meas, prob.state, prob.load_field = self.meas, self.state, self.load_field
        prob.model_edits = self.model_edits
        return self.applied


def _disagreement(c: Candidate, e_before: float, e_after: float) -> dict[str, object]:
    """The record of a candidate taken back: its score, the shown error before and after, and
    why they disagree."""
    return {
        **{k: v for k, v in c.as_dict().items() if k in ("effect", "line", "bearers", "side", "params")},
        "score": round(c.score, 3),
        "error_before_pct": round(e_before, 4),
        "error_after_pct": round(e_after, 4),
        "why": "the score is a drop of the penalised, sigma-weighted misfit at the local refit (it counts "
        "the stiffness prior and weights each sensor by its spread over passages); the shown error is "
        "the unweighted mean |error| over every sensor after the recalibration, and it rose: the effect "
        "trades error at well-measured sensors for error at others, or the stiffness it replaces "
        "explained the data as well. Not added.",
    }


def _key(c: Candidate) -> tuple[object, ...]:
    return (c.effect.name, c.place.line, c.place.bearers, c.place.side, c.place.detail)


def _next_candidate(
    diag: list[Candidate],
    null: NullDistribution | None,
    min_score: float,
    taken_back: set[tuple[object, ...]],
) -> Candidate | None:
    """The candidate to add: the best data fault of the ranking (a swapped, dead or faulty
    logger) that passes the add rule, else the best candidate if it passes; none taken back.
    A data fault goes first because every physical candidate is scored on the faulty record: a
    swapped pair's misfit, absorbed by the bed, can make a stiffer bearer score above the swap
    (measured with a void and a swap on the crop: a missing pad at the swapped bearer 111, the
    swap 63)."""
    left = [c for c in diag if _key(c) not in taken_back]
    faults = [c for c in left if c.effect.data_effect and _passes(c, null, min_score)]
    if faults:
        return faults[0]
    return left[0] if left and _passes(left[0], null, min_score) else None


def _refitted_gaps(c: Candidate, applied: Applied) -> str:
    """The applied voids whose gap the candidate's refit moved, as the loop prints them."""
    vs0 = applied.state.voids
    return "; ".join(
        f"void {vs0[i].line} {vs0[i].bearer} {vs0[i].side} gap refitted "
        f"{vs0[i].gap * 1e3:.1f} -> {g * 1e3:.1f} mm"
        for i, g in c.nb_gaps.items()
        if abs(g - vs0[i].gap) > 0.05e-3  # what the one-decimal mm print can show
    )


def _recalibrate(
    prob: CalibrationProblem, c: Candidate, added: list[Candidate], theta: FloatArray, st: DiagnosisSettings
) -> MethodResult:
    """The stiffness fit after ``added`` went into the model, started at the candidate's θ."""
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
    if len(prob.keys) > st.local_recal_min_params:
        return recalibrate_local(prob, th_start, where, settings=st)
    # the baseline's prior for every step: the loop's objective J stays the one its scores
    # were computed in
    return bounded_lsq(prob, theta0=th_start, prior=prob.stiffness_prior or "fixed")


JOINT_STEP = "gaps of the added voids refitted together"


def _voids_of(given: list[Candidate]) -> frozenset[tuple[str, int, str]]:
    """The (line, bearer, side) of the voids that the given candidates put into the model."""
    return frozenset(
        (v.line, v.bearer, v.side)
        for c in given
        if not c.effect.data_effect
        for v in c.effect.state(c.place, c.values).voids
    )


def _joint_refit(
    prob: CalibrationProblem,
    applied: Applied,
    base_state: DegradationState,
    theta: FloatArray,
    steps: list[Step],
    st: DiagnosisSettings,
    say: Callable[[str], None],
    given: frozenset[tuple[str, int, str]] = frozenset(),
    with_intervals: bool = True,
) -> MethodResult | None:
    """The loop's last step (``DiagnosisSettings.joint_refit``): the gaps of every void the loop
    added (a ``given`` (line, bearer, side) keeps the value the user gave) and the stiffnesses
    (all of a cropped stretch, those within ``local_recal_span`` bearers of the voids on a whole
    site) in ``joint_steps`` penalised Gauss–Newton steps, then the stiffness recalibrated at
    those gaps. Kept, with the records' gaps updated and a step appended, unless the shown mean
    |error| rises beyond ERROR_RISE_TOLERANCE; None (nothing changed) else, or with fewer than
    two added voids or none to free, or with ``joint_refit`` off. ``with_intervals``: each
    refitted void's profile interval is computed again at the new fit."""
    voids = applied.state.voids
    free = tuple(i for i, v in enumerate(voids) if (v.line, v.bearer, v.side) not in given)
    if not st.joint_refit or len(voids) < 2 or not free:
        return None
    say(f"refitting the gaps of {len(free)} added voids together")
    t1, n1, l1 = time.perf_counter(), prob.n_full_solves, prob.n_lowrank
    e_before = steps[-1].mean_abs_error_pct
    site = len(prob.keys) > st.local_recal_min_params
    where = Place(None, tuple(sorted({v.bearer for v in voids})), None)
    idx = (
        local_params(prob, where, span=st.local_recal_span, both_lines=True)
        if site
        else np.arange(len(prob.keys), dtype=np.int64)
    )
    saved_state, saved_voids, saved_records = prob.state, applied.state, list(applied.records)
    lf = applied.load_field()
    prob.state = without_voids(saved_state, {(voids[i].line, voids[i].bearer, voids[i].side) for i in free})
    try:
        _, th, gaps, _ = descend(
            prob,
            GapModel(prob, applied.state, lf, free, st.lowrank_max_joint),
            np.asarray(theta, dtype=np.float64),
            np.array([voids[i].gap for i in free]),
            idx,
            np.full(len(free), st.gap_scale),
            np.zeros(len(free)),
            np.full(len(free), st.gap_max),
            st.joint_steps,
            st.refit_stop,
        )
    finally:
        prob.state = saved_state
    applied.state = with_gaps(applied.state, free, gaps)
    prob.state = base_state.merged(applied.state)
    res = (
        recalibrate_local(prob, th, where, settings=st)
        if site
        else bounded_lsq(prob, theta0=th, prior=prob.stiffness_prior or "fixed")
    )
    e, rms = prob.errors(res.evaluation.pred)
    if not e <= e_before * (1.0 + ERROR_RISE_TOLERANCE):
        say(f"the joint refit raised the mean |error| {e_before:.2f} -> {e:.2f} %; not kept")
        applied.state, applied.records = saved_voids, saved_records
        prob.state = saved_state
        return None
    changed = []
    for v_old, g in zip((voids[i] for i in free), gaps, strict=True):
        when_added = {"gap_mm_when_added": round(v_old.gap * 1e3, 4)}
        changed += _resized_records(applied.records, v_old, g, joint_refit=when_added)
    if with_intervals:
        _joint_intervals(prob, applied, changed, res.theta, st, say)
    cost = (prob.n_full_solves - n1, time.perf_counter() - t1, prob.n_lowrank - l1)
    steps.append(Step(JOINT_STEP, changed, e, rms, *cost))
    return res


def _joint_intervals(
    prob: CalibrationProblem,
    applied: Applied,
    records: list[dict[str, object]],
    theta: FloatArray,
    st: DiagnosisSettings,
    say: Callable[[str], None],
) -> None:
    """Each refitted void's 90 % profile interval again, at the joint refit's fit: the void out
    of the problem's state and of ``applied`` meanwhile (the frame of an add step), the other
    voids held at their refitted gaps. Written into its record (``interval``, ``interval_info``
    with ``after: joint refit``)."""
    void = REGISTRY["void"]
    for rec in records:
        bearers = rec["bearers"]
        assert isinstance(bearers, list) and len(bearers) == 1
        line, bearer, side = str(rec["line"]), int(bearers[0]), str(rec["side"])
        key = {(line, bearer, side)}
        gap = next(v.gap for v in applied.state.voids if (v.line, v.bearer, v.side) in key)
        c = Candidate(void, Place(line, (bearer,), side), (gap,), math.nan, math.nan, math.nan, theta=theta)
        say(f"interval of {void.describe(c.place, c.values)} after the joint refit")
        saved = prob.state
        prob.state = without_voids(saved, key)
        try:
            rest = Applied(without_voids(applied.state, key), list(applied.fields), list(applied.records))
            got = effect_interval(prob, rest, c, theta=theta, settings=st)
        finally:
            prob.state = saved
        if got is not None:
            info = dict(got[1])
            info.pop("estimate_si", None)
            info["after"] = "joint refit: the other voids at their refitted gaps"
            rec["interval"], rec["interval_info"] = got[0], info


def run_loop(
    prob: CalibrationProblem,
    adds: list[Candidate] | None = None,
    auto: bool = False,
    progress: Callable[[str], None] | None = None,
    settings: DiagnosisSettings = DEFAULT,
    evidence: str | EvidenceSettings | None = None,
    n_bootstrap: int | None = None,
    false_alarm_rate: float | None = None,
    seed: int | None = None,
    intervals: bool = True,
    prior: str = "marginal_likelihood",
) -> LoopResult:
    """Baseline calibration, failure map, diagnosis, effects added one at a time (module docstring).

    ``prior``: the baseline's stiffness prior (:func:`~crossover_twin.core.calibration.problem.
    bounded_lsq`: ``"marginal_likelihood"`` chosen from the data, or ``"fixed"``); every later step
    keeps it. ``settings``: every tunable of the diagnosis and the loop (``min_score``,
    ``max_effects``, ``lookahead``, ``matched``, ``passages``, ...).

    An automatically added effect after whose recalibration the shown mean |error| rises is taken
    back (``LoopResult.rejected`` says why), and the next candidate of the same ranking is tried.

    The add rule of ``auto``: with ``evidence`` on (``"bootstrap"`` or ``"fast"``, or an
    :class:`~.evidence.EvidenceSettings`; None: its default mode) the best candidate is added
    while its score beats the campaign's effect-free null at ``false_alarm_rate`` (default 5 %),
    from ``n_bootstrap`` replicates drawn with ``seed`` (computed once after the baseline), and
    ``min_score`` as a floor; ``"off"``: while it exceeds ``min_score``. Each automatically added
    effect's record gets ``evidence`` (score, threshold, p_value, n_bootstrap, false_alarm_rate,
    method). ``intervals``: each added effect's record gets ``interval`` (with ``interval_info``)
    and, when the diagnosis proposed it, ``places``; the final fit's stiffness intervals are
    ``LoopResult.stiffness``."""
    say = progress or (lambda s: None)
    st = settings
    ev_settings = settings_of(evidence, n_bootstrap, false_alarm_rate, seed)  # checked before any solve
    steps: list[Step] = []
    applied = Applied()
    base_state = prob.state
    t0 = time.perf_counter()
    n0 = prob.n_full_solves
    say("baseline calibration (bounded least squares)")
    res = bounded_lsq(prob, prior=prior)
    e, rms = prob.errors(res.evaluation.pred)
    cost0 = (prob.n_full_solves - n0, time.perf_counter() - t0, prob.n_lowrank)
    steps.append(Step("baseline: trackbed stiffness", [], e, rms, *cost0))
    theta = res.theta
    res0 = res
    fmap = failure_map(prob, res.evaluation, res)
    history = [("baseline", fmap)]
    null: NullDistribution | None = None
    if auto and ev_settings.on:
        say(f"evidence: {ev_settings.replicates} effect-free replicates ({ev_settings.mode})")
        screen_settings = replace(st, refine=ev_settings.refine(st.refine))
        null = null_distribution(
            prob, res0, ev_settings, _Screen(screen_settings), st.min_score, progress=progress
        )
    say("diagnosis")
    diag = _rediagnose(prob, theta, fmap, applied, st, null)
    first_diag = diag
    diagnoses = [diag]
    queue = list(adds or [])
    given_voids = _voids_of(queue)  # the user's voids keep their given gaps
    rejected: list[dict[str, object]] = []
    taken_back: set[tuple[object, ...]] = set()
    while True:
        given = bool(queue)
        nxt = _next_candidate(diag, null, st.min_score, taken_back) if auto and not given else None
        if queue:
            c = queue.pop(0)
        elif nxt is not None and len(applied.records) < st.max_effects:
            c = nxt
        else:
            break
        before = _Snapshot.of(prob, applied)
        e_before, th_before, res_before, fmap_before = steps[-1].mean_abs_error_pct, theta, res, fmap
        t1 = time.perf_counter()
        n1, l1 = prob.n_full_solves, prob.n_lowrank
        refitted = _refitted_gaps(c, applied)
        added = [c] + ([c.partner] if c.partner is not None else [])
        uncertain = (
            _uncertainty(prob, applied, added, diag, theta, given, st, say)
            if intervals
            else [{} for _ in added]
        )
        for a, u in zip(added, uncertain, strict=True):
            apply_candidate(prob, applied, a)
            applied.records[-1].update(u)
            if not given:
                applied.records[-1]["evidence"] = add_evidence(a, null, st.min_score)
        what = " + ".join(a.effect.describe(a.place, a.values) for a in added) + (
            f" ({refitted})" if refitted else ""
        )
        say(f"added {what}; recalibrating")
        prob.state = base_state.merged(applied.state)
        prob.load_field = applied.load_field()
        res = _recalibrate(prob, c, added, theta, st)
        theta = res.theta
        e, rms = prob.errors(res.evaluation.pred)
        if not given and e > e_before * (1.0 + ERROR_RISE_TOLERANCE):
            say(f"{what}: the mean |error| rose {e_before:.2f} -> {e:.2f} %; taken back")
            rejected += [_disagreement(a, e_before, e) for a in added]
            taken_back |= {_key(a) for a in added}
            applied = before.restore(prob)
            theta, res, fmap = th_before, res_before, fmap_before
            continue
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
        if queue or (auto and len(applied.records) < st.max_effects):
            diag = _rediagnose(prob, theta, fmap, applied, st, null)
            diagnoses.append(diag)
    joint = _joint_refit(prob, applied, base_state, theta, steps, st, say, given_voids, intervals)
    if joint is not None:
        res, theta = joint, joint.theta
        fmap = failure_map(prob, res.evaluation, res)
        history.append((steps[-1].name, fmap))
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
        rejected=rejected,
    )
