"""``crossover-twin demo``: the main job, end to end, on the embedded default site.

1. A hidden truth (``config/demo_truth.yaml``: degradation the calibrator is never shown) makes a
   synthetic measurement campaign on the default site: finer truth mesh, emulated MEMS loggers
   with their imperfections, speeds varying per passage. The campaign is written as a site bag
   (``bags/runs/demo/campaign`` by default).
2. ``calibrate --auto`` reads only that bag and the as-designed site: baseline trackbed
   calibration, failure map, ranked diagnosis, effects added while the evidence holds.
3. The report (``report.json``, ``report.md`` with PNG plots) and an MCAP log of the run
   (``twin_log``: the DegradationState after each step and the CalibrationReport, for Foxglove)
   are written under ``--out``.
4. It prints where the model failed, which effects it found, the error per step, and — because
   this is a demo with a known truth — the truth next to what was found.

Each stage is the same code as its own subcommand (``campaign``, ``calibrate``); the demo only
chains them and adds the run log and the summary.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

from crossover_twin.errors import ConfigError

NAME = "demo"
HELP = "the main job: hidden degradation -> campaign bag -> calibrate --auto -> report + MCAP log"

_MARK = ".crossover-twin-demo"  # only directories carrying this marker are replaced


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out", type=Path, default=Path("out/demo"), help="report and run log (default out/demo)"
    )
    parser.add_argument(
        "--bag-dir",
        type=Path,
        default=Path("bags/runs/demo"),
        help="where the campaign bag goes (default bags/runs/demo)",
    )
    parser.add_argument("--site", default="default", help="site file or built-in name (default: default)")
    parser.add_argument(
        "--truth",
        default=None,
        help="hidden truth degradation YAML (default: the shipped config/demo_truth.yaml)",
    )
    parser.add_argument("--passages", type=int, default=6, help="train passages in the campaign (default 6)")
    parser.add_argument("--seed", type=int, default=1, help="campaign seed (default 1)")
    parser.add_argument(
        "--logger-inset", default="rail", metavar="M|rail",
        help="where the campaign's loggers are glued (campaign --logger-inset): 'rail' under the "
        "running-rail seats (default), or M metres from the bearer ends, as on site (next to the "
        "collar, a Down 6ft void of a long bearer is then barely seen: see README)",
    )
    parser.add_argument(
        "--bearers",
        default="38:58",
        metavar="A:B",
        help="measured stretch of Down bearers (default 38:58, the crossing panel: a few minutes); "
        "'all' for the whole site (about 15 min on 2 cores)",
    )


def _check_replaceable(path: Path) -> None:
    """Refuse a directory the demo did not make (nothing of the user's is ever deleted)."""
    if path.exists() and not (path / _MARK).exists():
        raise ConfigError(
            f"{path}: exists and was not made by the demo (allowed: a new directory "
            "or one an earlier demo wrote)"
        )


def _fresh_dir(path: Path) -> None:
    """Make ``path`` an empty directory, replacing one an earlier demo made."""
    _check_replaceable(path)
    if path.exists():
        shutil.rmtree(path)
    path.mkdir(parents=True)
    (path / _MARK).write_text("made by crossover-twin demo; replaced on the next run\n")


def _sub(module: str, argv: list[str]) -> argparse.Namespace:
    import importlib

    mod = importlib.import_module(f"crossover_twin.cli.{module}")
    p = argparse.ArgumentParser(prog=f"crossover-twin {module}")
    mod.add_arguments(p)
    ns = p.parse_args(argv)
    ns._run = mod.run
    return ns


def _stage(title: str) -> None:
    print(f"\n== {title}", flush=True)


def run(args: argparse.Namespace) -> int:
    from crossover_twin.analysis.runlog import write_run_log
    from crossover_twin.io.paths import config_dir

    if args.passages < 1 or args.passages > 100:
        raise ConfigError(f"--passages = {args.passages} is not allowed (allowed: 1 to 100)")
    truth = Path(args.truth) if args.truth else config_dir() / "demo_truth.yaml"
    if not truth.is_file():
        raise ConfigError(f"--truth = {str(truth)!r} is not allowed (allowed: an existing degradation YAML)")
    t0 = time.perf_counter()
    from crossover_twin.cli.campaign import logger_inset_arg
    from crossover_twin.io.atomic import check_output_dir

    logger_inset_arg(args.logger_inset)  # a bad value is one line before anything is touched
    for d, opt in ((args.bag_dir, "--bag-dir"), (args.out, "--out")):  # check both before touching either
        _check_replaceable(d)
        check_output_dir(d, opt)
    _fresh_dir(args.bag_dir)
    _fresh_dir(args.out)
    bag = args.bag_dir / "campaign"
    report_dir = args.out / "report"

    _stage(f"1/3 campaign: {args.passages} passages on site '{args.site}' with a hidden degradation")
    crop = [] if args.bearers == "all" else ["--bearers", args.bearers]
    ns = _sub(
        "campaign",
        crop
        + [
            "--site",
            args.site,
            "--degradation",
            str(truth),
            "--passages",
            str(args.passages),
            "--seed",
            str(args.seed),
            "--logger-inset",
            str(args.logger_inset),
            "--out",
            str(bag),
        ],
    )
    rc = ns._run(ns)
    if rc:
        return int(rc)

    _stage("2/3 calibrate --auto (the calibrator sees only the bag and the as-designed site)")
    ns = _sub("calibrate", [str(bag), "--site", args.site, "--auto", "--report", str(report_dir)] + crop)
    rc = ns._run(ns)
    if rc:
        return int(rc)

    _stage("3/3 run log (MCAP) and summary")
    report = json.loads((report_dir / "report.json").read_text())
    log = write_run_log(report, args.out / "twin_log")
    _summary(report, truth)
    print(
        f"\nreport:  {report_dir / 'report.md'}\nrun log: {log} (open the .mcap in Foxglove)\n"
        f"bag:     {bag}\ndone in {time.perf_counter() - t0:.0f} s"
    )
    return 0


def _summary(report: dict, truth: Path) -> None:
    from crossover_twin.io.yaml_text import parse_yaml

    steps = report["steps"]
    from crossover_twin.analysis.console import candidate_table

    print("\nwhere the calibrated baseline failed (top of the diagnosis; the evidence is in the report):")
    for line in candidate_table(report.get("diagnosis", []), n=5):
        print(f"  {line}")
    print("\nthe error falling, step by step (mean |error|, rms, step):")
    # the numbers first, then the step's name (which says what was added and refitted)
    for s in steps:
        print(f"  {s['mean_abs_error_pct']:6.2f} %  rms {s['rms_error_mm']:.3f} mm  {s['name']}")
    if len(steps) > 1 and steps[-1]["mean_abs_error_pct"] > 0:
        ratio = steps[0]["mean_abs_error_pct"] / steps[-1]["mean_abs_error_pct"]
        print(f"  error fell {ratio:.1f}x from the baseline calibration")
    hidden = parse_yaml(truth.read_text(encoding="utf-8"), str(truth)) or {}
    print("\nthe hidden truth (never shown to the calibrator):")
    for kind, entries in hidden.items():
        for e in entries or []:
            print(f"  {kind}: {e}")
    sys.stdout.flush()
