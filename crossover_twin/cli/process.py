"""``crossover-twin process BAGDIR --json OUT``: measured bearer deflections from a site bag.

Per sensor: line, bearer, side, deflection per passage with its mean and spread (mm), the
estimated train speed per passage, and the quality flags (values excluded from the mean are
listed with the reason). JSON layout: docs/site-bag-format.md ("Processing output").
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

NAME = "process"
HELP = "measured bearer deflections, train speeds and quality flags from a site bag"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", type=Path, metavar="BAGDIR", help="site bag directory (rosbag2, MCAP)")
    parser.add_argument("--json", type=Path, required=True, metavar="OUT", help="JSON file to write")
    parser.add_argument(
        "--statistic",
        default="peak",
        help="per-passage value: peak (default), axle_mean, or an axle index (0 = first)",
    )
    parser.add_argument(
        "--strict",
        action="store_true",
        help="refuse a bag with odd content (NaN, clock jumps, duplicate stamps, unknown topics ...) "
        "instead of reporting it",
    )
    parser.add_argument(
        "--site",
        default=None,
        help="site file or built-in name: refuse a bag whose sensors.yaml does not fit it (its "
        "recorded site fingerprint, or the sensors' bearers and chainages)",
    )
    parser.add_argument("--force", action="store_true", help="process a bag that does not fit --site")
    parser.add_argument(
        "--chunk-s",
        type=float,
        default=None,
        help="feed the data in chunks of this many seconds (live emulation; same result)",
    )


def _mm(v: float) -> float | None:
    return None if not math.isfinite(v) else round(v * 1e3, 4)


def _f(v: float, nd: int = 4) -> float | None:
    return None if not math.isfinite(v) else round(float(v), nd)


def build_report(bag: Any, passages: list[Any], statistic: str | int) -> dict[str, Any]:
    """The JSON document of ``process`` (also used by the Python API and tests)."""
    from crossover_twin.core.processing import EXCLUDING_FLAGS, summarise
    from crossover_twin.core.processing.channel import IngestCounts

    summ = summarise(passages, bag.layout, statistic)
    t0 = bag.t0_ns * 1e-9
    out_p = []
    for ps in passages:
        out_p.append(
            {
                "index": ps.index,
                "t_start_s": round(ps.t_start_s, 4),
                "t_end_s": round(ps.t_end_s, 4),
                "t_start_unix_s": round(t0 + ps.t_start_s, 4),
                "speed_m_per_s": _f(ps.speed.speed_m_s),
                "direction": ps.speed.direction,
                "speed_sensors": ps.speed.n_sensors,
                "speed_residual_m": _f(ps.speed.residual_m),
                "n_axles": ps.n_axles,
                "n_sensors": len(ps.windows),
                "flags": list(ps.speed.flags),
            }
        )
    speed_of = {ps.index: _f(ps.speed.speed_m_s) for ps in passages}
    sensors: dict[str, Any] = {}
    ingest: dict[str, IngestCounts] = getattr(bag, "ingest_counts", {})
    for spec in bag.layout:
        s = summ[spec.sensor_id]
        per = []
        for idx, w in s.per_passage:
            val = w.value(statistic)
            per.append(
                {
                    "passage": idx,
                    "deflection_mm": _mm(val),
                    "peak_mm": _mm(w.peak_m),
                    "trough_mm": _mm(w.trough_m),
                    "axle_mean_mm": _mm(w.axle_mean_m),
                    "n_axles": len(w.axle_peaks_m),
                    "axle_deflection_mm": [_mm(v) for v in w.axle_peaks_m],
                    "speed_m_per_s": speed_of.get(idx),
                    "used": bool(w.usable and math.isfinite(val)),
                    "flags": list(w.flags),
                    "noise_rms_mm": _mm(w.noise_rms_m),
                    "n_saturated": w.n_saturated,
                    "n_missing": w.n_missing,
                }
            )
        flags = sorted({f for _, w in s.per_passage for f in w.flags})
        cnt = ingest.get(spec.sensor_id)
        sensors[spec.sensor_id] = {
            "line": spec.line,
            "bearer": spec.bearer,
            "side": spec.side,
            "lateral_offset_m": spec.lateral_offset_m,
            "x_m": spec.x_m,
            "deflection_mm": {
                "mean": _mm(s.mean_m),
                "spread": _mm(s.spread_m),
                "n_used": s.n_used,
                "n_excluded": len(s.excluded),
            },
            "trough_mm": {"mean": _mm(s.trough_mean_m), "spread": _mm(s.trough_spread_m)},
            "excluded": [
                {"passage": i, "reasons": sorted(set(fl) & EXCLUDING_FLAGS) or list(fl)}
                for i, fl in s.excluded
            ],
            "passages": per,
            "flags": flags,
            "ingest": cnt.as_dict() if cnt is not None else {},
        }
    return {
        "format": "crossover_twin/process",
        "version": 1,
        "bag": str(bag.path),
        "t0_unix_ns": bag.t0_ns,
        "layout_source": bag.layout_source,
        "statistic": str(statistic),
        "units": {
            "deflection": "mm, + down from the at-rest datum",
            "trough": "mm, + up from the datum",
            "speed": "m/s",
            "time": "s from t0_unix_ns",
        },
        "processing": {
            "band_hz": [2.0, 40.0],
            "butterworth_order": 4,
            "zero_phase": True,
            "integration": "trapezoid x2, linear detrend after each",
            "datum": "mode of the CDF slope (Milne et al. 2018)",
            "excluded_when": sorted(EXCLUDING_FLAGS),
        },
        "bag_issues": bag.issues,
        "passages": out_p,
        "known_passages": [
            {
                "t_unix_s": ev.t_ns * 1e-9,
                "passage_id": ev.passage_id,
                "consist": ev.consist,
                "speed_m_per_s": ev.speed_m_per_s,
                "direction": ev.direction,
                "line": ev.line,
            }
            for ev in bag.passages
        ],
        "sensors": sensors,
    }


def process_bag(
    path: Path,
    statistic: str | int = "peak",
    chunk_s: float | None = None,
    strict: bool = False,
    site: Any = None,
) -> dict[str, Any]:
    """The ``process`` document of a bag; with ``site`` (a SiteLayout) the bag must fit it."""
    from crossover_twin.io.site_bag import read_site_bag

    bag = read_site_bag(path)  # before the processing imports: a bad bag is refused at once
    if site is not None:
        from crossover_twin.io.site_check import check_bag_site

        check_bag_site(str(path), bag.layout, bag.site_fingerprint, site)
    if strict:
        from crossover_twin.io.bag_checks import strict_check

        strict_check(bag.issues, str(path))
    from crossover_twin.core.processing import SiteProcessor

    sp = SiteProcessor(bag.layout)
    if chunk_s is None:
        for sid, (t, a) in bag.streams.items():
            sp.feed(sid, t, a)
    else:
        sp = _chunked(bag, chunk_s)
    sp.flush()
    bag.ingest_counts = {sid: ch.counts for sid, ch in sp.channels.items()}  # type: ignore[attr-defined]
    return build_report(bag, sp.passages, statistic)


def _chunked(bag: Any, chunk_s: float) -> Any:
    import numpy as np

    from crossover_twin.core.processing import SiteProcessor

    sp = SiteProcessor(bag.layout)
    ids = list(bag.streams)
    t_hi = max((float(bag.streams[i][0][-1]) for i in ids if bag.streams[i][0].size), default=0.0)
    edges = np.arange(0.0, t_hi + 2 * chunk_s, chunk_s)
    cuts = {i: np.searchsorted(bag.streams[i][0], edges) for i in ids}
    for k in range(edges.size - 1):
        for i in ids:
            j0, j1 = cuts[i][k], cuts[i][k + 1]
            if j1 > j0:
                sp.feed(i, bag.streams[i][0][j0:j1], bag.streams[i][1][j0:j1])
        sp.poll()
    return sp


def run(args: argparse.Namespace) -> int:
    from crossover_twin.errors import config_error
    from crossover_twin.io.atomic import atomic_write_json, check_output_file

    check_output_file(args.json, "--json")
    stat: str | int = args.statistic
    if stat not in ("peak", "axle_mean"):
        try:
            stat = int(stat)
        except ValueError:
            raise config_error("--statistic", args.statistic, "peak, axle_mean or an axle index") from None
    if args.chunk_s is not None and not (math.isfinite(args.chunk_s) and args.chunk_s > 0):
        raise config_error("--chunk-s", args.chunk_s, "a positive number of seconds")
    site = None
    if args.site is not None and not args.force:
        from crossover_twin.io.site import load_site

        site = load_site(args.site)
    report = process_bag(args.bag, stat, args.chunk_s, strict=args.strict, site=site)
    atomic_write_json(args.json, report)
    n_p = len(report["passages"])
    n_ex = sum(s["deflection_mm"]["n_excluded"] for s in report["sensors"].values())
    print(
        f"{len(report['sensors'])} sensors, {n_p} passages, {n_ex} sensor-passage values excluded "
        f"(see 'excluded') -> {args.json}",
        file=sys.stderr,
    )
    return 0
