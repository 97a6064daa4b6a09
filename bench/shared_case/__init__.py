"""The case shared with the open-source peers (ROSE, railFE): plain ballasted track, sleepers every
0.65 m, UIC60 (60E1) rail, pads 120 kN/mm, trackbed 40 kN/mm per rail seat, one wheelset whose
wheels each carry 60.95 kN, 50 m/s, dt 0.1 ms (the peers' figures: docs/benchmarks.md,
bench_shared).

:func:`site_text` writes the site file of any length from ``config/site_plain.yaml``'s
parameters with the 60E1 section; ``site_shared.yaml`` is its 70 m instance
(``SITE.write_text(site_text())``) and ``vehicles_shared.yaml`` the single-wheelset consist
``shared_wheel``.
"""

from __future__ import annotations

from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
SITE = HERE / "site_shared.yaml"
VEHICLES = HERE / "vehicles_shared.yaml"
CONSIST = "shared_wheel"
SPEED_M_S = 50.0
DT_S = 1e-4
WHEEL_LOAD_N = 60.95e3
SPACING_M = 0.65

UIC60 = ("  60E1: {E_GPa: 210, poisson: 0.3, shear_coefficient: 0.4, area_m2: 0.00767, "
         "inertia_m4: 3.0383e-05, mass_kg_per_m: 60.21}   # EN 13674-1 60E1 (UIC60)")


def site_text(length_m: float = 70.0) -> str:
    """The shared-case site file of ``length_m`` of track (sleepers 0 … n-1 at 0.65 m)."""
    plain = (ROOT / "config" / "site_plain.yaml").read_text(encoding="utf-8")
    head = plain.split("\nbearers:\n", 1)[0]
    lines = []
    for ln in head.splitlines():
        if ln.startswith("#"):
            continue
        if ln.startswith("site:"):
            ln = f"site: shared_{length_m:g}m"
        elif ln.lstrip().startswith("56E1:"):
            ln = UIC60
        lines.append(ln.replace("section: 56E1", "section: 60E1"))
    n = int(round(length_m / SPACING_M))
    out = [
        "# The peers' shared case (bench/shared_case/__init__.py writes this file): "
        f"{length_m:g} m plain track, UIC60,",
        "# pads 120 kN/mm, trackbed 40 kN/mm per rail seat, G44 sleepers every 0.65 m.",
        *lines,
        "bearers:",
    ]
    for i in range(n):
        x = round(SPACING_M * i, 6)
        out.append(f"  - {{line: down, number: {i}, x_m: {x:g}, y_min_m: -1.3, length_m: 2.6, kind: sleeper, "
                   "usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}")
    return "\n".join(out) + "\n"


ROSE = {
    "ms_per_step_min": 1.97,
    "ms_per_step_median": 2.69,
    "whole_process_s_min": 32.9,
    "whole_process_s_median": 44.0,
    "peak_rss_mb": 1222.0,
    "dof": 756,
}
"""ROSE (PlatypusBytes/ROSE, Python, sparse LU once, Hertz iterated) on this case, timed from
outside the project on this machine class (2 cores, 3 alternating rounds, load 4-6): the
figures the team shared with the issue. The bench sets them beside ours; it never runs ROSE
unless ``CROSSOVER_TWIN_PEER_CMD`` names a command that does."""
