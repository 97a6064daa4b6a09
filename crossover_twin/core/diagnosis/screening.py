"""Screening: every (effect, place) the failure map offers, scored at the neutral θ.

A candidate is screened at the stiffness the baseline would have without absorbing a local
effect there (:func:`~.objective.neutral`), on the current factorisation (Woodbury where it
changes few springs). One-parameter effects are ranked by a linearised step along one
sensitivity column (:func:`screen_linear`); the leading ``refine`` are then solved exactly over
their grid (:func:`resolve_exact`). Data effects are scored by editing the measurements: a
cess/6ft swap by the misfit drop of exchanging the records, a flagged outlier by excluding it; a
sensor with no usable data where the model expects a clear signal is called dead (a rule, not a
misfit drop).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from crossover_twin.core.calibration.problem import CalibrationProblem, Evaluation
from crossover_twin.core.diagnosis.candidates import NOT_VIABLE, Candidate, with_effect
from crossover_twin.core.diagnosis.context import Round
from crossover_twin.core.diagnosis.objective import neutral, objective, penalty, residual_vector
from crossover_twin.core.diagnosis.settings import DEFAULT, DiagnosisSettings
from crossover_twin.core.effects import Effect, Place
from crossover_twin.core.processing import EXCLUDING_FLAGS

FloatArray = NDArray[np.float64]


def candidate_eval(
    rnd: Round,
    eff: Effect,
    place: Place,
    th: FloatArray,
    vals: tuple[float, ...],
    screen: bool = False,
) -> Evaluation | None:
    """The candidate's evaluation at ``th`` with the effects applied so far; None when it is not
    viable. ``screen``: a speed-dependent field (a weld dip's) may run each passage group at one
    speed node, its median speed (the screening only ranks; the refits use every node)."""
    extra, comb = with_effect(rnd.applied, eff, place, vals, rnd.prob.base.layout)
    if screen and getattr(comb, "speed_dependent", False):
        comb = replace(comb, screening=True)  # type: ignore[type-var]
    try:
        return rnd.prob.evaluate(th, extra=extra, load_field=comb, max_lowrank=rnd.lowrank)
    except NOT_VIABLE:
        return None


def _key(th: FloatArray, eff: Effect, place: Place, vals: tuple[float, ...]) -> bytes:
    return th.tobytes() + repr((eff.name, place, vals)).encode()


def screen_grid(
    rnd: Round, eff: Effect, place: Place, th_n: FloatArray, grid: list[tuple[float, ...]]
) -> Candidate | None:
    """The best of ``grid`` at the neutral θ ``th_n``, each value solved exactly; score =
    J0 − J(value) − p ln n."""
    best: Candidate | None = None
    for vals in grid:
        key = _key(th_n, eff, place, vals)
        if key not in rnd.screened:
            ev = candidate_eval(rnd, eff, place, th_n, vals, screen=True)
            if ev is None:
                continue
            rnd.screened[key] = (residual_vector(rnd.prob, ev, th_n), rnd.prob.errors(ev.pred)[0])
        r, e1 = rnd.screened[key]
        c = Candidate(eff, place, vals, rnd.j0 - float(r @ r) - penalty(rnd.n, eff.n_params), rnd.e0, e1)
        c.theta = th_n
        if best is None or c.score > best.score:
            best = c
    return best


def screen_walk(rnd: Round, eff: Effect, place: Place, th_n: FloatArray, start: float) -> Candidate | None:
    """:func:`screen_grid` over a one-parameter grid by a walk: the grid value nearest ``start``
    and its neighbours, then outwards one value at a time while the best sits at an end of what
    was solved (and that end is not the grid's). The same best value as the whole grid when the
    score is unimodal over it; a value that is not viable counts as solved."""
    grid = sorted(v[0] for v in eff.grid())
    k0 = int(np.argmin([abs(v - start) for v in grid]))
    lo_k, hi_k = max(k0 - 1, 0), min(k0 + 1, len(grid) - 1)
    done: dict[int, Candidate | None] = {}
    while True:
        for k in range(lo_k, hi_k + 1):
            if k not in done:
                done[k] = screen_grid(rnd, eff, place, th_n, [(grid[k],)])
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


def screen_linear(rnd: Round, eff: Effect, place: Place, th_n: FloatArray) -> Candidate | None:
    """Linearised screening of a one-parameter effect: one sensitivity column d = r(p) − r(p0)
    (finite difference from the neutral value p0 to the probe p, the grid's middle value by
    distance from p0), the Gauss–Newton step along it, a* = clip(−d·r0 / d·d, 0, a_max) (a_max:
    the grid's farthest value), and the predicted misfit |r0 + a* d|². Score = J0 − min(predicted,
    exact at the probe) − p ln n; the value p0 + a*(p − p0), or the probe when that was better."""
    spec = eff.params[0]
    p0 = spec.origin
    by_dist = sorted(spec.grid, key=lambda v: abs(v - p0))
    probe = by_dist[len(by_dist) // 2]
    if probe == p0:
        return screen_grid(rnd, eff, place, th_n, eff.grid())
    cp = screen_grid(rnd, eff, place, th_n, [(probe,)])
    if cp is None:
        return None
    r0 = rnd.baseline_residuals(th_n)
    rp = rnd.screened[_key(th_n, eff, place, (probe,))][0]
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
        c.score = rnd.j0 - jl - penalty(rnd.n, eff.n_params)
    return c


def dead_sensors(
    prob: CalibrationProblem, ev: Evaluation, settings: DiagnosisSettings = DEFAULT
) -> list[tuple[int, str]]:
    """Sensors with no usable passage although the model expects a clear signal there: more than
    ``dead_min_m`` and more than ``dead_snr`` × the detector's noise floor (5 × the noise rms of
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
        need = max(settings.dead_min_m, settings.dead_snr * float(floor[i]))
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


def screen_data(rnd: Round, eff: Effect) -> list[Candidate]:
    """A data effect's candidates: each place's measurement edit scored by the misfit drop at the
    round's θ (an exclusion only where the record carries an excluding quality flag: an outlier
    without one is not called a fault), and the dead sensors (score = the passage count)."""
    prob = rnd.prob
    out: list[Candidate] = []
    for place in eff.places(prob.base.layout, rnd.fmap)[:8]:
        if place.detail == "exclude" and place.bearers and place.side is not None:
            i = prob.meas.index(str(place.line), place.bearers[0], place.side)
            if not prob.meas.valid[i]:
                continue  # not fitted already (no usable data, or noise-limited)
            if not set(prob.meas.flags[i]) & EXCLUDING_FLAGS:
                continue
        m2 = eff.edit_measurements(prob.meas, place, ())
        j1, _ = objective(prob, rnd.ev0, rnd.theta, m2)
        y2, v2 = m2.mean(), m2.valid
        e1 = float(np.mean(np.abs(rnd.ev0.pred[v2] - y2[v2]) / y2[v2]) * 100)
        out.append(Candidate(eff, place, (), rnd.j0 - j1 - penalty(rnd.n, 1), rnd.e0, e1))
    for i, why in dead_sensors(prob, rnd.ev0, rnd.settings):
        s = prob.meas.sensors[i]
        place = Place(s.line, (s.bearer,), s.side, "dead")
        c = Candidate(eff, place, (), float(len(prob.meas.passages)), rnd.e0, rnd.e0)
        c.evidence = f"{s.sensor_id}: {why}: dead or detached sensor, excluded (not fitted)"
        out.append(c)
    return out


def screen(rnd: Round, effects: dict[str, Effect]) -> list[Candidate]:
    """Every screened effect at its failure-map places (``max_places`` each), best first."""
    trials: list[Candidate] = []
    lay = rnd.prob.base.layout
    for eff in effects.values():
        if not eff.screened:
            continue
        if eff.data_effect:
            trials.extend(screen_data(rnd, eff))
            continue
        for place in eff.places(lay, rnd.fmap)[: rnd.settings.max_places]:
            th_n = neutral(rnd.prob, rnd.theta, place)
            if rnd.settings.screening == "linear" and eff.n_params == 1 and eff.params[0].continuous:
                sc = screen_linear(rnd, eff, place, th_n)
            else:
                sc = screen_grid(rnd, eff, place, th_n, eff.grid())
            if sc is not None:
                trials.append(sc)
    trials.sort(key=lambda c: -c.score)
    return trials


def resolve_exact(rnd: Round, trials: list[Candidate]) -> None:
    """The leading ``refine`` physical candidates of a linear screening re-solved exactly over
    their grid (the probe reused): the linearised score only decides which are the leading few.
    Taking the Gauss–Newton value itself into the refit let a continuous weld dip outscore the
    grid-valued void the grid screening names; the profile makes the leader's value continuous
    for every effect alike. ``trials`` is re-sorted."""
    if rnd.settings.screening != "linear":
        return
    for c in [t for t in trials if not t.effect.data_effect][: rnd.settings.refine]:
        if not c.linear or c.theta is None:
            continue
        if rnd.settings.screen_walk and c.effect.n_params == 1:
            exact = screen_walk(rnd, c.effect, c.place, c.theta, c.values[0])
        else:
            exact = screen_grid(rnd, c.effect, c.place, c.theta, c.effect.grid())
        if exact is not None:
            c.values, c.score, c.err_after, c.linear = exact.values, exact.score, exact.err_after, False
    trials.sort(key=lambda c: -c.score)
