"""What ``calibrate`` and ``demo`` print: short tables, one line per row (the long evidence of
each candidate is in report.md and report.html)."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

WIDTH = 100
"""Longest console line [characters]."""


def place_words(rec: Mapping[str, Any]) -> str:
    """Where a candidate or effect is, as a track engineer says it: ``Down 47 6ft``,
    ``Down 38,39`` (several bearers)."""
    bearers = rec.get("bearers") or []
    line = str(rec.get("line") or "").capitalize()
    parts = [line, ",".join(str(b) for b in bearers), rec.get("side") or ""]
    return " ".join(p for p in parts if p)


def cut(text: str, n: int = WIDTH) -> str:
    """``text`` cut to ``n`` characters, a ``~`` marking the cut."""
    return text if len(text) <= n else text[: n - 1] + "~"


def wrap(text: str, n: int = WIDTH, indent: str = "  ") -> str:
    """A console sentence in lines of at most ``n`` characters, broken between words, the
    continuation lines indented by ``indent``: nothing of it is lost (a word longer than a
    line stands alone on its line)."""
    import textwrap

    lines = textwrap.wrap(text, n, subsequent_indent=indent, break_long_words=False,
                          break_on_hyphens=False, drop_whitespace=True)
    lead = len(text) - len(text.lstrip(" "))
    if lines and lead:
        lines[0] = " " * lead + lines[0].lstrip(" ")
    return "\n".join(lines) if lines else text


def _pct(x: object) -> str:
    return f"{float(x):.2f}" if isinstance(x, (int, float)) and math.isfinite(float(x)) else "-"


def candidate_table(diagnosis: Iterable[Mapping[str, Any]], n: int = 8) -> list[str]:
    """The top ``n`` diagnosis candidates (report.json ``diagnosis``) as a table: rank, effect,
    place, score and the mean |error| before and after the candidate is added, every line at
    most :data:`WIDTH` characters."""
    rows = list(diagnosis)[:n]
    out = [f"{'#':>2}  {'effect':<24} {'place':<20} {'score':>8}  {'mean |error| %':>16}  value"]
    for i, d in enumerate(rows, 1):
        params = d.get("params") or {}
        value = ", ".join(
            f"{k} {v:.3g}" if isinstance(v, (int, float)) and not isinstance(v, bool) else f"{k} {v}"
            for k, v in params.items()
        )
        err = f"{_pct(d.get('error_before_pct'))} -> {_pct(d.get('error_after_pct'))}"
        line = (
            f"{i:>2}  {cut(str(d.get('effect')), 24):<24} {cut(place_words(d), 20):<20} "
            f"{float(d.get('score', math.nan)):>8.1f}  {err:>16}  {value}"
        )
        out.append(cut(line, WIDTH))
    if not rows:
        out.append("    (no candidate)")
    return out
