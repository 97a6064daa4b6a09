"""Mixed traffic without consist events (core/vehicle/identify.py, io/traffic.py): a
campaign of three trains of different axle loads and spacings — a Class 91 + 4 Mark IV and the
Manchester benchmark vehicle, both in the library, and an HST-like power car + 2 coaches that is
not — each passage identified from the array, calibrated by the auto loop, against the
single-consist campaign of the same hidden truth: the same effects must be named. The tests run
the one-void crop with the diagnosis's fixed add rule (test/core/vehicle/test_mixed_traffic.py);
the validation case runs the demo's three voids through the product's auto loop (the evidence
against the effect-free null)."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace
from typing import Any

from crossover_twin.analysis.validation import Check, case
from crossover_twin.core.calibration.data import Measurements
from crossover_twin.core.calibration.forward import AxleTrain, bogie_vehicle, intercity_train
from crossover_twin.core.calibration.problem import CalibrationProblem
from crossover_twin.core.degradation import DegradationState, Void
from crossover_twin.core.diagnosis.hidden import crop_for
from crossover_twin.core.diagnosis.settings import DEFAULT
from crossover_twin.core.processing.pipeline import process_streams
from crossover_twin.core.scenario import (
    Campaign,
    CampaignSpec,
    default_sensor_places,
    run_campaign,
    sensors_for,
)
from crossover_twin.core.track.assembly import build_track
from crossover_twin.io.site import load_site
from crossover_twin.io.traffic import CampaignEvents, Traffic, campaign_measurements
from crossover_twin.io.vehicles import axle_trains

AREA = "calibration"
DEFAULT_TRAIN = intercity_train(4)
Named = tuple[str, str, tuple[int, ...], str | None]


def hst() -> AxleTrain:
    """An HST-like power car (17.8 m, 10.3 m bogie centres, 2.6 m wheelbase, 17.5 t axles) and
    two 23 m coaches (16 m, 2.6 m, 8.5 t): in no library."""
    offs, loads = bogie_vehicle(0.0, 17.8, 10.3, 2.6, 17.5e3 * 9.81)
    for k in range(2):
        o, lo = bogie_vehicle(17.8 + 23.0 * k, 23.0, 16.0, 2.6, 8.5e3 * 9.81)
        offs += o
        loads += lo
    return AxleTrain("hst2", tuple(x - min(offs) for x in offs), tuple(loads))


def mixed_trains(n_intercity: int) -> list[AxleTrain]:
    """``n_intercity`` intercity passages, each followed by an HST or a Manchester vehicle in
    turn (2 x ``n_intercity`` passages)."""
    man = axle_trains()["manchester"]
    out: list[AxleTrain] = []
    for k in range(n_intercity):
        out += [DEFAULT_TRAIN, hst() if k % 2 == 0 else man]
    return out


@dataclass
class TrafficRun:
    campaign: Campaign
    traffic: Traffic
    meas: Measurements
    loop: Any
    named: list[Named]


def calibrate_traffic(
    trains: list[AxleTrain], truth: DegradationState, bearers: tuple[int, int] = (40, 54),
    seed: int = 3, product_loop: bool = False, max_effects: int = 1, under_rail: bool = False,
) -> TrafficRun:
    """A campaign of ``trains`` in turn (one passage each) over the crop ``bearers`` of the
    default site with the hidden ``truth``, no consist events: each passage identified, then
    calibrated — by the auto loop with the fixed add rule (``product_loop`` False: evidence off,
    no intervals) or by the product's auto loop (``calibrate --auto``); ``under_rail``: the
    loggers under the running-rail seats (the demo's), else 0.15 m from the bearer ends."""
    lay = crop_for(load_site("default"), bearers)
    model_truth = build_track(lay, elements_per_span=4).with_degradation(truth)
    places = default_sensor_places(model_truth, down=(bearers[0] + 2, bearers[1] - 2))
    sl = sensors_for(model_truth, places, inset_m=None) if under_rail else sensors_for(model_truth, places)
    camp = run_campaign(model_truth, sl, trains, CampaignSpec(n_passages=len(trains), seed=seed))
    ps = process_streams(sl, camp.streams)
    library = {DEFAULT_TRAIN.name: DEFAULT_TRAIN, **axle_trains()}
    model = build_track(lay)
    data = campaign_measurements(ps, sl, model, CampaignEvents(), library, DEFAULT_TRAIN)
    traffic, meas = data.traffic, data.meas
    prob = CalibrationProblem(model, meas, traffic.trains)
    settings = replace(DEFAULT, max_effects=max_effects)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        if product_loop:
            from crossover_twin.core.diagnosis.hypotheses import auto_loop

            loop = auto_loop(prob, settings=settings)
        else:
            from crossover_twin.core.diagnosis.loop import run_loop

            loop = run_loop(prob, auto=True, evidence="off", intervals=False, settings=settings)
    named = sorted(
        (str(r["effect"]), str(r["line"]), tuple(r["bearers"] or ()), r["side"]) for r in loop.applied.records
    )
    return TrafficRun(camp, traffic, meas, loop, named)


DEMO_VOIDS = DegradationState(voids=tuple(Void("down", b, "6ft", 2.5e-3) for b in (45, 47, 48)))


@case(AREA, "mixed traffic without events names the effects of a single-consist campaign", slow=True)
def mixed_traffic_same_effects() -> Check:
    kw: dict[str, Any] = {"product_loop": True, "max_effects": 4, "under_rail": True}
    single = calibrate_traffic([DEFAULT_TRAIN] * 6, DEMO_VOIDS, **kw)
    mixed = calibrate_traffic(mixed_trains(6), DEMO_VOIDS, **kw)
    hows = sorted({i.how for i in mixed.traffic.ids})
    return Check(
        AREA,
        "mixed traffic (intercity, Manchester, an HST not in the library; no events) against one consist",
        "the single-consist campaign of the same hidden voids (Down 45, 47, 48 6ft, 2.5 mm), crop 40-54, "
        "loggers under the rails (the demo's)",
        "; ".join(f"{e} {ln} {','.join(map(str, b))} {s}" for e, ln, b, s in single.named) or "none",
        "; ".join(f"{e} {ln} {','.join(map(str, b))} {s}" for e, ln, b, s in mixed.named) or "none",
        "",
        "the same effects at the same places",
        mixed.named == single.named and bool(single.named),
        note=f"{len(mixed.traffic.ids)} mixed passages identified as {', '.join(hows)}; "
        f"{mixed.traffic.summary()}",
        details={
            "single_error_pct": round(float(single.loop.steps[-1].mean_abs_error_pct), 3),
            "mixed_error_pct": round(float(mixed.loop.steps[-1].mean_abs_error_pct), 3),
        },
    )
