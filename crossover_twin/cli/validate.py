"""``crossover-twin validate``: run every verification case, write docs/validation.md."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from crossover_twin.errors import ConfigError, config_error
from crossover_twin.io.atomic import atomic_write_text, check_output_file

NAME = "validate"
HELP = "run all verification cases and write the validation document"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("docs/validation.md"),
        help="Markdown file to write (default: docs/validation.md)",
    )
    parser.add_argument("--area", action="append", default=None, help="only cases of this area (repeatable)")
    parser.add_argument("--quick", action="store_true", help="skip cases marked slow")
    parser.add_argument(
        "--merge",
        action="store_true",
        help="replace only the areas run in the existing document (its checks are kept in the "
        "sidecar .json next to it); every other area keeps its own run",
    )


def run(args: argparse.Namespace) -> int:
    from crossover_twin.analysis.validation import _document as doc
    from crossover_twin.analysis.validation import all_cases

    check_output_file(args.out, "--out")
    side = doc.sidecar_path(args.out)
    check_output_file(side, "--out (its sidecar)")
    cases = all_cases()
    known = sorted({c.area for c in cases})
    for a in args.area or []:
        if a not in known:
            raise config_error("--area", a, ", ".join(known))
    if args.merge and args.quick:
        raise ConfigError("--merge with --quick is not allowed (a merged area must hold all its checks, "
                          "the slow ones too)")
    old = doc.load_sidecar(side) if args.merge else None
    cases = [c for c in cases if (args.area is None or c.area in args.area) and not (args.quick and c.slow)]
    cmd = "crossover-twin validate" + "".join(f" --area {a}" for a in args.area or []) + (
        " --quick" if args.quick else "") + (" --merge" if args.merge else "")
    checks = []
    runs: dict[str, doc.AreaRun] = {}
    t_all = time.perf_counter()
    for i, c in enumerate(cases, 1):
        print(f"[{i}/{len(cases)}] {c.area}: {c.name} ...", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        checks.extend(c.run())
        prev = runs.get(c.area)
        spent = (prev.wall_s if prev else 0.0) + time.perf_counter() - t0
        runs[c.area] = doc.AreaRun(doc.now_utc(), cmd, spent, doc.python_tag())
    wall = time.perf_counter() - t_all
    if old is not None:
        checks, runs = doc.merge(old[0], old[1], checks, runs)
    text, kept = doc.render(checks, cmd, wall, runs), doc.dump_sidecar(checks, runs)
    atomic_write_text(side, kept)
    atomic_write_text(args.out, text)
    n_fail = sum(not c.passed for c in checks)
    print(f"{len(checks) - n_fail} passed, {n_fail} failed -> {args.out}")
    return 1 if n_fail else 0
