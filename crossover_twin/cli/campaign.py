"""``crossover-twin campaign``: a site bag from a hidden truth model (the calibrator never sees it)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from crossover_twin.errors import ConfigError

NAME = "campaign"
HELP = "write a synthetic site bag from a truth degradation (finer mesh, sensor imperfections)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--site", required=True, help="site file or built-in name (default, plain)")
    parser.add_argument(
        "--degradation", type=Path, help="TRUTH degradation YAML (hidden from the calibrator)"
    )
    parser.add_argument("--passages", type=int, default=10, help="number of passages (default 10)")
    parser.add_argument("--seed", type=int, default=1, help="random seed of the campaign")
    parser.add_argument(
        "--date",
        default=None,
        metavar="TIME",
        help="when the campaign starts: Unix seconds or ISO 8601 with a zone (default 2023-11-14T22:13:20Z, "
        "Unix 1700000000)",
    )
    parser.add_argument("--speed", type=float, help="fix the speed (m/s); default: 35-55 m/s per passage")
    parser.add_argument(
        "--bearers",
        metavar="A:B",
        help="crop the site to Down bearers A..B (a small site; sensors on bearers A+2..B-2)",
    )
    parser.add_argument(
        "--coaches", type=int, default=4, help="Mark IV coaches behind the Class 91 (default 4)"
    )
    parser.add_argument(
        "--lines",
        default="down",
        metavar="L[,L]",
        help="lines the trains run on, alternating passage by passage: down, up or down,up (default down)",
    )
    parser.add_argument(
        "--truth",
        choices=("quasi-static", "dynamic"),
        default="quasi-static",
        help="bearer motion of the truth: quasi-static (default) or the coupled dynamic passage "
        "(Class 91 + Mark IV rigid-body vehicles from config/vehicles.yaml, S&C wheel trajectories; "
        "on each line of --lines; about 10 s of CPU per passage on the default site)",
    )
    parser.add_argument(
        "--no-sandc", action="store_true", help="with --truth dynamic: no S&C wheel trajectories"
    )
    parser.add_argument(
        "--logger-range", type=float, default=4.0, metavar="G",
        help="full scale of the emulated ADXL345 loggers: 2, 4, 8 or 16 g (default 4)",
    )
    parser.add_argument(
        "--logger-filter-order", type=int, default=2, metavar="N",
        help="order of the loggers' internal low-pass at ODR/2 (default 2, an assumption; a dynamic "
        "truth's impact content aliases through a low order, see docs/decisions.md)",
    )
    parser.add_argument(
        "--logger-inset", default="0.15", metavar="M|rail",
        help="where the loggers are glued: M metres in from their bearer end (default 0.15, as on "
        "site), or 'rail' under the running-rail seat; written as lateral_offset_m in sensors.yaml",
    )
    parser.add_argument(
        "--out", type=Path, required=True, metavar="BAGDIR", help="site bag directory to write"
    )


def crop_arg(lay: object, text: str | None) -> object:
    """The site cropped to ``A:B`` Down bearers (``--bearers``), or unchanged."""
    if not text:
        return lay
    from crossover_twin.core.diagnosis.hidden import crop_for

    try:
        a, b = (int(v) for v in text.split(":"))
    except ValueError:
        raise ConfigError(f"--bearers = {text!r} is not allowed (allowed: A:B, two bearer numbers)") from None
    nums = [x.number for x in lay.bearers_of("down")]  # type: ignore[attr-defined]
    if a not in nums or b not in nums or b - a < 6:
        raise ConfigError(
            f"--bearers = {text!r} is not allowed (allowed: Down bearers {min(nums)}..{max(nums)}, B ≥ A + 6)"
        )
    return crop_for(lay, (a, b))  # type: ignore[arg-type]


def logger_inset_arg(text: str) -> float | None:
    """``--logger-inset``: metres from the bearer end, or None for 'rail' (under the seat)."""
    if str(text).strip().lower() == "rail":
        return None
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not (math.isfinite(v) and 0.0 <= v <= 2.0):
        raise ConfigError(f"--logger-inset = {text!r} is not allowed (allowed: 0 to 2 m, or rail)")
    return v


def run(args: argparse.Namespace) -> int:
    from crossover_twin.core.calibration.forward import intercity_train
    from crossover_twin.core.scenario import (
        CampaignSpec,
        DynamicTruth,
        default_sensor_places,
        run_campaign,
        sensors_for,
    )
    from crossover_twin.core.sensors.mems import MemsParams
    from crossover_twin.core.track.assembly import build_track
    from crossover_twin.io.atomic import check_output_dir
    from crossover_twin.io.degradation import load_degradation
    from crossover_twin.io.site import load_site
    from crossover_twin.io.site_bag import PassageEvent, write_site_bag
    from crossover_twin.io.site_check import site_fingerprint

    check_output_dir(args.out, "--out", new=True)  # before the campaign is simulated
    from crossover_twin.cli.logger_import import start_ns

    t0_ns = start_ns(args.date, "--date") if args.date is not None else None
    if not 1 <= args.passages <= 200:
        raise ConfigError(f"--passages = {args.passages} is not allowed (allowed: 1 to 200)")
    if args.speed is not None and not (math.isfinite(args.speed) and 1.0 <= args.speed <= 60.0):
        raise ConfigError(f"--speed = {args.speed} is not allowed (allowed: 1 to 60 m/s)")
    lines = tuple(v.strip() for v in str(args.lines).split(",") if v.strip())
    if not lines or any(v not in ("down", "up") for v in lines) or len(set(lines)) != len(lines):
        raise ConfigError(f"--lines = {args.lines!r} is not allowed (allowed: down, up or down,up)")
    full_site = load_site(args.site)
    lay = crop_arg(full_site, args.bearers)
    truth_state = load_degradation(args.degradation, lay) if args.degradation else None
    truth = build_track(lay, elements_per_span=4).with_degradation(truth_state)
    places = default_sensor_places(truth)
    if args.bearers:
        a, b = (int(v) for v in args.bearers.split(":"))
        places = default_sensor_places(truth, down=(a + 2, b - 2))
    if args.logger_range not in (2.0, 4.0, 8.0, 16.0):
        raise ConfigError(f"--logger-range = {args.logger_range:g} is not allowed (allowed: 2, 4, 8 or 16 g)")
    if not 1 <= args.logger_filter_order <= 12:
        raise ConfigError(f"--logger-filter-order = {args.logger_filter_order} is not allowed "
                          "(allowed: 1 to 12)")
    inset = logger_inset_arg(args.logger_inset)
    sl = sensors_for(truth, places, range_g=args.logger_range, inset_m=inset)
    mems = MemsParams(range_g=args.logger_range, antialias_order=args.logger_filter_order)
    if not 0 <= args.coaches <= 12:
        raise ConfigError(f"--coaches = {args.coaches} is not allowed (allowed: 0 to 12)")
    train = intercity_train(args.coaches)
    dynamic = None
    if args.truth == "dynamic":
        from crossover_twin.io.vehicles import site_traffic_consist

        dynamic = DynamicTruth(site_traffic_consist(args.coaches, train.name), sandc=not args.no_sandc)
    elif args.no_sandc:
        raise ConfigError("--no-sandc is not allowed without --truth dynamic (allowed: with --truth dynamic)")
    try:
        camp = run_campaign(
            truth,
            sl,
            train,
            CampaignSpec(n_passages=args.passages, seed=args.seed, speed=args.speed, lines=lines,
                         dynamic=dynamic, mems=mems),
        )
    except ValueError as e:  # a line without running rails on this (cropped) site
        raise ConfigError(f"--lines = {args.lines!r} is not allowed here ({e})") from None
    import numpy as np

    t0 = 1_700_000_000.0 if t0_ns is None else t0_ns * 1e-9
    streams = {sid: (np.rint((t + t0) * 1e9).astype(np.int64), a) for sid, (t, a) in camp.streams.items()}
    events = [
        PassageEvent(int((t + t0) * 1e9), i, train.name, v, line=ln)
        for i, ((t, v, _), ln) in enumerate(zip(camp.passages, camp.lines, strict=True))
    ]
    # the bag records the whole site it was laid out on (a crop is the model's choice)
    write_site_bag(args.out, sl, streams, events, site=lay.name, site_fingerprint=site_fingerprint(full_site))
    kind = "quasi-static"
    if dynamic is not None:
        kind = f"dynamic ({'with' if dynamic.sandc else 'no'} S&C trajectories)"
    print(f"wrote {args.out}: {len(sl)} sensors, {len(events)} passages of {train.name}, {kind} truth")
    return 0
