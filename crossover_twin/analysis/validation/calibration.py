"""Verification of the calibrator and diagnosis.

* least squares against the thesis iterative method (Fig. 5.7) on the SAME hidden-truth
  campaign (cropped site, control): lower error, fewer full solves;
* hidden-effect recovery: each case of :mod:`crossover_twin.core.diagnosis.hidden` — the
  reference is the hidden truth itself (effect, place), which the calibrator never sees;
  the final error against the oracle's (the same measurements calibrated with the truth given);
* the control: nothing added;
* the sensor-array speed estimate on a cropped and on the full site, against the campaign's
  known speed (the crop-end load taper biased it by 19 % on the crop).

All cases run a campaign and the auto loop (~15-100 s each): they are ``slow``; the tests
(test/core/diagnosis/test_hidden.py) run the same cases.
"""

from __future__ import annotations

import warnings
from typing import Any

from crossover_twin.analysis.validation import Check, case
from crossover_twin.core.diagnosis.hidden import CASES, ORACLE_TOLERANCE, SLOW_CASES, crop_for, run_case

AREA = "calibration"


def _site():  # type: ignore[no-untyped-def]
    from crossover_twin.io.site import load_site

    return load_site("default")


def _campaign_meas(lay, truth_state, down, n_passages, seed):  # type: ignore[no-untyped-def]
    """(measurements, train) of one hidden-truth campaign on ``lay`` (sensors on the Down bearers
    ``down`` = (first, last) plus the measured Up bearers; None: the default places)."""
    from crossover_twin.core.calibration.data import from_passages, speeds_by_time
    from crossover_twin.core.calibration.forward import intercity_train
    from crossover_twin.core.processing.pipeline import process_streams
    from crossover_twin.core.scenario import CampaignSpec, default_sensor_places, run_campaign, sensors_for
    from crossover_twin.core.track.assembly import build_track

    truth = build_track(lay, elements_per_span=4).with_degradation(truth_state)
    places = default_sensor_places(truth) if down is None else default_sensor_places(truth, down=down)
    sl = sensors_for(truth, places)
    train = intercity_train(4)
    camp = run_campaign(truth, sl, train, CampaignSpec(n_passages=n_passages, seed=seed))
    found = process_streams(sl, camp.streams)
    speeds = speeds_by_time(found, [t for t, _, _ in camp.passages], [v for _, v, _ in camp.passages])
    return from_passages(found, sl, train.name, speeds=speeds), train


def compare_methods(lay, meas, train, with_free_lsq: bool = True) -> dict[str, float]:  # type: ignore[no-untyped-def]
    """The baseline methods on one campaign: error (%, gains counted, and ``*_err_track``: the
    track model alone), full solves and wall seconds of the thesis method (Fig. 5.7), of least
    squares on the thesis method's own problem (``lsqt``: :func:`lsq_thesis_target`) and
    (``with_free_lsq``) of the σ-weighted least squares without the smoothness prior (``lsq``).
    ``lsqt_reach``: the first full solve at which lsqt's track-alone error is at or
    below the thesis method's best (inf: never)."""
    from crossover_twin.core.calibration.problem import (
        CalibrationProblem,
        bounded_lsq,
        lsq_thesis_target,
        thesis_iterative,
    )
    from crossover_twin.core.track.assembly import build_track

    out: dict[str, float] = {}
    meths = [("thesis", thesis_iterative), ("lsqt", lsq_thesis_target)]
    if with_free_lsq:
        # one free stiffness per side, no smoothness prior (the thesis method has none); the
        # regularised baseline of the diagnosis is a different model
        meths.append(("lsq", lambda pr: bounded_lsq(pr, lam_smooth=0.0)))
    hist: dict[str, list[float]] = {}
    for name, meth in meths:
        prob = CalibrationProblem(build_track(lay), meas, {train.name: train})
        r = meth(prob)
        out[f"{name}_err"] = prob.errors(r.evaluation.pred)[0]
        out[f"{name}_err_track"] = prob.errors(r.evaluation.pred, with_gains=False)[0]
        out[f"{name}_solves"] = float(r.n_full_solves)
        out[f"{name}_s"] = r.wall_s
        hist[name] = r.history_track
    best = min(hist["thesis"])
    out["lsqt_reach"] = float(next((i + 1 for i, e in enumerate(hist["lsqt"]) if e <= best), float("inf")))
    return out


def methods_compared() -> dict[str, float]:
    """Both baseline methods on one control campaign (cropped site): error (%) and full solves."""
    c = CASES["void_long_bearer"]
    small = crop_for(_site(), c.bearers)
    meas, train = _campaign_meas(small, c.truth, (c.bearers[0] + 2, c.bearers[1] - 2), 4, 3)
    return compare_methods(small, meas, train)


