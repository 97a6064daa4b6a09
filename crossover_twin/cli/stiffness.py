"""``crossover-twin stiffness``: composite stiffness and static displacements per bearer per rail."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

NAME = "stiffness"
HELP = "composite stiffness (100 kN per rail above each bearer) and static displacements"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--site", default="default", help="site YAML path or built-in name (default, plain)")
    parser.add_argument("--degradation", type=Path, help="degradation YAML applied before the analysis")
    parser.add_argument("--json", type=Path, required=True, help="output JSON file")
    parser.add_argument("--load-kN", type=float, default=100.0, help="load per rail (kN, default 100)")
    parser.add_argument(
        "--elements-per-span", type=int, default=None, help="rail elements per bearer span (1-4)"
    )


def run(args: argparse.Namespace) -> int:
    import math

    from crossover_twin.core.solver.static import composite_stiffness
    from crossover_twin.core.track.assembly import build_track
    from crossover_twin.errors import config_error
    from crossover_twin.io.atomic import atomic_write_json, check_output_file
    from crossover_twin.io.degradation import load_degradation
    from crossover_twin.io.site import load_site

    check_output_file(args.json, "--json")
    if not (math.isfinite(args.load_kN) and 0 < args.load_kN <= 1000):
        raise config_error("--load-kN", args.load_kN, "0 < load ≤ 1000 kN")
    if args.elements_per_span is not None and not 1 <= args.elements_per_span <= 4:
        raise config_error("--elements-per-span", args.elements_per_span, "1 to 4")
    t0 = time.perf_counter()
    layout = load_site(args.site)
    model = build_track(layout, elements_per_span=args.elements_per_span)
    if args.degradation is not None:
        model = model.with_degradation(load_degradation(args.degradation, layout))
    lines = tuple(ln for ln in ("down", "up") if any(b.line == ln for b in layout.bearers))
    cs = composite_stiffness(model, load=args.load_kN * 1e3, lines=lines)
    out: dict[str, dict[str, dict[str, dict[str, float]]]] = {}
    for line, num, side, k, r, b in zip(
        cs.line, cs.bearer, cs.side, cs.k, cs.rail, cs.bearer_disp, strict=True
    ):
        out.setdefault(str(line), {}).setdefault(str(int(num)), {})[str(side)] = {
            "k_kN_per_mm": round(float(k) / 1e6, 4),
            "rail_mm": round(float(r) * 1e3, 5),
            "bearer_mm": round(float(b) * 1e3, 5),
        }
    atomic_write_json(args.json, out)
    n = int(cs.k.size)
    print(
        f"stiffness: {layout.name}: {n} rail seats, {model.n_dof} DOF, "
        f"{time.perf_counter() - t0:.2f} s -> {args.json}",
        file=sys.stderr,
    )
    return 0
