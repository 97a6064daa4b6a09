"""The assembled track: :class:`TrackModel` and the contract the solvers rely on.

A ``TrackModel`` is built from a :class:`~crossover_twin.core.layout.SiteLayout` by
:func:`crossover_twin.core.track.assembly.build_track` and edited (cheaply, without re-meshing)
by :meth:`TrackModel.with_degradation`. Everything is SI; ``u`` (n_dof,) is the displacement
vector measured from the UNLOADED geometry, vertical positive DOWNWARDS.

Contract (the time integrator and the calibrator code against this; add, never rename)
-------------------------------------------------------------------------------------------
``n_dof``            int.
``M, K, C``          ``scipy.sparse.csr_matrix`` (n×n) of the LINEAR STRUCTURE ONLY: rails,
                     rail pads, bearer beams/bodies and the Down–Up connections. Trackbed
                     supports are NOT in K or C.
``supports``         :class:`Supports` over n_s trackbed springs: ``B`` (csr n_s×n, support
                     compression ``d = B @ u``, positive = downwards into the ballast), ``k``
                     (N/m), ``c`` (N·s/m), ``gap`` (m, ≥ 0), ``tensionless`` (bool), labels
                     ``line`` (down|up), ``bearer`` (int), ``side`` (cess|6ft: the side of its
                     line the spring counts to for "ballast force per bearer side"),
                     ``weight`` (share of the spring force that counts to that side; a spring
                     straddling a line's centre appears twice, once per side, weight 0.5
                     each — use :meth:`Supports.side_matrix` to sum per side).
                     Force law (:meth:`Supports.force`): linear springs ``k d + c ḋ``;
                     tensionless / gapped springs ``k·max(0, d − gap) + c ḋ`` while in
                     contact (``d > gap``), else 0 (thesis eq. 5.1 / 5.3, written in absolute
                     displacement; the preload is the gravity solution of the static solver,
                     so there is no separate Δs input).
``connections``      :class:`Connections` per Down–Up joint: ``bearer``, ``Bv`` (csr n_j×n:
                     relative vertical displacement Down − Up at the collar), ``Br`` (csr
                     n_j×n: relative roll), ``kv`` (N/m), ``kr`` (N·m/rad). Their stiffness IS
                     in ``K`` (``K`` changes when the connection state changes).
``rails``            ``dict[name, RailMesh]``. Names: ``down_cess``, ``down_6ft`` (the Down
                     through rails, continuous over the whole site; switch blade and crossing
                     are folded into ``down_6ft`` through section factors), ``up_cess``,
                     ``up_6ft`` where the Up line is modelled, diverging rails ``div_*``.
                     ``RailMesh.interp(x) -> (dofs int[4], N float[4])`` gives the consistent
                     Timoshenko interpolation: point load P at x ⇒ nodal load ``Nᵀ P`` on
                     ``dofs``; rail deflection at x = ``N · u[dofs]`` (+ the optional exact
                     element term ``RailMesh.local_compliance(x)·P``: up to 2.8 % of the
                     static track compliance at 2 elements per 0.65 m span, 1.3 % at 4; add it in
                     series with the Hertz spring for a ripple-free contact). Arrays ``x``, ``w_dof``,
                     ``t_dof``, ``L``, ``phi`` are numba-ready; :func:`rail_interp_nb` is
                     the kernel.
``f_gravity``        (n,) N, positive down: self-weight of rails and bearers.
``seat``             csr (n_seat×n): bearer displacement under each running-rail seat (Down
                     and Up through rails); labels in ``seat_info`` (``line``, ``bearer``,
                     ``side``, ``rail``, ``x``, ``y``). Histories are ``seat @ u``.
``rail_seat``        csr (n_seat×n): the rail displacement above the same seats.
``with_degradation(state) -> TrackModel``
                     new k/c/gap arrays for the supports and K + ΔK for connection changes;
                     no re-mesh, no re-assembly of the rest (milliseconds).

Sign conventions: bearer roll ``r`` (rad) is the lateral slope dw/dy (w down, y towards the
6ft of the Down line), so the displacement of a rigid bearer at lateral offset y is
``w_c + r (y − y_c)``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp
from numba import njit
from numpy.typing import ArrayLike, NDArray

from crossover_twin.core.laws import support_in_contact_array, support_stretch_array
from crossover_twin.core.track.beam import clamped_compliance_nb, shape_w_nb
from crossover_twin.errors import config_error

if TYPE_CHECKING:  # pragma: no cover
    from crossover_twin.core.degradation import DegradationState
    from crossover_twin.core.layout import SiteLayout

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

DOWN_RUNNING_RAILS: tuple[str, str] = ("down_cess", "down_6ft")
"""The rails a Down train runs on (:attr:`TrackModel.running_rails`)."""


@njit(cache=True)
def rail_element_at_nb(x: float, xn: FloatArray) -> int:
    """Index of the element of node coordinates ``xn`` (sorted) containing ``x`` (clamped)."""
    n = xn.shape[0]
    if x <= xn[0]:
        return 0
    if x >= xn[n - 1]:
        return n - 2
    lo = 0
    hi = n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xn[mid] <= x:
            lo = mid
        else:
            hi = mid
    return lo


@njit(cache=True)
def rail_interp_nb(x: float, xn: FloatArray, w_dof: IntArray, t_dof: IntArray,
                   L: FloatArray, phi: FloatArray, dofs: IntArray, N: FloatArray) -> int:
    """Fill ``dofs`` (4,) and ``N`` (4,) for a point at ``x`` on a rail; return the element.

    Outside the rail ``x`` is clamped to its end (the load sits on the end node).
    """
    e = rail_element_at_nb(x, xn)
    xi = (x - xn[e]) / L[e]
    if xi < 0.0:
        xi = 0.0
    elif xi > 1.0:
        xi = 1.0
    shape_w_nb(xi, L[e], phi[e], N)
    dofs[0] = w_dof[e]
    dofs[1] = t_dof[e]
    dofs[2] = w_dof[e + 1]
    dofs[3] = t_dof[e + 1]
    return e


@dataclass(frozen=True)
class RailMesh:
    """One rail beam: nodes, DOF indices and element properties.

    ``x`` (m) sorted node coordinates along the Down line (x of the Down line for every rail;
    the 1 in 13 diverging rails are projected, an error below 0.3 % in length).
    ``w_dof``/``t_dof`` (n_nodes,) DOF indices of w (m, down) and θ (rad) of each node.
    ``L`` (m), ``phi`` (-), ``EI`` (N·m²), ``kGA`` (N), ``rhoA`` (kg/m), ``rhoI`` (kg·m,
    rotary inertia per length) per element.
    ``line`` down|up; ``side`` cess|6ft (for diverging rails the side of the Down line they
    start on); ``y`` (m) lateral offset of each node (from the Down centreline, + towards 6ft).
    """

    name: str
    line: str
    side: str
    x: FloatArray
    y: FloatArray
    w_dof: IntArray
    t_dof: IntArray
    L: FloatArray
    phi: FloatArray
    EI: FloatArray
    kGA: FloatArray
    rhoA: FloatArray
    rhoI: FloatArray

    @property
    def x_min(self) -> float:
        return float(self.x[0])

    @property
    def x_max(self) -> float:
        return float(self.x[-1])

    def element_at(self, x: float) -> tuple[int, float]:
        """(element index, ξ ∈ [0, 1]) of the point ``x`` (clamped to the rail)."""
        e = int(rail_element_at_nb(float(x), self.x))
        xi = min(max((float(x) - float(self.x[e])) / float(self.L[e]), 0.0), 1.0)
        return e, xi

    def interp(self, x: float) -> tuple[IntArray, FloatArray]:
        """DOFs (4,) and consistent interpolation weights N (4,) at ``x``."""
        dofs = np.empty(4, dtype=np.int64)
        N = np.empty(4)
        rail_interp_nb(float(x), self.x, self.w_dof, self.t_dof, self.L, self.phi, dofs, N)
        return dofs, N

    def interp_many(self, xs: ArrayLike) -> tuple[IntArray, FloatArray]:
        """Vectorised :meth:`interp`: (len(xs), 4) DOFs and weights."""
        xa = np.asarray(xs, dtype=np.float64)
        dofs = np.empty((xa.size, 4), dtype=np.int64)
        N = np.empty((xa.size, 4))
        for i, xv in enumerate(xa.ravel()):
            rail_interp_nb(float(xv), self.x, self.w_dof, self.t_dof, self.L, self.phi, dofs[i], N[i])
        return dofs, N

    def local_compliance(self, x: float) -> float:
        """Exact in-element term (m/N): deflection at x of its element clamped at both ends
        under a unit load at x. Add ``P·local_compliance(x)`` to ``N·u`` for the exact static
        rail deflection under the load (zero over the nodes)."""
        e, xi = self.element_at(x)
        return float(clamped_compliance_nb(xi, float(self.L[e]), float(self.EI[e]), float(self.kGA[e])))

    def load_matrix(self, x: float, n_dof: int) -> sp.csr_matrix:
        """(1×n) row ``N`` at ``x``: deflection = row @ u; nodal load = row.T * P."""
        dofs, N = self.interp(x)
        return sp.csr_matrix((N, (np.zeros(4, dtype=np.int64), dofs)), shape=(1, n_dof))


@dataclass(frozen=True)
class Supports:
    """Trackbed springs (see the module docstring for the force law)."""

    B: sp.csr_matrix
    k: FloatArray
    c: FloatArray
    gap: FloatArray
    tensionless: BoolArray
    line: NDArray[np.str_]
    bearer: IntArray
    side: NDArray[np.str_]
    weight: FloatArray
    y: FloatArray = field(default_factory=lambda: np.zeros(0))

    @property
    def n(self) -> int:
        return int(self.k.shape[0])

    @property
    def nonlinear(self) -> BoolArray:
        """Springs whose force is not linear in d (tensionless or with a gap)."""
        return np.asarray(self.tensionless | (self.gap > 0.0), dtype=np.bool_)

    def in_contact(self, d: FloatArray) -> BoolArray:
        """Which springs carry force at compression ``d`` (m)."""
        d = np.ascontiguousarray(d, dtype=np.float64)
        return support_in_contact_array(d, np.ascontiguousarray(self.gap, dtype=np.float64), self.nonlinear)

    def force(self, d: FloatArray, v: FloatArray | None = None) -> FloatArray:
        """Support force (N, positive = pushing the bearer UP, i.e. resisting d > 0)."""
        d = np.ascontiguousarray(d, dtype=np.float64)
        act = self.in_contact(d)
        gap = np.ascontiguousarray(self.gap, dtype=np.float64)
        f = self.k * support_stretch_array(d, gap, self.nonlinear)
        if v is not None:
            f = f + self.c * v
        return np.asarray(np.where(act, f, 0.0), dtype=np.float64)

    def side_matrix(self) -> tuple[sp.csr_matrix, list[tuple[str, int, str]]]:
        """(S, labels): ``S @ force`` sums spring forces per (line, bearer, side) with weights."""
        labels = zip(self.line, self.bearer, self.side, strict=True)
        keys = sorted({(str(a), int(b), str(c)) for a, b, c in labels})
        idx = {kk: i for i, kk in enumerate(keys)}
        rows = np.array([idx[(str(a), int(b), str(c))] for a, b, c in
                         zip(self.line, self.bearer, self.side, strict=True)], dtype=np.int64)
        S = sp.csr_matrix((self.weight, (rows, np.arange(self.n))), shape=(len(keys), self.n))
        return S, keys

    def stiffness_matrix(self, active: BoolArray | None = None) -> sp.csr_matrix:
        """Bᵀ diag(k·active) B (N/m), the tangent stiffness of the supports."""
        kk = self.k if active is None else np.where(active, self.k, 0.0)
        return sp.csr_matrix(self.B.T @ sp.diags(kk) @ self.B)

    def damping_matrix(self, active: BoolArray | None = None) -> sp.csr_matrix:
        cc = self.c if active is None else np.where(active, self.c, 0.0)
        return sp.csr_matrix(self.B.T @ sp.diags(cc) @ self.B)


@dataclass(frozen=True)
class Connections:
    """Down–Up joints: one row per joint. Stiffness is included in ``TrackModel.K``."""

    bearer: IntArray
    Bv: sp.csr_matrix
    Br: sp.csr_matrix
    kv: FloatArray
    kr: FloatArray
    y: FloatArray

    @property
    def n(self) -> int:
        return int(self.bearer.shape[0])

    def stiffness_matrix(self, kv: FloatArray | None = None, kr: FloatArray | None = None) -> sp.csr_matrix:
        kv = self.kv if kv is None else kv
        kr = self.kr if kr is None else kr
        return sp.csr_matrix(self.Bv.T @ sp.diags(kv) @ self.Bv + self.Br.T @ sp.diags(kr) @ self.Br)

    def forces(self, u: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(vertical force N, roll torque N·m) transmitted by each joint at state ``u``."""
        return self.kv * (self.Bv @ u), self.kr * (self.Br @ u)