def _thesis_target_checks(m: dict[str, float], where: str) -> list[Check]:
    return [
        Check(
            AREA,
            f"least squares on the thesis method's own problem ({where}): mean abs error of the "
            "track model alone (no gains, as the thesis method), same campaign",
            "thesis iterative method, Fig. 5.7 (k ← k(1 + error), 5 kN/mm bound), run here",
            round(m["thesis_err_track"], 4),
            round(m["lsqt_err_track"], 4),
            "%",
            "least squares ≤ thesis method",
            m["lsqt_err_track"] <= m["thesis_err_track"],
            f"gains counted: lsq {m['lsqt_err']:.4f} %, thesis {m['thesis_err']:.4f} %; least squares at or "
            f"below the thesis method's best after {m['lsqt_reach']:.0f} solves",
        ),
        Check(
            AREA,
            f"full solves, least squares on the thesis method's problem ({where})",
            "thesis iterative method, Fig. 5.7, run here",
            m["thesis_solves"],
            m["lsqt_solves"],
            "solves",
            "least squares ≤ half",
            2 * m["lsqt_solves"] <= m["thesis_solves"],
        ),
    ]


@case(AREA, "bounded least squares vs thesis iterative method (Fig. 5.7)", slow=True)
def lsq_vs_thesis() -> list[Check]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        m = methods_compared()
    return [
        Check(
            AREA,
            "mean abs error after calibration, same campaign (void at Down 47 6ft, cropped site), "
            "both without the smoothness prior",
            "thesis iterative method, Fig. 5.7 (k ← k(1 + error), 5 kN/mm bound), run here",
            round(m["thesis_err"], 3),
            round(m["lsq_err"], 3),
            "%",
            "least squares ≤ thesis method",
            m["lsq_err"] <= m["thesis_err"],
            f"full solves: lsq {m['lsq_solves']:.0f}, thesis {m['thesis_solves']:.0f}",
        ),
        Check(
            AREA,
            "full solves to converge, same campaign",
            "thesis iterative method, Fig. 5.7, run here",
            m["thesis_solves"],
            m["lsq_solves"],
            "solves",
            "least squares fewer",
            m["lsq_solves"] < m["thesis_solves"],
        ),
        *_thesis_target_checks(m, "cropped site"),
    ]


def methods_compared_full_site() -> dict[str, float]:
    """The bench campaign (bench/bench_calibration.py): the full default site, 10 passages, voids
    under the 6ft of Down 45, 47, 48 and a degraded joint at 47; thesis method and lsqt."""
    from crossover_twin.core.degradation import ConnectionState, DegradationState, Void

    truth = DegradationState(
        voids=tuple(Void("down", b, "6ft", 2.5e-3) for b in (45, 47, 48)),
        connections=(ConnectionState(47, "degraded"),),
    )
    site = _site()
    meas, train = _campaign_meas(site, truth, None, 10, 7)
    return compare_methods(site, meas, train, with_free_lsq=False)


@case(AREA, "least squares vs thesis iterative method on the full default site", slow=True)
def lsq_vs_thesis_full_site() -> list[Check]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        m = methods_compared_full_site()
    return _thesis_target_checks(m, "full default site, 10 passages")


def _hidden(name: str) -> list[Check]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        r = run_case(CASES[name] if name in CASES else SLOW_CASES[name], _site())
    truth = "; ".join(f"{e[0]} {e[1]} {e[2]} {e[3] or ''}".strip() for e in r.case.expect) or "nothing"
    ours = (
        "; ".join(
            f"{a[0]} {a[1]} {'-'.join(map(str, (a[2][0], a[2][-1]))) if len(a[2]) > 1 else a[2][0]}"
            f" {a[3] or ''}".strip()
            for a in r.added()
            if a[2]
        )
        or "nothing"
    )
    y = r.yardstick()
    named = bool(y["named"] and y["nothing_invented"])
    out = [
        Check(
            AREA,
            f"hidden effect '{name}': effect and place named by the auto loop",
            "the hidden truth of the campaign",
            truth,
            ours,
            "",
            "every true effect (class, side, place ±1 bearer), nothing else",
            bool(named),
            _missed_collar_note(r, y["missed"]),
        )
    ]
    out.append(
        Check(
            AREA,
            f"hidden effect '{name}': final mean abs error against the oracle's",
            "the same measurements calibrated with the true degradation given (oracle)",
            round(r.oracle_err_pct, 3),
            round(r.final_err_pct, 3),
            "%",
            f"≤ oracle × {1 + ORACLE_TOLERANCE:g}",
            r.oracle_ratio <= 1.0 + ORACLE_TOLERANCE,
            f"baseline {r.baseline_err_pct:.2f} % -> final {r.final_err_pct:.2f} % "
            f"(x{r.error_ratio:.2f}); final / oracle {r.oracle_ratio:.2f}",
        )
    )
    return out


