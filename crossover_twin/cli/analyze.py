"""``crossover-twin analyze BAG [--plot DIR] [--json FILE]``: what is in a twin or site bag.

Prints the topics with their rates, the passages, the bearer deflections (per bearer and side,
mean over passages), the degradation state over time and the calibration error over time.
``--plot DIR`` writes ``rates.png`` (sensor topics at their sample rate from the stamps),
``passages.png``, ``calibration_error.png``, ``degradation.png`` and ``along_track.png`` (the
peak deflection by bearer, mean and spread over the passages, and the last trackbed stiffness by
bearer); ``--json FILE`` writes every table as rows. The tables are those of the
Python API (:func:`crossover_twin.analysis.open_bag`, docs/analysis.md).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

NAME = "analyze"
HELP = "summarise a twin or site bag: topics and rates, passages, degradation and calibration error over time"

PLOTS = ("rates.png", "passages.png", "calibration_error.png", "degradation.png")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", type=Path, metavar="BAG", help="rosbag2 directory (MCAP storage)")
    parser.add_argument("--plot", type=Path, default=None, metavar="DIR", help="write PNG plots into DIR")
    parser.add_argument("--json", type=Path, default=None, metavar="FILE", help="write all tables as JSON")
    parser.add_argument("--max-rows", type=int, default=30, help="rows printed per table (default 30)")


def _deflection_summary(defl: Any) -> Any:
    """Mean and spread of the used peak deflections per (source, line, bearer, side)."""
    import numpy as np

    from crossover_twin.analysis.bagtables import Table

    groups: dict[tuple[str, str, int, str], list[float]] = {}
    for r in defl.rows():
        if r["used"] and math.isfinite(r["peak_mm"]):
            groups.setdefault((r["source"], r["line"], r["bearer"], r["side"]), []).append(r["peak_mm"])
    rows = []
    for (src, line, b, side), v in sorted(groups.items()):
        rows.append(
            {
                "source": src,
                "line": line,
                "bearer": b,
                "side": side,
                "n": len(v),
                "mean_peak_mm": float(np.mean(v)),
                "spread_mm": float(np.std(v, ddof=1)) if len(v) > 1 else math.nan,
            }
        )
    return Table.from_rows(
        rows,
        ["source", "line", "bearer", "side", "n", "mean_peak_mm", "spread_mm"],
        "bearer deflections (mean over passages)",
    )


def plot_all(bag: Any, out: Path) -> list[Path]:
    """Write the four PNGs into ``out``; a plot without data says so on its canvas."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from crossover_twin.io.atomic import atomic_write_bytes, make_output_dir

    make_output_dir(out)
    written = []

    def save(fig: Any, name: str) -> None:
        import io

        buf = io.BytesIO()
        fig.tight_layout()
        fig.savefig(buf, format="png", dpi=110)
        plt.close(fig)
        written.append(atomic_write_bytes(out / name, buf.getvalue()))

    def empty(ax: Any, what: str) -> None:
        ax.text(0.5, 0.5, f"no {what} in this bag", ha="center", va="center", transform=ax.transAxes)
        ax.set_xticks([])
        ax.set_yticks([])

    name = bag.path.name
    # rates
    top = bag.topics()
    fig, ax = plt.subplots(figsize=(8, 0.35 * max(len(top), 4) + 1.2))
    if len(top):
        rate = np.nan_to_num(top["rate_hz"].astype(float), nan=0.0)
        ax.barh(range(len(top)), rate, color="tab:blue")
        ax.set_yticks(range(len(top)), [str(n) for n in top["name"]], fontsize=7)
        for i, (r, c) in enumerate(zip(rate, top["count"], strict=True)):
            ax.text(r, i, f" {r:.3g} Hz, {c} msgs", va="center", fontsize=7)
        ax.invert_yaxis()
        ax.set_xlabel("message rate [Hz]")
    else:
        empty(ax, "topics")
    ax.set_title(f"{name}: topics and rates")
    save(fig, "rates.png")
    # passages timeline
    ps = bag.passages()
    fig, ax = plt.subplots(figsize=(8, 3))
    if len(ps):
        ax.stem(ps["t_s"].astype(float), ps["speed_m_per_s"].astype(float))
        for t, v, pid, n in zip(ps["t_s"], ps["speed_m_per_s"], ps["passage_id"], ps["n_axles"], strict=True):
            ax.annotate(
                f"#{pid}, {n} axles",
                (float(t), float(v)),
                textcoords="offset points",
                xytext=(3, 4),
                fontsize=7,
            )
        ax.set_xlabel("time from bag start [s]")
        ax.set_ylabel("speed [m/s]")
        ax.margins(x=0.1, y=0.15)
    else:
        empty(ax, "passages")
    ax.set_title(f"{name}: train passages")
    save(fig, "passages.png")
    # calibration error over time
    ce = bag.calibration_errors()
    fig, ax = plt.subplots(figsize=(8, 3.5))
    if len(ce):
        ax.plot(ce["t_s"].astype(float), ce["mean_abs_error_pct"].astype(float), "o-")
        for t, e, nm in zip(ce["t_s"], ce["mean_abs_error_pct"], ce["name"], strict=True):
            ax.annotate(str(nm), (float(t), float(e)), textcoords="offset points", xytext=(3, 4), fontsize=7)
        ax.set_xlabel("time from bag start [s]")
        ax.set_ylabel("mean |model − measured| [%]")
        ax.margins(x=0.25, y=0.15)
        ax.set_ylim(bottom=0)
    else:
        empty(ax, "calibration reports")
    ax.set_title(f"{name}: calibration error over time")
    save(fig, "calibration_error.png")
    # degradation over time
    dg = bag.degradation_states()
    fig, ax = plt.subplots(figsize=(8, 3.5))
    if len(dg):
        t = dg["t_s"].astype(float)
        # each state holds until the next one (latest wins), drawn to the end of the bag
        t_end = max(float(np.nanmax(top["last_s"].astype(float))) if len(top) else 0.0, float(t[-1]) + 1.0)
        tt = np.append(t, t_end)
        for col, lab in (
            ("n_voids", "voids"),
            ("n_connections", "connections"),
            ("n_usp", "USP entries"),
            ("n_welds", "weld dips"),
        ):
            v = dg[col].astype(float)
            ax.step(tt, np.append(v, v[-1]), where="post", label=lab)
            ax.plot(t, v, "o", color=ax.lines[-1].get_color())
        ax.set_ylabel("entries")
        ax.set_xlabel("time from bag start [s]")
        k = dg["trackbed_mean_kN_per_mm"].astype(float)
        if np.isfinite(k).any():
            ax2 = ax.twinx()
            ax2.plot(t, k, "k--", marker="s", label="mean trackbed k")
            ax2.set_ylabel("mean trackbed k [kN/mm]")
        ax.set_xlim(left=0.0)
        ax.set_ylim(
            bottom=-0.5,
            top=max(
                1.0,
                float(
                    np.nanmax(
                        [dg[c].astype(float).max() for c in ("n_voids", "n_connections", "n_usp", "n_welds")]
                    )
                ),
            )
            + 1,
        )
        ax.legend(fontsize=7, loc="center left")
    else:
        empty(ax, "degradation states")
    ax.set_title(f"{name}: degradation state over time")
    save(fig, "degradation.png")
    # along the track: deflection and stiffness by bearer
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    defl = bag.bearer_deflections()
    drawn = False
    if len(defl):
        for src, mk in (("measured", "o"), ("model", "-")):
            for line in ("down", "up"):
                for side in ("cess", "6ft"):
                    m = ((defl["source"] == src) & (defl["line"] == line) & (defl["side"] == side)
                         & defl["used"].astype(bool))
                    if not np.any(m):
                        continue
                    b = defl["bearer"][m].astype(int)
                    v = defl["peak_mm"][m].astype(float)
                    nums = np.unique(b)
                    mean = np.array([np.nanmean(v[b == n]) for n in nums])
                    sd = np.array([np.nanstd(v[b == n]) for n in nums])
                    label = f"{src} {line} {side}"
                    if src == "measured":
                        ax1.errorbar(nums, mean, yerr=sd, fmt=mk, ms=3, capsize=2, label=label)
                    else:
                        ax1.plot(nums, mean, mk, lw=1, label=label)
                    drawn = True
    if drawn:
        ax1.set_ylabel("peak deflection [mm]")
        ax1.legend(fontsize=7, ncol=2)
        ax1.grid(alpha=0.3)
    else:
        empty(ax1, "bearer deflections")
    ax1.set_title(f"{name}: along the track, mean and spread over the passages")
    ent = bag.degradation_entries()
    tb = ent.where(ent["kind"] == "trackbed") if len(ent) else ent
    if len(tb):
        last = tb.where(tb["revision"] == tb["revision"].max())
        for line in ("down", "up"):
            for side in ("cess", "6ft"):
                m = (last["line"] == line) & (last["side"] == side)
                if np.any(m):
                    o = np.argsort(last["bearer"][m].astype(int))
                    ax2.plot(last["bearer"][m].astype(int)[o], last["value"][m].astype(float)[o], ".-",
                             label=f"{line} {side}")
        ax2.set_yscale("log")
        ax2.set_ylabel("trackbed k [kN/mm]")
        ax2.legend(fontsize=7, ncol=2)
        ax2.grid(alpha=0.3, which="both")
        ax2.set_title(f"trackbed stiffness by bearer (revision {int(last['revision'].max())})", fontsize=9)
    else:
        empty(ax2, "stiffness (no /twin/degradation)")
    ax2.set_xlabel("bearer")
    save(fig, "along_track.png")
    return written


