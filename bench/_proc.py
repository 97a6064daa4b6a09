"""Whole-process timing for the benches: wall, CPU and peak RSS of one child, from its own
accounting (``os.wait4``), and the machine load when it ran."""

from __future__ import annotations

import os
import signal
import statistics
import subprocess
import sys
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
    started: float
    """``time.monotonic()`` just before the command's process was created."""


# A small launcher: a child forked from the (large) bench process would carry the parent's
# resident pages into its peak RSS until exec; forked from this one it starts at a few MB.
_LAUNCH = (
    "import os, sys, time\n"
    "t0 = time.monotonic()\n"
    "pid = os.fork()\n"
    "if pid == 0:\n"
    "    os.execvp(sys.argv[1], sys.argv[1:])\n"
    "_, st, ru = os.wait4(pid, 0)\n"
    "sys.stdout.flush()\n"
    "wall = time.monotonic() - t0\n"
    "print(f'\\n__RUSAGE__ {t0!r} {wall!r} {ru.ru_utime + ru.ru_stime!r} {ru.ru_maxrss}', flush=True)\n"
    "sys.exit(os.waitstatus_to_exitcode(st))\n"
)


def timed(cmd: Sequence[str], env: dict[str, str] | None = None, timeout: float = 600.0) -> Run:
    """Start ``cmd`` (no shell) and return its wall time (from its fork to its exit), its own CPU
    and peak RSS (``os.wait4`` in a small launcher) and its output (stdout and stderr)."""
    e = dict(os.environ if env is None else env)
    e.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    p = subprocess.Popen([sys.executable, "-S", "-c", _LAUNCH, *cmd], stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, env=e, cwd=ROOT, start_new_session=True)
    try:
        raw, _ = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)  # the launcher and the command: their own session
        p.communicate()
        raise RuntimeError(f"{' '.join(cmd)}: no exit within {timeout:g} s") from None
    out = raw.decode("utf-8", "replace")
    head, _, tail = out.rpartition("\n__RUSAGE__ ")
    started, wall, cpu, rss_kb = (float(v) for v in tail.split()[:4])
    return Run(wall, cpu, rss_kb / 1024.0, p.returncode, head, started)


def stats(xs: Sequence[float]) -> tuple[float, float, float]:
    """(min, median, max)."""
    return min(xs), statistics.median(xs), max(xs)
