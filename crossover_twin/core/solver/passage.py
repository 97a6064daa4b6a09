"""Coupled vehicle–track time integration of one train passage.

Model
-----
Track (``TrackModel``: rails, pads, bearers, connections, trackbed springs) + train
(``TrainModel``: rigid bodies and suspensions) coupled by one Hertz spring per wheel
(:mod:`crossover_twin.core.contact`). The contact point moves at the train speed; it loads
its rail through the consistent Timoshenko interpolation ``N`` of the element it is on and
reads the rail deflection through the same ``N`` (thesis eq. 3.9–3.11). The contact
compression is ``δ = g·u_vehicle − N·u_rail − η(x)`` with ``η`` the excitation
(:mod:`crossover_twin.core.excitation`).

The train runs towards +x on the running rails of one line (``line``: ``"down"`` — the Down
cess and 6ft rails, the default — or ``"up"``: the Up cess and 6ft rails over the Up sleepers
and the Up parts of the joined long bearers); the rails of the other line are carried by the
bearers like any other rail.

Procedure
---------
1. Static equilibrium of the track under gravity with the nonlinear supports solved exactly
   (active set); the train stands on the rigid run-in (rigid rails at the level of the rail
   ends) in its own static equilibrium.
2. The train runs onto the site at constant speed. The ends of the two running rails are held
   at their static position — they continue into the rigid run-in and run-out.
3. Time integration: HHT-α (α = 0 is the trapezoidal Newmark rule), fixed step. The effective
   stiffness of the linear structure, with every trackbed spring in the state it has in the
   static solution, is factorised once per window (sparse LU in the along-x ordering).
   Everything nonlinear — the Hertz springs and the few springs that lift off (or close a
   gap) — is a low-rank correction: per step, one solve gives the linear predictor (its
   right-hand side from carried M/C/K images of the state: one M/C product per step), a small
   Newton iteration on the compressions of the active elements uses their exact mutual
   compliance (stored compliance columns), and the same columns apply the converged forces.
   The active set is re-checked after the correction (a spring that changes state joins it
   and the step is repeated).
4. Moving window: only the track within ``margin_m`` of the outermost wheels (plus the shift
   length) is integrated; outside it the track is at its static state. The window moves by
   ``shift_m`` at a time; its state is carried over DOF by DOF. With ``sub_windows`` (the
   ``"fast"`` preset) the window is one index range per group of wheels (per bogie)
   instead of one from the last wheel to the first; the track between the groups beyond the
   margin is at its static state too. With ``window=False`` the whole site is integrated (same
   code, one window) — the tests compare the two.

Outputs (kept, not the full state): contact force and rail deflection under every wheel
(every step), bearer displacement under every rail seat, ballast force per bearer side,
connection force and torque per joint (every ``record_every`` steps), and the peaks of all of
them (every step).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from crossover_twin.core.contact import HertzContact
from crossover_twin.core.excitation import Excitation, SandCGeometry, grid, site_excitation
from crossover_twin.core.laws import hertz_array
from crossover_twin.core.solver import _kernels as kn
from crossover_twin.core.solver import _stages as st
from crossover_twin.core.track.model import ReadPoints, TrackModel
from crossover_twin.core.vehicle.model import TrainModel, static_on_rigid_rails
from crossover_twin.errors import SolverError, config_error

if TYPE_CHECKING:  # pragma: no cover
    from crossover_twin.core.degradation import WeldDip
    from crossover_twin.core.layout import SiteLayout

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


N_COLUMN_SLOTS = 256
"""Compliance columns of non-rail DOFs (lifted springs) cached per window [-]; when they run
out they are all freed and the step's columns are solved again (tests shrink it)."""


@dataclass(frozen=True)
class PassageOptions:
    """Numerical options of :func:`simulate_passage` (defaults from the convergence study,
    docs/decisions.md "Vehicle and passage solver")."""

    dt_s: float = 1.0e-4
    """Time step [s]; e.g. 1e-4 s (≤ 0.1 ms required at 50 m/s)."""
    alpha: float = -0.05
    """HHT-α parameter, −1/3 ≤ α ≤ 0 [-]; 0 = trapezoidal rule; −0.05 damps only the
    spurious highest element modes."""
    window: bool = True
    """Integrate only a moving window of track around the train."""
    margin_m: float = 5.0
    """Track kept beyond the first and last wheel [m]; e.g. 5 m (≥ 4.5 m: the compliance
    columns are truncated at 1e-13 within that reach)."""
    shift_m: float = 3.0
    """Distance the train runs before the window moves [m]; e.g. 3 m."""
    record_every: int = 5
    """Record track histories every this many steps (5 × 0.1 ms = 2 kHz)."""
    x_start_m: float | None = None
    """Position of the front of the train at t = 0 [m]; default: the first wheel 0.5 m before
    the start of the running rails (the whole train on the rigid run-in)."""
    x_end_m: float | None = None
    """Last-wheel position at the end [m]; default 0.5 m past the end of the running rails."""
    hold_rail_ends: bool = True
    """Hold w and θ of the end nodes of the running rails at their static position (the rails
    continue into the rigid run-in / run-out). False leaves them to the track model (e.g. a
    simply supported test beam)."""
    elements_per_span: int = 2
    """Rail elements per bearer span the passage is meant to run on [-] (the caller builds the
    track with it). Convergence study (docs/decisions.md): 2 is within 0.1 % of 4; 1 is within
    0.2 % (displacement) / 1.8 % (nose contact force) of 2 at no real saving in time."""
    idle_elements_per_span: int = 1
    """Rail elements per span on the Up running rails (no Down wheel runs on them) [-]
    (:func:`passage_track` builds the track with it; the diverging rails keep
    ``elements_per_span``). Default-site passage against 2 everywhere: peaks within 0.02 %
    (displacement, contact force), connection force/torque per joint within 1.1 / 1.0 % of
    the largest; 8 % fewer window DOF (validation case ``idle_rail_mesh``; with the
    diverging rails coarse too: 3.9 % torque at joint 43)."""
    bearer_support: str = "gauss"
    """How the semi-flexible long bearers carry trackbed and mass in the passage mesh
    (:func:`passage_track` builds the track with it; ``build_track(bearer_support=)``):
    ``"gauss"`` — trackbed springs at 2 Gauss points per chain element read through the
    Timoshenko shape functions, consistent bearer mass; ``"nodes"`` — one spring and lumped
    mass per chain node (the ``build_track`` default). Validation case
    ``connection_chain_convergence``, against a 0.1 m chain: at the default 0.4 m chain the
    per-joint connection force / torque are within 9.7 / 12.4 % of the largest joint with
    ``"nodes"`` and 3.2 / 1.5 % with ``"gauss"``; displacement and contact force move < 0.1 %.
    Cost: +39 % CPU per passage (more springs, 4×4 spring blocks in the M/C product)."""
    bearer_max_segment: float | None = None
    """Largest segment of the long-bearer node chains in the passage mesh [m]
    (:func:`passage_track` builds the track with it; ``build_track(bearer_max_segment=)``);
    None = the layout's value (0.4 m on the default site); e.g. 0.6 in the ``"fast"`` mesh."""
    column_rtol: float = 1e-13
    """Compliance columns (running-rail DOFs, lifted springs) are stored and applied over the
    rows above this fraction of their largest entry [-]; e.g. 1e-13."""
    sub_windows: bool = False
    """One window per group of wheels: the track within ``margin_m`` (plus the
    shift length) of each wheel, the wheels' ranges merged where they overlap — for the
    Manchester vehicle one range per bogie (2 × 15.5 m instead of 34.5 m); the track between
    the groups beyond the margin is held at its static state, as outside the window. A
    truncation like the margin (validation case ``sub_windows``). False: one range from the
    last wheel to the first."""
    contact: HertzContact = field(default_factory=HertzContact)
    """Rail side of the Hertz contact (crown radius etc.); the wheel radius comes from the
    vehicle."""

    @classmethod
    def for_mesh(cls, mesh: str = "accurate", **kw: Any) -> PassageOptions:
        """Options with the passage mesh preset ``mesh`` (:data:`MESH_PRESETS`: ``"accurate"``
        = the defaults, ``"fast"`` = 1 el/span on every rail, long-bearer chains ≤ 0.6 m and
        one window range per bogie);
        other fields from ``kw`` (which override the preset)."""
        if mesh not in MESH_PRESETS:
            raise config_error("mesh", mesh, f"one of {', '.join(MESH_PRESETS)}")
        return cls(**{**MESH_PRESETS[mesh], **kw})

    @classmethod
    def fast(cls, **kw: Any) -> PassageOptions:
        """The ``"fast"`` passage mesh: ``elements_per_span = 1`` (every rail),
        ``bearer_max_segment = 0.6`` m, Gauss trackbed support on the chains, and
        ``sub_windows = True`` (one window range per bogie). Validation case
        ``fast_mesh`` (default site, manchester 50 m/s, dt 0.1 ms) holds the issue's convergence
        criteria against the finest reference and reports the per-joint connection peaks against
        the accurate mesh (docs/decisions.md, passage solver speed)."""
        return cls.for_mesh("fast", **kw)

    def scheme(self) -> FloatArray:
        """[a0, a1, a2, a3, a4, a5, α, γ, β] of HHT-α."""
        a = self.alpha
        gamma = 0.5 - a
        beta = 0.25 * (1.0 - a) ** 2
        dt = self.dt_s
        return np.array([1.0 / (beta * dt * dt), gamma / (beta * dt), 1.0 / (beta * dt),
                         0.5 / beta - 1.0, gamma / beta - 1.0, dt * (0.5 * gamma / beta - 1.0),
                         a, gamma, beta])


