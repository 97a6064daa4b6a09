"""core/diagnosis/detectability.py and the ``detectability`` command.

The expected score is checked on a toy linear-Gaussian problem whose answer is known; the
limits on a crop must fall with more passages; the command writes its JSON and plot, and
refuses a sensors file of another site with one line."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from crossover_twin.core.calibration.forward import intercity_train
from crossover_twin.core.diagnosis.detectability import (
    Plan,
    campaign_collar_limits,
    detectability,
    expected_score,
    planning_problem,
)
from crossover_twin.core.diagnosis.evidence import EvidenceSettings
from crossover_twin.core.diagnosis.hidden import crop_for
from crossover_twin.core.scenario import default_sensor_places, sensors_for
from crossover_twin.core.track.assembly import build_track
from crossover_twin.errors import ConfigError
from crossover_twin.io.site import load_site


def test_expected_score_is_what_the_stiffness_cannot_absorb() -> None:
    rng = np.random.default_rng(4)
    n, k = 30, 4
    J = rng.normal(size=(n, k))
    w = np.full(n, 2.0)  # 1/sigma
    v = np.ones(n, dtype=bool)
    Jw = J * w[:, None]
    M = np.zeros((k, k))  # no prior: the fit absorbs the whole span of J
    chol = np.linalg.cholesky(Jw.T @ Jw + M.T @ M + 1e-12 * np.eye(k))
    pen = math.log(n)
    in_span = J @ rng.normal(size=k)
    assert expected_score(in_span, chol, v, Jw, w, 1, n) == pytest.approx(-pen, abs=1e-6)
    q, _ = np.linalg.qr(J, mode="complete")
    ortho = q[:, k]  # orthogonal to every column of J
    assert expected_score(3.0 * ortho, chol, v, Jw, w, 1, n) == pytest.approx(9.0 * 4.0 - pen, rel=1e-9)
    # a prior makes the stiffness pay for what it absorbs: the score rises
    Mp = 3.0 * np.eye(k)
    chol_p = np.linalg.cholesky(Jw.T @ Jw + Mp.T @ Mp)
    assert expected_score(in_span, chol_p, v, Jw, w, 1, n) > -pen + 1.0


@pytest.fixture(scope="module")
def crop():  # type: ignore[no-untyped-def]
    lay = crop_for(load_site("default"), (42, 52))
    m = build_track(lay)
    return m, sensors_for(m, default_sensor_places(m, down=(44, 50)))


def test_more_passages_detect_smaller_voids(crop) -> None:  # type: ignore[no-untyped-def]
    m, sl = crop
    off = EvidenceSettings(mode="off")
    few = detectability(m, sl, intercity_train(4), Plan(2), off)
    many = detectability(m, sl, intercity_train(4), Plan(12), off)
    big = 1.0  # "not detected" ranks above any gap tried
    worse = [
        (a.bearer, a.side)
        for a, b in zip(few.voids, many.voids, strict=True)
        if (b.value if b.value is not None else big) > (a.value if a.value is not None else big)
    ]
    assert not worse, worse
    assert sum(b.value is not None for b in many.voids) > 0
    # the scores grow with the passages (the data's σ falls as 1/√n) where both are detected
    assert all(
        b.largest_score >= a.largest_score - 1e-6
        for a, b in zip(few.voids, many.voids, strict=True)
        if a.value is not None
    )
    # a measured Down long bearer's 6ft side: a 2.5 mm void (the hidden-effect case) is within reach
    lim = next(v for v in many.voids if (v.line, v.bearer, v.side) == ("down", 47, "6ft"))
    assert lim.value is not None and lim.value <= 2.5e-3


def test_a_calibrated_campaign_gets_the_plan_limits_of_its_collars(crop) -> None:  # type: ignore[no-untyped-def]
    """The calibrate report's collar limits are the planner's on the same data: the planned
    campaign's problem, linearised at θ0 and held to the same threshold, gives the same limit at
    every collar near a sensor; a broken collar next to the measured bearers is detected, while
    the degraded preset (10 % of the rigid collar, still far stiffer than the bed) is not."""
    m, sl = crop
    train = intercity_train(4)
    plan = Plan(12, lines=("down", "up"))
    planned = detectability(m, sl, train, plan, EvidenceSettings(mode="off"))
    prob = planning_problem(m, sl, train, plan)
    got = campaign_collar_limits(prob, prob.theta_initial(), planned.threshold)
    want = {L.bearer: L for L in planned.collars}
    assert got and all(g.value == want[g.bearer].value for g in got)
    assert all(g.largest_score == pytest.approx(want[g.bearer].largest_score, rel=1e-9) for g in got)
    assert any(g.value is not None for g in got)
    degraded = 50e9
    assert all(g.value is None or g.value < degraded for g in got)


def test_plan_refuses_bad_values() -> None:
    with pytest.raises(ConfigError, match="passages"):
        Plan(0)
    with pytest.raises(ConfigError, match="lines"):
        Plan(4, ("left",))


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "crossover_twin.cli.main", "detectability", *args],
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_command_writes_json_and_plot(tmp_path: Path) -> None:
    out = tmp_path / "det"
    r = _cli("--bearers", "42:52", "--passages", "4", "--evidence", "off", "--out", str(out))
    assert r.returncode == 0, r.stderr
    doc = json.loads((out / "detectability.json").read_text())
    assert doc["passages"] == 4 and doc["threshold"] == 10.0 and "min_score" in doc["threshold_source"]
    assert {"line", "bearer", "side", "smallest_gap_mm", "expected_score"} <= set(doc["voids"][0])
    assert {"bearer", "detected_at_or_below_kN_per_mm"} <= set(doc["collars"][0])
    assert (out / "detectability.png").stat().st_size > 10_000


def test_command_refuses_sensors_of_another_site(tmp_path: Path) -> None:
    yaml = tmp_path / "sensors.yaml"
    yaml.write_text(
        "format: crossover_twin/sensors\nversion: 1\nsensors:\n"
        "- {id: D200_cess, line: down, bearer: 200, side: cess, lateral_offset_m: -1.1}\n"
    )
    r = _cli(
        "--site",
        "plain",
        "--sensors",
        str(yaml),
        "--passages",
        "4",
        "--evidence",
        "off",
        "--out",
        str(tmp_path / "o"),
    )
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.strip().splitlines() if ln]
    assert len(lines) == 1 and "D200_cess" in lines[0], r.stderr
