"""Hidden-effect tests: campaigns from a TRUTH the calibrator never sees (finer mesh, 0.05 m
step, emulated ADXL345 loggers glued 0.15 m from their bearer ends, speed 35-55 m/s and load
±4 % per passage), processed by the site chain, then baseline calibration + diagnosis + the
auto loop on a cropped site.

Every case is judged by the yardstick (``CaseResult.yardstick``): (a) every true effect named,
class, line, side and place within ±1 bearer; (b) nothing else invented; (c) the final mean
|error| within 15 % of the oracle's, the same measurements calibrated with the true degradation
given (``hidden.oracle_error``). The control must get nothing. Where a case cannot pass
honestly the assertion stays and the test is a strict xfail with the measured reason."""

from __future__ import annotations

import warnings

import pytest

from crossover_twin.core.diagnosis.hidden import CASES, ORACLE_TOLERANCE, CaseResult, run_case
from crossover_twin.io.site import load_site

_RESULTS: dict[str, CaseResult] = {}


def result(name: str) -> CaseResult:
    if name not in _RESULTS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            _RESULTS[name] = run_case(CASES[name], load_site("default"))
    return _RESULTS[name]


NAMING_XFAIL: dict[str, str] = {}
ORACLE_XFAIL: dict[str, str] = {}


def _mark(table: dict[str, str], name: str) -> object:
    if name in table:
        return pytest.param(name, marks=pytest.mark.xfail(strict=True, reason=table[name]))
    return name


EFFECT_CASES = [n for n in CASES if n != "control"]


@pytest.mark.parametrize("name", [_mark(NAMING_XFAIL, n) for n in EFFECT_CASES])
def test_pipeline_names_the_hidden_effect_and_place(name: str) -> None:
    r = result(name)
    y = r.yardstick()
    assert y["named"], f"{name}: missed {y['missed']}, the auto loop added {r.found}"
    # nothing invented: every added effect (one record, possibly over several bearers) is one
    # of the expected ones
    assert y["nothing_invented"], f"{name}: invented {y['invented']}"


@pytest.mark.parametrize("name", [_mark(ORACLE_XFAIL, n) for n in CASES])
def test_final_error_within_the_oracles(name: str) -> None:
    r = result(name)
    assert r.oracle_ratio <= 1.0 + ORACLE_TOLERANCE, (
        f"{name}: final mean |error| {r.final_err_pct:.2f} %, oracle {r.oracle_err_pct:.2f} % "
        f"(x{r.oracle_ratio:.2f}); baseline {r.baseline_err_pct:.2f} %"
    )


def test_control_gains_follow_the_loggers_drawn_scale_errors() -> None:
    """The fitted per-sensor gains (prior 1 %) against the campaign's drawn logger gains
    (re-drawn from its seed; never fed in): a positive correlation beyond 2σ of no relation
    (2/√(n−1)), and far smaller than the drawn ones, because the stiffness prior lets the
    stiffness map take most of the scatter."""
    import math

    import numpy as np

    from crossover_twin.analysis.validation.calibration import drawn_logger_gains
    from crossover_twin.core.calibration.problem import GAIN_SIGMA, gain_estimates

    r = result("control")
    meas = r.loop.meas
    v = meas.valid
    truth = np.asarray(drawn_logger_gains("control", meas))
    fit = gain_estimates(meas, r.loop.evaluation.pred, GAIN_SIGMA)
    n = int(v.sum())
    c = float(np.corrcoef(fit[v], truth[v])[0, 1])
    assert c > 2.0 / math.sqrt(n - 1), c
    assert float(np.sqrt(np.mean(fit[v] ** 2))) < 0.5 * float(np.sqrt(np.mean(truth[v] ** 2)))


def test_void_case_final_fit_is_at_the_passage_noise() -> None:
    """Discrepancy principle (χ²/n against the pooled passage noise / √n, gains counted): the
    baseline misses the void, the final fit is at the noise level, so a tighter data weight
    could only fit noise: the final error is judged against the oracle's, not a fixed fall."""
    from crossover_twin.core.calibration.problem import GAIN_SIGMA, discrepancy_of, gain_estimates

    r = result("void_long_bearer")
    m = r.loop.meas

    def chi(pred):  # type: ignore[no-untyped-def]
        return discrepancy_of(m, pred * (1.0 + gain_estimates(m, pred, GAIN_SIGMA)))[0]

    base, final = chi(r.loop.baseline.evaluation.pred), chi(r.loop.evaluation.pred)
    print(f"void case discrepancy chi2/n: baseline {base:.2f}, final {final:.2f}")
    assert final < 2.0, final
    assert base > 2.0 * final, (base, final)


def test_control_invents_nothing() -> None:
    r = result("control")
    assert r.found == [], f"control: the auto loop added {r.found}"
    assert len(r.loop.steps) == 1
    # the stiffness-only baseline explains a sound site to within the model-form floor
    assert r.baseline_err_pct < 3.0, r.baseline_err_pct
