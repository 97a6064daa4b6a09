"""Hidden-effect cases: a TRUTH degradation on a small cropped site, a campaign from it (finer
mesh, emulated MEMS, speed and load varying per passage), and the calibrator's auto loop on
the processed data only. Used by the hidden-effect tests, the validation cases and the bench.

Each case names what the pipeline must find: ``(effect, line, bearer, side)`` (side None when
it does not apply). :func:`run_case` returns the loop result and the named places.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from crossover_twin.core.calibration.data import (
    Measurements,
    event_of,
    from_passages,
    lines_by_time,
    speeds_by_time,
)
from crossover_twin.core.calibration.forward import AxleTrain, intercity_train
from crossover_twin.core.calibration.problem import CalibrationProblem
from crossover_twin.core.degradation import ConnectionState, DegradationState, TrackbedStiffness, Void
from crossover_twin.core.diagnosis.hypotheses import auto_loop
from crossover_twin.core.diagnosis.loop import LoopResult, run_loop
from crossover_twin.core.diagnosis.settings import DEFAULT
from crossover_twin.core.layout import SiteLayout
from crossover_twin.core.processing.matched import matched_readings
from crossover_twin.core.processing.pipeline import PassageResult, process_streams
from crossover_twin.core.scenario import (
    Campaign,
    CampaignSpec,
    SensorFault,
    crop_layout,
    default_sensor_places,
    run_campaign,
    sensors_for,
)
from crossover_twin.core.sensors.layout import SensorLayout
from crossover_twin.core.track.assembly import build_track

Expect = tuple[str, str, int, str | None]


@dataclass(frozen=True)
class HiddenCase:
    """``bearers`` (first, last) Down bearers of the crop; sensors on both sides of the Down
    bearers two inside the crop ends (plus the jointed Up bearers); ``truth`` the hidden state;
    ``faults`` data faults; ``expect`` what must be named (empty: the control); ``lines``
    the lines the campaign's trains run on, alternating."""

    name: str
    bearers: tuple[int, int]
    truth: DegradationState
    expect: tuple[Expect, ...]
    faults: tuple[SensorFault, ...] = ()
    n_passages: int = 4
    seed: int = 3
    max_effects: int = 1
    lines: tuple[str, ...] = ("down",)
    event_speed: bool = True
    """Use the passage events' speed (True, as a site bag with TrainPassage events) or the
    sensor-array estimate only (False)."""
    bed_cv: float = 0.0
    """Coefficient of variation of an independent bearer-to-bearer trackbed under the effects
    (:func:`variable_bed`; 0: the layout's homogeneous bed), e.g. 0.35."""
    bed_seed: int = 1

    def truth_on(self, layout: SiteLayout) -> DegradationState:
        """The whole hidden truth on the crop ``layout``: the variable bed (if any) under the
        case's own state (whose trackbed entries, e.g. a soft Up block, win)."""
        if self.bed_cv <= 0.0:
            return self.truth
        return variable_bed(layout, self.bed_cv, self.bed_seed).merged(self.truth)


BED_RANGE = (12e6, 108e6)
"""Range of a variable bed's trackbed stiffness [N/m per sleeper end] (12-108 kN/mm)."""


def variable_bed(layout: SiteLayout, cv: float, seed: int, median: float = 40e6) -> DegradationState:
    """An independent log-normal trackbed per (line, bearer, side) of ``layout``: ``median``
    [N/m per sleeper end], coefficient of variation ``cv``, clipped to BED_RANGE; the same
    draws for the same layout, cv and seed."""
    keys = sorted((b.line, b.number, side) for b in layout.bearers for side in ("cess", "6ft"))
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0xBED]))
    s = float(np.sqrt(np.log1p(cv * cv)))
    k = np.clip(median * np.exp(s * rng.standard_normal(len(keys))), *BED_RANGE)
    return DegradationState(
        trackbed=tuple(
            TrackbedStiffness(ln, b, sd, float(kk)) for (ln, b, sd), kk in zip(keys, k, strict=True)
        )
    )


