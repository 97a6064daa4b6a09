"""End to end through the CLI on a cropped site: ``campaign`` writes a site bag from a hidden
truth, ``calibrate --auto`` reads it and writes report.json (its documented keys), report.md and
the PNG plots; ``--add`` adds a named effect."""

from __future__ import annotations

import json
import re
import warnings
from pathlib import Path
from typing import Any

import pytest

from crossover_twin.cli.main import main
from crossover_twin.core.degradation import DegradationState, Void
from crossover_twin.io.degradation import save_degradation

CROP = "40:54"


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("camp")
    truth = d / "truth.yaml"
    save_degradation(truth, DegradationState(voids=(Void("down", 47, "6ft", 2.5e-3),)))
    out = d / "bag"
    rc = main(
        [
            "campaign",
            "--site",
            "default",
            "--bearers",
            CROP,
            "--degradation",
            str(truth),
            "--passages",
            "3",
            "--seed",
            "5",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    return out


def _calibrate(bag: Path, rep: Path, *options: str) -> dict[str, Any]:
    """``calibrate BAG`` on the crop with ``options``; the report.json it wrote."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        rc = main(
            ["calibrate", str(bag), "--site", "default", "--bearers", CROP, *options, "--report", str(rep)]
        )
    assert rc == 0
    out: dict[str, Any] = json.loads((rep / "report.json").read_text())
    return out


def test_campaign_then_calibrate_auto_writes_the_report(bag: Path, tmp_path: Path) -> None:
    rep = tmp_path / "rep"
    doc = _calibrate(bag, rep, "--auto")
    assert {"steps", "diagnosis", "final"} <= set(doc)
    for s in doc["steps"]:
        assert {
            "name",
            "effects_added",
            "mean_abs_error_pct",
            "rms_error_mm",
            "n_full_solves",
            "wall_s",
        } <= set(s)
        for e in s["effects_added"]:
            assert set(e) >= {"effect", "line", "bearers", "side", "params"}
    for d in doc["diagnosis"]:
        assert set(d) >= {"effect", "line", "bearers", "side", "score", "evidence"}
        assert isinstance(d["evidence"], str) and d["evidence"]
    assert set(doc["final"]) >= {"mean_abs_error_pct", "degradation"}
    assert "trackbed" in doc["final"]["degradation"]
    assert doc["steps"][0]["n_full_solves"] >= 1
    assert (rep / "report.md").is_file()
    assert len(list(rep.glob("*.png"))) >= 3
    # report.html beside it: self-contained, with the plan view; the campaign it came from
    page = (rep / "report.html").read_text()
    # no link out of the page (the embedded images' base64 may spell "http" by chance)
    outside = re.sub(r"data:image/png;base64,[A-Za-z0-9+/=]+", "", page)
    assert "Plan view" in page and page.count("data:image/png;base64,") >= 4 and "http" not in outside
    assert (rep / "plan_view.png").is_file() and doc["campaign"]["bag"] == str(bag)
    assert doc["campaign"]["site_fingerprint"]["name"] == "default"
    # the data (a quasi-static truth) choose no dynamic correction; the collars the campaign
    # could not name are listed
    dyn = doc["dynamic_correction"]
    assert dyn["mode"] == "auto" and dyn["checked"] and not dyn["applied"]
    assert dyn["misfit_quasi_static"] < dyn["misfit_dynamic"] + dyn["min_gain"]
    collars = doc["collar_limits"]["collars"]
    assert collars and all(isinstance(c["degraded_detected"], bool) for c in collars)
    assert "## What this campaign cannot name" in (rep / "report.md").read_text()
    # the per-sensor comparison: the final error is the mean of its valid sensors' |error|, and
    # each error is the model with its fitted logger gain against the measured mean
    rows = [r for r in doc["sensors"] if r["valid"]]
    assert rows and all(r["line"] in ("down", "up") and r["side"] in ("cess", "6ft") for r in rows)
    mean_abs = sum(abs(r["error_pct"]) for r in rows) / len(rows)
    assert mean_abs == pytest.approx(doc["final"]["mean_abs_error_pct"], abs=0.01)
    for r in rows:
        assert r["model_with_gain_mm"] == pytest.approx(r["model_mm"] * (1 + r["gain_pct"] / 100), abs=2e-4)
        assert abs(r["gain_pct"]) < 5.0  # a 1 % prior: a few per cent at most
    # the hidden void is the top diagnosis (3 passages: below min_score, so nothing is added).
    # Its rival is a weld dip at the same rail seat: a speed-independent load factor would add
    # deflection at one 6ft end as the void does and tie with it; the weld dip's field depends on
    # each passage's speed, which the void's signature does not, and keeps it behind.
    top = doc["diagnosis"][0]
    assert (top["effect"], top["line"], top["bearers"], top["side"]) == ("void", "down", [47], "6ft")
    for d in doc["diagnosis"]:
        if d["effect"] == "weld_dip" and d["bearers"] == [47] and d["side"] == "6ft":
            assert d["score"] < top["score"]
    # the leading candidate was re-scored by its passage-to-passage consistency
    assert "passage_consistency" in top and top["passage_consistency"]["n_passages"] == 3


def test_calibrate_add_names_the_effect_in_the_steps(bag: Path, tmp_path: Path) -> None:
    doc = _calibrate(bag, tmp_path / "rep2", "--add", "void:down:47:6ft:2.5")
    assert len(doc["steps"]) == 2
    added = doc["steps"][1]["effects_added"][0]
    assert added["effect"] == "void" and added["bearers"] == [47] and added["side"] == "6ft"
    assert added["params"] == {"gap_mm": 2.5}
    assert doc["steps"][1]["mean_abs_error_pct"] < doc["steps"][0]["mean_abs_error_pct"]
    assert any(v["bearer"] == 47 for v in doc["final"]["degradation"]["voids"])


def test_bad_crop_is_one_line_config_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["campaign", "--site", "default", "--bearers", "40:x", "--out", str(tmp_path / "b")])
    assert rc != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--bearers" in err[0]


def test_cli_entry_point_defaults_blas_to_one_thread_and_keeps_a_user_setting() -> None:
    # one BLAS thread, set before numpy is imported; a user's own value wins
    import os
    import subprocess
    import sys

    code = (
        "import sys, os, crossover_twin.cli.main; "
        "print(os.environ['OPENBLAS_NUM_THREADS'], os.environ['OMP_NUM_THREADS'], 'numpy' in sys.modules)"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["1", "1", "False"]
    env["OPENBLAS_NUM_THREADS"] = "2"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split()[0] == "2"


def test_calibrate_no_passages_skips_the_passage_rescoring(bag: Path, tmp_path: Path) -> None:
    doc = _calibrate(bag, tmp_path / "rep3", "--auto", "--no-passages")
    assert not any("passage_consistency" in d for d in doc["diagnosis"])
    top = doc["diagnosis"][0]
    assert (top["effect"], top["bearers"], top["side"]) == ("void", [47], "6ft")
