"""numba kernels of the passage solver: sparse LDLᵀ of the window, compliance columns, the time step.

Arrays and scalars only; the driver (:mod:`crossover_twin.core.solver.passage`) builds them.
The reference algorithms they are tested against (SuperLU's LU, an envelope LDLᵀ, the
paired-column LU solve) are in ``test/core/solver/passage_reference.py``.

Factor of the window's effective stiffness: a sparse ``L D Lᵀ`` in the DOF-along-x ordering
(:func:`window_ldl`), solved by :func:`lu_solve` / :func:`ldl_solve_pairs`: ~7 entries per row
and triangle on the crossover window against 16.2 in its envelope (minimum degree: 5.8, not
worth a permutation per solve).

Compliance columns: ``K_eff⁻¹ e_j`` for the DOFs a wheel can load (the running rails) decay
by ~1e-13 within 5 m, so they are stored truncated (entries above 1e-13 of the largest) as
dense slices of the ordering: ``col_lo[j]``, ``col_ptr[j]``, ``col_end[j]``, ``col_val``.
They give the exact mutual compliance of the active elements for the Newton step and apply the
converged contact forces as a few short axpys instead of a second solve. A support spring that
changes state gets one column per spring row, ``K_eff⁻¹ Bᵀ_q``, cached in a slot.

Speed notes (measured): inside the step loop, do not call other njit functions with array
arguments in inner loops and do not make array views per step — numba increfs and decrefs
every array argument and view with an atomic instruction (this was ~28 % of the passage).
Index arrays of the hot loops are uint32: numba adds a negative-index wraparound to every
access with a signed index loaded from memory (``b[Li[q]]``), which blocks vectorisation (the
triangular solves ran 2× faster unsigned).
"""
from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

from crossover_twin.core.laws import hertz, support_in_contact, support_stretch
from crossover_twin.core.track.beam import clamped_compliance_nb, shape_w_nb

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
F32Array = NDArray[np.float32]
U32Array = NDArray[np.uint32]
IdxArray = NDArray[np.int64] | NDArray[np.uint32]


@njit(cache=True, fastmath=True)
def lu_solve(Lp: IdxArray, Li: IdxArray, Lx: FloatArray, Up: IdxArray, Ui: IdxArray, Ux: FloatArray,
             b: FloatArray) -> None:
    """Solve ``A x = b`` in place with a sparse factor ``A = L U`` in CSC storage (no
    permutation): ``L`` strictly lower (unit diagonal implied), ``U`` upper with the diagonal
    the LAST entry of each column (sorted row indices). Both sweeps are column-oriented
    scatters; zeros of the right-hand side are skipped (a unit vector touches only its reach)."""
    n = b.shape[0]
    for j in range(n):
        xj = b[j]
        if xj != 0.0:
            for q in range(Lp[j], Lp[j + 1]):
                b[Li[q]] -= Lx[q] * xj
    for j in range(n - 1, -1, -1):
        q1 = Up[j + 1] - 1
        xj = b[j] / Ux[q1]
        b[j] = xj
        if xj != 0.0:
            for q in range(Up[j], q1):
                b[Ui[q]] -= Ux[q] * xj


@njit(cache=True, fastmath=True)
def compliance_columns_lu(Lp: IntArray, Li: IntArray, Lx: FloatArray, Up: IntArray, Ui: IntArray,
                          Ux: FloatArray, cols: IntArray, rtol: float, xpos: FloatArray,
                          reach: float) -> tuple[IntArray, IntArray, FloatArray]:
    """``K_eff⁻¹ e_j`` for the columns ``cols``, with the sparse LU factor of :func:`lu_solve`,
    solved only over the DOFs within ``reach`` [m] of the column's own DOF (``xpos`` (n,) sorted
    positions): the forward sweep stops at ``x_j + reach``, the backward one at ``x_j − reach``.
    The dropped part of the forward solution is below ``rtol`` of the peak where the columns
    are used (reach ≥ 4.5 m on the default site, ``test_passage_solver``), so the result
    equals the full solve to that level at a fraction of the cost."""
    n = Up.shape[0] - 1
    lo = np.full(n, -1, np.int64)
    length = np.zeros(n, np.int64)
    cap = max(16, cols.shape[0] * 64)
    buf = np.empty(cap)
    start = np.zeros(n, np.int64)
    used = 0
    x = np.zeros(n)
    for c in range(cols.shape[0]):
        j = cols[c]
        ih = j
        while ih + 1 < n and xpos[ih + 1] <= xpos[j] + reach:
            ih += 1
        il = j
        while il > 0 and xpos[il - 1] >= xpos[j] - reach:
            il -= 1
        for i in range(il, ih + 1):
            x[i] = 0.0
        x[j] = 1.0
        for jj in range(j, ih + 1):
            xj = x[jj]
            if xj != 0.0:
                for q in range(Lp[jj], Lp[jj + 1]):
                    r = Li[q]
                    if r > ih:
                        break
                    x[r] -= Lx[q] * xj
        for jj in range(ih, il - 1, -1):
            q1 = Up[jj + 1] - 1
            xj = x[jj] / Ux[q1]
            x[jj] = xj
            if xj != 0.0:
                for q in range(q1 - 1, Up[jj] - 1, -1):
                    r = Ui[q]
                    if r < il:
                        break
                    x[r] -= Ux[q] * xj
        big = 0.0
        for i in range(il, ih + 1):
            if abs(x[i]) > big:
                big = abs(x[i])
        thr = rtol * big
        a = il
        while a < ih and abs(x[a]) <= thr:
            a += 1
        b = ih
        while b > a and abs(x[b]) <= thr:
            b -= 1
        ln = b - a + 1
        if used + ln > cap:
            cap2 = max(2 * cap, used + ln)
            nb = np.empty(cap2)
            nb[:used] = buf[:used]
            buf = nb
            cap = cap2
        buf[used:used + ln] = x[a:b + 1]
        lo[j] = a
        length[j] = ln
        start[j] = used
        used += ln
    outp = np.zeros(n + 1, np.int64)
    for j in range(n):
        outp[j + 1] = outp[j] + length[j]
    vals = np.empty(outp[n])
    for j in range(n):
        if length[j] > 0:
            vals[outp[j]:outp[j + 1]] = buf[start[j]:start[j] + length[j]]
    return lo, outp, vals


