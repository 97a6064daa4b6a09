"""``crossover-twin receptance``: point and transfer receptance above a bearer, 10–3000 Hz."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

NAME = "receptance"
HELP = "frequency response (receptance) of a rail above a bearer, 10-3000 Hz"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--site", default="default", help="site YAML path or built-in name (default, plain)")
    parser.add_argument("--bearer", type=int, required=True, help="bearer number (on --line)")
    parser.add_argument("--rail", default="cess", help="cess or 6ft (running rail of --line) or a rail name")
    parser.add_argument("--line", default="down", choices=("down", "up"))
    parser.add_argument("--degradation", type=Path, help="degradation YAML applied first")
    parser.add_argument("--f-min", type=float, default=10.0, help="lowest frequency (Hz)")
    parser.add_argument("--f-max", type=float, default=3000.0, help="highest frequency (Hz)")
    parser.add_argument("--n", type=int, default=300, help="number of frequencies (log spaced)")
    parser.add_argument("--json", type=Path, required=True, help="output JSON file")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from crossover_twin.core.solver.receptance import receptance
    from crossover_twin.core.track.assembly import build_track
    from crossover_twin.errors import config_error
    from crossover_twin.io.atomic import atomic_write_json, check_output_file
    from crossover_twin.io.degradation import load_degradation
    from crossover_twin.io.site import load_site

    check_output_file(args.json, "--json")
    if not (math.isfinite(args.f_min) and math.isfinite(args.f_max) and 0 < args.f_min < args.f_max <= 20000):
        raise config_error("--f-min/--f-max", f"{args.f_min}/{args.f_max}", "0 < f-min < f-max ≤ 20000 Hz")
    if not 2 <= args.n <= 5000:
        raise config_error("--n", args.n, "2 to 5000")
    layout = load_site(args.site)
    if not layout.has_bearer(args.line, args.bearer):
        raise config_error(
            "--bearer",
            args.bearer,
            f"a bearer number on the {args.line} line of {layout.name} ({layout.bearer_range(args.line)})",
        )
    model = build_track(layout)
    if args.degradation is not None:
        model = model.with_degradation(load_degradation(args.degradation, layout))
    si = model.seat_info
    if args.rail in ("cess", "6ft"):
        row = si.index(args.line, args.bearer, args.rail)
        rail = str(si.rail[row])
    elif args.rail in model.rails:
        rail = args.rail
        row = None
    else:
        raise config_error("--rail", args.rail, "cess, 6ft or one of " + ", ".join(model.rails))
    x = layout.bearer(args.line, args.bearer).x
    outs = [("rail_point", model.rails[rail].load_matrix(x, model.n_dof))]
    labels_seat = []
    for side in ("cess", "6ft"):
        try:
            r = si.index(args.line, args.bearer, side)
        except KeyError:
            continue
        outs.append((f"rail_{side}", model.rail_seat[r]))
        outs.append((f"bearer_{side}", model.seat[r]))
        labels_seat.append(side)
    del row
    rec = receptance(model, rail, x, outputs=outs, freq=np.geomspace(args.f_min, args.f_max, args.n))
    res = {
        "site": layout.name,
        "line": args.line,
        "bearer": args.bearer,
        "rail": rail,
        "x_m": x,
        "freq_Hz": [round(float(f), 4) for f in rec.freq],
        "units": "mm/kN (magnitude), deg (phase)",
        "point": "rail_point",
        "responses": {},
    }
    for i, lbl in enumerate(rec.labels):
        res["responses"][lbl] = {
            "magnitude_mm_per_kN": [float(v) * 1e6 for v in np.abs(rec.H[i])],
            "phase_deg": [float(v) for v in np.degrees(np.angle(rec.H[i]))],
        }
    res["peaks_Hz"] = [round(float(f), 2) for f in rec.peaks(0)]
    atomic_write_json(args.json, res)
    print(
        f"receptance: {layout.name} {args.line} {args.bearer} {rail}: "
        f"peaks {res['peaks_Hz'][:6]} Hz -> {args.json}",
        file=sys.stderr,
    )
    return 0
