"""``crossover-twin compare REPORT_OR_BAG ... --out DIR``: campaigns of one site over time.

Each input is a calibration report (a ``calibrate --report`` directory or its report.json), a
site bag (calibrated in turn with ``calibrate --auto`` into ``DIR/calibrated/<name>``; needs
``--site``) or the live twin's MCAP log (each DegradationState revision a campaign). Writes
``DIR/compare.json``, ``DIR/compare.md`` and plots in time (analysis/compare.py).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover
    from crossover_twin.analysis.compare import Campaign

NAME = "compare"
HELP = "compare campaigns of one site (reports, site bags, twin MCAP logs): what changed beyond the intervals"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "inputs",
        nargs="+",
        type=Path,
        metavar="REPORT_OR_BAG",
        help="report directory / report.json, site bag, or twin MCAP log; two or more campaigns",
    )
    parser.add_argument("--out", type=Path, required=True, metavar="DIR", help="output directory")
    parser.add_argument("--site", default=None, help="site of the bags to calibrate (file or built-in name)")
    parser.add_argument(
        "--bearers", default=None, metavar="A:B", help="crop for calibrating bags (calibrate --bearers)"
    )


def campaigns_of(inputs: list[Path], out: Path, site: str | None, bearers: str | None) -> list[Campaign]:
    """Every input as campaigns, site bags calibrated in turn into ``out/calibrated``."""
    from crossover_twin.analysis.compare import load_campaign_path
    from crossover_twin.errors import ConfigError

    camps = []
    for p in inputs:
        if p.is_dir() and (p / "sensors.yaml").is_file() and not (p / "report.json").is_file():
            if site is None:
                raise ConfigError(f"{p}: a site bag needs --site to be calibrated (allowed: --site SITE)")
            from crossover_twin.cli.demo import _sub

            rep = out / "calibrated" / p.name
            argv = [str(p), "--site", site, "--auto", "--report", str(rep)] + (
                ["--bearers", bearers] if bearers else []
            )
            ns = _sub("calibrate", argv)
            print(f"calibrating {p} -> {rep}")
            if ns._run(ns):
                raise ConfigError(f"{p}: calibrate failed")
            p = rep
        camps += load_campaign_path(p)
    return camps


def run(args: argparse.Namespace) -> int:
    from crossover_twin.analysis.compare import check_one_site, compare_doc, compare_md, compare_plots, order
    from crossover_twin.errors import ConfigError
    from crossover_twin.io.atomic import (
        atomic_write_json,
        atomic_write_text,
        check_output_dir,
        make_output_dir,
    )

    check_output_dir(args.out, "--out")
    for p in args.inputs:
        if not p.exists():
            raise ConfigError(f"{p}: does not exist (allowed: a report, a site bag or a twin MCAP log)")
    camps = order(campaigns_of(list(args.inputs), args.out, args.site, args.bearers))
    if len(camps) < 2:
        raise ConfigError(f"inputs = {len(camps)} campaign is not allowed (allowed: two or more campaigns)")
    check_one_site(camps)
    make_output_dir(args.out)
    doc = compare_doc(camps)
    atomic_write_json(args.out / "compare.json", doc)
    compare_plots(doc, args.out)
    atomic_write_text(args.out / "compare.md", compare_md(doc))
    print(f"{len(camps)} campaigns: " + ", ".join(f"{c['label']} ({c['date']})" for c in doc["campaigns"]))
    if doc["changes"]:
        print("changed beyond the 90 % intervals:")
        for x in doc["changes"][:20]:
            print(
                f"  {x['what']:<18} {x['key']:<28} {x['before']:#8.3g} -> {x['after']:#8.3g}  "
                f"({x['from']} -> {x['to']})"
            )
        if len(doc["changes"]) > 20:
            print(f"  ... {len(doc['changes']) - 20} more in compare.md")
    else:
        print("nothing changed beyond the 90 % intervals")
    print(f"wrote {args.out / 'compare.md'}")
    return 0
