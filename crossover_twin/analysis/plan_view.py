"""Plan view of the crossover, drawn to scale from the site geometry (``SiteLayout``): both lines'
rails through their seats, every bearer from end to end, the collars between the Down and Up
long bearers, and the sensors where they are glued; three copies coloured by the calibration
report — the error at each sensor, the fitted trackbed stiffness of each bearer side, and the
effects found with their 90 % intervals.

x runs along the Down line (chainage, m), y across it (m, + towards the Up line), one metre the
same length on both axes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from crossover_twin.core.layout import SiteLayout

MARGIN_M = 3.0
"""Chainage shown beyond the first and last sensor [m]."""


def _half_bearer(site: SiteLayout, b: Any, side: str) -> tuple[float, float] | None:
    """(y0, y1) of the part of bearer ``b`` on ``side`` of its line."""
    yc = site.centre_y(b.line)
    lo, hi = (b.y_min, min(b.y_max, yc)), (max(b.y_min, yc), b.y_max)
    parts = {site.side_of(b.line, lo[0] + 1e-6): lo, site.side_of(b.line, hi[1] - 1e-6): hi}
    seg = parts.get(side)
    if seg is None or seg[1] - seg[0] <= 0:
        return None
    return seg


def _base(ax: Any, site: SiteLayout, x_lim: tuple[float, float], bearer_colour: str = "0.75") -> None:
    """Rails, bearers and collars of ``site`` within ``x_lim`` on ``ax``, to scale."""
    for b in site.bearers:
        if x_lim[0] <= b.x <= x_lim[1]:
            ax.plot(
                [b.x, b.x], [b.y_min, b.y_max], color=bearer_colour, lw=2.2, solid_capstyle="butt", zorder=1
            )
    seats: dict[str, list[tuple[float, float]]] = {}
    for b in site.bearers:
        for rail, y in b.seats:
            seats.setdefault(rail, []).append((b.x, y))
    for rail, pts in seats.items():
        pts.sort()
        xs, ys = zip(*pts, strict=True)
        running = any(r.name == rail and r.running for r in site.rails)
        ax.plot(xs, ys, color="0.15" if running else "0.45", lw=1.1 if running else 0.8, zorder=2)
    joints = [
        b for b in site.bearers if b.joint_y is not None and b.line == "down" and x_lim[0] <= b.x <= x_lim[1]
    ]
    if joints:
        ax.plot(
            [b.x for b in joints],
            [b.joint_y for b in joints],
            "s",
            ms=3.5,
            mfc="none",
            mec="k",
            zorder=4,
            label="collar",
        )
    for name, x in site.features:
        if x_lim[0] <= x <= x_lim[1]:
            ax.annotate(
                name.replace("_", " "),
                (x, site.centre_y("down")),
                xytext=(0, -14),
                textcoords="offset points",
                fontsize=7,
                ha="center",
                color="0.3",
            )
    ax.set_xlim(*x_lim)
    ax.set_aspect("equal")
    ax.set_xlabel("chainage along the Down line (m)")
    ax.set_ylabel("y (m)")


def _sensor_xy(site: SiteLayout, s: Mapping[str, Any]) -> tuple[float, float] | None:
    if not site.has_bearer(str(s["line"]), int(s["bearer"])):
        return None
    b = site.bearer(str(s["line"]), int(s["bearer"]))
    y = s.get("lateral_offset_m")
    if y is None:
        seg = _half_bearer(site, b, str(s["side"]))
        if seg is None:
            return None
        y = (
            seg[0] + 0.15
            if abs(seg[0] - site.centre_y(b.line)) > abs(seg[1] - site.centre_y(b.line))
            else seg[1] - 0.15
        )
    return float(b.x), float(y)


def plan_view(site: SiteLayout, report: Mapping[str, Any]) -> Any:
    """A matplotlib figure: the whole site (top), then the measured stretch coloured by the
    error at each sensor, by the fitted stiffness and by the effects found (report.json fields
    ``sensors``, ``final.stiffness``, ``steps[].effects_added``)."""
    import matplotlib.pyplot as plt
    from matplotlib import cm, colors

    sensors = [s for s in report.get("sensors", []) if _sensor_xy(site, s) is not None]
    xs_all = [b.x for b in site.bearers]
    x_site = (min(xs_all) - 1.0, max(xs_all) + 1.0)
    if sensors:
        sx = [_sensor_xy(site, s)[0] for s in sensors]  # type: ignore[index]
        x_lim = (min(sx) - MARGIN_M, max(sx) + MARGIN_M)
    else:
        x_lim = x_site
    ys = [y for b in site.bearers for y in (b.y_min, b.y_max)]
    height = max(ys) - min(ys) + 1.5
    width = x_lim[1] - x_lim[0]
    fig_w = 12.0
    panel_h = max(1.2, fig_w * height / width) + 0.9
    site_h = max(0.8, fig_w * height / (x_site[1] - x_site[0])) + 0.8
    fig, axes = plt.subplots(
        4, 1, figsize=(fig_w, site_h + 3 * panel_h), gridspec_kw={"height_ratios": [site_h] + [panel_h] * 3}
    )
    ax0 = axes[0]
    _base(ax0, site, x_site)
    ax0.axvspan(*x_lim, color="C0", alpha=0.08, lw=0)
    ax0.set_title(
        f"site {site.name}: the whole layout to scale; shaded: the measured stretch below", fontsize=9
    )

    # 1. error at each sensor
    ax = axes[1]
    _base(ax, site, x_lim)
    err = np.array(
        [s.get("error_pct") if s.get("error_pct") is not None else math.nan for s in sensors], float
    )
    lim = max(5.0, float(np.nanmax(np.abs(err))) if np.isfinite(err).any() else 5.0)
    norm = colors.TwoSlopeNorm(vcenter=0.0, vmin=-lim, vmax=lim)
    pts = np.array([_sensor_xy(site, s) for s in sensors], float).reshape(-1, 2)
    if pts.size:
        fails = np.array([bool(s.get("fails")) for s in sensors])
        sc = ax.scatter(
            pts[:, 0],
            pts[:, 1],
            c=np.nan_to_num(err),
            cmap="RdBu_r",
            norm=norm,
            s=46,
            edgecolors=np.where(fails, "k", "0.35"),
            linewidths=np.where(fails, 1.6, 0.5),
            zorder=5,
        )
        fig.colorbar(sc, ax=ax, fraction=0.025, pad=0.01, label="model - measured (%)")
    ax.set_title("error of the final model at each sensor (black ring: fails the failure map)", fontsize=9)

    # 2. fitted stiffness per bearer side
    ax = axes[2]
    _base(ax, site, x_lim, bearer_colour="0.9")
    st = report.get("final", {}).get("stiffness") or []
    ks = [e["k_kN_per_mm"] for e in st if e.get("k_kN_per_mm")]
    if ks:
        knorm = colors.LogNorm(vmin=max(min(ks), 1.0), vmax=max(max(ks), min(ks) * 1.5))
        cmap = plt.get_cmap("viridis")
        for e in st:
            if not site.has_bearer(e["line"], int(e["bearer"])) or not e.get("k_kN_per_mm"):
                continue
            b = site.bearer(e["line"], int(e["bearer"]))
            seg = _half_bearer(site, b, e["side"])
            if seg is None or not x_lim[0] <= b.x <= x_lim[1]:
                continue
            ax.plot(
                [b.x, b.x],
                seg,
                color=cmap(knorm(e["k_kN_per_mm"])),
                lw=3.2,
                solid_capstyle="butt",
                zorder=3,
                alpha=1.0 if e.get("measured") else 0.55,
            )
        fig.colorbar(
            cm.ScalarMappable(norm=knorm, cmap=cmap),
            ax=ax,
            fraction=0.025,
            pad=0.01,
            label="k (kN/mm per sleeper end)",
        )
    ax.set_title("fitted trackbed stiffness per bearer side (faded: no sensor on that side)", fontsize=9)

    # 3. effects found
    ax = axes[3]
    _base(ax, site, x_lim)
    effects = [e for s in report.get("steps", []) for e in s.get("effects_added") or []]
    for n, e in enumerate(effects):
        colour = f"C{(n + 3) % 10}"
        label = effect_label(e)
        for num in e.get("bearers") or []:
            line = str(e.get("line") or "down")
            if not site.has_bearer(line, int(num)):
                continue
            b = site.bearer(line, int(num))
            if e.get("effect") == "connection" and b.joint_y is not None:
                ax.plot([b.x], [b.joint_y], "D", color=colour, ms=7, zorder=6, label=label)
                continue
            seg = _half_bearer(site, b, e["side"]) if e.get("side") else (b.y_min, b.y_max)
            if seg is not None:
                ax.plot([b.x, b.x], seg, color=colour, lw=5, solid_capstyle="butt", zorder=6, label=label)
            label = None  # one legend entry per effect
        for p in e.get("places") or []:  # alternative places, weight as opacity
            line = str(p.get("line") or e.get("line") or "down")
            for num in p.get("bearers") or []:
                if not site.has_bearer(line, int(num)) or int(num) in (e.get("bearers") or []):
                    continue
                b = site.bearer(line, int(num))
                seg = _half_bearer(site, b, p.get("side") or e.get("side") or "6ft")
                if seg is not None:
                    ax.plot(
                        [b.x, b.x],
                        seg,
                        color=colour,
                        lw=5,
                        alpha=max(0.15, float(p.get("weight", 0))),
                        solid_capstyle="butt",
                        zorder=5,
                    )
    if pts.size:
        ax.plot(pts[:, 0], pts[:, 1], ".", color="0.4", ms=3, zorder=4, label="sensor")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)
    ax.set_title("effects found, with their 90 % intervals (faded: alternative places by weight)", fontsize=9)
    fig.tight_layout()
    return fig


def effect_label(e: Mapping[str, Any]) -> str:
    """``void Down 47 6ft: gap 2.1 mm [1.6, 2.6]`` — an added effect with its interval."""
    where = " ".join(
        v
        for v in (
            str(e.get("line") or "").capitalize(),
            ",".join(str(b) for b in e.get("bearers") or []),
            str(e.get("side") or ""),
        )
        if v
    )
    bits = []
    iv: Mapping[str, Sequence[float | None]] = e.get("interval") or {}
    for k, v in (e.get("params") or {}).items():
        if not isinstance(v, (int, float)) or isinstance(v, bool):
            bits.append(f"{k} {v}")
            continue
        unit = "mm" if k.endswith("_mm") else ("kN/mm" if k.endswith("_kN_per_mm") else "")
        name = k.removesuffix("_mm").removesuffix("_kN_per_mm")
        s = f"{name} {v:.3g}{' ' + unit if unit else ''}"
        r = iv.get(k)
        if r and None not in r:
            s += f" [{float(r[0]):.3g}, {float(r[1]):.3g}]"  # type: ignore[arg-type]
        bits.append(s)
    return f"{e.get('effect')} {where}" + (": " + ", ".join(bits) if bits else "")