MESH_PRESETS: dict[str, dict[str, Any]] = {
    "accurate": {},
    "fast": {"elements_per_span": 1, "idle_elements_per_span": 1, "bearer_max_segment": 0.6,
             "sub_windows": True},
}
"""Passage mesh presets (:meth:`PassageOptions.for_mesh`): the PassageOptions fields each one
sets. ``"accurate"``: the defaults (2 el/span on the Down running and diverging rails, 1 on the
Up rails, chains at the layout's 0.4 m, one window range). ``"fast"``: 1 el/span everywhere,
chains ≤ 0.6 m, and one window range per bogie (``sub_windows``, validation case
``sub_windows``; the case ``fast_mesh`` runs the whole preset)."""


@dataclass
class PassageResult:
    """Histories (with their time bases) and peaks of one passage. SI units."""

    t_wheel: FloatArray
    """(n_steps+1,) time of the wheel histories [s]."""
    x_front: FloatArray
    """(n_steps+1,) position of the front of the train [m]; wheel i is at
    ``x_front - wheel_offset_m[i]``."""
    contact_force: NDArray[np.float32]
    """(n_steps+1, n_wheels) Hertz contact force [N] (0 = wheel off the rail)."""
    rail_deflection: NDArray[np.float32]
    """(n_steps+1, n_wheels) rail deflection under each wheel [m, down], static sag included."""
    t_track: FloatArray
    """(n_rec,) time of the track histories [s]."""
    seat_displacement: NDArray[np.float32]
    """(n_rec, n_seat) bearer displacement under each rail seat [m, down] (``seat_info``)."""
    ballast_force: NDArray[np.float32]
    """(n_rec, n_side) ballast force per (line, bearer, side) [N, compression +]."""
    connection_force: NDArray[np.float32]
    """(n_rec, n_joint) vertical force in each Down–Up joint [N]."""
    connection_torque: NDArray[np.float32]
    """(n_rec, n_joint) roll torque in each joint [N·m]."""
    peak_seat_max: FloatArray
    peak_seat_min: FloatArray
    peak_ballast: FloatArray
    peak_connection_force: FloatArray
    peak_connection_torque: FloatArray
    peak_contact: FloatArray
    static_seat: FloatArray
    static_ballast: FloatArray
    side_keys: list[tuple[str, int, str]]
    """(line, bearer, side) of each column of ``ballast_force`` / ``peak_ballast``."""
    seat_keys: list[tuple[str, int, str]]
    """(line, bearer, side) of each column of ``seat_displacement`` / ``peak_seat_max``."""
    joint_bearers: IntArray
    wheel_labels: list[str]
    wheel_offset_m: FloatArray
    static_wheel_load_N: FloatArray
    n_dof: int
    n_dof_window_max: int
    bandwidth_max: int
    n_windows: int
    n_steps: int
    dt_s: float
    speed_m_s: float
    wall_s: float
    newton_iterations: int = 0
    active_set_repeats: int = 0
    support_columns: int = 0
    mean_active_supports: float = 0.0
    max_active_supports: int = 0
    timings: dict[str, float] = field(default_factory=dict)
    point_displacement: NDArray[np.float32] | None = None
    """(n_rec, n_points) bearer displacement at the ``read_points`` asked for [m, down] (e.g.
    each logger where it is glued), on the time base ``t_track``; None when none were asked."""
    static_point: FloatArray | None = None
    """(n_points,) gravity value of ``point_displacement`` [m, down]."""

    @property
    def simulated_s(self) -> float:
        return float(self.n_steps * self.dt_s)

    def seat_peak(self, line: str, bearer: int, side: str) -> float:
        """Peak (largest downward) bearer displacement under a rail seat [m]."""
        return float(self.peak_seat_max[self.seat_keys.index((line, bearer, side))])

    def ballast_peak(self, line: str, bearer: int, side: str) -> float:
        """Peak ballast force of one bearer side [N]."""
        return float(self.peak_ballast[self.side_keys.index((line, bearer, side))])

    def connection_peaks(self, bearer: int) -> tuple[float, float]:
        """(peak |vertical force| [N], peak |roll torque| [N·m]) of the joint at ``bearer``."""
        j = int(np.nonzero(self.joint_bearers == bearer)[0][0])
        return float(self.peak_connection_force[j]), float(self.peak_connection_torque[j])

    def contact_peak_between(self, x0: float, x1: float, wheels: list[int] | None = None) -> float:
        """Largest contact force [N] of the chosen wheels (default all) while they are in
        [x0, x1] (excludes the rigid run-in / run-out transitions when chosen inside)."""
        best = 0.0
        for w in (range(len(self.wheel_labels)) if wheels is None else wheels):
            xw = self.x_front - self.wheel_offset_m[w]
            m = (xw >= x0) & (xw <= x1)
            if m.any():
                best = max(best, float(self.contact_force[m, w].max()))
        return best


PASSAGE_LINES = ("down", "up")
"""The lines a passage may run on (:func:`simulate_passage` ``line``)."""


def running_rails_of(track: TrackModel, line: str = "down") -> tuple[str, str]:
    """The two running rails of ``line`` in ``track``: (``<line>_cess``, ``<line>_6ft``), the
    order of the passage's wheel sides (0 cess, 1 6ft)."""
    if line not in PASSAGE_LINES:
        raise config_error("passage line", line, ", ".join(PASSAGE_LINES))
    names = (f"{line}_cess", f"{line}_6ft")
    missing = [n for n in names if n not in track.rails]
    if missing:
        raise config_error(f"running rails of the {line} line", ", ".join(missing) + " missing",
                           f"both {names[0]} and {names[1]} in the site")
    return names


