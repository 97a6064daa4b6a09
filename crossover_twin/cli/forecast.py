"""``crossover-twin forecast REPORT_OR_BAG ... --site SITE --threshold-mm G --out DIR``: when each
void is expected to pass a gap, from the campaigns' history.

The inputs are those of ``compare`` (reports, site bags calibrated in turn, twin MCAP logs). Every
void seen in two or more campaigns is fitted by the settlement law of ``core/forecast.py`` (Sato's
cumulative law, its long-term rate scaled by the ballast force the model computes at that bearer
side to a power, as in Varandas et al.); the forecast is the date the gap reaches
``--threshold-mm``, with a 90 % interval. Writes ``DIR/forecast.json``, ``DIR/forecast.md`` and
``DIR/forecast.png``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

NAME = "forecast"
HELP = "fit a ballast settlement law to the campaigns' void gaps and forecast when each passes --threshold-mm"

YEAR_S = 365.25 * 86400.0
HORIZON_YEARS = 50.0
"""Dates further than this after the last campaign are printed as "after <year>" (the JSON keeps
the number)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "inputs",
        nargs="+",
        type=Path,
        metavar="REPORT_OR_BAG",
        help="campaigns as for compare: report directories, site bags, twin MCAP logs",
    )
    parser.add_argument("--site", required=True, help="site file or built-in name (the ballast forces)")
    parser.add_argument("--threshold-mm", type=float, required=True, help="gap to forecast [mm], e.g. 3")
    parser.add_argument("--out", type=Path, required=True, metavar="DIR", help="output directory")
    parser.add_argument(
        "--axles-per-year",
        type=float,
        default=6.6e5,
        help="axle passes per year over the site (default 660000: ~50 intercity trains a day)",
    )
    parser.add_argument(
        "--m",
        type=float,
        default=None,
        metavar="EXP",
        help="hold the law's force exponent (default: fitted when the voids' forces differ "
        "by more than 10 %%, else held at 1)",
    )
    parser.add_argument(
        "--gap-sigma-mm",
        type=float,
        default=0.1,
        help="uncertainty of a gap that comes without an interval (twin logs) [mm], default 0.1",
    )
    parser.add_argument("--bearers", default=None, metavar="A:B", help="crop for calibrating bags")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from crossover_twin.analysis.compare import check_one_site, order
    from crossover_twin.cli.compare import campaigns_of
    from crossover_twin.core.forecast import (
        F_REF_N,
        Z90,
        VoidHistory,
        ballast_force_under_axle,
        fit_void_growth,
        threshold_crossing,
    )
    from crossover_twin.core.track.assembly import build_track
    from crossover_twin.errors import ConfigError, config_error
    from crossover_twin.io.atomic import (
        atomic_write_json,
        atomic_write_text,
        check_output_dir,
        make_output_dir,
    )
    from crossover_twin.io.degradation import parse_degradation
    from crossover_twin.io.site import load_site

    if not (math.isfinite(args.threshold_mm) and 0.0 < args.threshold_mm <= 50.0):
        raise config_error("--threshold-mm", args.threshold_mm, "0 to 50 mm")
    if not (math.isfinite(args.axles_per_year) and 1.0 <= args.axles_per_year <= 1e9):
        raise config_error("--axles-per-year", args.axles_per_year, "1 to 1e9 axle passes per year")
    if args.m is not None and not (math.isfinite(args.m) and 0.0 <= args.m <= 10.0):
        raise config_error("--m", args.m, "0 to 10")
    if not (math.isfinite(args.gap_sigma_mm) and 0.0 < args.gap_sigma_mm <= 10.0):
        raise config_error("--gap-sigma-mm", args.gap_sigma_mm, "0 to 10 mm")
    check_output_dir(args.out, "--out")
    site = load_site(args.site)
    for p in args.inputs:
        if not p.exists():
            raise ConfigError(f"{p}: does not exist (allowed: a report, a site bag or a twin MCAP log)")
    camps = order(campaigns_of(list(args.inputs), args.out, args.site, args.bearers))
    check_one_site(camps)
    if len(camps) < 2 or any(c.t_unix_s is None for c in camps):
        raise ConfigError(
            "inputs: a forecast needs two or more dated campaigns (allowed: reports written by "
            "this version of calibrate, which record the campaign date, or twin MCAP logs)"
        )
    t_ref = float(camps[0].t_unix_s)  # type: ignore[arg-type]
    keys = sorted({k for c in camps for k in c.state if k.startswith("void ")})
    history: list[VoidHistory] = []
    places = []
    seen: dict[str, tuple[list[float], list[Any]]] = {}
    for k in keys:
        n, g, s = [], [], []
        when, band = [], []
        for c in camps:
            e = c.state.get(k)
            if e is None:
                continue
            when.append(round(1970 + float(c.t_unix_s) / YEAR_S, 3))  # type: ignore[arg-type]
            band.append([e.lo, e.hi] if e.lo is not None else None)
            n.append((float(c.t_unix_s) - t_ref) / YEAR_S * args.axles_per_year)  # type: ignore[arg-type]
            g.append(e.value * 1e-3)
            s.append(
                (
                    (e.hi - e.lo) / (2 * Z90)
                    if e.lo is not None and e.hi is not None and e.hi > e.lo
                    else args.gap_sigma_mm
                )
                * 1e-3
            )
        if len(n) >= 2:
            _, line, bearer, side = k.split()
            places.append((line, int(bearer), side))
            history.append(VoidHistory(k, math.nan, np.array(n), np.array(g), np.array(s)))
            seen[k] = (when, band)
    if not history:
        raise ConfigError("inputs: no void is found in two or more campaigns (nothing to forecast)")
    # the ballast force each void's bearer side carries under an axle: the latest campaign's fitted
    # trackbed on the site, without the voids (the load the sound support would carry)
    latest = next((c for c in reversed(camps) if c.source.endswith(".json")), None)
    state = None
    if latest is not None:
        import json

        doc = json.loads(Path(latest.source).read_text(encoding="utf-8"))
        deg = dict((doc.get("final") or {}).get("degradation") or {})
        deg["voids"] = []
        state = parse_degradation(deg, latest.source, site)
    model = build_track(site)
    if state is not None:
        model = model.with_degradation(state)
    forces = ballast_force_under_axle(model, places)
    history = [
        VoidHistory(h.key, float(f), h.n_axles, h.gap_m, h.sigma_m)
        for h, f in zip(history, forces, strict=True)
    ]
    try:
        fit = fit_void_growth(history, m_fixed=args.m)
    except ValueError as exc:
        raise ConfigError(f"inputs: the settlement law cannot be fitted ({exc})") from None
    cross = threshold_crossing(fit, args.threshold_mm * 1e-3)
    k = len(fit.keys)

    def year(n_ax: float) -> float | None:
        return (
            None
            if not math.isfinite(n_ax)
            else round(1970 + (t_ref + n_ax / args.axles_per_year * YEAR_S) / YEAR_S, 2)
        )

    voids = []
    for i, (h, c) in enumerate(zip(history, cross, strict=True)):
        voids.append(
            {
                "void": h.key,
                "ballast_force_kN": round(h.force_n / 1e3, 2),
                "years": seen[h.key][0],
                "gaps_mm": [round(v * 1e3, 4) for v in h.gap_m],
                "gap_interval_mm": seen[h.key][1],
                "gap_sigma_mm": [round(v * 1e3, 4) for v in h.sigma_m],
                "growth_mm_per_year": round(fit.rate(i) * args.axles_per_year * 1e3, 4),
                "g0_mm": round(float(fit.params[i]) * 1e3, 4),
                "g0_interval_mm": [round(v * 1e3, 4) for v in fit.interval(i)],
                "passes_threshold_year": year(c.n_axles),
                "interval_year": [year(c.interval[0]), year(c.interval[1])],
            }
        )
    lo_b, hi_b = fit.interval(k)
    doc: dict[str, Any] = {
        "format": "crossover_twin/forecast",
        "version": 1,
        "law": "g(N) = g0 + beta_ref (F / F_ref)^m N (Sato 1995, long-term branch; force power as Varandas "
        "et al. 2014); N axle passes since the first campaign, F the ballast force under an axle",
        "F_ref_kN": F_REF_N / 1e3,
        "threshold_mm": args.threshold_mm,
        "axles_per_year": args.axles_per_year,
        "reference_date": camps[0].label,
        "campaigns": [{"label": c.label, "t_unix_s": c.t_unix_s} for c in camps],
        "beta_ref_m_per_axle": fit.beta_ref,
        "beta_ref_interval": [math.exp(lo_b), math.exp(hi_b)],
        "m": fit.m,
        "m_fitted": fit.m_fitted,
        "m_interval": list(fit.interval(k + 1)) if fit.m_fitted else None,
        "chi2": round(fit.chi2, 3),
        "dof": fit.dof,
        "interval": "90 %: normal approximation of the weighted least-squares fit; crossing dates from 4000 "
        "draws of the parameters",
        "voids": voids,
    }
    make_output_dir(args.out)
    atomic_write_json(args.out / "forecast.json", doc)
    _plot(doc, fit, t_ref, args, args.out)
    lines = [
        "# Forecast",
        "",
        f"Law: {doc['law']}. F_ref = {F_REF_N / 1e3:g} kN, {args.axles_per_year:g} axle passes per year.",
        f"Fitted: beta_ref = {fit.beta_ref:.3g} m per axle pass "
        f"[{math.exp(lo_b):.3g}, {math.exp(hi_b):.3g}], "
        + (
            f"m = {fit.m:.2f} [{fit.interval(k + 1)[0]:.2f}, {fit.interval(k + 1)[1]:.2f}]"
            if fit.m_fitted
            else f"m = {fit.m:g} (held)"
        )
        + f"; chi2 {fit.chi2:.2f} on {fit.dof} degrees of freedom.",
        "",
        f"| void | ballast force kN | gaps mm | growth mm/year | passes {args.threshold_mm:g} mm "
        "| 90 % interval |",
        "|---|---|---|---|---|---|",
    ]
    last_year = 1970 + float(camps[-1].t_unix_s) / YEAR_S  # type: ignore[arg-type]

    horizon = last_year + HORIZON_YEARS

    for v in voids:
        iv = v["interval_year"]
        when = crossing_when(v["passes_threshold_year"], last_year, horizon)
        lines.append(
            f"| {v['void']} | {v['ballast_force_kN']:.1f} | {', '.join(f'{g:.2f}' for g in v['gaps_mm'])} | "
            f"{v['growth_mm_per_year']:.3f} | {when} | "
            f"{crossing_interval(iv[0], iv[1], horizon)} |"
        )
    lines += ["", "![forecast](forecast.png)"]
    atomic_write_text(args.out / "forecast.md", "\n".join(lines) + "\n")
    print(
        f"settlement law fitted to {len(voids)} voids over {len(camps)} campaigns: "
        f"beta_ref {fit.beta_ref:.3g} "
        f"m/axle, m {fit.m:.2f}{'' if fit.m_fitted else ' (held)'}"
    )
    for v in voids:
        iv = v["interval_year"]
        words = crossing_sentence(args.threshold_mm, v["passes_threshold_year"], iv[0], iv[1],
                                  last_year, horizon)
        print(f"  {v['void']:<20} {v['growth_mm_per_year']:6.3f} mm/year, {words}")
    print(f"wrote {args.out / 'forecast.md'}")
    return 0