@dataclass(frozen=True)
class SeatInfo:
    """Labels of the rows of ``TrackModel.seat``: one row per running-rail seat."""

    line: NDArray[np.str_]
    bearer: IntArray
    side: NDArray[np.str_]
    rail: NDArray[np.str_]
    x: FloatArray
    y: FloatArray

    def index(self, line: str, bearer: int, side: str) -> int:
        """Row of (line, bearer, side); raises KeyError if absent."""
        hit = np.nonzero((self.line == line) & (self.bearer == bearer) & (self.side == side))[0]
        if hit.size == 0:
            raise KeyError(f"no seat {line}/{bearer}/{side}")
        return int(hit[0])


@dataclass(frozen=True)
class ReadPoints:
    """Where a solver reads bearer displacement histories: ``rows`` (csr n_points×n_dof, the
    displacement of each point is ``rows @ u``) and ``x`` (n_points,) the chainage of each
    point's bearer centreline along the Down line [m] (where the axles pass it)."""

    rows: sp.csr_matrix
    x: FloatArray

    @property
    def n(self) -> int:
        return int(self.rows.shape[0])


@dataclass(frozen=True)
class SupportBasis:
    """What :meth:`TrackModel.with_degradation` needs to rebuild spring k/c/gap.

    Per spring: ``frac`` (-) share of its (line, bearer, side) stiffness; ``usp`` the layout
    USP type; ``k_side`` (N/m) layout trackbed stiffness of the side without USP; ``flexible``
    whether the spring belongs to a semi-flexible bearer; ``part`` the bearer part (one Down or
    Up part of a bearer) it supports; ``order`` its position along that part; ``rail_y`` (m)
    the lateral position of the running rail of its side (the centre of the Fig. 5.21 void
    spreading); ``tensionless`` the as-designed lift-off flag.
    """

    frac: FloatArray
    usp: NDArray[np.str_]
    k_side: FloatArray
    flexible: BoolArray
    part: IntArray
    order: IntArray
    rail_y: FloatArray
    tensionless: BoolArray


