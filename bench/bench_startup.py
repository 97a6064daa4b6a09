"""Start-up of the ``crossover-twin`` command, whole processes timed from outside.

1. ``cli_help`` — ``crossover-twin --help`` (every command's parser); baseline: the bare
   interpreter (``python -c pass``), timed alternately. Target: under 0.3 s.
2. ``simulate_first_step`` — ``crossover-twin simulate`` on the default site (manchester, 50 m/s,
   dt 0.1 ms, the default mesh) from the process start to the end of its first window of steps
   (the first progress callback; an upper bound of "reaches its first step"), warm numba cache;
   baseline: the imports no passage can do without (numpy, scipy.sparse, numba) in a fresh
   process, timed alternately. Target: under 1 s. ``extra`` also holds the whole process and
   the numba cache entries written by a warm run (0: the ``cache=True`` kernels are loaded, not
   compiled, in every new process).
3. The ten slowest imports of ``simulate`` by ``python -X importtime`` (cumulative), as text.
"""

from __future__ import annotations

import json
import os
import re
import sys
import tempfile
from pathlib import Path

from bench._proc import BIN, loadavg, stats, timed

TWIN = str(BIN / "crossover-twin")
PY = sys.executable

# A simulate run that records, in its own process, the monotonic time of the first progress
# callback (after the first window) next to the passage; the parent compares it with the time
# just before it started the process.
_FIRST_STEP = r"""
import sys, time
import crossover_twin.core.solver.passage as P
seen = []
_orig = P.simulate_passage
def _wrapped(*a, **k):
    def progress(done, total):
        if not seen:
            seen.append(time.monotonic())
    k["progress"] = progress
    return _orig(*a, **k)
P.simulate_passage = _wrapped
from crossover_twin.cli.main import main
rc = main(sys.argv[1:])
print(f"FIRST_STEP_MONOTONIC {seen[0]!r}")
sys.exit(rc)
"""


def _help(n: int) -> dict:
    ours, base = [], []
    for _ in range(n):
        ours.append(timed([TWIN, "--help"]).wall_s)
        base.append(timed([PY, "-c", "pass"]).wall_s)
    o, b = stats(ours), stats(base)
    return {
        "name": "cli_help",
        "what": "crossover-twin --help (all command parsers), whole process, median of "
                f"{n} alternating runs",
        "ours_s": o[1],
        "baseline": "python -c pass (the interpreter alone), same runs",
        "baseline_s": b[1],
        "ratio": b[1] / o[1],
        "dof": None,
        "steps": None,
        "notes": f"target < 0.3 s: {'met' if o[1] < 0.3 else 'missed'}; min/median/max "
                 f"{o[0]:.3f}/{o[1]:.3f}/{o[2]:.3f} s",
        "extra": {"wall_s_min_med_max": list(o), "python_s_min_med_max": list(b), "loadavg": loadavg()},
    }


def _first_step(n: int) -> dict:
    firsts, whole, floor, rss = [], [], [], []
    simulated = float("nan")
    saved = -1
    with tempfile.TemporaryDirectory(prefix="bench_startup_") as d:
        args = ["simulate", "--site", "default", "--consist", "manchester", "--speed", "50"]
        timed([PY, "-c", _FIRST_STEP, *args, "--out", str(Path(d) / "warm")])  # warm the cache
        env = dict(os.environ, NUMBA_DEBUG_CACHE="1")
        r = timed([PY, "-c", _FIRST_STEP, *args, "--out", str(Path(d) / "dbg")], env=env)
        saved = len(re.findall(r"\[cache\] data saved", r.stdout))
        for i in range(n):
            r = timed([PY, "-c", _FIRST_STEP, *args, "--out", str(Path(d) / f"r{i}")])
            m = re.search(r"FIRST_STEP_MONOTONIC ([0-9.e+]+)", r.stdout)
            if r.returncode != 0 or m is None:
                raise RuntimeError(f"simulate failed: {r.stdout[-500:]}")
            firsts.append(float(m.group(1)) - r.started)
            whole.append(r.wall_s)
            rss.append(r.maxrss_mb)
            simulated = json.loads((Path(d) / f"r{i}" / "summary.json").read_text())["simulated_s"]
            floor.append(timed([PY, "-c", "import numpy, scipy.sparse, numba"]).wall_s)
    f, w, b = stats(firsts), stats(whole), stats(floor)
    return {
        "name": "simulate_first_step",
        "what": "crossover-twin simulate --site default --consist manchester --speed 50 (default mesh), "
                f"process start to the end of the first window of steps, warm cache, median of {n}",
        "ours_s": f[1],
        "baseline": "python -c 'import numpy, scipy.sparse, numba' (the imports a passage needs), same runs",
        "baseline_s": b[1],
        "ratio": b[1] / f[1],
        "dof": None,
        "steps": None,
        "notes": f"target < 1 s: {'met' if f[1] < 1.0 else 'missed'}; whole process {w[1]:.2f} s = "
                 f"{simulated / w[1]:.2f}x real time (target 3x); numba cache entries written by a warm "
                 f"run: {saved}; peak RSS {max(rss):.0f} MB",
        "extra": {"first_step_s_min_med_max": list(f), "whole_process_s_min_med_max": list(w),
                  "import_floor_s_min_med_max": list(b), "whole_realtime_factor": simulated / w[1],
                  "numba_cache_saved_in_warm_run": saved, "peak_rss_mb": max(rss), "loadavg": loadavg()},
    }


def _imports() -> dict:
    with tempfile.TemporaryDirectory(prefix="bench_startup_") as d:
        r = timed([PY, "-X", "importtime", "-m", "crossover_twin.cli.main", "simulate", "--site", "default",
                   "--consist", "manchester", "--speed", "50", "--out", str(Path(d) / "imp")])
    rows = []
    for ln in r.stdout.splitlines():
        m = re.match(r"import time:\s+(\d+) \|\s+(\d+) \|(\s*)(\S+)", ln)
        if m:
            rows.append((int(m.group(2)), int(m.group(1)), len(m.group(3)) // 2, m.group(4)))
    top = [x for x in rows if x[2] <= 2]
    top.sort(reverse=True)
    total = sum(x[0] for x in rows if x[2] == 0)
    text = "\n".join(f"{cum / 1e3:8.1f} ms cumulative {own / 1e3:7.1f} ms own  {'  ' * depth}{name}"
                     for cum, own, depth, name in top[:12])
    return {
        "name": "simulate_imports",
        "what": "python -X importtime of crossover-twin simulate (default site): the slowest imports",
        "ours_s": total / 1e6,
        "baseline": "—",
        "baseline_s": None,
        "ratio": None,
        "dof": None,
        "steps": None,
        "notes": "all top-level imports of the process, cumulative; the list below: top 12 at depth <= 2",
        "text": text,
        "extra": {"loadavg": loadavg()},
    }


def run(quick: bool = False) -> list[dict]:
    n = 3 if quick else 7
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return [_help(n), _first_step(3 if quick else 5), _imports()]
