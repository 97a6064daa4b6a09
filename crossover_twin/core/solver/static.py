"""Static analyses: gravity equilibrium, load cases with nonlinear supports, composite stiffness.

Nonlinear supports (tensionless / gapped springs) make the static problem the minimisation of
the convex, piecewise-quadratic energy

    Π(u) = ½ uᵀ K u − fᵀ u + Σᵢ ½ kᵢ φᵢ(dᵢ)²,   d = B u,
    φᵢ = dᵢ (linear spring)  or  max(0, dᵢ − gapᵢ) (tensionless / gapped)

solved EXACTLY by a semismooth Newton (active-set) iteration: with the contact set A fixed the
problem is linear; solve it, update A from the new compressions, and accept the step only if
the energy does not increase (otherwise an exact line search along the step, which is a 1-D
convex piecewise quadratic). It terminates when A repeats: the solution then satisfies every
spring law exactly (no penalty, no tolerance on the force law). Factorisations are cached per
contact set, so load cases with the same contact set cost one back-substitution.

Two implementations of the linear solve inside that iteration, with the same iteration and so
the same answers:

* :class:`StaticSolver` (reference) factorises K + Bᵀ diag(k·A) B afresh (SuperLU) for every
  contact set A it visits;
* :class:`LowRankStaticSolver` factorises ONE base contact set A₀ (banded Cholesky in the
  reverse Cuthill–McKee order, :mod:`crossover_twin.core.solver.banded`) and treats any other
  contact set as the rank-|C| change on the springs C = A △ A₀ (Woodbury / Schur complement on
  the changed supports, below). A contact change under a static load is local (a few springs
  lift off or close), so each visited set costs a small dense solve instead of a factorisation
  (the capacitance algebra of :mod:`crossover_twin.core.solver.lowrank`).

Woodbury on the changed supports. With δ_C = ±k_C (+ closing, − lifting off),
K_A = K₀ + B_Cᵀ diag(δ_C) B_C and rhs_A = rhs₀ + B_Cᵀ diag(δ_C) gap_C. With the base solution
u₀ = K₀⁻¹ rhs₀, the influence columns Z_C = K₀⁻¹ B_Cᵀ and G_CC = B_C Z_C:

    (diag(1/δ_C) + G_CC) y = gap_C − B_C u₀,     u_A = u₀ + Z_C y,

exact (no approximation): y is the change of the force of the changed springs. Columns of Z
(and of G = B Z) are computed once per spring on first use and cached.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from crossover_twin.core.laws import support_in_contact_columns, support_stretch_array
from crossover_twin.core.solver import _static_kernels as K_
from crossover_twin.core.solver.banded import BandedCholesky, band_permutation
from crossover_twin.core.solver.lowrank import capacitance_matrix
from crossover_twin.core.track.model import TrackModel
from crossover_twin.errors import SolverError

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class StaticResult:
    """Equilibrium ``u`` (m/rad, from the unloaded geometry, w down) with the contact set.

    ``active`` (n_s,) springs in contact; ``support_force`` (N, up on the bearer);
    ``iterations`` active-set iterations (1 = linear); ``converged`` always True (else raised).
    """

    u: FloatArray
    active: BoolArray
    support_force: FloatArray
    iterations: int
    converged: bool = True


class FactorCache:
    """Sparse LU factors of a matrix that depends on which supports are in contact, one per
    contact set, the oldest dropped first beyond ``max_size`` (used by the static solver and by
    the co-simulation's track side)."""

    def __init__(self, max_size: int) -> None:
        self._lu: dict[bytes, spla.SuperLU] = {}
        self.max_size = max_size

    def get(
        self, active: BoolArray, build: Callable[[], sp.csc_matrix], what: str, hint: str = ""
    ) -> tuple[spla.SuperLU, bool]:
        """(factor of ``build()`` for this contact set, True when it was factorised now).
        A singular matrix raises SolverError naming ``what`` and the supports in contact."""
        key = np.packbits(active).tobytes()
        lu = self._lu.get(key)
        if lu is not None:
            return lu, False
        try:
            lu = spla.splu(build(), permc_spec="COLAMD")
        except RuntimeError as exc:  # singular: a floating body
            raise SolverError(
                f"{what} is singular with {int(active.sum())} supports in contact ({exc}){hint}"
            ) from None
        if len(self._lu) >= self.max_size:
            self._lu.pop(next(iter(self._lu)))
        self._lu[key] = lu
        return lu, True


class StaticSolver:
    """Static solves on one TrackModel with factorisations cached per contact set."""

    def __init__(self, model: TrackModel, max_cache: int = 32) -> None:
        self.model = model
        s = model.supports
        self._B = s.B
        self._k = s.k
        self._gap = s.gap
        self._nl = s.nonlinear
        self._factors = FactorCache(max_cache)
        self._max_cache = max_cache
        self.n_factorisations = 0

    def factor(self, active: BoolArray) -> spla.SuperLU:
        lu, new = self._factors.get(
            active, lambda: self.model.K_with_supports(active).tocsc(), "static stiffness",
            "; a bearer or rail has lost all support",
        )
        self.n_factorisations += int(new)
        return lu

    def _rhs(self, f: FloatArray, active: BoolArray) -> FloatArray:
        kg = np.where(active & self._nl, self._k * self._gap, 0.0)
        if np.any(kg):
            return np.asarray(f + self._B.T @ kg, dtype=np.float64)
        return f

    def active_of(self, u: FloatArray) -> BoolArray:
        return self.model.supports.in_contact(self._B @ u)

    def energy(self, u: FloatArray, f: FloatArray) -> float:
        phi = support_stretch_array(np.ascontiguousarray(self._B @ u), self._gap, self._nl)
        return float(0.5 * u @ (self.model.K @ u) - f @ u + 0.5 * np.sum(self._k * phi * phi))

    def _line_search(self, u: FloatArray, du: FloatArray, f: FloatArray) -> float:
        """Exact minimiser t ∈ [0, 1] of Π(u + t du) (convex, piecewise quadratic) by bisection
        on the monotone derivative."""
        Ku, Kdu = self.model.K @ u, self.model.K @ du
        d0, dd = self._B @ u, self._B @ du
        a0 = float(du @ Ku - f @ du)
        a1 = float(du @ Kdu)

        def deriv(t: float) -> float:
            phi = support_stretch_array(d0 + t * dd, self._gap, self._nl)
            return a0 + t * a1 + float(np.sum(self._k * phi * dd))

        if deriv(1.0) <= 0.0:
            return 1.0
        lo, hi = 0.0, 1.0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if deriv(mid) > 0.0:
                hi = mid
            else:
                lo = mid
        return 0.5 * (lo + hi)

    def _prepare(self, f: FloatArray, base: FloatArray | None) -> object:
        """Per-load data for :meth:`_solve_active` (here: nothing but the load)."""
        return f

    def _solve_active(self, ctx: object, f: FloatArray, active: BoolArray) -> FloatArray:
        """The linear solve with the contact set ``active`` fixed."""
        return np.asarray(self.factor(active).solve(self._rhs(f, active)), dtype=np.float64)

    def solve(
        self, f: FloatArray, u0: FloatArray | None = None, max_iter: int = 200, base: FloatArray | None = None
    ) -> StaticResult:
        """Equilibrium under the load ``f`` (N, down positive). ``u0``: starting guess.

        ``base``: the linear solution with the solver's base contact set, if the caller has it
        already (used by :class:`LowRankStaticSolver`; ignored here)."""
        f = np.asarray(f, dtype=np.float64)
        if not np.all(np.isfinite(f)):
            raise SolverError("static load vector has non-finite entries")
        ctx = self._prepare(f, base)
        if u0 is None:
            active = np.ones(self._k.shape[0], dtype=bool)
            u = self._solve_active(ctx, f, active)
        else:
            u = np.asarray(u0, dtype=np.float64).copy()
        active = self.active_of(u)
        seen: set[bytes] = set()
        for it in range(1, max_iter + 1):
            u_new = self._solve_active(ctx, f, active)
            new_active = self.active_of(u_new)
            if np.array_equal(new_active, active):
                return StaticResult(u_new, active, self.model.supports.force(self._B @ u_new), it)
            key = np.packbits(new_active).tobytes()
            if key in seen or self.energy(u_new, f) > self.energy(u, f):
                t = self._line_search(u, u_new - u, f)
                u_new = u + t * (u_new - u)
                new_active = self.active_of(u_new)
            seen.add(np.packbits(active).tobytes())
            u, active = u_new, new_active
        raise SolverError(f"static contact iteration did not settle in {max_iter} iterations")


@dataclass
class _LowRankLoad:
    """Per-load data of the low-rank solve: base solution u₀ (m) and its compressions B u₀."""

    u: FloatArray
    d: FloatArray


class LowRankStaticSolver(StaticSolver):
    """:class:`StaticSolver` whose contact changes are low-rank updates of one factorisation.

    ``base_active`` (n_s,) the contact set factorised (default: every spring in contact, the
    start of the iteration); :meth:`rebase` moves it (e.g. to the gravity set before a sweep).
    Contact sets differing from the base on more than ``max_rank`` springs are factorised
    afresh (banded, cached like the reference). ``n_factorisations`` counts factorisations,
    ``n_updates`` low-rank solves, ``max_rank_used`` the largest |C| met.
    """

    def __init__(
        self, model: TrackModel, base_active: BoolArray | None = None, max_rank: int = 128, max_cache: int = 8
    ) -> None:
        super().__init__(model, max_cache=max_cache)
        pattern = abs(model.K) + abs(model.supports.stiffness_matrix(None)) + sp.identity(model.n_dof)
        self._perm, self._bw = band_permutation(pattern)
        self._max_rank = int(max_rank)
        self.halo = 2  # bearers each side whose influence columns are fetched together
        self._banded: dict[bytes, BandedCholesky] = {}
        self.n_updates = 0
        self.max_rank_used = 0
        self.rebase(np.ones(self._k.shape[0], dtype=bool) if base_active is None else base_active)

    @property
    def bandwidth(self) -> int:
        """Half-bandwidth of the factor in the RCM order (≈ 50 on the default site)."""
        return self._bw

    @property
    def base_active(self) -> BoolArray:
        return self._A0.copy()

    def _factor_banded(self, active: BoolArray) -> BandedCholesky:
        key = np.packbits(active).tobytes()
        fac = self._banded.get(key)
        if fac is None:
            fac = BandedCholesky(self.model.K_with_supports(active), self._perm, self._bw)
            self.n_factorisations += 1
            if len(self._banded) >= self._max_cache:
                self._banded.pop(next(iter(self._banded)))
            self._banded[key] = fac
        return fac

    def rebase(self, active: BoolArray) -> None:
        """Factorise ``active`` as the new base contact set (drops the influence columns)."""
        self._A0 = np.asarray(active, dtype=np.bool_).copy()
        self._F0 = self._factor_banded(self._A0)
        n_s = self._k.shape[0]
        self._slot = np.full(n_s, -1, dtype=np.int64)  # spring -> column of _Z/_G
        self._Z = np.empty((self.model.n_dof, 0))  # K₀⁻¹ B_iᵀ (m/N per unit spring force)
        self._G = np.empty((n_s, 0))  # B K₀⁻¹ B_iᵀ (m/N)
        self._n_cols = 0
        self._spring_of_slot = np.zeros(0, dtype=np.int64)
        self._h0 = np.where(self._A0 & self._nl, self._k * self._gap, 0.0)  # N, base gap forces

    def base_solve(self, F: FloatArray) -> FloatArray:
        """K₀⁻¹ F for one (n,) or many (n, m) right-hand sides (the base factorisation)."""
        return self._F0.solve(F)

    def _columns(self, C: NDArray[np.int64]) -> NDArray[np.int64]:
        """Slots of the influence columns of springs ``C``, computing the missing ones."""
        missing = np.unique(C[self._slot[C] < 0])
        if missing.size:
            start = self._n_cols
            need = start + missing.size
            if need > self._Z.shape[1]:  # grow the caches geometrically
                cap = max(need, 2 * self._Z.shape[1], 16)
                Z = np.empty((self._Z.shape[0], cap), order="F")
                G = np.empty((self._G.shape[0], cap), order="F")
                Z[:, :start], G[:, :start] = self._Z[:, :start], self._G[:, :start]
                self._Z, self._G = Z, G
                sos = np.full(cap, -1, dtype=np.int64)
                sos[:start] = self._spring_of_slot[:start]
                self._spring_of_slot = sos
            Bt = np.asarray(self._B[missing].toarray().T, dtype=np.float64)
            Znew = self._F0.solve(Bt)
            self._Z[:, start:need] = Znew
            self._G[:, start:need] = np.asarray(self._B @ Znew)
            self._slot[missing] = start + np.arange(missing.size)
            self._spring_of_slot[start:need] = missing
            self._n_cols = need
        return self._slot[C]

    def _with_halo(self, springs: NDArray[np.int64]) -> NDArray[np.int64]:
        """``springs`` plus the nonlinear springs of the bearers within ``halo`` numbers on the
        same line: a contact change spreads to the neighbours, so fetching them together saves
        solves (each column is exact; this only decides WHEN it is computed)."""
        sup = self.model.supports
        keep = np.zeros(self._k.shape[0], dtype=bool)
        keep[springs] = True
        for line in np.unique(sup.line[springs]):
            on = sup.line == line
            nums = np.unique(sup.bearer[springs][sup.line[springs] == line])
            near = np.any(np.abs(sup.bearer[on][:, None] - nums[None, :]) <= self.halo, axis=1)
            keep[np.nonzero(on)[0][near]] = True
        keep &= self._nl
        keep[springs] = True
        return np.asarray(np.nonzero(keep & (self._slot < 0))[0], dtype=np.int64)

    def prefetch(self, springs: NDArray[np.int64]) -> None:
        """Compute the influence columns of ``springs`` in one multi-RHS solve (optional: they
        are computed on first use otherwise, one solve per visited set)."""
        self._columns(np.asarray(springs, dtype=np.int64))

    def solve(
        self, f: FloatArray, u0: FloatArray | None = None, max_iter: int = 200, base: FloatArray | None = None
    ) -> StaticResult:
        """Equilibrium under ``f`` (N, down positive), exact; the iteration starts from the
        base-set solution of ``f`` (``base`` if given), so ``u0`` is not needed (accepted for
        the interface). Runs in reduced coordinates (numba kernel) and falls back to the
        generic iteration if the contact set moves further than ``max_rank`` springs."""
        f = np.asarray(f, dtype=np.float64)
        if not np.all(np.isfinite(f)):
            raise SolverError("static load vector has non-finite entries")
        ctx = self._prepare(f, base)
        assert isinstance(ctx, _LowRankLoad)
        n_s = self._k.shape[0]
        active = np.empty(n_s, dtype=np.bool_)
        need = np.zeros(n_s, dtype=np.bool_)
        while True:
            nc = self._n_cols
            y = np.zeros(nc)
            status, it = K_.lowrank_contact_nb(
                self._G[:, :nc],
                self._slot,
                self._spring_of_slot[:nc],
                ctx.d,
                self._k,
                self._gap,
                self._nl,
                self._A0,
                self._h0,
                active,
                y,
                need,
                self._max_rank,
                max_iter,
            )
            if status == K_.NEED_COLUMNS:
                self._columns(self._with_halo(np.nonzero(need)[0]))
                need[:] = False
                continue
            break
        if status == K_.TOO_LARGE:
            return super().solve(f, None, max_iter, base=ctx.u)
        if status == K_.SINGULAR:
            raise SolverError(
                f"static stiffness is singular with {int(active.sum())} supports in "
                "contact; a bearer or rail has lost all support"
            )
        if status == K_.NOT_CONVERGED:
            raise SolverError(f"static contact iteration did not settle in {max_iter} iterations")
        nz = np.nonzero(y)[0]
        self.n_updates += 1
        self.max_rank_used = max(self.max_rank_used, int(nz.size))
        u = ctx.u + self._Z[:, nz] @ y[nz] if nz.size else ctx.u.copy()
        return StaticResult(u, active.copy(), self.model.supports.force(self._B @ u), it)

    def _prepare(self, f: FloatArray, base: FloatArray | None) -> object:
        u0 = self._F0.solve(self._rhs(f, self._A0)) if base is None else np.asarray(base, dtype=np.float64)
        return _LowRankLoad(u0, np.asarray(self._B @ u0, dtype=np.float64))

    def _solve_active(self, ctx: object, f: FloatArray, active: BoolArray) -> FloatArray:
        assert isinstance(ctx, _LowRankLoad)
        C = np.nonzero(active != self._A0)[0]
        if C.size == 0:
            return ctx.u.copy()
        if C.size > self._max_rank:
            return self._factor_banded(active).solve(self._rhs(f, active))
        self.n_updates += 1
        self.max_rank_used = max(self.max_rank_used, int(C.size))
        cols = self._columns(C)
        delta = np.where(active[C], self._k[C], -self._k[C])
        S = capacitance_matrix(self._G, C, cols, np.asarray(delta, dtype=np.float64))
        gapC = np.where(self._nl[C], self._gap[C], 0.0)
        try:
            y = np.linalg.solve(S, gapC - ctx.d[C])
        except np.linalg.LinAlgError:
            raise SolverError(
                f"static stiffness is singular with {int(active.sum())} supports in "
                "contact; a bearer or rail has lost all support"
            ) from None
        u = ctx.u + self._Z[:, cols] @ y
        if not np.all(np.isfinite(y)):  # as the reference (SuperLU): exact singularity only
            raise SolverError(
                f"static stiffness is singular with {int(active.sum())} supports in "
                "contact; a bearer or rail has lost all support"
            )
        return np.asarray(u, dtype=np.float64)


def solve_static(model: TrackModel, f: FloatArray, u0: FloatArray | None = None) -> StaticResult:
    """One static load case (see :class:`StaticSolver`)."""
    return StaticSolver(model).solve(f, u0)


def solve_gravity(model: TrackModel, solver: StaticSolver | None = None) -> StaticResult:
    """Equilibrium under self-weight: the preload state of every support."""
    return (solver or StaticSolver(model)).solve(model.f_gravity)


@dataclass(frozen=True)
class CompositeStiffness:
    """Composite stiffness per (line, bearer, side) of the running rails (§6.1).

    ``k`` (N/m) = P / Δw_rail; ``rail`` / ``bearer`` (m) the static displacement increase of
    the rail and of the bearer under the rail at the loaded bearer; ``iterations`` of the
    contact iteration per load case (1 = the gravity contact set held).
    """

    line: NDArray[np.str_]
    bearer: NDArray[np.int64]
    side: NDArray[np.str_]
    x: FloatArray
    k: FloatArray
    rail: FloatArray
    bearer_disp: FloatArray
    iterations: NDArray[np.int64]
    load: float
    n_factorisations: int

    def get(self, line: str, bearer: int, side: str) -> float:
        m = (self.line == line) & (self.bearer == bearer) & (self.side == side)
        return float(self.k[np.nonzero(m)[0][0]])


def composite_stiffness(
    model: TrackModel,
    load: float = 100e3,
    lines: tuple[str, ...] = ("down",),
    bearers: list[int] | None = None,
    batch: int = 128,
    method: str = "lowrank",
) -> CompositeStiffness:
    """Static 100 kN on each running rail of a line above each bearer, one bearer at a time.

    The gravity contact set is factorised once and every load case starts as a solve with it
    (blocks of ``batch`` right-hand sides). A case whose solution changes the contact set
    (lift-off or a gap closing) is re-solved exactly by the active-set iteration from that
    solution: ``method="lowrank"`` (default) treats each visited contact set as a low-rank
    update of the gravity factorisation (:class:`LowRankStaticSolver`); ``"refactor"`` is the
    reference that factorises every visited set (:class:`StaticSolver`). Both give the same
    answers to rounding.
    """
    solver: StaticSolver
    if method == "lowrank":
        lr = LowRankStaticSolver(model)
        g = solve_gravity(model, lr)
        if not np.array_equal(g.active, lr.base_active):
            lr.rebase(g.active)
        base_solve = lr.base_solve
        solver = lr
    elif method == "refactor":
        solver = StaticSolver(model)
        g = solve_gravity(model, solver)
        base_solve = solver.factor(g.active).solve
    else:
        raise SolverError(
            f"composite_stiffness method = {method!r} is not allowed (allowed: lowrank, refactor)"
        )
    si = model.seat_info
    S, R = model.seat, model.rail_seat
    rail_dof = R.indices[R.indptr[:-1]]  # one rail w DOF per seat row
    rs_g, bs_g = R @ g.u, S @ g.u
    B, gap, nl = model.supports.B, model.supports.gap, model.supports.nonlinear
    cases: list[tuple[str, int, NDArray[np.int64]]] = []
    for line in lines:
        nums = np.unique(si.bearer[si.line == line])
        for num in nums:
            if bearers is not None and int(num) not in bearers:
                continue
            rows = np.nonzero((si.line == line) & (si.bearer == num))[0]
            if rows.size != 2:
                continue
            cases.append((line, int(num), rows))
    n = model.n_dof
    seat_rows = np.concatenate([c[2] for c in cases]) if cases else np.zeros(0, dtype=np.int64)
    dr = np.empty(seat_rows.size)
    db = np.empty(seat_rows.size)
    its = np.empty(seat_rows.size, dtype=np.int64)
    for b0 in range(0, len(cases), batch):
        chunk = cases[b0 : b0 + batch]
        F = np.zeros((n, len(chunk)))
        for j, (_, _, rows) in enumerate(chunk):
            F[rail_dof[rows], j] += load
        U = base_solve(F) + g.u[:, None]
        act = support_in_contact_columns(np.ascontiguousarray(B @ U), gap, nl)
        flip = act != g.active[:, None]
        changed = np.any(flip, axis=0)
        if isinstance(solver, LowRankStaticSolver) and np.any(changed):
            solver.prefetch(np.nonzero(np.any(flip, axis=1))[0])
        for j in np.nonzero(changed)[0].tolist():
            res = solver.solve(model.f_gravity + F[:, j], u0=U[:, j], base=U[:, j])
            U[:, j] = res.u
            its[2 * (b0 + j) : 2 * (b0 + j) + 2] = res.iterations + 1
        its[2 * b0 : 2 * (b0 + len(chunk))][np.repeat(~changed, 2)] = 1
        rows_c = np.concatenate([c[2] for c in chunk])
        col = np.repeat(np.arange(len(chunk)), 2)
        dr[2 * b0 : 2 * (b0 + len(chunk))] = U[rail_dof[rows_c], col] - rs_g[rows_c]
        db[2 * b0 : 2 * (b0 + len(chunk))] = (S[rows_c] @ U)[np.arange(rows_c.size), col] - bs_g[rows_c]
    line_arr = np.repeat(np.asarray([c[0] for c in cases]), 2)
    num_arr = np.repeat(np.asarray([c[1] for c in cases], dtype=np.int64), 2)
    return CompositeStiffness(
        line=line_arr,
        bearer=num_arr,
        side=np.asarray(si.side[seat_rows]),
        x=np.asarray(si.x[seat_rows], float),
        k=load / dr,
        rail=dr,
        bearer_disp=db,
        iterations=its,
        load=load,
        n_factorisations=solver.n_factorisations,
    )


def point_load_vector(model: TrackModel, loads: list[tuple[str, float, float]]) -> FloatArray:
    """Nodal load vector (N) of point loads ``(rail, x m, P N down)`` through the consistent
    interpolation (Nᵀ P)."""
    f = np.zeros(model.n_dof)
    for rail, x, P in loads:
        dofs, N = model.rails[rail].interp(x)
        np.add.at(f, dofs, N * P)
    return f


def is_symmetric(A: sp.spmatrix, rtol: float = 1e-12) -> bool:
    """True if the sparse matrix is symmetric to ``rtol`` of its largest entry."""
    D = (A - A.T).tocoo()
    return bool(D.nnz == 0 or np.abs(D.data).max() <= rtol * np.abs(A).max())
