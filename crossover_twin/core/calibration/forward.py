"""Quasi-static forward model: per-sensor bearer deflection for a passage, through the site chain.

What it computes
----------------
A train (axle offsets and loads) crosses the running rails of one line. At every position
``X`` of its front axle (a grid of step ``dx``) the track is in STATIC equilibrium under
self-weight plus the wheel loads; the supports keep their exact nonlinear laws (tensionless,
gaps: thesis eq. 5.1 / 5.3). The bearer displacement under each sensor, minus its
gravity value, is the sensor's deflection history ``Δs_j(X)``. Time is ``t = X / v``; the
history is sampled at the logger rate and passed through the same chain as the measurements
(zero-phase 4th-order Butterworth 2–40 Hz, datum from the cumulative distribution, peak),
so model and measurement are compared like with like (the 2 Hz high-pass removes 5–20 % of
a bogie's quasi-static bowl, depending on speed; :func:`chain_peak` keeps that bias in).

How it is fast ("factorisation reuse")
--------------------------------------
One sparse factorisation per forward solve: the structure plus the supports in contact at
gravity (``A_g``), reordered by reverse Cuthill–McKee into a band of width ~50 and factorised
by the track's banded Cholesky (:class:`~crossover_twin.core.solver.banded.BandedCholesky`, the
one the static solver uses too). From it, the dense block ``W = [B; S] K_g⁻¹`` (springs and sensor seats
by DOFs) costs one block back-substitution. Then

* influence lines ``W N(x)ᵀ`` of a unit wheel load at every grid point of each rail are a
  sparse product; a whole train is a sum of shifted influence lines (axle offsets rounded to
  ``dx``), so ANY train or load factor costs additions only;
* a position where a spring changes contact state (lift-off, a gap closing) is solved exactly
  by an active-set iteration whose linear systems use the same factorisation through the
  Woodbury identity on the few changed springs (``G_BB = B K_g⁻¹ Bᵀ`` is part of ``W``);
* the sensitivities of the sensor deflections to every spring stiffness are exact (adjoint,
  again from ``W``): ``∂Δs_j/∂k_i = −(S K_A⁻¹ b_i) φ_i + (S K_g⁻¹ b_i) φ_i^g`` with φ the
  spring compression minus gap (0 when open).

A "full solve" (the unit counted in reports) is one such forward evaluation of a changed
model: one factorisation, one block back-substitution, every position of every train.
Sensitivities reuse the factorisation of the forward solve at the same parameters.

Where the time goes (full default site, 3506 dofs, 936 springs, 290 sensors, 10 passages, one
BLAS thread): the block back-substitution for the 1282 right-hand sides
(numba block-AXPY kernel, ~0.09 s), the train sums over the influence lines (gather-AXPY
kernel), the contact fix-ups (:func:`~crossover_twin.core.calibration._kernels.contact_columns_nb`,
~1300 of 2195 positions, ~1.5 iterations each, in place and from the gravity contact set's
solution, so each iteration updates the ~8 springs the position changes)
and the like-with-like chain of every sensor-passage record
(:func:`~crossover_twin.core.calibration._kernels.chain_rows_multi_nb`, ~90 µs per record,
all passages of a sweep in one parallel call). Every kernel is exact (the same values as the
plain numpy/scipy path to rounding; tested in test_calib_fast_kernels.py).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Protocol

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.linalg.blas import dgemm
from scipy.signal import sosfilt_zi

from crossover_twin.core.calibration._kernels import (
    chain_peaks_nb,
    chain_rows_multi_nb,
    chain_rows_nb,
    changed_rows_nb,
    contact_columns_nb,
    gather_axpy_nb,
)
from crossover_twin.core.laws import (
    support_in_contact_array,
    support_in_contact_columns,
    support_stretch_array,
    support_stretch_columns,
)
from crossover_twin.core.processing.deflection import datum_from_cdf
from crossover_twin.core.processing.filters import bandpass_sos, bandpass_zero_phase
from crossover_twin.core.solver.banded import BandedCholesky
from crossover_twin.core.solver.lowrank import capacitance_matrix
from crossover_twin.core.solver.static import StaticSolver
from crossover_twin.core.track.model import ReadPoints, TrackModel
from crossover_twin.errors import SolverError, config_error

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
END_TAPER = 1.5
"""Length [m] over which the wheel loads ramp in and out at the ends of each rail of the model
(the train comes from and leaves to track outside it: no load steps at a free rail end).
1.5 m ≈ two bearer spacings, the margin between a cropped site's ends and its first sensors;
a ramp as long as a cropped site (~11 m) would shape every sensor's history into a load hump
centred on the crop and pull the peaks towards it. The sensor-array speed estimate reads 2-5 %
high on a cropped site with it, 0.2 % on the full site."""
BoolArray = NDArray[np.bool_]
Frame = tuple[FloatArray, FloatArray, FloatArray, FloatArray]
"""A contact fix-up frame: (s_eff, c_eff (n_u,), G_U (n_u, n_u), G_ST (n_u, n_sen)) of one state."""
WHEELSET_DEFAULT = (1813.0, 1.22e6, 4.0e3)
"""(unsprung mass kg, primary vertical k N/m, c N·s/m per axlebox) of an axle whose train gives
none: the Manchester benchmark vehicle (core/vehicle/params.py defaults)."""
LOCO_WHEELSET = (2600.0, 2.6e6, 15.0e3)
"""The site traffic's Class 91-like locomotive (config/vehicles.yaml ``class91``)."""
COACH_WHEELSET = (1450.0, 1.0e6, 5.0e3)
"""The site traffic's Mark IV-like coach (config/vehicles.yaml ``mark4``)."""
CONTACT_CHUNKS = 2
"""Contiguous chunks of positions the contact fix-up kernel runs in parallel (numba threads;
2 = the cores of the target machine). The values do not depend on it."""


def _minus_product(C: FloatArray, A: FloatArray, X: FloatArray) -> FloatArray:
    """``C ← C − A X`` in place for a C-contiguous float64 ``C`` (m, n), A (m, k), X (k, n);
    returns C. One BLAS call on the Fortran view ``Cᵀ ← Cᵀ − Xᵀ Aᵀ``: no temporary of the
    product (these are the sweep's largest arrays, and memory traffic is their cost)."""
    if not (C.flags.c_contiguous and C.dtype == np.float64):
        raise ValueError("_minus_product needs a C-contiguous float64 array")
    if A.shape[1] == 0 or C.size == 0:
        return C  # nothing to subtract, or no rows (BLAS refuses a zero dimension)
    out = dgemm(-1.0, X, A, beta=1.0, c=C.T, trans_a=True, trans_b=True, overwrite_c=True)
    if not np.shares_memory(out, C):  # the BLAS wrapper copied: keep the contract anyway
        C[...] = out.T
    return C


