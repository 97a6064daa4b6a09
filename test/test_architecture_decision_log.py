"""The decision index (docs/decisions.md) and its journal (docs/journal/): every link of the
index points at an anchor that exists, and every journal entry is reachable from the index."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
INDEX = ROOT / "docs" / "decisions.md"
JOURNAL = ROOT / "docs" / "journal"

LINK = re.compile(r"\]\((journal/[^)#\s]+)#([^)\s]+)\)")
ANCHOR = re.compile(r'<a id="([^"]+)"></a>')
ENTRY = re.compile(r'^(?:[A-Z]{0,2}[0-9]+[a-z]?\. |[*-] )?<a id="(d\d{3})"></a>\*\*')
DECISION = re.compile(r"^- .* · \[d\d{3}\]\(journal/[^)]+\)$")
"""A decision line: its summary, its status, then the link to its journal entry."""
STATUS = re.compile(r" — (current|superseded by \[d\d{3}\]\([^)]+\))")


def anchors(path: Path) -> list[str]:
    return ANCHOR.findall(path.read_text(encoding="utf-8"))


def test_every_index_link_points_at_an_existing_anchor() -> None:
    links = LINK.findall(INDEX.read_text(encoding="utf-8"))
    assert len(links) > 300
    known = {p.relative_to(ROOT / "docs").as_posix(): set(anchors(p)) for p in JOURNAL.glob("*.md")}
    missing = [f"{f}#{a}" for f, a in links if a not in known.get(f, set())]
    assert not missing, f"index links without a target anchor: {missing}"


def test_journal_anchors_are_unique_and_every_entry_is_indexed() -> None:
    linked = {(f, a) for f, a in LINK.findall(INDEX.read_text(encoding="utf-8"))}
    for p in JOURNAL.glob("*.md"):
        ids = anchors(p)
        assert len(ids) == len(set(ids)), f"{p.name}: an anchor id appears twice"
        rel = p.relative_to(ROOT / "docs").as_posix()
        text = p.read_text(encoding="utf-8").splitlines()
        entries = [m.group(1) for line in text if (m := ENTRY.match(line))]
        assert entries, p.name
        unlinked = [a for a in entries if (rel, a) not in linked]
        assert not unlinked, f"journal entries the index does not reach: {unlinked}"


def test_every_decision_line_has_a_status() -> None:
    text = INDEX.read_text(encoding="utf-8").splitlines()
    lines = [ln for ln in text if DECISION.search(ln)]
    assert len(lines) > 100
    bad = [ln[:80] for ln in lines if not STATUS.search(ln)]
    assert not bad, f"decision lines without a status (current / superseded by ...): {bad}"