def _missed_collar_note(r: Any, missed: list[Any]) -> str:
    """For a missed collar: what the calibrate report says of it (the campaign's collar limit
    there, core/diagnosis/detectability.py ``limits_after``); empty otherwise."""
    from crossover_twin.core.degradation import CONNECTION_PRESETS
    from crossover_twin.core.diagnosis.detectability import limits_after

    bearers = [int(e[2]) for e in missed if e[0] == "connection"]
    if not bearers or r.problem is None:
        return ""
    limits, threshold = limits_after(r.loop, r.problem)
    by = {L.bearer: L for L in limits}
    words = []
    for b in bearers:
        L = by.get(b)
        if L is None:
            words.append(f"collar {b}: no sensor near it")
            continue
        at = "not even when broken" if L.value is None else f"only at or below {L.value * 1e-6:g} kN/mm"
        words.append(
            f"collar {b}: the report's limit says this campaign names its loss {at} (the degraded "
            f"collar is {CONNECTION_PRESETS['degraded'][0] * 1e-6:g} kN/mm; largest expected score "
            f"{L.largest_score:.1f} against the threshold {threshold:.1f})"
        )
    return "; ".join(words)


def _register(name: str) -> None:
    @case(AREA, f"hidden effect: {name}", slow=True)
    def _c() -> list[Check]:
        return _hidden(name)


for _n in (*CASES, *SLOW_CASES):
    _register(_n)


SPEED_TOL_CROP = 0.06
"""Array speed tolerance on a cropped site [-]: its short rails end two bearers from the
sensors, the free rail ends and the crossing's stiffness steps skew the influence lines
(measured 2-5 % high on Down 40-54 after the taper fix; 19 % before)."""
SPEED_TOL_FULL = 0.01
"""Array speed tolerance on the full site [-] (measured 0.2 %)."""


def array_speed_on_campaigns(n_passages: int = 2, full_every: int = 8) -> list[Check]:
    """Array speed estimate vs the campaign's known speed: a cropped site (Down 40-54, sensors
    on 42-52 both sides) and the full site (cess sensors on every ``full_every``-th Down
    bearer); sound track, emulated loggers, speeds 35-55 m/s."""
    from crossover_twin.core.calibration.forward import intercity_train
    from crossover_twin.core.processing.pipeline import process_streams
    from crossover_twin.core.scenario import CampaignSpec, default_sensor_places, run_campaign, sensors_for
    from crossover_twin.core.track.assembly import build_track

    site = _site()
    train = intercity_train(4)
    out = []
    for label, lay, pick, tol in (
        ("cropped site Down 40-54", crop_for(site, (40, 54)), lambda p: 42 <= p[1] <= 52, SPEED_TOL_CROP),
        ("full default site", site, lambda p: p[2] == "cess" and p[1] % full_every == 0, SPEED_TOL_FULL),
    ):
        truth = build_track(lay, elements_per_span=4)
        places = [p for p in default_sensor_places(truth, up_measured=False) if pick(p)]
        sl = sensors_for(truth, places)
        camp = run_campaign(truth, sl, train, CampaignSpec(n_passages=n_passages, seed=3))
        found = process_streams(sl, camp.streams)
        est = [p.speed.speed_m_s for p in found]
        true = [v for _, v, _ in camp.passages]
        errs = [abs(e / v - 1.0) for e, v in zip(est, true, strict=False)] if len(est) == len(true) else [1.0]
        worst = max(errs)
        out.append(
            Check(
                AREA,
                f"array speed estimate, {label}, {len(sl)} sensors, {n_passages} passages",
                "the campaign's passage speed (the site bag's TrainPassage speed_m_per_s)",
                0.0,
                round(100 * worst, 2),
                "% (worst passage)",
                f"|error| ≤ {100 * tol:g} %",
                bool(worst <= tol and all(p.speed.direction == "down" for p in found)),
                details={
                    f"passage_{i}": f"{e:.3f} m/s (true {v:.3f})"
                    for i, (e, v) in enumerate(zip(est, true, strict=False))
                },
            )
        )
    return out


@case(AREA, "array speed estimate on cropped and full-site campaigns")
def array_speed_case() -> list[Check]:
    return array_speed_on_campaigns()


# -- sensor gains as nuisance parameters -------------------------------------------------------

GAIN_CASES = ("control", "void_long_bearer")


def drawn_logger_gains(case_name: str, meas: object) -> object:
    """(n_sensor,) -, the effective gain of each sensor's logger in the case's campaign,
    ``(1 + scale_error)·cos(tilt) − 1`` (the processed deflection scales with both), re-drawn
    from the campaign's seed exactly as ``run_campaign`` draws it (logger k = k-th sensor of the
    layout = k-th sensor of the measurements). Only for comparison: never fed to the calibrator."""
    import numpy as np

    from crossover_twin.core.scenario import CampaignSpec
    from crossover_twin.core.sensors.mems import draw_mems_device, logger_rng

    c = CASES[case_name]
    p = CampaignSpec().mems
    out = []
    for k, _s in enumerate(meas.sensors):  # type: ignore[attr-defined]
        d = draw_mems_device(logger_rng(c.seed, k), p)
        out.append((1.0 + d.scale_error) * float(np.cos(d.tilt_rad)) - 1.0)
    return np.asarray(out)


