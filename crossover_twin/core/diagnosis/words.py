"""The sentences a candidate carries into the report: what the data say about it."""

from __future__ import annotations

import numpy as np

from crossover_twin.core.calibration.failure import FailureMap
from crossover_twin.core.diagnosis.candidates import Candidate


def evidence_words(c: Candidate, fmap: FailureMap, n: int) -> str:
    """The evidence sentence of a candidate: its error change and score, what the baseline's
    stiffness map made of a block effect's zone, and per sensor at the place the bound, the
    heavy/light axle ratio against its side's median, the 6ft/cess asymmetry and the flags."""
    rows = [r for r in fmap.rows if r.bearer in c.place.bearers and (c.place.line in (None, r.line))]
    parts = [
        f"{c.effect.describe(c.place, c.values)}: mean |error| {c.err_before:.1f}% -> {c.err_after:.1f}%, "
        f"score {c.score:.1f} (penalised misfit drop) for {c.effect.n_params} parameter(s) over {n} sensors"
    ]
    if len(c.place.bearers) > 1 and c.place.line is not None and fmap.stiffness:
        # a block effect: what the baseline's stiffness map made of the zone (a ramp for a step)
        km = fmap.stiffness_of(c.place.line)
        inside = [k for (b, _s), k in km.items() if b in c.place.bearers]
        lo_b, hi_b = min(c.place.bearers), max(c.place.bearers)
        outside = [
            k
            for (b, _s), k in km.items()
            if b not in c.place.bearers and min(abs(b - lo_b), abs(b - hi_b)) <= 4
        ]
        if inside and outside:
            parts.append(
                f"calibrated {c.place.line} bed {min(inside) / 1e6:.0f}-{max(inside) / 1e6:.0f} kN/mm over "
                f"{lo_b}-{hi_b} against {float(np.median(outside)) / 1e6:.0f} kN/mm around it: the stiffness "
                "map's smooth ramp for what the effect describes as a step"
            )
    hl_bias: dict[tuple[str, str], float] = {}
    for key in {(r.line, r.side) for r in fmap.rows}:
        q = [
            r.heavy_light_meas / r.heavy_light_model
            for r in fmap.rows
            if (r.line, r.side) == key
            and r.valid
            and np.isfinite(r.heavy_light_meas)
            and np.isfinite(r.heavy_light_model)
            and r.heavy_light_model > 0
        ]
        if len(q) >= 3:
            hl_bias[key] = float(np.median(q))
    for r in rows:
        if c.place.side not in (None, r.side):
            continue
        bits = []
        if r.at_lower:
            bits.append("stiffness at the 5 kN/mm bound")
        if np.isfinite(r.heavy_light_meas) and np.isfinite(r.heavy_light_model) and r.heavy_light_model > 0:
            # against the line and side's own median measured/model ratio: the detector's per-axle
            # peaks are biased against the model's by ~0.2-0.3 on a sound site, a
            # bias common to the sensors of a side that says nothing about a gap
            d = r.heavy_light_meas / r.heavy_light_model / hl_bias.get((r.line, r.side), 1.0) - 1.0
            if abs(d) > 0.08:
                bits.append(
                    f"heavy/light axle ratio {r.heavy_light_meas:.2f} measured vs {r.heavy_light_model:.2f}"
                    f" model, {d * 100:+.0f} % against the {r.line} {r.side} sensors' median"
                    f" ({'non-proportional to load: a gap closes first' if d < 0 else 'stiffening'})"
                )
        if np.isfinite(r.asym_meas) and np.isfinite(r.asym_model) and abs(r.asym_meas - r.asym_model) > 0.15:
            bits.append(f"6ft/cess {r.asym_meas:.2f} measured vs {r.asym_model:.2f} model")
        if r.flags:
            bits.append("flags " + ",".join(r.flags))
        if bits:
            parts.append(f"{r.sensor_id}: " + "; ".join(bits))
    return ". ".join(parts)


def matched_words(c: Candidate, n: int) -> str:
    """What the cross-line matched readings said about one re-scored candidate."""
    m = c.matched
    assert m is not None
    peak = (
        f"peaks alone score {m.peak_score:.1f}"
        if np.isfinite(m.peak_score)
        else "no place from the peaks (proposed by the readings)"
    )
    return (
        f"cross-line matched readings (the other line's trains, below the detector floor): "
        f"chi2 of the {m.n_near} near the place {m.chi2_ref:.1f} -> {m.chi2_fit:.1f} "
        f"({m.chi2_ref - m.chi2_fit:+.1f}); {peak}, with the readings {c.score:.1f} "
        f"(penalty over {n} + {m.n_readings} data)"
    )


def decided_words(lead: Candidate, peak_lead: tuple[Candidate, float] | None, decide_at: float) -> str:
    """What the cross-line matched readings did to the leading candidate."""
    m = lead.matched
    assert m is not None
    if peak_lead is None:
        before = "the peaks alone gave no candidate"
    elif peak_lead[0] is not lead:
        before = (
            f"the peaks' leader was {peak_lead[0].effect.describe(peak_lead[0].place, peak_lead[0].values)}"
            f" ({peak_lead[1]:.1f})"
        )
    else:
        before = f"{m.peak_score:.1f} from the peaks alone"
    if lead.score <= decide_at:
        return f"the cross-line readings lead here but not above {decide_at:g} ({lead.score:.1f}; {before})"
    if peak_lead is None or peak_lead[0] is not lead or not m.peak_score > decide_at:
        return f"the cross-line readings decided it: {before}"
    return f"the cross-line readings agree with the peaks ({before})"


def passage_words(c: Candidate) -> str:
    """What the passage-consistency term said about one re-scored candidate."""
    ps = c.passages
    assert ps is not None
    d = ps.chi2_ref - ps.chi2_fit
    return (
        f"consistent over {ps.n_passages} passages: chi2 of the {ps.n_terms} per-passage deviations "
        f"(one load factor per passage, sigma {ps.sigma * 1e3:.3f} mm) {ps.chi2_ref:.1f} -> "
        f"{ps.chi2_fit:.1f} ({d:+.1f}; most at {ps.sensor}, {ps.sensor_drop:+.1f}); score "
        f"{ps.before:.1f} without, {c.score:.1f} with it"
    )
