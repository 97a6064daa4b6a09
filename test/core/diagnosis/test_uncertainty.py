"""Uncertainty on what the calibration reports (core/diagnosis/uncertainty.py):
the profile-interval search on functions whose 2.71 rise is known, the place weights and the
Laplace intervals on known linear-Gaussian systems, then the auto loop on the hidden void crop
(``void_long_bearer``, truth gap 2.5 mm at Down 47 6ft, 4 passages, evidence off): the void's
gap interval and places, the stiffness map's intervals, and the report that shows them."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from crossover_twin.core.diagnosis.uncertainty import (
    CHI2_90,
    Z90,
    laplace_intervals,
    place_weights,
    profile_interval,
)

# -- the profile-interval search on known answers -------------------------------------------------


def _counted(f: Any) -> tuple[Any, list[float]]:
    calls: list[float] = []

    def g(x: float) -> float:
        calls.append(x)
        return float(f(x))

    return g, calls


@pytest.mark.parametrize(
    ("a", "x0", "lo", "hi", "step"),
    [(4.0, 2.0, 0.0, 10.0, 1.0), (100.0, 0.3, 0.0, 1.0, 0.1), (1e6, 2.5e-3, 0.0, 0.01, 1e-3)],
)
def test_quadratic_profile_gives_the_chi2_interval(
    a: float, x0: float, lo: float, hi: float, step: float
) -> None:
    """J = 7 + a (x − x0)²: the 90 % interval is x0 ± √(2.71/a), found in a handful of calls."""
    f, calls = _counted(lambda x: 7.0 + a * (x - x0) ** 2)
    r = profile_interval(f, x0, lo, hi, step)
    h = math.sqrt(CHI2_90 / a)
    assert r.lo == pytest.approx(x0 - h, rel=1e-9) and r.hi == pytest.approx(x0 + h, rel=1e-9)
    assert (r.lo_end, r.hi_end) == ("rise", "rise")
    assert r.x_min == x0 and r.j_min == pytest.approx(7.0)
    assert len(calls) <= 8 and r.n_evals == len(set(calls))


def test_asymmetric_and_quartic_profiles() -> None:
    """Non-quadratic profiles with analytic crossings: J = 10 (eˣ − e)² (asymmetric about x = 1)
    and J = (x − 1)⁴; the ends within the search's tolerance of the exact ones."""
    r = profile_interval(lambda x: 10.0 * (math.exp(x) - math.e) ** 2, 1.0, -5.0, 5.0, 0.5)
    d = math.sqrt(CHI2_90 / 10.0)
    lo_t, hi_t = math.log(math.e - d), math.log(math.e + d)
    assert r.lo == pytest.approx(lo_t, abs=0.01 * (1 - lo_t)) and r.hi == pytest.approx(
        hi_t, abs=0.01 * (hi_t - 1)
    )
    assert 1.0 - r.lo > r.hi - 1.0  # the slower side is the longer one
    r = profile_interval(lambda x: (x - 1.0) ** 4, 1.0, -10.0, 10.0, 0.3)
    w = CHI2_90**0.25
    assert r.lo == pytest.approx(1.0 - w, abs=0.02 * w) and r.hi == pytest.approx(1.0 + w, abs=0.02 * w)


def test_bounds_flat_profiles_and_an_estimate_off_the_minimum() -> None:
    # the lower bound reached before the rise (a broken collar's fraction at 0)
    r = profile_interval(lambda x: 50.0 * (x - 0.01) ** 2, 0.01, 0.0, 1.0, 0.1)
    assert r.lo == 0.0 and r.lo_end == "bound"
    assert r.hi == pytest.approx(0.01 + math.sqrt(CHI2_90 / 50.0), rel=1e-6) and r.hi_end == "rise"
    # an estimate AT the bound
    r = profile_interval(lambda x: 1e4 * x * x, 0.0, 0.0, 1.0, 0.1)
    assert (r.lo, r.lo_end) == (0.0, "bound") and r.hi == pytest.approx(math.sqrt(CHI2_90 / 1e4), rel=1e-6)
    # a profile that rises by less than 2.71 and then stays flat (a gap beyond contact): the
    # upper end is the bound, reached in few calls; the lower end the crossing
    f, calls = _counted(lambda x: 4.0 * min(x - 2.0, 0.0) ** 2 + 1.5 * min(max(x - 2.0, 0.0), 1.0) ** 2)
    r = profile_interval(f, 2.0, 0.0, 10.0, 1.0)
    assert (r.hi, r.hi_end) == (10.0, "bound") and r.lo == pytest.approx(
        2.0 - math.sqrt(CHI2_90 / 4.0), rel=1e-6
    )
    assert len(calls) <= 8
    # the estimate 0.3 off the minimum: the interval is about the minimum found (parabolic step)
    r = profile_interval(lambda x: 4.0 * (x - 2.3) ** 2, 2.0, 0.0, 10.0, 1.0)
    h = math.sqrt(CHI2_90 / 4.0)
    assert r.x_min == pytest.approx(2.3, abs=1e-9)
    assert r.lo == pytest.approx(2.3 - h, abs=1e-6) and r.hi == pytest.approx(2.3 + h, abs=1e-6)
    # a wrong rise gives another interval (the test above would fail for a wrong constant)
    r1 = profile_interval(lambda x: x * x, 0.0, -5.0, 5.0, 1.0, rise=1.0)
    assert r1.hi == pytest.approx(1.0, rel=1e-9)
    with pytest.raises(ValueError):
        profile_interval(lambda x: x * x, 2.0, 0.0, 1.0, 0.1)


