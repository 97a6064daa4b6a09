#!/usr/bin/env python3
"""Grow the voids of a degradation file by the settlement law of ``core/forecast.py``: the truth of
a later synthetic campaign of the same site (the README's campaigns-over-time walk-through).

    .venv/bin/python tools/grow_voids.py config/demo_truth_2019.yaml --site default \\
        --years 4 --out truth_2023.yaml [--beta-ref 4e-10] [--m 1.5] [--axles-per-year 660000]

Each void's gap becomes g0 + beta_ref (F / F_ref)^m N, N = years x axles per year, F the ballast
force the as-designed site carries at that bearer side under an axle (``ballast_force_under_axle``).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from crossover_twin.core.forecast import ballast_force_under_axle, void_gap  # noqa: E402
from crossover_twin.core.track.assembly import build_track  # noqa: E402
from crossover_twin.io.degradation import load_degradation, save_degradation  # noqa: E402
from crossover_twin.io.site import load_site  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("truth", type=Path)
    p.add_argument("--site", default="default")
    p.add_argument("--years", type=float, required=True)
    p.add_argument("--beta-ref", type=float, default=4e-10, help="gap growth under F_ref [m per axle]")
    p.add_argument("--m", type=float, default=1.5, help="force exponent of the law")
    p.add_argument("--axles-per-year", type=float, default=6.6e5)
    p.add_argument("--out", type=Path, required=True)
    a = p.parse_args(argv)
    site = load_site(a.site)
    state = load_degradation(a.truth, site)
    forces = ballast_force_under_axle(build_track(site), [(v.line, v.bearer, v.side) for v in state.voids])
    n = a.years * a.axles_per_year
    voids = tuple(
        replace(v, gap=float(void_gap(v.gap, a.beta_ref, a.m, f, n)))
        for v, f in zip(state.voids, forces, strict=True)
    )
    save_degradation(a.out, replace(state, voids=voids))
    for v, f in zip(voids, forces, strict=True):
        print(f"{v.line} {v.bearer} {v.side}: ballast force {f / 1e3:.1f} kN, gap {v.gap * 1e3:.3f} mm")
    return 0


if __name__ == "__main__":
    sys.exit(main())
