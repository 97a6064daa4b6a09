"""``crossover-twin detectability``: plan a campaign before going to site.

Per bearer side the smallest void gap, per collar the smallest loss of stiffness, that the
planned loggers and traffic would name at the stated false-alarm rate
(:mod:`crossover_twin.core.diagnosis.detectability`); ``DIR/detectability.json`` and a plot
along the crossover, ``DIR/detectability.png``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

NAME = "detectability"
HELP = "the smallest void and collar loss a planned campaign would detect (per bearer side / collar)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--site", default="default", help="site YAML path or built-in name (default, plain)")
    parser.add_argument(
        "--sensors", type=Path,
        help="sensors.yaml of the planned loggers (default: both ends of every Down bearer and of the "
        "jointed Up bearers, 0.15 m in from the bearer ends, as `campaign` places them)",
    )
    parser.add_argument("--passages", type=int, required=True, help="planned number of passages")
    parser.add_argument("--lines", default="down", metavar="L[,L]",
                        help="lines the trains run on, alternating: down, up or down,up (default down)")
    parser.add_argument("--speed", type=float, default=45.0, help="train speed [m/s] (default 45)")
    parser.add_argument("--bearers", metavar="A:B", help="crop the site to Down bearers A..B")
    parser.add_argument("--evidence", choices=("bootstrap", "fast", "off"), default="fast",
                        help="how the threshold is set: the effect-free null of the planned campaign "
                        "(bootstrap or fast, as calibrate --auto), or off (the min_score floor)")
    parser.add_argument("--false-alarm-rate", type=float, default=0.05,
                        help="false-alarm rate per campaign (default 0.05)")
    parser.add_argument("--out", type=Path, required=True, metavar="DIR", help="output directory")


def _plot(path: Path, result: Any, layout: Any) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(11, 6.5), sharex=True,
                                   gridspec_kw={"height_ratios": [3, 1.4]})
    marks = {("down", "cess"): ("o", "C0"), ("down", "6ft"): ("s", "C1"),
             ("up", "cess"): ("^", "C2"), ("up", "6ft"): ("v", "C3")}
    top = 4.5
    for k, ((line, side), (mk, col)) in enumerate(marks.items()):
        rows = [L for L in result.voids if L.line == line and L.side == side]
        if not rows:
            continue
        # a small shift per series, so equal limits stay visible side by side
        x = [layout.bearer(L.line, L.bearer).x + 0.06 * (k - 1.5) for L in rows]
        y = [L.value * 1e3 if L.value is not None else top for L in rows]
        ax1.plot(x, y, mk, color=col, ms=4, label=f"{line.capitalize()} {side}")
    ax1.axhline(top, color="0.6", lw=0.8, ls=":")
    ax1.text(ax1.get_xlim()[0], top, " not detected up to 4 mm", va="bottom", fontsize=8, color="0.4")
    ax1.set_ylabel("smallest detectable void gap [mm]")
    ax1.set_ylim(0, top + 0.5)
    ax1.legend(fontsize=8, ncol=4, loc="upper right")
    ax1.set_title(f"Detectability, threshold {result.threshold:.1f} ({result.threshold_source})", fontsize=9)
    xs = [layout.bearer("down", L.bearer).x for L in result.collars]
    # the collar stiffness at or below which the loss is detected (0: only a broken collar)
    ys = [max(L.value / 1e6, 1e-3) if L.value is not None else 1e-3 for L in result.collars]
    ax2.bar(xs, ys, width=0.4, color=["C4" if L.value is not None else "0.8" for L in result.collars])
    ax2.set_yscale("log")
    ax2.set_ylim(1e-3, 1e6)
    ax2.set_ylabel("collar detected at\n≤ kN/mm (rigid 5e5)", fontsize=8)
    ax2.set_xlabel("chainage along the Down line [m]")
    for a in (ax1, ax2):
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    from crossover_twin.cli.campaign import crop_arg
    from crossover_twin.core.calibration.forward import intercity_train
    from crossover_twin.core.diagnosis.detectability import Plan, detectability
    from crossover_twin.core.diagnosis.evidence import EvidenceSettings
    from crossover_twin.core.scenario import default_sensor_places, sensors_for
    from crossover_twin.core.track.assembly import build_track
    from crossover_twin.errors import ConfigError
    from crossover_twin.io.atomic import atomic_write_json, check_output_dir
    from crossover_twin.io.site import load_site
    from crossover_twin.io.site_bag import read_layout_file

    check_output_dir(args.out, "--out")
    lines = tuple(v.strip() for v in str(args.lines).split(",") if v.strip())
    if not lines or len(set(lines)) != len(lines) or any(v not in ("down", "up") for v in lines):
        raise ConfigError(f"--lines = {args.lines!r} is not allowed (allowed: down, up or down,up)")
    if not 1 <= args.passages <= 200:
        raise ConfigError(f"--passages = {args.passages} is not allowed (allowed: 1 to 200)")
    if not (math.isfinite(args.speed) and 1.0 <= args.speed <= 60.0):
        raise ConfigError(f"--speed = {args.speed} is not allowed (allowed: 1 to 60 m/s)")
    plan = Plan(args.passages, lines, float(args.speed))
    settings = EvidenceSettings(mode=args.evidence, false_alarm_rate=args.false_alarm_rate)
    t0 = time.perf_counter()
    layout = crop_arg(load_site(args.site), args.bearers)
    model = build_track(layout)  # type: ignore[arg-type]
    if args.sensors is not None:
        sensors = read_layout_file(args.sensors)
        model.sensor_points(sensors)  # every logger on a bearer of this site, else one line
    else:
        places = default_sensor_places(model)
        if args.bearers:
            a, b = (int(v) for v in args.bearers.split(":"))
            places = default_sensor_places(model, down=(a + 2, b - 2))
        sensors = sensors_for(model, places)
    res = detectability(model, sensors, intercity_train(4), plan, settings,
                        progress=lambda s: print(f"detectability: {s}", file=sys.stderr))
    args.out.mkdir(parents=True, exist_ok=True)
    doc = {"site": layout.name, "sensors": len(sensors), "passages": plan.n_passages,  # type: ignore[attr-defined]
           "lines": list(plan.lines), "speed_m_per_s": plan.speed_m_s, **res.as_dict(),
           "wall_s": round(time.perf_counter() - t0, 1)}
    atomic_write_json(args.out / "detectability.json", doc)
    _plot(args.out / "detectability.png", res, layout)
    found = [L for L in res.voids if L.value is not None]
    best = min((L.value for L in found), default=None)
    print(f"detectability: {len(found)} of {len(res.voids)} bearer sides detect a void "
          f"(smallest {best * 1e3:.2f} mm), {sum(L.value is not None for L in res.collars)} of "
          f"{len(res.collars)} collars a loss of stiffness; threshold {res.threshold:.1f}; "
          f"{time.perf_counter() - t0:.0f} s -> {args.out}" if best is not None else
          f"detectability: no bearer side detects a void up to 4 mm; -> {args.out}", file=sys.stderr)
    return 0
