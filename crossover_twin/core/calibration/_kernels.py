"""numba kernel of the quasi-static surrogate's per-position contact iteration (driver:
:meth:`crossover_twin.core.calibration.forward.QuasiStaticSurrogate.sweep`).

Notation as in :mod:`.forward`: update rows ``u`` = springs (n_s) then joints (vertical, roll);
``G_U = U K_g⁻¹ Uᵀ`` (n_u × n_u, symmetric), ``G_ST = (S K_g⁻¹ Uᵀ)ᵀ`` (n_u × n_sen). For a
contact set A the stiffness/gap-force deltas against the factorised model are
``ds = s_eff(A) − s_eff0`` and ``dc = c_eff(A) − c_eff0``; with D the rows where either is non-zero
and Dk ⊂ D those with ds ≠ 0 (Woodbury, by the primitive of :mod:`crossover_twin.core.solver.lowrank`):

    y = base + G[:, D] dc_D,   z = (diag(1/ds_Dk) + G_U[Dk, Dk])⁻¹ y_Dk,   u = y − G[:, Dk] z.

The contact set is iterated to its fixed point A = ¬nl ∨ (u_s > gap) column by column; each
column starts from the previous column's converged set when the two are neighbouring
positions (the train moved one step), else from ``A_init``. The fixed point is the unique
minimiser of the convex support energy, so the start only changes the iteration count.
A repeated set (cycling) is replaced by the union of the two (as the Python path did).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange
from numpy.typing import NDArray

from crossover_twin.core.laws import support_in_contact

# the chain's filter and datum have one home, shared with the measured path
from crossover_twin.core.processing.kernels import LANES
from crossover_twin.core.processing.kernels import cascade_lanes_nb as _cascade_lanes_nb
from crossover_twin.core.processing.kernels import datum_cdf_nb as _datum_cdf_nb
from crossover_twin.core.solver.lowrank import (
    axpy_row,
    capacitance,
    capacitance_solve,
    contact_set,
    in_history,
    union_into,
)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

OK = 0
NOT_CONVERGED = 1
SINGULAR = 2


@njit(cache=True)
def _contact_chunk_nb(
    R: FloatArray,
    bad: IntArray,
    k: FloatArray,
    gap: FloatArray,
    kv: FloatArray,
    kr: FloatArray,
    nl: BoolArray,
    s_eff0: FloatArray,
    c_eff0: FloatArray,
    G_U: FloatArray,
    G_ST: FloatArray,
    max_iter: int,
    c_lo: int,
    c_hi: int,
    A_out: BoolArray,
) -> tuple[int, int]:
    """Positions ``bad[c_lo..c_hi-1]`` of :func:`contact_columns_nb` (row ``bad[c]`` of ``R``
    is read as position c's base response and overwritten by its converged response);
    returns (status, iterations)."""
    n_u = G_U.shape[0]
    n_sen = G_ST.shape[1]
    n_s = k.shape[0]
    n_j = kv.shape[0]
    A = np.empty(n_s, dtype=np.bool_)
    A_new = np.empty(n_s, dtype=np.bool_)
    hist = np.empty((max_iter, n_s), dtype=np.bool_)
    ds = np.empty(n_u)
    dc = np.empty(n_u)
    D = np.empty(n_u, dtype=np.int64)
    Dk = np.empty(n_u, dtype=np.int64)
    y = np.empty(n_u)
    u = np.empty(n_u)
    sk = np.empty(n_u)
    # the joint rows' deltas do not depend on the contact set
    for i in range(n_s, n_u):
        se = kv[i - n_s] if i < n_s + n_j else kr[i - n_s - n_j]
        ds[i] = se - s_eff0[i]
        dc[i] = 0.0 - c_eff0[i]
    total = 0
    for c in range(c_lo, c_hi):
        row = bad[c]
        if c > c_lo and bad[c] == bad[c - 1] + 1:
            for i in range(n_s):
                A[i] = A_out[c - 1, i]
        else:  # the contact state of the base response itself
            for i in range(n_s):
                A[i] = support_in_contact(R[row, i], gap[i], nl[i])
        n_hist = 0
        done = False
        for _it in range(max_iter):
            total += 1
            nd = 0
            nk = 0
            for i in range(n_s):
                se = k[i] if A[i] else 0.0
                ce = k[i] * gap[i] if (A[i] and nl[i]) else 0.0
                ds[i] = se - s_eff0[i]
                dc[i] = ce - c_eff0[i]
            for i in range(n_u):
                if ds[i] != 0.0 or dc[i] != 0.0:
                    D[nd] = i
                    nd += 1
                    if ds[i] != 0.0:
                        Dk[nk] = i
                        nk += 1
            for i in range(n_u):
                y[i] = R[row, i]
            for q in range(nd):
                jq = D[q]
                if dc[jq] != 0.0:
                    axpy_row(y, G_U, jq, dc[jq], 0, n_u)
            for i in range(n_u):
                u[i] = y[i]
            if nk > 0:
                M = np.empty((nk, nk))
                rhs = np.empty(nk)
                for a in range(nk):
                    rhs[a] = y[Dk[a]]
                    sk[a] = ds[Dk[a]]
                capacitance(G_U, Dk, Dk, sk, nk, M)
                if not capacitance_solve(M, rhs):
                    return SINGULAR, total
                z = rhs
                for a in range(nk):
                    axpy_row(u, G_U, Dk[a], -z[a], 0, n_u)
            else:
                z = np.zeros(0)
            if contact_set(u, gap, nl, A, A_new):
                # the converged response in place: update rows, then the sensor rows
                for i in range(n_u):
                    R[row, i] = u[i]
                Rs = R[row, n_u:]
                for q in range(nd):
                    jq = D[q]
                    if dc[jq] != 0.0:
                        axpy_row(Rs, G_ST, jq, dc[jq], 0, n_sen)
                for a in range(nk):
                    axpy_row(Rs, G_ST, Dk[a], -z[a], 0, n_sen)
                for i in range(n_s):
                    A_out[c, i] = A[i]
                done = True
                break
            if in_history(hist, n_hist, A_new):
                union_into(A, A_new)
                continue
            for i in range(n_s):
                hist[n_hist, i] = A_new[i]
                A[i] = A_new[i]
            n_hist += 1
        if not done:
            return NOT_CONVERGED, total
    return OK, total


@njit(cache=True, parallel=True)
def contact_columns_nb(
    R: FloatArray,
    bad: IntArray,
    k: FloatArray,
    gap: FloatArray,
    kv: FloatArray,
    kr: FloatArray,
    nl: BoolArray,
    s_eff0: FloatArray,
    c_eff0: FloatArray,
    G_U: FloatArray,
    G_ST: FloatArray,
    max_iter: int,
    n_chunks: int,
) -> tuple[BoolArray, int, int]:
    """Exact contact state at the positions ``bad`` (ascending), IN PLACE.

    ``R`` (n_X, n_u + n_sen) position-major responses: row ``bad[c]`` holds position c's
    response [update rows; sensors] in the frame (s_eff0, c_eff0, G_U, G_ST) and is overwritten
    by the converged one. Each position starts from the contact state of its own row, or from
    the previous position's converged set when that is its neighbour (the train moved one
    step). The positions are split into ``n_chunks`` contiguous chunks run in parallel (the
    fixed point does not depend on the start, and every output is computed from the converged
    set alone, so the values do not depend on the split). Returns (converged sets (m, n_s),
    status OK|NOT_CONVERGED|SINGULAR, total iterations)."""
    m = bad.size
    n_s = k.shape[0]
    A_out = np.empty((m, n_s), dtype=np.bool_)
    nc = max(1, min(n_chunks, m))
    status = np.zeros(nc, dtype=np.int64)
    iters = np.zeros(nc, dtype=np.int64)
    for q in prange(nc):
        c_lo = (q * m) // nc
        c_hi = ((q + 1) * m) // nc
        st, it = _contact_chunk_nb(
            R, bad, k, gap, kv, kr, nl, s_eff0, c_eff0, G_U, G_ST, max_iter, c_lo, c_hi, A_out
        )
        status[q] = st
        iters[q] = it
    worst = OK
    for q in range(nc):
        if status[q] == SINGULAR:
            worst = SINGULAR
        elif status[q] == NOT_CONVERGED and worst == OK:
            worst = NOT_CONVERGED
    return A_out, worst, int(iters.sum())


@njit(cache=True)
def changed_rows_nb(R: FloatArray, nl: BoolArray, gap: FloatArray, A_ref: BoolArray) -> IntArray:
    """The rows of the position-major responses ``R`` (n_X, ≥ n_s) whose contact state
    ``¬nl ∨ (R[c, :n_s] > gap)`` differs from ``A_ref`` (n_s,) anywhere, ascending."""
    n_x = R.shape[0]
    n_s = gap.shape[0]
    out = np.empty(n_x, dtype=np.int64)
    n = 0
    for c in range(n_x):
        for i in range(n_s):
            if support_in_contact(R[c, i], gap[i], nl[i]) != A_ref[i]:
                out[n] = c
                n += 1
                break
    return out[:n].copy()


@njit(cache=True)
def chain_peaks_nb(
    raw: FloatArray, filt: FloatArray, active_frac: float, search_fraction: float, bandwidth: float
) -> FloatArray:
    """Per row: active part where |raw| > active_frac·max|raw|, datum of the filtered record
    there from the CDF, largest downward movement from that datum (0 if never active)."""
    n, nt = raw.shape
    out = np.zeros(n)
    for r in range(n):
        mx = 0.0
        for i in range(nt):
            a = abs(raw[r, i])
            if a > mx:
                mx = a
        thr = active_frac * max(mx, 1e-12)
        a0 = -1
        a1 = -1
        for i in range(nt):
            if abs(raw[r, i]) > thr:
                if a0 < 0:
                    a0 = i
                a1 = i + 1
        if a0 < 0:
            continue
        act = filt[r, a0:a1].copy()
        datum = _datum_cdf_nb(act, search_fraction, bandwidth)
        pk = -np.inf
        for i in range(act.size):
            v = act[i] - datum
            if v > pk:
                pk = v
        out[r] = pk
    return out


@njit(cache=True)
def _chain_group_nb(
    w: FloatArray,
    r0: int,
    nl: int,
    i0: IntArray,
    fr: FloatArray,
    inside: BoolArray,
    sos: FloatArray,
    zi: FloatArray,
    edge: int,
    active_frac: float,
    search_fraction: float,
    bandwidth: float,
    out: FloatArray,
) -> None:
    """Rows ``r0 .. r0 + nl - 1`` (nl ≤ LANES) of :func:`chain_rows_nb`, into ``out[row]``."""
    nt = i0.size
    ne = nt + 2 * edge
    ns = sos.shape[0]
    Xe = np.zeros((ne, LANES))
    a0s = np.full(LANES, -1, dtype=np.int64)
    a1s = np.full(LANES, -1, dtype=np.int64)
    fst = ne
    stop = ne
    z = np.zeros((ns, 2, LANES))
    for lane in range(nl):
        r = r0 + lane
        mx = 0.0
        for i in range(nt):
            v = w[r, i0[i]] * (1.0 - fr[i]) + w[r, i0[i] + 1] * fr[i] if inside[i] else 0.0
            Xe[edge + i, lane] = v
            a = abs(v)
            if a > mx:
                mx = a
        thr = active_frac * max(mx, 1e-12)
        a0 = -1
        a1 = -1
        for i in range(nt):
            if abs(Xe[edge + i, lane]) > thr:
                if a0 < 0:
                    a0 = i
                a1 = i + 1
        a0s[lane] = a0
        a1s[lane] = a1
        if a0 < 0:
            continue
        x0 = Xe[edge, lane]
        xn1 = Xe[edge + nt - 1, lane]
        # odd extension (scipy odd_ext)
        for i in range(edge):
            Xe[i, lane] = 2.0 * x0 - Xe[2 * edge - i, lane]
            Xe[edge + nt + i, lane] = 2.0 * xn1 - Xe[edge + nt - 2 - i, lane]
        e0 = Xe[0, lane]
        for s in range(ns):
            z[s, 0, lane] = zi[s, 0] * e0
            z[s, 1, lane] = zi[s, 1] * e0
        f = 0
        if e0 == 0.0:
            while f < ne and Xe[f, lane] == 0.0:
                f += 1
        fst = min(fst, f)
        stop = min(stop, edge + a0)
    if stop == ne:
        return  # no row of the group is ever active
    xv = np.empty(LANES)
    # forward pass, in place (inactive lanes carry zeros)
    for i in range(fst, ne):
        _cascade_lanes_nb(Xe, i, xv, z, sos)
    # backward pass from the end, with zi times each lane's last forward value
    for lane in range(LANES):
        yl = Xe[ne - 1, lane]
        for s in range(ns):
            z[s, 0, lane] = zi[s, 0] * yl
            z[s, 1, lane] = zi[s, 1] * yl
    for i in range(ne - 1, stop - 1, -1):
        _cascade_lanes_nb(Xe, i, xv, z, sos)
    for lane in range(nl):
        a0 = a0s[lane]
        if a0 < 0:
            continue
        a1 = a1s[lane]
        act = np.empty(a1 - a0)
        for i in range(a1 - a0):
            act[i] = Xe[edge + a0 + i, lane]
        datum = _datum_cdf_nb(act, search_fraction, bandwidth)
        pk = -np.inf
        for i in range(act.size):
            v = act[i] - datum
            if v > pk:
                pk = v
        out[r0 + lane] = pk




@njit(cache=True, parallel=True)
def chain_rows_nb(
    w: FloatArray,
    i0: IntArray,
    fr: FloatArray,
    inside: BoolArray,
    sos: FloatArray,
    zi: FloatArray,
    edge: int,
    active_frac: float,
    search_fraction: float,
    bandwidth: float,
) -> FloatArray:
    """Processed peak of every row of the position histories ``w`` (n, n_X), fused and exact:
    resampling to the time grid (``w[:, i0]·(1 − fr) + w[:, i0 + 1]·fr``, 0 where not
    ``inside``), zero-phase band-pass (scipy ``sosfiltfilt`` with odd padding of ``edge``
    samples and the steady-state initial conditions ``zi`` (n_sections, 2); the operation order
    of scipy's direct form II transposed sections, so the values are scipy's), then the
    :func:`chain_peaks_nb` rule.

    Groups of LANES rows run in parallel (``prange``); within a group the rows' filter
    recursions run side by side (time-major, independent: the CPU overlaps them). Two exact
    shortcuts: the forward pass starts at the group's first non-zero sample of the padded
    records (zero input from a zero state stays exactly zero), and the backward pass stops at
    the group's earliest active start (datum and peak use the filtered record there only)."""
    n = w.shape[0]
    out = np.zeros(n)
    ng = (n + LANES - 1) // LANES
    for g in prange(ng):
        r0 = g * LANES
        _chain_group_nb(
            w, r0, min(LANES, n - r0), i0, fr, inside, sos, zi, edge, active_frac, search_fraction,
            bandwidth, out,
        )
    return out


