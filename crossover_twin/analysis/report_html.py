"""``report.html``: the calibration report as one self-contained file — the plots embedded as
PNG data URIs, the tables sortable by a click on their header (a few lines of inline JS), no
external resource — written beside report.md by ``calibrate``."""

from __future__ import annotations

import base64
import html
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from crossover_twin.analysis.console import place_words
from crossover_twin.analysis.plan_view import effect_label

_SORT_JS = """
document.querySelectorAll('table.sortable th').forEach(function (th, col) {
  th.addEventListener('click', function () {
    var table = th.closest('table'), body = table.tBodies[0];
    var asc = th.dataset.dir !== 'asc';
    table.querySelectorAll('th').forEach(function (h) { delete h.dataset.dir; });
    th.dataset.dir = asc ? 'asc' : 'desc';
    var rows = Array.from(body.rows);
    rows.sort(function (a, b) {
      var x = a.cells[col].dataset.v !== undefined ? a.cells[col].dataset.v : a.cells[col].textContent;
      var y = b.cells[col].dataset.v !== undefined ? b.cells[col].dataset.v : b.cells[col].textContent;
      var nx = parseFloat(x), ny = parseFloat(y);
      var c = (!isNaN(nx) && !isNaN(ny)) ? nx - ny : String(x).localeCompare(String(y));
      return asc ? c : -c;
    });
    rows.forEach(function (r) { body.appendChild(r); });
  });
});
"""

_CSS = """
body { font-family: system-ui, sans-serif; margin: 1.5em auto; max-width: 1200px; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 1.6em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; font-size: 0.85em; margin: 0.5em 0; }
th, td { border: 1px solid #ddd; padding: 2px 6px; text-align: right; }
td.t, th.t { text-align: left; }
table.sortable th { cursor: pointer; background: #f3f3f3; }
th[data-dir=asc]::after { content: ' \\25B2'; } th[data-dir=desc]::after { content: ' \\25BC'; }
tr.fails td { background: #fde8e8; }
img { max-width: 100%; } .note { color: #555; font-size: 0.9em; }
pre { font-size: 0.8em; background: #f7f7f7; padding: 0.6em; overflow-x: auto; }
"""


