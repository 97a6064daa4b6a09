"""numba kernel of the low-rank static contact iteration (driver: ``LowRankStaticSolver``).

Everything is in the reduced coordinates of :mod:`crossover_twin.core.solver.static`: the
displacement is ``u = u₀ + Z y`` with ``Z = K₀⁻¹ Bᵀ`` restricted to the springs that have an
influence column (slot), so the compressions are ``d = d₀ + G y`` (``G = B Z``, n_s × n_cols)
and, with K₀ = K + Bᵀ diag(a₀ k) B, ``K₀ Z = Bᵀ`` and ``h₀ = a₀·nl·k·gap``, the energy is

    Π(y) − Π(0) = ½ yᵀ(d − d₀)_slots − ½ Σ a₀ k (d² − d₀²) + h₀·(d − d₀) + ½ Σ k (φ(d)² − φ(d₀)²)

with φ(d) = d (linear spring) or max(0, d − gap) (tensionless / gapped). No n_dof-sized work
inside the iteration: O(n_s · |C|) per step.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

from crossover_twin.core.laws import support_stretch
from crossover_twin.core.solver.lowrank import (
    axpy_row,
    capacitance,
    capacitance_solve,
    contact_set,
    in_history,
)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

CONVERGED = 0
NEED_COLUMNS = 1  # some changed springs have no influence column yet (``need`` marks them)
TOO_LARGE = 2  # the contact set differs from the base on more than ``max_rank`` springs
NOT_CONVERGED = 3
SINGULAR = 4


@njit(cache=True)
def _phi2(d: float, k: float, gap: float, nl: bool) -> float:
    p = support_stretch(d, gap, nl)
    return k * p * p


@njit(cache=True)
def reduced_energy_nb(
    y: FloatArray,
    d: FloatArray,
    d0: FloatArray,
    spring_of_slot: IntArray,
    k: FloatArray,
    gap: FloatArray,
    nl: BoolArray,
    a0: BoolArray,
    h0: FloatArray,
) -> float:
    """Π(y) − Π(0) (J) of the module docstring; ``d`` must be ``d₀ + G y``."""
    e = 0.0
    for s in range(y.shape[0]):
        if y[s] != 0.0:
            i = spring_of_slot[s]
            e += 0.5 * y[s] * (d[i] - d0[i])
    for i in range(d.shape[0]):
        if a0[i]:
            e -= 0.5 * k[i] * (d[i] * d[i] - d0[i] * d0[i])
        e += h0[i] * (d[i] - d0[i])
        e += 0.5 * (_phi2(d[i], k[i], gap[i], nl[i]) - _phi2(d0[i], k[i], gap[i], nl[i]))
    return e


@njit(cache=True)
def _deriv(
    t: float,
    y: FloatArray,
    dy: FloatArray,
    d: FloatArray,
    dd: FloatArray,
    d0: FloatArray,
    spring_of_slot: IntArray,
    k: FloatArray,
    gap: FloatArray,
    nl: BoolArray,
    a0: BoolArray,
    h0: FloatArray,
) -> float:
    """dΠ/dt at y + t dy (d + t dd)."""
    g = 0.0
    for s in range(y.shape[0]):
        if dy[s] != 0.0 or y[s] != 0.0:
            i = spring_of_slot[s]
            # ½ yᵀ G y: gradient G y = (d − d₀) on the slots, along dy
            g += dy[s] * (d[i] + t * dd[i] - d0[i])
    for i in range(d.shape[0]):
        di = d[i] + t * dd[i]
        if a0[i]:
            g -= k[i] * di * dd[i]
        g += h0[i] * dd[i]
        g += k[i] * support_stretch(di, gap[i], nl[i]) * dd[i]
    return g


@njit(cache=True)
def lowrank_contact_nb(
    G: FloatArray,
    slot: IntArray,
    spring_of_slot: IntArray,
    d0: FloatArray,
    k: FloatArray,
    gap: FloatArray,
    nl: BoolArray,
    a0: BoolArray,
    h0: FloatArray,
    active: BoolArray,
    y: FloatArray,
    need: BoolArray,
    max_rank: int,
    max_iter: int,
) -> tuple[int, int]:
    """Exact active-set iteration in reduced form, from the base solution (y = 0, d = d₀).

    ``G`` (n_s × n_cols, column-major) influence columns, ``slot`` (n_s,) column of each spring
    (−1: none), ``y`` (n_cols,) out: the converged correction forces (N); ``active`` (n_s,)
    out: the converged contact set. Returns (status, iterations); on NEED_COLUMNS the springs
    whose columns are missing are marked in ``need`` (the driver adds them and calls again:
    the iteration is deterministic, so it retraces its steps). Same iteration as
    ``StaticSolver.solve``: solve with the set fixed, update the set, accept if the energy does
    not rise, else an exact line search (bisection on the monotone derivative); stop when the
    set repeats.
    """
    n_s = d0.shape[0]
    n_cols = y.shape[0]
    GT = G.T  # row-major view: row ``slot`` is that spring's influence column
    seen = np.zeros((max_iter, n_s), dtype=np.bool_)
    n_seen = 0
    y[:] = 0.0
    d = d0.copy()
    contact_set(d, gap, nl, active, active)
    y_new = np.zeros(n_cols)
    d_new = np.empty(n_s)
    new_active = np.empty(n_s, dtype=np.bool_)
    C = np.empty(n_s, dtype=np.int64)  # the changed springs, their columns, δ and rhs (first m)
    cols = np.empty(n_s, dtype=np.int64)
    delta = np.empty(n_s)
    rhs = np.empty(n_s)
    for it in range(1, max_iter + 1):
        # changed springs
        m = 0
        missing = False
        for i in range(n_s):
            if active[i] != a0[i]:
                m += 1
                if slot[i] < 0:
                    need[i] = True
                    missing = True
        if missing:
            return NEED_COLUMNS, it - 1
        if m > max_rank:
            return TOO_LARGE, it - 1
        j = 0
        for i in range(n_s):
            if active[i] != a0[i]:
                C[j] = i
                cols[j] = slot[i]
                delta[j] = k[i] if active[i] else -k[i]
                rhs[j] = (gap[i] if nl[i] else 0.0) - d0[i]
                j += 1
        y_new[:] = 0.0
        if m > 0:
            S = np.empty((m, m))
            capacitance(G, C, cols, delta, m, S)
            if not capacitance_solve(S, rhs[:m]):
                return SINGULAR, it
            for a in range(m):
                y_new[cols[a]] = rhs[a]
        d_new[:] = d0
        for a in range(m):
            axpy_row(d_new, GT, cols[a], y_new[cols[a]], 0, n_s)
        if contact_set(d_new, gap, nl, active, new_active):
            y[:] = y_new
            return CONVERGED, it
        # the current (y, d) is always a visited iterate: energy safeguard
        repeat = in_history(seen, n_seen, new_active)
        e_new = reduced_energy_nb(y_new, d_new, d0, spring_of_slot, k, gap, nl, a0, h0)
        e_old = reduced_energy_nb(y, d, d0, spring_of_slot, k, gap, nl, a0, h0)
        if repeat or e_new > e_old:
            dy = y_new - y
            dd = d_new - d
            if _deriv(1.0, y, dy, d, dd, d0, spring_of_slot, k, gap, nl, a0, h0) > 0.0:
                lo, hi = 0.0, 1.0
                for _ in range(60):
                    mid = 0.5 * (lo + hi)
                    if _deriv(mid, y, dy, d, dd, d0, spring_of_slot, k, gap, nl, a0, h0) > 0.0:
                        hi = mid
                    else:
                        lo = mid
                t = 0.5 * (lo + hi)
                for s in range(n_cols):
                    y_new[s] = y[s] + t * dy[s]
                for i in range(n_s):
                    d_new[i] = d[i] + t * dd[i]
                contact_set(d_new, gap, nl, active, new_active)
        seen[n_seen, :] = active
        n_seen += 1
        y[:] = y_new
        d[:] = d_new
        active[:] = new_active
    return NOT_CONVERGED, max_iter