def crossing_when(year: float | None, last_year: float, horizon_year: float) -> str:
    """When a void passes the threshold, as a table cell: the year (e.g. ``2031.4``), noted when
    it is not after the last campaign, ``after <horizon>`` beyond the horizon, ``never`` when the
    fitted gap does not grow (``year`` None)."""
    if year is None:
        return "never"
    if year > horizon_year:
        return f"after {horizon_year:.0f}"
    if year <= last_year:
        return f"{year:.1f} (by the last campaign)"
    return f"{year:.1f}"


def crossing_interval(lo: float | None, hi: float | None, horizon_year: float) -> str:
    """The 90 % interval of the crossing year: ``2028.1 to 2035.0``; ``2028.1 or later`` when its
    upper end is beyond the horizon or never; ``not before <horizon>`` when both are."""
    if lo is None or lo > horizon_year:
        return f"not before {horizon_year:.0f}"
    if hi is None or hi > horizon_year:
        return f"{lo:.1f} or later"
    return f"{lo:.1f} to {hi:.1f}"


def crossing_sentence(threshold_mm: float, year: float | None, lo: float | None, hi: float | None,
                      last_year: float, horizon_year: float) -> str:
    """The forecast of one void in words, every case a sentence: it passes ``threshold_mm`` in a
    year after the last campaign; it had passed it by the last campaign; it does not pass it
    before the horizon (the law is not extrapolated further); it never does at the fitted
    growth. The 90 % interval follows in brackets."""
    t = f"{threshold_mm:g} mm"
    iv = f" (90 %: {crossing_interval(lo, hi, horizon_year)})"
    if year is None:
        return f"never passes {t} at the fitted growth{iv}"
    if year > horizon_year:
        return f"does not pass {t} before {horizon_year:.0f} (the law is not extrapolated further){iv}"
    if year <= last_year:
        return f"had passed {t} by {year:.1f}, before the last campaign ({last_year:.1f}){iv}"
    return f"passes {t} in {year:.1f}{iv}"