def passage_track(layout: SiteLayout, options: PassageOptions | None = None, line: str = "down",
                  **build_kwargs: Any) -> TrackModel:
    """The track a passage on ``line`` is meant to run on: ``build_track`` with the mesh of
    ``options`` (``elements_per_span`` on the Down running rails and the diverging rails,
    ``idle_elements_per_span`` on the Up rails (a Down passage; an Up passage keeps
    ``elements_per_span`` on every rail: the mesh coarsens only the Up rails),
    ``bearer_support`` and ``bearer_max_segment`` on the long-bearer chains). Other keyword
    arguments go to ``build_track`` (and override those)."""
    from crossover_twin.core.track.assembly import build_track

    opt = options or PassageOptions()
    if line not in PASSAGE_LINES:
        raise config_error("passage line", line, ", ".join(PASSAGE_LINES))
    idle = opt.idle_elements_per_span if line == "down" else opt.elements_per_span
    kw: dict[str, Any] = {"elements_per_span": opt.elements_per_span,
                          "idle_elements_per_span": idle,
                          "bearer_support": opt.bearer_support}
    if opt.bearer_max_segment is not None:
        kw["bearer_max_segment"] = opt.bearer_max_segment
    kw.update(build_kwargs)
    return build_track(layout, **kw)


def static_track(track: TrackModel, max_iter: int = 50) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Static equilibrium of the track under gravity, nonlinear supports solved exactly.

    Returns (u [m, down], in_contact per support)."""
    sup = track.supports
    nl = sup.nonlinear
    act = np.ones(sup.n, dtype=bool)
    u = np.zeros(track.n_dof)
    for _ in range(max_iter):
        kk = np.where(act, sup.k, 0.0)
        Kt = (track.K + sup.B.T @ sp.diags(kk) @ sup.B).tocsc()
        f = track.f_gravity + sup.B.T @ (kk * np.where(nl, sup.gap, 0.0))
        u = spla.splu(Kt).solve(f)
        d = sup.B @ u
        new = sup.in_contact(d)
        if np.array_equal(new, act):
            return u, act
        act = new
    raise SolverError("static equilibrium of the track: active set did not settle")


def dof_positions(track: TrackModel) -> FloatArray:
    """x [m] of every track DOF: rail nodes from the meshes, bearer DOFs from the layout,
    the rest from a neighbour in the stiffness graph."""
    n = track.n_dof
    x = np.full(n, np.nan)
    for r in track.rails.values():
        x[r.w_dof] = r.x
        x[r.t_dof] = r.x
    sup = track.supports
    bx = {(b.line, b.number): b.x for b in track.layout.bearers}
    B = sup.B.tocsr()
    # each DOF of a support row without an x yet takes the row's bearer x, the first row (in
    # row order) with a known bearer winning
    xq = np.array([bx.get((str(a), int(b)), np.nan) for a, b in zip(sup.line, sup.bearer, strict=True)])
    rows = np.repeat(np.arange(sup.n), np.diff(B.indptr))
    ok = ~np.isnan(xq[rows])
    cols_u, first = np.unique(B.indices[ok], return_index=True)
    x_new = xq[rows[ok][first]]
    unset = np.isnan(x[cols_u])
    x[cols_u[unset]] = x_new[unset]
    A = (abs(track.K) + abs(track.M)).tocsr()
    for _ in range(50):
        miss = np.nonzero(np.isnan(x))[0]
        if miss.size == 0:
            break
        for i in miss:
            nb = A.indices[A.indptr[i]:A.indptr[i + 1]]
            v = x[nb]
            v = v[~np.isnan(v)]
            if v.size:
                x[i] = float(v.mean())
    x[np.isnan(x)] = 0.0
    return x


def _bandwidth(A: sp.csr_matrix) -> int:
    coo = A.tocoo()
    return int(np.max(np.abs(coo.row - coo.col))) if coo.nnz else 0


def _row_span(B: sp.csr_matrix) -> tuple[IntArray, IntArray]:
    """(min column, max column) of each row of B (n_rows,), -1 for empty rows."""
    B = B.tocsr()
    nr = B.shape[0]
    lo = np.full(nr, -1, dtype=np.int64)
    hi = np.full(nr, -1, dtype=np.int64)
    lens = np.diff(B.indptr)
    rows = np.nonzero(lens > 0)[0]
    if rows.size:
        # reduceat over the non-empty rows only (an empty row would take its neighbour's entry)
        idx = B.indices.astype(np.int64)
        lo[rows] = np.minimum.reduceat(idx, B.indptr[rows])
        hi[rows] = np.maximum.reduceat(idx, B.indptr[rows])
    return lo, hi


def _window_pattern(ptr: IntArray, idx: IntArray, vals: FloatArray, sel: IntArray,
                    g2l: IntArray) -> tuple[NDArray[np.uint32], NDArray[np.uint32], FloatArray]:
    """Rows and columns ``sel`` (the window's sorted DOFs; ``g2l`` global → local, −1
    outside) of a CSR pattern with sorted columns (``ptr``, ``idx``, int64) with its per-entry
    values ``vals`` (nnz, k): (row pointers, local column indices, values (nnz_w, k)),
    unsigned (:func:`kn.window_csr_sel`)."""
    wp, wi, wq, _ = kn.window_csr_sel(ptr, idx, sel, g2l)
    return wp.astype(np.uint32), wi.astype(np.uint32), np.ascontiguousarray(vals[wq])


def _local_csr(B: tuple[IntArray, IntArray, FloatArray], rows: IntArray,
               g2l: IntArray) -> tuple[IntArray, IntArray, FloatArray]:
    """Rows ``rows`` of the CSR arrays ``B`` = (indptr, indices, data) (int64, sorted
    indices) in the window's local numbering ``g2l`` (global → local); every column of those
    rows must lie in the window (the callers select them so, :func:`_rows_in`);
    :func:`kn.local_rows_map`."""
    return kn.local_rows_map(B[0], B[1], B[2], rows.astype(np.int64), g2l)


def _rows_in(lo: IntArray, hi: IntArray, g2l: IntArray) -> IntArray:
    """Rows whose column span ``lo..hi`` (:func:`_row_span`) lies in ONE index range of the
    window (``g2l`` global → local, −1 outside; a span across a gap between ranges is out);
    numba (:func:`kn.rows_in`)."""
    return kn.rows_in(lo, hi, g2l)


def _window_ranges(x_k: float, off: FloatArray, opt: PassageOptions,
                   x_sorted: FloatArray) -> list[tuple[int, int, float, float]]:
    """Index ranges (i0, i1, x_lo, x_hi) of the window for the front of the train at ``x_k``
    (until it reaches ``x_k + shift_m``): one range from the last wheel to the first, or with
    ``opt.sub_windows`` the merged per-wheel ranges (each wheel ± ``margin_m`` over the shift)."""
    if opt.sub_windows:
        xo = np.unique(np.asarray(off, dtype=np.float64))[::-1]  # axles, rear first
        lo_xs = x_k - xo - opt.margin_m
        hi_xs = x_k + opt.shift_m - xo + opt.margin_m
    else:
        lo_xs = np.array([x_k - float(off.max()) - opt.margin_m])
        hi_xs = np.array([x_k + opt.shift_m - float(off.min()) + opt.margin_m])
    i0s = np.searchsorted(x_sorted, lo_xs, side="left")
    i1s = np.searchsorted(x_sorted, hi_xs, side="right")
    out: list[tuple[int, int, float, float]] = []
    for i0, i1, lo_x, hi_x in zip(i0s.tolist(), i1s.tolist(), lo_xs.tolist(), hi_xs.tolist(), strict=True):
        if out and i0 <= out[-1][1]:  # overlapping or touching: merge
            a0, a1, xa, xb = out[-1]
            out[-1] = (a0, max(i1, a1), xa, max(hi_x, xb))
        else:
            out.append((i0, i1, lo_x, hi_x))
    return out


def _padded_rows(ptr: IntArray, idx: IntArray,
                 val: FloatArray) -> tuple[NDArray[np.uint32], FloatArray]:
    """CSR rows of at most 4 entries as (n, 4) index / value arrays, padded with index 0 and
    weight 0 (the kernel's fixed-width support rows)."""
    nr = ptr.size - 1
    if nr and int(np.max(np.diff(ptr))) > 4:
        raise SolverError(f"a support row has {int(np.max(np.diff(ptr)))} entries; the passage "
                          "kernel takes at most 4")
    return kn.padded_rows(ptr, idx, val)


def down_weld_rows(welds: Sequence[WeldDip],
                   line: str = "down") -> tuple[tuple[int, float, float, float], ...]:
    """The weld dips of ``line`` (default the Down line) as
    :func:`~crossover_twin.core.excitation.site_excitation` takes them: (rail 0 cess | 1 6ft,
    x centre, depth, length) [m]."""
    return tuple((0 if w.rail == "cess" else 1, float(w.x), float(w.depth), float(w.length))
                 for w in welds if w.line == line)


SANDC_FEATURES: dict[str, tuple[str, str, bool]] = {"down": ("switch_toe", "nose", False),
                                                    "up": ("up_switch_toe", "up_nose", True)}
"""Per line: the layout features of its switch toe and crossing nose, and whether a train
(running towards +x) passes them trailing. The Down turnout's switch is at its −x end, so a Down
train meets the switch toe and then the nose facing; the crossover's Up turnout points the other
way (its nose tip faces +x, towards its switch), so an Up train runs over the Up nose trailing
(from the nose onto the wing rail) and over the Up switch (where the layout has one) from the
heel to the toe."""


def site_excitation_for(track: TrackModel, *, sandc: SandCGeometry | None = None,
                        use_sandc: bool = True,
                        irregularity: tuple[FloatArray, FloatArray] | None = None,
                        irregularity_x: FloatArray | None = None, line: str = "down") -> Excitation:
    """Excitation of the running rails of ``line`` in ``track`` (default the Down line): S&C
    trajectories at the layout's switch toe and nose features of that line
    (:data:`SANDC_FEATURES`: ``switch_toe`` / ``nose`` on the Down line, ``up_switch_toe`` /
    ``up_nose`` on the Up line, each where the layout has it), weld dips of its degradation
    state on that line, and an optional irregularity given on ``irregularity_x`` (resampled
    onto the grid)."""
    rails = [track.rails[n] for n in running_rails_of(track, line)]
    x0 = min(r.x_min for r in rails) - 1.0
    x1 = max(r.x_max for r in rails) + 1.0
    welds = down_weld_rows(track.degradation.welds if track.degradation is not None else (), line)
    irr = None
    if irregularity is not None:
        xg = grid(x0, x1)
        xs = irregularity_x if irregularity_x is not None else xg
        irr = (np.interp(xg, xs, irregularity[0], left=0.0, right=0.0),
               np.interp(xg, xs, irregularity[1], left=0.0, right=0.0))
    lay = track.layout
    toe, nose, trailing = SANDC_FEATURES[line]
    return site_excitation(x0, x1, switch_toe_m=lay.feature(toe) if use_sandc else None,
                           nose_m=lay.feature(nose) if use_sandc else None, geometry=sandc,
                           irregularity=irr, welds=welds, trailing=trailing)


def running_rail_arrays(rails: Sequence[Any]) -> tuple[FloatArray, IntArray, IntArray, FloatArray, FloatArray,
                                                       FloatArray, FloatArray, IntArray, IntArray]:
    """The two running rails (:class:`~crossover_twin.core.track.model.RailMesh`) as the passage
    kernel's rail bundle: node x, w and θ DOFs (global numbering), element L, φ, EI, κGA, and
    the node / element pointers of each rail."""
    rail_x = np.concatenate([r.x for r in rails])
    rail_w = np.concatenate([r.w_dof for r in rails]).astype(np.int64)
    rail_t = np.concatenate([r.t_dof for r in rails]).astype(np.int64)
    rail_L = np.concatenate([r.L for r in rails])
    rail_phi = np.concatenate([r.phi for r in rails])
    rail_EI = np.concatenate([r.EI for r in rails]).astype(np.float64)
    rail_kGA = np.concatenate([r.kGA for r in rails]).astype(np.float64)
    rail_ptr = np.array([0, rails[0].x.size, rails[0].x.size + rails[1].x.size], dtype=np.int64)
    rail_ept = np.array([0, rails[0].L.size, rails[0].L.size + rails[1].L.size], dtype=np.int64)
    return rail_x, rail_w, rail_t, rail_L, rail_phi, rail_EI, rail_kGA, rail_ptr, rail_ept


class VehicleOperators(NamedTuple):
    """The train's operators for the passage kernel (run_window's docstring): the predictor
    ``Pcat`` (nv, 4 b_max) and ``qv`` (nv,), the accept ``KWg`` (nv, nw) with each DOF's wheel
    range ``[wv_lo, wv_hi)``, the wheel rows ``Wg`` (nw, nv) and their mutual compliance
    ``Gvv`` (nw, nw), the wheels' rail sides, each DOF's vehicle block ``[vb_lo, vb_hi)``, each
    wheel's vehicle (its block's first DOF) and the other wheel of its axle (−1: none)."""

    Pcat: FloatArray
    KWg: FloatArray
    wv_lo: IntArray
    wv_hi: IntArray
    qv: FloatArray
    Wg: FloatArray
    Gvv: FloatArray
    wheel_side: IntArray
    vb_lo: IntArray
    vb_hi: IntArray
    wheel_veh: IntArray
    wheel_mate: IntArray


def vehicle_operators(train: TrainModel, coef: FloatArray, alpha: float) -> VehicleOperators:
    """:class:`VehicleOperators` of ``train`` for the HHT-α coefficients ``coef``
    (:meth:`PassageOptions.scheme`) and ``alpha``."""
    a0, a1 = float(coef[0]), float(coef[1])
    opa = 1.0 + alpha
    Mv, Cv, Kv = train.M, train.C, train.K
    Kv_eff = a0 * Mv + opa * (a1 * Cv + Kv)
    Kvinv = np.asarray(np.linalg.inv(Kv_eff), dtype=np.float64)
    # the vehicle predictor with K_v,eff⁻¹ premultiplied (run_window's docstring)
    Pv1 = np.ascontiguousarray(Kvinv @ (a0 * Mv + opa * a1 * Cv + alpha * Kv))
    Pv2 = np.ascontiguousarray(Kvinv @ (float(coef[2]) * Mv + (opa * float(coef[4]) + alpha) * Cv))
    Pv3 = np.ascontiguousarray(Kvinv @ (float(coef[3]) * Mv + opa * float(coef[5]) * Cv))
    qv = np.ascontiguousarray(Kvinv @ train.f_gravity)
    Wg = np.ascontiguousarray(train.wheel_g)
    Gvv = Wg @ Kvinv @ Wg.T
    wheel_side = train.wheel_side.astype(np.int64)
    # vehicle DOF blocks (block diagonal matrices: one block per vehicle, no couplers)
    sizes = [2 if v.kind == "wheelset" else 17 for v in train.consist.vehicles]
    starts = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    veh_of_dof = np.repeat(np.arange(len(sizes)), sizes)
    vb_lo = starts[veh_of_dof]
    vb_hi = starts[veh_of_dof + 1]
    if vb_lo.size != train.n_dof:  # a custom train model: treat it as one block
        vb_lo = np.zeros(train.n_dof, dtype=np.int64)
        vb_hi = np.full(train.n_dof, train.n_dof, dtype=np.int64)
    # the predictor's four block rows side by side: row i holds [Pv1, Pv2, Pv3,
    # α K_v,eff⁻¹] over its block's b = vb_hi − vb_lo columns, so that u*_v,i = qv_i + one dot
    # product of length 4b with the kernel's stacked state [u_v, v_v, a_v, f_nl,v] of the block
    nb_max = int(np.max(vb_hi - vb_lo)) if vb_lo.size else 0
    Pcat = np.zeros((train.n_dof, 4 * nb_max))
    for i in range(train.n_dof):
        lo_i, hi_i = int(vb_lo[i]), int(vb_hi[i])
        b_i = hi_i - lo_i
        for t, Pt in enumerate((Pv1, Pv2, Pv3, alpha * Kvinv)):
            Pcat[i, t * b_i:(t + 1) * b_i] = Pt[i, lo_i:hi_i]
    # for each wheel: the index of the first DOF of its block (vb_lo[first] = first)
    wheel_first = np.array([int(np.nonzero(np.abs(train.wheel_g[w]) > 0)[0][0])
                            for w in range(train.n_wheels)], dtype=np.int64)
    wheel_veh = vb_lo[wheel_first].astype(np.int64)
    # the accept's K_v,eff⁻¹ W_gᵀ within each vehicle's block (no K_v,eff⁻¹ product per
    # step) and each DOF's wheel range (its vehicle's wheels; all wheels
    # when they are not contiguous — KWg is zero outside the vehicle)
    nw_t = train.n_wheels
    KWg = np.zeros((train.n_dof, nw_t))
    wv_lo = np.zeros(train.n_dof, dtype=np.int64)
    wv_hi = np.full(train.n_dof, nw_t, dtype=np.int64)
    for i in range(train.n_dof):
        lo_i, hi_i = int(vb_lo[i]), int(vb_hi[i])
        ws = np.nonzero(wheel_veh == lo_i)[0]
        KWg[i, ws] = Wg[ws, lo_i:hi_i] @ Kvinv[i, lo_i:hi_i]
        if ws.size and ws[-1] - ws[0] + 1 == ws.size:
            wv_lo[i], wv_hi[i] = int(ws[0]), int(ws[-1]) + 1
    # the other wheel of each wheel's axle (same vehicle and offset, the other rail; -1 if
    # none): the kernel applies both wheels' compliance columns in one pass
    wheel_mate = np.full(train.n_wheels, -1, dtype=np.int64)
    for w in range(train.n_wheels):
        for w2 in range(train.n_wheels):
            if (w2 != w and wheel_veh[w2] == wheel_veh[w] and train.wheel_side[w2] != train.wheel_side[w]
                    and abs(float(train.wheel_offset_m[w2]) - float(train.wheel_offset_m[w])) < 1e-9):
                wheel_mate[w] = w2
                break
    return VehicleOperators(Pcat, KWg, wv_lo, wv_hi, qv, Wg, Gvv, wheel_side, vb_lo, vb_hi, wheel_veh,
                            wheel_mate)


class _Sorted(NamedTuple):
    """The track in the global along-x ordering of its free DOFs (every window is one or more
    index ranges of it): ``order`` (nf,) the DOF of each sorted index, ``pos`` its inverse (−1:
    held), ``x_sorted`` their positions [m]; K_eff (CSR with sorted columns) and its arrays;
    the patterns U ([M, C, K]) and MC ([M, C]) with their values; the running-rail DOFs
    (sorted) and the reach of their compliance columns [m]; the row spans and CSR arrays of
    the supports (B), the seat readers and the connections (B_v, B_r) in the ordering; the
    ballast side of each support, its weight, the side keys and the static readings."""

    order: IntArray
    pos: IntArray
    x_sorted: FloatArray
    Keff: sp.csr_matrix
    Keff_ptr: IntArray
    Keff_idx: IntArray
    U: tuple[IntArray, IntArray, FloatArray]
    MC: tuple[IntArray, IntArray, FloatArray]
    rail_free: IntArray
    col_reach: float
    col_reach_solve: float
    sp_span: tuple[IntArray, IntArray]
    se_span: tuple[IntArray, IntArray]
    c_span: tuple[IntArray, IntArray]
    Bs_a: tuple[IntArray, IntArray, FloatArray]
    seat_a: tuple[IntArray, IntArray, FloatArray]
    Bv_a: tuple[IntArray, IntArray, FloatArray]
    Br_a: tuple[IntArray, IntArray, FloatArray]
    sp_side_all: IntArray
    sp_w_all: FloatArray
    side_keys: list[tuple[str, int, str]]
    n_seat: int
    seat_s_all: FloatArray
    conn_sv: FloatArray
    conn_sr: FloatArray
    bal_s: FloatArray
    d_s: FloatArray


def _static_states(track: TrackModel, train: TrainModel, opt: PassageOptions,
                   line: str = "down") -> tuple[FloatArray, IntArray, list[Any], FloatArray, FloatArray,
                                                FloatArray, FloatArray]:
    """The static track (u_s, the support contact state as 0/1), the running rails of ``line``,
    the rail levels at their ends (2 per rail) [m], the Hertz constants of the wheels, the
    train's static state on the rigid run-in and its static wheel loads [N]."""
    rails = [track.rails[n] for n in running_rails_of(track, line)]
    u_s, act = static_track(track)
    lev_ends = np.array([[float(u_s[r.w_dof[0]]), float(u_s[r.w_dof[-1]])] for r in rails]).ravel()
    ch = np.array([HertzContact(float(rw), opt.contact.rail_crown_radius_m,
                                opt.contact.wheel_transverse_radius_m, opt.contact.E_Pa,
                                opt.contact.nu).c_h() for rw in train.wheel_radius_m])
    uv = static_on_rigid_rails(train, ch)
    # lift the train to the level of the rigid run-in (a rigid translation)
    w_dofs = np.array([i for i, lab in enumerate(train.dof_labels) if lab.endswith(".w")])
    uv[w_dofs] += float(np.mean(lev_ends[0::2]))
    static_P = hertz_array(np.ascontiguousarray(train.wheel_g @ uv - float(np.mean(lev_ends[0::2]))), ch)[0]
    return u_s, act.astype(np.int64), rails, lev_ends, ch, uv, static_P


def _sorted_system(track: TrackModel, opt: PassageOptions, rails: list[Any], u_s: FloatArray, ref: IntArray,
                   read_points: ReadPoints | None) -> _Sorted:
    """The track in the along-x ordering (:class:`_Sorted`) for the scheme of ``opt``."""
    coef = opt.scheme()
    a0, a1 = float(coef[0]), float(coef[1])
    opa = 1.0 + opt.alpha
    sup = track.supports
    xdof = dof_positions(track)
    fixed = np.zeros(track.n_dof, dtype=bool)
    for r in rails if opt.hold_rail_ends else ():
        for nd in (0, -1):
            fixed[r.w_dof[nd]] = True
            fixed[r.t_dof[nd]] = True
    free = np.nonzero(~fixed)[0]
    # along x (ties by DOF number): every window is a contiguous range. A finer ordering across
    # the track (by y within 0.1 m bins) shrinks the envelope by 20 % but ran 12 % slower.
    order = free[np.lexsort((free, xdof[free]))]
    nf = order.size
    pos = np.full(track.n_dof, -1, dtype=np.int64)
    pos[order] = np.arange(nf)
    P = sp.csr_matrix((np.ones(nf), (np.arange(nf), order)), shape=(nf, track.n_dof))
    Kref = track.K + sup.B.T @ sp.diags(sup.k * ref) @ sup.B
    Cref = track.C + sup.B.T @ sp.diags(sup.c * ref) @ sup.B
    Ms = (P @ track.M @ P.T).tocsr()
    Ks = (P @ Kref @ P.T).tocsr()
    Cs = (P @ Cref @ P.T).tocsr()
    Keff = (a0 * Ms + opa * (a1 * Cs + Ks)).tocsr()
    for A in (Ms, Ks, Cs, Keff):
        A.sort_indices()
    # K-free predictor: the kernel carries M·u, M·v, M·a, C·u, C·v, C·a and K·u
    # of the track state; per step it needs only M·u and C·u (pattern MC, values [M, C]); the
    # rest follow by the Newmark recursion and K·u from K_eff·u = rhs − (1+α) f_nl. The full
    # pattern U with [M, C, K] sets the images up exactly at the start of each window.
    U = (abs(Ms) + abs(Cs) + abs(Ks)).tocsr()
    U.sort_indices()
    ur, uc = U.nonzero()
    UV3 = np.empty((ur.size, 3))
    UV3[:, 0] = np.asarray(Ms[ur, uc]).ravel()
    UV3[:, 1] = np.asarray(Cs[ur, uc]).ravel()
    UV3[:, 2] = np.asarray(Ks[ur, uc]).ravel()
    MC = (abs(Ms) + abs(Cs)).tocsr()
    MC.sort_indices()
    mr, mc = MC.nonzero()
    MCV = np.empty((mr.size, 2))
    MCV[:, 0] = np.asarray(Ms[mr, mc]).ravel()
    MCV[:, 1] = np.asarray(Cs[mr, mc]).ravel()
    # running-rail DOFs (sorted numbering): their compliance columns are computed window by
    # window, once each, where the DOF lies at least `col_reach` from the window's ends
    rail_free = np.unique(np.concatenate([pos[np.r_[r.w_dof, r.t_dof]] for r in rails]))
    rail_free = rail_free[rail_free >= 0].astype(np.int64)
    col_reach = max(opt.margin_m - float(max(r.L.max() for r in rails)) - 0.01, 0.0)
    Bs = (sup.B @ P.T).tocsr()
    Bs.sort_indices()
    side_S, side_keys = sup.side_matrix()
    key_row = {kk: i for i, kk in enumerate(side_keys)}
    sp_side_all = np.array([key_row[(str(a), int(b), str(c))] for a, b, c in
                            zip(sup.line, sup.bearer, sup.side, strict=True)], dtype=np.int64)
    S_read = track.seat if read_points is None else sp.vstack([track.seat, read_points.rows]).tocsr()
    seat_P = (S_read @ P.T).tocsr()
    seat_P.sort_indices()
    conn = track.connections
    Bv = (conn.Bv @ P.T).tocsr()
    Br = (conn.Br @ P.T).tocsr()
    Bv.sort_indices()
    Br.sort_indices()
    cv_lo, cv_hi = _row_span(Bv)
    cr_lo, cr_hi = _row_span(Br)
    c_lo = np.where(cv_lo >= 0, np.minimum(cv_lo, np.where(cr_lo >= 0, cr_lo, cv_lo)), cr_lo)
    c_hi = np.maximum(cv_hi, cr_hi)
    # int64 CSR arrays of the row selections made per window (kn.local_rows)
    Bs_a, seat_a, Bv_a, Br_a = ((A.indptr.astype(np.int64), A.indices.astype(np.int64),
                                 np.asarray(A.data, dtype=np.float64)) for A in (Bs, seat_P, Bv, Br))
    return _Sorted(
        order=order, pos=pos, x_sorted=xdof[order], Keff=Keff, Keff_ptr=Keff.indptr.astype(np.int64),
        Keff_idx=Keff.indices.astype(np.int64),
        U=(U.indptr.astype(np.int64), U.indices.astype(np.int64), UV3),
        MC=(MC.indptr.astype(np.int64), MC.indices.astype(np.int64), MCV),
        rail_free=rail_free, col_reach=col_reach,
        # the columns are solved only within this distance of their DOF (whole window if not windowed)
        col_reach_solve=col_reach if opt.window else np.inf,
        sp_span=_row_span(Bs), se_span=_row_span(seat_P), c_span=(c_lo, c_hi),
        Bs_a=Bs_a, seat_a=seat_a, Bv_a=Bv_a, Br_a=Br_a, sp_side_all=sp_side_all,
        sp_w_all=np.asarray(sup.weight, dtype=np.float64), side_keys=side_keys,
        n_seat=int(track.seat.shape[0]), seat_s_all=S_read @ u_s,
        conn_sv=conn.kv * (conn.Bv @ u_s), conn_sr=conn.kr * (conn.Br @ u_s),
        bal_s=side_S @ sup.force(sup.B @ u_s), d_s=sup.B @ u_s)


def _output_arrays(n_steps: int, rec: int, nw: int, static_P: FloatArray, lev_ends: FloatArray,
                   srt: _Sorted) -> tuple[Any, ...]:
    """The histories (float32: contact force and rail level per step; seat displacement,
    ballast force, connection force and torque every ``rec`` steps, from their static
    values) and the peaks, as the kernel's ``outputs`` bundle."""
    n_rec = n_steps // rec + 1
    out_P = np.zeros((n_steps + 1, nw), dtype=np.float32)
    out_wr = np.zeros((n_steps + 1, nw), dtype=np.float32)
    out_P[0] = static_P
    out_wr[0] = np.mean(lev_ends[0::2])
    return (out_P, out_wr, np.tile(srt.seat_s_all.astype(np.float32), (n_rec, 1)),
            np.tile(srt.bal_s.astype(np.float32), (n_rec, 1)),
            np.tile(srt.conn_sv.astype(np.float32), (n_rec, 1)),
            np.tile(srt.conn_sr.astype(np.float32), (n_rec, 1)), srt.seat_s_all.copy(), srt.seat_s_all.copy(),
            srt.bal_s.copy(), np.abs(srt.conn_sv), np.abs(srt.conn_sr), static_P.copy(), None,
            srt.bal_s.copy(),
            np.zeros(8, dtype=np.int64))


class _Columns:
    """The running-rail compliance columns, stored once each: column j (sorted numbering) in
    ``val[ptr[j]:end[j]]``, rows ``lo[j]``.. (−1: not yet computed), appended window by window."""

    def __init__(self, nf: int) -> None:
        self.lo = np.full(nf, -1, dtype=np.int64)
        self.ptr = np.zeros(nf, dtype=np.int64)
        self.end = np.zeros(nf, dtype=np.int64)
        self.val = np.zeros(1 << 16)
        self.used = 0
        self.done = np.zeros(nf, dtype=bool)

    def add(self, fac: Any, srt: _Sorted, sel: IntArray, g2l: IntArray,
            ranges: list[tuple[int, int, float, float]], opt: PassageOptions) -> None:
        """Compute the columns of the rail DOFs of this window (at least ``col_reach`` inside it
        when windowed) not computed yet, with the window's factor ``fac``."""
        need = srt.rail_free[(g2l[srt.rail_free] >= 0) & ~self.done[srt.rail_free]]
        if opt.window:
            xn = srt.x_sorted[need]
            ok = np.zeros(need.size, dtype=bool)
            for _a, _b, lo_x, hi_x in ranges:
                ok |= (xn >= lo_x + srt.col_reach) & (xn <= hi_x - srt.col_reach)
            need = need[ok]
        if not need.size:
            return
        jl = g2l[need]
        fLp, fLi, fLx, fUp, fUi, fUx = fac
        clo, cptr, cval = kn.compliance_columns_lu(fLp, fLi, fLx, fUp, fUi, fUx, jl, float(opt.column_rtol),
                                                 srt.x_sorted[sel], srt.col_reach_solve)
        # cval holds the new columns back to back in increasing j (the others are empty)
        if self.used + cval.size > self.val.size:
            grown = np.zeros(max(2 * self.val.size, self.used + cval.size))
            grown[:self.used] = self.val[:self.used]
            self.val = grown
        self.val[self.used:self.used + cval.size] = cval
        self.ptr[need] = self.used + cptr[jl]
        self.end[need] = self.used + cptr[jl + 1]
        self.lo[need] = sel[clo[jl]]
        self.used += cval.size
        self.done[need] = True


def _window_system(srt: _Sorted, track: TrackModel, u_s: FloatArray, ref: IntArray,
                   ranges: list[tuple[int, int, float, float]],
                   g2l: IntArray) -> tuple[Any, ...]:
    """A window of one or more index ranges of the ordering (numbered consecutively; ``g2l``
    global → local filled in): (sel, local range bounds lo / hi, the factor of its K_eff,
    the U and MC patterns, the map of the track's DOFs to local (−1 outside), the bundles
    of its supports and readers, the bandwidth)."""
    sup = track.supports
    conn = track.connections
    sel, l_rlo, l_rhi = kn.window_maps(np.array([a for a, _, _, _ in ranges], dtype=np.int64),
                                       np.array([b for _, b, _, _ in ranges], dtype=np.int64), g2l)
    n = sel.size
    # the window's K_eff and its sparse LDLᵀ in the along-x ordering, in numba (scipy slicing +
    # SuperLU cost ~20 % of the passage)
    kw_ptr, kw_idx, kw_q, p = kn.window_csr_sel(srt.Keff_ptr, srt.Keff_idx, sel, g2l)
    try:
        fac = kn.window_ldl(kw_ptr, kw_idx, srt.Keff.data[kw_q])
    except ArithmeticError as exc:
        raise SolverError(f"effective stiffness not positive definite ({exc})") from None
    Uw = _window_pattern(*srt.U, sel, g2l)
    MCw = kn.pair_rows(*_window_pattern(*srt.MC, sel, g2l))
    gmap = np.full(track.n_dof, -1, dtype=np.int64)
    gmap[srt.order[sel]] = np.arange(n)
    srows = _rows_in(*srt.sp_span, g2l)
    spp, spi, spv = _local_csr(srt.Bs_a, srows, g2l)
    serows = _rows_in(*srt.se_span, g2l)
    sep, sei, sev = _local_csr(srt.seat_a, serows, g2l)
    crow = _rows_in(*srt.c_span, g2l)
    cvp, cvi, cvx = _local_csr(srt.Bv_a, crow, g2l)
    crp, cri, crx = _local_csr(srt.Br_a, crow, g2l)
    bal_rows = np.unique(srt.sp_side_all[srows]).astype(np.int64)
    sp4_idx, sp4_val = _padded_rows(spp, spi, spv)
    side_local = np.searchsorted(bal_rows, srt.sp_side_all[srows])
    side_q = np.argsort(side_local, kind="stable").astype(np.int64)
    side_ptr = np.zeros(bal_rows.size + 1, dtype=np.int64)
    np.cumsum(np.bincount(side_local, minlength=bal_rows.size), out=side_ptr[1:])
    supports = (spp, spi, spv, sup.k[srows], sup.c[srows],
                np.where(sup.nonlinear[srows], sup.gap[srows], 0.0), sup.nonlinear[srows].astype(np.int64),
                srt.d_s[srows], ref[srows], srt.sp_w_all[srows], sp4_idx,
                sp4_val, side_ptr, side_q)
    readers = (sep, sei, sev, serows.astype(np.int64), srt.seat_s_all[serows],
               cvp, cvi, cvx, crp, cri, crx, crow.astype(np.int64), conn.kv[crow], conn.kr[crow],
               np.asarray(srt.conn_sv[crow], dtype=np.float64),
               np.asarray(srt.conn_sr[crow], dtype=np.float64))
    return sel, l_rlo, l_rhi, fac, Uw, MCw, gmap, supports, readers, bal_rows, p


def simulate_passage(track: TrackModel, train: TrainModel, speed_m_s: float,
                     excitation: Excitation | None = None, options: PassageOptions | None = None,
                     progress: Callable[[int, int], None] | None = None,
                     read_points: ReadPoints | None = None, line: str = "down") -> PassageResult:
    """Run ``train`` over ``track`` at ``speed_m_s`` and return the histories and peaks.

    ``line``: the line whose running rails the train runs on, towards +x (``"down"`` or
    ``"up"``; :func:`running_rails_of`); ``excitation`` is read on those two rails (row 0 cess,
    row 1 6ft: :func:`site_excitation_for` with the same ``line``), or per wheel (row j by
    wheel j: ``Excitation.per_wheel``).
    ``progress(done_steps, total_steps)`` is called between windows (for a progress bar).
    ``read_points`` (e.g. ``track.sensor_points(layout)``): also record the bearer
    displacement there (:attr:`PassageResult.point_displacement`).
    """
    opt = options or PassageOptions()
    if not (np.isfinite(speed_m_s) and speed_m_s > 0):
        raise config_error("speed_m_s", speed_m_s, "finite and > 0 m/s")
    if not (np.isfinite(opt.dt_s) and opt.dt_s > 0):
        raise config_error("PassageOptions.dt_s", opt.dt_s, "finite and > 0 s")
    if not -1.0 / 3.0 <= opt.alpha <= 0.0:
        raise config_error("PassageOptions.alpha", opt.alpha, "-1/3 to 0 (HHT)")
    T0 = time.perf_counter()
    timings: dict[str, float] = {}
    coef = opt.scheme()
    u_s, ref, rails, lev_ends, ch, uv, static_P = _static_states(track, train, opt, line)
    vv = np.zeros(train.n_dof)
    av = np.zeros(train.n_dof)
    timings["static_s"] = time.perf_counter() - T0
    t1 = time.perf_counter()
    srt = _sorted_system(track, opt, rails, u_s, ref, read_points)
    nf = srt.order.size
    timings["ordering_s"] = time.perf_counter() - t1
    rails_b = (*running_rail_arrays(rails), lev_ends)
    vo = vehicle_operators(train, coef, opt.alpha)
    off = train.wheel_offset_m
    if excitation is None:
        excitation = Excitation(0.0, 1.0, np.zeros((2, 2)))
    ex_b = (excitation.x0, excitation.dx, np.ascontiguousarray(excitation.eta, dtype=np.float64),
            excitation.rows_of(vo.wheel_side))
    # ---- run ---------------------------------------------------------------------------
    x_rail0 = max(r.x_min for r in rails)
    x_rail1 = min(r.x_max for r in rails)
    xs0 = opt.x_start_m if opt.x_start_m is not None else x_rail0 - 0.5 - float(off.min())
    xe_rear = opt.x_end_m if opt.x_end_m is not None else x_rail1 + 0.5
    x_front_end = xe_rear + float(off.max())
    n_steps = int(np.ceil((x_front_end - xs0) / (speed_m_s * opt.dt_s)))
    if n_steps < 1:
        raise config_error("PassageOptions.x_end_m", xe_rear, f"beyond the start of the run ({xs0:g} m)")
    rec = max(1, int(opt.record_every))
    nw = train.n_wheels
    outputs = _output_arrays(n_steps, rec, nw, static_P, lev_ends, srt)
    fnlv_prev = np.zeros(train.n_dof)
    # state of the track in the sorted ordering (perturbation from static)
    du_g = np.zeros(nf)
    dv_g = np.zeros(nf)
    da_g = np.zeros(nf)
    fnl_g = np.zeros(nf)
    step = 0
    x_k = xs0
    n_windows = nmax = pmax = 0
    t_fac = t_col = t_run = 0.0
    cols = _Columns(nf)
    slot_buf = np.zeros(0)
    mat_buf = np.zeros(0)
    g2l = np.full(nf, -1, dtype=np.int64)
    stats = outputs[14]
    while step < n_steps:
        if opt.window:
            ranges = _window_ranges(x_k, off, opt, srt.x_sorted)
            x_switch = x_k + opt.shift_m
        else:
            ranges = [(0, nf, -np.inf, np.inf)]
            x_switch = np.inf
        tw = time.perf_counter()
        sel, l_rlo, l_rhi, fac, Uw, MCw, gmap, supports, readers, bal_rows, p = _window_system(
            srt, track, u_s, ref, ranges, g2l)
        n = sel.size
        t_fac += time.perf_counter() - tw
        du, dv, da, fnl = du_g[sel], dv_g[sel], da_g[sel], fnl_g[sel]
        tr = time.perf_counter()
        tc = time.perf_counter()
        cols.add(fac, srt, sel, g2l, ranges, opt)
        t_col += time.perf_counter() - tc
        # unsigned index arrays for the step kernel: numba then skips the negative-index
        # wraparound on every indirect access (2x on the triangular solves)
        fLp, fLi, fLx, fUp, fUi, fUx = fac
        fLp_u, fLi_u, fUp_u, fUi_u = (a.astype(np.uint32) for a in (fLp, fLi, fUp, fUi))
        # the factor by column pairs for the per-step predictor solve (half the scatter chain)
        pLp, pLi, pLv, pL10, _pUp, _pUi, _pUv, _pU01, pD0, pD1 = kn.build_pairs(fLp, fLi, fLx, fUp, fUi, fUx)
        dof_slot = np.full(n, -1, dtype=np.int64)
        if slot_buf.size < N_COLUMN_SLOTS * n:  # one buffer for all windows (rows are zeroed in use)
            slot_buf = np.zeros(N_COLUMN_SLOTS * max(n, 2048))
        slots = slot_buf[:N_COLUMN_SLOTS * n].reshape(N_COLUMN_SLOTS, n)
        out_b = outputs[:12] + (bal_rows,) + outputs[13:]
        mmax = nw + int(supports[3].size)
        if mat_buf.size < 3 * mmax * mmax:  # S, J, J of a group: one buffer for all windows
            mat_buf = np.zeros(3 * (mmax + 64) ** 2)
        try:
            new_step = kn.run_window(
                (step, n_steps, opt.dt_s, float(speed_m_s), xs0, float(x_switch), coef, rec),
                (sel, l_rlo, l_rhi, fLp_u, fLi_u, fLx, fUp_u, fUi_u, fUx, *Uw, *MCw, pLp, pLi, pLv, pL10, pD0,
                 pD1, cols.lo, cols.ptr, cols.end, cols.val, dof_slot, slots, float(opt.column_rtol), gmap,
                 u_s),
                (du, dv, da, fnl), rails_b,
                (vo.Pcat, vo.KWg, vo.wv_lo, vo.wv_hi, vo.qv, uv, vv, av, fnlv_prev, vo.Wg, vo.Gvv, off,
                 vo.wheel_side, ch, vo.vb_lo, vo.vb_hi, vo.wheel_veh, vo.wheel_mate),
                ex_b, supports, readers, out_b,
                st.step_work(n, train.n_dof, nw, int(supports[3].size), int(readers[3].size), N_COLUMN_SLOTS,
                             mat_buf))
        except ValueError as exc:  # the kernel's only raise: compliance-column slots exhausted
            raise SolverError(f"{exc} ({N_COLUMN_SLOTS}); more springs lift off in one step than "
                              "passage.N_COLUMN_SLOTS allows: raise it") from None
        t_run += time.perf_counter() - tr
        if not np.all(np.isfinite(du)) or not np.all(np.isfinite(uv)):
            raise SolverError(f"non-finite state at step {new_step} (t = {new_step * opt.dt_s:.4f} s)")
        du_g[:] = 0.0
        dv_g[:] = 0.0
        da_g[:] = 0.0
        fnl_g[:] = 0.0
        du_g[sel], dv_g[sel], da_g[sel], fnl_g[sel] = du, dv, da, fnl
        step = new_step
        x_k = x_switch
        n_windows += 1
        nmax = max(nmax, n)
        pmax = max(pmax, p)
        if progress is not None:
            progress(step, n_steps)
    timings["windows_setup_s"] = t_fac
    timings["columns_s"] = t_col
    timings["integration_s"] = t_run
    return _result(track, train, opt, speed_m_s, xs0, n_steps, rec, outputs, srt, static_P, stats, timings,
                   time.perf_counter() - T0, n_windows, nmax, pmax, read_points)


def _result(track: TrackModel, train: TrainModel, opt: PassageOptions, speed_m_s: float, xs0: float,
            n_steps: int, rec: int, outputs: tuple[Any, ...], srt: _Sorted, static_P: FloatArray,
            stats: IntArray, timings: dict[str, float], wall: float, n_windows: int, nmax: int, pmax: int,
            read_points: ReadPoints | None) -> PassageResult:
    """The :class:`PassageResult` of the kernel's outputs (the read points split off)."""
    (out_P, out_wr, out_seat, out_bal, out_cf, out_ct, pk_seat_max, pk_seat_min, pk_bal, pk_cf, pk_ct,
     pk_P, _bal_rows, _bal_work, _stats) = outputs
    n_rec = n_steps // rec + 1
    n_seat = srt.n_seat
    seat_s_all = srt.seat_s_all
    conn = track.connections
    t_w = np.asarray(opt.dt_s * np.arange(n_steps + 1), dtype=np.float64)
    out_pt = None if read_points is None else np.ascontiguousarray(out_seat[:, n_seat:])
    static_pt = None if read_points is None else seat_s_all[n_seat:].copy()
    if read_points is not None:
        out_seat, seat_s_all = np.ascontiguousarray(out_seat[:, :n_seat]), seat_s_all[:n_seat].copy()
        pk_seat_max, pk_seat_min = pk_seat_max[:n_seat].copy(), pk_seat_min[:n_seat].copy()
    return PassageResult(
        t_wheel=t_w, x_front=xs0 + speed_m_s * t_w,
        contact_force=out_P, rail_deflection=out_wr,
        t_track=np.asarray(opt.dt_s * rec * np.arange(n_rec), dtype=np.float64),
        seat_displacement=out_seat, ballast_force=out_bal,
        connection_force=out_cf, connection_torque=out_ct,
        peak_seat_max=pk_seat_max, peak_seat_min=pk_seat_min, peak_ballast=pk_bal,
        peak_connection_force=pk_cf, peak_connection_torque=pk_ct, peak_contact=pk_P,
        static_seat=seat_s_all, static_ballast=srt.bal_s, side_keys=srt.side_keys,
        seat_keys=[(str(a), int(b), str(c)) for a, b, c in
                   zip(track.seat_info.line, track.seat_info.bearer, track.seat_info.side, strict=True)],
        joint_bearers=np.asarray(conn.bearer, dtype=np.int64), wheel_labels=train.wheel_labels(),
        wheel_offset_m=train.wheel_offset_m.copy(), static_wheel_load_N=static_P,
        n_dof=int(track.n_dof + train.n_dof), n_dof_window_max=int(nmax + train.n_dof),
        bandwidth_max=int(pmax), n_windows=n_windows, n_steps=n_steps, dt_s=opt.dt_s,
        speed_m_s=float(speed_m_s), wall_s=wall, newton_iterations=int(stats[1]),
        active_set_repeats=int(stats[2]), support_columns=int(stats[3]),
        mean_active_supports=float(stats[4]) / max(n_steps, 1), max_active_supports=int(stats[5]),
        timings=timings, point_displacement=out_pt, static_point=static_pt)