def gain_runs(case_name: str, gains: tuple[float, ...] = (0.0, 0.005, 0.01, 0.02)) -> list[dict[str, float]]:
    """The case's auto loop at each gain prior σ on ONE campaign: mean |error| baseline / final
    with the fitted gains counted in the model and without (track model alone, against the
    measurements the step used), and the fitted gains against the drawn ones (control only)."""
    import numpy as np

    from crossover_twin.core.calibration.problem import CalibrationProblem
    from crossover_twin.core.diagnosis import DiagnosisSettings, run_loop
    from crossover_twin.core.diagnosis.hidden import case_problem

    c = CASES[case_name]
    base = case_problem(c, _site())
    out = []
    for g in gains:
        prob = CalibrationProblem(base.base, base.meas, base.trains, gain_sigma=g)
        meas0 = prob.meas
        loop = run_loop(prob, auto=True, settings=DiagnosisSettings(max_effects=c.max_effects))
        pf, pb = loop.evaluation.pred, loop.baseline.evaluation.pred
        row = {
            "gain_sigma": g,
            "base": loop.steps[0].mean_abs_error_pct,
            "final": loop.steps[-1].mean_abs_error_pct,
            "final_track": prob.errors(pf, with_gains=False)[0],
            "n_added": float(len(loop.applied.records)),
        }
        mf, prob.meas = prob.meas, meas0
        row["base_track"] = prob.errors(pb, with_gains=False)[0]
        prob.meas = mf
        row["named"] = float(
            all(
                any(
                    r["effect"] == e[0] and r["line"] == e[1] and e[2] in (r.get("bearers") or [])
                    for r in loop.applied.records
                )
                for e in c.expect
            )
            and len(loop.applied.records) == len(c.expect)
        )
        v = prob.meas.valid
        truth = drawn_logger_gains(case_name, prob.meas)
        fit = prob.gains(pf)
        row["corr"] = float(np.corrcoef(fit[v], truth[v])[0, 1]) if g > 0 else float("nan")
        row["fit_rms"] = float(np.sqrt(np.mean(fit[v] ** 2)))
        row["truth_rms"] = float(np.sqrt(np.mean(truth[v] ** 2)))
        row["n_valid"] = float(v.sum())
        row["dis_final"] = prob.discrepancy(pf)[0]
        mf, prob.meas = prob.meas, meas0
        row["dis_base"] = prob.discrepancy(pb)[0]
        prob.meas = mf
        out.append(row)
    return out


@case(AREA, "sensor gains as nuisance parameters: error floor and the drawn scale errors", slow=True)
def gain_prior_case() -> list[Check]:
    import math

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        ctl = gain_runs("control")
        void = gain_runs("void_long_bearer")
    by = {r["gain_sigma"]: r for r in ctl}
    vb = {r["gain_sigma"]: r for r in void}
    d = by[0.01]
    n = d["n_valid"]
    sig2 = 2.0 / math.sqrt(max(n - 1.0, 1.0))
    out = [
        Check(
            AREA,
            "control: fitted sensor gains against the campaign's drawn logger gains (correlation)",
            f"no relation: |r| < {sig2:.2f} (2/√(n−1), n = {n:.0f} sensors)",
            round(sig2, 2),
            round(d["corr"], 2),
            "-",
            "r > 2/√(n−1)",
            d["corr"] > sig2,
            f"fitted gains rms {100 * d['fit_rms']:.2f} % against drawn {100 * d['truth_rms']:.2f} %: the "
            "smoothness prior (15 % between neighbours) lets the stiffness map take most of the "
            "sensor-to-sensor scatter",
        ),
        Check(
            AREA,
            "control: mean abs error with the default gain prior (1 %), gains counted / track model alone",
            "the same campaign without gains (gain_sigma 0)",
            round(by[0.0]["final"], 3),
            round(d["final"], 3),
            "%",
            "≤ the no-gain error, nothing added",
            d["final"] <= by[0.0]["final"] + 1e-9 and all(r["n_added"] == 0 for r in ctl),
            f"track model alone {d['final_track']:.3f} %; prior 0.5x / 2x: "
            f"{by[0.005]['final']:.3f} / {by[0.02]['final']:.3f} %",
        ),
    ]
    v1 = vb[0.01]
    out.append(
        Check(
            AREA,
            "discrepancy principle: chi2/n of the final fit against the pooled passage noise "
            "(control; void Down 47 6ft), default gain prior",
            "the principle's target: residuals at the measured noise",
            1.0,
            round(v1["dis_final"], 2),
            "-",
            "≤ 2 for both finals (at the noise: a tighter data weight would fit noise), void baseline "
            "> 2x its final",
            d["dis_final"] <= 2.0 and v1["dis_final"] <= 2.0 and v1["dis_base"] > 2.0 * v1["dis_final"],
            f"control {d['dis_final']:.2f}; void baseline {v1['dis_base']:.2f} -> final "
            f"{v1['dis_final']:.2f}; no gains: control {by[0.0]['dis_final']:.2f}, void final "
            f"{vb[0.0]['dis_final']:.2f}",
        )
    )
    out.append(
        Check(
            AREA,
            "void Down 47 6ft: named with the gain prior at 0 / 0.5x / 1x / 2x",
            "the hidden truth (void Down 47 6ft); the error is judged against the oracle "
            "in the hidden-effect cases",
            len(void),
            int(sum(r["named"] == 1.0 for r in void)),
            "priors",
            "named at every prior, nothing else",
            all(r["named"] == 1.0 for r in void),
            "; ".join(
                f"σ {100 * r['gain_sigma']:g} %: {r['base']:.3f} -> {r['final']:.3f} % "
                f"(x{r['base'] / r['final']:.2f}; track alone "
                f"{r['base_track']:.3f} -> {r['final_track']:.3f} %)"
                for r in void
            ),
        )
    )
    return out