@njit(cache=True, parallel=True)
def chain_rows_multi_nb(
    w: FloatArray,
    i0: IntArray,
    fr: FloatArray,
    inside: BoolArray,
    tstart: IntArray,
    sos: FloatArray,
    zi: FloatArray,
    edge: int,
    active_frac: float,
    search_fraction: float,
    bandwidth: float,
) -> FloatArray:
    """:func:`chain_rows_nb` for P passages of the same histories at once (one parallel region
    for all (passage, row group) pairs: fewer synchronisations and better balance than P
    calls). Passage p's time weights are ``i0/fr/inside[tstart[p]:tstart[p + 1]]``. Returns
    (n, P)."""
    n = w.shape[0]
    P = tstart.size - 1
    out = np.zeros((P, n))
    ng = (n + LANES - 1) // LANES
    for t in prange(P * ng):
        p = t // ng
        r0 = (t - p * ng) * LANES
        a = tstart[p]
        b = tstart[p + 1]
        _chain_group_nb(
            w,
            r0,
            min(LANES, n - r0),
            i0[a:b],
            fr[a:b],
            inside[a:b],
            sos,
            zi,
            edge,
            active_frac,
            search_fraction,
            bandwidth,
            out[p],
        )
    return out.T.copy()


@njit(cache=True, parallel=True)
def gather_axpy_nb(out: FloatArray, rows: IntArray, src: IntArray, val: FloatArray, A: FloatArray) -> None:
    """``out[rows[t], :] += val[t] · A[src[t], :]`` for every t, ``rows`` sorted ascending
    (the triples of one output row are contiguous, so output rows run in parallel without
    conflicts; each row receives its terms in the given order)."""
    nt = rows.size
    if nt == 0:
        return
    # start of each run of equal output rows
    starts = [0]
    for t in range(1, nt):
        if rows[t] != rows[t - 1]:
            starts.append(t)
    starts.append(nt)
    st = np.asarray(starts)
    ncol = A.shape[1]
    for q in prange(st.size - 1):
        r = rows[st[q]]
        for t in range(st[q], st[q + 1]):
            a = val[t]
            s_ = src[t]
            for j in range(ncol):
                out[r, j] += a * A[s_, j]
