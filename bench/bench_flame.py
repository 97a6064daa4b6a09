"""A flame graph of ``crossover-twin simulate`` on the default site, as text.

The warm command (imports done, numba caches loaded) is profiled in process with cProfile; its
call tree is drawn top-down from the command's entry, each frame with its cumulative time and its
share of the whole, children below their caller, widest first; frames under ``MIN_SHARE`` of the
whole are folded into their caller. A frame's time under a caller is split over its callers as
cProfile records them (``pstats`` caller statistics), so the tree is exact one level down and
proportional below.
"""

from __future__ import annotations

import cProfile
import io
import pstats
import tempfile
import time
from contextlib import redirect_stdout
from pathlib import Path

MIN_SHARE = 0.02
"""Frames under this share of the whole are folded into their caller."""
MAX_DEPTH = 14


def _name(func: tuple[str, int, str], root: str) -> str:
    fn, ln, name = func
    where = fn.replace(root, "").split("site-packages/")[-1]
    return f"{where}:{ln}({name})" if fn != "~" else name


def flame_text(st: pstats.Stats, entry: tuple[str, int, str], root: str) -> str:
    """The call tree under ``entry`` of the profile ``st`` (module docstring)."""
    stats = st.stats  # type: ignore[attr-defined]
    callees: dict[tuple[str, int, str], list[tuple[tuple[str, int, str], float]]] = {}
    for func, (_cc, _nc, _tt, _ct, callers) in stats.items():
        for caller, cstat in callers.items():
            callees.setdefault(caller, []).append((func, float(cstat[3])))
    total = float(stats[entry][3])
    out: list[str] = []

    def walk(func: tuple[str, int, str], t: float, depth: int, seen: frozenset[tuple[str, int, str]]) -> None:
        bar = "█" * max(1, round(40 * t / total))
        out.append(f"{t:7.3f} s {100 * t / total:5.1f} % {'  ' * depth}{bar} {_name(func, root)}")
        if depth >= MAX_DEPTH:
            return
        ct_all = float(stats[func][3]) or 1.0
        kids = sorted(callees.get(func, []), key=lambda kv: -kv[1])
        for kid, t_kid in kids:
            share = t_kid * (t / ct_all)  # this frame's part of the kid's time under it
            if share < MIN_SHARE * total or kid in seen:
                continue
            walk(kid, share, depth + 1, seen | {kid})

    walk(entry, total, 0, frozenset({entry}))
    return "\n".join(out)


def profile_simulate(prefix: str) -> tuple[pstats.Stats, float]:
    """cProfile of ``crossover-twin simulate`` on the default site (Manchester, 50 m/s), warm: a
    first run in the same process loads the imports and numba caches, the second is profiled;
    (its statistics, its wall time [s])."""
    from crossover_twin.cli.main import main

    args = ["simulate", "--site", "default", "--consist", "manchester", "--speed", "50"]
    with tempfile.TemporaryDirectory(prefix=prefix) as d, redirect_stdout(io.StringIO()):
        main([*args, "--out", str(Path(d) / "warm")])
        prof = cProfile.Profile()
        t0 = time.perf_counter()
        prof.enable()
        main([*args, "--out", str(Path(d) / "prof")])
        prof.disable()
        wall = time.perf_counter() - t0
    return pstats.Stats(prof), wall


def run(quick: bool) -> list[dict]:  # type: ignore[type-arg]
    st, wall = profile_simulate("bench_flame_")
    root = str(Path(__file__).resolve().parents[1]) + "/"
    entry = next(f for f in st.stats if f[2] == "main" and f[0].endswith("cli/main.py"))  # type: ignore[attr-defined]
    return [{
        "name": "simulate_flame",
        "what": "flame graph (text) of crossover-twin simulate --site default --consist manchester "
                "--speed 50, warm, in process",
        "ours_s": wall,
        "baseline": "—",
        "baseline_s": None,
        "ratio": None,
        "dof": None,
        "steps": None,
        "notes": f"the tree below: cumulative time per frame under the command's entry, frames under "
                 f"{100 * MIN_SHARE:g} % folded; profiler overhead included",
        "text": flame_text(st, entry, root),
    }]
