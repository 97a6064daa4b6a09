"""numba kernels of the split passage's track side (:class:`~.cosim.TrackSide`): the HHT-α
step under prescribed wheel loads with the sparse LU factor of one contact set, run step after
step until the contact set changes (the driver then solves that step with the contact-set
iteration and resumes). Arrays in, arrays out; CSR matrices as (indptr, indices, data)."""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

from crossover_twin.core.laws import support_in_contact

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]
Int32Array = NDArray[np.int32]
Factor = tuple[Int32Array, Int32Array, FloatArray, Int32Array, Int32Array, FloatArray, Int32Array, Int32Array]
"""A sparse LU factor as the kernels take it: L, U in CSC (indptr, indices, data), perm_r, perm_c
(int32 indices: a third less memory for the cached factors)."""


@njit(cache=True)
def csr_matvec_nb(p: IntArray, i: IntArray, x: FloatArray, v: FloatArray, out: FloatArray,
                  scale: float, add: bool) -> None:
    """``out (+)= scale · A v`` for the CSR matrix (p, i, x)."""
    for r in range(p.shape[0] - 1):
        s = 0.0
        for k in range(p[r], p[r + 1]):
            s += x[k] * v[i[k]]
        if add:
            out[r] += scale * s
        else:
            out[r] = scale * s


@njit(cache=True)
def lu_solve_nb(Lp: Int32Array, Li: Int32Array, Lx: FloatArray, Up: Int32Array, Ui: Int32Array,
                Ux: FloatArray, perm_r: Int32Array, perm_c: Int32Array, b: FloatArray, work: FloatArray,
                x: FloatArray) -> None:
    """``x = A⁻¹ b`` from SuperLU's factor ``Pr A Pc = L U`` (L, U in CSC, diagonals stored;
    ``perm_r``, ``perm_c`` as ``scipy.sparse.linalg.SuperLU``)."""
    n = b.shape[0]
    for r in range(n):
        work[perm_r[r]] = b[r]
    for j in range(n):  # L y = Pr b
        d = 0.0
        for k in range(Lp[j], Lp[j + 1]):
            if Li[k] == j:
                d = Lx[k]
                break
        yj = work[j] / d
        work[j] = yj
        if yj != 0.0:
            for k in range(Lp[j], Lp[j + 1]):
                r = Li[k]
                if r > j:
                    work[r] -= Lx[k] * yj
    for j in range(n - 1, -1, -1):  # U z = y
        d = 0.0
        for k in range(Up[j], Up[j + 1]):
            if Ui[k] == j:
                d = Ux[k]
                break
        zj = work[j] / d
        work[j] = zj
        if zj != 0.0:
            for k in range(Up[j], Up[j + 1]):
                r = Ui[k]
                if r < j:
                    work[r] -= Ux[k] * zj
    for i in range(n):  # x = Pc z
        x[i] = work[perm_c[i]]


@njit(cache=True)
def wheel_load_nb(loc: IntArray, wP: FloatArray, k: int, f: FloatArray) -> None:
    """``f`` = the wheel loads of sample ``k`` on the free DOFs: ``loc`` (n_samples, n_wheels, 4)
    free DOF indices, ``wP`` the same shape: shape-function weight × force (0 off the rails)."""
    f[:] = 0.0
    for j in range(loc.shape[1]):
        for a in range(4):
            w = wP[k, j, a]
            if w != 0.0:
                f[loc[k, j, a]] += w


