"""The calibrator's quasi-static surrogate against the full dynamic passage ("use
quasi-static surrogates, checked against the full dynamic solve").

Both models run on the calibrator's track (the default site, 2 rail elements per span) under the
same train (the Manchester car; the surrogate's axle loads are the dynamic model's static wheel
loads), and are compared per Down rail seat (seats within 3 m of the rail ends left out:
:mod:`crossover_twin.core.calibration.dynamic_check`). The metric is the calibrator's own: the
mean |difference| in % over the seats whose dynamic peak exceeds 0.2 mm, through the site chain
(processed peak) at campaign speed, raw at low speed (where the 2 Hz high-pass leaves little).
The tolerance is the calibrator's error floor on the control campaign (0.92 % mean |error|):
a surrogate further than that from the dynamic model is the largest error in the budget, and
what the stiffness map cannot absorb is left for the diagnosis to explain.
"""

from __future__ import annotations

from functools import cache

import numpy as np

from crossover_twin.analysis.validation import Check, case

AREA = "calibration"
FLOOR_PCT = 0.92  # mean |error| of the calibrated control campaign


@cache
def _run(speed: float, sandc: bool, site: str = "default") -> object:
    from crossover_twin.core.calibration.dynamic_check import surrogate_vs_dynamic
    from crossover_twin.core.solver.passage import site_excitation_for
    from crossover_twin.core.track.assembly import build_track
    from crossover_twin.core.vehicle import build_train
    from crossover_twin.io.site import load_site
    from crossover_twin.io.vehicles import get_consist

    track = build_track(load_site(site), elements_per_span=2)
    train = build_train(get_consist("manchester"))
    return surrogate_vs_dynamic(track, train, speed, site_excitation_for(track) if sandc else None)


def _stats(c: object, processed: bool) -> tuple[float, float, float, int, str]:
    from crossover_twin.core.calibration.dynamic_check import SurrogateCheck

    assert isinstance(c, SurrogateCheck)
    r = c.rel_pct(processed)
    ok = np.isfinite(r)
    worst = np.argsort(-np.where(ok, np.abs(r), -1.0))[:4]
    where = ", ".join(f"{c.keys[k][1]} {c.keys[k][2]} {r[k]:+.1f} %" for k in worst if ok[k])
    return (float(np.mean(np.abs(r[ok]))), float(np.median(r[ok])),
            float(np.percentile(np.abs(r[ok]), 90)), int(ok.sum()), where)


def _check(name: str, speed: float, sandc: bool, processed: bool) -> Check:
    mean_abs, med, p90, n, where = _stats(_run(speed, sandc), processed)
    kind = "processed" if processed else "raw"
    return Check(
        AREA, name, "coupled dynamic passage (simulate_passage), same track and train",
        "dynamic", round(mean_abs, 3), "% mean |diff|",
        f"≤ {FLOOR_PCT} % (the calibrated control campaign's error floor)", mean_abs <= FLOOR_PCT,
        note=(f"Manchester car {speed:.0f} m/s, default site, {n} Down seats, {kind} peaks, "
              f"{'with' if sandc else 'without'} the S&C wheel trajectories; surrogate − dynamic: "
              f"median {med:+.2f} %, 90th percentile of |diff| {p90:.2f} %; largest: {where}"),
    )


@case(AREA, "quasi-static surrogate vs dynamic passage, 10 m/s (raw peaks)", slow=True)
def surrogate_low_speed() -> Check:
    return _check("quasi-static surrogate vs dynamic passage at 10 m/s, raw bearer peaks", 10.0, False, False)


@case(AREA, "quasi-static surrogate vs dynamic passage, 45 m/s (processed peaks)", slow=True)
def surrogate_campaign_speed() -> list[Check]:
    return [
        _check("quasi-static surrogate vs dynamic passage at 45 m/s, processed peaks, no S&C geometry",
               45.0, False, True),
        _check("quasi-static surrogate vs dynamic passage at 45 m/s, processed peaks, with the S&C "
               "wheel trajectories", 45.0, True, True),
    ]


