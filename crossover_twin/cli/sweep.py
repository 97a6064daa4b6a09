"""``crossover-twin sweep SPEC.yaml [--scheduler ADDR] [--workers N] --out TABLE``.

Runs every variant of a sweep spec (docs/sweeps.md) as a passage simulation on Dask — a local
cluster of worker processes by default, a running scheduler with ``--scheduler`` — and writes
one table: ``TABLE.csv`` always, ``TABLE.parquet`` too when pyarrow is installed, and
``TABLE.json`` (the rows plus how the sweep ran).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

NAME = "sweep"
HELP = "run many passage scenarios (USP, connections, speeds ...) or hidden-truth calibrations on Dask"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("spec", type=Path, metavar="SPEC.yaml", help="sweep spec (docs/sweeps.md)")
    parser.add_argument(
        "--out",
        type=Path,
        required=True,
        metavar="TABLE",
        help="table path without suffix (writes TABLE.csv, TABLE.json, TABLE.parquet if pyarrow)",
    )
    parser.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDR",
        help="Dask scheduler address (e.g. tcp://10.0.0.5:8786); default: a local cluster",
    )
    parser.add_argument(
        "--workers", type=int, default=2, help="worker processes of the local cluster (default 2)"
    )
    parser.add_argument("--dry-run", action="store_true", help="list the variants and exit")


def run(args: argparse.Namespace) -> int:
    import math

    from crossover_twin.analysis.sweep import load_spec, run_sweep, write_table
    from crossover_twin.errors import config_error
    from crossover_twin.io.atomic import atomic_write_json, check_output_file

    base = args.out.with_suffix("") if args.out.suffix in (".csv", ".parquet") else args.out
    for ext in (".csv", ".json", ".parquet"):
        check_output_file(base.with_name(base.name + ext), "--out")
    spec = load_spec(args.spec)
    if args.scheduler is not None and not args.scheduler.strip():
        raise config_error("--scheduler", args.scheduler, "an address such as tcp://host:8786")
    if args.scheduler is None and not 1 <= args.workers <= 256:
        raise config_error("--workers", args.workers, "1 to 256")
    print(
        f"sweep {spec.name!r}: {len(spec.variants)} variants ({spec.kind}) from {spec.source}",
        file=sys.stderr,
    )
    if args.dry_run:
        from crossover_twin.analysis.sweep import describe_edits

        for v in spec.variants:
            print(f"{v.name}: {describe_edits(v.edits)}")
        return 0
    bar = None
    progress = None
    if sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=len(spec.variants), unit="variant", desc=spec.name, file=sys.stderr)

        def progress(done: int, total: int, name: str) -> None:
            assert bar is not None
            bar.set_postfix_str(name[:30])
            bar.update(1)
    else:

        def progress(done: int, total: int, name: str) -> None:
            print(f"[{done}/{total}] {name}", file=sys.stderr, flush=True)

    try:
        table, info = run_sweep(spec, args.scheduler, args.workers, progress)
    finally:
        if bar is not None:
            bar.close()
    files = write_table(table, args.out)
    out = base

    def clean(v: object) -> object:
        return None if isinstance(v, float) and not math.isfinite(v) else v

    atomic_write_json(
        out.with_name(out.name + ".json"),
        {"info": info, "rows": [{k: clean(v) for k, v in r.items()} for r in table.rows()]},
    )
    shown = (
        (
            "variant",
            "nose_6ft_movement_mm",
            "nose_ballast_6ft_kN",
            "switch_ballast_6ft_kN",
            "max_connection_force_kN",
            "max_connection_torque_kNm",
            "nose_contact_ratio",
        )
        if spec.kind == "passage"
        else ("variant", "baseline_error_pct", "final_error_pct", "error_ratio", "effects_found")
    )
    cols = [c for c in shown if c in table]
    from crossover_twin.analysis.bagtables import Table

    print(Table({c: table[c] for c in cols}, spec.name).format(max_rows=100))
    print(
        f"{len(table)} variants in {info['wall_s']:.1f} s on {info['workers']} workers -> "
        f"{', '.join(str(f) for f in files)}",
        file=sys.stderr,
    )
    return 0
