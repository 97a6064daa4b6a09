"""Re-scoring the leading candidates with data the stiffness objective does not hold.

* **Cross-line matched readings** (:func:`matched_rescore`): each sensor's reading under the other
  line's trains at known axle times (:mod:`~crossover_twin.core.calibration.matched_rows`), below
  the detector's floor, 0.01–0.05 mm against σ 0.011–0.019 mm per passage. One model reading costs
  ~2.3 ms, so they are not in the stiffness objective; they are added to a candidate's and its
  reference's local refit as extra rows. They are what names a broken collar, whose own-line
  signature the baseline's stiffness map absorbs.
* **Passage consistency** (:func:`passage_rescore`): the χ² of each sensor's per-passage deviations
  from its own mean against the model's (one load factor per passage;
  :mod:`~crossover_twin.core.calibration.consistency`), orthogonal to the mean part of J.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from crossover_twin.core.calibration.consistency import Consistency, consistency
from crossover_twin.core.calibration.matched_rows import MatchedRows
from crossover_twin.core.calibration.problem import CalibrationProblem, Evaluation
from crossover_twin.core.degradation import DegradationState
from crossover_twin.core.diagnosis.candidates import (
    NOT_VIABLE,
    Candidate,
    MatchedScore,
    PassageScore,
    with_effect,
)
from crossover_twin.core.diagnosis.context import Round
from crossover_twin.core.diagnosis.objective import (
    local_params,
    lowrank_max,
    neutral,
    penalty,
    residual_vector,
    without_voids,
)
from crossover_twin.core.diagnosis.refit import local_refit, neighbour_voids
from crossover_twin.core.diagnosis.screening import candidate_eval
from crossover_twin.core.diagnosis.settings import DEFAULT
from crossover_twin.core.effects import Effect, Place

FloatArray = NDArray[np.float64]


def _screen_with_readings(
    rnd: Round,
    rows: MatchedRows,
    n_all: int,
    eff: Effect,
    place: Place,
    mk: NDArray[np.bool_],
    grid: list[tuple[float, ...]] | None = None,
) -> Candidate | None:
    """The best value of ``grid`` (default the effect's) at ``place`` by J + χ² of the readings
    ``mk`` at the neutral θ, no refit; score = that drop against no effect at the same θ −
    penalty over ``n_all`` data."""
    prob = rnd.prob
    th_n = neutral(prob, rnd.theta, place)
    ev_n = prob.evaluate(th_n, extra=rnd.applied.state, load_field=rnd.lf0, max_lowrank=rnd.lowrank)
    r_n = residual_vector(prob, ev_n, th_n)
    base = float(r_n @ r_n) + rows.chi2(prob, ev_n, mk)
    best: Candidate | None = None
    for vals in eff.grid() if grid is None else grid:
        ev = candidate_eval(rnd, eff, place, th_n, vals)
        if ev is None:
            continue
        r = residual_vector(prob, ev, th_n)
        drop = base - float(r @ r) - rows.chi2(prob, ev, mk)
        c = Candidate(eff, place, vals, drop - penalty(n_all, eff.n_params), rnd.e0, prob.errors(ev.pred)[0])
        c.theta = th_n
        if best is None or c.score > best.score:
            best = c
    return best


def _joint_proposals(
    rnd: Round, effects: dict[str, Effect], rows: MatchedRows, n_all: int, known: set[tuple[object, ...]]
) -> list[Candidate]:
    """Connections at the ``matched_joints`` joints with the largest screening drop of J + χ²
    near the joint (each joint first at the grid's farthest value from an intact collar, the
    best few then over the whole grid), each followed by its competitor at the same place: a
    void under the bearer's Down 6ft end (the own-line signature a void also gives), screened
    unless its (effect, line, bearers, side) is ``known`` already (that trial is then re-scored)."""
    conn, void = effects.get("connection"), effects.get("void")
    st = rnd.settings
    if conn is None or st.matched_joints <= 0:
        return []
    spec = conn.params[0]
    far: list[tuple[float, ...]] = [(max(spec.grid, key=lambda v: abs(v - spec.origin)),)]
    props = []
    for b in rnd.prob.base.layout.joints():
        mk = rows.near((b,), st.matched_screen_near)
        if not mk.any():
            continue
        c = _screen_with_readings(rnd, rows, n_all, conn, Place("down", (b,), None), mk, far)
        if c is not None:
            props.append(c)
    props.sort(key=lambda c: -c.score)
    out: list[Candidate] = []
    for c0 in props[: st.matched_joints]:
        mk = rows.near(c0.place.bearers, st.matched_screen_near)
        c = _screen_with_readings(rnd, rows, n_all, conn, c0.place, mk) or c0
        c.screen_score = c.score
        out.append(c)
        if void is None:
            continue
        vp = Place("down", c.place.bearers, "6ft")
        if ("void", "down", vp.bearers, "6ft") in known:
            out.append(Candidate(void, vp, (), math.nan, rnd.e0, rnd.e0))  # stands for the known trial
            continue
        try:
            rnd.prob.meas.index("down", vp.bearers[0], "6ft")
        except KeyError:
            continue
        vc = _screen_with_readings(rnd, rows, n_all, void, vp, rows.near(vp.bearers, st.matched_screen_near))
        if vc is not None:
            vc.screen_score = vc.score
            out.append(vc)
    return out


def matched_rescore(
    rnd: Round, effects: dict[str, Effect], trials: list[Candidate], rows: MatchedRows
) -> tuple[Candidate, float] | None:
    """Re-score candidates with the cross-line matched readings as extra data rows.

    Each re-scored candidate and its no-effect reference get the local refit on both lines'
    stiffnesses within ``matched_span`` bearers, then the readings' χ² near the place
    (``matched_near``) at each refitted θ:

        score = (J_ref + χ²_ref) − (J_fit + χ²_fit) − p ln(n + n_readings)

    Re-scored: the leading ``matched_rescore`` physical candidates, and the joint proposals of
    :func:`_joint_proposals` (a proposal at the place of an existing trial re-scores that trial).
    Candidates are updated in place or appended to ``trials``. Returns the peak-only leader and
    its score."""
    prob, st = rnd.prob, rnd.settings
    phys = [t for t in trials if not t.effect.data_effect]
    peak_lead = (phys[0], phys[0].score) if phys else None
    n_all = rnd.n + rows.n
    todo: list[Candidate] = [t for t in phys if np.isfinite(t.j_fit)][: st.matched_rescore]
    have = {
        (t.effect.name, t.place.line, t.place.bearers, t.place.side): t for t in phys if t.partner is None
    }
    for c in _joint_proposals(rnd, effects, rows, n_all, set(have)):
        key = (c.effect.name, c.place.line, c.place.bearers, c.place.side)
        if key not in have:
            trials.append(c)
            have[key] = c
        old = have[key]
        if not any(t is old for t in todo):
            todo.append(old)
    refs: dict[bytes, tuple[float, float, Evaluation]] = {}
    for c in todo:
        place = c.place
        idx = local_params(prob, place, span=st.matched_span, both_lines=True)
        if idx.size == 0:
            continue
        mk = rows.near(place.bearers, st.matched_near)
        free = neighbour_voids(rnd, place)
        extra, comb = with_effect(rnd.applied, c.effect, place, c.values, prob.base.layout)
        try:
            rkey = idx.tobytes() + repr(free).encode() + mk.tobytes()
            if rkey not in refs:
                r = local_refit(rnd, rnd.applied.state, rnd.lf0, idx, rnd.theta, free)
                cands = [
                    (r.j, rows.chi2(prob, r.ev, mk), r.ev),
                    (rnd.j0, rows.chi2(prob, rnd.ev0, mk), rnd.ev0),
                ]
                refs[rkey] = min(cands, key=lambda t: t[0] + t[1])
            jr, xr, ev_r = refs[rkey]
            fit = local_refit(rnd, extra, comb, idx, c.theta if c.theta is not None else rnd.theta, free)
            xf = rows.chi2(prob, fit.ev, mk)
        except NOT_VIABLE:
            continue
        peak = c.score if c in phys and np.isfinite(c.j_fit) else math.nan
        c.matched = MatchedScore(peak, xr, xf, int(np.count_nonzero(mk)), rows.n)
        c.score = (jr + xr) - (fit.j + xf) - penalty(n_all, c.effect.n_params)
        c.j_ref, c.j_fit = jr + xr, fit.j + xf
        c.err_after, c.theta, c.linear, c.fit_eval = prob.errors(fit.ev.pred)[0], fit.theta, False, fit.ev
        c.ref_eval = ev_r
        if free:
            c.nb_gaps = dict(zip(free, fit.gaps, strict=True))
    return peak_lead


class FreshField:
    """A load field that is a new object (so the problem's evaluation store, which compares load
    fields by identity, never mixes the scaled-load evaluation with a nominal one) and applies
    ``f`` as it would (factor 1 where ``f`` is None; ``rail_side`` kept)."""

    def __init__(self, f: Callable[[FloatArray], FloatArray] | None) -> None:
        self.f = f
        self.rail_side = getattr(f, "rail_side", None)

    def __call__(self, x: FloatArray) -> FloatArray:
        return np.ones_like(x) if self.f is None else np.asarray(self.f(x), dtype=np.float64)


def elasticity(
    prob: CalibrationProblem,
    ev: Evaluation,
    theta: FloatArray,
    extra: DegradationState,
    comb: Callable[[FloatArray], FloatArray] | None,
    step: float = DEFAULT.pass_load_step,
    max_lowrank: int | None = None,
) -> FloatArray:
    """(n_sensor,) -, the model's load elasticity of each sensor's processed peak at ``theta``
    with ``extra``/``comb``: ln(p(1 + step)/p(1))/ln(1 + step), every axle load of every train
    scaled (one more evaluation); NaN where not defined. 1 on a linear support, 0.81 at a voided
    end whose gap closes under the train (void 2.5 mm at Down 47 6ft on the crop)."""
    saved = prob.trains
    prob.trains = {k: t.scaled(1.0 + step) for k, t in saved.items()}
    try:
        ev2 = prob.evaluate(
            theta,
            extra=extra,
            load_field=FreshField(comb),
            max_lowrank=lowrank_max(prob) if max_lowrank is None else max_lowrank,
        )
    finally:
        prob.trains = saved
    with np.errstate(all="ignore"):
        el = np.log(ev2.pred / ev.pred) / math.log(1.0 + step)
    return np.asarray(np.where(np.isfinite(el), el, np.nan), dtype=np.float64)


def _passage_todo(trials: list[Candidate], n_rescore: int) -> list[Candidate]:
    """The refitted physical singles to re-score: the leading ``n_rescore``, and every other at one
    of their places (the same line and bearer: a void and a weld dip there are ranked by the same
    evidence)."""
    phys = [t for t in trials if not t.effect.data_effect and t.partner is None]
    done = [t for t in phys if np.isfinite(t.j_fit) and t.theta is not None]
    todo = done[:n_rescore]
    for t in done[n_rescore:]:
        if any(
            t.place.line == c.place.line and set(t.place.bearers) & set(c.place.bearers)
            for c in todo[:n_rescore]
        ):
            todo.append(t)
    return todo


def passage_rescore(rnd: Round, trials: list[Candidate]) -> Consistency | None:
    """Re-score the leading physical candidates with the passage-consistency term:

        score += (X_ref − X_fit) − [p ln(n' + n_terms) − p ln n']

    X the χ² of :func:`~crossover_twin.core.calibration.consistency.consistency` (with the model's
    load elasticity when ``passage_elasticity``) at the candidate's reference (the model its
    ``j_ref`` came from; the round's start where none is kept, which also sets σ for every
    candidate) and at its local refit; n' the data count of its score so far. The mean part of J
    is unchanged. Returns the reference's term (None when the campaign has no deviation terms)."""
    prob, st = rnd.prob, rnd.settings
    use_el = st.passage_elasticity
    el0 = (
        elasticity(prob, rnd.ev0, rnd.theta, rnd.applied.state, rnd.lf0, st.pass_load_step)
        if use_el
        else None
    )
    ref = consistency(prob.meas, rnd.ev0.per_passage, el0)
    if ref.n_terms == 0:
        return None
    sid = [s.sensor_id for s in prob.meas.sensors]
    for c in _passage_todo(trials, st.passage_rescore):
        assert c.theta is not None
        extra, comb = with_effect(rnd.applied, c.effect, c.place, c.values, prob.base.layout)
        saved = prob.state
        if c.nb_gaps:
            # the refit's model: the neighbour voids at their refitted gaps (out of the problem's
            # own state meanwhile: coinciding voids take the larger gap)
            vs = list(extra.voids)
            keys = set()
            for i, g in c.nb_gaps.items():
                v = rnd.applied.state.voids[i]
                keys.add((v.line, v.bearer, v.side))
                vs = [replace(w, gap=float(g)) if w == v else w for w in vs]
            extra = replace(extra, voids=tuple(vs))
            prob.state = without_voids(saved, keys)
        try:
            ev = c.fit_eval
            if ev is None:
                ev = prob.evaluate(c.theta, extra=extra, load_field=comb, max_lowrank=st.lowrank_max_joint)
            el = (
                elasticity(prob, ev, c.theta, extra, comb, st.pass_load_step, st.lowrank_max_joint)
                if use_el
                else None
            )
        except NOT_VIABLE:
            continue
        finally:
            prob.state = saved
        fit = consistency(prob.meas, ev.per_passage, el, sigma=ref.sigma, mask=ref.mask)
        own = ref
        if c.ref_eval is not None and c.ref_eval is not rnd.ev0:
            # the reference of this score: the same local refit without the candidate (its
            # stiffness change moves the chain's per-passage pattern too); σ stays the round's
            el_r = el0
            if use_el:
                try:
                    el_r = elasticity(
                        prob, c.ref_eval, c.ref_eval.theta, rnd.applied.state, rnd.lf0, st.pass_load_step
                    )
                except NOT_VIABLE:
                    pass
            own = consistency(prob.meas, c.ref_eval.per_passage, el_r, sigma=ref.sigma, mask=ref.mask)
        n_prev = rnd.n + (c.matched.n_readings if c.matched is not None else 0)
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