CASES: dict[str, HiddenCase] = {
    c.name: c
    for c in (
        HiddenCase("control", (40, 54), DegradationState(), ()),
        HiddenCase(
            "void_long_bearer",
            (40, 54),
            DegradationState(voids=(Void("down", 47, "6ft", 2.5e-3),)),
            (("void", "down", 47, "6ft"),),
        ),
        HiddenCase(
            "broken_joint",
            (40, 54),
            DegradationState(connections=(ConnectionState(47, "broken"),)),
            (("connection", "down", 47, None),),
            lines=("down", "up"),
            # 14 passages (7 Down + 7 Up), not 4: the broken collar's
            # own-line change is absorbed by a local softening, and its cross-line signature is
            # ~0.01 mm per passage (D047 cess under Up trains -0.025 -> -0.011 mm, Up 46-48 under
            # Down trains +-0.006-0.008 mm) against the matched readings' sigma 0.011-0.019 mm,
            # so the evidence grows with the passages. Measured (seed 3, the diagnosis's matched
            # re-scoring, named above 10): score -3.4 at 4, +1.2 at 8, +11.2 at 10, +9.8 at 12,
            # +17.2 at 14, +26.2 at 16, +40.2 at 20: 14 is the smallest count from which it is
            # named at every count measured (a day of traffic at a site gives far more). The
            # 4-passage score is kept as the detection limit (validation "broken joint:
            # evidence with the below-floor matched readings (4 passages)").
            n_passages=14,
        ),
        HiddenCase(
            "plain_sleeper_void",
            (-16, -2),
            DegradationState(voids=(Void("down", -9, "cess", 2.0e-3),)),
            (("void", "down", -9, "cess"),),
        ),
        HiddenCase(
            "soft_adjacent_track",
            (40, 54),
            DegradationState(
                trackbed=tuple(
                    TrackbedStiffness("up", b, s, 10e6) for b in range(44, 51) for s in ("cess", "6ft")
                )
            ),
            (("adjacent_track_support", "up", 47, None),),
            lines=("down", "up"),
            # 14 passages (7 Down + 7 Up) like the broken-joint case, not 4:
            # trains alternate between the lines, so 4 passages gave each sensor 2 and the Down
            # sensors, which the soft Up bed does not move, kept a 1.67 % floor (0.94 % at 7, the
            # one-line crop's 0.91 % at 4). Measured (seed 3): x2.14 at 4, x2.64 at 8, x3.33 at
            # 14, x3.44 at 20 passages, the same block named at every count.
            n_passages=14,
        ),
        HiddenCase(
            "sensor_swap",
            (40, 54),
            DegradationState(),
            (("sensor_fault", "down", 46, None),),
            faults=(SensorFault("swap", "down", 46),),
        ),
        # a realistically variable bed (independent bearer to bearer, thesis ch. 5-6: "high
        # variability in ballast support"): a control, and a void on such a bed
        HiddenCase("variable_bed_control", (40, 54), DegradationState(), (), bed_cv=0.35, bed_seed=1),
        HiddenCase(
            "void_on_variable_bed",
            (40, 54),
            DegradationState(voids=(Void("down", 47, "6ft", 2.5e-3),)),
            (("void", "down", 47, "6ft"),),
            bed_cv=0.25,
            bed_seed=2,
        ),
        HiddenCase(
            "combination_void_and_swap",
            (40, 54),
            DegradationState(voids=(Void("down", 47, "6ft", 2.5e-3),)),
            (("void", "down", 47, "6ft"), ("sensor_fault", "down", 43, None)),
            faults=(SensorFault("swap", "down", 43),),
            max_effects=2,
        ),
    )
}


PLACE_TOLERANCE = 1
"""A true effect counts as named when the added one is within this many bearers of it."""
ORACLE_TOLERANCE = 0.15
"""A case's final error may exceed the oracle's by this fraction (15 %)."""