class LocalField(Protocol):
    """A wheel-load field bound to a passage speed that acts on one rail within ``x_support``
    (lo, hi) m only (a weld dip's, :class:`~crossover_twin.core.effects.weld_dip.BoundWeldField`):
    ``axle_factor(x, side, wheel load N, wheelset)`` → factor (-), exactly 1 outside."""

    side: str

    @property
    def x_support(self) -> tuple[float, float]: ...

    def axle_factor(
        self, x: FloatArray, side: str, wheel_load: float, wheelset: tuple[float, float, float]
    ) -> FloatArray: ...


# --------------------------------------------------------------------------------------------
# trains
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class AxleTrain:
    """A train as the quasi-static model sees it: axles and their loads.

    ``offsets`` (m, ≥ 0) distance of each axle behind the front axle, e.g. (0, 2.6, 16, 18.6);
    ``axle_loads`` (N, + down) static load of each axle, split equally over the two rails,
    e.g. 103 kN for a 10.5 t Mark IV axle;
    ``wheelsets`` per axle (unsprung wheelset mass kg, primary vertical stiffness N/m and
    damping N·s/m per axlebox), e.g. (1450, 1.0e6, 5e3) for a Mark IV; empty =
    :data:`WHEELSET_DEFAULT` each (only a speed-dependent load field, a weld dip's, reads them).
    """

    name: str
    offsets: tuple[float, ...]
    axle_loads: tuple[float, ...]
    wheelsets: tuple[tuple[float, float, float], ...] = ()

    def __post_init__(self) -> None:
        if len(self.offsets) != len(self.axle_loads) or not self.offsets:
            raise config_error(f"AxleTrain {self.name!r} axle_loads",
                               f"{len(self.axle_loads)} loads for {len(self.offsets)} offsets",
                               "one load per axle, at least one axle")
        if min(self.offsets) < 0 or min(self.axle_loads) <= 0:
            bad_offset = min(self.offsets) < 0
            raise config_error(f"AxleTrain {self.name!r} " + ("offsets" if bad_offset else "axle_loads"),
                               min(self.offsets) if bad_offset else min(self.axle_loads),
                               "offsets >= 0 m, loads > 0 N")
        if self.wheelsets and (
            len(self.wheelsets) != len(self.offsets) or min(min(w) for w in self.wheelsets) < 0
            or min(w[0] for w in self.wheelsets) <= 0
        ):
            raise config_error(f"AxleTrain {self.name!r} wheelsets", self.wheelsets,
                               "one (mass > 0, k >= 0, c >= 0) per axle, or none")

    def wheelset(self, i: int) -> tuple[float, float, float]:
        """(unsprung mass kg, primary k N/m, primary c N·s/m per axlebox) of axle ``i``."""
        return self.wheelsets[i] if self.wheelsets else WHEELSET_DEFAULT

    @property
    def length(self) -> float:
        """Distance from the first to the last axle (m)."""
        return float(max(self.offsets))

    def scaled(self, factor: float) -> AxleTrain:
        """Same axles with every load multiplied by ``factor`` (passenger loading, e.g. 1.05)."""
        return AxleTrain(
            self.name, self.offsets, tuple(float(a) * factor for a in self.axle_loads), self.wheelsets
        )


def bogie_vehicle(
    front: float, length: float, bogie_centres: float, wheelbase: float, axle_load: float
) -> tuple[list[float], list[float]]:
    """Axle offsets (m from the train's front axle reference) and loads (N) of one vehicle."""
    c0 = front + 0.5 * (length - bogie_centres)
    offs = [
        c0 - 0.5 * wheelbase,
        c0 + 0.5 * wheelbase,
        c0 + bogie_centres - 0.5 * wheelbase,
        c0 + bogie_centres + 0.5 * wheelbase,
    ]
    return offs, [axle_load] * 4


def intercity_train(n_coaches: int = 4, loco: bool = True, g: float = 9.81) -> AxleTrain:
    """Class 91-like locomotive + Mark IV-like coaches (the thesis' site traffic, §5.2.1).

    Assumed figures: locomotive 19.4 m, 84 t on 4 axles (21 t/axle), bogie centres 10.5 m,
    wheelbase 3.35 m; coach 23 m, 41 t on 4 axles (10.25 t/axle), bogie centres 16 m,
    wheelbase 2.6 m. Wheelsets (unsprung mass, primary k, c per axlebox): locomotive 2600 kg,
    2.6 MN/m, 15 kN·s/m; coach 1450 kg, 1.0 MN/m, 5 kN·s/m, the ``class91`` / ``mark4`` of
    config/vehicles.yaml (a test keeps them equal).
    """
    offs: list[float] = []
    loads: list[float] = []
    unsprung: list[tuple[float, float, float]] = []
    front = 0.0
    if loco:
        o, lo = bogie_vehicle(front, 19.4, 10.5, 3.35, 21.0e3 * g)
        offs += o
        loads += lo
        unsprung += [LOCO_WHEELSET] * 4
        front += 19.4
    for _ in range(n_coaches):
        o, lo = bogie_vehicle(front, 23.0, 16.0, 2.6, 10.25e3 * g)
        offs += o
        loads += lo
        unsprung += [COACH_WHEELSET] * 4
        front += 23.0
    o0 = min(offs)
    return AxleTrain(
        f"{'class91+' if loco else ''}{n_coaches}xmk4",
        tuple(float(x - o0) for x in offs),
        tuple(float(x) for x in loads),
        tuple(unsprung),
    )


# --------------------------------------------------------------------------------------------
# the surrogate
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Perturbation:
    """A model change applied WITHOUT refactorising: new spring laws and joint stiffnesses.

    ``k`` (n_s,) N/m and ``gap`` (n_s,) m replace the springs' stiffness and gap; ``kv`` /
    ``kr`` (n_j,) replace the joints' vertical (N/m) and roll (N·m/rad) stiffness. Only the
    entries that differ from the factorised model enter the Woodbury update, so a void, a
    joint or a few local stiffnesses cost a few small dense solves per position.
    """

    k: FloatArray
    gap: FloatArray
    kv: FloatArray
    kr: FloatArray


