"""Campaigns of one site over time: the fitted state of each, and what changed beyond the intervals.

A campaign is what one calibration found (a ``report.json``) or one revision of the live twin's
DegradationState (an MCAP log). Its state is a set of estimates, each with a 90 % interval where
the calibration gives one:

* ``stiffness line bearer side`` — trackbed stiffness [kN/mm per sleeper end] (``final.stiffness``,
  the Laplace interval);
* ``void line bearer side`` — gap [mm]: the final value (``final.degradation``, after the
  refits of later steps) with the profile ``interval`` of the step that added it when the final
  value lies inside it (else none: that interval was conditional on a state since refitted);
  a bearer side with no void: 0 mm in a campaign that calibrated it;
* ``collar bearer`` — the collar's stiffness fraction [-] (1 = as built; the ``connection``
  effect), and any other added effect's parameter the same way.

Between consecutive campaigns an estimate *changed* when the two 90 % intervals do not overlap
(a missing interval counts as the point value). Words: a void grown / new / closed, stiffness
lost / gained, a collar degrading / restored.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from crossover_twin.errors import ConfigError


@dataclass(frozen=True)
class Estimate:
    value: float
    lo: float | None = None
    hi: float | None = None

    @property
    def band(self) -> tuple[float, float]:
        return (self.value if self.lo is None else self.lo, self.value if self.hi is None else self.hi)


@dataclass
class Campaign:
    """One campaign's fitted state."""

    label: str
    t_unix_s: float | None
    source: str
    state: dict[str, Estimate] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    site: str | None = None
    site_fingerprint: dict[str, Any] | None = None
    calibrated: set[str] = field(default_factory=set)
    """Bearer sides (``line bearer side``) this campaign fitted a stiffness for."""


def _iv(x: Any) -> tuple[float | None, float | None]:
    if isinstance(x, (list, tuple)) and len(x) == 2 and None not in x:
        return float(x[0]), float(x[1])
    return None, None


def campaign_of_report(report: Mapping[str, Any], label: str, source: str) -> Campaign:
    """A campaign from a calibration report (report.json)."""
    meta = report.get("campaign") or {}
    c = Campaign(
        label,
        meta.get("t0_unix_s"),
        source,
        site=meta.get("site"),
        site_fingerprint=meta.get("site_fingerprint"),
    )
    final = report.get("final") or {}
    for e in final.get("stiffness") or []:
        key = f"stiffness {e['line']} {e['bearer']} {e['side']}"
        lo, hi = _iv(e.get("interval_kN_per_mm"))
        if e.get("k_kN_per_mm") is not None:
            c.state[key] = Estimate(float(e["k_kN_per_mm"]), lo, hi)
            c.units[key] = "kN/mm"
            c.calibrated.add(f"{e['line']} {e['bearer']} {e['side']}")
    for v in (final.get("degradation") or {}).get("voids") or []:
        key = f"void {v['line']} {v['bearer']} {v['side']}"
        c.state[key] = Estimate(float(v["gap_mm"]))
        c.units[key] = "mm"
    for s in report.get("steps") or []:
        for e in s.get("effects_added") or []:
            params = e.get("params") or {}
            iv = e.get("interval") or {}
            bearers = e.get("bearers") or []
            for name, val in params.items():
                if not isinstance(val, (int, float)) or isinstance(val, bool):
                    continue
                if e.get("effect") == "void":
                    key = f"void {e['line']} {bearers[0]} {e['side']}"
                elif e.get("effect") == "connection":
                    key = f"collar {bearers[0]}"
                else:
                    where = " ".join(
                        str(x) for x in (e.get("line"), ",".join(map(str, bearers)), e.get("side")) if x
                    )
                    key = f"{e.get('effect')} {where} {name}"
                lo, hi = _iv(iv.get(name))
                final_value = c.state[key].value if key in c.state else float(val)
                if lo is not None and hi is not None and not lo <= final_value <= hi:
                    lo = hi = None
                c.state[key] = Estimate(final_value, lo, hi)
                c.units[key] = (
                    name.rsplit("_", 1)[-1] if name.endswith("_mm") else ("-" if "fraction" in name else "")
                )
    return c


def campaigns_of_twin_log(path: Path) -> list[Campaign]:
    """One campaign per DegradationState revision of a twin MCAP log (no intervals: the live
    state carries none)."""
    from crossover_twin.analysis.bagtables import open_bag

    bag = open_bag(path)
    t0 = bag.start_ns * 1e-9
    out: dict[int, Campaign] = {}
    for r in bag.degradation_entries():
        rev = int(r["revision"])
        c = out.setdefault(rev, Campaign(f"{path.name} r{rev}", t0 + float(r["t_s"]), str(path)))
        if r["kind"] == "void":
            key = f"void {r['line']} {r['bearer']} {r['side']}"
            c.state[key], c.units[key] = Estimate(float(r["value"])), "mm"
        elif r["kind"] == "trackbed":
            key = f"stiffness {r['line']} {r['bearer']} {r['side']}"
            c.state[key], c.units[key] = Estimate(float(r["value"])), "kN/mm"
            c.calibrated.add(f"{r['line']} {r['bearer']} {r['side']}")
        elif r["kind"] == "connection":
            key = f"collar {r['bearer']}"
            # the state names a preset or explicit springs: as built = 1, broken = 0 (MN/m otherwise)
            c.state[key], c.units[key] = Estimate(float(r["value"])), "MN/m"
    return [out[k] for k in sorted(out)]