@dataclass
class CaseResult:
    case: HiddenCase
    loop: LoopResult
    meas: Measurements
    found: list[Expect]  # effects added by the auto loop, as (effect, line, bearer, side)
    baseline_err_pct: float
    final_err_pct: float
    wall_s: dict[str, float] = field(default_factory=dict)
    oracle_err_pct: float = float("nan")
    """Mean |error| of the same measurements calibrated with the true degradation given (the
    truth's effects in the model and its data faults corrected, only the stiffness fitted):
    the floor the auto loop is judged against (:func:`oracle_error`)."""
    problem: CalibrationProblem | None = None
    """The calibrator's problem the auto loop ran on (its model-form σ as chosen)."""

    @property
    def error_ratio(self) -> float:
        return self.baseline_err_pct / max(self.final_err_pct, 1e-9)

    @property
    def oracle_ratio(self) -> float:
        """Final error over the oracle's (1.0 = as good as knowing the truth)."""
        return self.final_err_pct / max(self.oracle_err_pct, 1e-9)

    def yardstick(self, tolerance: float = ORACLE_TOLERANCE) -> dict[str, Any]:
        """The three judgements of a case: (a) every true effect named (class, line, side, the
        place within ±1 bearer), (b) nothing else invented, (c) the final error within
        ``tolerance`` (15 %) of the oracle's."""
        missed = [e for e in self.case.expect if not self.named(e)]
        invented = self.invented()
        within = bool(np.isfinite(self.oracle_err_pct) and self.oracle_ratio <= 1.0 + tolerance)
        return {
            "named": not missed,
            "missed": missed,
            "nothing_invented": not invented,
            "invented": invented,
            "final_err_pct": self.final_err_pct,
            "oracle_err_pct": self.oracle_err_pct,
            "oracle_ratio": self.oracle_ratio,
            "within_oracle": within,
            "passes": not missed and not invented and within,
        }

    def added(self) -> list[tuple[str, str, tuple[int, ...], str | None]]:
        """The effects the auto loop added, one per record: (effect, line, bearers, side)."""
        out = []
        for rec in self.loop.applied.records:
            bs = rec.get("bearers") or []
            side = rec.get("side")
            out.append(
                (
                    str(rec["effect"]),
                    str(rec["line"]),
                    tuple(int(b) for b in (bs if isinstance(bs, list) else [])),
                    None if side is None else str(side),
                )
            )
        return out

    def invented(self) -> list[tuple[str, str, tuple[int, ...], str | None]]:
        """Added effects that are none of the expected ones (an expected effect added over
        several bearers, e.g. a softened Up block containing the expected bearer, is one)."""
        return [
            a
            for a in self.added()
            if not any(
                a[0] == e[0]
                and a[1] == e[1]
                and any(abs(b - e[2]) <= PLACE_TOLERANCE for b in a[2])
                and (e[3] is None or a[3] is None or a[3] == e[3])
                for e in self.case.expect
            )
        ]

    def named(self, e: Expect) -> bool:
        """The auto loop added effect ``e``: same class and line, one of its bearers within
        ±1 (PLACE_TOLERANCE) of the expected one, the same side when the expectation gives one."""
        for f in self.found:
            if (
                f[0] == e[0]
                and f[1] == e[1]
                and abs(f[2] - e[2]) <= PLACE_TOLERANCE
                and (e[3] is None or f[3] == e[3])
            ):
                return True
        return False