@njit(cache=True)
def track_steps_nb(k0: int, n_steps: int, coef: FloatArray, dt: float, rec: int,
                   mats: tuple[IntArray, IntArray, FloatArray, IntArray, IntArray, FloatArray,
                               IntArray, IntArray, FloatArray, IntArray, IntArray, FloatArray,
                               IntArray, IntArray, FloatArray, IntArray, IntArray, FloatArray],
                   fac: Factor,
                   springs: tuple[FloatArray, FloatArray, FloatArray, BoolArray, FloatArray, FloatArray],
                   active: BoolArray,
                   loads: tuple[IntArray, FloatArray, FloatArray, FloatArray, BoolArray, FloatArray],
                   state: tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray],
                   out: tuple[FloatArray, FloatArray]) -> int:
    """Steps ``k0 .. n_steps − 1`` (``coef`` HHT-α as ``CosimOptions.scheme``, ``dt`` [s],
    seat rows every ``rec`` steps) with the factor ``fac`` of the contact set ``active``, each
    as TrackSide's step (HHT-α, the supports' forces as perturbations of their static ones),
    until a step's result changes the contact set: returns that step's index (its state is not
    advanced), or ``n_steps``. ``mats``: CSR of M, C (structure), K (structure), B, Bᵀ and the
    seat read-out rows; ``springs``: k, c, gap, nonlinear, static compression, static force;
    ``loads``: wheel DOFs, weight × force, weight, rail level at rest (n_samples, n_wheels),
    on-rail mask, seat static values; ``state``: du, dv, da, g_prev, f_prev (in place);
    ``out``: rail deflection (n_samples, n_wheels), seat histories (n_rec, n_rows)."""
    a0, a1, a2, a3, a4, a5, al, gam = coef[0], coef[1], coef[2], coef[3], coef[4], coef[5], coef[6], coef[7]
    opa = 1.0 + al
    (Mp, Mi, Mx, Cp, Ci, Cx, Kp, Ki, Kx, Bp, Bi, Bx, Tp, Ti, Tx, Sp, Si, Sx) = mats
    (Lp, Li, Lx, Up, Ui, Ux, pr, pc) = fac
    (k_all, c_all, gap, nlm, d_s, F_s) = springs
    (loc, wP, wN, base, on, seat_static) = loads
    (du, dv, da, g_prev, f_prev) = state
    (defl, seat_out) = out
    nf = du.shape[0]
    ns = k_all.shape[0]
    mv = np.empty(nf)
    cv = np.empty(nf)
    rhs = np.empty(nf)
    f_new = np.empty(nf)
    work = np.empty(nf)
    un = np.empty(nf)
    an = np.empty(nf)
    vn = np.empty(nf)
    sv = np.empty(ns)
    d = np.empty(ns)
    bv = np.empty(ns)
    ka = np.where(active, k_all, 0.0)
    ca = np.where(active, c_all, 0.0)
    q = ka * (d_s - gap) - F_s
    for k in range(k0, n_steps):
        wheel_load_nb(loc, wP, k + 1, f_new)
        for i in range(nf):
            mv[i] = a0 * du[i] + a2 * dv[i] + a3 * da[i]
            cv[i] = a1 * du[i] + a4 * dv[i] + a5 * da[i]
        csr_matvec_nb(Mp, Mi, Mx, mv, rhs, 1.0, False)
        csr_matvec_nb(Cp, Ci, Cx, cv, rhs, opa, True)
        for i in range(nf):
            rhs[i] += al * g_prev[i] + opa * f_new[i] - al * f_prev[i]
        csr_matvec_nb(Bp, Bi, Bx, cv, sv, 1.0, False)
        for s in range(ns):
            sv[s] = ca[s] * sv[s] - q[s]
        csr_matvec_nb(Tp, Ti, Tx, sv, rhs, opa, True)
        lu_solve_nb(Lp, Li, Lx, Up, Ui, Ux, pr, pc, rhs, work, un)
        csr_matvec_nb(Bp, Bi, Bx, un, d, 1.0, False)
        changed = False
        for s in range(ns):
            d[s] += d_s[s]
            if support_in_contact(d[s], gap[s], nlm[s]) != active[s]:
                changed = True
                break
        if changed:
            return k
        for i in range(nf):
            an[i] = a0 * (un[i] - du[i]) - a2 * dv[i] - a3 * da[i]
            vn[i] = dv[i] + dt * ((1.0 - gam) * da[i] + gam * an[i])
        csr_matvec_nb(Bp, Bi, Bx, vn, bv, 1.0, False)
        for s in range(ns):
            sv[s] = (k_all[s] * (d[s] - gap[s]) + c_all[s] * bv[s]) if active[s] else 0.0
            sv[s] -= F_s[s]
        csr_matvec_nb(Cp, Ci, Cx, vn, g_prev, 1.0, False)
        csr_matvec_nb(Kp, Ki, Kx, un, g_prev, 1.0, True)
        csr_matvec_nb(Tp, Ti, Tx, sv, g_prev, 1.0, True)
        for i in range(nf):
            du[i] = un[i]
            dv[i] = vn[i]
            da[i] = an[i]
            f_prev[i] = f_new[i]
        for j in range(defl.shape[1]):
            v = base[k + 1, j]
            if on[k + 1, j]:
                for a in range(4):
                    v += wN[k + 1, j, a] * du[loc[k + 1, j, a]]
            defl[k + 1, j] = v
        if (k + 1) % rec == 0:
            row = (k + 1) // rec
            csr_matvec_nb(Sp, Si, Sx, du, seat_out[row], 1.0, False)
            for c in range(seat_out.shape[1]):
                seat_out[row, c] += seat_static[c]
    return n_steps
