"""Evidence with a stated false-alarm rate (core/diagnosis/evidence.py): the
order-statistic threshold and the bootstrap p-value on known distributions, the null's noise
model against a synthetic campaign of known noise, and the auto loop's add rule on the hidden
control and void crops (4 passages, ``fast`` evidence), with the reproducibility of the
replicates for a fixed seed."""

from __future__ import annotations

import argparse
import math
import warnings

import numpy as np
import pytest

from crossover_twin.core.calibration.data import Measurements, PassageInfo, SensorRecord
from crossover_twin.core.calibration.problem import CalibrationProblem, bounded_lsq
from crossover_twin.core.diagnosis import DiagnosisSettings, run_loop
from crossover_twin.core.diagnosis.evidence import (
    EvidenceSettings,
    NoiseModel,
    NullDistribution,
    null_distribution,
    order_statistic,
    p_value,
    passage_sigma,
    settings_of,
    simulate,
    threshold_of,
)
from crossover_twin.core.diagnosis.hidden import CASES, CaseCampaign, case_campaign
from crossover_twin.core.diagnosis.objective import objective
from crossover_twin.errors import ConfigError
from crossover_twin.io.site import load_site

# -- the threshold and the p-value ------------------------------------------------------------------


def test_order_statistic_threshold_and_p_value_on_a_known_distribution() -> None:
    m = np.arange(1.0, 40.0)  # B = 39 maxima 1 ... 39, shuffled: the order is irrelevant
    rng = np.random.default_rng(1)
    rng.shuffle(m)
    thr, k, rate = threshold_of(m, 0.05)
    assert (thr, k) == (38.0, 38) and rate == pytest.approx(0.05)  # k = ceil(40 * 0.95)
    assert p_value(38.5, m) == pytest.approx(2 / 40)  # only 39 reaches it, and the campaign
    assert p_value(38.0, m) == pytest.approx(3 / 40)  # ties count against the score
    assert p_value(1e9, m) == pytest.approx(1 / 40)
    assert p_value(-1e9, m) == pytest.approx(1.0)
    # too few replicates for 5 %: the largest, at the rate 1/(B + 1)
    assert threshold_of(np.arange(9.0), 0.05)[0] == 8.0
    assert order_statistic(9, 0.05) == (9, pytest.approx(0.1))
    assert order_statistic(19, 0.05) == (19, pytest.approx(0.05))
    assert order_statistic(99, 0.10) == (90, pytest.approx(0.10))
    # replicates without a candidate (-inf) are the smallest; the floor then rules
    null = NullDistribution("fast", np.full(19, -math.inf), 0.05, -math.inf, 19, 0.05, 10.0, 0, "", 0.0)
    assert null.applied == 10.0 and not null.passes(10.0) and null.passes(10.5)
    assert null.p_value(3.0) == pytest.approx(1 / 20)
    ev = null.evidence(12.0)
    assert ev["p_value"] == pytest.approx(0.05) and ev["threshold"] == 10.0 and ev["n_bootstrap"] == 19


def test_threshold_gives_the_stated_false_alarm_rate() -> None:
    """An effect-free campaign's own maximum, exchangeable with the B replicates', exceeds the
    threshold at the stated rate, and p <= alpha at the same rate (20000 campaigns of a skewed
    continuous statistic; 3 sigma of the binomial)."""
    rng = np.random.default_rng(7)
    n_trials, b = 20000, 39
    draws = rng.gumbel(2.0, 3.0, (n_trials, b + 1))
    for alpha in (0.05, 0.10):
        over = small = 0
        for row in draws:
            thr = threshold_of(row[:b], alpha)[0]
            over += row[b] > thr
            small += p_value(row[b], row[:b]) <= alpha
        tol = 3 * math.sqrt(alpha * (1 - alpha) / n_trials)
        assert abs(over / n_trials - alpha) < tol, (alpha, over / n_trials)
        assert over == small  # the add rule and p <= alpha are the same decision


def test_settings_refuse_bad_values_with_one_line() -> None:
    for kw in ({"mode": "maybe"}, {"n_bootstrap": 0}, {"false_alarm_rate": 1.0}, {"seed": -1}):
        with pytest.raises(ConfigError) as e:
            EvidenceSettings(**kw)  # type: ignore[arg-type]
        assert "\n" not in str(e.value) and "is not allowed" in str(e.value)
    s = settings_of("bootstrap", n_bootstrap=9, false_alarm_rate=0.1, seed=3)
    assert (s.mode, s.replicates, s.false_alarm_rate, s.seed) == ("bootstrap", 9, 0.1, 3)
    assert settings_of("off").replicates == 0 and settings_of(None).replicates == 19
    from crossover_twin.cli import calibrate

    p = argparse.ArgumentParser()
    calibrate.add_arguments(p)
    for bad in (["--evidence", "on"], ["--false-alarm-rate", "0"], ["--n-bootstrap", "-3"]):
        args = p.parse_args(["bag", "--site", "default", "--report", "out", *bad])
        with pytest.raises(ConfigError, match=bad[0]):
            calibrate._evidence_settings(args)


# -- the null's noise model ---------------------------------------------------------------------------


