"""The calibrator's speed kernels against the plain paths they replace: the
fused chain against resample + scipy sosfiltfilt + the sorted-CDF datum, the block banded
solve against LAPACK, the chunked contact kernel against itself unchunked, the gather-AXPY
train sum against a dense product, the grouped sensitivity solves against finite differences
of the sweep."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from crossover_twin.core.calibration._kernels import (
    _datum_cdf_nb,
    contact_columns_nb,
    gather_axpy_nb,
)
from crossover_twin.core.calibration.forward import (
    AxleTrain,
    QuasiStaticSurrogate,
    processed_peaks,
    processed_peaks_reference,
)
from crossover_twin.core.degradation import DegradationState, Void
from crossover_twin.core.diagnosis.hidden import crop_for
from crossover_twin.core.processing.deflection import datum_from_cdf
from crossover_twin.core.solver.banded import band_cho_solve_nb
from crossover_twin.core.track.assembly import build_track
from crossover_twin.core.track.model import TrackModel
from crossover_twin.io.site import load_site

TRAIN = AxleTrain("bogie2", (0.0, 2.6, 16.0, 18.6), (120e3, 120e3, 100e3, 100e3))


@pytest.fixture(scope="module")
def crossing() -> TrackModel:
    return build_track(crop_for(load_site("default"), (42, 50)))


@pytest.fixture(scope="module")
def void_sweep(crossing: TrackModel):  # type: ignore[no-untyped-def]
    m1 = crossing.with_degradation(DegradationState(voids=(Void("down", 46, "6ft", 1.5e-3),)))
    sur = QuasiStaticSurrogate(crossing, np.arange(crossing.seat.shape[0]), dx=0.1)
    return sur, sur.perturbation_of(m1), sur.sweep(TRAIN, sur.perturbation_of(m1))


def test_fused_chain_equals_step_by_step_chain(void_sweep) -> None:  # type: ignore[no-untyped-def]
    _, _, sw = void_sweep
    for v in (20.0, 38.0, 54.0):
        a = processed_peaks_reference(sw, v)
        b = processed_peaks(sw, v)
        # same operations in the same order: equal to the last bit in practice; allow rounding
        assert np.max(np.abs(a - b)) <= 1e-13 * np.max(np.abs(a)), v
        assert np.all(a > 0)


def test_datum_without_sort_equals_the_sorted_rule() -> None:
    rng = np.random.default_rng(11)
    for _ in range(400):
        n = int(rng.integers(10, 3000))
        w = rng.normal(0.0, 10 ** rng.uniform(-6, -3), n)
        if rng.random() < 0.4:
            w = np.round(w, 6)  # ties and values on bin edges
        if rng.random() < 0.3:
            w[: n // 2] = 0.0
        assert abs(_datum_cdf_nb(w, 0.6, 0.05) - datum_from_cdf(w, 0.6)) <= 1e-15 + 1e-12 * np.ptp(w)


def test_block_banded_solve_equals_lapack() -> None:
    rng = np.random.default_rng(2)
    n, bw, m = 300, 9, 70
    A = np.zeros((n, n))
    for k in range(1, bw + 1):
        v = rng.normal(0.0, 1.0, n - k)
        A += np.diag(v, -k) + np.diag(v, k)
    A += np.diag(np.abs(A).sum(axis=1) + 1.0)  # SPD
    ab = np.zeros((bw + 1, n))
    for k in range(bw + 1):
        ab[k, : n - k] = np.diag(A, -k)
    c = sla.cholesky_banded(ab, lower=True)
    R = rng.normal(0.0, 1.0, (n, m))
    ref = sla.cho_solve_banded((c, True), R)
    Y = R.copy()
    band_cho_solve_nb(c, Y, 16)  # 70 columns: blocks of 16 and a short last one
    assert np.max(np.abs(Y - ref)) < 1e-12 * np.max(np.abs(ref))
    assert np.max(np.abs(A @ Y - R)) < 1e-10 * np.max(np.abs(R))


def test_contact_kernel_values_do_not_depend_on_the_chunks(void_sweep) -> None:  # type: ignore[no-untyped-def]
    sur, pert, _ = void_sweep
    totT = sur._tot[(TRAIN.offsets, TRAIN.axle_loads)][1]
    cols = np.arange(0, totT.shape[0], dtype=np.int64)
    args = (
        cols,
        pert.k,
        pert.gap,
        pert.kv,
        pert.kr,
        sur.nl,
        sur.s_eff0,
        sur.c_eff0,
        sur.G_U,
        sur.G_ST,
        60,
    )
    R1, R3 = np.array(totT), np.array(totT)
    A1, st1, _ = contact_columns_nb(R1, *args, 1)
    A3, st3, _ = contact_columns_nb(R3, *args, 3)
    assert st1 == 0 and st3 == 0
    assert np.array_equal(A1, A3) and np.array_equal(R1, R3)
    assert np.any(~A1)  # some springs really lifted off or opened
    assert not np.array_equal(R1, totT)  # the responses were fixed up in place


def test_gather_axpy_equals_dense_product() -> None:
    rng = np.random.default_rng(5)
    A = rng.normal(0.0, 1.0, (40, 13))
    rows = np.sort(rng.integers(0, 25, 200)).astype(np.int64)
    src = rng.integers(0, 40, 200).astype(np.int64)
    val = rng.normal(0.0, 1.0, 200)
    out = np.ones((25, 13))
    gather_axpy_nb(out, rows, src, val, A)
    T = np.zeros((25, 40))
    np.add.at(T, (rows, src), val)
    assert np.max(np.abs(out - (1.0 + T @ A))) < 1e-12


def test_grouped_sensitivities_match_finite_differences(crossing: TrackModel) -> None:
    rows = np.arange(crossing.seat.shape[0])
    m1 = crossing.with_degradation(DegradationState(voids=(Void("down", 46, "6ft", 1.0e-3),)))
    sur = QuasiStaticSurrogate(m1, rows, dx=0.1)
    sw = sur.sweep(TRAIN)
    J = sur.dpeak_dk(sw)
    pert0 = sur.unperturbed()
    # the stiffest-influence springs of three sensors
    for j in (5, 11, 17):
        i = int(np.argmax(np.abs(J[j])))
        h = 1e-4 * pert0.k[i]
        k2 = pert0.k.copy()
        k2[i] += h
        sw2 = sur.sweep(TRAIN, type(pert0)(k2, pert0.gap, pert0.kv, pert0.kr))
        fd = (sw2.raw_peak[j] - sw.raw_peak[j]) / h
        assert abs(fd - J[j, i]) < 2e-3 * abs(J[j, i]) + 1e-18, (j, fd, J[j, i])


def test_chain_of_several_passages_at_once_equals_one_by_one(void_sweep) -> None:  # type: ignore[no-untyped-def]
    from crossover_twin.core.calibration.forward import processed_peaks_multi

    _, _, sw = void_sweep
    speeds = [38.0, 46.5, 54.1]
    many = processed_peaks_multi(sw, speeds)
    for q, v in enumerate(speeds):
        assert np.array_equal(many[:, q], processed_peaks(sw, v)), v
