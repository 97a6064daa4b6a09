"""TrackSide.respond (the split passage's detailed track under prescribed wheel forces): its
window kernel (one LDLᵀ factor per window with the static contact set, the springs whose
contact state differs as a low-rank change) against the plain algorithm it replaces — every
step solved with the effective stiffness of the current contact set, the set iterated until
it holds — on the whole track, with voided bearers whose springs open and close under the
wheels; and the moving window against the whole track."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from crossover_twin.core.laws import support_in_contact_array
from crossover_twin.core.solver.cosim import CosimOptions, MovingForces, TrackResponse, TrackSide, VehicleSide


def _reference(ts: TrackSide, forces: MovingForces) -> tuple[np.ndarray, np.ndarray, int]:
    """The plain step: HHT-α over every free DOF, the support forces as perturbations of their
    static ones, a SuperLU factor per contact set; (rail deflection, seat rows, contact-set
    changes). The wheel paths (DOFs, weights, level at rest) are the track side's own."""
    track, opt = ts.track, ts.opt
    a0, a1, a2, a3, a4, a5, al, gam = (float(v) for v in opt.scheme()[:8])
    opa, dt = 1.0 + al, opt.dt_s
    srt = ts._srt
    nf = srt.order.size
    P = sp.csr_matrix((np.ones(nf), (np.arange(nf), srt.order)), shape=(nf, track.n_dof))
    M, Cl, Kl = ((P @ A @ P.T).tocsr() for A in (track.M, track.C, track.K))
    sup = track.supports
    B = (sup.B @ P.T).tocsr()
    Bt = B.T.tocsr()
    k, c = sup.k, sup.c
    nl = np.asarray(sup.nonlinear, dtype=bool)
    gap = np.where(nl, sup.gap, 0.0)
    ref = ts._ref
    d_s = sup.B @ ts.u_static
    F_s = np.where(ref, k * (d_s - gap), 0.0)
    S = (track.seat @ P.T).tocsr()
    seat_s = track.seat @ ts.u_static
    loc, wN, cloc, level = ts._paths(forces)
    Pw = forces.force_n
    wP = wN * Pw[:, :, None]
    base = level + cloc * Pw
    factors: dict[bytes, spla.SuperLU] = {}

    def solve(active: np.ndarray, rhs: np.ndarray) -> np.ndarray:
        key = np.packbits(active).tobytes()
        if key not in factors:
            ka, ca = np.where(active, k, 0.0), np.where(active, c, 0.0)
            A = a0 * M + opa * (a1 * (Cl + Bt @ sp.diags(ca) @ B) + Kl + Bt @ sp.diags(ka) @ B)
            factors[key] = spla.splu(A.tocsc())
        return factors[key].solve(rhs)

    def load(i: int) -> np.ndarray:
        f = np.zeros(nf)
        np.add.at(f, loc[i].ravel(), wP[i].ravel())
        return f

    ns1, nw = Pw.shape
    rec = opt.record_every
    defl = np.empty((ns1, nw))
    defl[0] = base[0]
    seats = np.tile(seat_s, (ns1 - 1) // rec + 1).reshape(-1, seat_s.size)
    du, dv, da, g_prev = (np.zeros(nf) for _ in range(4))
    f_prev = load(0)
    active = ref.copy()
    changes = 0
    for i in range(ns1 - 1):
        f_new = load(i + 1)
        mv = a0 * du + a2 * dv + a3 * da
        cv = a1 * du + a4 * dv + a5 * da
        base_rhs = M @ mv + opa * (Cl @ cv) + al * g_prev + opa * f_new - al * f_prev
        seen = set()
        for _ in range(50):
            ka, ca = np.where(active, k, 0.0), np.where(active, c, 0.0)
            un = solve(active, base_rhs + opa * (Bt @ (ca * (B @ cv) - (ka * (d_s - gap) - F_s))))
            new = support_in_contact_array(np.ascontiguousarray(d_s + B @ un), gap, nl)
            if np.array_equal(new, active) or np.packbits(new).tobytes() in seen:
                break
            seen.add(np.packbits(active).tobytes())
            active = new
            changes += 1
        an = a0 * (un - du) - a2 * dv - a3 * da
        vn = dv + dt * ((1.0 - gam) * da + gam * an)
        dF = np.where(active, k * (d_s + B @ un - gap) + c * (B @ vn), 0.0) - F_s
        g_prev = Cl @ vn + Kl @ un + Bt @ dF
        du, dv, da, f_prev = un, vn, an, f_new
        defl[i + 1] = base[i + 1] + np.einsum("ja,ja->j", wN[i + 1], du[loc[i + 1]])
        if (i + 1) % rec == 0:
            seats[(i + 1) // rec] = seat_s + S @ du
    return defl, seats, changes


@pytest.fixture(scope="module")
def voided():  # type: ignore[no-untyped-def]
    from crossover_twin.core.degradation import DegradationState, Void
    from crossover_twin.core.track.assembly import build_track
    from crossover_twin.core.vehicle import Consist, VehicleParams, build_train
    from crossover_twin.nodes.track_simulator import site_layout

    voids = DegradationState(voids=tuple(Void("down", b, "6ft", 1e-3) for b in (45, 47, 48, 49)))
    track = build_track(site_layout("default", 30.0, 60.0)).with_degradation(voids)
    train = build_train(Consist("one", (VehicleParams(),)))
    opt = CosimOptions(dt_s=2e-4, record_every=5)
    whole = TrackSide(track, opt, window=False)
    forces = VehicleSide(train, whole.composite_stiffness().equivalent(), 40.0, opt).first_guess()
    return track, opt, whole, forces


def _scale(r: TrackResponse) -> tuple[float, float]:
    return (float(np.abs(r.rail_deflection_m - r.rail_deflection_m[0]).max()),
            float(np.abs(r.seat_displacement_m - r.seat_displacement_m[0]).max()))


def test_whole_track_kernel_equals_the_plain_contact_set_step(voided) -> None:  # type: ignore[no-untyped-def]
    track, opt, whole, forces = voided
    r = whole.respond(forces)
    defl, seats, changes = _reference(whole, forces)
    assert r.n_active_set_changes > 0 and r.n_active_set_changes == changes
    sw, ss = _scale(r)
    assert np.abs(r.rail_deflection_m - defl).max() < 1e-8 * sw
    assert np.abs(r.seat_displacement_m - seats).max() < 1e-8 * ss


def test_moving_window_is_a_small_truncation_and_reuses_its_factors(voided) -> None:  # type: ignore[no-untyped-def]
    track, opt, whole, forces = voided
    ts = TrackSide(track, opt)
    r = ts.respond(forces)
    n_fac = ts.n_factorisations
    assert n_fac > 1 and r.n_active_set_changes > 0
    w = whole.respond(forces)
    sw, ss = _scale(w)
    # the fused solver's window rule (5 m margin): the moving window against the whole track
    assert np.abs(r.rail_deflection_m - w.rail_deflection_m).max() < 0.02 * sw
    assert np.abs(r.seat_displacement_m - w.seat_displacement_m).max() < 0.05 * ss
    again = ts.respond(forces)  # the windows' factors kept: none computed again, same answer
    assert ts.n_factorisations == n_fac
    assert np.array_equal(again.rail_deflection_m, r.rail_deflection_m)
    assert np.array_equal(again.seat_displacement_m, r.seat_displacement_m)
