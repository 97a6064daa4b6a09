"""Reference algorithms the passage kernels are tested against (not used by the solver).

* :func:`sparse_lu`: SuperLU's LU of the window matrix in its natural order, as the six CSC
  arrays of :func:`crossover_twin.core.solver._kernels.lu_solve` (the solver's own factor is
  :func:`~crossover_twin.core.solver._kernels.window_ldl`);
* the envelope (skyline) LDLᵀ (:func:`csr_to_envelope`, :func:`env_ldl`, :func:`env_solve`,
  :func:`compliance_columns`): row i keeps its entries from its first nonzero column to the
  diagonal;
* :func:`lu_solve_pairs`: the paired-column LU solve the paired LDLᵀ solve of the kernel
  (:func:`~crossover_twin.core.solver._kernels.ldl_solve_pairs`) is checked against;
* :func:`window_csr`: the contiguous-range window rows (the solver uses ``window_csr_sel``);
* :func:`_colval` / :func:`_colaxpy`: one entry / one axpy of a truncated compliance column,
  which the time step inlines.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numba import njit
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
U32Array = NDArray[np.uint32]
IdxArray = NDArray[np.int64] | NDArray[np.uint32]


@njit(cache=True)
def env_ldl(first: IntArray, ptr: IntArray, vals: FloatArray,
            diag: FloatArray) -> tuple[FloatArray, FloatArray]:
    """LDLᵀ factor of a symmetric positive definite matrix in envelope (skyline) storage.

    Row i holds columns ``first[i] .. i-1`` in ``vals[ptr[i] : ptr[i+1]]`` and its diagonal in
    ``diag[i]``. Returns (L values in the same layout, D). Fill stays inside the envelope.
    """
    n = diag.shape[0]
    L = vals.copy()
    D = np.empty(n)
    for i in range(n):
        fi = first[i]
        pi = ptr[i]
        # c_j = A_ij - sum_k c_k L_jk ; stored in L[pi + j - fi] until scaled
        for j in range(fi, i):
            fj = first[j]
            pj = ptr[j]
            k0 = fi if fi > fj else fj
            acc = L[pi + j - fi]
            for k in range(k0, j):
                acc -= L[pi + k - fi] * L[pj + k - fj]
            L[pi + j - fi] = acc
        acc = diag[i]
        for j in range(fi, i):
            c = L[pi + j - fi]
            lij = c / D[j]
            acc -= c * lij
            L[pi + j - fi] = lij
        if not acc > 0.0:
            raise ArithmeticError("matrix is not positive definite")
        D[i] = acc
    return L, D


@njit(cache=True, fastmath=True)
def env_solve(first: IntArray, ptr: IntArray, L: FloatArray, D: FloatArray, b: FloatArray) -> None:
    """Solve ``A x = b`` in place with the factor of :func:`env_ldl`."""
    n = D.shape[0]
    for i in range(n):
        fi = first[i]
        pi = ptr[i] - fi
        acc = b[i]
        for k in range(fi, i):
            acc -= L[pi + k] * b[k]
        b[i] = acc
    for i in range(n):
        b[i] /= D[i]
    for i in range(n - 1, -1, -1):
        xi = b[i]
        fi = first[i]
        pi = ptr[i] - fi
        for k in range(fi, i):
            b[k] -= L[pi + k] * xi


@njit(cache=True, fastmath=True)
def lu_solve_pairs(lptr: U32Array, lrow: U32Array, lval: FloatArray, l10: FloatArray,
                   uptr: U32Array, urow: U32Array, uval: FloatArray, u01: FloatArray,
                   id0: FloatArray, id1: FloatArray, Up: IdxArray, Ui: IdxArray, Ux: FloatArray,
                   b: FloatArray) -> None:
    """:func:`lu_solve` on the column pairs of :func:`build_pairs` (``Up, Ui, Ux``: the U
    factor, for the last column when n is odd). Equal to :func:`lu_solve` up to rounding."""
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
        j = n - 1
        q1 = Up[j + 1] - 1
        xj = b[j] / Ux[q1]
        b[j] = xj
        for q in range(Up[j], q1):
            b[Ui[q]] -= Ux[q] * xj
    for p in range(npair - 1, -1, -1):
        c0 = 2 * p
        x1 = b[c0 + 1] * id1[p]
        x0 = (b[c0] - u01[p] * x1) * id0[p]
        b[c0] = x0
        b[c0 + 1] = x1
        for q in range(uptr[p], uptr[p + 1]):
            r = urow[q]
            b[r] -= uval[q, 0] * x0 + uval[q, 1] * x1


@njit(cache=True)
def window_csr(ptr: IdxArray, idx: IdxArray, i0: int, i1: int) -> tuple[IntArray, IntArray, IntArray, int]:
    """Rows and columns ``i0:i1`` of a CSR pattern with sorted columns: (local row pointers,
    local column indices, positions of the kept entries in the full arrays, bandwidth)."""
    n = i1 - i0
    cnt = 0
    for i in range(i0, i1):
        for q in range(ptr[i], ptr[i + 1]):
            c = idx[q]
            if c >= i0 and c < i1:
                cnt += 1
    wp = np.zeros(n + 1, np.int64)
    wi = np.empty(cnt, np.int64)
    wq = np.empty(cnt, np.int64)
    z = 0
    bw = 0
    for i in range(i0, i1):
        for q in range(ptr[i], ptr[i + 1]):
            c = int(idx[q])
            if c >= i0 and c < i1:
                wi[z] = c - i0
                wq[z] = q
                dd = int(c - i if c > i else i - c)
                if dd > bw:
                    bw = dd
                z += 1
        wp[i - i0 + 1] = z
    return wp, wi, wq, bw


def sparse_lu(A: sp.csr_matrix) -> tuple[IntArray, IntArray, FloatArray, IntArray, IntArray, FloatArray]:
    """Sparse ``A = L U`` of a symmetric positive definite matrix in its given ordering (SuperLU,
    natural column order, no pivoting) as the six CSC arrays of :func:`lu_solve`.

    The DOFs along the track are already a good ordering: on the crossover window the factor
    holds ~7.6 entries per row and triangle against ~16 in the envelope of the same ordering
    (minimum degree: ~6, at the price of a permutation per solve). Raises ArithmeticError when
    a pivot is not positive (the matrix is not positive definite)."""
    n = A.shape[0]
    if n == 0:
        z = np.zeros(1, np.int64)
        return z, np.zeros(0, np.int64), np.zeros(0), z, np.zeros(0, np.int64), np.zeros(0)
    lu = spla.splu(sp.csc_matrix(A), permc_spec="NATURAL", diag_pivot_thresh=0.0,
                   options={"SymmetricMode": True})
    ident = np.arange(n)
    if not (np.array_equal(lu.perm_r, ident) and np.array_equal(lu.perm_c, ident)):
        raise ArithmeticError("sparse LU pivoted (matrix not positive definite?)")
    L = sp.tril(lu.L, -1).tocsc()
    L.sort_indices()
    U = sp.csc_matrix(lu.U)
    U.sort_indices()
    d = U.diagonal()
    if not np.all(d > 0.0):
        raise ArithmeticError("matrix is not positive definite")
    last = U.indices[U.indptr[1:] - 1]
    if not np.array_equal(last, ident):
        raise ArithmeticError("sparse LU: diagonal missing from U")
    return (L.indptr.astype(np.int64), L.indices.astype(np.int64), L.data.astype(np.float64),
            U.indptr.astype(np.int64), U.indices.astype(np.int64), U.data.astype(np.float64))


def csr_to_envelope(A: sp.csr_matrix) -> tuple[IntArray, IntArray, FloatArray, FloatArray]:
    """Envelope storage (first, ptr, vals, diag) of the lower triangle of symmetric CSR ``A``."""
    A = A.tocsr()
    A.sort_indices()
    n = A.shape[0]
    if n == 0:
        return (np.zeros(0, np.int64), np.zeros(1, np.int64), np.zeros(0), np.zeros(0))
    if np.any(np.diff(A.indptr) == 0):
        raise ValueError("envelope storage needs a nonzero diagonal in every row")
    first = np.minimum(np.minimum.reduceat(A.indices, A.indptr[:-1]), np.arange(n)).astype(np.int64)
    lens = np.arange(n) - first
    ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(lens, out=ptr[1:])
    vals = np.zeros(int(ptr[-1]))
    diag = np.zeros(n)
    _fill_env(A.indptr.astype(np.int64), A.indices.astype(np.int64), A.data.astype(np.float64),
              first, ptr, vals, diag)
    return first, ptr, vals, diag


@njit(cache=True)
def _fill_env(indptr: IntArray, indices: IntArray, data: FloatArray, first: IntArray, ptr: IntArray,
              vals: FloatArray, diag: FloatArray) -> None:
    n = diag.shape[0]
    for i in range(n):
        for q in range(indptr[i], indptr[i + 1]):
            j = indices[q]
            if j < i:
                vals[ptr[i] + j - first[i]] += data[q]
            elif j == i:
                diag[i] += data[q]


@njit(cache=True)
def csr_matvec_add(indptr: IntArray, indices: IntArray, data: FloatArray, x: FloatArray,
                   scale: float, out: FloatArray) -> None:
    """out += scale · (A x) for CSR A."""
    n = indptr.shape[0] - 1
    for i in range(n):
        s = 0.0
        for q in range(indptr[i], indptr[i + 1]):
            s += data[q] * x[indices[q]]
        out[i] += scale * s


@njit(cache=True)
def _colval(gcol_lo: IntArray, gcol_ptr: IntArray, gcol_val: FloatArray, i0: int, n: int,
            dof_slot: IntArray, slots: FloatArray, j: int, i: int) -> float:
    """(K_eff⁻¹)_{ij} for local DOFs i, j (column j must be available)."""
    gj = j + i0
    lo = gcol_lo[gj]
    if lo >= 0:
        gi = i + i0
        if gi < lo:
            return 0.0
        q = gcol_ptr[gj] + gi - lo
        if q >= gcol_ptr[gj + 1]:
            return 0.0
        return gcol_val[q]
    return slots[dof_slot[j], i]


@njit(cache=True, fastmath=True)
def _colaxpy(gcol_lo: IntArray, gcol_ptr: IntArray, gcol_val: FloatArray, i0: int, n: int,
             dof_slot: IntArray, slots: FloatArray, j: int, f: float, out: FloatArray) -> None:
    """out -= f · K_eff⁻¹ e_j (local DOF j)."""
    gj = j + i0
    lo = gcol_lo[gj]
    if lo >= 0:
        q0 = gcol_ptr[gj]
        ln = gcol_ptr[gj + 1] - q0
        a = lo - i0
        z0 = -a if a < 0 else 0
        z1 = n - a if n - a < ln else ln
        for z in range(z0, z1):
            out[a + z] -= f * gcol_val[q0 + z]
    else:
        sl = dof_slot[j]
        for ii in range(n):
            out[ii] -= f * slots[sl, ii]


@njit(cache=True)
def compliance_columns(first: IntArray, ptr: IntArray, L: FloatArray, D: FloatArray, cols: IntArray,
                       rtol: float) -> tuple[IntArray, IntArray, FloatArray]:
    """Columns ``A⁻¹ e_j`` (j in ``cols``) of the factorised matrix, truncated to the index
    range where |value| > rtol · max|value|. Returns (lo (n,), ptr (n+1,), values): column j
    occupies rows ``lo[j] ..`` in ``values[ptr[j]:ptr[j+1]]``; ``lo[j] = -1`` if not stored."""
    n = D.shape[0]
    lo = np.full(n, -1, np.int64)
    length = np.zeros(n, np.int64)
    cap = max(16, cols.shape[0] * 64)
    buf = np.empty(cap)
    start = np.zeros(n, np.int64)
    used = 0
    x = np.zeros(n)
    for c in range(cols.shape[0]):
        j = cols[c]
        for i in range(n):
            x[i] = 0.0
        x[j] = 1.0
        env_solve(first, ptr, L, D, x)
        big = 0.0
        for i in range(n):
            if abs(x[i]) > big:
                big = abs(x[i])
        thr = rtol * big
        a = 0
        while a < n and abs(x[a]) <= thr:
            a += 1
        b = n - 1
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
    # compact into ptr order (by DOF index) so that ptr[j+1] - ptr[j] is the length
    outp = np.zeros(n + 1, np.int64)
    for j in range(n):
        outp[j + 1] = outp[j] + length[j]
    vals = np.empty(outp[n])
    for j in range(n):
        if length[j] > 0:
            vals[outp[j]:outp[j + 1]] = buf[start[j]:start[j] + length[j]]
    return lo, outp, vals