def test_place_weights_are_the_normalised_bic_posterior() -> None:
    w = place_weights([66.0, 66.0 - 2 * math.log(4.0), -math.inf, float("nan")])
    assert w == pytest.approx([0.8, 0.2, 0.0, 0.0])
    assert place_weights([1e4, 1e4 - 1.0]).sum() == pytest.approx(1.0)  # no overflow
    assert place_weights([float("nan")]).sum() == 0.0


def test_laplace_intervals_of_a_linear_gaussian_system() -> None:
    """A = [data rows; prior rows]: the posterior covariance is (AᵀA)⁻¹; diagonal A gives
    σ = 1/a exactly, a correlated A the inverse's diagonal; the k interval is exp(θ ± 1.645 σ),
    clipped at the bounds and flagged where the fit sits at one."""
    th = np.log(np.array([40e6, 60e6, 5e6]))
    r = laplace_intervals(np.diag([10.0, 4.0, 2.0]), th, 5e6, 1e9)
    assert r.sigma == pytest.approx([0.1, 0.25, 0.5])
    assert r.lo[0] == pytest.approx(40e6 * math.exp(-Z90 * 0.1)) and r.hi[1] == pytest.approx(
        60e6 * math.exp(Z90 * 0.25)
    )
    assert r.lo[2] == 5e6 and r.at_bound == (None, None, "lower")
    rng = np.random.default_rng(0)
    A = np.vstack([rng.normal(size=(8, 3)), 0.1 * np.eye(3)])
    r = laplace_intervals(A, th, 5e6, 1e9)
    assert r.sigma == pytest.approx(np.sqrt(np.diag(np.linalg.inv(A.T @ A))), rel=1e-10)
    # a parameter nothing constrains: an infinite σ, the interval the whole range
    r = laplace_intervals(np.array([[1.0, 0.0], [0.0, 0.0]]), np.log([40e6, 40e6]), 5e6, 1e9)
    assert r.sigma[0] == pytest.approx(1.0) and not np.isfinite(r.sigma[1])
    assert (r.lo[1], r.hi[1]) == (5e6, 1e9)


# -- the auto loop on the void crop ---------------------------------------------------------------

_LOOP: dict[str, Any] = {}


def _void() -> tuple[Any, Any]:
    if not _LOOP:
        from crossover_twin.core.diagnosis import DiagnosisSettings, run_loop
        from crossover_twin.core.diagnosis.hidden import CASES, case_campaign
        from crossover_twin.io.site import load_site

        case = CASES["void_long_bearer"]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            prob = case_campaign(case, load_site("default")).problem(case)
            _LOOP["prob"] = prob
            _LOOP["loop"] = run_loop(
                prob, auto=True, settings=DiagnosisSettings(max_effects=1, matched=False), evidence="off"
            )
    return _LOOP["loop"], _LOOP["prob"]


def test_void_gap_interval_and_places() -> None:
    loop, _prob = _void()
    recs = loop.applied.records
    assert [(r["effect"], r["line"], r["bearers"], r["side"]) for r in recs] == [
        ("void", "down", [47], "6ft")
    ]
    rec = recs[0]
    gap = rec["params"]["gap_mm"]
    lo, hi = rec["interval"]["gap_mm"]
    info = rec["interval_info"]
    # the fitted gap and the profile's minimum inside a non-degenerate interval; the lower end is
    # where the misfit rose by 2.71 (the data rule out a small gap), not the bound
    assert lo < gap < hi and hi - lo > 0.2 and lo > 0.5
    assert lo < info["estimate"]["gap_mm"] < hi
    assert info["ends"]["gap_mm"][0] == "rise" and info["level"] == 0.9
    # the profile at the added value is the candidate's scored misfit (J and the passage-
    # consistency χ² of its re-scoring) after more Gauss-Newton steps from its refit: no higher
    # than the diagnosis's, and not far below (the same objective)
    lead = loop.diagnoses[0][0]
    assert lead.effect.name == "void" and lead.place.bearers == (47,) and lead.passages is not None
    assert lead.j_fit - 5.0 < info["j_at_value"] <= lead.j_fit + 1e-3
    assert info["j_min"] <= info["j_at_value"] and info["value_in_interval"]
    assert 3 <= info["n_refits"] <= 15
    # the places: weights of the round's void candidates, normalised; the added one the heaviest
    places = rec["places"]
    assert places[0]["bearers"] == [47] and places[0]["side"] == "6ft" and places[0]["line"] == "down"
    assert all(p["weight"] <= places[0]["weight"] for p in places)
    assert sum(p["weight"] for p in places) == pytest.approx(1.0, abs=0.02)
    voids = {
        (c.place.line, c.place.bearers, c.place.side): c.score
        for c in loop.diagnoses[0]
        if c.effect.name == "void"
    }
    assert len(voids) >= 2  # there were alternatives to weigh
    # the step's effects_added (report.json) carries the same record
    assert loop.steps[1].effects_added[0]["interval"] == rec["interval"]


