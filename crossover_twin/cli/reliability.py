"""``crossover-twin reliability``: run the bad-input corpus and write docs/reliability.md."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

NAME = "reliability"
HELP = "run the bad-input corpus (test/bad_inputs) and write the reliability report"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out", type=Path, default=Path("docs/reliability.md"), help="Markdown report to write"
    )
    parser.add_argument(
        "--cases", type=Path, default=None, help="corpus directory (default: test/bad_inputs)"
    )
    parser.add_argument("--case", action="append", default=[], metavar="NAME", help="run only this case")
    parser.add_argument("--workers", type=int, default=2, help="cases run in parallel (default 2)")
    parser.add_argument(
        "--faults", action="store_true",
        help="also run the kill -9 fault-injection tests (test/ros/test_ros_faults.py, a few minutes)",
    )


def run(args: argparse.Namespace) -> int:
    from crossover_twin.analysis.reliability import load_cases, render, run_all, run_fault_tests
    from crossover_twin.errors import config_error
    from crossover_twin.io.atomic import atomic_write_text, check_output_file

    check_output_file(args.out, "--out")
    if not 1 <= args.workers <= 16:
        raise config_error("--workers", args.workers, "1 to 16")
    cases = load_cases(args.cases, args.case or None)
    t0 = time.perf_counter()
    results = run_all(cases, workers=args.workers)
    wall = time.perf_counter() - t0
    faults = run_fault_tests() if args.faults else None
    cmd = "crossover-twin reliability" + (f" --out {args.out}" if args.out else "")
    if args.cases:
        cmd += f" --cases {args.cases}"
    for c in args.case:
        cmd += f" --case {c}"
    if args.faults:
        cmd += " --faults"
    text = render(results, cmd, args.cases, wall_s=wall, workers=args.workers, faults=faults)
    atomic_write_text(args.out, text)
    n_ok = sum(r.passed for r in results)
    for r in results:
        if not r.passed:
            print(f"FAIL {r.case.name}: {'; '.join(r.problems)}")
    print(f"{n_ok} of {len(results)} cases pass -> {args.out}", file=sys.stderr)
    f_ok = True
    if faults is not None:
        f_ok = all(f.outcome == "pass" for f in faults)
        n_f = sum(f.outcome == "pass" for f in faults)
        print(f"fault injection: {n_f} of {len(faults)} pass", file=sys.stderr)
    return 0 if n_ok == len(results) and f_ok else 1
