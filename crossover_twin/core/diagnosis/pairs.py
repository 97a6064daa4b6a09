"""Two interacting effects added together: the look-ahead when no single effect clears the
threshold.

The single-effect scores of neighbouring effects are not additive: each one alone is partly
absorbed by the stiffness map and by the other's unexplained residual. The two best candidate
places (refined singles, at most ``pair_span`` bearers apart, up to two effect types each) are
fitted jointly (:func:`joint_refit`; applied voids next to them have their gaps refitted too),
and the best pair is scored as its weaker member's evidence given the other:
min over members of J(other alone, same refit) − J(pair) − p ln n. A pair is only added when
each of its effects, with the other present, clears the same threshold as a single effect.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from crossover_twin.core.calibration.problem import Evaluation
from crossover_twin.core.diagnosis.candidates import NOT_VIABLE, Applied, Candidate
from crossover_twin.core.diagnosis.context import Round
from crossover_twin.core.diagnosis.objective import local_params, neutral, penalty, with_gaps, without_voids
from crossover_twin.core.diagnosis.refit import descend
from crossover_twin.core.effects import Place

FloatArray = NDArray[np.float64]


class _JointModel:
    """The model with the applied voids ``free`` at trial gaps and ``members`` at trial values
    (the parameter vector: the gaps first, then one value per member)."""

    def __init__(self, rnd: Round, members: list[Candidate], free: tuple[int, ...]) -> None:
        self.rnd, self.members, self.free = rnd, members, free

    def __call__(self, th: FloatArray, q: FloatArray, jac: bool = False) -> Evaluation:
        applied, lay, nf = self.rnd.applied, self.rnd.prob.base.layout, len(self.free)
        st = with_gaps(applied.state, self.free, q[:nf])
        fields = list(applied.fields)
        for k, m in enumerate(self.members):
            val = (float(q[nf + k]),)
            st = st.merged(m.effect.state(m.place, val))
            lf = m.effect.load_field(lay, m.place, val)
            if lf is not None:
                fields.append(lf)
        comb = Applied(st, fields).load_field()
        return self.rnd.prob.evaluate(
            th, jac=jac, extra=st, load_field=comb, max_lowrank=self.rnd.settings.lowrank_max_joint
        )


def joint_refit(
    rnd: Round,
    members: list[Candidate],
    values: list[float],
    free: tuple[int, ...],
    idx: NDArray[np.int64],
    start: FloatArray,
) -> tuple[float, FloatArray, Evaluation, list[float], list[float]]:
    """Penalised Gauss–Newton on the stiffnesses ``idx``, the one continuous parameter of each of
    ``members`` (starting at ``values``) and the gaps of the applied voids ``free`` (indices into
    ``applied.state.voids``), ``gn_steps`` steps kept while J falls. Returns J, θ, the
    evaluation, the members' values and the free gaps."""
    st, applied, prob = rnd.settings, rnd.applied, rnd.prob
    nf = len(free)
    p = np.array([applied.state.voids[i].gap for i in free] + list(values), dtype=np.float64)
    scale = np.array(
        [st.gap_scale] * nf + [(m.effect.params[0].hi - m.effect.params[0].lo) / 10.0 for m in members]
    )
    lo = np.array([0.0] * nf + [m.effect.params[0].lo for m in members])
    hi = np.array([st.gap_max] * nf + [m.effect.params[0].hi for m in members])
    saved = prob.state
    voids = applied.state.voids
    prob.state = without_voids(saved, {(voids[i].line, voids[i].bearer, voids[i].side) for i in free})
    try:
        j_cur, th, p, ev = descend(
            prob,
            _JointModel(rnd, members, free),
            start.copy(),
            p,
            idx,
            scale,
            lo,
            hi,
            st.gn_steps,
            st.refit_stop,
        )
    finally:
        prob.state = saved
    return j_cur, th, ev, [float(x) for x in p[nf:]], [float(x) for x in p[:nf]]


def pair_candidate(rnd: Round, refined: list[Candidate]) -> Candidate | None:
    """The best pair of the two leading candidate places of ``refined`` (module docstring), or
    None when there is no such pair."""
    prob, applied, st = rnd.prob, rnd.applied, rnd.settings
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
    if la != lb or min(abs(x - y) for x in ba for y in bb) > st.pair_span:
        return None
    union = Place(la, tuple(sorted(set(ba) | set(bb))), None)
    idx = local_params(prob, union)
    if idx.size == 0:
        return None
    free = tuple(
        i
        for i, v in enumerate(applied.state.voids)
        if v.line == la and any(abs(v.bearer - b) <= st.nb_span for b in union.bearers)
    )
    start = neutral(prob, neutral(prob, rnd.theta, places[keys[0]][0].place), places[keys[1]][0].place)
    Fit = tuple[float, FloatArray, Evaluation, list[float], list[float]]
    best: tuple[float, Candidate, Candidate, Fit] | None = None
    for a in places[keys[0]]:
        for b in places[keys[1]]:
            try:
                r = joint_refit(rnd, [a, b], [a.values[0], b.values[0]], free, idx, start)
            except NOT_VIABLE:
                continue
            if best is None or r[0] < best[0]:
                best = (r[0], a, b, r)
    if best is None:
        return None
    jp, a, b, (_, thp, evp, vals, gaps) = best
    try:
        # each member alone, the other removed, from the pair's fit (same refit, same freedom)
        ja = joint_refit(rnd, [a], [vals[0]], free, idx, thp)[0]
        jb = joint_refit(rnd, [b], [vals[1]], free, idx, thp)[0]
        jr = joint_refit(rnd, [], [], free, idx, rnd.theta)[0]
    except NOT_VIABLE:
        return None
    j0 = rnd.j0
    pen = penalty(rnd.n, 1)
    cond_a, cond_b = jb - jp - pen, ja - jp - pen  # a given b, b given a
    err = prob.errors(evp.pred)[0]
    partner = Candidate(b.effect, b.place, (vals[1],), cond_b, a.err_before, err)
    c = Candidate(a.effect, a.place, (vals[0],), min(cond_a, cond_b), a.err_before, err)
    c.partner, c.theta = partner, thp
    c.j_ref, c.j_fit = min(j0, jr), jp
    c.nb_gaps = dict(zip(free, gaps, strict=True))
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
