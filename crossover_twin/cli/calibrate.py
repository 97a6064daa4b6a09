"""``crossover-twin calibrate``: compare, failure map, diagnosis, effects, report."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from crossover_twin.errors import ConfigError, config_error

NAME = "calibrate"
HELP = "calibrate trackbed stiffness on a site bag, map failures, diagnose and add effects"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", type=Path, metavar="BAG", help="site bag directory")
    parser.add_argument("--site", required=True, help="site file or built-in name")
    parser.add_argument("--degradation", type=Path, help="initial degradation YAML (optional)")
    parser.add_argument("--auto", action="store_true", help="keep adding the best effect while ΔBIC > 10")
    parser.add_argument(
        "--add",
        action="append",
        default=[],
        metavar="EFFECT:LINE:BEARER[:SIDE][:VALUE]",
        help="add an effect, e.g. void:down:45:6ft:2.0 (gap mm) or connection:down:47",
    )
    parser.add_argument("--report", type=Path, required=True, metavar="DIR", help="report directory")
    parser.add_argument(
        "--bearers",
        metavar="A:B",
        help="crop the site to Down bearers A..B (as the campaign was run with)",
    )
    parser.add_argument(
        "--coaches", type=int, default=4, help="coaches of the consist when the bag has no events"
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
        "per passage); by default they are (decision S7-PASS)",
    )
    parser.add_argument(
        "--dynamic",
        action="store_true",
        help="correct the quasi-static model by the dynamic passage (one coupled vehicle-track run "
        "per 7.5 m/s of the passage speeds, with the site's S&C wheel trajectories): for data from "
        "real trains over S&C; see core/calibration/dynamic_correction.py",
    )


def parse_add(text: str, layout: object) -> object:
    from crossover_twin.core.calibration.diagnosis import Candidate
    from crossover_twin.core.effects import Place, all_effects

    eff = all_effects()
    parts = text.split(":")
    if parts[0] not in eff:
        raise ConfigError(f"--add {text!r}: effect = {parts[0]!r} is not allowed (allowed: {', '.join(eff)})")
    e = eff[parts[0]]
    try:
        line = parts[1]
        bearer = int(parts[2])
    except (IndexError, ValueError):
        raise ConfigError(
            f"--add {text!r} is not allowed (allowed: EFFECT:LINE:BEARER[:SIDE][:VALUE])"
        ) from None
    side = parts[3] if len(parts) > 3 and parts[3] in ("cess", "6ft") else None
    rest = parts[4:] if side else parts[3:]
    vals: tuple[float, ...] = ()
    if e.params:
        p = e.params[0]
        v = float(rest[0]) if rest else p.grid[len(p.grid) // 2]
        if rest and p.unit == "m":
            v *= 1e-3
        if not p.lo <= v <= p.hi:
            raise ConfigError(
                f"--add {text!r}: {p.name} = {rest[0] if rest else v} is not allowed "
                f"(allowed: {p.lo} to {p.hi} {p.unit})"
            )
        vals = (v,)
    detail = rest[0] if e.data_effect and rest else ("swap" if e.data_effect and side is None else None)
    if e.data_effect and detail is None:
        detail = "exclude"
    return Candidate(e, Place(line, (bearer,), side, detail), vals, 0.0, 0.0, 0.0)


def run(args: argparse.Namespace) -> int:
    import math
    import time
    import warnings

    import numpy as np

    from crossover_twin.analysis.report import write_report
    from crossover_twin.cli.campaign import crop_arg
    from crossover_twin.core.calibration.data import from_passages, lines_by_time, speeds_by_time
    from crossover_twin.core.calibration.diagnosis import run_loop
    from crossover_twin.core.calibration.forward import intercity_train
    from crossover_twin.core.calibration.problem import GAIN_SIGMA_MAX, CalibrationProblem
    from crossover_twin.core.processing.pipeline import process_streams
    from crossover_twin.core.track.assembly import build_track
    from crossover_twin.io.degradation import degradation_to_dict, load_degradation
    from crossover_twin.io.site import load_site
    from crossover_twin.io.site_bag import read_site_bag

    # Sensors without usable passages are all-NaN rows by design (flagged in the failure map);
    # numpy's warnings about their empty means say nothing the report does not.
    warnings.filterwarnings("ignore", "Mean of empty slice|Degrees of freedom", RuntimeWarning)
    t0 = time.perf_counter()
    if args.gain_sigma is not None and not (
        math.isfinite(args.gain_sigma) and 0.0 <= args.gain_sigma <= GAIN_SIGMA_MAX
    ):
        # checked before the bag is read and processed (minutes on a long campaign)
        raise config_error("--gain-sigma", args.gain_sigma, f"0 ... {GAIN_SIGMA_MAX:g} (relative, e.g. 0.01)")
    lay = crop_arg(load_site(args.site), args.bearers)
    init = load_degradation(args.degradation, lay) if args.degradation else None
    bag = read_site_bag(args.bag)
    train = intercity_train(args.coaches)
    for ev in bag.passages:
        if ev.consist and ev.consist != train.name and ev.consist.endswith("xmk4"):
            train = intercity_train(int(ev.consist.split("+")[-1].split("x")[0]))
    passages = process_streams(bag.layout, bag.streams)
    if not passages:
        raise ConfigError(f"{args.bag}: no train passage found in the data (allowed: a bag with passages)")
    evs = sorted(bag.passages, key=lambda e: e.t_ns)
    for e in evs:
        if e.line not in ("down", "up"):
            raise ConfigError(
                f"{args.bag}: passage {e.passage_id} line = {e.line!r} is not allowed (allowed: down, up)"
            )
    t_ev = [(e.t_ns - bag.t0_ns) * 1e-9 for e in evs]
    lines = lines_by_time(passages, t_ev, [e.line for e in evs])
    # the event's speed when the bag carries one, else the sensor-array estimate (PassageInfo.speed_source)
    speeds = speeds_by_time(passages, t_ev, [e.speed_m_per_s for e in evs])
    # matched readings (decision S6-JOINT): every sensor read at every passage event's axle
    # times, which needs each event's speed; used by the diagnosis when both lines ran
    matched_kw: dict[str, object] = {}
    ev_speeds = [float(e.speed_m_per_s) for e in evs]
    if not args.no_matched and evs and all(math.isfinite(v) and v > 0 for v in ev_speeds):
        from crossover_twin.core.calibration.data import event_of
        from crossover_twin.core.processing.matched import matched_readings

        matched_kw = {
            "matched": matched_readings(bag.layout, bag.streams, t_ev, ev_speeds, train.offsets),
            "events": event_of(passages, t_ev),
        }
    meas = from_passages(
        passages,
        bag.layout,
        train.name,
        lines=lines,
        cross_line=len(set(lines)) <= 1,
        speeds=speeds,
        **matched_kw,  # type: ignore[arg-type]
    )
    model = build_track(lay)
    prob = CalibrationProblem(model, meas, {train.name: train}, state=init, gain_sigma=args.gain_sigma)
    if args.dynamic:
        from crossover_twin.core.calibration.dynamic_correction import correct_problem
        from crossover_twin.io.vehicles import site_traffic_consist

        n_coaches = (len(train.axle_loads) - 4) // 4
        df = correct_problem(prob, train, site_traffic_consist(n_coaches, train.name))
        if df is None:
            print("dynamic correction: no Down passage, none applied")
        else:
            print(
                f"dynamic correction: {df.speeds.size} dynamic passage(s) at "
                f"{', '.join(f'{v:.1f}' for v in df.speeds)} m/s, factors "
                f"{float(np.min(df.factor)):.2f}-{float(np.max(df.factor)):.2f} ({df.cpu_s:.1f} s CPU)"
            )
    adds = [parse_add(a, lay) for a in args.add]
    tty = sys.stdout.isatty()
    loop = run_loop(
        prob,
        adds=adds,
        auto=args.auto,
        progress=(print if tty else None),  # type: ignore[arg-type]
        passages=not args.no_passages,
    )
    deg = degradation_to_dict(loop.final_state)
    write_report(
        args.report,
        loop,
        prob,
        deg,
        {
            "n_passages": len(passages),
            "matched_readings": bool(matched_kw),
            "passage_consistency": not args.no_passages,
            "wall_s": round(time.perf_counter() - t0, 1),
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
        },
    )
    if tty:
        print(loop.failure.table())
        for i, c in enumerate(loop.diagnosis[:8]):
            print(f"{i + 1}. ({c.score:.1f}) {c.evidence}")
    for s in loop.steps:
        print(f"{s.name}: mean |error| {s.mean_abs_error_pct:.2f} %, {s.n_full_solves} full solves")
    print(f"wrote {args.report / 'report.json'}")
    return 0
