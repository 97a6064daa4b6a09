"""numba kernels of the calibrator: the contact fix-up kernel against the Python active-set
iteration it replaced, and the chain's datum against processing.deflection.datum_from_cdf."""

from __future__ import annotations

import numpy as np
import pytest

from crossover_twin.core.calibration._kernels import _datum_cdf_nb, chain_peaks_nb, changed_rows_nb
from crossover_twin.core.calibration.forward import AxleTrain, QuasiStaticSurrogate
from crossover_twin.core.degradation import ConnectionState, DegradationState, Void
from crossover_twin.core.diagnosis.hidden import crop_for
from crossover_twin.core.processing.deflection import datum_from_cdf
from crossover_twin.core.track.assembly import build_track
from crossover_twin.core.track.model import TrackModel
from crossover_twin.io.site import load_site

TRAIN = AxleTrain("bogie2", (0.0, 2.6, 16.0, 18.6), (120e3, 120e3, 100e3, 100e3))


@pytest.fixture(scope="module")
def crossing() -> TrackModel:
    return build_track(crop_for(load_site("default"), (42, 50)))


def test_contact_kernel_equals_python_active_set(crossing: TrackModel) -> None:
    m0 = crossing
    m1 = m0.with_degradation(
        DegradationState(voids=(Void("down", 46, "cess", 0.5e-3), Void("down", 47, "6ft", 1.0e-3)))
    )
    sur = QuasiStaticSurrogate(m0, np.arange(m0.seat.shape[0]), dx=0.1)
    pert = sur.perturbation_of(m1)
    sw = sur.sweep(TRAIN, pert)
    assert sw.n_changed > 20  # the fix-up kernel really ran
    ug, sg, Ag = sur._active_set(sur.base_g, pert, sur._contact(sur.base_g[: sur.n_s], pert))
    totT = sur._tot[(TRAIN.offsets, TRAIN.axle_loads)][1]  # position-major (n_X, n_u + n_sen)
    worst = 0.0
    for col in range(0, sw.X.size, 7):
        d0 = sur._solve_D(totT[col], *sur._update(Ag, pert))[0][: sur.n_s]
        _, sv, _ = sur._active_set(totT[col], pert, sur._contact(d0, pert))
        worst = max(worst, float(np.max(np.abs((sv - sg) - sw.w[:, col]))))
    assert worst < 1e-12 * max(float(np.abs(sw.w).max()), 1e-3), worst


def test_contact_kernel_with_a_joint_change(crossing: TrackModel) -> None:
    m0 = crossing
    assert m0.connections.n > 0
    m1 = m0.with_degradation(
        DegradationState(
            voids=(Void("down", 46, "6ft", 1.0e-3),), connections=(ConnectionState(47, "broken"),)
        )
    )
    sur = QuasiStaticSurrogate(m0, np.arange(m0.seat.shape[0]), dx=0.1)
    sw_p = sur.sweep(TRAIN, sur.perturbation_of(m1))
    sw_f = QuasiStaticSurrogate(m1, np.arange(m1.seat.shape[0]), dx=0.1).sweep(TRAIN)
    assert np.max(np.abs(sw_p.w - sw_f.w)) < 1e-9 * np.abs(sw_f.w).max()


def test_chain_datum_kernel_equals_reference() -> None:
    rng = np.random.default_rng(4)
    for n in (5, 50, 800, 3000):
        for _ in range(5):
            w = np.r_[rng.normal(0.0, 1e-5, n // 2), 1e-3 * rng.random(n - n // 2)]
            rng.shuffle(w)
            assert abs(_datum_cdf_nb(w, 0.6, 0.05) - datum_from_cdf(w, 0.6)) < 1e-15
    raw = np.zeros((3, 400))
    raw[0, 100:300] = np.sin(np.linspace(0, np.pi, 200)) * 1e-3
    raw[1, 50:60] = 2e-4
    filt = raw - 1e-5
    pk = chain_peaks_nb(raw, filt, 0.01, 0.6, 0.05)
    for j in range(2):
        on = np.nonzero(np.abs(raw[j]) > 0.01 * np.abs(raw[j]).max())[0]
        act = filt[j, on[0] : on[-1] + 1]
        assert abs(pk[j] - float(np.max(act - datum_from_cdf(act, 0.6)))) < 1e-15
    assert pk[2] == 0.0  # never active


def test_fix_up_in_the_gravity_frame_equals_the_factorised_frame(crossing: TrackModel) -> None:
    """The sweep's fix-ups run from the gravity contact set's solution (its flexibilities by one
    Woodbury update); the same positions fixed up from the factorised model's K_g responses give
    the same contact sets and responses to round-off, with voids, changed stiffnesses and a
    broken joint in the perturbation (every part of the frame differs from the factorised one)."""
    m0 = crossing
    m1 = m0.with_degradation(
        DegradationState(
            voids=(Void("down", 46, "cess", 0.8e-3), Void("down", 47, "6ft", 2.0e-3)),
            connections=(ConnectionState(47, "broken"),),
        )
    )
    sur = QuasiStaticSurrogate(m0, np.arange(m0.seat.shape[0]), dx=0.1)
    pert = sur.perturbation_of(m1)
    pert.k[::5] *= 0.6
    sur.sweep(TRAIN, pert)
    totT = sur._tot[(TRAIN.offsets, TRAIN.axle_loads)][1]
    _, _, Ag = sur._active_set(sur.base_g, pert, sur._contact(sur.base_g[: sur.n_s], pert))
    assert not np.array_equal(Ag, sur.active_g)  # the voids changed the gravity contact set
    Dg, s_g, c_g = sur._update(Ag, pert)
    RT = sur._solve_D_T(totT, Dg, s_g, c_g)
    bad = changed_rows_nb(RT, sur.nl, pert.gap, Ag)
    act = ~sur.nl[None, :] | (RT[:, : sur.n_s] > pert.gap[None, :])
    assert np.array_equal(bad, np.nonzero(np.any(act != Ag[None, :], axis=1))[0])
    assert bad.size > 20
    R1, R0 = np.array(RT), np.array(totT)
    A1 = sur._fix_up(R1, bad, pert, sur._gravity_frame(pert, pert, Ag, Dg, s_g))
    A0 = sur._fix_up(R0, bad, pert, None)
    assert np.array_equal(A1, A0)
    assert np.any(A1 != Ag[None, :])  # the loaded sets really differ from gravity's
    # round-off of two Woodbury paths through 2 mm gap forces: ~1e-12 of the largest value
    # (a frame missing the joint or the voids' lift-off is wrong by percent)
    S1, S0 = R1[bad, sur.n_u :], R0[bad, sur.n_u :]
    assert np.max(np.abs(S1 - S0)) < 1e-10 * float(np.abs(S0).max())
    d1, d0 = R1[bad, : sur.n_s], R0[bad, : sur.n_s]
    assert np.max(np.abs(d1 - d0)) < 1e-10 * float(np.abs(d0).max())
    # only the fixed-up rows were written
    keep = np.setdiff1d(np.arange(RT.shape[0]), bad)
    assert np.array_equal(R1[keep], RT[keep])
