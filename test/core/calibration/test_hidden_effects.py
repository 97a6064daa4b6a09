"""Hidden-effect tests (issue 7): campaigns from a TRUTH the calibrator never sees (finer mesh,
0.05 m step, emulated ADXL345 loggers, speed 35-55 m/s and load ±4 % per passage), processed
by the site chain, then baseline calibration + diagnosis + the auto loop on a cropped site.

Asserted per case: the auto loop adds the right effect at the right place, nothing else; the
control gets nothing; the mean absolute error falls at least 3x from the baseline. Where a case
cannot pass honestly the assertion stays and the test is a strict xfail with the measured
reason (see docs/decisions.md C9 and the S3-CALIB section). The plain-sleeper void falls x3.09
(1.89 % -> 0.61 %) since the event speeds and the 1.5 m crop-end ramp; x3.08 (1.84 -> 0.60 %) with
the per-sensor gains (S5-FLOOR). The reported errors count the fitted gains as part of the model
(``CalibrationProblem.errors``). ``run_case`` builds the matched readings and the diagnosis
re-scores its leading candidates with the cross-line ones (S6-JOINT): only the two-line cases
(broken joint, soft Up bed) have usable ones. The soft Up bed falls x3.33 since it runs 14
passages (7 per line) like the broken joint (decision S7-SOFT: at 4, each line's sensors had 2)."""

from __future__ import annotations

import warnings

import pytest

from crossover_twin.core.calibration.hidden import CASES, CaseResult, run_case
from crossover_twin.io.site import load_site

_RESULTS: dict[str, CaseResult] = {}


def result(name: str) -> CaseResult:
    if name not in _RESULTS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            _RESULTS[name] = run_case(CASES[name], load_site("default"))
    return _RESULTS[name]


_JOINT = (
    "named since S6-JOINT at 14 passages (7 Down + 7 Up; the diagnosis re-scores its candidates "
    "with the cross-line matched readings, read below the detector floor at the known axle times), "
    "but the error cannot fall x3: the broken collar's own-line change (Down 47 6ft +6.6 %, Up 47 "
    "6ft +2.4 %, neighbours 1-2 %) is absorbed by the baseline's local softening, so the baseline "
    "already fits the peaks to their noise (S4-CALIBID: J = 12.17 over 44 sensors at 4 passages, "
    "data chi2 10.1; no residual beyond |z| 1.5). Measured at 14 passages (seed 3): baseline "
    "1.05 % -> 1.00 % with the joint (x1.05); its score 17.2 is the chi2 drop of the 252 cross-line "
    "readings near it (207.9 -> 184.8) less the penalty (ln 352), the peaks' J falling by only 0.1; at 20 "
    "passages 0.85 % -> 0.87 % (x0.98, score 40.2). What the joint explains is the cross-line "
    "readings (0.01 mm per passage against sigma 0.011-0.019 mm), which the mean |error| of the "
    "peaks does not count"
)
_ALIAS = (
    "S6-FLOOR: what is left of the floor with ideal devices (0.49 %) is aliasing in the emulated "
    "loggers, not the comparison (the calibrator chain on the truth's exact motion: 0.03 %): their "
    "2nd-order anti-alias filter at ODR/2 (an assumption, MemsParams.antialias_order) folds the rail's "
    "400/800 Hz content into the band, random per passage; with an 8th-order filter every case "
    "clears x3 with the same names (void x3.21, soft Up x3.32, control 0.80 %), so whether the "
    "site's ADXL345 filters that steeply decides it; modelling the aliasing would need each "
    "logger's clock to a fraction of the 2.5 ms sample (offsets sigma 5 ms; from the matched "
    "readings 1.2 ms: x2.28)"
)
_FLOOR = (
    "the effect is found, but the error floor of this cropped site is more than a third of the "
    "baseline error: control after calibration 0.92 % (4 passages; 0.90 % with 10, so not MEMS "
    "noise), of which the loggers' own scale error (1 % sigma) and tilt give 0.20 and bias/clock "
    "0.18 (control 0.54 % with ideal devices): a per-sensor gain no model parameter can tell from "
    "the bearer's own stiffness. Event speeds and the 1.5 m crop-end ramp (S3-CALIB) brought it "
    "from x1.85 to"
)
NAMING_XFAIL: dict[str, str] = {}
FALL_XFAIL: dict[str, str] = {
    "broken_joint": _JOINT,
    "void_long_bearer": _FLOOR
    + " x2.49 (2.26 % -> 0.91 %), and the void spread in metres (S4-CH6) to x2.70 (2.41 % -> 0.89 %, "
    "control 0.96 %). S4-CALIBID: a tighter data weight does not reach x3 either (model-form floor "
    "1.5 % / 1 % with a 5 um absolute floor: x2.76 / x2.90, control 0.79 / 0.71 %). S5-FLOOR: "
    "per-sensor gains as nuisance parameters (prior 1 %, the loggers' stated residual) give "
    "2.33 -> 0.85 % (x2.75, control 0.91 %; prior 0.5x / 2x: x2.71 / x2.91; track model alone, gains "
    "not counted, 2.45 -> 0.90 %, x2.72): the smoothness prior lets the stiffness map take most of "
    "the sensor scatter (fitted gains rms 0.07 % against the drawn 1.1 %). Discrepancy principle "
    "(chi2/n against the pooled passage noise, 0.031 mm per passage): baseline 11.8, final 0.66, "
    "control 0.94 (session 4's weights: 1.07), so the final fit is already at the noise; with no "
    "model-form floor x2.97 at chi2/n 0.39 (control 0.45), i.e. fitting noise. " + _ALIAS,
}


def _mark(table: dict[str, str], name: str) -> object:
    if name in table:
        return pytest.param(name, marks=pytest.mark.xfail(strict=True, reason=table[name]))
    return name


EFFECT_CASES = [n for n in CASES if n != "control"]


@pytest.mark.parametrize("name", [_mark(NAMING_XFAIL, n) for n in EFFECT_CASES])
def test_pipeline_names_the_hidden_effect_and_place(name: str) -> None:
    r = result(name)
    for e in r.case.expect:
        assert r.named(e), f"{name}: expected {e}, the auto loop added {r.found}"
    # nothing invented: every added effect (one record, possibly over several bearers) is one
    # of the expected ones
    assert not r.invented(), f"{name}: invented {r.invented()}"


@pytest.mark.parametrize("name", [_mark(FALL_XFAIL, n) for n in EFFECT_CASES])
def test_error_falls_three_times_from_the_baseline(name: str) -> None:
    r = result(name)
    assert r.error_ratio >= 3.0, (
        f"{name}: mean |error| {r.baseline_err_pct:.2f} % -> {r.final_err_pct:.2f} % (x{r.error_ratio:.2f})"
    )


def test_control_gains_follow_the_loggers_drawn_scale_errors() -> None:
    """The fitted per-sensor gains (prior 1 %, decision S5-FLOOR) against the campaign's drawn
    logger gains (re-drawn from its seed; never fed in): a positive correlation beyond 2σ of
    no relation (2/√(n−1)), and far smaller than the drawn ones, because the smoothness prior
    (15 % between neighbours) lets the stiffness map take most of the scatter."""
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
    baseline misses the void (measured 11.8), the final fit is at the noise level (0.66), so a
    tighter data weight could only fit noise; this is why the ×3 fall is not forced (FALL_XFAIL)."""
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