# --- below-floor matched readings and the broken joint ---------------------------------------


_MATCHED_CACHE: dict[str, tuple] = {}  # type: ignore[type-arg]


def matched_truth_setup() -> tuple:  # type: ignore[type-arg]
    """(problem with matched readings, campaign, noise-free readings) of the broken-joint case's
    campaign (4 passages, Down and Up): the campaign's own quasi-static bearer motion (truth
    model, no logger) read through the same matched path. Computed once per process."""
    if "broken_joint" not in _MATCHED_CACHE:
        import numpy as np

        from crossover_twin.core.calibration.data import model_matched
        from crossover_twin.core.calibration.forward import QuasiStaticSurrogate
        from crossover_twin.core.diagnosis.matched_evidence import case_problem_matched
        from crossover_twin.core.track.assembly import build_track

        c = CASES["broken_joint"]
        site = _site()
        # 4 passages (2 Down + 2 Up): the readings' checks and the detection limit below were
        # measured there; the hidden case itself runs 14
        prob, camp = case_problem_matched(c, site, n_passages=4)
        truth = build_track(crop_for(site, c.bearers), elements_per_span=4).with_degradation(c.truth)
        rows = truth.sensor_points(camp.layout)  # each logger where it is glued, as the campaign
        sur = QuasiStaticSurrogate(truth, rows, dx=0.05)
        clean = np.full((rows.n, len(camp.passages)), np.nan)
        for j, (_, v, lf) in enumerate(camp.passages):
            sw = sur.sweep(camp.train.scaled(lf), line=camp.lines[j])
            for i, s in enumerate(camp.layout):
                clean[i, j] = model_matched(sw.X, sw.w[i], float(s.x_m), v, camp.train.offsets)
        _MATCHED_CACHE["broken_joint"] = (prob, camp, clean)
    return _MATCHED_CACHE["broken_joint"]


@case(AREA, "matched readings below the detector floor against the noise-free truth")
def matched_readings_case() -> list[Check]:
    import numpy as np

    prob, _, clean = matched_truth_setup()
    m = prob.meas
    cross = m.cross_line()
    z = ((m.matched - clean) / m.matched_sigma)[cross]
    own = ~cross & (np.abs(clean) > m.noise_floor()[:, None])
    sig = float(np.median(m.matched_sigma[cross])) * 1e3
    src = "broken-joint campaign (4 passages, Down+Up), its quasi-static motion read through the same path"
    return [
        Check(
            AREA,
            "matched reading - truth, other-line sensors: std of (reading - truth)/sigma",
            src,
            1.0,
            round(float(np.std(z)), 3),
            "-",
            "0.7-1.3 (88 readings)",
            bool(0.7 < np.std(z) < 1.3 and abs(np.mean(z)) < 0.35),
            f"mean z {np.mean(z):+.2f}; median sigma {sig:.4f} mm per passage; other-line motion "
            f"{np.min(np.abs(clean[cross])) * 1e3:.3f}-{np.max(np.abs(clean[cross])) * 1e3:.3f} mm "
            "(loggers 0.15 m from the bearer ends)",
        ),
        Check(
            AREA,
            "matched reading - truth, own-line sensors: median relative error",
            src + "; loggers' scale error sigma 1 %",
            0.0,
            round(float(np.median(np.abs(m.matched[own] / clean[own] - 1))) * 100, 3),
            "%",
            "< 2 %",
            bool(np.median(np.abs(m.matched[own] / clean[own] - 1)) < 0.02),
            "after each logger's clock offset (sigma 5 ms) is measured on its clear passages; "
            "readings above the detector floor",
        ),
    ]


def joint_limit_run() -> tuple:  # type: ignore[type-arg]
    """(loop with the matched re-scoring, loop without) of the auto loop on the broken-joint
    campaign at 4 passages (:func:`matched_truth_setup`'s problem, each on its own copy).
    Computed once per process."""
    if "joint_limit" not in _MATCHED_CACHE:
        from crossover_twin.core.diagnosis import DiagnosisSettings, run_loop
        from crossover_twin.core.diagnosis.matched_evidence import case_problem_matched

        runs = []
        for use in (True, False):
            prob, _ = case_problem_matched(CASES["broken_joint"], _site(), n_passages=4)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                runs.append(run_loop(prob, auto=True, settings=DiagnosisSettings(max_effects=1, matched=use)))
        _MATCHED_CACHE["joint_limit"] = tuple(runs)
    return _MATCHED_CACHE["joint_limit"]


