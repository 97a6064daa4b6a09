"""One diagnosis round: ranked candidate effects at the calibrated θ, as a staged pipeline.

Score = J(no effect, local stiffness refit) − J(effect at its best value, local stiffness refit)
− p·ln n (:mod:`.objective`; p the effect's parameter count, n the valid sensors: BIC). The
stages, each a module:

1. :func:`~.screening.screen` every effect at the failure map's hot spots (failing sensors, sides
   at the stiffness bound, else the worst residuals), at the neutral θ;
2. :func:`~.screening.resolve_exact` the linearly screened leaders over their grid;
3. :func:`~.refit.refine` the leaders and their references with the local refit;
4. :func:`~.refit.profile_leaders` the leader's parameter with the refit;
5. :func:`~.rescoring.matched_rescore` with the cross-line readings, when the measurements carry
   usable ones;
6. :func:`~.rescoring.passage_rescore` with the passage-consistency term;
7. :func:`~.pairs.pair_candidate` when no single effect clears the threshold (``lookahead``);
8. the evidence sentences (:mod:`.words`).

Every stage takes the round (:class:`~.context.Round`) and the ranking explicitly.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from crossover_twin.core.calibration.failure import FailureMap
from crossover_twin.core.calibration.matched_rows import matched_rows
from crossover_twin.core.calibration.problem import CalibrationProblem
from crossover_twin.core.diagnosis.candidates import Applied, Candidate
from crossover_twin.core.diagnosis.context import Round
from crossover_twin.core.diagnosis.pairs import pair_candidate
from crossover_twin.core.diagnosis.refit import profile_leaders, refine
from crossover_twin.core.diagnosis.rescoring import matched_rescore, passage_rescore
from crossover_twin.core.diagnosis.screening import resolve_exact, screen
from crossover_twin.core.diagnosis.settings import DEFAULT, DiagnosisSettings
from crossover_twin.core.diagnosis.words import decided_words, evidence_words, matched_words, passage_words
from crossover_twin.core.effects import Effect, all_effects

FloatArray = NDArray[np.float64]


def diagnose(
    prob: CalibrationProblem,
    theta: FloatArray,
    fmap: FailureMap,
    applied: Applied,
    settings: DiagnosisSettings = DEFAULT,
    threshold: float | None = None,
    effects: dict[str, Effect] | None = None,
) -> list[Candidate]:
    """Ranked candidates (best first) at the calibrated ``theta`` with the effects ``applied``.

    ``threshold`` (default ``settings.min_score``) is the score an effect must clear this round:
    the look-ahead pair search runs only when no single effect clears it, and the matched
    readings' words say whether they decided it. A dead-sensor flag is a rule (score = its
    passage count). The evaluations the candidates held for the re-scoring are cleared before
    return (an evaluation holds the sweeps: ~10 MB on the full site)."""
    effects = effects or all_effects()
    st = settings
    rnd = Round.start(prob, theta, fmap, applied, st, st.min_score if threshold is None else threshold)
    trials = screen(rnd, effects)
    resolve_exact(rnd, trials)
    refine(rnd, trials)
    profile_leaders(rnd, trials)
    rows = matched_rows(prob.meas, rel=prob.reading_rel) if st.matched else None
    peak_lead: tuple[Candidate, float] | None = None
    if rows is not None:
        peak_lead = matched_rescore(rnd, effects, trials, rows)
        trials.sort(key=lambda c: -c.score)
    if st.passages and st.passage_rescore > 0:
        passage_rescore(rnd, trials)
        trials.sort(key=lambda c: -c.score)
    best_single = max((t.score for t in trials if not t.effect.data_effect), default=-math.inf)
    if st.lookahead and best_single <= rnd.threshold:
        pc = pair_candidate(rnd, [t for t in trials if not t.effect.data_effect and np.isfinite(t.j_fit)])
        if pc is not None:
            trials.append(pc)
            trials.sort(key=lambda c: -c.score)
    for c in trials:
        if not c.evidence:
            c.evidence = evidence_words(c, fmap, rnd.n)
            if c.matched is not None:
                c.evidence += ". " + matched_words(c, rnd.n)
            if c.passages is not None:
                c.evidence += ". " + passage_words(c)
    lead = next((t for t in trials if not t.effect.data_effect), None)
    if rows is not None and lead is not None and lead.matched is not None:
        lead.evidence += ". " + decided_words(lead, peak_lead, rnd.threshold)
    for c in trials:
        c.fit_eval = c.ref_eval = None
    return trials
