"""numba kernel of the split passage's track side (:class:`~.cosim.TrackSide`): the HHT-α steps
of one moving window of the track under prescribed wheel loads.

The window is the fused solver's (:func:`~crossover_twin.core.solver.passage._window_system`):
its effective stiffness with the trackbed springs in their static contact state, factorised
once (sparse LDLᵀ in the along-x ordering). Per step: one solve of the predictor right-hand
side plus the wheel loads (:func:`~crossover_twin.core.solver._stages.ldl_solve_pairs`); the
springs whose contact state differs from the static one are a low-rank change of that factor
(:mod:`~crossover_twin.core.solver.lowrank`: their compliance columns, the capacitance
matrix), and the contact set is iterated until the corrected state confirms it; the accept
and the next right-hand side by one product over the paired [M, C] rows
(:func:`accept_direct`; the window's first right-hand side from the exact state images,
:func:`~crossover_twin.core.solver._stages.window_images` and ``predictor_rhs``). Arrays in,
arrays out.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from crossover_twin.core.laws import support_in_contact
from crossover_twin.core.solver import lowrank as lr
from crossover_twin.core.solver._stages import (
    ldl_solve_pairs,
    lu_solve,
    predictor_rhs,
    window_images,
)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

MAX_CONTACT_ITERATIONS = 50
"""Contact-set iterations of one step before the step is accepted with the last set [-]."""

FAIL_WHEEL_OUTSIDE, FAIL_SLOTS, FAIL_UNSUPPORTED = 1, 2, 3
"""Why :func:`track_window_nb` stopped early (``counts[2]``; 0: it did not): a loaded wheel DOF
outside the window, more changed springs in one step than compliance-column slots, a contact
set that leaves the track unsupported (a singular capacitance matrix)."""


@njit(inline="always")
def _spring_dot(sp_ptr: IntArray, sp_idx: IntArray, sp_val: FloatArray, q: int, x: FloatArray) -> float:
    """``b_q · x``: spring ``q``'s row of the compression operator times ``x``."""
    s = 0.0
    for z in range(sp_ptr[q], sp_ptr[q + 1]):
        s += sp_val[z] * x[sp_idx[z]]
    return s


@njit(cache=True)
def _column(sp_ptr: IntArray, sp_idx: IntArray, sp_val: FloatArray, q: int, fac: Any,
            col: FloatArray) -> None:
    """``col`` = K_eff⁻¹ b_qᵀ: the compliance column of spring ``q`` with the window's factor."""
    Lp, Li, Lx, Up, Ui, Ux = fac
    col[:] = 0.0
    for z in range(sp_ptr[q], sp_ptr[q + 1]):
        col[sp_idx[z]] += sp_val[z]
    lu_solve(Lp, Li, Lx, Up, Ui, Ux, col)


@njit(inline="always")
def accept_direct(r: FloatArray, MCp: Any, MCi: Any, MCv: FloatArray, coef: FloatArray, dt: float,
                  du: FloatArray, dv: FloatArray, da: FloatArray, rhs: FloatArray, ustar: FloatArray,
                  y1: FloatArray, y2: FloatArray) -> None:
    """The corrected state ``r`` accepted (Newmark update of du, dv, da) and the next step's
    predictor right-hand side into ``rhs`` and ``ustar``, by one product over the paired [M, C]
    rows (``MCv`` (nnz, 4) as :func:`~._stages.accept_track` takes them) of two vectors:
    ``rhs' = M y1 + C y2 + α/(1+α) rhs`` with ``y1 = a0 (1 − α/(1+α)) u + a2 v + a3 a`` and
    ``y2 = a1 u + (1+α)(a4 v + a5 a) + α v``. It is :func:`~._stages.predictor_rhs` with
    ``K u + f_nl = (rhs − a0 M u)/(1+α) − a1 C u`` (from ``K_eff u = rhs − (1+α) f_nl``, as
    accept_track uses it), without the state images accept_track carries."""
    a0, a1, a2, a3, a4, a5 = coef[0], coef[1], coef[2], coef[3], coef[4], coef[5]
    alpha, gam = coef[6], coef[7]
    opa = 1.0 + alpha
    g = alpha / opa
    n = r.shape[0]
    for i in range(n):
        un = r[i]
        an = a0 * (un - du[i]) - a2 * dv[i] - a3 * da[i]
        vn = dv[i] + dt * ((1.0 - gam) * da[i] + gam * an)
        du[i] = un
        dv[i] = vn
        da[i] = an
        y1[i] = a0 * (1.0 - g) * un + a2 * vn + a3 * an
        y2[i] = a1 * un + opa * (a4 * vn + a5 * an) + alpha * vn
    for p in range(MCp.shape[0] - 1):
        s0 = 0.0
        s1 = 0.0
        for q in range(MCp[p], MCp[p + 1]):
            c = MCi[q]
            x1 = y1[c]
            x2 = y2[c]
            s0 += MCv[q, 0] * x1 + MCv[q, 1] * x2
            s1 += MCv[q, 2] * x1 + MCv[q, 3] * x2
        i0 = 2 * p
        v0 = s0 + g * rhs[i0]
        rhs[i0] = v0
        ustar[i0] = v0
        if i0 + 1 < n:
            v1 = s1 + g * rhs[i0 + 1]
            rhs[i0 + 1] = v1
            ustar[i0 + 1] = v1


