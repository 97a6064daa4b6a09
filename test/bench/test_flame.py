"""bench/bench_flame.py: the text flame graph puts each frame under its caller with its time."""

from __future__ import annotations

import cProfile
import pstats
import sys
import time

from conftest import ROOT

sys.path.insert(0, str(ROOT))
from bench.bench_flame import flame_text  # noqa: E402


def _busy(s: float) -> None:
    t0 = time.process_time()
    while time.process_time() - t0 < s:
        pass


def _leaf() -> None:
    _busy(0.06)


def _middle() -> None:
    _leaf()
    _busy(0.02)


def _entry() -> None:
    _middle()
    _busy(0.04)


def test_a_callee_is_drawn_under_its_caller_with_its_share() -> None:
    prof = cProfile.Profile()
    prof.enable()
    _entry()
    prof.disable()
    st = pstats.Stats(prof)
    entry = next(f for f in st.stats if f[2] == "_entry")  # type: ignore[attr-defined]
    lines = flame_text(st, entry, "").splitlines()
    names = [ln.split(")")[0].split("(")[-1] for ln in lines]
    assert names[0] == "_entry" and "_middle" in names and "_leaf" in names
    assert names.index("_middle") < names.index("_leaf")
    indent = {n: ln.index("█") for n, ln in zip(names, lines, strict=True)
              if n in ("_entry", "_middle", "_leaf")}
    share = {n: float(ln.split("%")[0].split()[-1]) for n, ln in zip(names, lines, strict=True)
             if n in ("_middle", "_leaf")}
    assert indent["_entry"] < indent["_middle"] < indent["_leaf"]
    assert 55.0 < share["_middle"] < 80.0 and 40.0 < share["_leaf"] < share["_middle"]