def run(args: argparse.Namespace) -> int:
    from crossover_twin.analysis.bagtables import open_bag
    from crossover_twin.errors import config_error
    from crossover_twin.io.atomic import check_output_dir, check_output_file

    if args.max_rows < 0:
        raise config_error("--max-rows", args.max_rows, "an integer >= 0")
    # the outputs are checked before the bag is read (processing a long bag takes minutes)
    if args.json is not None:
        check_output_file(args.json, "--json")
    if args.plot is not None:
        check_output_dir(args.plot, "--plot")
    bag = open_bag(args.bag)
    n = args.max_rows
    top = bag.topics()
    print(
        f"bag {bag.path} ({', '.join(bag.kinds) or 'no twin or site content'}); "
        f"{int(top['count'].sum()) if len(top) else 0} messages on {len(top)} topics"
    )
    tables = [
        top,
        bag.passages(),
        _deflection_summary(bag.bearer_deflections()),
        bag.degradation_states(),
        bag.calibration_errors(),
    ]
    for t in tables:
        print(f"\n== {t.name} ({len(t)} rows)")
        print(t.format(n))
    if args.json is not None:
        from crossover_twin.io.atomic import atomic_write_json

        atomic_write_json(args.json, _json_clean(bag.summary()))
        print(f"\ntables -> {args.json}", file=sys.stderr)
    if args.plot is not None:
        files = plot_all(bag, args.plot)
        print(f"plots -> {', '.join(str(f) for f in files)}", file=sys.stderr)
    return 0


def _json_clean(obj: Any) -> Any:
    """NaN/inf -> None so the JSON is strict."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _json_clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_clean(v) for v in obj]
    return obj
