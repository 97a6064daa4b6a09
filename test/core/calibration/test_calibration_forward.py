"""Quasi-static surrogate: exactness against the track's static solver, Woodbury perturbations,
analytic sensitivities, and the two calibration methods on synthetic exact data."""

from __future__ import annotations

import numpy as np
import pytest

from crossover_twin.core.calibration.data import Measurements, PassageInfo, SensorRecord
from crossover_twin.core.calibration.forward import (
    END_TAPER,
    AxleTrain,
    Perturbation,
    QuasiStaticSurrogate,
    intercity_train,
    processed_peaks,
)
from crossover_twin.core.calibration.problem import CalibrationProblem, bounded_lsq, thesis_iterative
from crossover_twin.core.degradation import DegradationState, TrackbedStiffness, Void
from crossover_twin.core.layout import plain_layout
from crossover_twin.core.solver.static import StaticSolver, point_load_vector
from crossover_twin.core.track.assembly import build_track

TRAIN = AxleTrain("bogie2", (0.0, 2.6, 16.0, 18.6), (100e3, 100e3, 100e3, 100e3))


@pytest.fixture(scope="module")
def plain_void():
    m = build_track(plain_layout(n_sleepers=40))
    return m, m.with_degradation(DegradationState(voids=(Void("down", 20, "cess", 1.5e-3),)))


def test_surrogate_matches_exact_static_solve(plain_void) -> None:
    _, m = plain_void
    rows = np.arange(m.seat.shape[0])
    sur = QuasiStaticSurrogate(m, rows, dx=0.05)
    sw = sur.sweep(TRAIN)
    ss = StaticSolver(m)
    g = ss.solve(m.f_gravity)
    worst = 0.0
    for k in (200, 300, 400, 500):
        X = sw.X[k]
        loads = []
        for off, P in zip(TRAIN.offsets, TRAIN.axle_loads, strict=True):
            for r in sur.rail_names:
                rm = m.rails[r]
                x = X - off
                if rm.x_min <= x <= rm.x_max:
                    e = min(max(min(x - rm.x_min, rm.x_max - x) / END_TAPER, 0.0), 1.0)
                    loads.append((r, x, P / 2 * (0.5 - 0.5 * np.cos(np.pi * e))))  # same end taper
        res = ss.solve(m.f_gravity + point_load_vector(m, loads), u0=g.u)
        w_ex = m.seat @ (res.u - g.u)
        worst = max(worst, float(np.abs(w_ex - sw.w[:, k]).max() / np.abs(w_ex).max()))
    # linear interpolation of influence lines between 0.05 m grid points
    assert worst < 0.01, worst


def test_woodbury_perturbation_equals_refactorised(plain_void) -> None:
    m0, m1 = plain_void
    rows = np.arange(m0.seat.shape[0])
    direct = QuasiStaticSurrogate(m1, rows, dx=0.1).sweep(TRAIN)
    s0 = QuasiStaticSurrogate(m0, rows, dx=0.1)
    pert = s0.sweep(TRAIN, s0.perturbation_of(m1))
    assert np.allclose(direct.w, pert.w, atol=1e-12, rtol=0)


def test_sensitivities_match_finite_differences(plain_void) -> None:
    _, m = plain_void
    rows = np.arange(m.seat.shape[0])
    sur = QuasiStaticSurrogate(m, rows, dx=0.1)
    sw = sur.sweep(TRAIN)
    J = sur.dpeak_dk(sw)
    j = m.seat_info.index("down", 20, "cess")
    for i in np.argsort(-np.abs(J[j]))[:3]:
        p = sur.unperturbed()
        k = p.k.copy()
        h = k[i] * 1e-5
        k[i] += h
        fd = (sur.sweep(TRAIN, Perturbation(k, p.gap, p.kv, p.kr)).raw_peak[j] - sw.raw_peak[j]) / h
        assert fd == pytest.approx(J[j, i], rel=2e-3)


def test_high_pass_bias_is_kept() -> None:
    m = build_track(plain_layout(n_sleepers=60))
    rows = np.array([m.seat_info.index("down", 30, "cess")])
    sw = QuasiStaticSurrogate(m, rows, dx=0.1).sweep(intercity_train(2))
    lo, hi = processed_peaks(sw, 20.0)[0], processed_peaks(sw, 55.0)[0]
    # the 2 Hz high-pass removes part of the quasi-static bowl, more at low speed
    assert lo < hi < sw.raw_peak[0]


def test_lsq_beats_thesis_iteration_on_exact_data() -> None:
    lay = plain_layout(n_sleepers=40)
    m = build_track(lay)
    rng = np.random.default_rng(0)
    truth_k = {b: float(40e6 * np.exp(0.4 * rng.standard_normal())) for b in range(14, 27)}
    truth = m.with_degradation(
        DegradationState(
            trackbed=tuple(
                TrackbedStiffness("down", b, s, k) for b, k in truth_k.items() for s in ("cess", "6ft")
            )
        )
    )
    places = [("down", b, s) for b in range(15, 26) for s in ("cess", "6ft")]
    rows = np.array([m.seat_info.index(*p) for p in places])
    sw = QuasiStaticSurrogate(truth, rows, dx=0.1).sweep(TRAIN)
    y = processed_peaks(sw, 40.0)
    meas = Measurements(
        tuple(SensorRecord(f"s{i}", *p) for i, p in enumerate(places)),
        (PassageInfo(0, 40.0, TRAIN.name),),
        y[:, None],
        np.full((len(places), 1), np.nan),
        np.zeros((len(places), 1)),
        tuple(() for _ in places),
    )
    p1 = CalibrationProblem(m, meas, {TRAIN.name: TRAIN})
    lsq = bounded_lsq(p1, lam_smooth=0.05, lam_prior=0.01)
    p2 = CalibrationProblem(m, meas, {TRAIN.name: TRAIN})
    th = thesis_iterative(p2, max_iter=40)
    e_lsq = p1.errors(lsq.evaluation.pred)[0]
    assert e_lsq < 0.5, e_lsq
    # full solves each method needs to bring the mean |error| below 0.01 %. (Comparing the two
    # errors after the same number of solves, as before S3, compared numerical noise: below
    # ~2e-3 % the thesis method's error history is no longer monotone (1.07e-3, 1.81e-3,
    # 8.9e-4, 4.7e-4, 1.03e-3 ... at solves 21-25) and the verdict flipped with the solve count.)
    tol = 1e-2

    def solves_to(hist: list[float]) -> int:
        return next((i + 1 for i, h in enumerate(hist) if h <= tol), len(hist) + 1)

    n_lsq, n_th = solves_to(lsq.history), solves_to(th.history)
    assert n_lsq <= len(lsq.history), lsq.history
    assert n_lsq < n_th, (n_lsq, n_th)
    assert lsq.n_full_solves < th.n_full_solves


def test_minus_product_subtracts_in_place_and_takes_no_rows() -> None:
    """``C ← C − A X`` in place; with no rows (a local field with no wheel inside its support,
    e.g. a Down weld dip under an Up passage) C comes back as it is (BLAS refuses the zero size)."""
    from crossover_twin.core.calibration.forward import _minus_product

    rng = np.random.default_rng(2)
    C, A, X = rng.normal(size=(6, 9)), rng.normal(size=(6, 3)), rng.normal(size=(3, 9))
    want = C - A @ X
    out = _minus_product(C, A, X)
    assert out is C
    np.testing.assert_allclose(C, want, rtol=1e-12, atol=1e-12)
    empty = np.zeros((0, 9))
    assert _minus_product(empty, np.zeros((0, 3)), X).shape == (0, 9)