SLOW_CASES: dict[str, HiddenCase] = {
    c.name: c
    for c in (
        # the demo's truth on the crop: voids under three adjacent long bearers
        HiddenCase(
            "adjacent_voids",
            (40, 54),
            DegradationState(voids=tuple(Void("down", b, "6ft", 2.5e-3) for b in (45, 47, 48))),
            tuple(("void", "down", b, "6ft") for b in (45, 47, 48)),
            max_effects=3,
        ),
        # variable beds of other draws, and a void with a broken collar on a variable bed
        HiddenCase("variable_bed_control_b", (40, 54), DegradationState(), (), bed_cv=0.35, bed_seed=3),
        HiddenCase("variable_bed_control_c", (40, 54), DegradationState(), (), bed_cv=0.20, bed_seed=4),
        # several defects at once on both lines' traffic: two broken collars away from
        # the nose, and voids with a degraded collar
        HiddenCase(
            "two_broken_collars",
            (40, 54),
            DegradationState(connections=(ConnectionState(43, "broken"), ConnectionState(51, "broken"))),
            (("connection", "down", 43, None), ("connection", "down", 51, None)),
            lines=("down", "up"),
            n_passages=14,
            max_effects=2,
        ),
        HiddenCase(
            "voids_and_degraded_collar",
            (40, 54),
            DegradationState(
                voids=(Void("down", 45, "6ft", 2.5e-3),),
                connections=(ConnectionState(50, "degraded"),),
            ),
            (("void", "down", 45, "6ft"), ("connection", "down", 50, None)),
            lines=("down", "up"),
            n_passages=14,
            max_effects=2,
        ),
    )
}
"""Hidden cases too slow for the test suite (one to two minutes each): ``validate`` runs them."""


def crop_for(site: SiteLayout, bearers: tuple[int, int]) -> SiteLayout:
    """The cropped layout from Down bearer ``bearers[0]`` to ``bearers[1]`` (inclusive)."""
    xs = {b.number: b.x for b in site.bearers_of("down")}
    return crop_layout(site, xs[bearers[0]] - 0.01, xs[bearers[1]] + 0.01)


@dataclass(frozen=True)
class CaseCampaign:
    """A hidden case's campaign as the calibrator receives it (never the truth model)."""

    layout: SiteLayout
    """The cropped site the calibrator models."""
    sensors: SensorLayout
    """The campaign's sensor layout (SensorLayout entries)."""
    train: AxleTrain
    """The nominal consist the calibrator is told (AxleTrain)."""
    campaign: Campaign
    """The emulated loggers' streams and the passage events."""
    found: list[PassageResult]
    """The site chain's processed passages."""
    event_times: list[float]
    """Each passage event's time [s]."""
    lines: list[str]
    """Each processed passage's line (from the events)."""
    speeds: list[float] | None
    """Each processed passage's speed from its event [m/s], or None (array estimate)."""

    def problem(self, case: HiddenCase, **from_passages_kw: Any) -> CalibrationProblem:
        """The calibrator's problem: the measurements (:func:`from_passages`, with extra keyword
        arguments such as ``matched=``) and its own model of the crop (never the truth)."""
        meas = from_passages(
            self.found,
            self.sensors,
            self.train.name,
            lines=self.lines,
            cross_line=len(set(case.lines)) == 1,
            speeds=self.speeds,
            **from_passages_kw,
        )
        return CalibrationProblem(build_track(self.layout), meas, {self.train.name: self.train})


def case_campaign(
    case: HiddenCase, site: SiteLayout, n_passages: int | None = None, seed: int | None = None
) -> CaseCampaign:
    """The campaign of a case from its hidden truth (finer mesh, emulated loggers), processed by
    the site chain; ``n_passages`` / ``seed`` override the case's."""
    small = crop_for(site, case.bearers)
    truth = build_track(small, elements_per_span=4).with_degradation(case.truth_on(small))
    inner = (case.bearers[0] + 2, case.bearers[1] - 2)
    places = default_sensor_places(truth, down=inner)
    if "up" in case.lines:
        # Up trains: the Up sensors near the crop ends see the wheel loads' end taper (the Up
        # rails of a crop are short), so they are kept to the same inner bearers as the Down ones
        places = [p for p in places if p[0] == "down" or inner[0] <= p[1] <= inner[1]]
    sl = sensors_for(truth, places)
    train = intercity_train(4)
    spec = CampaignSpec(
        n_passages=case.n_passages if n_passages is None else n_passages,
        seed=case.seed if seed is None else seed,
        faults=case.faults,
        lines=case.lines,
    )
    camp = run_campaign(truth, sl, train, spec)
    found_passages = process_streams(sl, camp.streams)
    t_ev = [t for t, _, _ in camp.passages]
    lines = lines_by_time(found_passages, t_ev, camp.lines)
    # the campaign's passage events carry the speed (as its site bag's TrainPassage does)
    speeds = None
    if case.event_speed:
        speeds = speeds_by_time(found_passages, t_ev, [v for _, v, _ in camp.passages])
    return CaseCampaign(small, sl, train, camp, found_passages, t_ev, lines, speeds)


