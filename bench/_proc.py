"""Whole-process timing for the benches: wall, CPU and peak RSS of one child, from its own
accounting (``os.wait4``), and the machine load when it ran."""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def loadavg() -> str:
    """``/proc/loadavg`` 1, 5, 15 min ("" if unknown)."""
    try:
        with open("/proc/loadavg", encoding="ascii") as f:
            return " ".join(f.read().split()[:3])
    except OSError:
        return ""


@dataclass(frozen=True)
class Run:
    wall_s: float
    cpu_s: float
    """User + system CPU of the child [s]."""
    maxrss_mb: float
    """Peak resident set of the child [MB]."""
    returncode: int
    stdout: str


def timed(cmd: Sequence[str], env: dict[str, str] | None = None) -> Run:
    """Start ``cmd`` (no shell) and return its wall time, its own CPU and peak RSS (``os.wait4``)
    and its output (stdout and stderr, read through a pipe to the end)."""
    e = dict(os.environ if env is None else env)
    e.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    t0 = time.monotonic()
    p = subprocess.Popen(list(cmd), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=e, cwd=ROOT)
    assert p.stdout is not None
    out = p.stdout.read()
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.monotonic() - t0
    p.returncode = os.waitstatus_to_exitcode(status)
    return Run(wall, ru.ru_utime + ru.ru_stime, ru.ru_maxrss / 1024.0, p.returncode,
               out.decode("utf-8", "replace"))


def stats(xs: Sequence[float]) -> tuple[float, float, float]:
    """(min, median, max)."""
    return min(xs), statistics.median(xs), max(xs)
