"""``crossover-twin record``: record the twin's topics to a bag, or recover an interrupted one."""

from __future__ import annotations

import argparse
from pathlib import Path

from crossover_twin.errors import ConfigError

NAME = "record"
HELP = "record every /site and /twin topic into a rosbag2 MCAP bag (or --recover a killed one)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=None,
                        help="bag directory to create (default: bags/runs/rec-<UTC time>)")
    parser.add_argument("--duration", type=float, default=0.0,
                        help="stop after this many seconds (default: until Ctrl-C / SIGTERM)")
    parser.add_argument("--prefix", action="append", default=None,
                        help="record topics under this prefix (repeatable; default /site/ and /twin/)")
    parser.add_argument("--flush-period", type=float, default=1.0,
                        help="seconds between flushes to disk: the most a SIGKILL can lose (default 1)")
    parser.add_argument("--recover", type=Path, default=None, metavar="BAGDIR",
                        help="instead of recording: rebuild a complete bag from a killed recording "
                             "(written to --out, default BAGDIR.recovered)")


def run(args: argparse.Namespace) -> int:
    from crossover_twin.io.atomic import check_output_dir

    if args.out is not None:
        check_output_dir(args.out, "--out", new=True)
    if args.recover is not None:
        from crossover_twin.io.bags import recover

        res = recover(args.recover, args.out)
        tail = " (the file ended in an incomplete record, as after SIGKILL)" if res.damaged_tail else ""
        print(f"recovered {res.messages} messages on {len(res.per_topic)} topics -> {res.path}{tail}")
        return 0
    if args.duration < 0:
        raise ConfigError(f"--duration = {args.duration!r} is not allowed (allowed: >= 0 s)")
    if not args.flush_period > 0:
        raise ConfigError(f"--flush-period = {args.flush_period!r} is not allowed (allowed: > 0 s)")
    from rclpy.parameter import Parameter

    from crossover_twin.nodes import recorder

    overrides = [Parameter("max_duration_s", value=float(args.duration)),
                 Parameter("flush_period_s", value=float(args.flush_period))]
    if args.out is not None:
        overrides.append(Parameter("output", value=str(args.out)))
    if args.prefix:
        overrides.append(Parameter("prefixes", value=list(args.prefix)))
    out = recorder.run({"parameter_overrides": overrides})
    print(f"bag: {out}")
    return 0