def data_uri(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def _cell(v: Any) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return '<td data-v="">-</td>'
    if isinstance(v, bool):
        return f"<td>{'yes' if v else 'no'}</td>"
    if isinstance(v, (int, float)):
        return f'<td data-v="{v}">{v:g}</td>' if isinstance(v, float) else f'<td data-v="{v}">{v}</td>'
    return f'<td class="t">{html.escape(str(v))}</td>'


def table(
    headers: Sequence[str], rows: Sequence[Sequence[Any]], row_class: Sequence[str] | None = None
) -> str:
    """A sortable HTML table; numbers sort as numbers."""
    head = "".join(f"<th>{html.escape(h)}</th>" for h in headers)
    body = []
    for i, r in enumerate(rows):
        cls = f' class="{row_class[i]}"' if row_class and row_class[i] else ""
        body.append(f"<tr{cls}>" + "".join(_cell(v) for v in r) + "</tr>")
    return f'<table class="sortable"><thead><tr>{head}</tr></thead><tbody>{"".join(body)}</tbody></table>'


def _img(pngs: Mapping[str, bytes], name: str, alt: str) -> str:
    if name not in pngs:
        return ""
    return f'<p><img alt="{html.escape(alt)}" src="{data_uri(pngs[name])}"></p>'


def report_html(
    report: Mapping[str, Any],
    pngs: Mapping[str, bytes],
    title: str = "Calibration report",
    failure_tables: tuple[str, str] | None = None,
) -> str:
    """The page: summary, plan view, error per step, effects, measured vs model, sensors,
    stiffness, diagnosis with its evidence, failure map. ``pngs``: file name -> PNG bytes."""
    steps = report.get("steps", [])
    parts = [f"<h1>{html.escape(title)}</h1>"]
    if steps:
        first, last = steps[0]["mean_abs_error_pct"], steps[-1]["mean_abs_error_pct"]
        parts.append(
            f"<p>{len(steps)} step(s): mean |error| {first:.2f} % after the stiffness-only baseline, "
            f"{last:.2f} % at the end; {report.get('n_passages', '?')} passages.</p>"
        )
    effects = [e for s in steps for e in s.get("effects_added") or []]
    parts.append("<h2>Plan view</h2>")
    parts.append(
        '<p class="note">The crossover to scale from the site geometry: both lines, every bearer, '
        "the collars and the sensors, coloured by the error, the fitted stiffness and the effects found."
        "</p>"
    )
    parts.append(_img(pngs, "plan_view.png", "plan view"))
    parts.append("<h2>Error per step</h2>")
    parts.append(
        table(
            ["step", "mean |error| %", "rms mm", "full solves", "low-rank solves", "wall s"],
            [
                [
                    s["name"],
                    s["mean_abs_error_pct"],
                    s["rms_error_mm"],
                    s["n_full_solves"],
                    s["n_lowrank_solves"],
                    s["wall_s"],
                ]
                for s in steps
            ],
        )
    )
    parts.append(_img(pngs, "error_per_step.png", "error per step"))
    parts.append("<h2>Effects added</h2>")
    if effects:
        rows = []
        for e in effects:
            ev = e.get("evidence") if isinstance(e.get("evidence"), dict) else {}
            rows.append(
                [
                    e.get("effect"),
                    place_words(e),
                    effect_label(e).split(": ", 1)[-1],
                    ev.get("score") if ev else None,
                    ev.get("p_value") if ev else None,
                ]
            )
        parts.append(table(["effect", "place", "value [90 % interval]", "score", "p"], rows))
    else:
        parts.append("<p>None.</p>")
    limits = report.get("collar_limits")
    if isinstance(limits, Mapping) and limits.get("collars"):
        parts.append("<h2>What this campaign cannot name</h2>")
        parts.append(
            f"<p>Collars near the sensors: the stiffness at or below which a collar's loss would be "
            f"named (add threshold {html.escape(str(limits.get('threshold')))}; a degraded collar is "
            f"{html.escape(str(limits.get('degraded_kN_per_mm')))} kN/mm; empty: not even a broken one).</p>"
        )
        parts.append(
            table(
                ["bearer", "named at or below kN/mm", "degraded named", "largest score tried"],
                [
                    [c.get("bearer"), c.get("detected_at_or_below_kN_per_mm"), c.get("degraded_detected"),
                     c.get("largest_tried_score")]
                    for c in limits["collars"]
                ],
            )
        )
    parts.append("<h2>Measured vs model</h2>")
    parts.append(_img(pngs, "measured_vs_model.png", "measured vs model"))
    sensors = report.get("sensors", [])
    parts.append("<h2>Sensors</h2>")
    parts.append(
        table(
            [
                "sensor",
                "line",
                "bearer",
                "side",
                "measured mm",
                "model mm",
                "gain %",
                "error %",
                "sigma mm",
                "z",
                "passages",
                "flags",
            ],
            [
                [
                    s["sensor"],
                    s["line"],
                    s["bearer"],
                    s["side"],
                    s.get("measured_mm"),
                    s.get("model_with_gain_mm"),
                    s.get("gain_pct"),
                    s.get("error_pct"),
                    s.get("sigma_mm"),
                    s.get("z"),
                    s.get("n_passages"),
                    ", ".join(s.get("flags") or []),
                ]
                for s in sensors
            ],
            ["fails" if s.get("fails") else "" for s in sensors],
        )
    )
    st = report.get("final", {}).get("stiffness") or []
    if st:
        parts.append("<h2>Trackbed stiffness</h2>")
        parts.append(_img(pngs, "stiffness.png", "stiffness"))
        parts.append(
            table(
                ["line", "bearer", "side", "k kN/mm", "90 % low", "90 % high", "sensor", "at bound"],
                [
                    [
                        e["line"],
                        e["bearer"],
                        e["side"],
                        e.get("k_kN_per_mm"),
                        (e.get("interval_kN_per_mm") or [None])[0],
                        (e.get("interval_kN_per_mm") or [None, None])[1],
                        e.get("measured"),
                        e.get("at_bound"),
                    ]
                    for e in st
                ],
            )
        )
    diag = report.get("diagnosis", [])
    parts.append("<h2>Diagnosis (best first)</h2>")
    parts.append(
        table(
            ["#", "effect", "place", "score", "error before %", "error after %", "evidence"],
            [
                [
                    i + 1,
                    d.get("effect"),
                    place_words(d),
                    d.get("score"),
                    d.get("error_before_pct"),
                    d.get("error_after_pct"),
                    d.get("evidence"),
                ]
                for i, d in enumerate(diag)
            ],
        )
    )
    parts.append("<h2>Failure map</h2>")
    parts.append(_img(pngs, "failure_map.png", "failure map"))
    if failure_tables is not None:
        parts.append("<p>Baseline (stiffness only):</p><pre>" + html.escape(failure_tables[0]) + "</pre>")
        parts.append("<p>After the last step:</p><pre>" + html.escape(failure_tables[1]) + "</pre>")
    body = "\n".join(p for p in parts if p)
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{html.escape(title)}</title><style>{_CSS}</style></head>\n<body>\n{body}\n"
        f"<script>{_SORT_JS}</script>\n</body></html>\n"
    )


def pngs_of(folder: Path, names: Sequence[str]) -> dict[str, bytes]:
    """The PNG files of ``names`` that exist in ``folder``."""
    return {n: (folder / n).read_bytes() for n in names if (folder / n).is_file()}