def case_problem(
    case: HiddenCase, site: SiteLayout, matched: bool = False, cc: CaseCampaign | None = None
) -> CalibrationProblem:
    """The calibrator's problem of a case: :func:`case_campaign` (or ``cc``), and the
    calibrator's model of the crop (never the truth); ``matched``: with every sensor's matched
    reading at every passage (``Measurements.matched``), as a site bag with
    passage events allows."""
    cc = cc or case_campaign(case, site)
    if not matched:
        return cc.problem(case)
    mr = matched_readings(
        cc.sensors,
        cc.campaign.streams,
        cc.event_times,
        [v for _, v, _ in cc.campaign.passages],
        cc.train.offsets,
    )
    return cc.problem(case, matched=mr, events=event_of(cc.found, cc.event_times))


def oracle_measurements(case: HiddenCase, meas: Measurements) -> Measurements:
    """The measurements with the case's data faults corrected as the truth knows them: a swap
    exchanged back, a dead, noisy or saturated logger left out."""
    for f in case.faults:
        if f.kind == "swap":
            meas = meas.swapped(f.line, f.bearer)
        else:
            meas = meas.without(meas.sensors[meas.index(f.line, f.bearer, f.side)].sensor_id)
    return meas


def oracle_error(case: HiddenCase, prob: CalibrationProblem) -> float:
    """Mean |error| [%] of ``prob``'s measurements calibrated with the true degradation given:
    the truth's voids, joints, USP and trackbed in the model (the trackbed of the measured
    bearers as the starting point of the fit), its data faults corrected, no effect searched.
    The same as ``calibrate BAG --degradation TRUTH`` without ``--auto``."""
    oracle = prob.fresh(meas=oracle_measurements(case, prob.meas), state=case.truth_on(prob.base.layout))
    loop = run_loop(oracle, auto=False)
    return float(loop.steps[-1].mean_abs_error_pct)


def run_case(case: HiddenCase, site: SiteLayout, matched: bool = True) -> CaseResult:
    """Campaign from the hidden truth, then the calibrator's auto loop (never sees the truth).
    ``matched``: the measurements carry the matched readings and the diagnosis re-scores its
    leading candidates with the cross-line ones (they are only usable when
    both lines' trains were measured: a one-line campaign's other-line loggers have no clear
    passage to measure their clocks on)."""
    t0 = time.perf_counter()
    cc = case_campaign(case, site)
    prob = case_problem(case, site, matched=matched, cc=cc)
    meas = prob.meas
    t1 = time.perf_counter()
    oracle = oracle_error(case, cc.problem(case))
    t1o = time.perf_counter()
    loop = auto_loop(prob, settings=replace(DEFAULT, max_effects=case.max_effects, matched=matched))
    t2 = time.perf_counter()
    found: list[Expect] = []
    for rec in loop.applied.records:
        bearers = rec.get("bearers") or []
        side = rec.get("side")
        for b in bearers if isinstance(bearers, list) else []:
            found.append((str(rec["effect"]), str(rec["line"]), int(b), None if side is None else str(side)))
    return CaseResult(
        case,
        loop,
        meas,
        found,
        loop.steps[0].mean_abs_error_pct,
        loop.steps[-1].mean_abs_error_pct,
        {"campaign": t1 - t0, "oracle": t1o - t1, "calibrate": t2 - t1o},
        oracle,
        prob,
    )


__all__ = ["CASES", "SLOW_CASES", "CaseResult", "HiddenCase", "case_problem", "crop_for", "run_case", "np"]
