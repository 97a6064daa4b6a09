"""``crossover-twin calibrate``: compare, failure map, diagnosis, effects, report."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from crossover_twin.errors import ConfigError, config_error, shown

if TYPE_CHECKING:  # pragma: no cover
    from crossover_twin.core.diagnosis import Candidate
    from crossover_twin.core.layout import SiteLayout

NAME = "calibrate"
HELP = "calibrate trackbed stiffness on a site bag, map failures, diagnose and add effects"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", type=Path, metavar="BAG", help="site bag directory")
    parser.add_argument("--site", required=True, help="site file or built-in name")
    parser.add_argument("--degradation", type=Path, help="initial degradation YAML (optional)")
    parser.add_argument(
        "--auto",
        action="store_true",
        help="keep adding the best effect while its score beats the effect-free null (--evidence) and 10",
    )
    parser.add_argument(
        "--add",
        action="append",
        default=[],
        metavar="EFFECT:LINE:BEARER[:SIDE][:VALUE]",
        help="add an effect, e.g. void:down:45:6ft:2.0 (gap mm) or connection:down:47",
    )
    parser.add_argument("--report", type=Path, required=True, metavar="DIR", help="report directory")
    parser.add_argument(
        "--force",
        action="store_true",
        help="calibrate a bag whose sensors.yaml does not fit --site (another site's fingerprint, "
        "or sensors on bearers or chainages the site does not have)",
    )
    parser.add_argument(
        "--bearers",
        metavar="A:B",
        help="crop the site to Down bearers A..B (as the campaign was run with)",
    )
    parser.add_argument(
        "--coaches", type=int, default=4,
        help="Mark IV coaches behind the Class 91 of the default consist (class91+Nxmk4), the one "
        "assumed for a passage whose train neither an event names nor the array identifies (default 4)"
    )
    parser.add_argument(
        "--vehicles",
        type=Path,
        default=None,
        help="vehicles file whose consists the passages' trains are (events name them; passages "
        "without events are matched to them by axle spacing); default config/vehicles.yaml",
    )
    parser.add_argument(
        "--logger-filter-order", type=int, default=2, metavar="N",
        help="order of the loggers' internal low-pass at half their sample rate, for the aliasing "
        "estimate (default 2, the ADXL345 model; a record cannot tell it, so say it when it is steeper)",
    )
    parser.add_argument(
        "--gain-sigma",
        type=float,
        default=None,
        metavar="REL",
        help="prior sigma of each logger's gain (relative scale error after its +-1 g calibration), "
        "fitted as a nuisance per sensor; default 0.01 (the loggers' stated residual), 0 = off",
    )
    parser.add_argument(
        "--no-matched",
        action="store_true",
        help="do not read every sensor at every passage event (matched readings, below the detector "
        "floor); by default they are read when every event carries a speed, and the diagnosis "
        "re-scores its leading candidates with the other line's readings",
    )
    parser.add_argument(
        "--no-passages",
        action="store_true",
        help="do not re-score the leading diagnosis candidates by how each sensor varies from "
        "passage to passage (measured against the model's per-passage prediction, one load factor "
        "per passage); by default they are",
    )
    parser.add_argument(
        "--evidence",
        default=None,
        metavar="{bootstrap,fast,off}",
        help="how --auto decides to add an effect: its score must beat the largest score the same "
        "screening finds on effect-free replicates of the fitted baseline (parametric bootstrap) "
        "at --false-alarm-rate; 'fast' refits the replicates by Gauss-Newton steps and refits "
        "fewer candidates, 'off' keeps the fixed score > 10; default fast",
    )
    parser.add_argument(
        "--false-alarm-rate",
        type=float,
        default=None,
        metavar="ALPHA",
        help="false-alarm rate per campaign of --evidence (0 < ALPHA < 1), default 0.05",
    )
    parser.add_argument(
        "--n-bootstrap",
        type=int,
        default=None,
        metavar="N",
        help="effect-free replicates of --evidence, default 39 (bootstrap) or 19 (fast)",
    )
    parser.add_argument(
        "--dynamic",
        nargs="?",
        const="on",
        default="auto",
        choices=("auto", "on", "off"),
        help="correct the quasi-static model by the dynamic passage (one coupled vehicle-track run "
        "per 7.5 m/s of the passage speeds, with the site's S&C wheel trajectories). auto (the "
        "default): fit the stiffness baseline with and without the correction and keep the one "
        "that fits the data better (data from real trains over S&C carry impact loads at the "
        "switch and the nose); on (or --dynamic alone): always; off: never. Needs one Class 91 + "
        "Mark IV consist for every passage; see core/calibration/dynamic_correction.py",
    )


ADD_FORM = "EFFECT:LINE:BEARER[:SIDE][:VALUE]"
_SIDES = ("cess", "6ft")
_FAULTS = ("swap", "exclude")
_NEEDS_SIDE = ("void", "weld_dip")  # their state / load field is one rail seat's


def _edge_unit(unit: str) -> tuple[str, float]:
    """The unit a user types for an SI parameter unit, and the factor from it to SI."""
    return {"m": ("mm", 1e-3), "N/m": ("kN/mm", 1e6)}.get(unit, ("", 1.0))


def parse_add(text: str, layout: SiteLayout) -> Candidate:
    """One ``--add EFFECT:LINE:BEARER[:SIDE][:VALUE]`` as a diagnosis candidate, checked against
    the effect's parameter (number, bounds, at the units of the command line: mm, kN/mm) and the
    site ``layout`` (line, bearer, joint); anything else is a one-line :class:`ConfigError`."""
    from crossover_twin.core.diagnosis import Candidate
    from crossover_twin.core.effects import Place, all_effects

    def bad(field: str, value: object, allowed: str) -> ConfigError:
        return ConfigError(
            f"--add {shown(text)}: {field} = {shown(value)} is not allowed (allowed: {allowed})"
        )

    eff = all_effects()
    parts = text.split(":")
    if parts[0] not in eff:
        raise bad("effect", parts[0], ", ".join(eff))
    e = eff[parts[0]]
    if len(parts) < 3:
        raise ConfigError(f"--add {shown(text)} is not allowed (allowed: {ADD_FORM})")
    lines = sorted({b.line for b in layout.bearers})
    line = parts[1]
    if line not in lines:
        raise bad("line", line, ", ".join(lines))
    on_line = f"a bearer number of the {line} line, {layout.bearer_range(line)}"
    try:
        bearer = int(parts[2])
    except ValueError:
        raise bad("bearer", parts[2], on_line) from None
    if not layout.has_bearer(line, bearer):
        raise bad("bearer", bearer, on_line)
    if e.name == "connection":
        joints = layout.joints()
        if bearer not in joints:
            shown_joints = ", ".join(map(str, joints[:12])) + (" ..." if len(joints) > 12 else "")
            raise bad("bearer", bearer, f"a jointed bearer: {shown_joints or 'none in this site'}")
    side = parts[3] if len(parts) > 3 and parts[3] in _SIDES else None
    rest = parts[4:] if side else parts[3:]
    detail = None
    if e.data_effect:
        if len(rest) > 1:
            raise ConfigError(
                f"--add {shown(text)} is not allowed (allowed: {e.name}:LINE:BEARER[:SIDE][:swap|exclude])"
            )
        detail = rest[0] if rest else ("swap" if side is None else "exclude")
        if detail not in _FAULTS:
            raise bad("fault", detail, ", ".join(_FAULTS))
        if detail == "exclude" and side is None:
            raise ConfigError(
                f"--add {shown(text)}: side is missing (allowed: cess or 6ft after the bearer, the sensor "
                "to exclude)"
            )
        return Candidate(e, Place(line, (bearer,), side, detail), (), 0.0, 0.0, 0.0)
    if side is None and rest and not _is_number(rest[0]):
        # neither a side nor a number where SIDE or VALUE goes
        value = f" or a number ({e.params[0].name})" if e.params else ""
        raise bad("side", rest[0], ", ".join(_SIDES) + value)
    if e.name in _NEEDS_SIDE and side is None:
        raise ConfigError(
            f"--add {shown(text)}: side is missing (allowed: cess or 6ft after the bearer; a {e.name} "
            "is at one rail seat)"
        )
    if len(rest) > len(e.params):
        n = len(e.params)
        names = f" ({', '.join(p.name for p in e.params)})" if n else ""
        raise ConfigError(
            f"--add {shown(text)}: values = {shown(':'.join(rest))} are too many "
            f"(allowed: {n} value{'' if n == 1 else 's'} for {e.name}{names})"
        )
    vals: list[float] = []
    for i, p in enumerate(e.params):
        unit, to_si = _edge_unit(p.unit)
        lo, hi = p.lo / to_si, p.hi / to_si
        if i >= len(rest):
            vals.append(p.grid[len(p.grid) // 2])
            continue
        if p.continuous:
            allowed = f"a number, {lo:g} to {hi:g}" + (f" {unit}" if unit else "")
        else:
            allowed = "one of " + ", ".join(f"{g / to_si:g}" for g in p.grid)
        try:
            v = float(rest[i])
        except ValueError:
            raise bad(p.name, rest[i], allowed) from None
        if not (math.isfinite(v) and lo <= v <= hi) or (not p.continuous and v * to_si not in p.grid):
            raise bad(p.name, rest[i], allowed)
        vals.append(v * to_si)
    return Candidate(e, Place(line, (bearer,), side, detail), tuple(vals), 0.0, 0.0, 0.0)


def _evidence_settings(args: argparse.Namespace) -> object:
    """The --evidence, --false-alarm-rate and --n-bootstrap options as the loop's settings, each
    bad value a one-line :class:`ConfigError` naming the option (checked before the bag is read)."""
    from crossover_twin.core.diagnosis.evidence import MODES, N_BOOTSTRAP_MAX, settings_of

    if args.evidence is not None and args.evidence not in MODES:
        raise config_error("--evidence", args.evidence, ", ".join(MODES))
    a = args.false_alarm_rate
    if a is not None and not (math.isfinite(a) and 0.0 < a < 1.0):
        raise config_error("--false-alarm-rate", a, "a number between 0 and 1 (exclusive), e.g. 0.05")
    n = args.n_bootstrap
    if n is not None and not 1 <= n <= N_BOOTSTRAP_MAX:
        raise config_error("--n-bootstrap", n, f"an integer 1 ... {N_BOOTSTRAP_MAX}")
    return settings_of(args.evidence, n, a)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def run(args: argparse.Namespace) -> int:
    import math
    import time
    import warnings

    import numpy as np

    from crossover_twin.analysis.console import wrap
    from crossover_twin.analysis.report import effect_line, write_report
    from crossover_twin.api import dynamic_correction
    from crossover_twin.cli.campaign import crop_arg
    from crossover_twin.core.calibration.forward import intercity_train
    from crossover_twin.core.calibration.problem import GAIN_SIGMA_MAX, CalibrationProblem
    from crossover_twin.core.diagnosis import DiagnosisSettings, run_loop
    from crossover_twin.core.processing.params import ProcessingParams
    from crossover_twin.core.processing.pipeline import process_streams
    from crossover_twin.core.track.assembly import build_track
    from crossover_twin.io.atomic import check_output_dir
    from crossover_twin.io.degradation import degradation_to_dict, load_degradation
    from crossover_twin.io.site import load_site
    from crossover_twin.io.site_bag import read_site_bag
    from crossover_twin.io.traffic import bag_events, campaign_measurements
    from crossover_twin.io.vehicles import axle_train, axle_trains

    # Sensors without usable passages are all-NaN rows by design (flagged in the failure map);
    # numpy's warnings about their empty means say nothing the report does not.
    warnings.filterwarnings("ignore", "Mean of empty slice|Degrees of freedom", RuntimeWarning)
    t0 = time.perf_counter()
    if not 1 <= args.logger_filter_order <= 16:
        raise config_error("--logger-filter-order", args.logger_filter_order, "1 to 16")
    if args.gain_sigma is not None and not (
        math.isfinite(args.gain_sigma) and 0.0 <= args.gain_sigma <= GAIN_SIGMA_MAX
    ):
        # checked before the bag is read and processed (minutes on a long campaign)
        raise config_error("--gain-sigma", args.gain_sigma, f"0 ... {GAIN_SIGMA_MAX:g} (relative, e.g. 0.01)")
    ev_settings = _evidence_settings(args)
    check_output_dir(args.report, "--report")
    full_site = load_site(args.site)
    lay = crop_arg(full_site, args.bearers)
    # every --add is checked against the site before the bag is read and processed
    adds = [parse_add(a, lay) for a in args.add]
    init = load_degradation(args.degradation, lay) if args.degradation else None
    bag = read_site_bag(args.bag)
    if not args.force:
        from crossover_twin.io.site_check import check_bag_site

        check_bag_site(str(args.bag), bag.layout, bag.site_fingerprint, lay, full_site=full_site)
    default_train = intercity_train(args.coaches)
    # the known consists: the vehicles file's and the default intercity (checked before processing)
    library = {default_train.name: default_train, **axle_trains(args.vehicles)}
    chain = ProcessingParams(antialias_order=args.logger_filter_order)
    passages = process_streams(bag.layout, bag.streams, chain)
    if not passages:
        raise ConfigError(f"{args.bag}: no train passage found in the data (allowed: a bag with passages)")
    model = build_track(lay)
    # each passage's train: its event's consist, else identified from the array's axle spacing;
    # matched readings (every sensor read at every event, with that event's train) when every
    # event carries a speed
    data = campaign_measurements(
        passages, bag.layout, model, bag_events(bag), library, default_train,
        resolve=lambda name: axle_train(name, args.vehicles),
        streams=None if args.no_matched else bag.streams,
    )
    meas, traffic = data.meas, data.traffic
    print(wrap(f"trains: {traffic.summary()}"))
    if traffic.resolution_note():
        print(wrap(traffic.resolution_note()))
    prob = CalibrationProblem(model, meas, traffic.trains, state=init, gain_sigma=args.gain_sigma)
    settings = DiagnosisSettings(passages=not args.no_passages)
    # the correction must earn what an added effect must: a fall of the misfit beyond min_score
    dynamic = dynamic_correction(prob, args.dynamic, settings.min_score)
    if args.dynamic != "off":
        print(wrap(str(dynamic.pop("said"))))
    else:
        dynamic.pop("said")
    tty = sys.stdout.isatty()
    if args.auto and not adds:
        from crossover_twin.core.diagnosis.hypotheses import auto_loop

        # the rough-bed reading against the effects a sound-bed prior names (hypotheses.py)
        loop = auto_loop(prob, progress=(print if tty else None),  # type: ignore[arg-type]
                         settings=settings, evidence=ev_settings)
    else:
        loop = run_loop(
            prob,
            adds=adds,
            auto=args.auto,
            progress=(print if tty else None),  # type: ignore[arg-type]
            settings=settings,
            evidence=ev_settings,
        )
    limits = None
    if args.auto:
        from crossover_twin.analysis.report import collar_limits_report
        from crossover_twin.core.diagnosis.detectability import limits_after

        found, threshold = limits_after(loop, prob)
        limits = collar_limits_report(found, threshold)
        rows = limits["collars"]
        if rows:
            n_deg = sum(1 for r in rows if r["degraded_detected"])
            n_brk = sum(1 for r in rows if r["detected_at_or_below_kN_per_mm"] is not None)
            print(wrap(f"collars this campaign can name: a degraded one at {n_deg} of {len(rows)}, a broken "
                      f"one at {n_brk} (report.md, 'What this campaign cannot name')"))
    deg = degradation_to_dict(loop.final_state)
    write_report(
        args.report,
        loop,
        prob,
        deg,
        {
            "n_passages": len(passages),
            "matched_readings": data.matched,
            "passage_consistency": not args.no_passages,
            "dynamic_correction": dynamic,
            "collar_limits": limits,
            # the campaign's effect-free null and add threshold (core/diagnosis/evidence.py)
            "evidence": loop.null.as_dict()
            if loop.null is not None
            else {
                "mode": "off" if args.auto else None,
                "method": "fixed min_score 10 (no stated false-alarm rate)"
                if args.auto
                else "no --auto: nothing scored against a null",
            },
            "wall_s": round(time.perf_counter() - t0, 1),
            "trains": {
                "passages": traffic.rows([int(p.index) for p in passages]),
                "how": "event: the passage's consist event named it; matched: its axle spacing, from the "
                "sensor array's axle times and speed, matched a known consist; measured: no match, its "
                "measured spacing with axle loads from the axle peaks; assumed: neither, the default "
                f"consist {default_train.name}; axle_resolution_m: axles closer than this come out "
                "as one (the bearer's deflection bowl under one axle, and the chain's 40 Hz at speed)",
            },
            "passage_speeds": [
                {
                    "passage": p.passage_id,
                    "line": p.line,
                    "speed_m_s": round(p.speed, 3),
                    "source": p.speed_source,
                    "array_estimate_m_s": round(p.array_speed, 3) if np.isfinite(p.array_speed) else None,
                }
                for p in meas.passages
            ],
            "campaign": {
                "bag": str(args.bag),
                "t0_unix_s": round(bag.t0_ns * 1e-9, 3),
                "site": full_site.name,
                "site_fingerprint": bag.site_fingerprint,
            },
        },
        site=lay,
    )
    from crossover_twin.analysis.console import candidate_table
    from crossover_twin.analysis.report import diagnosis_entry

    failing = [r.sensor_id for r in loop.failure.rows if r.fails]
    print(wrap(f"failure map after the last step: {len(failing)} of {len(loop.failure.rows)} sensors fail"
              + (f" ({', '.join(failing)})" if failing else "") + "; the table is in the report"))
    print("top candidates (the evidence of each is in the report):")
    for line in candidate_table([diagnosis_entry(c) for c in loop.diagnosis]):
        print(f"  {line}")
    for s in loop.steps:
        print(f"{s.name}: mean |error| {s.mean_abs_error_pct:.2f} %, {s.n_full_solves} full solves")
        for rec in s.effects_added:
            print(wrap(f"  {effect_line(rec)}", indent="    "))
    for rej in loop.rejected:
        print(f"  taken back: {rej['effect']} {rej.get('line') or ''} {rej.get('bearers') or ''} "
              f"{rej.get('side') or ''} (score {rej['score']:.1f}; mean |error| "
              f"{rej['error_before_pct']:.2f} -> {rej['error_after_pct']:.2f} %)")
    n_alias = int(np.count_nonzero(loop.meas.aliasing))
    if n_alias:
        print(f"aliasing: {n_alias} of {len(loop.meas.sensors)} sensors carry content folded from above half "
              f"their sample rate (loggers' low-pass taken as order {args.logger_filter_order}, "
              "--logger-filter-order); down-weighted (report.md)")
    print(f"wrote {args.report / 'report.json'}")
    return 0