def load_campaign_path(path: Path) -> list[Campaign]:
    """A report.json (or a directory holding one) or a twin MCAP log; a site bag is not a
    campaign yet (calibrate it first: :func:`crossover_twin.cli.compare.run` does)."""
    p = Path(path)
    rep = p / "report.json" if p.is_dir() else p
    if rep.is_file() and rep.suffix == ".json":
        try:
            doc = json.loads(rep.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ConfigError(f"{rep}: not a calibration report ({exc.__class__.__name__})") from None
        if not isinstance(doc, dict) or "steps" not in doc or "final" not in doc:
            raise ConfigError(
                f"{rep}: not a calibration report (allowed: report.json of crossover-twin calibrate)"
            )
        return [campaign_of_report(doc, p.name if p.is_dir() else p.parent.name, str(rep))]
    from crossover_twin.analysis.runlog import DEGRADATION_TOPIC

    if p.exists() and (p.suffix == ".mcap" or (p / "metadata.yaml").is_file()):
        from crossover_twin.analysis.bagtables import open_bag

        if open_bag(p).has(DEGRADATION_TOPIC):
            return campaigns_of_twin_log(p)
    raise ConfigError(
        f"{p}: not a campaign (allowed: a report directory or report.json of calibrate, a site bag "
        f"with --site, or an MCAP log with {DEGRADATION_TOPIC})"
    )


def absent_value(key: str, camp: Campaign) -> Estimate | None:
    """The value of an estimate a campaign does not list: no void (0 mm) on a bearer side it
    calibrated, an as-built collar (fraction 1) when it calibrated a long bearer there."""
    kind, *rest = key.split()
    if kind == "void" and " ".join(rest) in camp.calibrated:
        return Estimate(0.0)
    if kind == "collar" and any(s.split()[1] == rest[0] for s in camp.calibrated):
        return Estimate(1.0)
    return None


@dataclass(frozen=True)
class Change:
    key: str
    a: str
    b: str
    before: Estimate
    after: Estimate
    words: str


def _words(key: str, before: Estimate, after: Estimate) -> str:
    kind = key.split()[0]
    up = after.value > before.value
    if kind == "void":
        if before.value == 0.0:
            return "new void"
        return "void grown" if up else ("void closed" if after.value == 0.0 else "void smaller")
    if kind == "stiffness":
        return "stiffness gained" if up else "stiffness lost"
    if kind == "collar":
        return "collar restored" if up else "collar degrading"
    return "increased" if up else "decreased"


def changes(campaigns: Sequence[Campaign]) -> list[Change]:
    """Every estimate whose 90 % intervals in consecutive campaigns do not overlap."""
    out = []
    for a, b in zip(campaigns[:-1], campaigns[1:], strict=True):
        for key in sorted(set(a.state) | set(b.state)):
            ea = a.state.get(key) or absent_value(key, a)
            eb = b.state.get(key) or absent_value(key, b)
            if ea is None or eb is None:
                continue
            (alo, ahi), (blo, bhi) = ea.band, eb.band
            if blo > ahi or bhi < alo:
                out.append(Change(key, a.label, b.label, ea, eb, _words(key, ea, eb)))
    return out


def order(campaigns: list[Campaign]) -> list[Campaign]:
    """In time (campaigns without a time keep their given place after the dated ones)."""
    dated = sorted((c for c in campaigns if c.t_unix_s is not None), key=lambda c: float(c.t_unix_s or 0))
    return dated + [c for c in campaigns if c.t_unix_s is None]


def check_one_site(campaigns: Sequence[Campaign]) -> None:
    """Refuse campaigns of different sites (their recorded fingerprints differ)."""
    fps = {(c.site_fingerprint or {}).get("sha256") for c in campaigns} - {None}
    if len(fps) > 1:
        names = ", ".join(f"{c.label}: {(c.site_fingerprint or {}).get('name')}" for c in campaigns)
        raise ConfigError(f"campaigns of different sites ({names}) (allowed: campaigns of one site)")


def _date(t: float | None) -> str:
    if t is None or not math.isfinite(t):
        return "-"
    import datetime as dt

    return dt.datetime.fromtimestamp(t, tz=dt.UTC).strftime("%Y-%m-%d")


def compare_doc(campaigns: Sequence[Campaign]) -> dict[str, Any]:
    """The JSON document of ``compare``."""
    keys = sorted({k for c in campaigns for k in c.state}, key=lambda k: (k.split()[0] != "void", k))
    rows = []
    for k in keys:
        per = []
        for c in campaigns:
            e = c.state.get(k) or absent_value(k, c)
            per.append(
                None
                if e is None
                else {"value": e.value, "interval": [e.lo, e.hi] if e.lo is not None else None}
            )
        unit = next((c.units[k] for c in campaigns if k in c.units), "")
        rows.append({"key": k, "unit": unit, "campaigns": per})
    ch = changes(campaigns)
    return {
        "format": "crossover_twin/compare",
        "version": 1,
        "campaigns": [
            {
                "label": c.label,
                "date": _date(c.t_unix_s),
                "t_unix_s": c.t_unix_s,
                "source": c.source,
                "site": c.site,
            }
            for c in campaigns
        ],
        "interval": "90 % (calibrate: Laplace for the stiffness, profile likelihood for an added effect)",
        "estimates": rows,
        "changes": [
            {
                "key": x.key,
                "from": x.a,
                "to": x.b,
                "before": x.before.value,
                "after": x.after.value,
                "before_interval": [x.before.lo, x.before.hi],
                "after_interval": [x.after.lo, x.after.hi],
                "what": x.words,
            }
            for x in ch
        ],
    }


def compare_md(doc: Mapping[str, Any]) -> str:
    camps = doc["campaigns"]
    lines = ["# Campaigns compared", ""]
    lines += [f"* {c['label']} ({c['date']}): {c['source']}" for c in camps]
    lines += ["", "## What changed beyond the 90 % intervals", ""]
    if doc["changes"]:
        for x in doc["changes"]:
            b_iv, a_iv = x["before_interval"], x["after_interval"]

            def iv(v: list[Any]) -> str:
                return f" [{v[0]:.3g}, {v[1]:.3g}]" if v and None not in v else ""

            lines.append(
                f"* **{x['what']}**: {x['key']}: {x['before']:.3g}{iv(b_iv)} ({x['from']}) -> "
                f"{x['after']:.3g}{iv(a_iv)} ({x['to']})"
            )
    else:
        lines.append("Nothing: every estimate's intervals overlap from one campaign to the next.")
    lines += [
        "",
        "![voids](compare_voids.png)",
        "",
        "![stiffness](compare_stiffness.png)",
        "",
        "## Every estimate",
        "",
        "| estimate | unit | " + " | ".join(c["label"] for c in camps) + " |",
        "|---|---|" + "---|" * len(camps),
    ]
    for r in doc["estimates"]:
        cells = []
        for e in r["campaigns"]:
            if e is None:
                cells.append("-")
            elif e["interval"]:
                cells.append(f"{e['value']:.3g} [{e['interval'][0]:.3g}, {e['interval'][1]:.3g}]")
            else:
                cells.append(f"{e['value']:.3g}")
        lines.append(f"| {r['key']} | {r['unit']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def compare_plots(doc: Mapping[str, Any], out: Path) -> list[str]:
    """compare_voids.png (each void's gap in time with its interval) and compare_stiffness.png
    (the stiffness of the changed supports, and the mean per line, in time)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from crossover_twin.analysis.report import _png

    camps = doc["campaigns"]
    t = [c["t_unix_s"] if c["t_unix_s"] is not None else i for i, c in enumerate(camps)]
    years = [1970 + v / (365.25 * 86400) if camps[i]["t_unix_s"] is not None else v for i, v in enumerate(t)]
    written = []
    changed = {x["key"] for x in doc["changes"]}
    for name, kind in (("compare_voids.png", "void"), ("compare_stiffness.png", "stiffness")):
        rows = [r for r in doc["estimates"] if r["key"].startswith(kind)]
        if kind == "stiffness":
            rows = [r for r in rows if r["key"] in changed][:8]
        fig, ax = plt.subplots(figsize=(8, 3.6))
        for r in rows:
            pts = [
                (years[i], e["value"], e["interval"]) for i, e in enumerate(r["campaigns"]) if e is not None
            ]
            if not pts:
                continue
            x = [p[0] for p in pts]
            y = [p[1] for p in pts]
            lo = [p[1] - p[2][0] if p[2] else 0.0 for p in pts]
            hi = [p[2][1] - p[1] if p[2] else 0.0 for p in pts]
            ax.errorbar(x, y, yerr=[lo, hi], fmt="o-", capsize=3, label=r["key"].split(" ", 1)[1])
        ax.set_xlabel("year" if all(c["t_unix_s"] is not None for c in camps) else "campaign")
        ax.set_ylabel("gap (mm)" if kind == "void" else "k (kN/mm)")
        ax.set_title(
            ("void gaps" if kind == "void" else "stiffness that changed beyond its interval")
            + " per campaign, 90 % intervals",
            fontsize=9,
        )
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
        _png(fig, out / name)
        plt.close(fig)
        written.append(name)
    return written
