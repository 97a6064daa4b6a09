"""report.html and its plan view: one self-contained page, sortable tables, the crossover drawn
to scale from the site geometry with every bearer, the collars, the sensors and the effects."""

from __future__ import annotations

import base64
import re

import matplotlib

matplotlib.use("Agg")

from crossover_twin.analysis.plan_view import effect_label, plan_view  # noqa: E402
from crossover_twin.analysis.report_html import report_html  # noqa: E402
from crossover_twin.core.scenario import crop_layout  # noqa: E402
from crossover_twin.io.site import load_site  # noqa: E402


def _report() -> dict:
    sensors = [
        {
            "sensor": f"D{b:03d}_{s}",
            "line": "down",
            "bearer": b,
            "side": s,
            "lateral_offset_m": y,
            "measured_mm": 1.0,
            "model_with_gain_mm": 1.1,
            "error_pct": 10.0 if b == 47 else -1.0,
            "fails": b == 47,
            "flags": [],
        }
        for b in range(42, 53)
        for s, y in (("cess", -1.15), ("6ft", 1.15))
    ]
    void = {
        "effect": "void",
        "line": "down",
        "bearers": [47],
        "side": "6ft",
        "params": {"gap_mm": 2.1},
        "interval": {"gap_mm": [1.6, 2.6]},
        "places": [{"line": "down", "bearers": [48], "side": "6ft", "weight": 0.2}],
        "evidence": {"score": 40.0},
    }
    collar = {
        "effect": "connection",
        "line": "down",
        "bearers": [50],
        "side": None,
        "params": {"stiffness_fraction": 0.01},
        "interval": {"stiffness_fraction": [0.0, 0.05]},
    }
    return {
        "steps": [
            {
                "name": "baseline",
                "effects_added": [],
                "mean_abs_error_pct": 3.0,
                "rms_error_mm": 0.05,
                "n_full_solves": 10,
                "n_lowrank_solves": 0,
                "wall_s": 1.0,
            },
            {
                "name": "+ void",
                "effects_added": [void, collar],
                "mean_abs_error_pct": 1.0,
                "rms_error_mm": 0.02,
                "n_full_solves": 4,
                "n_lowrank_solves": 9,
                "wall_s": 1.0,
            },
        ],
        "sensors": sensors,
        "final": {
            "stiffness": [
                {
                    "line": "down",
                    "bearer": b,
                    "side": s,
                    "k_kN_per_mm": 30.0 + b,
                    "interval_kN_per_mm": [20.0, 50.0],
                    "measured": True,
                    "at_bound": None,
                }
                for b in range(42, 53)
                for s in ("cess", "6ft")
            ]
        },
        "diagnosis": [
            {
                "effect": "void",
                "line": "down",
                "bearers": [47],
                "side": "6ft",
                "score": 40.0,
                "error_before_pct": 3.0,
                "error_after_pct": 1.2,
                "evidence": "long words " * 50,
            }
        ],
        "n_passages": 4,
    }


def test_plan_view_is_to_scale_and_draws_the_site() -> None:
    site = crop_layout(load_site("default"), 40.0, 58.0)
    fig = plan_view(site, _report())
    axes = fig.axes
    plans = [ax for ax in axes if ax.get_xlabel().startswith("chainage")]
    assert len(plans) == 4
    for ax in plans:
        assert ax.get_aspect() == 1.0  # one metre the same on both axes
    lo, hi = plans[1].get_xlim()
    n_bearers = sum(1 for b in site.bearers if lo <= b.x <= hi)
    # every bearer drawn as a vertical segment from end to end in the error panel
    vertical = [
        ln for ln in plans[1].lines if len(ln.get_xdata()) == 2 and ln.get_xdata()[0] == ln.get_xdata()[1]
    ]
    assert len(vertical) == n_bearers
    ends = {
        (
            round(float(ln.get_xdata()[0]), 4),
            round(float(min(ln.get_ydata())), 3),
            round(float(max(ln.get_ydata())), 3),
        )
        for ln in vertical
    }
    assert all(
        (round(b.x, 4), round(b.y_min, 3), round(b.y_max, 3)) in ends for b in site.bearers if lo <= b.x <= hi
    )
    labels = [t.get_text() for t in plans[3].get_legend().get_texts()]
    assert "void Down 47 6ft: gap 2.1 mm [1.6, 2.6]" in labels and "collar" in labels
    assert any(lab.startswith("connection Down 50") for lab in labels)


def test_report_html_is_self_contained_and_sortable() -> None:
    png = b"\x89PNG\r\n\x1a\n" + b"0" * 20
    page = report_html(_report(), {"plan_view.png": png, "measured_vs_model.png": png})
    assert page.startswith("<!DOCTYPE html>") and page.rstrip().endswith("</html>")
    srcs = re.findall(r'src="([^"]+)"', page)
    assert len(srcs) == 2 and all(s.startswith("data:image/png;base64,") for s in srcs)
    assert base64.b64decode(srcs[0].split(",", 1)[1]) == png
    assert "http" not in page and "<link" not in page  # nothing fetched from elsewhere
    assert page.count('class="sortable"') >= 4 and "addEventListener('click'" in page
    assert page.index("Plan view") < page.index("Measured vs model")
    assert "long words" in page  # the long evidence is in the report
    assert (
        effect_label(_report()["steps"][1]["effects_added"][0]) == "void Down 47 6ft: gap 2.1 mm [1.6, 2.6]"
    )
