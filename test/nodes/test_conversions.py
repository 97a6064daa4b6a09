"""Round trips message <-> core for every twin message (SI units, flat row-major arrays)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crossover_twin.core import degradation as dg
from crossover_twin.core.solver.cosim import MovingForces, SeatStiffness, TrackResponse
from crossover_twin.nodes import conversions as cv


def test_degradation_round_trip() -> None:
    state = dg.DegradationState(
        voids=(dg.Void("down", 45, "6ft", 2.5e-3),),
        connections=(dg.ConnectionState(47, "broken"), dg.ConnectionState(48, None, 5e10, 3e7)),
        trackbed=(dg.TrackbedStiffness("up", 3, "cess", 4.2e7),),
        usp=(dg.UspState("down", 40, "soft"),),
        welds=(dg.WeldDip("down", "cess", 17.5, 5e-4, 1.0),),
        source="calibrator")
    m = cv.degradation_to_msg(state, revision=7, stamp_ns=1_700_000_000_123_456_789)
    assert m.connections[0].state == "broken" and math.isnan(m.connections[0].vertical_n_per_m)
    assert m.connections[1].state == "explicit" and m.connections[1].vertical_n_per_m == 5e10
    back, rev = cv.degradation_from_msg(m)
    assert rev == 7
    assert back == state  # frozen dataclasses compare field by field (source excluded)
    assert back.source == "calibrator"
    assert cv.stamp_to_ns(m.header.stamp) == 1_700_000_000_123_456_789


def test_track_state_round_trip_keeps_inf() -> None:
    n = 6
    st = SeatStiffness(np.array(["down"] * n), np.arange(n), np.array(["cess", "6ft"] * 3),
                       np.linspace(0, 3, n), np.array([-0.75, 0.75] * 3),
                       np.array([np.inf, 6e7, 6.1e7, 6.2e7, 6.3e7, np.inf]),
                       np.full(n, 1.6e-3), np.full(n, 1.1e-3))
    m = cv.track_state_to_msg(st, revision=3)
    back, rev = cv.track_state_from_msg(m)
    assert rev == 3
    for f in ("x", "y", "k", "rail", "bearer_disp"):
        np.testing.assert_array_equal(getattr(back, f), getattr(st, f))
    assert list(back.side) == list(st.side) and list(back.bearer) == list(st.bearer)
    assert cv.welds_from_msg(m.welds) == ()
    welds = (dg.WeldDip("down", "6ft", 17.5, 0.5e-3, 1.0), dg.WeldDip("up", "cess", 40.0, 0.3e-3, 0.8))
    assert cv.welds_from_msg(cv.track_state_to_msg(st, revision=4, welds=welds).welds) == welds


def _forces(ns: int = 50, nw: int = 4) -> MovingForces:
    rng = np.random.default_rng(1)
    return MovingForces(2e-4, 40.0, np.array([-3.0, -5.5, -19.0, -21.5]), np.array([0, 1, 0, 1]),
                        rng.uniform(6e4, 9e4, (ns, nw)), iteration=2, residual=0.004, t0_s=-0.075)


def test_forces_round_trip_row_major_and_final_flag() -> None:
    f = _forces()
    m = cv.forces_to_msg(f, passage_id=17, final=True, revision=3)
    assert m.degradation_revision == 3
    # row-major [n_steps][n_wheels]
    assert m.force_n[3 * 4 + 2] == f.force_n[3, 2]
    assert m.iteration == 2 | cv.FINAL_BIT
    back, pid, final = cv.forces_from_msg(m)
    assert pid == 17 and final and back.iteration == 2
    np.testing.assert_array_equal(back.force_n, f.force_n)
    np.testing.assert_array_equal(back.side, f.side)
    assert back.residual == 0.004 and back.t0_s == -0.075 and back.speed_m_s == 40.0
    m.force_n = m.force_n[:-1]
    with pytest.raises(cv.MessageError):
        cv.forces_from_msg(m)


def test_rail_deflection_and_bearer_motion_round_trip() -> None:
    f = _forces()
    w = np.random.default_rng(2).uniform(0, 2e-3, f.force_n.shape)
    seat = np.random.default_rng(3).uniform(0, 1e-3, (5, 6))
    resp = TrackResponse(w, seat, 1e-3, iteration=2)
    m = cv.deflection_to_msg(resp, f, 17, final=False, revision=5, residual=0.01)
    d = cv.deflection_from_msg(m)
    assert d["passage_id"] == 17 and d["iteration"] == 2 and not d["final"] and d["revision"] == 5
    np.testing.assert_array_equal(d["deflection_m"], w)

    class Info:
        line = np.array(["down"] * 6)
        bearer = np.array([1, 1, 2, 2, 3, 3])
        side = np.array(["cess", "6ft"] * 3)
        y = np.array([-0.753, 0.753] * 3)

    bm = cv.bearer_motion_to_msg(resp, Info, 17, revision=4, t0_s=-0.1, stamp_ns=5_000_000_000)
    b = cv.bearer_motion_from_msg(bm)
    np.testing.assert_array_equal(b["displacement_m"], seat)
    assert b["revision"] == 4 and b["stamp_ns"] == 5_000_000_000 and b["dt_s"] == 1e-3
    assert list(b["bearer"]) == [1, 1, 2, 2, 3, 3]


def test_calibration_report_round_trip() -> None:
    report = {
        "steps": [
            {"name": "baseline", "effects_added": [], "mean_abs_error_pct": 12.5, "rms_error_mm": 0.21,
             "n_full_solves": 8, "wall_s": 3.2},
            {"name": "+void", "effects_added": [{"effect": "void", "line": "down", "bearers": [45],
                                                 "side": "6ft", "params": {"gap_m": 2.5e-3}}],
             "mean_abs_error_pct": 3.1, "rms_error_mm": 0.05, "n_full_solves": 2, "wall_s": 1.0},
            {"name": "+conn", "effects_added": [{"effect": "connection", "line": None, "bearers": [47],
                                                 "side": None, "params": {"state": "broken"}}],
             "mean_abs_error_pct": 2.0, "rms_error_mm": 0.04, "n_full_solves": 1, "wall_s": 0.5},
        ],
        "diagnosis": [{"effect": "void", "line": "down", "bearers": [45], "side": "6ft", "score": 0.8,
                       "evidence": "deflection not proportional to axle load"}],
        "final": {"mean_abs_error_pct": 2.0},
    }
    m = cv.calibration_report_to_msg(report, revision=4)
    assert m.steps[0].rms_error_m == pytest.approx(0.21e-3)
    back = cv.calibration_report_from_msg(m)
    for a, b in zip(back["steps"], report["steps"], strict=True):
        assert a["name"] == b["name"] and a["effects_added"] == b["effects_added"]
        assert a["rms_error_mm"] == pytest.approx(b["rms_error_mm"])
    assert back["diagnosis"] == report["diagnosis"]
    assert back["final"]["mean_abs_error_pct"] == 2.0


def test_passage_round_trip_and_bad_speed() -> None:
    m = cv.passage_to_msg(3, "manchester", 40.0, stamp_ns=2_000_000_000)
    d = cv.passage_from_msg(m)
    got = (d["passage_id"], d["consist"], d["speed_m_s"], d["stamp_ns"])
    assert got == (3, "manchester", 40.0, 2_000_000_000)
    m.speed_m_per_s = -1.0
    with pytest.raises(cv.MessageError):
        cv.passage_from_msg(m)
    with pytest.raises(cv.MessageError):
        cv.encode_iteration(-1, False)
