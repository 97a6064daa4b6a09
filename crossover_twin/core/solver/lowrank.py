"""The low-rank contact primitive: a factorised base stiffness plus a few springs switched.

Every contact path of core (the static solver, the passage kernel, the calibration's forward
model) solves on ONE factorised SPD base matrix K₀ (the banded Cholesky of
:mod:`crossover_twin.core.solver.banded`; in the passage the window's K_eff) and treats the
springs whose state differs from the factorised one as a low-rank change. With ``G`` the
compliance (flexibility) of the changed springs, ``G_ij = b_i · K₀⁻¹ b_jᵀ`` [m/N] (b_j the
spring's row of the compression operator B), and ``δ_j`` [N/m] the change of its stiffness
(+k closing, −k lifting off), the Woodbury identity gives the exact corrected state

    M y = r,   M = diag(1/δ_C) + G_CC   (the capacitance matrix),   d = d₀ ± G_{:,C} y,

y the change of the springs' forces [N]. This module is the home of that algebra:

* :func:`capacitance` fills M for a set C and stiffness changes δ (rows/columns of a stored
  flexibility matrix, so a caller that keeps its columns in slots passes the slot numbers);
* :func:`capacitance_solve` solves M y = r in place (LU with partial pivoting; a non-finite y
  means the contact set made the system singular: a bearer without support);
* :func:`axpy_row` adds one scaled flexibility column (stored as a ROW of a row-major
  array, contiguous) to a state vector over a row range: the corrected displacement, the
  compressions, or a sensor response;
* :func:`contact_set` / :func:`in_history` / :func:`union_into`: one active-set iteration step
  (switch each support by the sign of its stretch, detect a repeated set, the anti-cycling union).

Each path keeps what is its own outside: the static path's energy line search, the passage's
Hertz Newton on the wheels, the calibration's perturbation bookkeeping. The scalar helpers are
``inline="always"`` so the kernels that use them compile to the loops they replace.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

from crossover_twin.core.laws import support_in_contact

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]


@njit(inline="always")
def capacitance(
    G: FloatArray, rows: IntArray, cols: IntArray, delta: FloatArray, m: int, M: FloatArray
) -> None:
    """Fill the leading m×m of ``M`` with ``G[rows[a], cols[b]] + δ_a⁻¹ [a = b]``.

    ``G`` a flexibility matrix [m/N] indexed (spring row, stored column); ``rows`` (≥ m,) the
    changed springs, ``cols`` (≥ m,) the stored columns of the same springs (the same array
    when G is square over the springs); ``delta`` (≥ m,) their stiffness changes [N/m], ≠ 0."""
    for a in range(m):
        ra = rows[a]
        for b in range(m):
            M[a, b] = G[ra, cols[b]]
        M[a, a] += 1.0 / delta[a]


@njit(cache=True)
def capacitance_solve(M: FloatArray, r: FloatArray) -> bool:
    """``r ← M⁻¹ r`` (in place): the force changes [N] of the changed springs; returns whether
    they are finite. A contact set that leaves a bearer unsupported makes M singular: an
    exact zero pivot raises ``np.linalg.LinAlgError``, a near-zero one returns False."""
    r[:] = np.linalg.solve(M, r)
    for a in range(r.shape[0]):
        if not np.isfinite(r[a]):
            return False
    return True


@njit(inline="always")
def axpy_row(out: FloatArray, Zr: FloatArray, j: int, f: float, lo: int, hi: int) -> None:
    """``out[lo:hi] += f · Zr[j, lo:hi]``: one flexibility column (row ``j`` of the row-major
    ``Zr``) scaled by the force ``f`` [N], over the rows ``[lo, hi)``. Unsigned offsets: no
    wraparound test and no array view (an NRT incref/decref pair) in the kernels' inner loops."""
    ur = np.uint64(lo)
    uj = np.uint64(j)
    for z in range(np.uint64(hi - lo)):
        out[ur + z] += f * Zr[uj, ur + z]


@njit(inline="always")
def contact_set(d: FloatArray, gap: FloatArray, nl: BoolArray, old: BoolArray, new: BoolArray) -> bool:
    """The contact set ``new`` (n_s,) of the compressions ``d`` [m] (the first n_s entries: the
    tensionless gap spring of :mod:`crossover_twin.core.laws`); True when it equals ``old``."""
    same = True
    for i in range(new.shape[0]):
        new[i] = support_in_contact(d[i], gap[i], nl[i])
        if new[i] != old[i]:
            same = False
    return same


@njit(inline="always")
def in_history(hist: BoolArray, n_hist: int, A: BoolArray) -> bool:
    """Whether the contact set ``A`` is one of the first ``n_hist`` rows of ``hist`` (a cycle)."""
    n_s = A.shape[0]
    for h in range(n_hist):
        eq = True
        for i in range(n_s):
            if hist[h, i] != A[i]:
                eq = False
                break
        if eq:
            return True
    return False


@njit(inline="always")
def union_into(A: BoolArray, B: BoolArray) -> None:
    """``A ← A ∨ B``: the anti-cycling rule of a repeated set (more contacts: monotone)."""
    for i in range(A.shape[0]):
        A[i] = A[i] or B[i]


@njit(cache=True)
def capacitance_matrix(G: FloatArray, rows: IntArray, cols: IntArray, delta: FloatArray) -> FloatArray:
    """:func:`capacitance` as a new (m, m) array, for the Python paths."""
    m = rows.shape[0]
    M = np.empty((m, m))
    capacitance(G, rows, cols, delta, m, M)
    return M