@case(AREA, "broken joint: evidence with the below-floor matched readings (4 passages)", slow=True)
def broken_joint_matched_case() -> list[Check]:
    """The detection limit: at 4 passages the diagnosis's
    matched re-scoring points at the true joint (its leading candidate) but below the auto loop's
    threshold; the hidden case ``broken_joint`` runs 14 passages, where it is named."""
    on, off = joint_limit_run()
    phys = [c for c in on.diagnosis if not c.effect.data_effect]
    lead = phys[0] if phys else None
    void = [c for c in phys if (c.effect.name, c.place.bearers, c.place.side) == ("void", (47,), "6ft")]
    at47 = lead is not None and (lead.effect.name, lead.place.line, lead.place.bearers) == (
        "connection",
        "down",
        (47,),
    )
    conn_off = [c for c in off.diagnosis if c.effect.name == "connection"]
    score = lead.score if lead is not None else float("nan")
    ours = "nothing" if lead is None else f"{lead.effect.name} {lead.place.line} {lead.place.bearers[0]}"
    notes = f"void at Down 47 6ft (the own-line alternative) {void[0].score:.2f}; " if void else ""
    notes += (
        f"without the matched readings: {len(conn_off)} connection candidates, {len(off.diagnosis)} "
        "candidates in all (the failure map offers no place); the growth with passages: "
        "docs/decisions.md"
    )
    return [
        Check(
            AREA,
            "broken joint, 4 passages: the matched re-scoring's leader and score (detection limit)",
            "the hidden truth (broken collar at 47); the auto loop adds above min_score 10",
            "connection down 47, > 10 to be named",
            f"{ours}, {score:.2f}",
            "-",
            "leader = the true joint, below 10 at 4 passages (named from 14: the hidden case)",
            bool(at47 and score <= 10.0 and not on.applied.records),
            notes,
        )
    ]


_FLOOR_CACHE: dict[str, dict[str, float]] = {}


def floor_decomposition(case_name: str = "control") -> dict[str, float]:
    """The cropped site's error floor, stage by stage, in % (mean absolute
    error after the baseline calibration, gains counted, over the Down sensors valid with the
    case's loggers). Diagnosis-only campaigns: the case's own truth, crop, sensors, seed and
    passages, with the loggers' device errors (bias, scale, tilt, clock, dropouts) switched off
    (``ideal``) and also the noise (``ideal_nonoise``); never used by the hidden cases. Stages:
    ``case`` the case's loggers; ``ideal``; ``ideal_nonoise`` (same sensor set) and
    ``ideal_nonoise_all`` (every sensor the noise-free detector keeps: S3-4's 1.8 % oddity);
    ``exact_site_chain`` the site chain on the truth's motion itself (no logger:
    ``model_to_measured(logger=False)``, the passages' speeds and loads); ``model_chain`` the
    calibrator's own chain on the truth's motion; ``chain_bias_pct`` / ``chain_sd_pct`` mean and
    sd of calibrator chain / site chain - 1 on that same motion, per record."""
    if case_name in _FLOOR_CACHE:
        return _FLOOR_CACHE[case_name]
    from dataclasses import replace

    import numpy as np

    from crossover_twin.core.calibration.data import from_passages, lines_by_time, speeds_by_time
    from crossover_twin.core.calibration.forward import QuasiStaticSurrogate, processed_peaks_multi
    from crossover_twin.core.calibration.problem import CalibrationProblem, bounded_lsq
    from crossover_twin.core.diagnosis.hidden import case_problem
    from crossover_twin.core.processing.pipeline import model_to_measured, process_streams
    from crossover_twin.core.scenario import CampaignSpec, default_sensor_places, run_campaign, sensors_for
    from crossover_twin.core.sensors.mems import MemsParams
    from crossover_twin.core.track.assembly import build_track

    c = CASES[case_name]
    site = _site()
    small = crop_for(site, c.bearers)
    prob0 = case_problem(c, site)
    keep = prob0.meas.valid & np.array([s.line == "down" for s in prob0.meas.sensors])
    keep_ids = {s.sensor_id for s, k in zip(prob0.meas.sensors, keep, strict=True) if k}

    def floor(meas, restrict: bool = True) -> float:  # type: ignore[no-untyped-def]
        if restrict:
            drop = tuple(s.sensor_id for s in meas.sensors if s.sensor_id not in keep_ids)
            meas = replace(meas, excluded=drop)
        prob = CalibrationProblem(build_track(small), meas, prob0.trains)
        return float(prob.errors(bounded_lsq(prob).evaluation.pred)[0])

    out = {"case": floor(prob0.meas)}
    truth = build_track(small, elements_per_span=4).with_degradation(c.truth)
    sl = sensors_for(truth, default_sensor_places(truth, down=(c.bearers[0] + 2, c.bearers[1] - 2)))
    train = next(iter(prob0.trains.values()))
    ideal = replace(
        MemsParams(range_g=4.0),
        bias_sigma_g=0.0,
        scale_sigma=0.0,
        tilt_sigma_rad=0.0,
        clock_offset_sigma_s=0.0,
        clock_drift_sigma_ppm=0.0,
        dropouts_per_hour=0.0,
    )
    camp = None
    for name, mp in (("ideal", ideal), ("ideal_nonoise", replace(ideal, noise_density_g=0.0))):
        spec = CampaignSpec(n_passages=c.n_passages, seed=c.seed, faults=c.faults, lines=c.lines, mems=mp)
        camp = run_campaign(truth, sl, train, spec)
        found = process_streams(sl, camp.streams)
        t_ev = [t for t, _, _ in camp.passages]
        meas = from_passages(
            found,
            sl,
            train.name,
            lines=lines_by_time(found, t_ev, camp.lines),
            speeds=speeds_by_time(found, t_ev, [v for _, v, _ in camp.passages]),
        )
        out[name] = floor(meas)
        if name == "ideal_nonoise":
            out["ideal_nonoise_all"] = floor(meas, restrict=False)
            out["n_valid_nonoise_all"] = float(meas.valid.sum())
            base = meas
    assert camp is not None
    out["n_valid"] = float(len(keep_ids))
    # the truth's own motion, per passage (speed, load), through the site chain and the model chain
    sur = QuasiStaticSurrogate(truth, truth.sensor_points(sl), dx=0.05)  # where the loggers are glued
    ids = [s.sensor_id for s in sl]
    sel = [i for i, s in enumerate(ids) if s in keep_ids]
    exact = np.full(base.peak.shape, np.nan)
    chain = np.full(base.peak.shape, np.nan)
    for j, pinfo in enumerate(base.passages):
        _, v, lf = camp.passages[pinfo.passage_id]
        sw = sur.sweep(train.scaled(lf), line=camp.lines[pinfo.passage_id])
        chain[:, j] = processed_peaks_multi(sw, [v])[:, 0]
        for i in sel:
            exact[i, j] = model_to_measured(0.0, sw.dx / v, sw.w[i], logger=False).peak_m
    out["exact_site_chain"] = floor(replace(base, peak=exact))
    out["model_chain"] = floor(replace(base, peak=np.where(np.isfinite(exact), chain, np.nan)))
    r = (chain[sel] / exact[sel] - 1.0) * 100.0
    out["chain_bias_pct"] = float(np.mean(r))
    out["chain_sd_pct"] = float(np.std(r))
    _FLOOR_CACHE[case_name] = out
    return out


