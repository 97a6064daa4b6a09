"""Calibration report: DIR/report.json, DIR/report.md with PNG plots (measured vs model per
bearer cess/6ft, the error per step, the failure map, the stiffness, the plan view of the site)
and DIR/report.html (the same, one self-contained file, analysis/report_html.py). Written
atomically."""

from __future__ import annotations

import io
import math
import textwrap
from pathlib import Path
from typing import Any

import numpy as np

from crossover_twin.io.atomic import atomic_write_bytes, atomic_write_json, atomic_write_text, make_output_dir


def _png(fig: Any, path: Path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    atomic_write_bytes(path, buf.getvalue())


def _num(x: float, scale: float = 1.0, nd: int = 4) -> float | None:
    """A finite float rounded for the report, or None (JSON has no NaN)."""
    x = float(x)
    return round(x * scale, nd) if math.isfinite(x) else None


def comparison(loop: Any, prob: Any) -> list[dict[str, Any]]:
    """Per sensor, the final calibrated model against the measurement: the measured mean and the
    track model [mm], the fitted logger gain [%] (the nuisance parameter of the sensor's scale,
    prior ``prob.gain_sigma``) and the model with it (what the reported error compares), the error
    [%], the uncertainty of the mean [mm] and z of the failure map, whether the side's stiffness
    sits at a bound, the usable passages and the quality flags."""
    m = loop.meas
    pred = np.asarray(loop.evaluation.pred)
    gains = prob.gains(pred)
    with_g = prob.model_values(pred)
    n_use = m.n_usable
    out = []
    for i, r in enumerate(loop.failure.rows):
        err = (with_g[i] - r.measured) / r.measured if r.measured else math.nan
        out.append(
            {
                "sensor": r.sensor_id,
                "line": r.line,
                "bearer": int(r.bearer),
                "side": r.side,
                "lateral_offset_m": m.sensors[i].lateral_offset_m,
                "measured_mm": _num(r.measured, 1e3),
                "model_mm": _num(r.model, 1e3),
                "gain_pct": _num(gains[i], 100.0, 3),
                "model_with_gain_mm": _num(with_g[i], 1e3),
                "error_pct": _num(err, 100.0, 2),
                "sigma_mm": _num(r.sigma, 1e3),
                "z": _num(r.z, 1.0, 2),
                "fails": bool(r.fails),
                "at_bound": "lower" if r.at_lower else ("upper" if r.at_upper else None),
                "n_passages": int(n_use[i]),
                "flags": list(r.flags),
                "valid": bool(r.valid),
            }
        )
    return out


def stiffness_prior_report(loop: Any, prob: Any) -> dict[str, Any]:
    """The stiffness prior of the baseline calibration, per line: ``sigma_ln_k`` (spread of
    ln k), ``length_m`` / ``length_bearers`` (correlation length along the line), ``method``
    (``marginal_likelihood``; ``marginal_likelihood_site`` for a line with too few own sensors,
    which takes the site's values), ``log_evidence`` (the site's linearised log marginal
    likelihood of the deflections), ``n_sensors``, ``at_search_bound``; for the fixed prior
    ``method`` ``fixed`` and its neighbour σ (``neighbour_sigma_ln_k``)."""
    chosen = getattr(getattr(loop, "baseline", None), "prior", None)
    if chosen is not None:
        return dict(chosen.as_dict())
    from crossover_twin.core.calibration.problem import SMOOTH_SIGMA

    lines = sorted({str(k[0]) for k in getattr(prob, "keys", ())})
    return {
        ln: {
            "sigma_ln_k": None,
            "length_m": None,
            "length_bearers": None,
            "method": "fixed",
            "neighbour_sigma_ln_k": SMOOTH_SIGMA,
            "log_evidence": None,
        }
        for ln in lines
    }


def collar_limits_report(limits: list[Any], threshold: float) -> dict[str, Any]:
    """report.json's ``collar_limits``: per collar near the sensors, the stiffness at or below
    which this campaign would name its loss (kN/mm; None: not even a broken collar), from the
    expected score of each loss on the calibrated campaign (core/diagnosis/detectability.py)."""
    from crossover_twin.core.degradation import CONNECTION_PRESETS

    degraded = CONNECTION_PRESETS["degraded"][0]
    return {
        "threshold": round(threshold, 2),
        "degraded_kN_per_mm": round(degraded * 1e-6, 1),
        "collars": [
            {
                "bearer": L.bearer,
                "detected_at_or_below_kN_per_mm": None if L.value is None else round(L.value * 1e-6, 3),
                "degraded_detected": L.value is not None and L.value >= degraded,
                "largest_tried_score": round(L.largest_score, 2),
            }
            for L in limits
        ],
        "method": "expected (noise-free) score of each collar loss on this campaign's sensors, passages "
        "and data sigma, the stiffness refit linearised at the final fit, against the add threshold",
    }


def _bearer_runs(bearers: list[int]) -> str:
    """``[40, 41, 42, 45]`` -> ``"40-42, 45"``."""
    out: list[str] = []
    for b in sorted(bearers):
        if out and out[-1].split("-")[-1] == str(b - 1):
            out[-1] = f"{out[-1].split('-')[0]}-{b}"
        else:
            out.append(str(b))
    return ", ".join(out)


def collar_limits_lines(rep: dict[str, Any] | None) -> list[str]:
    """report.md's section on the collars this campaign cannot name (empty without limits)."""
    if not rep or not rep.get("collars"):
        return []
    rows = rep["collars"]
    none = [r["bearer"] for r in rows if r["detected_at_or_below_kN_per_mm"] is None]
    degraded = [r["bearer"] for r in rows if r["degraded_detected"]]
    out = ["", "## What this campaign cannot name", "",
           f"Collars near the sensors, by the expected score of a loss against the add threshold "
           f"{rep['threshold']:.1f} (a degraded collar is {rep['degraded_kN_per_mm']:g} kN/mm, 10 % of "
           "the rigid one):", ""]
    if degraded:
        out.append(f"* a degraded collar would be named at bearers {_bearer_runs(degraded)};")
    by_value: dict[float, list[int]] = {}
    for r in rows:
        val = r["detected_at_or_below_kN_per_mm"]
        if val is not None and not r["degraded_detected"]:
            by_value.setdefault(float(val), []).append(r["bearer"])
    for val, bs in sorted(by_value.items(), reverse=True):
        what = "broken" if val == 0.0 else f"down to {val:g} kN/mm or broken"
        out.append(f"* a collar would be named only once {what}, at bearers {_bearer_runs(bs)};")
    if none:
        out.append(f"* not even a broken collar would be named at bearers {_bearer_runs(none)}.")
    out += ["", "A collar named nowhere above may still be degraded: more passages on both lines, or "
            "loggers on both bearers of the joint, raise these limits (`crossover-twin detectability`)."]
    return out


def data_sigma_report(prob: Any) -> dict[str, Any] | None:
    """How each sensor's mean is weighed (``CalibrationProblem.sigma``): the relative model-form
    σ in use (``model_form_rel``), the stated bound it may not exceed, how it was chosen
    (``marginal_likelihood`` with the stiffness prior, or ``stated``), whether it sits at the
    least value searched, the loggers' gain prior and the absolute floor; None for a problem
    without these attributes."""
    if not hasattr(prob, "model_rel"):
        return None
    from crossover_twin.core.calibration.problem import ABS_FLOOR, MODEL_REL_MIN

    rel, bound = float(prob.model_rel), float(getattr(prob, "model_rel_max", prob.model_rel))
    chosen = getattr(getattr(prob, "stiffness_prior", None), "model_rel", None) is not None
    return {
        "model_form_rel": round(rel, 5),
        "stated_bound_rel": round(bound, 5),
        "method": "marginal_likelihood" if chosen else "stated",
        "at_least_value": bool(chosen and rel <= MODEL_REL_MIN * 1.001),
        "least_value_rel": MODEL_REL_MIN,
        "gain_sigma_rel": round(float(getattr(prob, "gain_sigma", 0.0)), 5),
        "abs_floor_mm": ABS_FLOOR * 1e3,
        "what": "sigma of a sensor's mean: spread over passages/sqrt(n), model-form x mean, gain x mean, "
        "the absolute floor and any aliased displacement, in quadrature",
    }


def stiffness_report(loop: Any, prob: Any) -> list[dict[str, Any]]:
    """Per calibrated support (``prob.keys``), the fitted trackbed stiffness and its 90 % interval
    [kN/mm per sleeper end] from the Laplace approximation at the final fit
    (``loop.stiffness``, :func:`~crossover_twin.core.diagnosis.intervals.stiffness_intervals`),
    ``sigma_ln_k`` (posterior σ of ln k), ``measured`` (a valid sensor on that bearer side) and
    ``at_bound`` ("lower"/"upper": the fit sits at a stiffness bound, where the Gaussian
    approximation does not hold); empty without intervals."""
    st = getattr(loop, "stiffness", None)
    if st is None:
        return []
    m = loop.meas
    measured = {(s.line, s.bearer, s.side) for i, s in enumerate(m.sensors) if m.valid[i]}
    out = []
    for i, key in enumerate(prob.keys):
        out.append(
            {
                "line": key[0],
                "bearer": int(key[1]),
                "side": key[2],
                "k_kN_per_mm": _num(math.exp(float(st.theta[i])), 1e-6, 3),
                "interval_kN_per_mm": [_num(st.lo[i], 1e-6, 3), _num(st.hi[i], 1e-6, 3)],
                "sigma_ln_k": _num(st.sigma[i], 1.0, 4),
                "measured": key in measured,
                "at_bound": st.at_bound[i],
            }
        )
    return out


def _fmt(x: float) -> str:
    """A parameter value as the report prints it: two significant figures below 1, else one
    decimal (2.1, 0.02, 0)."""
    if x == 0:
        return "0"
    return f"{x:.2g}" if abs(x) < 1 else f"{x:.1f}"


def _param_words(key: str) -> tuple[str, str]:
    """A report parameter key as (name, unit): ``gap_mm`` → ("gap", "mm")."""
    for suffix, unit in (("_kN_per_mm", "kN/mm"), ("_mm", "mm")):
        if key.endswith(suffix):
            return key[: -len(suffix)], unit
    return key, ""


def effect_line(rec: dict[str, Any]) -> str:
    """One added effect as the report and the console say it, e.g. ``void Down 47 6ft, gap
    2.1 mm [1.6, 2.6]; places 47: 0.80, 48: 0.20`` (an end at the parameter's bound is named;
    another line or side of a place is spelt out)."""
    where = " ".join(
        str(v)
        for v in (
            str(rec.get("line") or "").capitalize(),
            ",".join(str(b) for b in rec.get("bearers") or []),
            rec.get("side"),
        )
        if v
    )
    text = f"{rec.get('effect')} {where}".strip()
    params = rec.get("params") or {}
    iv = rec.get("interval") or {}
    info = rec.get("interval_info") or {}
    bits = []
    for key, val in params.items():
        if not isinstance(val, (int, float)) or isinstance(val, bool):
            bits.append(f"{key} {val}")
            continue
        name, unit = _param_words(key)
        s = f"{name} {_fmt(float(val))}" + (f" {unit}" if unit else "")
        if key in iv and iv[key] is not None and None not in iv[key]:
            s += f" [{_fmt(float(iv[key][0]))}, {_fmt(float(iv[key][1]))}]"
            reached = info.get("bound_reached") or []
            if reached:
                s += f" ({' and '.join(reached)} bound reached)"
            best = (info.get("estimate") or {}).get(key)
            if info.get("value_in_interval") is False and isinstance(best, (int, float)):
                drop = float(info.get("j_at_value", math.nan)) - float(info.get("j_min", math.nan))
                s += (
                    f" (outside it: the profile's minimum is at {_fmt(float(best))}, "
                    f"misfit {drop:.1f} lower)"
                )
        bits.append(s)
    if bits:
        text += ", " + ", ".join(bits)
    places = rec.get("places")
    if places:
        words = []
        for p in places:
            label = ",".join(str(b) for b in p.get("bearers") or [])
            if p.get("side") != rec.get("side") and p.get("side"):
                label += f" {p['side']}"
            if p.get("line") != rec.get("line") and p.get("line"):
                label = f"{str(p['line']).capitalize()} {label}"
            words.append(f"{label}: {float(p['weight']):.2f}")
        text += "; places " + ", ".join(words)
    return text


def diagnosis_entry(c: Any) -> dict[str, Any]:
    """A diagnosis candidate as report.json lists it: ``Candidate.as_dict()`` and the mean
    |error| [%] before and after the candidate is added (its local refit)."""
    d = dict(c.as_dict())
    d["error_before_pct"] = _num(c.err_before, 1.0, 3)
    d["error_after_pct"] = _num(c.err_after, 1.0, 3)
    return d


def added_effects(loop: Any) -> list[dict[str, Any]]:
    """Every record of ``effects_added`` over the steps, in the order added."""
    return [e for s in loop.steps for e in s.effects_added]


def aliasing_report(meas: Any) -> dict[str, Any] | None:
    """The sensors whose data alias (``Measurements.aliasing``): each with the estimated folded
    displacement and its mean peak, and what the fit did with them; None when none alias."""
    flagged = np.asarray(getattr(meas, "aliasing", np.zeros(0, dtype=bool)))
    if not flagged.any():
        return None
    y = meas.mean()
    n_al = np.asarray(meas.n_aliasing)
    rows = [
        {
            "sensor": s.sensor_id,
            "folded_mm": _num(float(meas.alias[i]), 1e3),
            "peak_mm": _num(float(y[i]), 1e3),
            "passages_flagged": int(n_al[i]),
            "passages_usable": int(meas.n_usable[i]),
        }
        for i, s in enumerate(meas.sensors)
        if flagged[i]
    ]
    return {
        "n_sensors": len(rows),
        "of": len(meas.sensors),
        "what": "content above half the sample rate folded into the processing band by the loggers' "
        "low-pass (estimated from the passage's power just below half the sample rate, beyond the noise)",
        "action": "down-weighted: the estimated folded displacement is added in quadrature to each "
        "sensor's sigma, so no effect is named to explain it",
        "sensors": rows,
    }


def write_report(
    out: Path, loop: Any, prob: Any, degradation: dict[str, Any], extra: dict[str, Any], site: Any = None
) -> dict[str, Any]:
    """Write report.json, report.md, report.html and the plots to ``out``; ``site`` (the
    SiteLayout that was calibrated) adds the plan view."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    make_output_dir(out)
    steps = [s.as_dict() for s in loop.steps]
    stiffness = stiffness_report(loop, prob)
    st = getattr(loop, "stiffness", None)
    final: dict[str, Any] = {
        "mean_abs_error_pct": steps[-1]["mean_abs_error_pct"],
        "degradation": degradation,
    }
    if st is not None:
        # beside the degradation (which stays a loadable --degradation document): the calibrated
        # supports' stiffness with its interval
        final["stiffness"] = stiffness
        final["stiffness_interval"] = {
            "level": 0.9,
            "method": "Laplace approximation at the final fit: covariance of ln k (J^T W J + M^T M)^-1, "
            "J the data Jacobian, M the stiffness prior's rows; k in exp(ln k +- 1.645 sigma), clipped "
            "at the stiffness bounds; conditional on the added effects' values",
            "wall_s": round(float(st.wall_s), 3),
        }
    report = {
        "steps": steps,
        "diagnosis": [diagnosis_entry(c) for c in loop.diagnosis[:12]],
        "final": final,
        "sensors": comparison(loop, prob),
        "stiffness_prior": stiffness_prior_report(loop, prob),
        **({"data_sigma": ds} if (ds := data_sigma_report(prob)) is not None else {}),
        # the rough-bed against effects comparison (core/diagnosis/hypotheses.py), when made
        **({"hypotheses": dict(loop.hypotheses)} if getattr(loop, "hypotheses", None) else {}),
        # candidates taken back because the shown error rose after adding them (core/diagnosis/loop.py)
        **({"rejected_effects": list(loop.rejected)} if getattr(loop, "rejected", None) else {}),
        **({"aliasing": al} if (al := aliasing_report(loop.meas)) is not None else {}),
        **extra,
    }
    atomic_write_json(out / "report.json", report)
    m = loop.meas
    y = m.mean()
    pred = loop.evaluation.pred
    fig, axes = plt.subplots(2, 1, figsize=(11, 6), sharex=True)
    for ax, side in zip(axes, ("cess", "6ft"), strict=True):
        idx = [i for i, s in enumerate(m.sensors) if s.line == "down" and s.side == side]
        b = [m.sensors[i].bearer for i in idx]
        ax.plot(b, y[idx] * 1e3, "ko", ms=3, label="measured (mean over passages)")
        base = getattr(getattr(loop, "baseline", None), "evaluation", None)
        if base is not None and len(loop.steps) > 1:
            ax.plot(b, base.pred[idx] * 1e3, "b--", lw=0.9, label="model (baseline: stiffness only)")
        ax.plot(b, pred[idx] * 1e3, "r-", label="model (final)")
        ax.set_ylabel(f"{side} deflection (mm)")
        ax.grid(alpha=0.3)
    axes[0].legend()
    axes[1].set_xlabel("Down bearer")
    _png(fig, out / "measured_vs_model.png")
    plt.close(fig)
    # full step names, wrapped (not cut): one tick per step, the figure widens with the steps
    labels = ["\n".join(textwrap.wrap(str(s["name"]), 22)) for s in steps]
    n_lines = max((lab.count("\n") + 1 for lab in labels), default=1)
    fig, ax = plt.subplots(figsize=(max(7.0, 1.9 * len(steps)), 3.2 + 0.17 * n_lines))
    ax.plot(range(len(steps)), [s["mean_abs_error_pct"] for s in steps], "o-")
    ax.set_xticks(range(len(steps)))
    ax.set_xticklabels(labels, fontsize=7)
    ax.set_xlim(-0.5, len(steps) - 0.5)
    ax.set_ylabel("mean |error| (%)")
    ax.grid(alpha=0.3)
    _png(fig, out / "error_per_step.png")
    plt.close(fig)
    base_map = loop.history[0][1] if getattr(loop, "history", None) else loop.failure
    fig, ax = plt.subplots(figsize=(11, 3))
    for side, mk in (("cess", "v"), ("6ft", "^")):
        rows = [r for r in base_map.rows if r.line == "down" and r.side == side and r.valid]
        ax.plot([r.bearer for r in rows], [r.z for r in rows], mk, label=side)
    ax.axhline(3, color="r", lw=0.8)
    ax.axhline(-3, color="r", lw=0.8)
    ax.set_ylabel("residual / uncertainty")
    ax.set_title("failure map of the baseline (stiffness-only) calibration", fontsize=9)
    ax.set_xlabel("Down bearer")
    ax.legend()
    _png(fig, out / "failure_map.png")
    plt.close(fig)
    chains = sorted({(e["line"], e["side"]) for e in stiffness}, key=lambda c: (c[0] != "down", c[1]))
    if chains:
        # the calibrated stiffness per support with its 90 % interval as error bars: filled where
        # a sensor is, hollow on the unmeasured neighbours
        fig, axes = plt.subplots(len(chains), 1, figsize=(11, 2.3 * len(chains) + 0.6), squeeze=False)
        for ax, (ln, side) in zip(axes[:, 0], chains, strict=True):
            rows = [e for e in stiffness if e["line"] == ln and e["side"] == side]
            for meas_on, mk, face in ((True, "o", None), (False, "o", "none")):
                sel = [e for e in rows if e["measured"] == meas_on]
                if not sel:
                    continue
                b = [e["bearer"] for e in sel]
                k = np.array([e["k_kN_per_mm"] for e in sel], dtype=float)
                lo = np.array([e["interval_kN_per_mm"][0] for e in sel], dtype=float)
                hi = np.array([e["interval_kN_per_mm"][1] for e in sel], dtype=float)
                ax.errorbar(
                    b,
                    k,
                    yerr=[k - lo, hi - k],
                    fmt=mk,
                    ms=4,
                    mfc=face,
                    capsize=2,
                    color="C0" if meas_on else "C1",
                    label="with a sensor" if meas_on else "no sensor",
                )
            ax.set_yscale("log")
            ax.set_ylabel(f"{ln} {side}\nk (kN/mm)")
            ax.grid(alpha=0.3, which="both")
        axes[0, 0].legend(fontsize=8)
        axes[0, 0].set_title(
            "calibrated trackbed stiffness per sleeper end, 90 % interval (Laplace)", fontsize=9
        )
        axes[-1, 0].set_xlabel("bearer")
        _png(fig, out / "stiffness.png")
        plt.close(fig)
    lines = [
        "# Calibration report",
        "",
        "| step | mean abs error % | rms mm | full solves | low-rank solves | wall s |",
        "|---|---|---|---|---|---|",
    ]
    for s in steps:
        lines.append(
            f"| {s['name']} | {s['mean_abs_error_pct']:.2f} | {s['rms_error_mm']:.4f} | {s['n_full_solves']} "
            f"| {s['n_lowrank_solves']} | {s['wall_s']:.1f} |"
        )
    ds_rep = data_sigma_report(prob)
    if ds_rep is not None:
        how = ("chosen by the marginal likelihood with the stiffness prior"
               + (", at the least value searched" if ds_rep["at_least_value"] else "")
               if ds_rep["method"] == "marginal_likelihood" else "as stated")
        lines += [
            "",
            f"Model-form uncertainty of a deflection: {100 * ds_rep['model_form_rel']:.2f} % ({how}; "
            f"at most {100 * ds_rep['stated_bound_rel']:.1f} %), with the loggers' gain prior "
            f"{100 * ds_rep['gain_sigma_rel']:.1f} % and the spread over passages.",
        ]
    trains = extra.get("trains")
    if trains:
        lines += ["", "## Trains", "", "| passage | train | how | match rms m | measured axles "
                  "| axles resolved m apart | loads |", "|---|---|---|---|---|---|---|"]
        for t in trains.get("passages", []):
            res = t.get("axle_resolution_m")
            res_cell = "" if res is None else f"≥ {res}"
            lines.append(
                f"| {t['passage']} | {t['train']} | {t['how']} | {t.get('match_rms_m', '')} "
                f"| {t.get('measured_axles', '')} | {res_cell} | {t.get('loads', '')} |"
            )
        lines += ["", str(trains.get("how", ""))]
    recs = added_effects(loop)
    if recs:
        lines += [
            "",
            "## Effects added",
            "",
            "Each parameter with its 90 % profile-likelihood interval (where the penalised misfit rises "
            "by 2.71 with the local stiffnesses refitted), and the places of the same effect that "
            "explain the data almost as well, with their weights (exp(score/2), normalised).",
            "",
        ]
        for rec in recs:
            ev = rec.get("evidence")
            p = ev.get("p_value") if isinstance(ev, dict) else None
            lines.append(f"* {effect_line(rec)}" + (f" (p = {p:.3g})" if isinstance(p, (int, float)) else ""))
    al_rep = aliasing_report(loop.meas)
    if al_rep is not None:
        worst = sorted(al_rep["sensors"], key=lambda r: -(r["folded_mm"] or 0.0))[:5]
        lines += [
            "",
            "## Sensors whose data alias",
            "",
            f"{al_rep['n_sensors']} of {al_rep['of']} sensors: {al_rep['what']}; {al_rep['action']}. "
            "Largest: "
            + ", ".join(f"{r['sensor']} {r['folded_mm']:.3f} mm on {r['peak_mm']:.3f} mm" for r in worst)
            + ". A logger with a steeper anti-alias filter or a higher sample rate avoids it.",
        ]
    lines += collar_limits_lines(extra.get("collar_limits"))
    taken_back = list(getattr(loop, "rejected", None) or [])
    if taken_back:
        lines += ["", "## Candidates taken back", ""]
    for rej in taken_back:
        where = " ".join(str(x) for x in (rej.get("line"), rej.get("bearers"), rej.get("side")) if x)
        lines.append(
            f"* {rej['effect']} {where}: score {rej['score']:.1f}, but the mean |error| rose "
            f"{rej['error_before_pct']:.2f} -> {rej['error_after_pct']:.2f} %: {rej['why']}"
        )
    lines += [
        "",
        "![error per step](error_per_step.png)",
        "",
        "![measured vs model](measured_vs_model.png)",
        "",
        "## Failure map",
        "",
        "![failure map](failure_map.png)",
        "",
        "Baseline (stiffness only):",
        "",
        "```",
        base_map.table(),
        "```",
        "",
        "After the last step:",
        "",
        "```",
        loop.failure.table(),
        "```",
        "",
        "## Diagnosis (best first)",
        "",
    ]
    lines += [f"{i + 1}. ({c.score:.1f}) {c.evidence}" for i, c in enumerate(loop.diagnosis[:10])]
    if stiffness:
        lines += ["", "## Trackbed stiffness", "", "![stiffness](stiffness.png)", ""]
        for ln, side in chains:
            rows = [e for e in stiffness if e["line"] == ln and e["side"] == side]
            rel = {
                on: [
                    e["interval_kN_per_mm"][1] / e["interval_kN_per_mm"][0]
                    for e in rows
                    if e["measured"] == on and e["at_bound"] is None and e["interval_kN_per_mm"][0]
                ]
                for on in (True, False)
            }
            words = ", ".join(
                f"{'with a sensor' if on else 'without'} x{float(np.median(v)):.2f} ({len(v)})"
                for on, v in rel.items()
                if v
            )
            bound = sum(1 for e in rows if e["at_bound"] is not None)
            lines.append(
                f"* {ln} {side}: "
                + (f"median ratio of the 90 % interval's ends {words}" if words else "")
                + ("; " if words and bound else "")
                + (
                    f"{bound} supports fitted at a stiffness bound (their interval is not counted: "
                    "the Laplace approximation does not hold there)"
                    if bound
                    else ""
                )
            )
    if site is not None:
        from crossover_twin.analysis.plan_view import plan_view

        fig = plan_view(site, report)
        _png(fig, out / "plan_view.png")
        plt.close(fig)
        lines[2:2] = ["![plan view](plan_view.png)", ""]
    atomic_write_text(out / "report.md", "\n".join(lines) + "\n")
    from crossover_twin.analysis.report_html import pngs_of, report_html

    names = ["plan_view.png", "error_per_step.png", "measured_vs_model.png", "stiffness.png"]
    names.append("failure_map.png")
    page = report_html(report, pngs_of(out, names), failure_tables=(base_map.table(), loop.failure.table()))
    atomic_write_text(out / "report.html", page)
    return report
