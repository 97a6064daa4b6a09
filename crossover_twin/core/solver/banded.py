"""Banded Cholesky of the static track stiffness, for many right-hand sides at once.

The track is quasi-one-dimensional: ordered by reverse Cuthill–McKee the default site's
stiffness (3506 DOF) has a half-bandwidth of ~50, so a banded Cholesky costs ~2 ms and a solve
~0.1 ms per right-hand side. The factor is LAPACK's (``scipy.linalg.cholesky_banded``); the
multi-RHS triangular solves are numba kernels working on ROW-major right-hand sides (the inner
loop runs over the right-hand sides, contiguous in memory) — several times faster than a
per-column LAPACK ``dpbtrs`` for the hundreds of load cases of a stiffness sweep. A few
right-hand sides go column by column (dot-product / axpy kernel).

Storage: ``Lr`` (n, b+1) with ``Lr[i, b - j] = L[i, i - j]`` (row i of the lower factor, the
diagonal last).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
from numba import njit, prange
from numpy.typing import NDArray
from scipy.sparse.csgraph import reverse_cuthill_mckee

from crossover_twin.errors import SolverError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@njit(cache=True)
def band_forward_nb(Lr: FloatArray, X: FloatArray) -> None:
    """In place: X ← L⁻¹ X for the banded lower factor ``Lr`` (n, b+1); X (n, m) row-major."""
    n, w = Lr.shape
    b = w - 1
    m = X.shape[1]
    for i in range(n):
        j0 = max(0, i - b)
        for k in range(j0, i):
            lik = Lr[i, b - (i - k)]
            if lik != 0.0:
                for c in range(m):
                    X[i, c] -= lik * X[k, c]
        inv = 1.0 / Lr[i, b]
        for c in range(m):
            X[i, c] *= inv


@njit(cache=True)
def band_backward_nb(Lr: FloatArray, X: FloatArray) -> None:
    """In place: X ← L⁻ᵀ X for the banded lower factor ``Lr`` (n, b+1); X (n, m) row-major."""
    n, w = Lr.shape
    b = w - 1
    m = X.shape[1]
    for i in range(n - 1, -1, -1):
        inv = 1.0 / Lr[i, b]
        for c in range(m):
            X[i, c] *= inv
        j0 = max(0, i - b)
        for k in range(j0, i):
            lik = Lr[i, b - (i - k)]
            if lik != 0.0:
                for c in range(m):
                    X[k, c] -= lik * X[i, c]


@njit(cache=True, fastmath=True)
def band_solve_cols_nb(Lr: FloatArray, XT: FloatArray) -> None:
    """In place: each ROW x of ``XT`` (m, n) ← L⁻ᵀ L⁻¹ x. For a few right-hand sides: the
    forward pass is a dot product and the backward pass an axpy, both over contiguous memory."""
    n, w = Lr.shape
    b = w - 1
    for c in range(XT.shape[0]):
        x = XT[c]
        for i in range(n):
            j0 = max(0, i - b)
            s = x[i]
            off = b - (i - j0)
            for k in range(j0, i):
                s -= Lr[i, off + k - j0] * x[k]
            x[i] = s / Lr[i, b]
        for i in range(n - 1, -1, -1):
            xi = x[i] / Lr[i, b]
            x[i] = xi
            j0 = max(0, i - b)
            off = b - (i - j0)
            for k in range(j0, i):
                x[k] -= Lr[i, off + k - j0] * xi


@njit(cache=True, parallel=True)
def band_cho_solve_nb(cb: FloatArray, Y: FloatArray, block: int) -> None:
    """In place ``Y ← (L Lᵀ)⁻¹ Y`` for the lower banded Cholesky factor ``cb`` (LAPACK lower
    band storage, ``cb[i − j, j] = L[i, j]``, as ``scipy.linalg.cholesky_banded(lower=True)``
    returns it) and many right-hand sides ``Y`` (n, m), row-major. The right-hand sides are
    split into blocks of ``block`` columns solved in parallel; within a block each row is
    accumulated in a local buffer by contiguous AXPYs over the block's columns (vectorised),
    where LAPACK's ``pbtrs`` runs one right-hand side at a time (measured 3-4x less CPU for
    the full site's 1282 right-hand sides, 3506 dofs, bandwidth 49)."""
    bw = cb.shape[0] - 1
    n, m = Y.shape
    nb = (m + block - 1) // block
    for q in prange(nb):
        j0 = q * block
        j1 = min(m, j0 + block)
        w = j1 - j0
        acc = np.empty(w)
        # forward: L y = b
        for i in range(n):
            for j in range(w):
                acc[j] = Y[i, j0 + j]
            for k in range(1, min(bw, i) + 1):
                lik = cb[k, i - k]
                if lik != 0.0:
                    row = Y[i - k, j0:j1]
                    for j in range(w):
                        acc[j] -= lik * row[j]
            d = 1.0 / cb[0, i]
            for j in range(w):
                Y[i, j0 + j] = acc[j] * d
        # backward: Lᵀ x = y
        for i in range(n - 1, -1, -1):
            for j in range(w):
                acc[j] = Y[i, j0 + j]
            for k in range(1, min(bw, n - 1 - i) + 1):
                lki = cb[k, i]
                if lki != 0.0:
                    row = Y[i + k, j0:j1]
                    for j in range(w):
                        acc[j] -= lki * row[j]
            d = 1.0 / cb[0, i]
            for j in range(w):
                Y[i, j0 + j] = acc[j] * d


