"""Calibration report: DIR/report.json and DIR/report.md with PNG plots (measured vs model per
bearer cess/6ft, the error per step, the failure map). Written atomically."""

from __future__ import annotations

import io
import math
import textwrap
from pathlib import Path
from typing import Any

import numpy as np

from crossover_twin.io.atomic import atomic_write_bytes, atomic_write_json, atomic_write_text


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


def write_report(
    out: Path, loop: Any, prob: Any, degradation: dict[str, Any], extra: dict[str, Any]
) -> dict[str, Any]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    steps = [s.as_dict() for s in loop.steps]
    report = {
        "steps": steps,
        "diagnosis": [c.as_dict() for c in loop.diagnosis[:12]],
        "final": {"mean_abs_error_pct": steps[-1]["mean_abs_error_pct"], "degradation": degradation},
        "sensors": comparison(loop, prob),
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
    atomic_write_text(out / "report.md", "\n".join(lines) + "\n")
    return report