@case(AREA, "error floor of the cropped control: the comparison against the loggers", slow=True)
def floor_decomposition_case() -> list[Check]:
    f = floor_decomposition("control")
    src = (
        "control crop Down 40-54, 4 passages, seed 3; diagnosis campaigns with ideal loggers; "
        "the truth's own motion (no logger) through the site chain and the calibrator's chain"
    )
    stages = (
        f"case loggers {f['case']:.3f} %, ideal loggers {f['ideal']:.3f} %, ideal without noise "
        f"{f['ideal_nonoise']:.3f} %, site chain on the exact motion {f['exact_site_chain']:.3f} %, "
        f"calibrator chain on it {f['model_chain']:.3f} % ({int(f['n_valid'])} Down sensors)"
    )
    return [
        Check(
            AREA,
            "floor of the comparison: the truth's exact motion through the site chain, calibrated",
            src,
            0.0,
            round(f["exact_site_chain"], 3),
            "%",
            "< 0.15 % (the comparison and the mesh add nothing)",
            bool(f["exact_site_chain"] < 0.15),
            stages,
        ),
        Check(
            AREA,
            "calibrator chain / site chain - 1 on the same motion, per record: sd",
            src,
            0.0,
            round(f["chain_sd_pct"], 3),
            "%",
            "< 0.5 % (a common bias is absorbed by the stiffness)",
            bool(f["chain_sd_pct"] < 0.5),
            f"mean {f['chain_bias_pct']:+.3f} %: the site chain's double integration (trapezoid rule, "
            "detrends) reads +0.36 % (36 m/s) to +0.59 % (54 m/s) lower than the band-passed "
            "displacement under the same datum rule, the rest is its window/datum region",
        ),
        Check(
            AREA,
            "S3-4's noise-free 1.8 % oddity: extra sensors the noise-free detector keeps",
            "S3-4: a noise-free logger gave a floor of 1.8 % against 0.54 % with noise",
            f["n_valid"],
            f"{int(f['n_valid_nonoise_all'])} sensors, {f['ideal_nonoise_all']:.3f} %",
            "sensors",
            "more sensors valid than with noise; on the same sensors the noise-free floor is below "
            "the noisy one",
            bool(f["n_valid_nonoise_all"] > f["n_valid"] and f["ideal_nonoise"] < f["ideal"]),
            "the extra sensors are the Up ones under Down trains (0.05-0.08 mm), flagged below the "
            "noise floor whenever the logger has noise; their relative errors (25-67 %) dominate the mean",
        ),
    ]


