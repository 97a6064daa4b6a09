"""The thesis chapter 6 findings table: ours against the thesis, in direction and in size.

This module registers no case. It reads the Checks that the ``passage`` and ``track`` cases
produce (matched by name below; any other check citing "§6" is listed too, generically) and
renders one table for docs/validation.md:

* **direction agrees?** — for a *change* (a difference between two scenarios): the sign of our
  change equals the thesis'; for a *location* finding: the check's own location test; for a
  *level* (a ratio with no "before/after"): not applicable.
* **size within band?** — the band is the thesis' own range where it states one, otherwise a
  factor of two either way of the thesis value (same sign). The band is printed in the table.

The findings are not re-tuned here: our numbers are exactly those of the validation cases.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable
from dataclasses import dataclass

from crossover_twin.analysis.validation import Check


@dataclass(frozen=True)
class FindingSpec:
    """How to read one Check as a thesis finding."""

    prefix: str
    """Start of the Check name (e.g. "Pinned joints: 6ft displacement")."""
    finding: str
    """The finding in words, as the thesis states it."""
    kind: str
    """"change", "level" or "location"."""
    band: tuple[float, float] | None = None
    """The thesis' own range for the value (in the check's unit); None = factor of two."""
    ratio_ref: float | None = None
    """For location findings that also state a size ("≈ 4×"): the thesis ratio."""
    cause: str = ""
    """What is known of a difference in size (measured evidence; "" = not investigated).
    It states causes, never a corrected value: the table's numbers are those of the checks."""


SPECS: tuple[FindingSpec, ...] = (
    FindingSpec(
        "Ballast force per side on plain line",
        "plain line: ballast force per side ≈ 43 % of the wheel load (§6.1)",
        "level",
        (35.0, 50.0),
    ),
    FindingSpec(
        "Ballast force amplification at the switch",
        "ballast force rises at the switch load transfer (§6.1)",
        "change",
    ),
    FindingSpec(
        "Ballast force amplification under the crossing nose",
        "ballast force rises under the crossing nose (§6.1)",
        "change",
        cause=("our nose is a synthetic effective wheel trajectory (1 mm wing dip, 2α = 6.7 mrad), "
               "not the thesis' measured rail profiles; not tuned"),
    ),
    FindingSpec(
        "Connection force: largest joint",
        "connection force largest near the nose, ≈ 4× the others (§6.1)",
        "location",
        ratio_ref=4.0,
    ),
    FindingSpec(
        "Connection torque: largest joint",
        "connection torque largest near the nose, ≈ 8× the others (§6.1)",
        "location",
        ratio_ref=8.0,
        cause=("the joints 50–65 carry about as much torque quasi-statically (same with and without "
               "the S&C trajectories): their collars lie 0.9–1.8 m from the Down 6ft rail, where "
               "the bearer's bending moment is large; the thesis gives no collar position there"),
    ),
    FindingSpec(
        "3 mm voids (45, 47–49 6ft): joint 47 force",
        "voids at the nose raise the joint force (§6.3)",
        "change",
        cause=("the size follows the void's extent in metres (one thesis body, 0.6 m; the Fig. 5.21 "
               "body layout is not in the text) and the collar position (1.3 m)"),
    ),
    FindingSpec(
        "Connection force at the nose joint (47): with / without",
        "the nose impact loads the nose joint (§6.1): force with / without the S&C trajectories",
        "change",
    ),
    FindingSpec(
        "3 mm voids: joint 47 torque",
        "voids raise the joint torque, more than the force (§6.3)",
        "change",
        cause=("as for the force; the torque rises more because the void continues over the first "
               "body of the Up part across the collar (Fig. 5.21 text)"),
    ),
    FindingSpec(
        "3 mm voids: 6ft displacement", "voids raise the 6ft displacement at the nose (§6.3)", "change"
    ),
    FindingSpec(
        "Pinned joints: 6ft displacement",
        "a pinned joint lets the nose bearer's 6ft side move more (§6.4.1)",
        "change",
        cause=("ours splits the middle trackbed at the collar, thesis Fig. 4.13 at 1.7 m: sharing it "
               "as the thesis does closes about a fifth of the gap (ch6-requests R1)"),
    ),
    FindingSpec(
        "Pinned joints: the nose bearer's 6ft side changes more",
        "a pinned joint changes mainly the 6ft side (§6.4.1)",
        "location",
    ),
    FindingSpec(
        "Jointed bearers: mean peak displacement, 6ft minus cess",
        "on the jointed bearers the 6ft side deflects less than the cess side (§6.1, Fig. 6.5)",
        "location",
    ),
    FindingSpec(
        "USPs: mean ballast force, closure panel",
        "USPs lower the closure-panel ballast force (§6.2)",
        "change",
    ),
    FindingSpec(
        "USPs: ballast force peak at the switch", "USPs lower the switch ballast peak (§6.2)", "change"
    ),
    FindingSpec(
        "USPs: ballast force peak at the crossing",
        "USPs lower the crossing ballast peak, −18 to −22 % (§6.2)",
        "change",
        (-22.0, -18.0),
    ),
    FindingSpec(
        "40 vs 20 kN/mm/se at bearer 47",
        "stiffer trackbed raises the composite stiffness at the nose (§6.1)",
        "change",
        cause=("cause not found: insensitive to the collar position and to the middle-trackbed "
               "split; it falls with more compliance above the trackbed (softer pads, semi-flexible "
               "bearers), so the thesis' nose must be relatively softer there than ours"),
    ),
    FindingSpec(
        "40 vs 20 kN/mm/se at bearer 13",
        "stiffer trackbed raises the composite stiffness in the switch panel (§6.1)",
        "change",
    ),
    FindingSpec("6ft stiffer than cess", "6ft stiffer than cess where bearers lengthen (§6.1)", "location"),
    FindingSpec(
        "Stiffest point of the S&C", "stiffest point of the 6ft rail at the crossing (§6.1)", "location"
    ),
)