def _synthetic(n_s: int = 40, n_p: int = 12, seed: int = 0) -> tuple[Measurements, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    sensors = tuple(SensorRecord(f"D{i:03d}_cess", "down", i, "cess") for i in range(n_s))
    speeds = rng.uniform(35, 55, n_p)
    passages = tuple(PassageInfo(j, float(v), "t") for j, v in enumerate(speeds))
    base = rng.uniform(0.5e-3, 1.2e-3, n_s)
    pp = base[:, None] * (1.0 + 0.02 * (speeds[None, :] - 45.0) / 10.0)  # a model speed pattern
    s = rng.uniform(0.015e-3, 0.035e-3, n_s)
    peak = pp * (1.0 + rng.normal(0, 0.01, n_s))[:, None] + rng.normal(0, 1, (n_s, n_p)) * s[:, None]
    peak[3, 5] = np.nan  # a record the campaign does not have
    nan = np.full((n_s, n_p), np.nan)
    meas = Measurements(sensors, passages, peak, nan, nan, ((),) * n_s)
    return meas, pp, s


def test_passage_sigma_and_replicates_follow_the_campaign_noise() -> None:
    meas, pp, s = _synthetic()
    est = passage_sigma(meas, pp)
    # each sensor's estimate from 11 deviations: unbiased in the pooled ratio, the model's own
    # per-passage pattern (speeds) taken out (with it left in, the estimate would be ~2x)
    assert np.median(est / s) == pytest.approx(1.0, abs=0.08)
    nm = NoiseModel(pp, s, 0.01, np.isfinite(meas.peak))
    sims = [simulate(meas, nm, np.random.default_rng(b)) for b in range(400)]
    assert all(np.array_equal(np.isfinite(x.peak), np.isfinite(meas.peak)) for x in sims)
    # per-passage noise: the replicates' deviations about the model pattern have the sensor's sigma
    dev = np.array([passage_sigma(x, pp) for x in sims])
    assert np.median(np.mean(dev, axis=0) / s) == pytest.approx(1.0, abs=0.04)
    # the gain: a sensor's mean moves by gain_sigma (relative) beside the noise of its mean
    model_mean = np.nanmean(np.where(np.isfinite(meas.peak), pp, np.nan), axis=1)
    rel = np.array([np.nanmean(x.peak, axis=1) / model_mean for x in sims]) - 1.0
    want = np.sqrt(0.01**2 + (s / pp.mean(axis=1)) ** 2 / 12)
    assert np.median(np.std(rel, axis=0) / want) == pytest.approx(1.0, abs=0.1)


# -- the add rule on the hidden crops -----------------------------------------------------------------

_CC: dict[str, CaseCampaign] = {}


def _problem(name: str) -> CalibrationProblem:
    """A fresh calibrator problem of a hidden case (its campaign run once per session)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        if name not in _CC:
            _CC[name] = case_campaign(CASES[name], load_site("default"))
        return _CC[name].problem(CASES[name])


def _loop(name: str, **kw: object):  # type: ignore[no-untyped-def]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return run_loop(
            _problem(name),
            auto=True,
            settings=DiagnosisSettings(max_effects=CASES[name].max_effects, matched=False),
            **kw,
        )


def test_control_threshold_above_every_candidate_and_nothing_added() -> None:
    loop = _loop("control", evidence="fast", n_bootstrap=19, seed=0)
    null = loop.null
    assert null is not None and null.n_bootstrap == 19 and null.mode == "fast"
    assert "parametric bootstrap (fast)" in null.method and "19 effect-free replicates" in null.method
    assert null.achieved_rate == pytest.approx(0.05) and null.k == 19
    scores = [c.score for d in loop.diagnoses for c in d]
    assert all(sc < null.applied for sc in scores), (null.applied, scores)
    assert loop.applied.records == []


def test_void_is_added_with_the_smallest_p_value() -> None:
    loop = _loop("void_long_bearer", evidence="fast", n_bootstrap=19, seed=0)
    null = loop.null
    assert null is not None
    recs = loop.applied.records
    assert [(r["effect"], r["line"], r["side"]) for r in recs] == [("void", "down", "6ft")]
    assert abs(recs[0]["bearers"][0] - 47) <= 1  # type: ignore[index]
    ev = recs[0]["evidence"]
    assert isinstance(ev, dict)
    assert set(ev) >= {"score", "threshold", "p_value", "n_bootstrap", "false_alarm_rate", "method"}
    # no effect-free replicate screens as high as the void: the smallest p-value 19 replicates give
    assert ev["p_value"] == pytest.approx(1 / 20) and ev["n_bootstrap"] == 19
    assert ev["false_alarm_rate"] == 0.05 and ev["score"] > ev["threshold"] >= 10.0  # type: ignore[operator]
    assert np.all(null.maxima < ev["score"])
    # the step's effects_added (report.json) carries the same record
    assert loop.steps[1].effects_added[0]["evidence"] == ev


def test_bootstrap_is_reproducible_for_a_fixed_seed() -> None:
    """The same seed draws the same replicates (here their refitted misfit, a data-dependent
    statistic of the whole replicate: simulation and baseline refit); another seed others."""
    prob = _problem("void_long_bearer")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        base = bounded_lsq(prob)

        def refit_misfit(pr: CalibrationProblem, res: object) -> float:
            return objective(pr, res.evaluation, res.theta)[0]  # type: ignore[attr-defined]

        runs = [
            null_distribution(prob, base, EvidenceSettings("fast", 3, 0.05, seed), refit_misfit, 10.0).maxima
            for seed in (5, 5, 6)
        ]
    assert np.all(np.isfinite(runs[0]))
    assert np.array_equal(runs[0], runs[1])
    assert not np.allclose(runs[0], runs[2])
    # replicate b does not depend on how many are run
    more = null_distribution(prob, base, EvidenceSettings("fast", 4, 0.05, 5), refit_misfit, 10.0).maxima
    assert np.array_equal(more[:3], runs[0])
