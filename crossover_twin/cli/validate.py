"""``crossover-twin validate``: run every verification case, write docs/validation.md."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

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


def run(args: argparse.Namespace) -> int:
    from crossover_twin.analysis.validation import all_cases
    from crossover_twin.analysis.validation._document import render

    check_output_file(args.out, "--out")
    t0 = time.perf_counter()
    checks = []
    cases = [
        c for c in all_cases() if (args.area is None or c.area in args.area) and not (args.quick and c.slow)
    ]
    for i, c in enumerate(cases, 1):
        print(f"[{i}/{len(cases)}] {c.area}: {c.name} ...", file=sys.stderr, flush=True)
        checks.extend(c.run())
    cmd = "crossover-twin validate" + (" --quick" if args.quick else "")
    atomic_write_text(args.out, render(checks, cmd, time.perf_counter() - t0))
    n_fail = sum(not c.passed for c in checks)
    print(f"{len(checks) - n_fail} passed, {n_fail} failed -> {args.out}")
    return 1 if n_fail else 0
