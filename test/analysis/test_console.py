"""The console tables of calibrate and demo: one line per candidate, at most 100 characters."""

from __future__ import annotations

from crossover_twin.analysis.console import WIDTH, candidate_table, place_words


def test_candidate_table_is_one_short_line_each() -> None:
    long_evidence = "x" * 700
    diag = [
        {"effect": "void", "line": "down", "bearers": [47], "side": "6ft", "score": 81.25,
         "error_before_pct": 2.55, "error_after_pct": 0.91, "params": {"gap_mm": 2.4},
         "evidence": long_evidence},
        {"effect": "adjacent_track_support_very_long_name", "line": "up", "bearers": list(range(38, 60)),
         "side": None, "score": 3.0, "error_before_pct": None, "error_after_pct": 1.2, "params": None},
    ]
    lines = candidate_table(diag)
    assert len(lines) == 3 and all(len(s) <= WIDTH for s in lines)
    assert "void" in lines[1] and "Down 47 6ft" in lines[1] and "81.2" in lines[1]
    assert "2.55 -> 0.91" in lines[1]
    assert "gap_mm 2.4" in lines[1] and long_evidence not in "".join(lines)
    assert "- -> 1.20" in lines[2]
    assert place_words({"line": "up", "bearers": [40, 41]}) == "Up 40,41"