@njit(cache=True, fastmath=True)
def track_window_nb(
    steps: tuple[int, int, float, float, float, float, FloatArray, int],
    window: tuple[Any, ...],
    supports: tuple[Any, ...],
    readers: tuple[Any, ...],
    loads: tuple[IntArray, FloatArray, FloatArray, FloatArray],
    state: tuple[FloatArray, FloatArray, FloatArray, BoolArray, FloatArray],
    work: tuple[FloatArray, IntArray, BoolArray],
    out: tuple[FloatArray, FloatArray, IntArray],
) -> int:
    """Advance the track's window from step ``k0`` until the front passes ``x_switch`` or
    ``n_steps`` is reached; returns the next step index.

    ``steps``: (k0, n_steps, dt [s], speed [m/s], x of the front at step 0 [m], x_switch [m],
    ``coef`` HHT-α as ``CosimOptions.scheme``, seat rows every ``rec`` steps).
    ``window``: the factor (L, U in CSC as :func:`~._stages.lu_solve` takes them) and its L
    pairs (:func:`~._stages.ldl_solve_pairs`), the [M, C, K] pattern and the paired [M, C]
    rows of the window (``_window_system``), ``g2l`` (sorted DOF → local, −1 outside).
    ``supports``: the window's springs (local CSR rows of B, k, c, gap, nonlinear 0/1,
    static compression, static contact state 0/1, the rows of B padded to 4 entries (index,
    weight), the global number of each).
    ``readers``: the seat rows in the window (local CSR, output row, static value).
    ``loads`` (n_samples, n_wheels, 4): each wheel's sorted DOFs, weight × force, weight, and
    (n_samples, n_wheels) the rail level at rest under it. ``state``: du, dv, da (local,
    perturbation from the static state, in place), the contact state of every spring and the
    extra force [N] of those differing from the static state at the last step (global, in
    place). ``work``: compliance-column slots (n_slots, n), slot of each window spring (−1:
    none), history rows of the contact-set iteration (≥ MAX_CONTACT_ITERATIONS + 1, n_springs).
    ``out``: rail deflection under each wheel (n_samples, n_wheels), seat histories (n_rec,
    n_rows), counts [contact-set changes, cycles (added to), failure (``FAIL_*``, set when the
    kernel stops early at the returned step, whose state is not advanced)].

    Step n → n+1: ``K_eff u₀ = rhs + (1+α) f_wheels(n+1)`` (one solve); with C the springs
    whose state differs from the static one and δ = ±(k + a1 c) their change of stiffness
    (+ closing, − lifting off), their extra force is affine in their compression,
    ``e = δ d + e₀``, and ``u = u₀ − Z y``, ``(diag(1/((1+α)δ)) + G) y = d₀ + e₀/δ``, ``y =
    (1+α) e`` (Z their compliance columns, G = B_C Z). The contact state of every nonlinear
    spring is then read from ``u``; while it differs, C is updated and the step repeated (a
    repeated set ends the iteration with the last one, counted as a cycle)."""
    k0, n_steps, dt, speed, x_front0, x_switch, coef, rec = steps
    (fLp, fLi, fLx, fUp, fUi, fUx, pLp, pLi, pLv, pL10, pD0, pD1, Up, Ui, UV, MCp, MCi, MCv, g2l) = window
    (sp_ptr, sp_idx, sp_val, sp_k, sp_c, sp_gap, sp_nl, sp_ds, sp_ref, sp4_idx, sp4_val, sp_glob) = supports
    (seat_p, seat_i, seat_x, seat_row, seat_s) = readers
    (loc, wP, wN, base) = loads
    (du, dv, da, act_g, e_g) = state
    (slots, sp_slot, hist) = work
    (defl, seat_out, counts) = out
    fac = (fLp, fLi, fLx, fUp, fUi, fUx)
    a1, a4, a5, alpha = coef[1], coef[4], coef[5], coef[6]
    opa = 1.0 + alpha
    n = du.shape[0]
    ns = sp_k.shape[0]
    nw = loc.shape[1]
    n_slots = slots.shape[0]
    idl = float(1.0 / fUx[fUp[n] - 1]) if n % 2 == 1 else 0.0
    tMu = np.empty(n)
    tMv = np.empty(n)
    tMa = np.empty(n)
    tCu = np.empty(n)
    tCv = np.empty(n)
    tCa = np.empty(n)
    tKu = np.empty(n)
    rhs = np.empty(n)
    u0 = np.empty(n)
    u = np.empty(n)
    y1 = np.empty(n)
    y2 = np.empty(n)
    fnl = np.zeros(n)
    act = np.empty(ns, np.bool_)
    new = np.empty(ns, np.bool_)
    chg = np.empty(ns, np.int64)
    chg_prev = np.empty(ns, np.int64)
    delta = np.empty(ns)
    e0 = np.empty(ns)
    odelta = np.empty(ns)
    iota = np.arange(ns)
    e = np.empty(ns)
    e_l = np.zeros(ns)  # the extra force of each window spring at the last step
    nl_q = np.empty(ns, np.int64)  # the nonlinear springs (the others are always in contact)
    n_nl = 0
    n_used = 0
    for q in range(ns):
        act[q] = act_g[sp_glob[q]]
        e_l[q] = e_g[sp_glob[q]]
        new[q] = act[q]
        sp_slot[q] = -1
        if sp_nl[q] == 1:
            nl_q[n_nl] = q
            n_nl += 1
    # the nonlinear force of the last step (−wheel loads + the changed springs' extra forces)
    # for the predictor's α term
    for j in range(nw):
        for a in range(4):
            w = wP[k0, j, a]
            if w != 0.0 and g2l[loc[k0, j, a]] >= 0:
                fnl[g2l[loc[k0, j, a]]] -= w
    for q in range(ns):
        if act[q] != (sp_ref[q] == 1):
            eq = e_l[q]
            for z in range(sp_ptr[q], sp_ptr[q + 1]):
                fnl[sp_idx[z]] += sp_val[z] * eq
    m_prev = 0
    for q in range(ns):
        if act[q] != (sp_ref[q] == 1):
            chg_prev[m_prev] = q
            m_prev += 1
    m = 0
    dirty = True
    window_images(Up, Ui, UV, du, dv, da, tMu, tMv, tMa, tCu, tCv, tCa, tKu)
    predictor_rhs(coef, tMu, tMv, tMa, tCu, tCv, tCa, tKu, fnl, rhs, u0)
    k = k0
    while k < n_steps:
        xf = x_front0 + speed * ((k + 1) * dt)
        if xf > x_switch:
            break
        for j in range(nw):
            for a in range(4):
                w = wP[k + 1, j, a]
                if w != 0.0:
                    li = g2l[loc[k + 1, j, a]]
                    if li < 0:
                        counts[2] = FAIL_WHEEL_OUTSIDE
                        return k
                    u0[li] += opa * w
        ldl_solve_pairs(pLp, pLi, pLv, pL10, pD0, pD1, idl, u0)
        n_hist = 0
        while True:
            # the changed springs of the current contact set (listed again when it changed),
            # their stiffness change and affine force
            if dirty:
                m = 0
                for q in range(ns):
                    if act[q] != (sp_ref[q] == 1):
                        chg[m] = q
                        m += 1
                dirty = False
            for a in range(m):
                q = chg[a]
                kc = sp_k[q] + a1 * sp_c[q]
                bc = (a1 * _spring_dot(sp_ptr, sp_idx, sp_val, q, du)
                      + a4 * _spring_dot(sp_ptr, sp_idx, sp_val, q, dv)
                      + a5 * _spring_dot(sp_ptr, sp_idx, sp_val, q, da))
                if act[q]:  # closing (not in contact statically)
                    delta[a] = kc
                    e0[a] = -sp_k[q] * sp_gap[q] - a1 * sp_c[q] * sp_ds[q] - sp_c[q] * bc
                else:  # lifting off
                    delta[a] = -kc
                    e0[a] = -sp_k[q] * (sp_ds[q] - sp_gap[q]) + kc * sp_ds[q] + sp_c[q] * bc
            res = u0
            if m > 0:
                for i in range(n):
                    u[i] = u0[i]
                res = u
                if m > n_slots:
                    counts[2] = FAIL_SLOTS
                    return k
                for a in range(m):
                    if sp_slot[chg[a]] < 0:
                        if n_used == n_slots:  # free every slot; the set's columns are solved again
                            for q in range(ns):
                                sp_slot[q] = -1
                            n_used = 0
                            for b in range(a):
                                _column(sp_ptr, sp_idx, sp_val, chg[b], fac, slots[n_used])
                                sp_slot[chg[b]] = n_used
                                n_used += 1
                        _column(sp_ptr, sp_idx, sp_val, chg[a], fac, slots[n_used])
                        sp_slot[chg[a]] = n_used
                        n_used += 1
                # G = B_C Z (the changed springs' mutual compliance), the capacitance matrix
                # with their stiffness changes (1+α) δ, and its right-hand side
                G = np.empty((m, m))
                y = np.empty(m)
                for a in range(m):
                    qa = chg[a]
                    for b in range(m):
                        G[a, b] = _spring_dot(sp_ptr, sp_idx, sp_val, qa, slots[sp_slot[chg[b]]])
                    odelta[a] = opa * delta[a]
                    y[a] = sp_ds[qa] + _spring_dot(sp_ptr, sp_idx, sp_val, qa, u0) + e0[a] / delta[a]
                M = np.empty((m, m))
                lr.capacitance(G, iota, iota, odelta, m, M)
                if not lr.capacitance_solve(M, y):
                    counts[2] = FAIL_UNSUPPORTED
                    return k
                for a in range(m):
                    lr.axpy_row(u, slots, sp_slot[chg[a]], -y[a], 0, n)
                    e[a] = y[a] / opa
            same = True
            for t in range(n_nl):
                q = nl_q[t]
                d = (sp_ds[q] + sp4_val[q, 0] * res[sp4_idx[q, 0]] + sp4_val[q, 1] * res[sp4_idx[q, 1]]
                     + sp4_val[q, 2] * res[sp4_idx[q, 2]] + sp4_val[q, 3] * res[sp4_idx[q, 3]])
                new[q] = support_in_contact(d, sp_gap[q], True)
                if new[q] != act[q]:
                    same = False
            if same:
                break
            if lr.in_history(hist, n_hist, new) or n_hist >= MAX_CONTACT_ITERATIONS:
                counts[1] += 1  # a cycle between contact sets: keep the current one
                break
            for q in range(ns):
                hist[n_hist, q] = act[q]
            for t in range(n_nl):
                act[nl_q[t]] = new[nl_q[t]]
            dirty = True
            n_hist += 1
            counts[0] += 1
        # accept: the changed springs' forces, the state, the next predictor right-hand side
        for a in range(m_prev):
            e_l[chg_prev[a]] = 0.0
        for a in range(m):
            e_l[chg[a]] = e[a]
            chg_prev[a] = chg[a]
        m_prev = m
        # the next right-hand side into the buffer res is not (u0 at the loop's top)
        if m == 0:
            accept_direct(res, MCp, MCi, MCv, coef, dt, du, dv, da, rhs, u, y1, y2)
            u0, u = u, u0
        else:
            accept_direct(res, MCp, MCi, MCv, coef, dt, du, dv, da, rhs, u0, y1, y2)
        for j in range(nw):
            v = base[k + 1, j]
            for a in range(4):
                w = wN[k + 1, j, a]
                if w != 0.0:
                    v += w * du[g2l[loc[k + 1, j, a]]]
            defl[k + 1, j] = v
        if (k + 1) % rec == 0:
            row = (k + 1) // rec
            for i in range(seat_row.shape[0]):
                acc = seat_s[i]
                for z in range(seat_p[i], seat_p[i + 1]):
                    acc += seat_x[z] * du[seat_i[z]]
                seat_out[row, seat_row[i]] = acc
        k += 1
    for q in range(ns):
        act_g[sp_glob[q]] = act[q]
        e_g[sp_glob[q]] = e_l[q]
    return k
