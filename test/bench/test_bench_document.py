"""bench/run.py's document: --merge replaces only the sections of the modules run."""

from __future__ import annotations

import sys

from conftest import ROOT

sys.path.insert(0, str(ROOT))
from bench.run import _sections, render  # noqa: E402


def _row(name: str, ours: float) -> dict:
    return {"name": name, "what": "case", "ours_s": ours, "baseline": "b", "baseline_s": 2 * ours,
            "ratio": 2.0}


def test_merge_keeps_other_sections_with_their_own_date_and_command() -> None:
    first = render({"bench_a (full)": [_row("a1", 1.0)], "bench_b (full)": [_row("b1", 3.0)]}, "make bench")
    old = _sections(first)
    assert set(old) == {"bench_a", "bench_b"}
    keep = {k: v for k, v in old.items() if k != "bench_b"}
    second = render({"bench_b (quick)": [_row("b1", 0.5)]}, "python -m bench.run --only b --merge", keep)
    new = _sections(second)
    assert set(new) == {"bench_a", "bench_b"}
    assert new["bench_a"] == old["bench_a"]  # untouched, its own "Run on ... by `make bench`" line
    assert "by `make bench`" in new["bench_a"]
    assert new["bench_b"].startswith("## bench_b (quick)") and "| 0.5 |" in new["bench_b"]
    assert "| 3 |" not in new["bench_b"]
    assert second.index("## bench_a") < second.index("## bench_b")
    assert "the others are kept from earlier runs" in second.splitlines()[2]


def test_a_rows_text_is_a_fenced_block_kept_by_merge() -> None:
    row = {**_row("c1", 1.0), "text": "length | cost\n70 m | 0.03"}
    doc = render({"bench_c (full)": [row], "bench_d (full)": [_row("d1", 1.0)]}, "make bench")
    sec = _sections(doc)["bench_c"]
    assert "*c1*:\n\n```\nlength | cost\n70 m | 0.03\n```" in sec
    again = render({"bench_d (quick)": [_row("d1", 2.0)]}, "python -m bench.run --only d --merge",
                   {k: v for k, v in _sections(doc).items() if k != "bench_d"})
    assert _sections(again)["bench_c"] == sec
