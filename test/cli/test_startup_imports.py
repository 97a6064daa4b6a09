"""What ``crossover-twin --help`` loads: the command modules only, not the numerical stack.

Each subcommand imports what it needs inside ``run``, so the parser (every command's
arguments) is built without numpy, scipy, numba or ROS. The times are in bench/bench_startup.py.
"""

from __future__ import annotations

import json
import subprocess
import sys

HEAVY = ("numpy", "scipy", "numba", "llvmlite", "rclpy", "rosbags", "matplotlib", "dask")

_PROBE = """
import contextlib, io, json, sys
from crossover_twin.cli import main
with contextlib.redirect_stdout(io.StringIO()) as out:
    try:
        main.main(["--help"])
    except SystemExit:
        pass
print(json.dumps({"help": out.getvalue(), "modules": sorted(sys.modules)}))
"""


def test_help_builds_every_command_without_the_numerical_stack() -> None:
    r = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, timeout=60, check=True)
    probe = json.loads(r.stdout)
    loaded = {m.split(".")[0] for m in probe["modules"]}
    assert not loaded & set(HEAVY), sorted(loaded & set(HEAVY))
    for name in ("simulate", "calibrate", "campaign", "process", "up", "validate"):
        assert f"    {name}" in probe["help"], name  # every command is still listed
