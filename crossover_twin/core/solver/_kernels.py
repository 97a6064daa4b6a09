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

Speed notes (measured): numba increfs and decrefs every array argument and view with an
atomic instruction, also when the callee is inlined (``inline="always"``) and its body has
loops. The step's stages are therefore inlined and get their arrays as non-owning views
(:func:`~crossover_twin.core.solver._stages.borrow`, at the top of :func:`run_window`);
without them the refcounts cost 6–12 % of the passage, and ~28 % when calls with arrays sat
in the inner loops.
Index arrays of the hot loops are uint32: numba adds a negative-index wraparound to every
access with a signed index loaded from memory (``b[Li[q]]``), which blocks vectorisation (the
triangular solves ran 2× faster unsigned).
"""
from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from crossover_twin.core.solver._stages import (
    accept_supports,
    accept_track,
    accept_vehicle,
    apply_axles,
    apply_elements,
    borrow,
    ensure_columns,
    mutual_compliance,
    newton,
    predictor_rhs,
    record_connections,
    record_seats,
    record_wheels,
    spring_elements,
    support_rates,
    support_states,
    track_forces,
    vehicle_predictor,
    vehicle_stack,
    wheel_track_side,
    wheel_vehicle_side,
    window_images,
)
from crossover_twin.core.solver._stages import ldl_solve_pairs as ldl_solve_pairs
from crossover_twin.core.solver._stages import lu_solve as lu_solve

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
F32Array = NDArray[np.float32]
U32Array = NDArray[np.uint32]
IdxArray = NDArray[np.int64] | NDArray[np.uint32]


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
    excitation: tuple[float, float, FloatArray, IntArray],
    supports: tuple[IntArray, IntArray, FloatArray, FloatArray, FloatArray, FloatArray, IntArray, FloatArray,
                    IntArray, FloatArray, U32Array, FloatArray, IntArray, IntArray],
    readers: tuple[IntArray, IntArray, FloatArray, IntArray, FloatArray, IntArray, IntArray, FloatArray,
                   IntArray, IntArray, FloatArray, IntArray, FloatArray, FloatArray, FloatArray, FloatArray],
    outputs: tuple[F32Array, F32Array, F32Array, F32Array, F32Array, F32Array, FloatArray, FloatArray,
                   FloatArray, FloatArray, FloatArray, FloatArray, IntArray, FloatArray, IntArray],
    work: tuple[Any, ...],
) -> int:
    """Advance the coupled system from ``step0`` until the front wheel passes ``x_switch`` or
    ``step_end`` is reached; returns the next step index.

    The inputs come in bundles (tuples, unpacked below in this order): ``steps`` the time and
    the scheme (``coef`` = [a0, a1, a2, a3, a4, a5, alpha, gamma, beta] of HHT-α); ``window``
    the window's DOFs, factor, structure products and compliance columns; ``state`` the track
    state (du, dv, da: perturbation from the static state, window DOFs; f_nl of the last
    step); ``rails`` the running rails; ``vehicle`` the train's operators and state (see
    :func:`~crossover_twin.core.solver._stages.vehicle_predictor`); ``excitation`` the rail
    irregularity (x0, dx, table, the table row of each wheel); ``supports`` the trackbed
    springs in the window; ``readers`` the seat and connection rows; ``outputs`` the
    histories and peaks written; ``work`` the step's work arrays
    (:func:`~crossover_twin.core.solver._stages.step_work`). The states are updated in place.

    The window: ``l2g`` (n,) the sorted (global) index of each local DOF — one or more index
    ranges numbered consecutively (sub-windows), ``l_rlo`` / ``l_rhi`` the local bounds of
    each DOF's range (a stored rail column, contiguous in the global ordering, is mapped by its
    DOF's shift ``l2g[j] − j`` and clipped to that range); ``col_rtol`` the truncation of the
    slot columns of lifted springs. Per step (the stages of :mod:`._stages`): one solve (the
    linear predictor), a Newton iteration on the compressions of the active elements (wheels
    and the supports whose contact state differs from the static one) with their exact mutual
    compliance, and the converged forces applied through the compliance columns.
    """
    # every array as a non-owning view (the caller owns them): see _stages.borrow
    step0, step_end, dt, speed, x_front0, x_switch, coef, rec_every = borrow(steps)
    (l2g, l_rlo, l_rhi, fLp, fLi, fLx, fUp, fUi, fUx, Up, Ui, UV, MCp, MCi, MCv,
     pLp, pLi, pLv, pL10, pD0, pD1, gcol_lo, gcol_ptr, gcol_end, gcol_val, dof_slot, slots,
     col_rtol, gmap, u_static) = borrow(window)
    du, dv, da, fnl_prev = borrow(state)
    (rail_x, rail_w, rail_t, rail_L, rail_phi, rail_EI, rail_kGA, rail_ptr, rail_ept,
     rail_end_level) = borrow(rails)
    (Pcat, KWg, wv_lo, wv_hi, qv, uv, vv, av, fnlv_prev, Wg, Gvv, wheel_off, wheel_side, wheel_ch,
     vb_lo, vb_hi, wheel_veh, wheel_mate) = borrow(vehicle)
    ex_x0, ex_dx, ex_eta, ex_row = borrow(excitation)
    (sp_ptr, sp_idx, sp_val, sp_k, sp_c, sp_gap, sp_nl, sp_ds, sp_ref, sp_w, sp4_idx, sp4_val,
     side_ptr, side_q) = borrow(supports)
    (seat_p, seat_i, seat_x, seat_row, seat_s, cv_p, cv_i, cv_x, cr_p, cr_i, cr_x,
     conn_row, conn_kv, conn_kr, conn_sv, conn_sr) = borrow(readers)
    (out_P, out_wr, out_seat, out_bal, out_cf, out_ct, pk_seat_max, pk_seat_min, pk_bal, pk_cf,
     pk_ct, pk_P, bal_rows, bal_work, stats) = borrow(outputs)
    (r, ustar, rhs, pmv, pcv, rv, uvs, el_type, el_id, el_nt, el_li, el_bv, el_s0, el_e, el_gff,
     s, psi, dpsi, S, J, R, Jc, Rc, comp, members, in_set, dofs, Nw, wheel_level, wheel_node,
     fnl_idx, seat_val, dnew, fq, ap_lo, ap_hi, ap_base, ap_f, axle_done, psi_w, sp_slot, slot_lo, slot_hi,
     tMu, tMv, tMa, tCu, tCv, tCa, tKu, sd, svd, sad, zv) = borrow(work)
    opa = 1.0 + coef[6]
    n = du.shape[0]
    fnl_cnt = 0
    # 1/D of the last column when n is odd (the diagonal is last in each U column)
    idl = float(1.0 / fUx[fUp[n] - 1]) if n % 2 == 1 else 0.0
    # the contact force of each wheel at the last step (the Newton start of the next): from
    # the recorded (float32) history at the window start, only a starting point
    for w in range(wheel_off.shape[0]):
        psi_w[w] = out_P[step0, w]
    # the window's set-up: the images of the track state (carried by the Newmark recursion),
    # the support compressions and rates, the stacked vehicle state, the first right-hand side
    window_images(Up, Ui, UV, du, dv, da, tMu, tMv, tMa, tCu, tCv, tCa, tKu)
    support_rates(sp_ptr, sp_idx, sp_val, sp_ds, du, dv, da, sd, svd, sad)
    vehicle_stack(vb_lo, vb_hi, uv, vv, av, fnlv_prev, zv)
    predictor_rhs(coef, tMu, tMv, tMa, tCu, tCv, tCa, tKu, fnl_prev, rhs, ustar)
    # the slots in use (compliance columns of window DOFs carried over in dof_slot)
    n_used = 0
    for q in range(n):
        if dof_slot[q] >= 0:
            n_used += 1

    step = step0
    while step < step_end:
        xf = x_front0 + speed * ((step + 1) * dt)
        if xf > x_switch:
            break
        # the linear predictor: the track by the symmetric solve from the L pairs, the vehicle
        # by its premultiplied block operators
        ldl_solve_pairs(pLp, pLi, pLv, pL10, pD0, pD1, idl, ustar)
        vehicle_predictor(Pcat, qv, zv, vb_lo, vb_hi, uvs)
        m_w = wheel_vehicle_side(xf, wheel_off, ex_row, ex_x0, ex_dx, ex_eta, Wg, vb_lo, vb_hi, wheel_veh,
                                 uvs, el_type, el_id, el_s0)
        wheel_track_side(xf, rail_x, rail_w, rail_t, rail_L, rail_phi, rail_EI, rail_kGA, rail_ptr, rail_ept,
                         rail_end_level, wheel_off, wheel_side, gmap, u_static, ustar, el_nt, el_li, el_bv,
                         el_s0, el_gff, wheel_node, wheel_level, dofs, Nw)
        # the contact elements: the wheels and the springs whose state differs from the static
        # one, repeated while the corrected state changes the state of more springs
        it_outer = 0
        while True:
            m = spring_elements(m_w, in_set, sp_ptr, sp_idx, sp_val, sp_ds, coef, sd, svd, sad, ustar,
                                el_type, el_id, el_nt, el_li, el_bv, el_s0, el_e, el_gff)
            n_used = ensure_columns(m, el_type, el_id, el_nt, el_li, el_bv, fLp, fLi, fLx, fUp, fUi, fUx,
                                    l2g, gcol_lo, dof_slot, slots, col_rtol, sp_slot, slot_lo, slot_hi,
                                    n_used, stats)
            mutual_compliance(m, el_type, el_id, el_nt, el_li, el_bv, Gvv, wheel_off, wheel_veh, l2g,
                              gcol_lo, gcol_ptr, gcol_end, gcol_val, dof_slot, slots, sp_slot, opa, S)
            newton(m, m_w, el_type, el_id, el_s0, el_e, el_gff, S, psi_w, wheel_ch, sp_k, sp_c, sp_gap,
                   sp_ref, coef[1], s, psi, dpsi, J, R, Jc, Rc, comp, members, stats)
            # apply the forces: r = u* − (1+α) K⁻¹ Σ b ψ
            for i in range(n):
                r[i] = ustar[i]
            apply_axles(r, m_w, el_nt, el_li, el_bv, psi, wheel_mate, opa, l2g, gcol_lo, gcol_ptr, gcol_end,
                        gcol_val, l_rlo, l_rhi, ap_lo, ap_hi, ap_base, ap_f, axle_done)
            apply_elements(r, m, m_w, el_type, el_id, el_nt, el_li, el_bv, psi, opa, l2g, gcol_lo,
                           gcol_ptr, gcol_end, gcol_val, l_rlo, l_rhi, dof_slot, slots, sp_slot, slot_lo,
                           slot_hi, ap_lo, ap_hi, ap_base, ap_f, axle_done)
            added = support_states(r, sp_gap, sp_nl, sp_ds, sp_ref, sp4_idx, sp4_val, in_set, dnew)
            it_outer += 1
            if added == 0 or it_outer > 20:
                break
            stats[2] += 1
        # the accept (r is the new du), the outputs
        accept_vehicle(m_w, el_id, psi, KWg, wv_lo, wv_hi, uv, vv, av, fnlv_prev, Wg, vb_lo, vb_hi,
                       wheel_veh, coef, dt, uvs, zv, rv)
        fnl_cnt = track_forces(step == step0, m, el_nt, el_li, el_bv, psi, fnl_prev, fnl_idx, fnl_cnt)
        accept_track(r, MCp, MCi, MCv, coef, dt, du, dv, da, tMu, tMv, tMa, tCu, tCv, tCa, rhs, ustar,
                     pmv, pcv)
        accept_supports(dnew, sp_k, sp_c, sp_gap, sp_nl, sp_ref, sp_w, side_ptr, side_q, coef, dt, sd, svd,
                        sad, in_set, fq, bal_rows, bal_work)
        record_wheels(step, m_w, el_id, el_nt, el_li, el_bv, el_gff, psi, du, wheel_level, psi_w, out_P,
                      out_wr, pk_P)
        rec = (step + 1) % rec_every == 0
        irec = (step + 1) // rec_every
        record_seats(rec, irec, du, seat_p, seat_i, seat_x, seat_row, seat_s, bal_rows, bal_work, out_seat,
                     out_bal, pk_seat_max, pk_seat_min, pk_bal, seat_val)
        record_connections(rec, irec, du, cv_p, cv_i, cv_x, cr_p, cr_i, cr_x, conn_row, conn_kv, conn_kr,
                           conn_sv, conn_sr, out_cf, out_ct, pk_cf, pk_ct)
        stats[0] += 1
        stats[4] += m - m_w
        if m - m_w > stats[5]:
            stats[5] = m - m_w
        step += 1
    return step