def _dynamic_control(mode: str, lines: tuple[str, ...] = ("down",)) -> tuple[float, list[str], float, str]:
    """A control campaign (no hidden effect) of the crossing panel from the DYNAMIC truth, its
    trains alternating over ``lines``, calibrated as ``calibrate --auto --dynamic MODE`` does
    (``auto``: the data choose, :func:`choose_dynamic`; ``on``: always corrected): (baseline
    mean |error| %, effects added, CPU s, what was done). With Up trains the Up loggers are
    kept to the Down loggers' bearers and each sensor is read on its own line's passages, as
    the hidden cases on both lines are (:func:`~crossover_twin.core.diagnosis.hidden.case_campaign`)."""
    import time

    from crossover_twin.core.calibration.data import from_passages, lines_by_time, speeds_by_time
    from crossover_twin.core.calibration.dynamic_correction import choose_dynamic, correct_problem
    from crossover_twin.core.calibration.forward import intercity_train
    from crossover_twin.core.calibration.problem import CalibrationProblem
    from crossover_twin.core.diagnosis.hidden import crop_for
    from crossover_twin.core.diagnosis.hypotheses import auto_loop
    from crossover_twin.core.diagnosis.settings import DEFAULT
    from crossover_twin.core.processing.params import ProcessingParams
    from crossover_twin.core.processing.pipeline import process_streams
    from crossover_twin.core.scenario import (
        CampaignSpec,
        DynamicTruth,
        default_sensor_places,
        run_campaign,
        sensors_for,
    )
    from crossover_twin.core.sensors.mems import MemsParams
    from crossover_twin.core.track.assembly import build_track
    from crossover_twin.io.site import load_site
    from crossover_twin.io.vehicles import site_traffic_consist

    t0 = time.process_time()
    small = crop_for(load_site("default"), (38, 58))
    truth = build_track(small, elements_per_span=4)
    places = default_sensor_places(truth, down=(40, 56))
    if "up" in lines:
        places = [p for p in places if p[0] == "down" or 40 <= p[1] <= 56]
    sl = sensors_for(truth, places, range_g=16.0)
    train = intercity_train(4)
    consist = site_traffic_consist(4, train.name)
    loggers = MemsParams(range_g=16.0, antialias_order=8)
    camp = run_campaign(truth, sl, train,
                        CampaignSpec(n_passages=6, seed=1, dynamic=DynamicTruth(consist), mems=loggers,
                                     lines=lines))
    # the calibrator told the loggers' filter, as `calibrate --logger-filter-order 8` is
    found = process_streams(sl, camp.streams, ProcessingParams(antialias_order=loggers.antialias_order))
    speeds = speeds_by_time(found, [t for t, _, _ in camp.passages], [v for _, v, _ in camp.passages])
    t_ev = [t for t, _, _ in camp.passages]
    meas = from_passages(found, sl, train.name, speeds=speeds, lines=lines_by_time(found, t_ev, camp.lines),
                         cross_line=len(lines) == 1)
    prob = CalibrationProblem(build_track(small), meas, {train.name: train})
    if mode == "auto":
        choice = choose_dynamic(prob, train, consist, DEFAULT.min_score)
        done = choice.summary() if choice is not None else "no passage"
    else:
        correct_problem(prob, train, consist)
        done = "dynamic correction applied (--dynamic on)"
    loop = auto_loop(prob)  # calibrate --auto's loop
    added = [f"{r['effect']} {r['line']} {r.get('bearers')} {r.get('side')}" for r in loop.applied.records]
    return loop.steps[0].mean_abs_error_pct, added, time.process_time() - t0, done


def _quasi_static_choice() -> tuple[bool, str]:
    """The default ``--dynamic auto`` on a campaign made by the quasi-static model (the hidden
    control case of the crossing panel): (the correction applied?, the line said)."""
    from crossover_twin.analysis.validation.calibration import _site
    from crossover_twin.core.calibration.dynamic_correction import choose_dynamic
    from crossover_twin.core.calibration.forward import intercity_train
    from crossover_twin.core.diagnosis.hidden import CASES, case_problem
    from crossover_twin.core.diagnosis.settings import DEFAULT
    from crossover_twin.io.vehicles import site_traffic_consist

    prob = case_problem(CASES["control"], _site())
    train = intercity_train(4)
    choice = choose_dynamic(prob, train, site_traffic_consist(4, train.name), DEFAULT.min_score)
    assert choice is not None
    return choice.applied, choice.summary()


@case(AREA, "dynamic-truth control campaign: the calibrator's default (the data choose the dynamic "
      "correction) and --dynamic on; and the default on a quasi-static campaign", slow=True)
def dynamic_truth_control() -> list[Check]:
    out = []
    note = ("truth: coupled dynamic passages of Class 91 + 4 Mark IV with the S&C trajectories, 4 el/span; "
            "loggers ±16 g with an 8th-order internal low-pass (the default 2nd order aliases the impact "
            "content, docs/decisions.md)")
    for mode in ("auto", "on"):
        err, added, cpu, done = _dynamic_control(mode)
        label = "the default (--dynamic auto)" if mode == "auto" else "--dynamic on"
        out.append(Check(
            AREA, f"dynamic-truth control (crossing panel, 6 passages): effects invented, calibrate {label}",
            "invent nothing on the control", "nothing", ", ".join(added) or "nothing", "",
            "nothing added", not added,
            note=f"{note}; {done}; baseline mean |error| {err:.2f} %; {cpu:.0f} s CPU"))
        if mode == "auto":
            applied = done.startswith("dynamic correction applied")
            out.append(Check(
                AREA, "dynamic-truth control: --dynamic auto applies the correction",
                "the corrected baseline fits dynamic data better", "applied",
                "applied" if applied else "left off", "", "applied", applied, note=done))
    applied, said = _quasi_static_choice()
    out.append(Check(
        AREA, "quasi-static campaign (hidden control case): --dynamic auto leaves the correction off",
        "data made by the quasi-static model carry no impact load", "left off",
        "applied" if applied else "left off", "", "left off", not applied, note=said))
    return out


@case(AREA, "dynamic-truth control campaign with trains on both lines: the calibrator's default (the "
      "data choose the dynamic correction)", slow=True)
def dynamic_truth_control_both_lines() -> list[Check]:
    err, added, cpu, done = _dynamic_control("auto", ("down", "up"))
    note = ("truth: coupled dynamic passages of Class 91 + 4 Mark IV alternating Down / Up (the Up ones over "
            "the Up nose trailing), S&C trajectories, 4 el/span; loggers ±16 g with an 8th-order internal "
            f"low-pass; {done}; baseline mean |error| {err:.2f} %; {cpu:.0f} s CPU")
    applied = done.startswith("dynamic correction applied")
    return [
        Check(AREA, "dynamic-truth control on both lines (crossing panel, 6 passages Down / Up): effects "
              "invented, calibrate --dynamic auto", "invent nothing on the control", "nothing",
              ", ".join(added) or "nothing", "", "nothing added", not added, note=note),
        Check(AREA, "dynamic-truth control on both lines: --dynamic auto applies the correction",
              "the corrected baseline fits dynamic data better", "applied",
              "applied" if applied else "left off", "", "applied", applied, note=done),
    ]
