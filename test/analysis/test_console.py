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


def test_a_long_sentence_is_wrapped_not_cut() -> None:
    from crossover_twin.analysis.console import WIDTH, wrap

    text = ("dynamic correction left off: misfit 295.8 with it, 5.4 without (needs a fall > 10); "
            "2 dynamic passage(s): Down 44.1-47.9 m/s factors 0.97-1.31, Up none, 6.2 s CPU "
            "and a path /a/very/long/path/that/is/longer/than/nothing/at/all/but/must/stay/whole.json")
    out = wrap(text)
    lines = out.split("\n")
    assert len(lines) >= 2 and all(line.startswith("  ") for line in lines[1:])
    assert " ".join(line.strip() for line in lines) == " ".join(text.split())  # nothing lost
    assert all(len(line) <= WIDTH for line in lines if "/" not in line)
    assert wrap("  effect: void Down 47") == "  effect: void Down 47"
