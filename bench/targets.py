"""The speed targets of the project against the rows of one bench run.

Each target names the bench row it is read from, how its value is read, the bound and, when it
is missed, what the same run measured about why. ``section(results, when, cmd, old)`` renders the
table; a target whose row did not run in this run keeps its line of the document's previous
table (``old``, with the date of the run it came from), else says it was not run.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

Row = dict[str, Any]


@dataclass(frozen=True)
class Target:
    what: str
    row: str
    value: Callable[[Row], float]
    bound: float
    unit: str
    at_least: bool = True
    why: Callable[[dict[str, Row]], str] | None = None
    """When missed: what this run measured about why (the rows by name)."""

    def met(self, v: float) -> bool:
        return v >= self.bound if self.at_least else v <= self.bound


def _x(r: Row, key: str) -> float:
    return float(r["extra"][key])


def _solve_limit(mesh: str, passage_row: str, bound: float) -> Callable[[dict[str, Row]], str]:
    def why(rows: dict[str, Row]) -> str:
        prof, pas = rows.get(f"passage_profile_{mesh}"), rows.get(passage_row)
        if prof is None or pas is None:
            return "the profile (bench_passage_profile) did not run in this run"
        e = prof["extra"]
        share = e["t_solve"] / e["t_step"]
        rf = _x(pas, "realtime_factor_cpu")
        limit = rf / share
        head = (f"one step of the largest window ({e['n']} DOF) takes {1e6 * e['t_step']:.1f} µs, of which "
                f"its sparse solve {1e6 * e['t_solve']:.1f} µs ({100 * share:.0f} %); with everything but "
                f"that solve free the passage would reach {limit:.1f}x")
        if limit < bound:
            return head + ": the target needs fewer solves per step or a smaller window"
        rest = 1.0 - share
        need = rf / bound - share  # the share of today's step the rest may take at the target
        return (head + f": the rest of the step (contact elements, springs, readers, {100 * rest:.0f} %) "
                f"would have to fall {rest / need:.1f}x for the target")
    return why


def _whole_why(rows: dict[str, Row]) -> str:
    r = rows.get("simulate_whole_process")
    if r is None:
        return ""
    e = r["extra"]
    need = r["baseline_s"] / 3.0
    head = (f"the whole process takes {e['whole_cpu_s']:.2f} s CPU: the solve {e['integration_cpu_s']:.2f} s "
            f"and imports, assembly, output {e['non_solve_cpu_s']:.2f} s; 3x needs it within {need:.2f} s")
    left = need - e["non_solve_cpu_s"]
    if left <= 0.0:
        return head + ", which the part around the solve already exceeds"
    return head + f", so the solve would have to fall to about {left:.2f} s with the rest as it is"


TARGETS: tuple[Target, ...] = (
    Target("default crossover, Manchester, 50 m/s, default mesh: real time by CPU of the solve",
           "passage_default_manchester_50_accurate", lambda r: _x(r, "realtime_factor_cpu"), 10.0, "x",
           why=_solve_limit("accurate", "passage_default_manchester_50_accurate", 10.0)),
    Target("the same on the fast mesh", "passage_default_manchester_50",
           lambda r: _x(r, "realtime_factor_cpu"), 20.0, "x",
           why=_solve_limit("fast", "passage_default_manchester_50", 20.0)),
    Target("the whole `simulate` command, process start to summary.json, real time",
           "simulate_whole_process", lambda r: float(r["ratio"]), 3.0, "x", why=_whole_why),
    Target("against ROSE on the shared case: per step", "shared_per_step",
           lambda r: _x(r, "vs_rose_per_step"), 100.0, "x"),
    Target("against ROSE on the shared case: whole process (by min)", "shared_whole_process",
           lambda r: _x(r, "vs_rose_whole_min"), 30.0, "x"),
    Target("`crossover-twin --help`", "cli_help", lambda r: float(r["ours_s"]), 0.3, "s", at_least=False),
    Target("`simulate` to its first step, warm cache", "simulate_first_step", lambda r: float(r["ours_s"]),
           1.0, "s", at_least=False),
    Target("processing chain: share of raw sosfiltfilt throughput", "processing chain",
           lambda r: 100.0 * float(r["ratio"]), 30.0, "%"),
    Target("site-bag read into arrays", "site bag read", lambda r: _x(r, "samples_per_s"), 1e6, "samples/s"),
    Target("peak RSS of a default passage (ROSE: 1.2 GB)", "simulate_whole_process",
           lambda r: _x(r, "peak_rss_mb"), 1222.0, "MB", at_least=False),
    Target("a whole-site passage through the node graph (warm, repeated) against the fused solver",
           "twin_graph_vs_fused_site", lambda r: 1.0 / float(r["ratio"]), 3.0, "x the fused time",
           at_least=False),
    Target("the crossing crop (x 30-60 m) through the node graph, warm", "twin_graph_vs_fused_crop",
           lambda r: float(r["ours_s"]), 10.0, "s per passage", at_least=False),
    Target("80 x 400 Hz into the recorder for 10 minutes: samples lost", "load_80x400",
           lambda r: _full_load(r, float(r["extra"]["lost"])), 0.0, "samples", at_least=False),
    Target("80 x 400 Hz into the recorder for 10 minutes: the recorder's CPU", "load_80x400",
           lambda r: _full_load(r, float(r["extra"]["recorder_cores"])), 0.5, "core", at_least=False),
)


def _full_load(r: Row, v: float) -> float:
    """``v`` of the load row when it streamed the full 10 minutes, else NaN (a shorter run says
    nothing of the target)."""
    return v if float(r["extra"].get("duration_s", 0.0)) >= 600.0 else math.nan


def _fmt(v: float) -> str:
    return f"{v:.3g}" if abs(v) < 1e4 else f"{v:.2e}"


def _old_lines(old: str | None) -> tuple[dict[str, list[str]], str]:
    """The previous table's cells of each measured target (by its first cell) and that table's
    run date."""
    if not old:
        return {}, ""
    m = re.search(r"rows of the run on (.+?) \(`", old)
    when = m.group(1) if m else ""
    lines: dict[str, list[str]] = {}
    for line in old.splitlines():
        if line.startswith("| ") and not line.startswith(("| target |", "|---")):
            cells = [c.strip() for c in line.strip().strip("|").split(" | ")]
            if len(cells) > 2 and cells[2] not in ("not run", "not measured"):  # a measurement
                lines[cells[0]] = cells
    return lines, when


def section(results: dict[str, list[Row]], when: str, cmd: str, old: str | None = None) -> str:
    """The ``## targets`` section of the document for this run's ``results``; a target this run
    did not measure keeps its line of ``old`` (the previous section), with that line's run."""
    rows = {r["name"]: r for mod_rows in results.values() for r in mod_rows}
    kept, old_when = _old_lines(old)
    out = ["## targets", "", f"The speed targets against the rows of the run on {when} (`{cmd}`); "
           "a target whose row did not run in that run keeps its line from the run named in its last "
           "column, or is marked not run.", "",
           "| target | bound | measured | met | why missed (measured in the same run) | run |",
           "|---|---|---|---|---|---|"]
    for t in TARGETS:
        bound = f"{'≥' if t.at_least else '≤'} {_fmt(t.bound)} {t.unit}"
        r = rows.get(t.row)
        v = math.nan if r is None else t.value(r)
        if r is None or not math.isfinite(v):
            cells = kept.get(t.what)
            if cells is not None:
                if len(cells) == 5:  # a table from before the run column
                    cells = [*cells, old_when]
                out.append("| " + " | ".join(cells) + " |")
            elif r is None:
                out.append(f"| {t.what} | {bound} | not run | — | its bench module did not run | {when} |")
            else:
                out.append(f"| {t.what} | {bound} | not measured | — | the row ran shorter than the "
                           f"target's case | {when} |")
            continue
        ok = t.met(v)
        if ok:
            by = ""
        elif t.bound == 0.0:
            by = f"missed by {_fmt(v)} {t.unit}"
        else:
            short = t.bound / v if t.at_least else v / t.bound
            by = f"missed by {short:.2f}x"
        why = (t.why(rows) if (t.why and not ok) else "")
        out.append(f"| {t.what} | {bound} | {_fmt(v)} {t.unit} | {'yes' if ok else 'no: ' + by} | {why} "
                   f"| {when} |")
    return "\n".join(out) + "\n"