@njit(cache=True)
def build_pairs(Lp: IntArray, Li: IntArray, Lx: FloatArray, Up: IntArray, Ui: IntArray,
                Ux: FloatArray) -> tuple[U32Array, U32Array, FloatArray, FloatArray, U32Array,
                                         U32Array, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Column pairs (2p, 2p+1) of the sparse factor of :func:`window_ldl` for the paired
    solves (:func:`ldl_solve_pairs`): the two columns of a pair (w and θ of a rail node, w and r of a
    bearer node in the along-x ordering) have almost the same rows, so one sweep updates each
    row once for both (half the scatter chain). Returns (L pointers, rows, values (nnz, 2),
    L_{2p+1,2p}; U pointers, rows, values (nnz, 2), U_{2p,2p+1}, 1/U_{2p,2p}, 1/U_{2p+1,2p+1})."""
    n = Lp.shape[0] - 1
    npair = n // 2
    # L (forward sweep): pair p = columns 2p, 2p+1, rows below 2p+1 (union of the two)
    lptr = np.zeros(npair + 1, np.int64)
    mark = np.full(n, -1, np.int64)
    # count
    for p in range(npair):
        c0 = 2 * p
        c1 = c0 + 1
        cnt = 0
        for q in range(Lp[c0], Lp[c0 + 1]):
            r = Li[q]
            if r > c1 and mark[r] != p:
                mark[r] = p
                cnt += 1
        for q in range(Lp[c1], Lp[c1 + 1]):
            r = Li[q]
            if r > c1 and mark[r] != p:
                mark[r] = p
                cnt += 1
        lptr[p + 1] = lptr[p] + cnt
    lrow = np.empty(lptr[npair], np.uint32)
    lval = np.zeros((lptr[npair], 2))
    l10 = np.zeros(npair)
    pos = np.full(n, -1, np.int64)
    for p in range(npair):
        c0 = 2 * p
        c1 = c0 + 1
        k = lptr[p]
        for q in range(Lp[c0], Lp[c0 + 1]):
            r = Li[q]
            if r == c1:
                l10[p] = Lx[q]
            elif r > c1:
                pos[r] = k
                lrow[k] = r
                lval[k, 0] = Lx[q]
                k += 1
        for q in range(Lp[c1], Lp[c1 + 1]):
            r = Li[q]
            if r > c1:
                if pos[r] >= lptr[p] and pos[r] < k and lrow[pos[r]] == r:
                    lval[pos[r], 1] = Lx[q]
                else:
                    pos[r] = k
                    lrow[k] = r
                    lval[k, 1] = Lx[q]
                    k += 1
    # U (backward sweep): pair p = columns 2p, 2p+1, rows above 2p (union of the two)
    uptr = np.zeros(npair + 1, np.int64)
    mark[:] = -1
    for p in range(npair):
        c0 = 2 * p
        c1 = c0 + 1
        cnt = 0
        for c in range(c0, c1 + 1):
            for q in range(Up[c], Up[c + 1] - 1):
                r = Ui[q]
                if r < c0 and mark[r] != p:
                    mark[r] = p
                    cnt += 1
        uptr[p + 1] = uptr[p] + cnt
    urow = np.empty(uptr[npair], np.uint32)
    uval = np.zeros((uptr[npair], 2))
    u01 = np.zeros(npair)
    d0 = np.zeros(npair)
    d1 = np.zeros(npair)
    pos[:] = -1
    for p in range(npair):
        c0 = 2 * p
        c1 = c0 + 1
        k = uptr[p]
        d0[p] = Ux[Up[c0 + 1] - 1]
        d1[p] = Ux[Up[c1 + 1] - 1]
        for q in range(Up[c0], Up[c0 + 1] - 1):
            r = Ui[q]
            if r < c0:
                pos[r] = k
                urow[k] = r
                uval[k, 0] = Ux[q]
                k += 1
        for q in range(Up[c1], Up[c1 + 1] - 1):
            r = Ui[q]
            if r == c0:
                u01[p] = Ux[q]
            elif r < c0:
                if pos[r] >= uptr[p] and pos[r] < k and urow[pos[r]] == r:
                    uval[pos[r], 1] = Ux[q]
                else:
                    pos[r] = k
                    urow[k] = r
                    uval[k, 1] = Ux[q]
                    k += 1
    return (lptr.astype(np.uint32), lrow, lval, l10, uptr.astype(np.uint32), urow, uval, u01,
            1.0 / d0, 1.0 / d1)

@njit(cache=True, fastmath=True)
def ldl_solve_pairs(lptr: U32Array, lrow: U32Array, lval: FloatArray, l10: FloatArray,
                    id0: FloatArray, id1: FloatArray, idl: float, b: FloatArray) -> None:
    """``A x = b`` in place for a symmetric factor ``A = L D Lᵀ`` (:func:`window_ldl`) from the
    L column pairs of :func:`build_pairs` alone: the forward sweep as the paired LU solve of
    the test reference, the backward sweep ``x_c = b_c / D_c − Σ_{r>c} L_rc x_r`` as a
    gather over the same pairs' rows (the rows below a pair merge better than the rows above
    it: 24 % fewer entries than the U pairs on a crossover window). ``id0, id1``: 1/D of the
    pairs' columns, ``idl``: 1/D of the last column when n is odd. Equal to the paired LU
    solve up to rounding."""
    n = b.shape[0]
    npair = n // 2
    for p in range(npair):
        c0 = 2 * p
        x0 = b[c0]
        x1 = b[c0 + 1] - l10[p] * x0
        b[c0 + 1] = x1
        for q in range(lptr[p], lptr[p + 1]):
            r = lrow[q]
            b[r] -= lval[q, 0] * x0 + lval[q, 1] * x1
    if n % 2 == 1:  # the last column alone (L has nothing below it)
        b[n - 1] *= idl
    for p in range(npair - 1, -1, -1):
        c0 = 2 * p
        t0 = 0.0
        t1 = 0.0
        for q in range(lptr[p], lptr[p + 1]):
            x = b[lrow[q]]
            t0 += lval[q, 0] * x
            t1 += lval[q, 1] * x
        x1 = b[c0 + 1] * id1[p] - t1
        x0 = b[c0] * id0[p] - l10[p] * x1 - t0
        b[c0] = x0
        b[c0 + 1] = x1


@njit(cache=True)
def pair_rows(ptr: U32Array, idx: U32Array, vals: FloatArray) -> tuple[U32Array, U32Array, FloatArray]:
    """Rows (2p, 2p+1) of a CSR pattern with per-entry values ``vals`` (nnz, k) merged: the
    union of their columns with values (nnz_p, 2k) (zero where a row has no entry; for odd n
    the last pair's second row is empty). One gather of the vector per merged entry serves
    both rows."""
    n = ptr.shape[0] - 1
    k = vals.shape[1]
    npair = (n + 1) // 2
    pptr = np.zeros(npair + 1, np.int64)
    mark = np.full(n, -1, np.int64)
    for p in range(npair):
        cnt = 0
        for r in range(2 * p, min(2 * p + 2, n)):
            for q in range(ptr[r], ptr[r + 1]):
                c = idx[q]
                if mark[c] != p:
                    mark[c] = p
                    cnt += 1
        pptr[p + 1] = pptr[p] + cnt
    pidx = np.empty(pptr[npair], np.uint32)
    pval = np.zeros((pptr[npair], 2 * k))
    pos = np.full(n, -1, np.int64)
    for p in range(npair):
        z = pptr[p]
        for r in range(2 * p, min(2 * p + 2, n)):
            h = r - 2 * p
            for q in range(ptr[r], ptr[r + 1]):
                c = idx[q]
                if pos[c] < pptr[p] or pos[c] >= z or pidx[pos[c]] != c:
                    pos[c] = z
                    pidx[z] = c
                    z += 1
                for t in range(k):
                    pval[pos[c], h * k + t] = vals[q, t]
    return pptr.astype(np.uint32), pidx, pval


@njit(cache=True)
def window_ldl(ptr: IdxArray, idx: IdxArray, val: FloatArray) -> tuple[IntArray, IntArray, FloatArray,
                                                                       IntArray, IntArray, FloatArray]:
    """Sparse ``A = L D Lᵀ`` of a symmetric positive definite matrix in its given ordering, as
    the six CSC arrays of :func:`lu_solve` (``U = D Lᵀ``, diagonal last in each column; equal
    to SuperLU's LU in the same order up to rounding). ``ptr, idx, val``: CSR with sorted columns, full
    pattern (both triangles). Up-looking factorisation over the elimination tree (symbolic,
    then numeric; the LDL algorithm of T. A. Davis). Raises ArithmeticError on a pivot ≤ 0."""
    n = ptr.shape[0] - 1
    parent = np.full(n, -1, np.int64)
    flag = np.full(n, -1, np.int64)
    lnz = np.zeros(n, np.int64)
    for k in range(n):
        flag[k] = k
        for p in range(ptr[k], ptr[k + 1]):
            i = int(idx[p])
            if i >= k:
                break
            while flag[i] != k:
                if parent[i] == -1:
                    parent[i] = k
                lnz[i] += 1
                flag[i] = k
                i = parent[i]
    Lp = np.zeros(n + 1, np.int64)
    for k in range(n):
        Lp[k + 1] = Lp[k] + lnz[k]
    Li = np.empty(Lp[n], np.int64)
    Lx = np.empty(Lp[n])
    D = np.empty(n)
    y = np.zeros(n)
    pattern = np.empty(n, np.int64)
    for k in range(n):
        lnz[k] = 0
        flag[k] = -1
    for k in range(n):
        top = n
        flag[k] = k
        for p in range(ptr[k], ptr[k + 1]):
            i = int(idx[p])
            if i > k:
                break
            y[i] += val[p]
            ln = 0
            while flag[i] != k:
                pattern[ln] = i
                ln += 1
                flag[i] = k
                i = parent[i]
            while ln > 0:
                top -= 1
                ln -= 1
                pattern[top] = pattern[ln]
        dk = y[k]
        y[k] = 0.0
        for t in range(top, n):
            i = pattern[t]
            yi = y[i]
            y[i] = 0.0
            p2 = Lp[i] + lnz[i]
            for p in range(Lp[i], p2):
                y[Li[p]] -= Lx[p] * yi
            lki = yi / D[i]
            dk -= lki * yi
            Li[p2] = k
            Lx[p2] = lki
            lnz[i] += 1
        if not dk > 0.0:
            raise ArithmeticError("matrix is not positive definite")
        D[k] = dk
    # U = D Lᵀ in CSC: column j holds the entries of row j of L (scaled), then the diagonal
    cnt = np.ones(n, np.int64)
    for p in range(Lp[n]):
        cnt[Li[p]] += 1
    Up = np.zeros(n + 1, np.int64)
    for j in range(n):
        Up[j + 1] = Up[j] + cnt[j]
    Ui = np.empty(Up[n], np.int64)
    Ux = np.empty(Up[n])
    fill = Up[:n].copy()
    for i in range(n):  # column i of L in increasing row order -> rows of U columns sorted
        for p in range(Lp[i], Lp[i + 1]):
            jj = Li[p]
            Ui[fill[jj]] = i
            Ux[fill[jj]] = D[i] * Lx[p]
            fill[jj] += 1
    for j in range(n):
        Ui[fill[j]] = j
        Ux[fill[j]] = D[j]
    return Lp, Li, Lx, Up, Ui, Ux


@njit(cache=True)
def local_rows(ptr: IdxArray, idx: IdxArray, val: FloatArray, rows: IntArray,
               i0: int) -> tuple[IntArray, IntArray, FloatArray]:
    """Rows ``rows`` of a CSR matrix (``ptr, idx, val``) with the column indices shifted by
    ``-i0`` (the window's local numbering): (row pointers, local columns, values)."""
    nr = rows.shape[0]
    lp = np.zeros(nr + 1, np.int64)
    for k in range(nr):
        q = rows[k]
        lp[k + 1] = lp[k] + ptr[q + 1] - ptr[q]
    li = np.empty(lp[nr], np.int64)
    lv = np.empty(lp[nr])
    for k in range(nr):
        q = rows[k]
        z = lp[k]
        for t in range(ptr[q], ptr[q + 1]):
            li[z] = idx[t] - i0
            lv[z] = val[t]
            z += 1
    return lp, li, lv


@njit(cache=True)
def padded_rows(ptr: IntArray, idx: IntArray, val: FloatArray) -> tuple[U32Array, FloatArray]:
    """CSR rows of at most 4 entries (the caller checks) as (n, 4) index / value arrays,
    padded with index 0 and weight 0."""
    nr = ptr.shape[0] - 1
    pi = np.zeros((nr, 4), np.uint32)
    pv = np.zeros((nr, 4))
    for q in range(nr):
        for t in range(ptr[q], ptr[q + 1]):
            pi[q, t - ptr[q]] = idx[t]
            pv[q, t - ptr[q]] = val[t]
    return pi, pv


@njit(cache=True)
def window_csr_sel(ptr: IdxArray, idx: IdxArray, sel: IntArray,
                   g2l: IntArray) -> tuple[IntArray, IntArray, IntArray, int]:
    """The CSR rows of a window of one or more index ranges (sub-windows):
    rows ``sel`` (sorted global indices, the local DOFs in order) and the columns with
    ``g2l[c] >= 0`` (``g2l``: global → local index, −1 outside the window). Returns (row
    pointers, local columns, positions in ``idx``, bandwidth in local indices)."""
    n = sel.shape[0]
    cnt = 0
    for k in range(n):
        i = sel[k]
        for q in range(ptr[i], ptr[i + 1]):
            if g2l[idx[q]] >= 0:
                cnt += 1
    wp = np.zeros(n + 1, np.int64)
    wi = np.empty(cnt, np.int64)
    wq = np.empty(cnt, np.int64)
    z = 0
    bw = 0
    for k in range(n):
        i = sel[k]
        for q in range(ptr[i], ptr[i + 1]):
            c = g2l[idx[q]]
            if c >= 0:
                wi[z] = c
                wq[z] = q
                dd = c - k if c > k else k - c
                if dd > bw:
                    bw = dd
                z += 1
        wp[k + 1] = z
    return wp, wi, wq, bw


@njit(cache=True)
def window_maps(starts: IntArray, ends: IntArray,
                g2l: IntArray) -> tuple[IntArray, IntArray, IntArray]:
    """The window of the sorted, disjoint index ranges ``starts[k]:ends[k]``: (sel — the
    global index of each local DOF, numbered range after range; l_rlo, l_rhi — the local
    bounds of each DOF's range), and ``g2l`` (global → local, −1 outside) filled in place."""
    n = 0
    for k in range(starts.shape[0]):
        n += ends[k] - starts[k]
    sel = np.empty(n, np.int64)
    l_rlo = np.empty(n, np.int64)
    l_rhi = np.empty(n, np.int64)
    g2l[:] = -1
    z = 0
    for k in range(starts.shape[0]):
        z0 = z
        z1 = z + ends[k] - starts[k]
        for g in range(starts[k], ends[k]):
            sel[z] = g
            g2l[g] = z
            l_rlo[z] = z0
            l_rhi[z] = z1
            z += 1
    return sel, l_rlo, l_rhi


@njit(cache=True)
def rows_in(lo: IntArray, hi: IntArray, g2l: IntArray) -> IntArray:
    """Rows whose column span ``lo[q]..hi[q]`` (−1: empty row) lies in ONE index range of the
    window (``g2l``: global → local, −1 outside)."""
    cnt = 0
    out = np.empty(lo.shape[0], np.int64)
    for q in range(lo.shape[0]):
        a = lo[q]
        if a < 0:
            continue
        la = g2l[a]
        lb = g2l[hi[q]]
        if la >= 0 and lb >= 0 and lb - la == hi[q] - a:
            out[cnt] = q
            cnt += 1
    return out[:cnt].copy()


@njit(cache=True)
def local_rows_map(ptr: IdxArray, idx: IdxArray, val: FloatArray, rows: IntArray,
                   g2l: IntArray) -> tuple[IntArray, IntArray, FloatArray]:
    """:func:`local_rows` with the columns mapped by ``g2l`` (global → local index; every
    column of those rows must be in the window) instead of shifted by ``-i0``."""
    nr = rows.shape[0]
    lp = np.zeros(nr + 1, np.int64)
    for k in range(nr):
        q = rows[k]
        lp[k + 1] = lp[k] + ptr[q + 1] - ptr[q]
    li = np.empty(lp[nr], np.int64)
    lv = np.empty(lp[nr])
    for k in range(nr):
        q = rows[k]
        z = lp[k]
        for t in range(ptr[q], ptr[q + 1]):
            li[z] = g2l[idx[t]]
            lv[z] = val[t]
            z += 1
    return lp, li, lv


@njit(inline="always")
def _clip_column(
    k: int, lj: int, fa: float, l2g: IdxArray, gcol_lo: IntArray, gcol_ptr: IntArray, gcol_end: IntArray,
    l_rlo: IntArray, l_rhi: IntArray, ap_lo: IntArray, ap_hi: IntArray, ap_base: IntArray, ap_f: FloatArray,
) -> None:
    """Slot ``k`` of a fused column pass: the stored compliance column of window DOF ``lj``
    (global ``l2g[lj]``) clipped to the index range of that DOF's sub-window (local = global −
    shift), as rows ``[ap_lo, ap_hi)`` of ``gcol_val[ap_base + row]``, with its force factor
    ``fa``. Inlined at Numba IR level: a call with array arguments would cost an NRT
    incref/decref pair per array."""
    gj = l2g[lj]
    ca = gcol_lo[gj] - (gj - lj)
    rlo = l_rlo[lj]
    rhi = l_rhi[lj]
    ap_lo[k] = ca if ca > rlo else rlo
    e = ca + gcol_end[gj] - gcol_ptr[gj]
    ap_hi[k] = e if e < rhi else rhi
    ap_base[k] = gcol_ptr[gj] - ca
    ap_f[k] = fa


@njit(inline="always")
def _axpy_outside(
    r: FloatArray, gcol_val: FloatArray, ap_lo: IntArray, ap_hi: IntArray, ap_base: IntArray,
    ap_f: FloatArray,
    na: int, ilo: int, ihi: int,
) -> None:
    """``r −= f_a · column_a`` for the ``na`` clipped columns of a fused pass, over the rows
    OUTSIDE ``[ilo, ihi)`` (the rows all of them cover, which the caller does in one pass).
    Unsigned offsets instead of views: no wraparound test and no NRT
    incref/decref pair per view."""
    for a in range(na):
        fa = ap_f[a]
        b0 = ap_base[a]
        for seg in range(2):
            z0 = ap_lo[a] if seg == 0 else (ihi if ihi > ap_lo[a] else ap_lo[a])
            z1 = (ilo if ilo < ap_hi[a] else ap_hi[a]) if seg == 0 else ap_hi[a]
            if z1 > z0:
                ur = np.uint64(z0)
                ug = np.uint64(b0 + z0)
                for z in range(np.uint64(z1 - z0)):
                    r[ur + z] -= fa * gcol_val[ug + z]


@njit(cache=True, fastmath=True)
def run_window(
    steps: tuple[int, int, float, float, float, float, FloatArray, int],
    window: tuple[IntArray, IntArray, IntArray, U32Array, U32Array, FloatArray, U32Array, U32Array,
                  FloatArray, U32Array, U32Array, FloatArray, U32Array, U32Array, FloatArray, U32Array,
                  U32Array, FloatArray, FloatArray, FloatArray, FloatArray, IntArray, IntArray, IntArray,
                  FloatArray, IntArray, FloatArray, float, IntArray, FloatArray],
    state: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
    rails: tuple[FloatArray, IntArray, IntArray, FloatArray, FloatArray, FloatArray, FloatArray, IntArray,
                 IntArray, FloatArray],
    vehicle: tuple[FloatArray, FloatArray, IntArray, IntArray, FloatArray, FloatArray, FloatArray, FloatArray,
                   FloatArray, FloatArray, FloatArray, FloatArray, IntArray, FloatArray, IntArray, IntArray,
                   IntArray, IntArray],
    excitation: tuple[float, float, FloatArray],
    supports: tuple[IntArray, IntArray, FloatArray, FloatArray, FloatArray, FloatArray, IntArray, FloatArray,
                    IntArray, FloatArray, U32Array, FloatArray, IntArray, IntArray],
    readers: tuple[IntArray, IntArray, FloatArray, IntArray, FloatArray, IntArray, IntArray, FloatArray,
                   IntArray, IntArray, FloatArray, IntArray, FloatArray, FloatArray, FloatArray, FloatArray],
    outputs: tuple[F32Array, F32Array, F32Array, F32Array, F32Array, F32Array, FloatArray, FloatArray,
                   FloatArray, FloatArray, FloatArray, FloatArray, IntArray, FloatArray, IntArray],
) -> int:
    """Advance the coupled system from ``step0`` until the front wheel passes ``x_switch`` or
    ``step_end`` is reached; returns the next step index.

    The inputs come in bundles (tuples, unpacked below in this order): ``steps`` the time and
    the scheme; ``window`` the window's DOFs, factor, structure products and compliance
    columns; ``state`` the track state; ``rails`` the running rails; ``vehicle`` the train;
    ``excitation`` the wheel trajectories; ``supports`` the trackbed springs in the window;
    ``readers`` the seat and connection rows; ``outputs`` the histories and peaks written.

    The window: ``l2g`` (n,) the sorted (global) index of each local DOF — one or more index
    ranges numbered consecutively (sub-windows), ``l_rlo`` / ``l_rhi`` the local
    bounds of each DOF's range (a stored rail column, contiguous in the global ordering, is
    mapped by its DOF's shift ``l2g[j] − j`` and clipped to that range); ``wheel_mate`` the
    other wheel of each wheel's axle (−1: none; both apply their columns in one pass);
    ``col_rtol`` the truncation of the slot columns of lifted springs.
    ``coef`` = [a0, a1, a2, a3, a4, a5, alpha, gamma, beta] of HHT-α (see passage.py); ``UV``
    (nnz, 3) holds [M, C, K] of the window on the pattern ``Up, Ui`` (used once, to set up the
    images M·u, M·v, M·a, C·u, C·v, C·a, K·u of the state); ``MCv`` (nnz, 2) holds [M, C] on
    the row pairs ``MCp, MCi`` of :func:`pair_rows` as (nnz, 4) [M, C of row 2p, M, C of row
    2p+1] (one product per step: the predictor needs no K product).
    Vehicle: the predictor u*_v = ``qv`` + P1 u_v + P2 v_v + P3 a_v + α K_v,eff⁻¹ f_nl,v with
    ``qv`` = K_v,eff⁻¹ f_g, P1 = K_v,eff⁻¹ (a0 M + (1+α) a1 C + α K), P2 = K_v,eff⁻¹ (a2 M +
    ((1+α) a4 + α) C), P3 = K_v,eff⁻¹ (a3 M + (1+α) a5 C), all block diagonal (one block per
    vehicle), comes as ``Pcat`` (nv, 4 b_max): row i holds [P1, P2, P3, α K_v,eff⁻¹] over the
    b columns of its block side by side, so u*_v,i is one dot product with the stacked state.
    The accept: u_v = u*_v − (1+α) KWg ψ, ``KWg`` (nv, nw) = K_v,eff⁻¹ W_gᵀ within each
    vehicle's block, over the wheels ``[wv_lo[i], wv_hi[i])`` of DOF i's vehicle.
    ``du, dv, da`` (track perturbation from the static state, window DOFs) and ``uv, vv, av``
    (vehicle, total) are updated in place. Per step: one envelope solve (linear predictor),
    a Newton iteration on the compressions of the active elements (wheels and the supports
    whose contact state differs from the static one) with their exact mutual compliance, and
    the converged forces applied through the compliance columns.
    """
    # time and scheme
    step0, step_end, dt, speed, x_front0, x_switch, coef, rec_every = steps
    # track window (local DOF q = sorted DOF l2g[q]; one or more index ranges)
    (l2g, l_rlo, l_rhi, fLp, fLi, fLx, fUp, fUi, fUx, Up, Ui, UV, MCp, MCi, MCv,
     pLp, pLi, pLv, pL10, pD0, pD1, gcol_lo, gcol_ptr, gcol_end, gcol_val, dof_slot, slots,
     col_rtol, gmap, u_static) = window
    du, dv, da, fnl_prev = state
    # running rails (global DOF numbering; gmap → local)
    rail_x, rail_w, rail_t, rail_L, rail_phi, rail_EI, rail_kGA, rail_ptr, rail_ept, rail_end_level = rails
    (Pcat, KWg, wv_lo, wv_hi, qv, uv, vv, av, fnlv_prev, Wg, Gvv, wheel_off, wheel_side, wheel_ch,
     vb_lo, vb_hi, wheel_veh, wheel_mate) = vehicle
    ex_x0, ex_dx, ex_eta = excitation
    # supports in the window (local B rows)
    (sp_ptr, sp_idx, sp_val, sp_k, sp_c, sp_gap, sp_nl, sp_ds, sp_ref, sp_w, sp4_idx, sp4_val,
     side_ptr, side_q) = supports
    (seat_p, seat_i, seat_x, seat_row, seat_s, cv_p, cv_i, cv_x, cr_p, cr_i, cr_x,
     conn_row, conn_kv, conn_kr, conn_sv, conn_sr) = readers
    (out_P, out_wr, out_seat, out_bal, out_cf, out_ct, pk_seat_max, pk_seat_min, pk_bal, pk_cf,
     pk_ct, pk_P, bal_rows, bal_work, stats) = outputs
    a0, a1, a2, a3, a4, a5 = coef[0], coef[1], coef[2], coef[3], coef[4], coef[5]
    alpha = coef[6]
    gam = coef[7]
    n = du.shape[0]
    nv = uv.shape[0]
    nw = wheel_off.shape[0]
    ns = sp_k.shape[0]
    nslot = slots.shape[0]
    mmax = nw + ns
    opa = 1.0 + alpha
    iopa = 1.0 / opa
    r = np.empty(n)
    ustar = np.empty(n)
    # 1/D of the last column when n is odd (the diagonal is last in each U column)
    idl = float(1.0 / fUx[fUp[n] - 1]) if n % 2 == 1 else 0.0
    rhs = np.empty(n)
    pmv = np.empty(n + 1)
    pcv = np.empty(n + 1)
    # images of the track state (K-free predictor): M·du, M·dv, M·da, C·du, C·dv, C·da, K·du,
    # set up exactly here and carried by the Newmark recursion
    tMu = np.zeros(n)
    tMv = np.zeros(n)
    tMa = np.zeros(n)
    tCu = np.zeros(n)
    tCv = np.zeros(n)
    tCa = np.zeros(n)
    tKu = np.zeros(n)
    for i in range(n):
        for q in range(Up[i], Up[i + 1]):
            c = Ui[q]
            tMu[i] += UV[q, 0] * du[c]
            tMv[i] += UV[q, 0] * dv[c]
            tMa[i] += UV[q, 0] * da[c]
            tCu[i] += UV[q, 1] * du[c]
            tCv[i] += UV[q, 1] * dv[c]
            tCa[i] += UV[q, 1] * da[c]
            tKu[i] += UV[q, 2] * du[c]
    rv = np.empty(nv)
    uvs = np.empty(nv)
    el_type = np.zeros(mmax, np.int64)
    el_id = np.zeros(mmax, np.int64)
    el_nt = np.zeros(mmax, np.int64)
    el_li = np.zeros((mmax, 4), np.int64)
    el_bv = np.zeros((mmax, 4))
    el_s0 = np.zeros(mmax)
    el_e = np.zeros(mmax)
    el_gff = np.zeros(mmax)
    s = np.zeros(mmax)
    psi = np.zeros(mmax)
    dpsi = np.zeros(mmax)
    S = np.zeros((mmax, mmax))
    J = np.zeros((mmax, mmax))
    R = np.zeros(mmax)
    Jc = np.zeros((mmax, mmax))
    Rc = np.zeros(mmax)
    comp = np.zeros(mmax, np.int64)
    members = np.zeros(mmax, np.int64)
    in_set = np.zeros(ns, np.int64)
    dofs = np.empty(4, np.int64)
    Nw = np.empty(4)
    wheel_level = np.zeros(nw)
    # contact force of each wheel at the last step (the Newton start of the next):
    # from the recorded (float32) history at the window start — only a starting point
    psi_w = np.empty(nw)
    for w in range(nw):
        psi_w[w] = out_P[step0, w]
    wheel_node = np.full(nw, -1, np.int64)
    # the vehicle state stacked per block as [u_v, v_v, a_v, f_nl,v] (the right operand of
    # Pcat's rows), kept in step with uv, vv, av, fnlv_prev
    zv = np.empty(4 * nv)
    for i in range(nv):
        lo = vb_lo[i]
        bl = vb_hi[i] - lo
        zv[4 * lo + i - lo] = uv[i]
        zv[4 * lo + bl + i - lo] = vv[i]
        zv[4 * lo + 2 * bl + i - lo] = av[i]
        zv[4 * lo + 3 * bl + i - lo] = fnlv_prev[i]
    fnl_idx = np.zeros(4 * mmax, np.int64)
    fnl_cnt = 0
    seat_val = np.empty(seat_row.shape[0])
    # in_set: the nonlinear springs whose state differs from the reference (set at the end of
    # each step in the support-force loop; none at the window start: the state
    # carried over is re-tested in the step)
    n_used = 0
    for q in range(n):
        if dof_slot[q] >= 0:
            n_used += 1
    # compliance columns of lifted springs: one per spring ROW, K_eff⁻¹ Bᵀ_q (not one per
    # DOF: that would be 4 slot columns per Gauss spring), applied over their range above col_rtol
    sp_slot = np.full(ns, -1, np.int64)
    slot_lo = np.zeros(nslot, np.int64)
    slot_hi = np.full(nslot, n, np.int64)
    # support compressions d = d_static + B du and their rates B dv, B da: set up
    # here, then one gather per spring and step (d from the corrected state) and the Newmark
    # recursion for the rates, exact up to rounding as B is constant
    sd = np.empty(ns)
    svd = np.empty(ns)
    sad = np.empty(ns)
    dnew = np.empty(ns)
    fq = np.empty(ns)
    ap_lo = np.zeros(8, np.int64)
    ap_hi = np.zeros(8, np.int64)
    ap_base = np.zeros(8, np.int64)
    ap_f = np.zeros(8)
    axle_done = np.zeros(nw, np.int64)
    for q in range(ns):
        d = sp_ds[q]
        vq = 0.0
        aq = 0.0
        for z in range(sp_ptr[q], sp_ptr[q + 1]):
            d += sp_val[z] * du[sp_idx[z]]
            vq += sp_val[z] * dv[sp_idx[z]]
            aq += sp_val[z] * da[sp_idx[z]]
        sd[q] = d
        svd[q] = vq
        sad[q] = aq

    step = step0
    while step < step_end:
        t1 = (step + 1) * dt
        xf = x_front0 + speed * t1
        if xf > x_switch:
            break
        # ---- linear predictor -----------------------------------------------------------
        # rhs = A1 du + A2 dv + A3 da + α f_nl(n), A1 = a0 M + (1+α) a1 C + α K,
        # A2 = a2 M + ((1+α) a4 + α) C, A3 = a3 M + (1+α) a5 C — from the carried images
        # (after the first step of a window it is formed in the image recursion's loop)
        if step == step0:
            for i in range(n):
                acc = (a0 * tMu[i] + a2 * tMv[i] + a3 * tMa[i]
                       + opa * (a1 * tCu[i] + a4 * tCv[i] + a5 * tCa[i])
                       + alpha * (tCv[i] + tKu[i] + fnl_prev[i]))
                rhs[i] = acc
                ustar[i] = acc
        # the symmetric solve from the L pairs alone
        ldl_solve_pairs(pLp, pLi, pLv, pL10, pD0, pD1, idl, ustar)
        # vehicle: the matrices are block diagonal (one block per vehicle, no couplers)
        # with K_v,eff⁻¹ premultiplied (Pcat, qv from passage.py): one dot product of length
        # 4b per row with the stacked state zv
        for i in range(nv):
            acc = qv[i]
            zb = np.uint64(4 * vb_lo[i])
            for t in range(np.uint64(4 * (vb_hi[i] - vb_lo[i]))):
                acc += Pcat[i, t] * zv[zb + t]
            uvs[i] = acc
        # ---- wheels --------------------------------------------------------------------
        m = 0
        for w in range(nw):
            xw = xf - wheel_off[w]
            rl = wheel_side[w]
            p0 = rail_ptr[rl]
            p1 = rail_ptr[rl + 1]
            e0 = rail_ept[rl]
            # the wheel's rail node: from last step's by a forward walk (the wheels only move
            # forward), a binary search at the window start — the same node as
            # the element search (largest node ≤ x, at most the last element's start)
            on = xw >= rail_x[p0] and xw <= rail_x[p1 - 1]
            lo = wheel_node[w]
            if on:
                if lo < p0 or lo > p1 - 2 or rail_x[lo] > xw:
                    lo = p0
                    hi = p1 - 1
                    while hi - lo > 1:
                        mid = (lo + hi) // 2
                        if rail_x[mid] <= xw:
                            lo = mid
                        else:
                            hi = mid
                else:
                    while lo + 1 < p1 - 1 and rail_x[lo + 1] <= xw:
                        lo += 1
                wheel_node[w] = lo
                ee = e0 + lo - p0
                Le = rail_L[ee]
                xi = (xw - rail_x[lo]) / Le
                ph = rail_phi[ee]
                shape_w_nb(xi, Le, ph, Nw)
                dofs[0] = rail_w[lo]
                dofs[1] = rail_t[lo]
                dofs[2] = rail_w[lo + 1]
                dofs[3] = rail_t[lo + 1]
            el_type[m] = 0
            el_id[m] = w
            sv = 0.0
            es = (xw - ex_x0) / ex_dx
            if es > 0.0 and es < ex_eta.shape[1] - 1:  # as eta_at_nb, without a row view
                ei = int(es)
                ef = es - ei
                sv = -(ex_eta[rl, ei] * (1.0 - ef) + ex_eta[rl, ei + 1] * ef)
            jb = vb_lo[wheel_veh[w]]
            for j in range(jb, vb_hi[jb]):
                sv += Wg[w, j] * uvs[j]
            el_nt[m] = 0
            el_gff[m] = 0.0
            if on:
                lev = 0.0
                for a in range(4):
                    g = dofs[a]
                    lev += Nw[a] * u_static[g]
                    li = gmap[g]
                    if li >= 0:
                        el_li[m, el_nt[m]] = li
                        el_bv[m, el_nt[m]] = -Nw[a]
                        el_nt[m] += 1
                        sv -= Nw[a] * ustar[li]
                # in-element deflection of the clamped element under its own load (exact
                # statics), on the element found above (ee, xi)
                el_gff[m] = clamped_compliance_nb(xi, rail_L[ee], rail_EI[ee], rail_kGA[ee])
            else:
                lev = rail_end_level[2 * rl] if xw < rail_x[p0] else rail_end_level[2 * rl + 1]
            wheel_level[w] = lev
            el_s0[m] = sv - lev
            m += 1
        m_w = m
        # ---- supports whose state differed from the reference last step: in_set ---------
        it_outer = 0
        while True:
            m = m_w
            for q in range(ns):
                if in_set[q] == 1:
                    el_type[m] = 1
                    el_id[m] = q
                    el_nt[m] = 0
                    el_gff[m] = 0.0
                    sv = sp_ds[q]
                    ev = -a1 * sd[q] - a4 * svd[q] - a5 * sad[q]
                    for z in range(sp_ptr[q], sp_ptr[q + 1]):
                        li = sp_idx[z]
                        el_li[m, el_nt[m]] = li
                        el_bv[m, el_nt[m]] = sp_val[z]
                        el_nt[m] += 1
                        sv += sp_val[z] * ustar[li]
                    el_s0[m] = sv
                    el_e[m] = ev
                    m += 1
            # compliance columns of every DOF touched (rail columns are precomputed; any other
            # DOF gets a window solve, cached in a slot). When the slots run out they are all
            # freed and the gathering restarts, so that every DOF of THIS step has a valid slot
            # (freeing them mid-gathering left earlier DOFs of the step at slot -1, which numba
            # wraps to the last slot: a wrong compliance and a spurious spike).
            n_reset = 0
            while True:
                full = False
                for i in range(m):
                    if el_type[i] == 1:
                        q = el_id[i]
                        if sp_slot[q] < 0:
                            if n_used >= nslot:
                                full = True
                                break
                            sl = n_used
                            for qq in range(n):
                                slots[sl, qq] = 0.0
                            for a in range(el_nt[i]):
                                slots[sl, el_li[i, a]] += el_bv[i, a]
                            lu_solve(fLp, fLi, fLx, fUp, fUi, fUx, slots[sl])
                            big = 0.0
                            for qq in range(n):
                                if abs(slots[sl, qq]) > big:
                                    big = abs(slots[sl, qq])
                            thr = col_rtol * big
                            lo = 0
                            while lo < n - 1 and abs(slots[sl, lo]) <= thr:
                                lo += 1
                            hi = n
                            while hi > lo + 1 and abs(slots[sl, hi - 1]) <= thr:
                                hi -= 1
                            slot_lo[sl] = lo
                            slot_hi[sl] = hi
                            sp_slot[q] = sl
                            n_used += 1
                            stats[3] += 1
                        continue
                    for a in range(el_nt[i]):
                        li = el_li[i, a]
                        if gcol_lo[l2g[li]] < 0 and dof_slot[li] < 0:
                            if n_used >= nslot:
                                full = True
                                break
                            for qq in range(n):
                                slots[n_used, qq] = 0.0
                            slots[n_used, li] = 1.0
                            lu_solve(fLp, fLi, fLx, fUp, fUi, fUx, slots[n_used])
                            slot_lo[n_used] = 0
                            slot_hi[n_used] = n
                            dof_slot[li] = n_used
                            n_used += 1
                            stats[3] += 1
                    if full:
                        break
                if not full:
                    break
                n_reset += 1
                if n_reset > 1:
                    raise ValueError("passage kernel: more DOFs need compliance columns in one step "
                                     "than there are slots")
                for qq in range(n):
                    dof_slot[qq] = -1
                for qq in range(ns):
                    sp_slot[qq] = -1
                n_used = 0
            for i in range(m):
                for j in range(i, m):
                    acc = 0.0
                    if el_type[i] == 0 and el_type[j] == 0:
                        # the track part of two wheels' mutual compliance is zero when one is off
                        # the rails or they are more than 8 m apart (the compliance columns are
                        # zero, < 1e-13, beyond ~5 m); wheels of one vehicle keep the vehicle's
                        # (the other bogie: skips the zero track reads, exact)
                        far = abs(wheel_off[el_id[i]] - wheel_off[el_id[j]]) > 8.0
                        if el_nt[i] == 0 or el_nt[j] == 0 or far:
                            acc = 0.0
                            if wheel_veh[el_id[i]] == wheel_veh[el_id[j]]:
                                acc = opa * Gvv[el_id[i], el_id[j]]
                            S[i, j] = acc
                            S[j, i] = acc
                            continue
                    if el_type[j] == 1:
                        # a spring's own column K_eff⁻¹ Bᵀ_j: S_ij = b_i · column
                        sl = sp_slot[el_id[j]]
                        for a in range(el_nt[i]):
                            acc += el_bv[i, a] * slots[sl, el_li[i, a]]
                        acc *= opa
                        S[i, j] = acc
                        S[j, i] = acc
                        continue
                    # (K_eff⁻¹)_{ij} read inline (as _colval): a call per entry costs an NRT
                    # incref/decref per array argument, which was ~25 % of the passage
                    for b in range(el_nt[j]):
                        lj = el_li[j, b]
                        gj = l2g[lj]
                        clo = gcol_lo[gj]
                        bvj = el_bv[j, b]
                        if clo >= 0:
                            cq0 = gcol_ptr[gj] - clo
                            cq1 = gcol_end[gj]
                            for a in range(el_nt[i]):
                                gi = l2g[el_li[i, a]]
                                if gi >= clo:
                                    cq = cq0 + gi
                                    if cq < cq1:
                                        acc += el_bv[i, a] * bvj * gcol_val[cq]
                        else:
                            sl = dof_slot[lj]
                            for a in range(el_nt[i]):
                                acc += el_bv[i, a] * bvj * slots[sl, el_li[i, a]]
                    acc *= opa
                    if el_type[i] == 0 and el_type[j] == 0:
                        acc += opa * Gvv[el_id[i], el_id[j]]
                    S[i, j] = acc
                    S[j, i] = acc
            # independent groups of elements (mutual compliance below 1e-10 of the geometric
            # mean of the own ones counts as none): long consists solve per bogie, not m³
            ncomp = _components(S, m, comp, 1e-10)
            # Newton start: the wheels' compressions under last step's contact
            # forces, s = s0 − (S + g_ff) ψ_prev (the forces change little in one step; 3.9 →
            # ~2 iterations per step on the fast mesh); the springs from their predictor value.
            # The iteration converges to the same root (monotone ψ, S ≥ 0) to its tolerance.
            for i in range(m):
                acc = el_s0[i]
                if i < m_w:
                    acc -= el_gff[i] * psi_w[el_id[i]]
                    for j in range(m_w):
                        acc -= S[i, j] * psi_w[el_id[j]]
                s[i] = acc
            for _it in range(40):
                for i in range(m):
                    if el_type[i] == 0:
                        psi[i], dpsi[i] = hertz(s[i], wheel_ch[el_id[i]])
                    else:
                        q = el_id[i]
                        contact = support_in_contact(s[i], sp_gap[q], True)
                        kq = sp_k[q]
                        cq = sp_c[q]
                        f_act = kq * (s[i] - sp_gap[q]) + cq * (a1 * s[i] + el_e[i])
                        if sp_ref[q] == 1:
                            if contact:
                                psi[i] = 0.0
                                dpsi[i] = 0.0
                            else:
                                psi[i] = -f_act
                                dpsi[i] = -(kq + cq * a1)
                        elif contact:
                            psi[i] = f_act
                            dpsi[i] = kq + cq * a1
                        else:
                            psi[i] = 0.0
                            dpsi[i] = 0.0
                rmax = 0.0
                smax = 1e-9
                for i in range(m):
                    acc = s[i] - el_s0[i] + el_gff[i] * psi[i]
                    for j in range(m):
                        acc += S[i, j] * psi[j]
                        J[i, j] = S[i, j] * dpsi[j]
                    J[i, i] += 1.0 + el_gff[i] * dpsi[i]
                    R[i] = acc
                    if abs(acc) > rmax:
                        rmax = abs(acc)
                    if abs(s[i]) > smax:
                        smax = abs(s[i])
                if rmax < 1e-14 + 1e-11 * smax:
                    break
                if ncomp == 1:
                    _gauss(J, R, m)
                else:
                    _gauss_groups(J, R, m, comp, ncomp, Jc, Rc, members)
                for i in range(m):
                    s[i] -= R[i]
                stats[1] += 1
            # apply the forces: r = u* - (1+α) K⁻¹ Σ b ψ
            for i in range(n):
                r[i] = ustar[i]
            # the two wheels of an axle (``wheel_mate``; wheel w is element w) in one pass over
            # the rows their 8 stored columns cover (one load/store of r for 8
            # columns instead of 2 × 4), the rest column by column, as for one wheel below
            for i in range(m_w):
                axle_done[i] = 0
            for i in range(m_w):
                i2 = wheel_mate[i]
                if i2 <= i or psi[i] == 0.0 or psi[i2] == 0.0 or el_nt[i] != 4 or el_nt[i2] != 4:
                    continue
                ok = True
                for a in range(8):
                    e_ = i if a < 4 else i2
                    if gcol_lo[l2g[el_li[e_, a & 3]]] < 0:
                        ok = False
                if not ok:
                    continue
                ilo = 0
                ihi = n
                for a in range(8):
                    e_ = i if a < 4 else i2
                    _clip_column(a, el_li[e_, a & 3], opa * el_bv[e_, a & 3] * psi[e_], l2g, gcol_lo,
                                 gcol_ptr, gcol_end, l_rlo, l_rhi, ap_lo, ap_hi, ap_base, ap_f)
                    if ap_lo[a] > ilo:
                        ilo = ap_lo[a]
                    if ap_hi[a] < ihi:
                        ihi = ap_hi[a]
                if ihi < ilo:
                    ihi = ilo
                _axpy_outside(r, gcol_val, ap_lo, ap_hi, ap_base, ap_f, 8, ilo, ihi)
                if ihi > ilo:
                    f0 = ap_f[0]
                    f1 = ap_f[1]
                    f2 = ap_f[2]
                    f3 = ap_f[3]
                    f4 = ap_f[4]
                    f5 = ap_f[5]
                    f6 = ap_f[6]
                    f7 = ap_f[7]
                    ur = np.uint64(ilo)
                    u0 = np.uint64(ap_base[0] + ilo)
                    u1 = np.uint64(ap_base[1] + ilo)
                    u2 = np.uint64(ap_base[2] + ilo)
                    u3 = np.uint64(ap_base[3] + ilo)
                    u4 = np.uint64(ap_base[4] + ilo)
                    u5 = np.uint64(ap_base[5] + ilo)
                    u6 = np.uint64(ap_base[6] + ilo)
                    u7 = np.uint64(ap_base[7] + ilo)
                    for z in range(np.uint64(ihi - ilo)):
                        r[ur + z] -= ((f0 * gcol_val[u0 + z] + f1 * gcol_val[u1 + z]
                                       + f2 * gcol_val[u2 + z] + f3 * gcol_val[u3 + z])
                                      + (f4 * gcol_val[u4 + z] + f5 * gcol_val[u5 + z]
                                         + f6 * gcol_val[u6 + z] + f7 * gcol_val[u7 + z]))
                axle_done[i] = 1
                axle_done[i2] = 1
            for i in range(m):
                if i < m_w and axle_done[i] == 1:
                    continue
                if psi[i] != 0.0 and el_type[i] == 1:
                    sl = sp_slot[el_id[i]]
                    fa = opa * psi[i]
                    lo = slot_lo[sl]
                    hi = slot_hi[sl]
                    ur = np.uint64(lo)
                    us = np.uint64(sl)
                    for z in range(np.uint64(hi - lo)):
                        r[ur + z] -= fa * slots[us, ur + z]
                elif psi[i] != 0.0 and el_nt[i] == 4 and gcol_lo[l2g[el_li[i, 0]]] >= 0 \
                        and gcol_lo[l2g[el_li[i, 1]]] >= 0 and gcol_lo[l2g[el_li[i, 2]]] >= 0 \
                        and gcol_lo[l2g[el_li[i, 3]]] >= 0:
                    # a wheel on its element (4 DOFs with stored columns): one pass
                    # over the rows all four columns cover (one load/store of r for four
                    # columns), the rest column by column
                    # (each column clipped to the index range of its DOF: local = global − shift)
                    ilo = 0
                    ihi = n
                    for a in range(4):
                        _clip_column(a, el_li[i, a], opa * el_bv[i, a] * psi[i], l2g, gcol_lo, gcol_ptr,
                                     gcol_end, l_rlo, l_rhi, ap_lo, ap_hi, ap_base, ap_f)
                        if ap_lo[a] > ilo:
                            ilo = ap_lo[a]
                        if ap_hi[a] < ihi:
                            ihi = ap_hi[a]
                    if ihi < ilo:
                        ihi = ilo
                    _axpy_outside(r, gcol_val, ap_lo, ap_hi, ap_base, ap_f, 4, ilo, ihi)
                    if ihi > ilo:
                        f0 = ap_f[0]
                        f1 = ap_f[1]
                        f2 = ap_f[2]
                        f3 = ap_f[3]
                        ur = np.uint64(ilo)
                        u0 = np.uint64(ap_base[0] + ilo)
                        u1 = np.uint64(ap_base[1] + ilo)
                        u2 = np.uint64(ap_base[2] + ilo)
                        u3 = np.uint64(ap_base[3] + ilo)
                        for z in range(np.uint64(ihi - ilo)):
                            r[ur + z] -= (f0 * gcol_val[u0 + z] + f1 * gcol_val[u1 + z]
                                          + f2 * gcol_val[u2 + z] + f3 * gcol_val[u3 + z])
                elif psi[i] != 0.0:
                    for a in range(el_nt[i]):
                        # r -= f · K_eff⁻¹ e_j, inline (as _colaxpy)
                        lj = el_li[i, a]
                        fa = opa * el_bv[i, a] * psi[i]
                        gj = l2g[lj]
                        clo = gcol_lo[gj]
                        if clo >= 0:
                            cq0 = gcol_ptr[gj]
                            ln = gcol_end[gj] - cq0
                            ca = clo - (gj - lj)
                            rlo = l_rlo[lj]
                            rhi = l_rhi[lj]
                            z0 = rlo - ca if ca < rlo else 0
                            z1 = rhi - ca if rhi - ca < ln else ln
                            if z1 > z0:
                                # unsigned offsets (no wraparound test, no view)
                                ur = np.uint64(ca + z0)
                                ug = np.uint64(cq0 + z0)
                                for z in range(np.uint64(z1 - z0)):
                                    r[ur + z] -= fa * gcol_val[ug + z]
                        else:
                            sl = dof_slot[lj]
                            for ii in range(n):
                                r[ii] -= fa * slots[sl, ii]
            added = 0
            # compressions from the corrected state: rows padded to 4 entries (sp4_*, zero
            # weight on padding), independent across springs (no scatter, no variable trip
            # count); the state test in a second, branch-light loop
            for q in range(ns):
                dnew[q] = (sp_ds[q] + sp4_val[q, 0] * r[sp4_idx[q, 0]] + sp4_val[q, 1] * r[sp4_idx[q, 1]]
                           + sp4_val[q, 2] * r[sp4_idx[q, 2]] + sp4_val[q, 3] * r[sp4_idx[q, 3]])
            for q in range(ns):
                d = dnew[q]
                if sp_nl[q] == 1 and in_set[q] == 0:
                    st = 1 if support_in_contact(d, sp_gap[q], True) else 0
                    if st != sp_ref[q]:
                        in_set[q] = 1
                        added += 1
            it_outer += 1
            if added == 0 or it_outer > 20:
                break
            stats[2] += 1
        # ---- accept ---------------------------------------------------------------------
        # (the track state: in the image recursion's loop below; r is the new du)
        for j in range(nv):
            rv[j] = 0.0
        for i in range(m_w):
            w = el_id[i]
            jb = vb_lo[wheel_veh[w]]
            for j in range(jb, vb_hi[jb]):
                rv[j] += Wg[w, j] * psi[i]
        for i in range(nv):
            acc = 0.0
            for w in range(wv_lo[i], wv_hi[i]):  # wheel w is element w
                acc += KWg[i, w] * psi[w]
            un = uvs[i] - opa * acc
            an = a0 * (un - uv[i]) - a2 * vv[i] - a3 * av[i]
            vv[i] = vv[i] + dt * ((1.0 - gam) * av[i] + gam * an)
            av[i] = an
            uv[i] = un
            fnlv_prev[i] = rv[i]
            lo = vb_lo[i]
            bl = vb_hi[i] - lo
            zv[4 * lo + i - lo] = un
            zv[4 * lo + bl + i - lo] = vv[i]
            zv[4 * lo + 2 * bl + i - lo] = an
            zv[4 * lo + 3 * bl + i - lo] = rv[i]
        if step == step0:
            # forces carried over from the previous window: not listed in fnl_idx
            for z in range(n):
                fnl_prev[z] = 0.0
        else:
            for z in range(fnl_cnt):
                fnl_prev[fnl_idx[z]] = 0.0
        fnl_cnt = 0
        for i in range(m):
            for a in range(el_nt[i]):
                li = el_li[i, a]
                fnl_prev[li] += el_bv[i, a] * psi[i]
                fnl_idx[fnl_cnt] = li
                fnl_cnt += 1
        # images of the new state: M·u and C·u by one product, the rest by recursion;
        # K·u from K_eff·u = rhs − (1+α) f_nl (the forces just applied)
        # (rows merged in pairs, pair_rows: one gather of du serves two rows)
        for p in range(MCp.shape[0] - 1):
            pm0 = 0.0
            pc0 = 0.0
            pm1 = 0.0
            pc1 = 0.0
            for q in range(MCp[p], MCp[p + 1]):
                x = r[MCi[q]]
                pm0 += MCv[q, 0] * x
                pc0 += MCv[q, 1] * x
                pm1 += MCv[q, 2] * x
                pc1 += MCv[q, 3] * x
            pmv[2 * p] = pm0
            pcv[2 * p] = pc0
            pmv[2 * p + 1] = pm1
            pcv[2 * p + 1] = pc1
        for i in range(n):
            # accept the track state (Newmark update from r = the new du)
            un = r[i]
            an = a0 * (un - du[i]) - a2 * dv[i] - a3 * da[i]
            dv[i] = dv[i] + dt * ((1.0 - gam) * da[i] + gam * an)
            da[i] = an
            du[i] = un
            pm = pmv[i]
            pc = pcv[i]
            ma = a0 * (pm - tMu[i]) - a2 * tMv[i] - a3 * tMa[i]
            tMv[i] += dt * ((1.0 - gam) * tMa[i] + gam * ma)
            tMa[i] = ma
            tMu[i] = pm
            ca = a0 * (pc - tCu[i]) - a2 * tCv[i] - a3 * tCa[i]
            tCv[i] += dt * ((1.0 - gam) * tCa[i] + gam * ca)
            tCa[i] = ca
            tCu[i] = pc
            # the next step's predictor right-hand side (as at the top of the loop), with
            # K·u + f_nl = (rhs − a0 M·u)/(1+α) − a1 C·u (K·u itself is not stored,
            # its f_nl cancels)
            acc = (a0 * pm + a2 * tMv[i] + a3 * ma + opa * (a1 * pc + a4 * tCv[i] + a5 * ca)
                   + alpha * (tCv[i] + (rhs[i] - a0 * pm) * iopa - a1 * pc))
            rhs[i] = acc
            ustar[i] = acc
        # support forces, then the ballast force per side as a gather over its springs
        # (side_ptr / side_q), not a scatter
        for q in range(ns):
            d = dnew[q]
            an = a0 * (d - sd[q]) - a2 * svd[q] - a3 * sad[q]
            vq = svd[q] + dt * ((1.0 - gam) * sad[q] + gam * an)
            sad[q] = an
            svd[q] = vq
            sd[q] = d
            nlq = sp_nl[q] == 1
            c_on = support_in_contact(d, sp_gap[q], nlq)
            in_set[q] = 1 if (nlq and (1 if c_on else 0) != sp_ref[q]) else 0
            f = sp_k[q] * support_stretch(d, sp_gap[q], nlq) + sp_c[q] * vq
            fq[q] = sp_w[q] * f if c_on else 0.0
        for z in range(bal_rows.shape[0]):
            acc = 0.0
            for t in range(side_ptr[z], side_ptr[z + 1]):
                acc += fq[side_q[t]]
            bal_work[bal_rows[z]] = acc
        # ---- outputs --------------------------------------------------------------------
        for i in range(m_w):
            w = el_id[i]
            out_P[step + 1, w] = psi[i]
            psi_w[w] = psi[i]
            if psi[i] > pk_P[w]:
                pk_P[w] = psi[i]
            wr = wheel_level[w] + el_gff[i] * psi[i]
            for a in range(el_nt[i]):
                wr -= el_bv[i, a] * du[el_li[i, a]]
            out_wr[step + 1, w] = wr
        for i in range(seat_row.shape[0]):
            acc = seat_s[i]
            for z in range(seat_p[i], seat_p[i + 1]):
                acc += seat_x[z] * du[seat_i[z]]
            seat_val[i] = acc
            k = seat_row[i]
            if acc > pk_seat_max[k]:
                pk_seat_max[k] = acc
            if acc < pk_seat_min[k]:
                pk_seat_min[k] = acc
        nb = bal_rows.shape[0]
        for z in range(nb):
            zz = bal_rows[z]
            if bal_work[zz] > pk_bal[zz]:
                pk_bal[zz] = bal_work[zz]
        rec = (step + 1) % rec_every == 0
        irec = (step + 1) // rec_every
        if rec:
            for i in range(seat_row.shape[0]):
                out_seat[irec, seat_row[i]] = seat_val[i]
            for z in range(nb):
                zz = bal_rows[z]
                out_bal[irec, zz] = bal_work[zz]
        for i in range(conn_row.shape[0]):
            fv = conn_sv[i]
            for z in range(cv_p[i], cv_p[i + 1]):
                fv += conn_kv[i] * cv_x[z] * du[cv_i[z]]
            tr = conn_sr[i]
            for z in range(cr_p[i], cr_p[i + 1]):
                tr += conn_kr[i] * cr_x[z] * du[cr_i[z]]
            k = conn_row[i]
            if abs(fv) > pk_cf[k]:
                pk_cf[k] = abs(fv)
            if abs(tr) > pk_ct[k]:
                pk_ct[k] = abs(tr)
            if rec:
                out_cf[irec, k] = fv
                out_ct[irec, k] = tr
        stats[0] += 1
        stats[4] += m - m_w
        if m - m_w > stats[5]:
            stats[5] = m - m_w
        step += 1
    return step


@njit(cache=True)
def _gauss(A: FloatArray, b: FloatArray, m: int) -> None:
    """Solve the leading m×m system A x = b in place (partial pivoting); x overwrites b."""
    for k in range(m):
        piv = k
        big = abs(A[k, k])
        for i in range(k + 1, m):
            if abs(A[i, k]) > big:
                big = abs(A[i, k])
                piv = i
        if piv != k:
            for j in range(m):
                t = A[k, j]
                A[k, j] = A[piv, j]
                A[piv, j] = t
            t = b[k]
            b[k] = b[piv]
            b[piv] = t
        d = A[k, k]
        for i in range(k + 1, m):
            f = A[i, k] / d
            if f != 0.0:
                for j in range(k + 1, m):
                    A[i, j] -= f * A[k, j]
                b[i] -= f * b[k]
    for i in range(m - 1, -1, -1):
        acc = b[i]
        for j in range(i + 1, m):
            acc -= A[i, j] * b[j]
        b[i] = acc / A[i, i]


@njit(cache=True)
def _components(S: FloatArray, m: int, comp: IntArray, tol: float) -> int:
    """Label the connected groups of the leading m×m coupling matrix; returns their number."""
    for i in range(m):
        comp[i] = i
    for i in range(m):
        for j in range(i + 1, m):
            if abs(S[i, j]) > tol * np.sqrt(abs(S[i, i] * S[j, j])) + 1e-300:
                a = i
                while comp[a] != a:
                    a = comp[a]
                b = j
                while comp[b] != b:
                    b = comp[b]
                if a != b:
                    if a < b:
                        comp[b] = a
                    else:
                        comp[a] = b
    # compress to 0..k-1
    k = 0
    for i in range(m):
        r = i
        while comp[r] != r:
            r = comp[r]
        comp[i] = r
    lab = np.full(m, -1, np.int64)
    for i in range(m):
        r = comp[i]
        if lab[r] < 0:
            lab[r] = k
            k += 1
        comp[i] = lab[r]
    return k


@njit(cache=True)
def _gauss_groups(J: FloatArray, R: FloatArray, m: int, comp: IntArray, ncomp: int, Jc: FloatArray,
                  Rc: FloatArray, members: IntArray) -> None:
    """Solve J x = R group by group (J has no coupling between groups); x overwrites R."""
    for c in range(ncomp):
        k = 0
        for i in range(m):
            if comp[i] == c:
                members[k] = i
                k += 1
        for a in range(k):
            Rc[a] = R[members[a]]
            for b in range(k):
                Jc[a, b] = J[members[a], members[b]]
        _gauss(Jc, Rc, k)
        for a in range(k):
            R[members[a]] = Rc[a]