@dataclass
class Sweep:
    """Result of one train crossing the quasi-static model.

    ``X`` (n_X,) m front-axle positions; ``w`` (n_sensor, n_X) m bearer deflection under each
    sensor relative to the gravity state (+ down); ``raw_peak`` (n_sensor,) m its maximum;
    ``peak_index`` (n_sensor,) grid index of that maximum; ``n_changed`` positions solved by
    the active-set iteration; ``lift_off`` (n_s,) m most negative compression change of each
    spring (uplift) over the passage.
    """

    train: AxleTrain
    X: FloatArray
    w: FloatArray
    raw_peak: FloatArray
    peak_index: IntArray
    n_changed: int
    phi_peak: FloatArray = field(repr=False)  # (n_sensor, n_s) φ at each sensor's peak
    D_peak: list[tuple[IntArray, FloatArray]] = field(repr=False)  # Woodbury set at each peak
    phi_g: FloatArray = field(repr=False)  # (n_s,) φ at gravity
    D_g: tuple[IntArray, FloatArray] = field(repr=False)
    lift_off: FloatArray = field(repr=False, default_factory=lambda: np.zeros(0))
    line: str = "down"  # the line whose running rails carried the train

    @property
    def dx(self) -> float:
        return float(self.X[1] - self.X[0]) if self.X.size > 1 else 0.0


def _gather_rows(
    out: FloatArray, rr: list[IntArray], cc: list[IntArray], vv: list[FloatArray], inflT: FloatArray
) -> IntArray:
    """``out[c] += v · inflT[r]`` for every (row r, position c, weight v) of the wheel-load
    pieces ``rr``/``cc``/``vv`` (one array each per axle and grid neighbour), sorted by position
    for :func:`~crossover_twin.core.calibration._kernels.gather_axpy_nb`; returns the positions
    (unsorted, with repeats)."""
    r_all = np.concatenate(rr)
    c_all = np.concatenate(cc)
    v_all = np.concatenate(vv)
    order = np.argsort(c_all, kind="stable")
    gather_axpy_nb(
        out,
        np.ascontiguousarray(c_all[order]),
        np.ascontiguousarray(r_all[order]),
        np.ascontiguousarray(v_all[order]),
        inflT,
    )
    return c_all