@dataclass(frozen=True)
class TrackModel:
    """Assembled discretely supported track (see the module docstring for the contract)."""

    n_dof: int
    M: sp.csr_matrix
    K: sp.csr_matrix
    C: sp.csr_matrix
    supports: Supports
    connections: Connections
    rails: dict[str, RailMesh]
    f_gravity: FloatArray
    seat: sp.csr_matrix
    rail_seat: sp.csr_matrix
    seat_info: SeatInfo
    layout: SiteLayout
    dof_label: NDArray[np.str_]
    K_no_conn: sp.csr_matrix
    basis: SupportBasis
    params: dict[str, Any] = field(default_factory=dict)
    degradation: DegradationState | None = None

    @property
    def running_rails(self) -> tuple[str, str]:
        """The two rails a Down train runs on: ("down_cess", "down_6ft")."""
        return DOWN_RUNNING_RAILS

    def K_with_supports(self, active: BoolArray | None = None) -> sp.csr_matrix:
        """K plus the support stiffness of the springs marked ``active`` (all if None)."""
        return sp.csr_matrix(self.K + self.supports.stiffness_matrix(active))

    def C_with_supports(self, active: BoolArray | None = None) -> sp.csr_matrix:
        return sp.csr_matrix(self.C + self.supports.damping_matrix(active))

    def with_degradation(self, state: DegradationState | None) -> TrackModel:
        """Apply a DegradationState (replaces any previous one; None = as designed)."""
        from crossover_twin.core.track.degrade import apply_degradation

        return apply_degradation(self, state)

    def point_rows(
        self, points: Sequence[tuple[str, int, float]], names: Sequence[str] | None = None
    ) -> sp.csr_matrix:
        """(n_points, n_dof) rows reading the vertical displacement of bearer ``(line, number)``
        at lateral offset ``y`` [m] (the frame of ``seat_info.y``), as a logger glued there sees
        it: ``rows @ u``.

        A rigid bearer reads ``w + r (y − y_c)`` (vertical and roll); a semi-flexible long
        bearer reads the consistent Timoshenko interpolation of its element holding ``y``, so
        its bending between the nodes is taken in (exact there: no load acts between nodes).
        An offset off its bearer is a one-line :class:`~crossover_twin.errors.ConfigError`
        naming ``names[i]`` (e.g. the sensor id).
        """
        dofs_of = self.params.get("bearer_dofs", {})
        phi_of = self.params.get("bearer_phi", {})
        lay = self.layout
        indptr = [0]
        cols: list[int] = []
        vals: list[float] = []
        n_el = np.empty(4)
        for i, (line, number, y) in enumerate(points):
            who = names[i] if names is not None else f"{line} bearer {number}"
            key = (str(line), int(number))
            if key not in dofs_of:
                raise config_error(f"{who}: bearer", f"{line} {number}", "a bearer of the site")
            b = lay.bearer(key[0], key[1])
            y = float(y)
            tol = 1e-6
            if not (np.isfinite(y) and b.y_min - tol <= y <= b.y_max + tol):
                raise config_error(
                    f"{who}: lateral_offset_m", y,
                    f"on {line} bearer {number}: {b.y_min:.3f} to {b.y_max:.3f} m",
                )
            flexible, ys, w, r = dofs_of[key]
            if not flexible:
                cols += [int(w[0]), int(r[0])]
                vals += [1.0, y - float(ys[0])]
            else:
                e = int(np.clip(np.searchsorted(ys, y, side="right") - 1, 0, ys.size - 2))
                L = float(ys[e + 1] - ys[e])
                xi = min(max((y - float(ys[e])) / L, 0.0), 1.0)
                shape_w_nb(xi, L, float(phi_of[key][e]), n_el)
                cols += [int(w[e]), int(r[e]), int(w[e + 1]), int(r[e + 1])]
                vals += [float(v) for v in n_el]
            indptr.append(len(cols))
        out = sp.csr_matrix(
            (np.asarray(vals, dtype=np.float64), np.asarray(cols, dtype=np.int64), np.asarray(indptr)),
            shape=(len(indptr) - 1, self.n_dof),
        )
        out.eliminate_zeros()
        return out

    def sensor_points(self, sensors: Iterable[Any]) -> ReadPoints:
        """:meth:`point_rows` of sensors (``line``, ``bearer``, ``side``, ``lateral_offset_m``,
        ``sensor_id``): each is read where it is glued on its bearer; an offset of None reads
        it under the running-rail seat of its side."""
        ss = list(sensors)
        si = self.seat_info

        def y_of(s: Any) -> float:
            y = getattr(s, "lateral_offset_m", None)
            if y is None:
                try:
                    return float(si.y[si.index(s.line, int(s.bearer), s.side)])
                except KeyError:
                    raise config_error(f"{s.sensor_id}: bearer", f"{s.line} {s.bearer} {s.side}",
                                       "a bearer side with a running-rail seat") from None
            return float(y)

        rows = self.point_rows([(s.line, s.bearer, y_of(s)) for s in ss], [s.sensor_id for s in ss])
        x = np.array([self.layout.bearer(s.line, int(s.bearer)).x for s in ss], dtype=np.float64)
        return ReadPoints(rows, x)

    def seat_points(self, seat_rows: ArrayLike) -> ReadPoints:
        """The rail seats ``seat_rows`` (rows of :attr:`seat`) as :class:`ReadPoints`."""
        idx = np.asarray(seat_rows, dtype=np.int64).reshape(-1)
        return ReadPoints(sp.csr_matrix(self.seat[idx]), np.asarray(self.seat_info.x[idx], dtype=np.float64))

    def with_connections(self, kv: FloatArray, kr: FloatArray) -> TrackModel:
        """Same model with explicit joint stiffnesses (N/m, N·m/rad per joint)."""
        conn = replace(self.connections, kv=np.asarray(kv, float), kr=np.asarray(kr, float))
        K = sp.csr_matrix(self.K_no_conn + conn.stiffness_matrix())
        return replace(self, connections=conn, K=K)
