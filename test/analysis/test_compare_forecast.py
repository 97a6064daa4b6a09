"""compare and forecast on campaigns of one site: what changed beyond the intervals, a twin log
as a history, and the forecast of a history made by the settlement law."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from crossover_twin.analysis.compare import campaign_of_report, changes, check_one_site, order
from crossover_twin.cli.main import main
from crossover_twin.core.forecast import F_REF_N, ballast_force_under_axle
from crossover_twin.core.track.assembly import build_track
from crossover_twin.errors import ConfigError
from crossover_twin.io.site import load_site
from crossover_twin.io.site_check import site_fingerprint

YEAR_S = 365.25 * 86400.0
T2019 = 1559383200.0  # 2019-06-01T10:00Z


def _report(
    t: float,
    gaps: dict[int, tuple[float, float, float]],
    k47: tuple[float, float, float],
    collar: tuple[float, float, float] | None = None,
) -> dict[str, Any]:
    stiffness = [
        {
            "line": "down",
            "bearer": b,
            "side": s,
            "k_kN_per_mm": 40.0,
            "interval_kN_per_mm": [34.0, 47.0],
            "measured": True,
            "at_bound": None,
        }
        for b in range(44, 51)
        for s in ("cess", "6ft")
        if (b, s) != (47, "cess")
    ]
    stiffness.append(
        {
            "line": "down",
            "bearer": 47,
            "side": "cess",
            "k_kN_per_mm": k47[0],
            "interval_kN_per_mm": [k47[1], k47[2]],
            "measured": True,
            "at_bound": None,
        }
    )
    effects = [
        {
            "effect": "void",
            "line": "down",
            "bearers": [b],
            "side": "6ft",
            "params": {"gap_mm": g},
            "interval": {"gap_mm": [lo, hi]},
        }
        for b, (g, lo, hi) in gaps.items()
    ]
    if collar is not None:
        effects.append(
            {
                "effect": "connection",
                "line": "down",
                "bearers": [47],
                "side": None,
                "params": {"stiffness_fraction": collar[0]},
                "interval": {"stiffness_fraction": [collar[1], collar[2]]},
            }
        )
    return {
        "steps": [
            {"name": "baseline", "effects_added": [], "mean_abs_error_pct": 3.0, "rms_error_mm": 0.05},
            {"name": "+", "effects_added": effects, "mean_abs_error_pct": 1.0, "rms_error_mm": 0.02},
        ],
        "final": {
            "stiffness": stiffness,
            "degradation": {
                "voids": [
                    {"line": "down", "bearer": b, "side": "6ft", "gap_mm": g[0]} for b, g in gaps.items()
                ],
                "connections": [],
                "trackbed": [],
                "usp": [],
                "welds": [],
            },
        },
        "campaign": {
            "t0_unix_s": t,
            "site": "default",
            "site_fingerprint": site_fingerprint(load_site("default")),
        },
    }


def _write(d: Path, rep: dict[str, Any]) -> Path:
    d.mkdir(parents=True)
    (d / "report.json").write_text(json.dumps(rep))
    return d


def test_changes_beyond_the_intervals() -> None:
    a = campaign_of_report(
        _report(T2019, {45: (2.0, 1.6, 2.4), 48: (2.0, 1.5, 2.5)}, (40.0, 35.0, 45.0)), "2019", "a"
    )
    b = campaign_of_report(
        _report(
            T2019 + 4 * YEAR_S,
            {45: (3.2, 2.9, 3.5), 47: (1.5, 1.0, 2.0), 48: (2.3, 1.9, 2.7)},
            (20.0, 17.0, 23.0),
            collar=(0.0, 0.0, 0.05),
        ),
        "2023",
        "b",
    )
    found = {c.key: c.words for c in changes(order([b, a]))}
    assert found == {
        "void down 45 6ft": "void grown",  # [1.6, 2.4] -> [2.9, 3.5]
        "void down 47 6ft": "new void",  # calibrated without a void in 2019, [1.0, 2.0] in 2023
        "stiffness down 47 cess": "stiffness lost",
        "collar 47": "collar degrading",  # as built (1) -> [0, 0.05]
    }  # void 48 grew within its intervals, the other supports did not move: not named


def test_campaigns_of_two_sites_are_refused() -> None:
    a = campaign_of_report(_report(T2019, {}, (40.0, 35.0, 45.0)), "a", "a")
    b = campaign_of_report(_report(T2019, {}, (40.0, 35.0, 45.0)), "b", "b")
    b.site_fingerprint = site_fingerprint(load_site("plain"))
    with pytest.raises(ConfigError, match="different sites"):
        check_one_site([a, b])


def test_compare_cli_with_a_twin_log_as_history(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from crossover_twin.analysis.runlog import write_run_log

    r1 = _report(T2019, {45: (2.0, 1.6, 2.4)}, (40.0, 35.0, 45.0))
    r2 = _report(T2019 + 4 * YEAR_S, {45: (3.2, 2.9, 3.5)}, (40.0, 35.0, 45.0))
    d1, d2 = _write(tmp_path / "c2019", r1), _write(tmp_path / "c2023", r2)
    assert main(["compare", str(d1), str(d2), "--out", str(tmp_path / "cmp")]) == 0
    doc = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    assert [c["label"] for c in doc["campaigns"]] == ["c2019", "c2023"]
    assert [(x["key"], x["what"]) for x in doc["changes"]] == [("void down 45 6ft", "void grown")]
    assert (tmp_path / "cmp" / "compare_voids.png").is_file() and "void grown" in capsys.readouterr().out
    # the live twin's MCAP log: each DegradationState revision is a campaign
    log = write_run_log(r2, tmp_path / "twin_log", t0_ns=int((T2019 + 5 * YEAR_S) * 1e9))
    assert main(["compare", str(d1), str(log), "--out", str(tmp_path / "cmp2")]) == 0
    doc = json.loads((tmp_path / "cmp2" / "compare.json").read_text())
    assert [c["label"] for c in doc["campaigns"]] == ["c2019", "twin_log r1"]  # the final state's revision
    gaps = [r for r in doc["estimates"] if r["key"] == "void down 45 6ft"][0]["campaigns"]
    assert gaps[0]["value"] == 2.0 and gaps[-1]["value"] == pytest.approx(3.2)
    # one campaign is not a comparison
    assert main(["compare", str(d1), "--out", str(tmp_path / "cmp3")]) == 2


def test_forecast_cli_on_a_history_made_by_the_law(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    beta, m, per_year = 8e-10, 1.0, 6.6e5
    site = load_site("default")
    places = [("down", 45, "6ft"), ("down", 47, "6ft")]
    f = ballast_force_under_axle(build_track(site), places)
    g0 = {45: 2.0, 47: 2.4}
    dirs = []
    for j, years in enumerate((0.0, 2.0, 4.0)):
        gaps = {}
        for (_, b, _), fi in zip(places, f, strict=True):
            g = g0[b] + beta * (fi / F_REF_N) ** m * years * per_year * 1e3
            gaps[b] = (g, g - 0.1645, g + 0.1645)  # sigma 0.1 mm
        dirs.append(_write(tmp_path / f"c{j}", _report(T2019 + years * YEAR_S, gaps, (40.0, 35.0, 45.0))))
    out = tmp_path / "fc"
    argv = [
        "forecast",
        *map(str, dirs),
        "--site",
        "default",
        "--threshold-mm",
        "4",
        "--m",
        "1",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    doc = json.loads((out / "forecast.json").read_text())
    assert doc["beta_ref_m_per_axle"] == pytest.approx(beta, rel=1e-3) and not doc["m_fitted"]
    for v, (_, b, _), fi in zip(doc["voids"], places, f, strict=True):
        n_star = (4e-3 - g0[b] * 1e-3) / (beta * (fi / F_REF_N) ** m)
        year = 1970 + (T2019 + n_star / per_year * YEAR_S) / YEAR_S
        assert v["passes_threshold_year"] == pytest.approx(year, abs=0.02)
        lo, hi = v["interval_year"]
        assert lo < year < hi and math.isfinite(hi)
        assert v["ballast_force_kN"] == pytest.approx(fi / 1e3, abs=0.01)
    assert (out / "forecast.png").is_file() and "passes 4 mm" in capsys.readouterr().out
    # a bad threshold is one line
    assert main([*argv[:-4], "--threshold-mm", "-1", "--out", str(tmp_path / "x")]) == 2
    assert np.isfinite(doc["chi2"])