def test_stiffness_intervals_contain_the_fit_and_narrow_at_the_sensors() -> None:
    loop, prob = _void()
    st = loop.stiffness
    assert st is not None and st.sigma.shape == (len(prob.keys),)
    k = np.exp(loop.theta)
    assert np.allclose(st.theta, loop.theta)
    assert np.all(st.lo <= k * (1 + 1e-12)) and np.all(k <= st.hi * (1 + 1e-12))
    free = np.array([b is None for b in st.at_bound])
    assert np.all(st.lo[free] < k[free]) and np.all(k[free] < st.hi[free])
    m = prob.meas
    measured = {(s.line, s.bearer, s.side) for i, s in enumerate(m.sensors) if m.valid[i]}
    checked = 0
    for i, (line, b, side) in enumerate(prob.keys):
        if line != "down" or (line, b, side) in measured:
            continue
        near = [j for j, kk in enumerate(prob.keys) if kk[0] == line and kk[2] == side and kk in measured]
        j = min(near, key=lambda q: abs(prob.keys[q][1] - b))
        assert st.sigma[i] > st.sigma[j], (prob.keys[i], st.sigma[i], prob.keys[j], st.sigma[j])
        checked += 1
    assert checked >= 4


def test_report_shows_intervals_places_and_the_stiffness_band(tmp_path: Path) -> None:
    from crossover_twin.analysis.report import effect_line, write_report
    from crossover_twin.io.degradation import degradation_to_dict, parse_degradation

    loop, prob = _void()
    out = tmp_path / "rep"
    rep = write_report(out, loop, prob, degradation_to_dict(loop.final_state), {})
    doc = json.loads((out / "report.json").read_text())
    assert doc["steps"][1]["effects_added"][0]["places"][0]["bearers"] == [47]
    stiff = doc["final"]["stiffness"]
    assert len(stiff) == len(prob.keys) and rep["final"]["stiffness"] == stiff
    e = stiff[prob.keys.index(("down", 47, "cess"))]
    assert e["interval_kN_per_mm"][0] < e["k_kN_per_mm"] < e["interval_kN_per_mm"][1] and e["measured"]
    parse_degradation(doc["final"]["degradation"])  # still a loadable degradation document
    assert (out / "stiffness.png").stat().st_size > 0
    md = (out / "report.md").read_text()
    line = effect_line(loop.applied.records[0])
    lo, hi = loop.applied.records[0]["interval"]["gap_mm"]
    assert (
        line.startswith("void Down 47 6ft, gap ")
        and f"[{lo:.1f}, {hi:.1f}]" in line
        and "; places 47: " in line
    )
    assert line in md and "![stiffness](stiffness.png)" in md


def test_effect_line_names_bounds_and_other_places() -> None:
    from crossover_twin.analysis.report import effect_line

    rec = {
        "effect": "connection",
        "line": "down",
        "bearers": [47],
        "side": None,
        "params": {"stiffness_fraction": 0.0},
        "interval": {"stiffness_fraction": [0.0, 0.02]},
        "interval_info": {"bound_reached": ["lower"]},
        "places": [
            {"line": "down", "bearers": [47], "side": None, "weight": 0.8},
            {"line": "down", "bearers": [48], "side": None, "weight": 0.2},
        ],
    }
    assert effect_line(rec) == (
        "connection Down 47, stiffness_fraction 0 [0, 0.02] (lower bound reached); places 47: 0.80, 48: 0.20"
    )
    rec = {
        "effect": "void",
        "line": "down",
        "bearers": [47],
        "side": "6ft",
        "params": {"gap_mm": 2.1},
        "interval": {"gap_mm": [1.6, 2.6]},
        "places": [
            {"line": "down", "bearers": [47], "side": "6ft", "weight": 0.8},
            {"line": "up", "bearers": [47], "side": "6ft", "weight": 0.15},
            {"line": "down", "bearers": [47], "side": "cess", "weight": 0.05},
        ],
    }
    assert (
        effect_line(rec)
        == "void Down 47 6ft, gap 2.1 mm [1.6, 2.6]; places 47: 0.80, Up 47: 0.15, 47 cess: 0.05"
    )