def passage_term_run(n_passages: int = 10) -> dict[str, float]:
    """The passage-consistency term on the void case's campaign (void 2.5 mm
    under Down 47 6ft, crop 40-54, ``n_passages`` passages, load σ 4 %): its per-passage load
    factors against the campaign's own (known to the campaign, never to the calibrator,
    relative to their median), and the calibrator model's load elasticity of the RAW
    (quasi-static) peak at the voided end (the true void in the calibrator's coarser model,
    nominal stiffness, every axle load × 1.05) against the truth's: the slope of ln(raw truth
    peak) over ln(load factor) across the campaign's passages (finer mesh, the same contact
    physics). Also the elasticity of the PROCESSED peak the term uses (the chain's datum and peak
    rules on the changed shape) and the reference term itself (σ, χ²/dof) at the baseline."""
    import dataclasses

    import numpy as np

    from crossover_twin.core.calibration.consistency import consistency
    from crossover_twin.core.calibration.problem import bounded_lsq
    from crossover_twin.core.degradation import DegradationState
    from crossover_twin.core.diagnosis.hidden import case_campaign
    from crossover_twin.core.diagnosis.rescoring import FreshField as _FreshField
    from crossover_twin.core.diagnosis.rescoring import elasticity as _elasticity

    case = dataclasses.replace(CASES["void_long_bearer"], n_passages=n_passages)
    cc = case_campaign(case, _site())
    prob = cc.problem(case)
    meas = prob.meas
    lf_true = np.array([p[2] for p in cc.campaign.passages])
    res = bounded_lsq(prob)
    ev0 = res.evaluation
    ref = consistency(meas, ev0.per_passage, _elasticity(prob, ev0, res.theta, DegradationState(), None))
    v = case.truth.voids[0]
    i = meas.index(v.line, v.bearer, v.side)
    th0 = prob.theta_initial()
    ev_v = prob.evaluate(th0, extra=case.truth)
    el_model = float(_elasticity(prob, ev_v, th0, case.truth, None)[i])
    saved = prob.trains
    prob.trains = {k: t.scaled(1.05) for k, t in saved.items()}
    try:
        ev_v2 = prob.evaluate(th0, extra=case.truth, load_field=_FreshField(None))
    finally:
        prob.trains = saved
    grp = next(iter(ev_v.sweeps))  # one consist on the Down line
    el_raw = float(np.log(ev_v2.sweeps[grp].raw_peak[i] / ev_v.sweeps[grp].raw_peak[i]) / np.log(1.05))
    el_truth = float(np.polyfit(np.log(lf_true), np.log(cc.campaign.truth_peaks[i]), 1)[0])
    ev_s = prob.evaluate(th0)
    el_sound = float(_elasticity(prob, ev_s, th0, DegradationState(), None)[i])
    est = ref.load
    return {
        "load_rms": float(np.sqrt(np.mean((est - lf_true / np.median(lf_true)) ** 2))),
        "load_sd_true": float(np.std(lf_true / np.median(lf_true))),
        "el_model": el_model,
        "el_raw": el_raw,
        "el_truth": el_truth,
        "el_sound": el_sound,
        "sigma_mm": ref.sigma * 1e3,
        "chi2_dof": ref.chi2 / ref.dof,
        "n_terms": float(ref.n_terms),
        "n_passages": float(n_passages),
    }


def passage_term_checks(r: dict[str, float]) -> list[Check]:
    """The checks of :func:`passage_term_run`'s numbers."""
    n = int(r["n_passages"])
    return [
        Check(
            AREA,
            f"passage load factors from the sensors vs the campaign's own ({n} passages)",
            "the campaign's drawn load factor of each passage (relative to their median)",
            0.0,
            round(r["load_rms"], 4),
            "- (rms)",
            "rms difference < 0.01 (a quarter of the 4 % load spread)",
            bool(r["load_rms"] < 0.01),
            f"true spread {r['load_sd_true']:.3f}; the estimate is the median over the sensors of "
            "(peak / sensor mean) / (model / model mean)",
        ),
        Check(
            AREA,
            "raw-peak load elasticity of the voided end (void 2.5 mm, Down 47 6ft): model vs truth",
            "slope of ln(raw truth peak) on ln(passage load factor) over the campaign's passages",
            round(r["el_truth"], 3),
            round(r["el_raw"], 3),
            "-",
            "±0.03; and a sound end's (processed) model elasticity within 0.02 of 1",
            bool(abs(r["el_raw"] - r["el_truth"]) < 0.03 and abs(r["el_sound"] - 1.0) < 0.02),
            f"sound end (no void, same sensor) {r['el_sound']:.3f}: the gap closes under the train and "
            "the end stiffens, so the void's deflection grows LESS than the load. The processed "
            f"peak's elasticity, which the term uses: {r['el_model']:.3f}. Against the per-record σ "
            f"{r['sigma_mm']:.4f} mm at the reference (χ²/dof {r['chi2_dof']:.2f} over "
            f"{int(r['n_terms'])} deviation terms) it is worth little",
        ),
    ]


@case(AREA, "passage-consistency term: load factors and the voided end's load elasticity", slow=True)
def passage_term_case() -> list[Check]:
    return passage_term_checks(passage_term_run(10))
