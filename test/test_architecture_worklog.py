"""Code says what is: no work-log labels in code, docstrings or comments.

A work-log label is a pointer to how the code came to be — a numbered session or round
("session 5", "round 3"), a decision or speed tag ("S6-PERF2", "S3-CALIB-1"), an issue number
("issue 19"). History lives in git and in docs/decisions.md. The scope is the whole package.
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "crossover_twin"

LABEL = re.compile(r"\bsessions? \d+|\bround \d+|\b[SR]\d+-[A-Z][A-Z0-9-]*|\bissue \d+", re.IGNORECASE)

SCOPE = ("**/*.py",)


def labels(text: str) -> list[tuple[int, str]]:
    return [(n, m.group(0)) for n, line in enumerate(text.splitlines(), 1) for m in LABEL.finditer(line)]


def test_the_pattern_finds_labels_and_not_physics() -> None:
    found = [lab for _, lab in labels("x = 1  # session 5\n# was S6-PERF2\n# decision S3-CALIB-1\n"
                                      "# issue 19 moves it\n# Round 2: faster\n")]
    assert found == ["session 5", "S6-PERF2", "S3-CALIB-1", "issue 19", "Round 2"]
    assert labels("the P2 force at 45 m/s; thesis §5.2.3; S&C; 56E1; round-off; R_wheel = 0.46\n") == []


def test_no_work_log_labels_in_scope() -> None:
    files = sorted({p for pattern in SCOPE for p in PKG.glob(pattern)})
    assert len(files) > 100  # the whole package, not an empty glob
    bad = [f"{p.relative_to(ROOT)}:{n}: {lab}" for p in files
           for n, lab in labels(p.read_text(encoding="utf-8"))]
    assert not bad, "work-log labels (history goes in git and docs/decisions.md):\n" + "\n".join(bad)
