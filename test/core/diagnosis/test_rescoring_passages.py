"""The passage-consistency term in the diagnosis, on hidden-truth campaigns.

* the void case (4 passages): the leading candidate is re-scored with the term; its score is
  the peak score plus the χ² drop minus the larger BIC penalty, the score without the term is
  the score of ``passages=False`` (the mean part of J unchanged), the evidence says it, and the
  void is still named;
* the control: nothing named, and the term at the baseline (the same chain on both sides: a
  systematic per-passage bias of the site chain would show here) stays near its degrees of
  freedom;
* the validation case's cheaper variant (4 passages): load factors and the voided end's
  load elasticity against the campaign truth.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from crossover_twin.analysis.validation.calibration import passage_term_checks, passage_term_run
from crossover_twin.core.calibration.consistency import consistency
from crossover_twin.core.diagnosis import DiagnosisSettings, run_loop
from crossover_twin.core.diagnosis.hidden import CASES, case_problem, run_case
from crossover_twin.io.site import load_site


def _quiet_case(name: str, passages: bool):  # type: ignore[no-untyped-def]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        if passages:
            return run_case(CASES[name], load_site("default"))
        prob = case_problem(CASES[name], load_site("default"), matched=True)
        return run_loop(
            prob, auto=True, settings=DiagnosisSettings(max_effects=CASES[name].max_effects, passages=False)
        )


def test_void_case_rescored_by_the_passage_term() -> None:
    res = _quiet_case("void_long_bearer", True)
    off = _quiet_case("void_long_bearer", False)
    assert res.found == [("void", "down", 47, "6ft")]
    lead = next(c for c in res.loop.diagnoses[0] if not c.effect.data_effect)
    ps = lead.passages
    assert ps is not None
    meas = res.meas
    # the deviation terms, counted independently: valid sensors' own-line usable passages − 1
    v = meas.valid
    n_use = np.sum(np.isfinite(meas.peak) & ~meas.cross_line(), axis=1)
    assert ps.n_terms == int(np.sum(np.where(v & (n_use >= 2), n_use - 1, 0)))
    assert ps.n_passages == 4
    # the data points the peak score counted: the valid sensors and its matched readings (the Up
    # loggers glued near the collar read the Down trains above their floor)
    n = int(v.sum()) + (lead.matched.n_readings if lead.matched is not None else 0)
    pen = lead.effect.n_params * (math.log(n + ps.n_terms) - math.log(n))
    assert lead.score == pytest.approx(ps.before + ps.chi2_ref - ps.chi2_fit - pen, abs=1e-9)
    # the same candidate without the term: the peak score it had before the re-scoring
    lead_off = next(
        c
        for c in off.diagnoses[0]
        if (c.effect.name, c.place) == (lead.effect.name, lead.place) and not c.effect.data_effect
    )
    assert lead_off.passages is None
    assert lead_off.score == pytest.approx(ps.before, abs=1e-6)
    assert "consistent over 4 passages" in lead.evidence
    # the reference term is that of the baseline with σ at least the noise floor (computed here
    # without the baseline's load elasticity, which moves it by ~2e-5 relative)
    ref = consistency(meas, res.loop.baseline.evaluation.per_passage)
    assert ps.chi2_ref == pytest.approx(ref.chi2, rel=1e-4)
    assert ps.sigma >= float(np.nanmedian(np.asarray(meas.noise)))


def test_control_names_nothing_and_its_term_is_near_its_dof() -> None:
    """Measured: χ²/dof 1.13 over 63 dof at 4 passages (1.28 over 189 at 10); a common
    per-passage bias of the chains is absorbed by the load factors, what is left is per
    sensor (D046_cess 10 of the 71). Bound 1.6 = 1.13 + 2.5 × the sampling spread √(2/63)·1.13
    rounded up; a term dominated by a chain bias (as the heavy/light term was, C8) would be
    several times its dof."""
    res = _quiet_case("control", True)
    assert res.found == []
    ev = res.loop.baseline.evaluation
    c = consistency(res.meas, ev.per_passage)
    assert c.dof > 50
    assert 0.6 < c.chi2 / c.dof < 1.6


def test_passage_validation_case_cheap_variant() -> None:
    r = passage_term_run(4)
    checks = passage_term_checks(r)
    assert all(c.passed for c in checks), [(c.name, c.value, c.reference) for c in checks]
    assert r["el_raw"] < 0.9  # the voided end stiffens as its gap closes: elasticity below 1