def _plot(doc: dict[str, Any], fit: Any, t_ref: float, args: argparse.Namespace, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from crossover_twin.analysis.report import _png
    from crossover_twin.core.forecast import void_gap

    t_c = [(c["t_unix_s"] - t_ref) / YEAR_S for c in doc["campaigns"]]
    ends = [v["interval_year"][1] or v["passes_threshold_year"] for v in doc["voids"]]
    horizon = max([t_c[-1] + 2.0] + [e - (1970 + t_ref / YEAR_S) + 1.0 for e in ends if e is not None])
    yrs = np.linspace(0.0, min(horizon, t_c[-1] + HORIZON_YEARS), 200)
    y0 = 1970 + t_ref / YEAR_S
    fig, ax = plt.subplots(figsize=(8, 4))
    for i, v in enumerate(doc["voids"]):
        g = void_gap(fit.params[i], fit.beta_ref, fit.m, fit.forces_n[i], yrs * args.axles_per_year) * 1e3
        (line,) = ax.plot(y0 + yrs, g, "-", lw=1, label=v["void"].split(" ", 1)[1])
        gaps = np.array(v["gaps_mm"])
        band = [b if b is not None else [g - 1.645 * s, g + 1.645 * s]
                for b, g, s in zip(v["gap_interval_mm"], gaps, v["gap_sigma_mm"], strict=True)]
        ax.errorbar(
            v["years"],
            gaps,
            yerr=[gaps - np.array([b[0] for b in band]), np.array([b[1] for b in band]) - gaps],
            fmt="o",
            color=line.get_color(),
            capsize=3,
        )
        iv = v["interval_year"]
        if iv[0] is not None:
            ax.plot(
                [iv[0], min(iv[1], y0 + yrs[-1]) if iv[1] is not None else y0 + yrs[-1]],
                [args.threshold_mm] * 2,
                color=line.get_color(),
                lw=4,
                alpha=0.35,
                solid_capstyle="butt",
            )
    ax.axhline(args.threshold_mm, color="r", lw=0.8, ls="--")
    ax.set_ylim(0.0, 2.0 * args.threshold_mm)
    ax.set_xlabel("year")
    ax.set_ylabel("void gap (mm)")
    ax.set_title(
        "void gaps per campaign (90 %), the fitted law, and the 90 % interval of each crossing", fontsize=9
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    _png(fig, out / "forecast.png")
    plt.close(fig)