@dataclass(frozen=True)
class Finding:
    """One row of the table."""

    finding: str
    thesis: str
    ours: str
    direction: bool | None
    size: bool | None
    band: str
    check: str
    cause: str = ""


def _num(v: float | str | None) -> float | None:
    if isinstance(v, bool) or v is None:
        return None
    if isinstance(v, (int, float)):
        return float(v) if math.isfinite(float(v)) else None
    return None


def _fmt(v: float | str | None, unit: str, signed: bool = False) -> str:
    if v is None:
        return "—"
    if isinstance(v, float):
        s = f"{v:+.3g}" if signed else f"{v:.3g}"
    else:
        s = str(v)
    return f"{s} {unit}".strip() if unit not in ("-", "") else s


def _spec_for(c: Check) -> FindingSpec | None:
    for s in SPECS:
        if c.name.startswith(s.prefix):
            return s
    return None


def _factor2(value: float, ref: float) -> bool:
    return ref != 0 and value * ref > 0 and 0.5 <= value / ref <= 2.0


def finding_of(c: Check) -> Finding:
    spec = _spec_for(c)
    kind = spec.kind if spec is not None else ("change" if "direction" in c.tolerance else "level")
    ref, val = _num(c.reference), _num(c.value)
    direction: bool | None
    size: bool | None
    if kind == "location":
        direction = bool(c.passed)
        band = "the check's location test"
        size = None
        if spec is not None and spec.ratio_ref is not None and isinstance(c.value, str):
            m = re.search(r"([0-9.]+)\s*×", c.value)
            if m:
                r = float(m.group(1))
                size = _factor2(r, spec.ratio_ref)
                band = f"ratio {spec.ratio_ref / 2:g}–{spec.ratio_ref * 2:g}× (factor 2)"
    elif ref is None or val is None:
        direction, size, band = bool(c.passed), None, c.tolerance
    else:
        direction = None if kind == "level" else (val * ref > 0)
        if spec is not None and spec.band is not None:
            lo, hi = spec.band
            size = lo <= val <= hi
            band = f"{lo:g} to {hi:g} {c.unit} (thesis)"
        else:
            size = _factor2(val, ref)
            lo, hi = sorted((ref / 2, ref * 2))
            band = f"{lo:.3g} to {hi:.3g} {c.unit} (factor 2)"
    thesis = (
        c.reference_source
        if ":" in c.reference_source
        else f"{c.reference_source}: {_fmt(c.reference, c.unit)}"
    )
    return Finding(
        spec.finding if spec is not None else c.name,
        thesis,
        _fmt(c.value, c.unit, signed=kind == "change" and ref is not None),
        direction,
        size,
        band,
        c.name,
        spec.cause if spec is not None else "",
    )


def chapter6_checks(checks: Iterable[Check]) -> list[Check]:
    """The checks that state a thesis chapter 6 finding: those named in :data:`SPECS` and any
    other whose reference source cites §6."""
    return [c for c in checks if _spec_for(c) is not None or "§6" in c.reference_source]


def findings(checks: Iterable[Check]) -> list[Finding]:
    return [finding_of(c) for c in chapter6_checks(checks)]


def _yn(v: bool | None) -> str:
    return "n/a" if v is None else ("yes" if v else "**no**")


def render_findings(checks: Iterable[Check]) -> list[str]:
    """Markdown lines of the table (empty when no chapter 6 check ran)."""
    rows = findings(checks)
    if not rows:
        return []
    n_dir = sum(1 for r in rows if r.direction is not None)
    ok_dir = sum(1 for r in rows if r.direction)
    n_size = sum(1 for r in rows if r.size is not None)
    ok_size = sum(1 for r in rows if r.size)
    lines = [
        "## Thesis chapter 6 findings: ours vs thesis, in direction and in size",
        "",
        f"Direction agrees in **{ok_dir} of {n_dir}** findings that have a direction; size within the "
        f"band in **{ok_size} of {n_size}** that have a size. Direction: the sign of a change (or the "
        "location test of a location finding). Band: the thesis' own range where it gives one, else "
        "a factor of two of the thesis value. Values are those of the checks above (same runs). The last "
        "column states what is known of a difference (docs/decisions.md), never a corrected value.",
        "",
        "| finding | thesis (source) | ours | direction agrees? | size within band? | band "
        "| known cause of a difference |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r.finding} | {r.thesis} | {r.ours} | {_yn(r.direction)} | {_yn(r.size)} | {r.band} | "
            f"{r.cause or '—'} |"
        )
    lines.append("")
    return lines