def band_permutation(pattern: sp.spmatrix) -> tuple[IntArray, int]:
    """(perm, half-bandwidth) of the reverse Cuthill–McKee ordering of a symmetric pattern."""
    A = sp.csr_matrix(pattern)
    perm = np.asarray(reverse_cuthill_mckee(A, symmetric_mode=True), dtype=np.int64)
    P = A[perm][:, perm].tocoo()
    bw = int(np.max(np.abs(P.row - P.col))) if P.nnz else 0
    return perm, bw


class BandedCholesky:
    """Cholesky factor of a sparse SPD matrix ``A`` in a (given or RCM) band ordering.

    ``solve(R)`` accepts (n,) or (n, m) and returns the same shape. Raises SolverError if ``A``
    is not positive definite (a bearer or rail without support: a mechanism).
    """

    def __init__(self, A: sp.spmatrix, perm: IntArray | None = None, bandwidth: int | None = None) -> None:
        A = sp.csr_matrix(A)
        if perm is None or bandwidth is None:
            perm, bandwidth = band_permutation(A)
        self.n = int(A.shape[0])
        self.perm = perm
        self.bandwidth = int(bandwidth)
        P = A[perm][:, perm].tocoo()
        low = P.row >= P.col
        off = P.row[low] - P.col[low]
        if off.size and int(off.max()) > self.bandwidth:
            raise SolverError(f"matrix is wider than the band ({int(off.max())} > {self.bandwidth})")
        ab = np.zeros((self.bandwidth + 1, self.n))
        np.add.at(ab, (off, P.col[low]), P.data[low])  # LAPACK lower band: ab[i - j, j]
        try:
            c = sla.cholesky_banded(ab, lower=True, check_finite=False)
        except np.linalg.LinAlgError as exc:
            raise SolverError(
                f"static stiffness is not positive definite ({exc}); a bearer or rail has lost all support"
            ) from None
        self.c = c
        """The factor in LAPACK lower band storage, ``c[i − j, j] = L[i, j]`` (b+1, n)."""
        # LAPACK ab[i - j, j] = L[i, j]  ->  row storage Lr[i, b - (i - j)]
        b = self.bandwidth
        Lr = np.zeros((self.n, b + 1))
        for d in range(b + 1):
            Lr[d:, b - d] = c[d, : self.n - d]
        self.Lr = Lr
        self.inv_perm = np.empty_like(perm)
        self.inv_perm[perm] = np.arange(self.n)

    def solve(self, R: FloatArray) -> FloatArray:
        R = np.asarray(R, dtype=np.float64)
        vec = R.ndim == 1
        R2 = R.reshape(self.n, -1)
        if R2.shape[1] <= 2:  # one or two right-hand sides: column by column
            XT = np.ascontiguousarray(R2[self.perm].T)
            band_solve_cols_nb(self.Lr, XT)
            out = XT.T[self.inv_perm]
        else:  # many: row-major, vectorised over the right-hand sides
            X = np.ascontiguousarray(R2[self.perm])
            band_forward_nb(self.Lr, X)
            band_backward_nb(self.Lr, X)
            out = X[self.inv_perm]
        return np.asarray(out.ravel() if vec else out, dtype=np.float64)

    def solve_rows_permuted(self, Rt: sp.spmatrix) -> FloatArray:
        """``(A⁻¹ Rtᵀ)[perm]`` (n, m) for the sparse right-hand sides given as the ROWS of
        ``Rt`` (m, n): the solution in the factor's (RCM) dof order, row-major, by the parallel
        block kernel :func:`band_cho_solve_nb`. Staying in the permuted order saves scattering
        the (n, m) result back; callers permute their sparse operators instead (``op[:, perm]``)."""
        R = sp.coo_matrix(Rt)
        Y = np.zeros((self.n, R.shape[0]))
        np.add.at(Y, (self.inv_perm[R.col], R.row), R.data)
        band_cho_solve_nb(self.c, Y, 64)
        return Y