class QuasiStaticSurrogate:
    """Quasi-static passages on one TrackModel (see the module docstring).

    ``points`` where each sensor is read: :class:`~crossover_twin.core.track.model.ReadPoints`
    (e.g. ``model.sensor_points(layout)``, each logger where it is glued on its bearer), or
    rows of ``model.seat`` (under the rails); ``line`` the line the trains run on (its two
    running rails carry the wheels); ``dx`` (m) position step, e.g. 0.1.
    """

    def __init__(self, model: TrackModel, points: ReadPoints | IntArray, line: str = "down",
                 dx: float = 0.1) -> None:
        if dx <= 0:
            raise config_error("dx", dx, "> 0 m")
        self.model = model
        self.points = points if isinstance(points, ReadPoints) else model.seat_points(points)
        self.x_sen = self.points.x
        """(n_sen,) m chainage of each sensor's bearer."""
        self.n_sen = self.points.n
        self.dx = float(dx)
        self.line = line
        self.rail_names = self.running_rails(line)
        sup = model.supports
        conn = model.connections
        self.k0 = sup.k.copy()
        self.gap0 = sup.gap.copy()
        self.kv0 = conn.kv.copy()
        self.kr0 = conn.kr.copy()
        self.nl = np.asarray(sup.nonlinear | sup.tensionless, dtype=bool)
        self.n_s = sup.n
        self.n_j = conn.n
        B = sp.csr_matrix(sup.B)
        Cv = sp.csr_matrix(conn.Bv)
        Cr = sp.csr_matrix(conn.Br)
        # gravity contact set of the factorised model (the track's own exact solver)
        g = StaticSolver(model).solve(model.f_gravity)
        self.active_g = np.asarray(g.active, dtype=bool)
        self.fact = BandedCholesky(model.K_with_supports(self.active_g))
        U = sp.vstack([B, Cv, Cr]).tocsr()  # update rows: springs, joints (v, r)
        self.n_u = int(U.shape[0])
        # Wp = (K_g⁻¹ [U; S]ᵀ)[perm] (n, n_u + n_sen): the rows · K_g⁻¹ in the factor's dof order
        perm = self.fact.perm
        self.perm = perm
        Wp = self.fact.solve_rows_permuted(sp.vstack([U, self.points.rows]))
        self.Wp = Wp
        G = np.ascontiguousarray((U[:, perm] @ Wp).T, dtype=np.float64)  # (n_u + n_sen, n_u)
        self.G_all = G  # (n_u + n_sen, n_u): [G_U; G_S]
        self.G_U = np.ascontiguousarray(G[: self.n_u])
        self.G_S = np.ascontiguousarray(G[self.n_u :])
        self.G_ST = np.ascontiguousarray(self.G_S.T)  # (n_u, n_sen) for the contact kernel
        self._tot: dict[tuple[object, ...], tuple[FloatArray, FloatArray]] = {}
        # the last field-free solution: (perturbation argument, train key, RT, fixed-up
        # positions, their contact sets), the base a local field's sweep re-solves around
        self._free: (
            tuple[Perturbation | None, tuple[object, ...] | None, FloatArray, IntArray, BoolArray] | None
        ) = None
        # the last contact fix-up frame: (perturbation argument, gravity set, frame)
        self._gframe: tuple[Perturbation | None, bytes, Frame] | None = None
        kg = np.where(self.active_g & self.nl, self.k0 * self.gap0, 0.0)
        r_base = model.f_gravity + B.T @ kg
        self.base_g = np.asarray(Wp.T @ np.asarray(r_base)[perm])  # [update rows; sensors] at gravity, K_g
        self.s_eff0 = np.r_[np.where(self.active_g, self.k0, 0.0), self.kv0, self.kr0]
        self.c_eff0 = np.r_[
            np.where(self.active_g & self.nl, self.k0 * self.gap0, 0.0), np.zeros(2 * self.n_j)
        ]
        self._grid: dict[str, tuple[float, int, FloatArray]] = {}
        self._inflT: dict[str, FloatArray] = {}
        for name in self.rail_names:
            self._grid[name] = self._influence(name)

    @property
    def W(self) -> FloatArray:
        """(n_u + n_sen, n_dof) rows · K_g⁻¹ in the model's dof order (assembled on demand: the
        surrogate keeps them in the factor's order, :attr:`Wp`)."""
        out = np.empty((self.Wp.shape[1], self.Wp.shape[0]))
        out[:, self.perm] = self.Wp.T
        return out

    def running_rails(self, line: str) -> list[str]:
        """The two running rails of ``line`` (``<line>_cess``, ``<line>_6ft``)."""
        names = [
            n
            for n, r in self.model.rails.items()
            if r.line == line and n in (f"{line}_cess", f"{line}_6ft")
        ]
        if len(names) != 2:
            raise config_error(f"line {line!r} running rails", names, f"two ({line}_cess, {line}_6ft)")
        return names

    def _grid_of(self, rail: str) -> tuple[float, int, FloatArray]:
        """Influence lines of ``rail`` (computed on first use: the other line's rails)."""
        g = self._grid.get(rail)
        if g is None:
            g = self._influence(rail)
            self._grid[rail] = g
        return g

    def unperturbed(self) -> Perturbation:
        return Perturbation(self.k0, self.gap0, self.kv0, self.kr0)

    def perturbation_of(self, model: TrackModel) -> Perturbation:
        """The Perturbation that turns the factorised model into ``model`` (same mesh)."""
        return Perturbation(
            model.supports.k.copy(),
            model.supports.gap.copy(),
            model.connections.kv.copy(),
            model.connections.kr.copy(),
        )

    # -- influence lines ----------------------------------------------------------------------
    def _influence(self, rail: str) -> tuple[float, int, FloatArray]:
        rm = self.model.rails[rail]
        x0 = float(np.floor(rm.x_min / self.dx) * self.dx)
        n = int(np.floor((rm.x_max - x0) / self.dx)) + 1
        xs = x0 + self.dx * np.arange(n)
        inside = (xs >= rm.x_min) & (xs <= rm.x_max)
        dofs, N = rm.interp_many(np.asarray(xs, dtype=np.float64))
        N = np.where(inside[:, None], N, 0.0)
        iperm = np.empty_like(self.perm)
        iperm[self.perm] = np.arange(self.perm.size)
        # loads in the factor's dof order (Wp is stored in that order)
        F = sp.csr_matrix(
            (N.ravel(), (iperm[dofs.ravel()], np.repeat(np.arange(n), 4))), shape=(self.model.n_dof, n)
        )
        inflT = np.ascontiguousarray(F.T @ self.Wp, dtype=np.float64)  # (n, n_u + n_sen)
        self._inflT[rail] = inflT
        return x0, n, inflT.T

    # -- contact and Woodbury --------------------------------------------------------------------
    def _update(self, A: BoolArray, pert: Perturbation) -> tuple[IntArray, FloatArray, FloatArray]:
        """Woodbury set for contact set ``A`` under ``pert``: (rows D, stiffness deltas s, rhs c)."""
        s_eff = np.r_[np.where(A, pert.k, 0.0), pert.kv, pert.kr]
        c_eff = np.r_[np.where(A & self.nl, pert.k * pert.gap, 0.0), np.zeros(2 * self.n_j)]
        ds = s_eff - self.s_eff0
        dc = c_eff - self.c_eff0
        D = np.nonzero((ds != 0.0) | (dc != 0.0))[0]
        return D, ds[D], dc[D]

    def _woodbury_solve(self, Dk: IntArray, sk: FloatArray, rhs: FloatArray) -> FloatArray:
        """``M⁻¹ rhs`` with the Woodbury capacitance M = diag(1/s_k) + G_U[Dk, Dk] of the
        springs Dk whose stiffness changes by s_k (every update of the factorised model)."""
        M = capacitance_matrix(self.G_U, Dk, Dk, np.asarray(sk, dtype=np.float64))
        try:
            return np.asarray(np.linalg.solve(M, rhs))
        except np.linalg.LinAlgError:
            raise SolverError(
                "contact set made the static system singular (a bearer lost all support)"
            ) from None

    def _solve_D(
        self, base: FloatArray, D: IntArray, s: FloatArray, c: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """(u-rows, sensor rows) for base responses ``base`` (n_u + n_sen, m) and update D."""
        if D.size == 0:
            return base[: self.n_u], base[self.n_u :]
        y = (
            base + np.vstack([self.G_U[:, D], self.G_S[:, D]]) @ c.reshape(-1, 1)
            if base.ndim == 2
            else base + np.r_[self.G_U[:, D] @ c, self.G_S[:, D] @ c]
        )
        nz = s != 0.0
        # rows with s = 0 but c != 0 (gap change only) add load, not stiffness
        Dk, sk = D[nz], s[nz]
        if Dk.size == 0:
            return y[: self.n_u], y[self.n_u :]
        z = self._woodbury_solve(Dk, sk, y[Dk])
        corr_u = self.G_U[:, Dk] @ z
        corr_s = self.G_S[:, Dk] @ z
        return y[: self.n_u] - corr_u, y[self.n_u :] - corr_s

    def _contact(self, d: FloatArray, pert: Perturbation) -> BoolArray:
        gap = np.ascontiguousarray(pert.gap, dtype=np.float64)
        d = np.ascontiguousarray(d, dtype=np.float64)
        if d.ndim == 1:
            return support_in_contact_array(d, gap, self.nl)
        return support_in_contact_columns(d, gap, self.nl)

    def _active_set(
        self, base: FloatArray, pert: Perturbation, A: BoolArray, max_iter: int = 60
    ) -> tuple[FloatArray, FloatArray, BoolArray]:
        """Exact contact state at one position; ``base`` (n_u + n_sen,) its K_g response."""
        seen: set[bytes] = set()
        for _ in range(max_iter):
            D, s, c = self._update(A, pert)
            u, sv = self._solve_D(base, D, s, c)
            A_new = self._contact(u[: self.n_s], pert)
            if np.array_equal(A_new, A):
                return u, sv, A
            key = np.packbits(A_new).tobytes()
            if key in seen:
                A = A | A_new  # cycling: take the union of contacts (monotone)
                continue
            seen.add(key)
            A = A_new
        raise SolverError("quasi-static contact iteration did not settle in 60 iterations")

    def _loaded(
        self,
        train: AxleTrain,
        X: FloatArray,
        load_field: Callable[[FloatArray], FloatArray] | None,
        line: str | None = None,
    ) -> FloatArray:
        """K_g responses, POSITION-major (n_X, n_u + n_sen): row c = [update rows; sensors] at
        front-axle position X[c] under gravity + the train (a sum of shifted influence lines;
        independent of the perturbation, so cached per train by :meth:`sweep`). The sum runs in
        :func:`~crossover_twin.core.calibration._kernels.gather_axpy_nb` (contiguous rows)."""
        offs = np.asarray(train.offsets)
        nX = X.size
        totT = np.empty((nX, self.n_u + self.n_sen))
        totT[:] = self.base_g[None, :]
        cols = np.arange(nX)
        line = line or self.line
        rails = self.rail_names if line == self.line else self.running_rails(line)
        rm_lo = {n: self.model.rails[n].x_min for n in rails}
        rm_hi = {n: self.model.rails[n].x_max for n in rails}
        for name in rails:
            gx0, gn, _ = self._grid_of(name)
            inflT = self._inflT[name]
            rr: list[IntArray] = []
            cc: list[IntArray] = []
            vv: list[FloatArray] = []
            axle = getattr(load_field, "axle_factor", None)  # a field bound to a speed (weld dip)
            side = name[len(line) + 1 :]
            for ia, (off, P) in enumerate(zip(offs, train.axle_loads, strict=True)):
                # wheel at X - off: linear interpolation between the two grid points
                q = (X - off - gx0) / self.dx
                i0 = np.floor(q).astype(np.int64)
                fr = q - i0
                ok = (i0 >= 0) & (i0 < gn - 1)
                rr += [i0[ok], i0[ok] + 1]
                cc += [cols[ok], cols[ok]]
                xw = X[ok] - off
                # the train comes from (and leaves to) track outside the model: taper the
                # wheel load over the first and last END_TAPER m of each rail (no load steps)
                e = np.clip(np.minimum(xw - rm_lo[name], rm_hi[name] - xw) / END_TAPER, 0.0, 1.0)
                fac = 0.5 - 0.5 * np.cos(np.pi * e)
                side_only = getattr(load_field, "rail_side", None)
                if axle is not None:
                    fac = fac * np.asarray(axle(xw, side, 0.5 * P, train.wheelset(ia)), dtype=np.float64)
                elif load_field is not None and (side_only is None or name == f"{line}_{side_only}"):
                    fac = fac * np.asarray(load_field(xw), dtype=np.float64)
                vv += [0.5 * P * fac * (1.0 - fr[ok]), 0.5 * P * fac * fr[ok]]
            _gather_rows(totT, rr, cc, vv, inflT)
        return totT

    def _gravity_frame(
        self, pert_arg: Perturbation | None, pert: Perturbation, Ag: BoolArray, Dg: IntArray, s_g: FloatArray
    ) -> Frame:
        """The contact fix-up's frame at the gravity contact set ``Ag`` of ``pert``:
        (s_eff, c_eff (n_u,) of that state, its flexibilities G_U (n_u, n_u) and G_ST (n_u,
        n_sen)), from the factorised ones by one Woodbury update with the set (Dg, s_g):
        ``G_A = G − G[:, Dk] M⁻¹ G_U[Dk, :]``, M = diag(1/s_k) + G_U[Dk, Dk].

        A loaded position's contact set differs from ``Ag`` in a few springs (7.8 on average
        on the full default site, against 38 from the factorised set: the calibrated
        stiffnesses and the gravity lift-off of a void), so its fix-up iterations solve that
        small update only. Cached for the last (perturbation argument, Ag)."""
        key = Ag.tobytes()
        hit = self._gframe
        if hit is not None and hit[0] is pert_arg and hit[1] == key:
            return hit[2]
        s0 = np.r_[np.where(Ag, pert.k, 0.0), pert.kv, pert.kr]
        c0 = np.r_[np.where(Ag & self.nl, pert.k * pert.gap, 0.0), np.zeros(2 * self.n_j)]
        nz = s_g != 0.0
        Dk, sk = Dg[nz], s_g[nz]
        if Dk.size == 0:
            frame = (s0, c0, self.G_U, self.G_ST)
        else:
            X = self._woodbury_solve(Dk, sk, np.concatenate([self.G_U[Dk], self.G_ST[Dk]], axis=1))
            GUk = self.G_U[:, Dk]
            G_UA = _minus_product(np.array(self.G_U), GUk, X[:, : self.n_u])
            G_STA = _minus_product(np.array(self.G_ST), GUk, X[:, self.n_u :])
            frame = (s0, c0, G_UA, G_STA)
        self._gframe = (pert_arg, key, frame)
        return frame

    def _fix_up(
        self, R: FloatArray, bad: IntArray, pert: Perturbation, frame: Frame | None = None
    ) -> BoolArray:
        """Exact contact at the positions ``bad`` (ascending), IN PLACE in the position-major
        responses ``R``: :func:`~crossover_twin.core.calibration._kernels.contact_columns_nb`.
        Rows ``R[bad]`` are the positions' responses in ``frame`` = (s_eff, c_eff, G_U, G_ST)
        of the state they were solved in: the gravity contact set's (:meth:`_gravity_frame`,
        what :meth:`sweep` passes), or None = the factorised model's (the K_g responses). The
        converged state does not depend on the frame (the same linear systems, updated from
        another base): only the round-off does. Returns the converged sets (m, n_s)."""
        s0, c0, G_U, G_ST = frame if frame is not None else (self.s_eff0, self.c_eff0, self.G_U, self.G_ST)
        A_bad, status, _ = contact_columns_nb(
            R,
            np.ascontiguousarray(bad, dtype=np.int64),
            np.asarray(pert.k, dtype=np.float64),
            np.asarray(pert.gap, dtype=np.float64),
            np.asarray(pert.kv, dtype=np.float64),
            np.asarray(pert.kr, dtype=np.float64),
            self.nl,
            s0,
            c0,
            G_U,
            G_ST,
            60,
            CONTACT_CHUNKS,
        )
        if status == 2:
            raise SolverError("contact set made the static system singular (a bearer lost all support)")
        if status != 0:
            raise SolverError("quasi-static contact iteration did not settle in 60 iterations")
        return A_bad

    def _add_local_field(
        self, totT: FloatArray, train: AxleTrain, X: FloatArray, field: LocalField, line: str
    ) -> tuple[FloatArray, IntArray]:
        """(``totT`` plus the load increment of a bound local field, the positions it changes).
        ``totT`` is not modified. The field has ``x_support`` (lo, hi) m where its factor may
        differ from 1, ``side`` its rail and ``axle_factor``; applied as :meth:`_loaded` does
        (same taper, interpolation, wheel loads), summed over the axles while their wheel is
        inside the support."""
        out = np.array(totT)
        none = np.zeros(0, dtype=np.int64)
        name = f"{line}_{field.side}"
        if name not in self.model.rails:
            return out, none
        lo, hi = field.x_support
        axle = field.axle_factor
        side = str(field.side)
        gx0, gn, _ = self._grid_of(name)
        rm = self.model.rails[name]
        cols = np.arange(X.size)
        rr: list[IntArray] = []
        cc: list[IntArray] = []
        vv: list[FloatArray] = []
        for ia, (off, P) in enumerate(zip(np.asarray(train.offsets), train.axle_loads, strict=True)):
            xw_all = X - off
            q = (xw_all - gx0) / self.dx
            i0 = np.floor(q).astype(np.int64)
            ok = (i0 >= 0) & (i0 < gn - 1) & (xw_all >= lo) & (xw_all <= hi)
            if not np.any(ok):
                continue
            xw = xw_all[ok]
            fr = (q - i0)[ok]
            e = np.clip(np.minimum(xw - rm.x_min, rm.x_max - xw) / END_TAPER, 0.0, 1.0)
            fac = (0.5 - 0.5 * np.cos(np.pi * e)) * (
                np.asarray(axle(xw, side, 0.5 * P, train.wheelset(ia)), dtype=np.float64) - 1.0
            )
            rr += [i0[ok], i0[ok] + 1]
            cc += [cols[ok], cols[ok]]
            vv += [0.5 * P * fac * (1.0 - fr), 0.5 * P * fac * fr]
        if not rr:
            return out, none
        c_all = _gather_rows(out, rr, cc, vv, self._inflT[name])
        return out, np.unique(c_all).astype(np.int64)

    def _solve_D_T(
        self, baseT: FloatArray, D: IntArray, s: FloatArray, c: FloatArray
    ) -> FloatArray:
        """:meth:`_solve_D` for position-major responses ``baseT`` (m, n_u + n_sen): the
        responses of every position under the one Woodbury set D (a new array)."""
        if D.size == 0:
            return np.array(baseT)
        yT = baseT + (self.G_all[:, D] @ c)[None, :]
        nz = s != 0.0
        Dk, sk = D[nz], s[nz]
        if Dk.size == 0:
            return np.asarray(yT)
        Z = self._woodbury_solve(Dk, sk, yT[:, Dk].T)  # (nk, m)
        return _minus_product(yT, np.asarray(Z.T, dtype=np.float64), self.G_all[:, Dk].T)

    # -- one train -----------------------------------------------------------------------------
    def sweep(
        self,
        train: AxleTrain,
        pert: Perturbation | None = None,
        keep_lift: bool = False,
        load_field: Callable[[FloatArray], FloatArray] | None = None,
        line: str | None = None,
    ) -> Sweep:
        """All positions of ``train`` over ``line`` (None: the surrogate's line); exact
        contact at every position. Every line's train runs towards +x (X = front-axle
        chainage along the Down line; the quasi-static response does not depend on the
        direction of travel, only the time order of the axles would).

        ``load_field(x) -> factor`` multiplies the wheel load at rail position x (m): a local
        dynamic increment such as a weld dip's, in quasi-static form (None: 1 everywhere)."""
        pert_arg = pert
        pert = pert or self.unperturbed()
        line = line or self.line
        rails = self.rail_names if line == self.line else self.running_rails(line)
        # gravity state of the (perturbed) model
        ug, sg, Ag = self._active_set(self.base_g, pert, self._contact(self.base_g[: self.n_s], pert))
        grids = [self._grid_of(n) for n in rails]
        x0 = min(v[0] for v in grids)
        x_end = max(v[0] + self.dx * (v[1] - 1) for v in grids)
        offs = np.asarray(train.offsets)
        n_pos = int(round((x_end - x0) / self.dx)) + int(np.ceil(offs.max() / self.dx)) + 1
        X = np.asarray(x0 + self.dx * np.arange(n_pos), dtype=np.float64)
        key: tuple[object, ...] | None = None
        # a local field that says where it acts (a weld dip's, bound to a speed): the cached
        # field-free responses plus its increment there (the K_g responses are linear in the loads)
        local = getattr(load_field, "x_support", None) is not None
        if load_field is None or local:
            key = (train.offsets, train.axle_loads) + (() if line == self.line else (line,))
        cached = self._tot.get(key) if key is not None else None
        if cached is not None:
            totT = cached[1]
        else:
            totT = self._loaded(train, X, None if local else load_field, line)
            if key is not None:
                if len(self._tot) >= 4:
                    self._tot.pop(next(iter(self._tot)))
                self._tot[key] = (X, totT)
        rows_local: IntArray | None = None
        if local:
            totT, rows_local = self._add_local_field(totT, train, X, load_field, line)  # type: ignore[arg-type]
        # all positions with the gravity contact set Ag (one block Woodbury), then fix-ups
        Dg, s_g, c_g = self._update(Ag, pert)
        free = self._free
        stale = free is None or free[0] is not pert_arg or free[1] != key or free[2].shape[0] != X.size
        if local and stale:
            # the field-free solution of this perturbation first (kept in self._free)
            self.sweep(train, pert_arg, False, None, line)
            free = self._free
        if local and free is not None and rows_local is not None:
            # a local field: only the positions with a wheel inside its support differ from the
            # field-free solution; they are solved exactly (same Woodbury and contact fix-up)
            RT = np.array(free[2])
            RT[rows_local] = self._solve_D_T(totT[rows_local], Dg, s_g, c_g)
            br = rows_local[changed_rows_nb(RT[rows_local], self.nl, pert.gap, Ag)]
            A_r = np.zeros((0, self.n_s), dtype=bool)
            if br.size:
                A_r = self._fix_up(RT, br, pert, self._gravity_frame(pert_arg, pert, Ag, Dg, s_g))
            keep = ~np.isin(free[3], rows_local)
            bad = np.concatenate([free[3][keep], br]).astype(np.int64)
            A_bad = np.concatenate([free[4][keep], A_r], axis=0)
            order_b = np.argsort(bad, kind="stable")
            bad, A_bad = bad[order_b], A_bad[order_b]
        else:
            RT = self._solve_D_T(totT, Dg, s_g, c_g)  # (n_X, n_u + n_sen), a new array
            bad = changed_rows_nb(RT, self.nl, pert.gap, Ag)
            A_bad = np.zeros((0, self.n_s), dtype=bool)
            if bad.size:
                A_bad = self._fix_up(RT, bad, pert, self._gravity_frame(pert_arg, pert, Ag, Dg, s_g))
            if load_field is None:
                self._free = (pert_arg, key, RT, bad, A_bad)
        slot = {int(c): q for q, c in enumerate(bad)}
        d = RT[:, : self.n_s]
        w = np.ascontiguousarray((RT[:, self.n_u :] - sg[None, :]).T)  # (n_sensor, n_X)
        pk = np.argmax(w, axis=1)
        Dsets: dict[int, tuple[IntArray, FloatArray]] = {}
        pk_cols = [c for c in sorted(set(int(v) for v in pk)) if c in slot]
        if pk_cols:
            # the Woodbury sets of every peak position at once (as _update, vectorised)
            Aq = A_bad[[slot[c] for c in pk_cols]]
            ds_s = np.where(Aq, pert.k[None, :], 0.0) - self.s_eff0[None, : self.n_s]
            dc_s = np.where(Aq & self.nl[None, :], (pert.k * pert.gap)[None, :], 0.0)
            dc_s -= self.c_eff0[None, : self.n_s]
            ds_j = np.concatenate([pert.kv, pert.kr]) - self.s_eff0[self.n_s :]
            dc_j = -self.c_eff0[self.n_s :]
            nz_j = np.nonzero((ds_j != 0.0) | (dc_j != 0.0))[0]
            D_j, s_j = (self.n_s + nz_j).astype(np.int64), ds_j[nz_j]
            on_s = (ds_s != 0.0) | (dc_s != 0.0)
            for q, c in enumerate(pk_cols):
                nz = np.nonzero(on_s[q])[0]
                Dsets[c] = (np.concatenate([nz.astype(np.int64), D_j]), np.concatenate([ds_s[q, nz], s_j]))
        raw = w[np.arange(self.n_sen), pk]
        dpk = d[pk]  # (n_sensor, n_s)
        gap = np.ascontiguousarray(pert.gap, dtype=np.float64)
        dpk_t = np.ascontiguousarray(dpk.T)
        phi = support_stretch_columns(dpk_t, gap, self.nl).T
        dg = ug[: self.n_s]
        phi_g = support_stretch_array(np.ascontiguousarray(dg), gap, self.nl)  # Ag = contact of dg
        default = (Dg, s_g)
        Dp = [Dsets.get(int(c), default) for c in pk]
        lift = np.min(d, axis=0) - dg if keep_lift else np.zeros(0)
        return Sweep(
            train,
            np.asarray(X, dtype=np.float64),
            w,
            raw,
            pk.astype(np.int64),
            len(bad),
            phi,
            Dp,
            phi_g,
            default,
            lift,
            line,
        )

    # -- sensitivities ---------------------------------------------------------------------------
    def _SKinvB(self, j: int, D: IntArray, s: FloatArray) -> FloatArray:
        """Row j of S K_A⁻¹ Bᵀ (over springs) for the Woodbury set (D, s)."""
        g = self.G_S[j, : self.n_s]
        nz = s != 0.0
        Dk, sk = D[nz], s[nz]
        if Dk.size == 0:
            return g
        return np.asarray(g - self.G_S[j, Dk] @ self._woodbury_solve(Dk, sk, self.G_U[Dk, : self.n_s]))

    def _rows_SKinvB(self, js: IntArray, D: IntArray, s: FloatArray) -> FloatArray:
        """Rows ``js`` of S K_A⁻¹ Bᵀ (over springs) for the Woodbury set (D, s), together:
        ``G_S[js, :n_s] − Zᵀ G_U[Dk, :n_s]`` with ``M Z = G_S[js, Dk]ᵀ`` (M symmetric), i.e.
        one small solve with one right-hand side per sensor, not per spring."""
        g = self.G_S[js, : self.n_s]
        nz = s != 0.0
        Dk, sk = D[nz], s[nz]
        if Dk.size == 0:
            return np.array(g)
        Z = self._woodbury_solve(Dk, sk, self.G_S[np.ix_(js, Dk)].T)  # (nk, n_js)
        return np.asarray(g - Z.T @ self.G_U[Dk, : self.n_s])

    def dpeak_dk(self, sw: Sweep) -> FloatArray:
        """∂(raw peak deflection of each sensor)/∂(k of each spring) (m per N/m), exact.

        Envelope theorem: the derivative of a maximum over positions is the derivative at the
        maximising position; the gravity state's own change is subtracted. Sensors whose peaks
        share one Woodbury set share one small dense solve (with the sensors as right-hand
        sides)."""
        J = np.empty((self.n_sen, self.n_s))
        Dg, sg = sw.D_g
        allj = np.arange(self.n_sen, dtype=np.int64)
        if np.any(sg != 0.0):
            Gg = self._rows_SKinvB(allj, Dg, sg)
        else:
            Gg = self.G_S[:, : self.n_s]
        groups: dict[bytes, list[int]] = {}
        sets: dict[bytes, tuple[IntArray, FloatArray]] = {}
        for j in range(self.n_sen):
            D, s = sw.D_peak[j]
            nz = s != 0.0
            key = D[nz].tobytes() + s[nz].tobytes()
            groups.setdefault(key, []).append(j)
            sets.setdefault(key, (D, s))
        for key, js in groups.items():
            ja = np.asarray(js, dtype=np.int64)
            gp = self._rows_SKinvB(ja, *sets[key])
            J[ja] = -gp * sw.phi_peak[ja] + Gg[ja] * sw.phi_g[None, :]
        return J


# --------------------------------------------------------------------------------------------
# the like-with-like chain
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ChainParams:
    """The site processing chain applied to model histories (DESIGN §4, thesis §5.2.1)."""

    fs: float = 400.0  # Hz, logger output data rate
    f_lo: float = 2.0  # Hz, high-pass corner
    f_hi: float = 40.0  # Hz, low-pass corner
    order: int = 4  # Butterworth order of each filter
    pad_s: float = 3.0  # s of rest added before and after the passage
    active_frac: float = 0.01  # share of the raw peak that marks the passage active
    datum_search_fraction: float = 0.6


def resample_history(
    w: FloatArray, X: FloatArray, speed: float, fs: float, pad_s: float
) -> tuple[FloatArray, FloatArray]:
    """Histories ``w`` (n, n_X) on positions X → times at ``fs`` with ``pad_s`` of rest each side."""
    t_end = (X[-1] - X[0]) / speed
    t = np.arange(-pad_s, t_end + pad_s, 1.0 / fs)
    xq = X[0] + speed * t
    n = X.size
    if n < 2:
        return t, np.zeros((w.shape[0], t.size))
    # X is a uniform grid: one set of linear-interpolation weights for every row (np.interp
    # row by row gives the same values), zero outside [X0, X_end]
    q = (xq - X[0]) / (X[1] - X[0])
    inside = (q >= 0.0) & (q <= n - 1)
    i0 = np.clip(np.floor(q).astype(np.int64), 0, n - 2)
    fr = np.where(inside, q - i0, 0.0)
    out = w[:, i0] * (1.0 - fr) + w[:, i0 + 1] * fr
    out[:, ~inside] = 0.0
    return t, np.asarray(out, dtype=np.float64)


def chain_peak(w_t: FloatArray, p: ChainParams) -> FloatArray:
    """Processed peak deflection (m, + down) of displacement histories ``w_t`` (n, n_t) at ``p.fs``.

    Same steps as the measured path: zero-phase band-pass, datum from the cumulative
    distribution over the active part, largest downward movement from the datum.
    """
    wf = bandpass_zero_phase(w_t, p.fs, p.f_lo, p.f_hi, p.order, axis=1)
    return np.asarray(
        chain_peaks_nb(
            np.ascontiguousarray(w_t), np.ascontiguousarray(wf), p.active_frac, p.datum_search_fraction, 0.05
        )
    )


def _time_weights(
    X: FloatArray, speed: float, fs: float, pad_s: float
) -> tuple[IntArray, FloatArray, BoolArray]:
    """The linear-interpolation weights of :func:`resample_history` (one set for every row):
    (left grid index i0, fraction fr, inside [X0, X_end]) per time sample."""
    t_end = (X[-1] - X[0]) / speed
    t = np.arange(-pad_s, t_end + pad_s, 1.0 / fs)
    xq = X[0] + speed * t
    n = X.size
    q = (xq - X[0]) / (X[1] - X[0])
    inside = (q >= 0.0) & (q <= n - 1)
    i0 = np.clip(np.floor(q).astype(np.int64), 0, n - 2)
    fr = np.where(inside, q - i0, 0.0)
    return np.ascontiguousarray(i0), np.ascontiguousarray(fr), np.ascontiguousarray(inside)


@lru_cache(maxsize=16)
def _sosfiltfilt_cached(
    fs: float, f_lo: float, f_hi: float, order: int
) -> tuple[FloatArray, FloatArray, int]:
    sos = np.ascontiguousarray(bandpass_sos(fs, f_lo, f_hi, order), dtype=np.float64)
    ntaps = 2 * sos.shape[0] + 1 - min(int(np.sum(sos[:, 2] == 0)), int(np.sum(sos[:, 5] == 0)))
    zi = np.ascontiguousarray(sosfilt_zi(sos), dtype=np.float64)
    sos.setflags(write=False)
    zi.setflags(write=False)
    return sos, zi, 3 * ntaps


def _sosfiltfilt_setup(p: ChainParams) -> tuple[FloatArray, FloatArray, int]:
    """(sos, steady-state zi, odd-padding length) exactly as scipy's ``sosfiltfilt`` builds them
    for :func:`~crossover_twin.core.processing.filters.bandpass_zero_phase` (cached per band:
    scipy's ``sosfilt_zi`` cost 2 s CPU over a full-site loop)."""
    return _sosfiltfilt_cached(float(p.fs), float(p.f_lo), float(p.f_hi), int(p.order))


def processed_peaks_reference(sw: Sweep, speed: float, p: ChainParams | None = None) -> FloatArray:
    """:func:`processed_peaks` step by step (resample, scipy band-pass, peak rule): the
    reference the fused kernel is tested against."""
    p = p or ChainParams()
    _, wt = resample_history(sw.w, sw.X, speed, p.fs, p.pad_s)
    return chain_peak(wt, p)


def processed_peaks(sw: Sweep, speed: float, p: ChainParams | None = None) -> FloatArray:
    """Processed peak per sensor of one passage at ``speed`` (m/s): resampling to the logger
    rate, zero-phase band-pass and the datum/peak rule in one parallel kernel
    (:func:`~crossover_twin.core.calibration._kernels.chain_rows_nb`; same values as
    :func:`processed_peaks_reference` to rounding)."""
    p = p or ChainParams()
    if sw.X.size < 2 or sw.w.shape[0] == 0:
        return processed_peaks_reference(sw, speed, p)
    i0, fr, inside = _time_weights(sw.X, speed, p.fs, p.pad_s)
    sos, zi, edge = _sosfiltfilt_setup(p)
    if i0.size <= edge:
        return processed_peaks_reference(sw, speed, p)
    return np.asarray(
        chain_rows_nb(
            np.ascontiguousarray(sw.w, dtype=np.float64),
            i0,
            fr,
            inside,
            sos,
            zi,
            edge,
            p.active_frac,
            p.datum_search_fraction,
            0.05,
        )
    )


def processed_peaks_multi(sw: Sweep, speeds: Sequence[float], p: ChainParams | None = None) -> FloatArray:
    """(n_sensor, n_speed) :func:`processed_peaks` of one sweep at several passage speeds, in
    one parallel kernel call (:func:`~crossover_twin.core.calibration._kernels.chain_rows_multi_nb`;
    the same values column by column)."""
    p = p or ChainParams()
    sp_ = [float(v) for v in speeds]
    if not sp_:
        return np.zeros((sw.w.shape[0], 0))
    sos, zi, edge = _sosfiltfilt_setup(p)
    if sw.X.size < 2 or sw.w.shape[0] == 0:
        return np.stack([processed_peaks_reference(sw, v, p) for v in sp_], axis=1)
    parts = [_time_weights(sw.X, v, p.fs, p.pad_s) for v in sp_]
    if min(a[0].size for a in parts) <= edge:
        return np.stack([processed_peaks(sw, v, p) for v in sp_], axis=1)
    tstart = np.zeros(len(parts) + 1, dtype=np.int64)
    tstart[1:] = np.cumsum([a[0].size for a in parts])
    return np.asarray(
        chain_rows_multi_nb(
            np.ascontiguousarray(sw.w, dtype=np.float64),
            np.concatenate([a[0] for a in parts]),
            np.concatenate([a[1] for a in parts]),
            np.concatenate([a[2] for a in parts]),
            tstart,
            sos,
            zi,
            edge,
            p.active_frac,
            p.datum_search_fraction,
            0.05,
        )
    )


def processed_heavy_light(
    sw: Sweep, speed: float, x_sensor: FloatArray, n_heavy: int = 4, p: ChainParams | None = None
) -> FloatArray:
    """Heavy/light axle ratio per sensor from the PROCESSED model trace (like with like): mean
    of the band-passed deflection from the datum at the passing times of the first ``n_heavy``
    axles over that of the others."""
    p = p or ChainParams()
    offs = np.asarray(sw.train.offsets)
    if offs.size <= n_heavy:
        return np.full(x_sensor.size, np.nan)
    t, wt = resample_history(sw.w, sw.X, speed, p.fs, p.pad_s)
    wf = bandpass_zero_phase(wt, p.fs, p.f_lo, p.f_hi, p.order, axis=1)
    out = np.empty(x_sensor.size)
    for j in range(x_sensor.size):
        raw = wt[j]
        thr = p.active_frac * max(float(np.max(np.abs(raw))), 1e-12)
        on = np.nonzero(np.abs(raw) > thr)[0]
        if on.size == 0:
            out[j] = np.nan
            continue
        datum = datum_from_cdf(wf[j, on[0] : on[-1] + 1], p.datum_search_fraction)
        ta = (x_sensor[j] + offs - sw.X[0]) / speed
        k = np.clip(np.rint((ta - t[0]) * p.fs).astype(np.int64), 0, t.size - 1)
        # the axle peak: the largest value within ±0.2 m of travel around the passing time
        h = max(1, int(0.2 / speed * p.fs))
        vals = np.array([np.max(wf[j, max(0, kk - h) : kk + h + 1]) for kk in k]) - datum
        out[j] = float(np.mean(vals[:n_heavy]) / np.mean(vals[n_heavy:]))
    return out
