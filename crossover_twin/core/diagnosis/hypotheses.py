"""A rough bed, or effects on a sound one: the two readings of a local softness, compared.

The baseline's stiffness prior is chosen from the data (:mod:`~crossover_twin.core.calibration.prior`).
A cluster of effects (voids under three adjacent long bearers) looks to that choice like a rough
bed: the chosen spread grows until the stiffness alone explains the cluster, and the diagnosis
then finds nothing to add. A sound-bed prior (the fixed 15 % neighbour prior) names the cluster,
but on a truly variable bed it invents effects. Neither prior alone reads both sites right.

:func:`auto_loop` runs the auto loop under the chosen prior (the reading "rough bed"), and, as a
proposal, under the sound-bed prior (the reading "effects"). When the second names physical
effects the first did not, the two readings are compared by their marginal likelihood, each
with its prior chosen from the data (the second's re-chosen with its effects in the model, so
the effects must make the bed smoother to win) and each effect parameter paying the BIC
½ ln n; the effects' reading is kept only when it wins by EVIDENCE_MARGIN (log units). The
comparison is recorded in ``LoopResult.hypotheses``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from crossover_twin.core.calibration.prior import log_evidence_of
from crossover_twin.core.calibration.problem import CalibrationProblem, bounded_lsq, linearised
from crossover_twin.core.diagnosis.loop import LoopResult, run_loop
from crossover_twin.core.effects.base import REGISTRY

EVIDENCE_MARGIN = 3.0
"""Log-evidence margin the effects' reading must win by (e³ ≈ 20 : 1, 'strong')."""


def _physical(loop: LoopResult) -> set[tuple[object, ...]]:
    """(effect, line, bearers, side) of the physical effects a loop added."""
    out: set[tuple[object, ...]] = set()
    for r in loop.applied.records:
        name = str(r["effect"])
        if name in REGISTRY and REGISTRY[name].data_effect:
            continue
        bs = r.get("bearers") or []
        out.add((name, r.get("line"), tuple(bs) if isinstance(bs, list) else (), r.get("side")))
    return out


def _n_params(loop: LoopResult) -> int:
    n = 0
    for r in loop.applied.records:
        eff = REGISTRY.get(str(r["effect"]))
        if eff is not None and not eff.data_effect:
            n += eff.n_params
    return n


def log_evidence_at(prob: CalibrationProblem, theta: np.ndarray) -> float:
    """The linearised log marginal likelihood of ``prob``'s measurements at the fit ``theta``
    under the problem's chosen stiffness prior (every valid sensor counted), NaN without one."""
    chosen = prob.stiffness_prior
    if chosen is None:
        return float("nan")
    ev = prob.evaluate(theta, jac=True)
    lin = linearised(prob, ev, theta, prob.theta_initial(), prob.sigma())
    hyper = {ln: (lp.sigma, lp.length_m) for ln, lp in chosen.lines.items()}
    return float(log_evidence_of(lin, prob.prior_chains(), hyper))


def auto_loop(
    prob: CalibrationProblem,
    progress: Callable[[str], None] | None = None,
    margin: float = EVIDENCE_MARGIN,
    **kw: Any,
) -> LoopResult:
    """The auto loop (``run_loop(prob, auto=True, **kw)``) under the chosen prior, checked
    against the effects a sound-bed prior names (module docstring). ``prob`` is left as the
    returned loop's problem leaves it."""
    say = progress or (lambda s: None)
    origin = prob.fresh()
    loop_a = run_loop(prob, auto=True, progress=progress, **kw)
    say("proposal under the sound-bed prior")
    quick = {k: v for k, v in kw.items() if k not in ("evidence", "intervals")}
    prob_b = origin.fresh()
    loop_b = run_loop(prob_b, auto=True, evidence="off", intervals=False, prior="fixed", **quick)
    new = _physical(loop_b) - _physical(loop_a)
    info: dict[str, object] = {
        "rough_bed": sorted(map(str, _physical(loop_a))),
        "sound_bed_proposal": sorted(map(str, _physical(loop_b))),
        "margin": margin,
    }
    if not new:
        info["kept"] = "rough_bed (the sound-bed prior names nothing more)"
        loop_a.hypotheses = info
        return loop_a
    # the effects' reading with its own prior chosen from the data, the effects in the model
    prob_c = origin.fresh(meas=loop_b.meas, state=origin.state.merged(loop_b.applied.state))
    prob_c.load_field = loop_b.applied.load_field()
    res_c = bounded_lsq(prob_c, theta0=loop_b.theta, prior="marginal_likelihood")
    n = int(prob.meas.valid.sum())
    ev_a = log_evidence_at(prob, loop_a.theta) - 0.5 * _n_params(loop_a) * math.log(max(n, 2))
    ev_c = log_evidence_at(prob_c, res_c.theta) - 0.5 * _n_params(loop_b) * math.log(max(n, 2))
    info.update({"log_evidence_rough_bed": round(ev_a, 3), "log_evidence_effects": round(ev_c, 3)})
    say(f"rough bed {ev_a:.1f} against effects {ev_c:.1f} (log evidence, BIC-penalised)")
    if not (math.isfinite(ev_a) and math.isfinite(ev_c) and ev_c > ev_a + margin):
        info["kept"] = "rough_bed"
        loop_a.hypotheses = info
        return loop_a
    # the effects win: the full loop under the sound-bed prior (its evidence and intervals)
    say("the effects' reading wins: the auto loop under the sound-bed prior")
    prob.state, prob.meas, prob.load_field = origin.state, origin.meas, origin.load_field
    prob.stiffness_prior = None
    loop = run_loop(prob, auto=True, progress=progress, prior="fixed", **kw)
    info["kept"] = "effects (sound-bed prior)"
    loop.hypotheses = info
    return loop
