"""Split (co-simulated) vehicle–track passage: the pieces the ROS nodes call.

The fused solver (:mod:`crossover_twin.core.solver.passage`) integrates train and track as one
system. The node graph splits it in two, as a multibody code driving an FE track does
(thesis §2.3.3), and iterates between the halves:

* :class:`VehicleSide` (node ``vehicle_contact``) runs the train with Hertz contacts on an
  EQUIVALENT track built from the TrackState alone (:func:`equivalent_track_model`: a plain
  discretely supported track with one sleeper per seat position and its trackbed springs
  fitted so that its composite stiffness equals the TrackState's at every seat), with the
  fused solver. It produces the wheel–rail force histories.
* :class:`TrackSide` (node ``track_simulator``) integrates the DETAILED track (the
  :class:`~crossover_twin.core.track.model.TrackModel`, nonlinear trackbed supports solved
  exactly per step) under the prescribed moving wheel forces. It returns the rail deflection
  under each wheel and the bearer displacement under each rail seat.
* The coupling iteration (:meth:`VehicleSide.update`): the mismatch ``Δ`` between the detailed
  and the equivalent rail deflection under the wheels (for the same forces) becomes each wheel's
  own extra vertical trajectory along x (:meth:`VehicleSide.target_correction`: the wheel's Δ
  interpolated along its own path, optionally smoothed along x with a Gaussian of
  ``CosimOptions.smoothing_m``, the common start level removed; the fused solver reads it as a
  per-wheel excitation table, ``Excitation.per_wheel``) and the train is run again. The
  correction is SET to that target (relaxed: ``coupling`` / ``relaxation``), not accumulated.
  The residual of iteration i is the interface mismatch of its forces
  (:func:`interface_residual`): the detailed track's rail deflection under the wheels for
  ``P_i`` against the rail the wheels ran on in the vehicle side (the equivalent's deflection
  plus the correction), ``max|e| / max|w − w_start|`` over all samples and wheels; it is zero
  only when the two halves agree. Iteration i is the passage's result when that residual AND the
  force change ``max|P_i − P_(i−1)| / max|P_i|`` are below ``tolerance``.

  At the fixed point every wheel runs on the detailed track's rail under it, so the interface
  residual falls to zero whatever the equivalent track is; the equivalent only sets how fast
  the iteration gets there. One correction per rail (the wheels of a rail averaged) could not
  carry the wheel-to-wheel differences of ``Δ`` at one x — the leading wheel's impact at the
  nose is not the trailing one's, the cess wheels feel the 6ft impact through the jointed
  bearers —, and its residual levelled off at 0.4 % on the crossover crop, 1.4 % with the
  S&C trajectories and 1.2 % on the whole site with them, above the 1 % tolerance. The force
  change alone is no measure of agreement: such a stalled iteration repeats its forces to
  float32 precision while the interface still differs.

Why not a single-DOF equivalent track under each wheel: the contact (≈1.2e9 N/m linearised)
is far stiffer than the track, so a displacement-driven vehicle amplifies any mismatch of
the track receptance by ``k_H (H_detailed − H_eq) / (1 + k_H (Y_vehicle + H_eq))``; for a
mass–spring–damper this exceeds 1 at the P2 and high frequencies for every mass and damping
tried (docs/journal/decisions-2026.md, "ROS twin"), and the iteration diverged. A beam on discrete
supports shares the high-frequency receptance of the detailed track (same rails and pads),
so the mismatch — and the gain — stay small. With the plain-beam equivalent the part left at
the sleeper-passing frequency (next to the wheel-on-track resonance) made the iteration
diverge unless the correction was smoothed along x; the site equivalent (below) and IQN-ILS
converge without smoothing, and agree better with the fused solver that way (measured: the
crossover crop without and with the S&C trajectories and the whole site with them, forces
1.5–1.8 % of the peak from the fused solver's against 2.8–3.4 % with 0.4 m smoothing; the
interface residual's floor with one correction per rail 0.4 / 1.4 / 1.2 % against
0.6 / 2.6 / 2.3 %). A passage whose forces stop changing while the residual stays above the
tolerance ends stalled, reported not converged (:attr:`VehicleSide.stalled`).

The vehicle side is reduced to the track under its axles: it integrates the equivalent track
only within ``CosimOptions.vehicle_margin_m`` (3 m) of each bogie's wheels
(``vehicle_sub_windows``; the fused solver keeps 5 m beyond the outermost wheels), the
truncation being one more difference the correction absorbs. Measured (docs/journal/
decisions-2026.md "Split coupling per wheel"; Manchester, 40 m/s, dt 0.2 ms), whole default site:
the vehicle run 0.26 s CPU against 0.37 s with the full window (fused solver 0.40 s); the first
guess's interface residual 4.2 % against 2.4 %, the passage converged after 3 updates in both,
to the same forces. Below 3 m the window's moves (its edge jumps to the static state) give
force transients the correction has to carry (2 m: 51 % of the peak in the first guess); a
coarser equivalent (1 rail element per span, or rigid sleepers) costs more iterations than its
cheaper runs save (crop with S&C: 5 instead of 3; rigid sleepers did not converge in 6). The
fused kernel's cost per step has a floor of ~8 µs (17 234 steps: 0.14 s CPU with a 1 m
window), so a run on the whole site does not get below ~0.15 s this way.

A passage of the same train at the same speed as an earlier one may start from where that one
ended (:meth:`VehicleSide.warm_start`, ``first_guess(warm)``): on an unchanged track it
converges on its first guess (one run of each half); on a changed one the old correction is
still the better start.

Measured (tests test_cosim.py, test_cosim_crossover.py, test_cosim_sandc.py; bench
bench/bench_twin.py ``split_vs_fused``): plain test track and the crossover part of the default
site (x 30–60 m: long bearers, nose, Up line), without and with the S&C trajectories, and the
whole site with them converge in 1–3 updates (residual ≤ 0.2 %) and agree with the fused
solver within the issue's 2 % (bearer displacement) and 5 % (contact force).

With the S&C wheel trajectories (test_cosim_sandc.py, docs/journal/decisions-2026.md "Split
coupling with S&C"): the equivalent track takes the SITE (``site`` / ``site_detail`` of
:func:`equivalent_track_model`; ``cosimulate`` passes the track's layout by default,
vehicle_contact its ``site`` parameter): the running-rail sections with their zone factors,
the line's bearers as on site (jointed long bearers with their other-line part) and the
diverging rails, the trackbed fitted to the TrackState. The nose impact force depends on the
rail mass and bending stiffness under the wheel (the cast crossing is 1.6–3× the 56E1 mass):
on plain 56E1 rails the first guess was −26 % on the peak contact force, and a smoothed
correction cannot carry an impact. The cess wheels' response to
the 6ft impact needs the cess–6ft cross-compliance of the jointed bearers, which rigid
sleepers with a spring under each rail do not have (with one correction per rail, per-seat
errors up to 12 % of the peak with the sections alone; with the per-wheel correction the
rigid-sleeper equivalent did not converge in 6 updates on the crop). Measured with the default
``site_detail="line"`` and the per-wheel correction: crop 30–60 m +0.03 % (peak bearer
displacement) / +0.03 % (peak contact force), per seat ≤ 0.45 % of the peak; whole default
site −0.00 % / −0.19 %, per seat ≤ 0.33 %; both converged after 3 updates (one correction per
rail: −0.56 % / −0.32 %, 1.8 % and −0.03 % / −0.53 %, 1.9 %, stalled).
The DegradationState's weld dips are not in the graph's excitation (vehicle_contact sees
only the TrackState).

Conventions are those of the fused solver: SI units, vertical displacement positive
DOWNWARDS, HHT-α with the same coefficients, wheel positions ``x_j(t) = x_front0 + v t − off_j``,
the train starting in static equilibrium on the rigid run-in at the level of the rail ends,
the two running-rail end nodes held at their static position, a wheel off the running rails
on the rigid run-in / run-out (rail at the end level). Only forward runs on the Down line are
supported (as in the fused solver).

Everything here is arrays in, arrays out; the nodes convert messages
(:mod:`crossover_twin.nodes.conversions`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, NamedTuple

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numba import njit
from numpy.typing import NDArray

from crossover_twin.core.contact import HertzContact
from crossover_twin.core.excitation import Excitation, make_wheel_excitation
from crossover_twin.core.layout import Bearer, RailSection, RailSpec, SiteLayout, TrackParams
from crossover_twin.core.solver import _cosim_kernels as ck
from crossover_twin.core.solver.static import StaticSolver, solve_gravity
from crossover_twin.core.track.assembly import build_track
from crossover_twin.core.track.beam import clamped_compliance_nb
from crossover_twin.core.track.model import ReadPoints, TrackModel, rail_element_at_nb, rail_interp_nb
from crossover_twin.core.vehicle.model import TrainModel
from crossover_twin.errors import SolverError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

SITE_DETAILS = ("rails", "joints", "line")
"""How much of the site the equivalent track takes (:func:`equivalent_track_model`)."""

RAIL_SIDES = ("cess", "6ft")
"""Running-rail index of a wheel side: 0 = cess, 1 = 6ft (as ``TrainModel.wheel_side``)."""


# ----------------------------------------------------------------------------------------------
# options and records
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CosimOptions:
    """Numerical options of the split passage (defaults: see docs/journal/decisions-2026.md, "ROS twin")."""

    dt_s: float = 1.0e-4
    """Time step [s] of both halves; e.g. 1e-4 s (as the fused solver)."""
    alpha: float = -0.05
    """HHT-α parameter, −1/3 ≤ α ≤ 0 [-]; −0.05 as the fused solver."""
    record_every: int = 10
    """Bearer motion is kept every this many steps [-]; 10 × 0.1 ms = 1 kHz (the MEMS emulator
    needs ≥ 800 Hz)."""
    max_iterations: int = 6
    """Coupling iterations after the first guess [-]; e.g. 6."""
    tolerance: float = 1.0e-2
    """Converged when the interface residual (:func:`interface_residual`) and the force change
    ``max|ΔP| / max|P|`` of an iterate are both below this [-]; e.g. 0.01."""
    coupling: str = "iqn-ils"
    """Update of the deflection correction (:meth:`VehicleSide.update`): "iqn-ils"
    (interface quasi-Newton, least squares), "aitken" or "fixed" (constant relaxation)."""
    smoothing_m: float = 0.0
    """Standard deviation [m] of the Gaussian smoothing of the deflection correction along x
    (0 = none, the default); e.g. 0.4 m keeps wavelengths above ~3 m (70 % at 3 m, 97 % at
    10 m) and removes the sleeper-passing part (≤ 1 % at 0.75 m), which a plain-beam
    equivalent needs (its sleeper-passing mismatch, fed back through the stiff contact next
    to the wheel-on-track resonance, made the iteration diverge on the crossover:
    docs/journal/decisions-2026.md, "ROS twin"). With the site equivalent and IQN-ILS no
    smoothing converges and halves the difference to the fused solver (module docstring)."""
    relaxation: float = 0.5
    """Relaxation factor ω of the first correction update (every update for "fixed"),
    0 < ω ≤ 1 [-]; e.g. 0.5."""
    contact: HertzContact = field(default_factory=HertzContact)
    """Rail side of the Hertz contact (crown radius etc.); the wheel radius is the vehicle's."""
    vehicle_margin_m: float = 3.0
    """Equivalent track the vehicle side integrates beyond the wheels [m] (its moving window,
    ``PassageOptions.margin_m``); e.g. 5 m."""
    vehicle_sub_windows: bool = True
    """The vehicle side's window is one range per bogie (``PassageOptions.sub_windows``)."""
    vehicle_shift_m: float = 3.0
    """Distance the train runs before the vehicle side's window moves [m]; e.g. 3 m."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt_s) and 0.0 < self.dt_s <= 1e-2):
            raise SolverError(f"dt_s = {self.dt_s} is not allowed (allowed: 0 < dt_s <= 0.01 s)")
        if not -1.0 / 3.0 <= self.alpha <= 0.0:
            raise SolverError(f"alpha = {self.alpha} is not allowed (allowed: -1/3 to 0)")
        if not 1 <= self.record_every <= 1000:
            raise SolverError(f"record_every = {self.record_every} is not allowed (allowed: 1 to 1000)")
        if not 0 <= self.max_iterations <= 100:
            raise SolverError(f"max_iterations = {self.max_iterations} is not allowed (allowed: 0 to 100)")
        if not (math.isfinite(self.smoothing_m) and 0.0 <= self.smoothing_m <= 100.0):
            raise SolverError(f"smoothing_m = {self.smoothing_m} is not allowed (allowed: 0 to 100 m)")
        if self.coupling not in ("iqn-ils", "aitken", "fixed"):
            raise SolverError(f"coupling = {self.coupling!r} is not allowed "
                              "(allowed: iqn-ils, aitken, fixed)")
        if not (math.isfinite(self.relaxation) and 0.0 < self.relaxation <= 1.0):
            raise SolverError(f"relaxation = {self.relaxation} is not allowed (allowed: 0 < relaxation <= 1)")
        if not (math.isfinite(self.tolerance) and 0.0 < self.tolerance < 1.0):
            raise SolverError(f"tolerance = {self.tolerance} is not allowed (allowed: 0 < tolerance < 1)")
        if not (math.isfinite(self.vehicle_margin_m) and 0.5 <= self.vehicle_margin_m <= 50.0):
            raise SolverError(f"vehicle_margin_m = {self.vehicle_margin_m} is not allowed "
                              "(allowed: 0.5 to 50 m)")
        if not (math.isfinite(self.vehicle_shift_m) and 0.1 <= self.vehicle_shift_m <= 50.0):
            raise SolverError(f"vehicle_shift_m = {self.vehicle_shift_m} is not allowed "
                              "(allowed: 0.1 to 50 m)")

    def scheme(self) -> FloatArray:
        """[a0, a1, a2, a3, a4, a5, α, γ, β] of HHT-α (the fused solver's coefficients)."""
        a = self.alpha
        gamma = 0.5 - a
        beta = 0.25 * (1.0 - a) ** 2
        dt = self.dt_s
        return np.array(
            [
                1.0 / (beta * dt * dt),
                gamma / (beta * dt),
                1.0 / (beta * dt),
                0.5 / beta - 1.0,
                gamma / beta - 1.0,
                dt * (0.5 * gamma / beta - 1.0),
                a,
                gamma,
                beta,
            ]
        )


@dataclass(frozen=True)
class EquivalentTrack:
    """Composite stiffness along each running rail of one line (from ``TrackState``).

    ``x[r]`` (m) sorted rail-seat positions of running rail r (0 cess, 1 6ft), ``k[r]`` (N/m)
    the composite stiffness there (100 kN on the rail above the bearer; e.g. 6e7 = 60 kN/mm).
    Between seats the COMPLIANCE 1/k is interpolated linearly (k = inf, a held rail, is a zero
    compliance); outside ``[x[r][0], x[r][-1]]`` the wheel is on the rigid run-in / run-out.
    """

    x: tuple[FloatArray, FloatArray]
    k: tuple[FloatArray, FloatArray]
    line: str = "down"

    def __post_init__(self) -> None:
        for r in (0, 1):
            xr, kr = self.x[r], self.k[r]
            if xr.size < 2 or xr.size != kr.size:
                raise SolverError(
                    f"equivalent track: rail {RAIL_SIDES[r]} needs at least two seats "
                    f"with a stiffness each (got {xr.size} positions, {kr.size} values)"
                )
            if not (np.all(~np.isnan(kr)) and np.all(kr > 0.0)):
                raise SolverError(
                    f"equivalent track: composite stiffness of rail {RAIL_SIDES[r]} must "
                    "be > 0 N/m (inf = rail held)"
                )
            if np.any(np.diff(xr) <= 0.0):
                raise SolverError(f"equivalent track: seat positions of rail {RAIL_SIDES[r]} must increase")

    @classmethod
    def from_seats(
        cls,
        line: NDArray[np.str_] | list[str],
        side: NDArray[np.str_] | list[str],
        x: FloatArray,
        k: FloatArray,
        which: str = "down",
    ) -> EquivalentTrack:
        """From parallel per-seat arrays (the TrackState fields); duplicates at one x are averaged."""
        la, sa = np.asarray(line), np.asarray(side)
        xa, ka = np.asarray(x, dtype=np.float64), np.asarray(k, dtype=np.float64)
        xs: list[FloatArray] = []
        ks: list[FloatArray] = []
        for s in RAIL_SIDES:
            m = (la == which) & (sa == s) & np.isfinite(xa) & ~np.isnan(ka)
            ux, inv = np.unique(xa[m], return_inverse=True)
            kk = np.bincount(inv, weights=ka[m], minlength=ux.size) / np.maximum(
                np.bincount(inv, minlength=ux.size), 1
            )
            xs.append(np.asarray(ux, dtype=np.float64))
            ks.append(np.asarray(kk, dtype=np.float64))
        return cls((xs[0], xs[1]), (ks[0], ks[1]), which)

    def k_at(self, x: float, rail: int) -> float:
        """Composite stiffness (N/m) at x on rail 0/1; inf off the rail (rigid run-in)."""
        xr = self.x[rail]
        if x < xr[0] or x > xr[-1]:
            return math.inf
        with np.errstate(divide="ignore"):
            c = float(np.interp(x, xr, 1.0 / self.k[rail]))
        return math.inf if c <= 0.0 else 1.0 / c

    @property
    def x_range(self) -> tuple[float, float]:
        """(start, end) [m] of the part of the line both running rails are supported on."""
        return (float(max(self.x[0][0], self.x[1][0])), float(min(self.x[0][-1], self.x[1][-1])))


@dataclass(frozen=True)
class MovingForces:
    """Wheel–rail forces of one passage and coupling iteration (a ``WheelRailForces``).

    Sample k is at time ``t0_s + k dt_s``; wheel j is then at ``x0_m[j] + direction · v · k dt_s``.
    """

    dt_s: float
    """Sample interval [s]; e.g. 1e-4."""
    speed_m_s: float
    """Train speed [m/s]; e.g. 50."""
    x0_m: FloatArray
    """(n_wheels,) wheel positions at sample 0 [m]."""
    side: IntArray
    """(n_wheels,) running rail 0 cess / 1 6ft."""
    force_n: FloatArray
    """(n_samples, n_wheels) contact force [N, + pressing the rail down]; e.g. 85e3."""
    iteration: int = 0
    """Coupling iteration that produced it (0 = first guess on the equivalent track)."""
    residual: float = math.nan
    """Interface residual [-] (:func:`interface_residual`): of these forces once the detailed
    track has answered them (the passage's result); of the iteration before, whose mismatch
    this one corrects, while the iteration is under way; NaN for the first guess."""
    direction: int = 1
    """+1 towards +x (only +1 is supported)."""
    line: str = "down"
    t0_s: float = 0.0
    """Time of sample 0 after the passage's stamp [s]."""

    @property
    def n_samples(self) -> int:
        return int(self.force_n.shape[0])

    @property
    def n_wheels(self) -> int:
        return int(self.force_n.shape[1])

    def positions(self) -> FloatArray:
        """(n_samples, n_wheels) wheel positions [m]."""
        k = np.arange(self.n_samples, dtype=np.float64)[:, None]
        return np.asarray(
            self.x0_m[None, :] + self.direction * self.speed_m_s * self.dt_s * k, dtype=np.float64
        )


@dataclass(frozen=True)
class TrackResponse:
    """The detailed track's answer to one :class:`MovingForces` (RailDeflection + BearerMotion)."""

    rail_deflection_m: FloatArray
    """(n_samples, n_wheels) rail displacement under each wheel [m, down], static sag included;
    same time base as the forces."""
    seat_displacement_m: FloatArray
    """(n_rec, n_seat) bearer displacement under each rail seat [m, down] (``TrackModel.seat``
    rows, labels in ``seat_info``); row i at time ``i · dt_track_s``."""
    dt_track_s: float
    """Interval of the seat histories [s]; e.g. 1e-3."""
    iteration: int
    """Iteration of the forces that produced it."""
    n_active_set_changes: int = 0
    """Steps on which a trackbed spring left (or joined) the static contact set."""
    wall_s: float = 0.0
    point_displacement_m: FloatArray | None = None
    """(n_rec, n_points) bearer displacement at the track side's ``read_points`` [m, down]
    (e.g. where each logger is glued: ``TrackModel.sensor_points``), same rows as the seats';
    None when it has none."""


@dataclass(frozen=True)
class SeatStiffness:
    """Composite stiffness per rail seat (the content of a TrackState), SI units."""

    line: NDArray[np.str_]
    """(n_seat,) down|up."""
    bearer: IntArray
    """(n_seat,) bearer number."""
    side: NDArray[np.str_]
    """(n_seat,) cess|6ft."""
    x: FloatArray
    """(n_seat,) seat position along x [m]."""
    y: FloatArray
    """(n_seat,) lateral offset [m], + towards the 6ft."""
    k: FloatArray
    """(n_seat,) composite stiffness [N/m]; e.g. 7e7; inf where the rail node is held."""
    rail: FloatArray
    """(n_seat,) rail displacement increase under the load [m, down]; e.g. 1.4e-3."""
    bearer_disp: FloatArray
    """(n_seat,) bearer displacement increase under the seat [m, down]; e.g. 1.0e-3."""
    load_n: float = 100e3
    """The load [N]."""

    def equivalent(self, line: str = "down") -> EquivalentTrack:
        return EquivalentTrack.from_seats(self.line, self.side, self.x, self.k, line)


# ----------------------------------------------------------------------------------------------
# the detailed track under prescribed moving forces
# ----------------------------------------------------------------------------------------------


@njit(cache=True)
def _wheel_interp_nb(
    xw: FloatArray,
    xn: FloatArray,
    w_dof: IntArray,
    t_dof: IntArray,
    L: FloatArray,
    phi: FloatArray,
    EI: FloatArray,
    kGA: FloatArray,
    dofs: IntArray,
    N: FloatArray,
    cloc: FloatArray,
    on: NDArray[np.bool_],
) -> None:
    """Interpolation of every sample of one wheel: DOFs, weights, in-element compliance, on-rail."""
    d4 = np.empty(4, np.int64)
    n4 = np.empty(4)
    x_lo = xn[0]
    x_hi = xn[xn.shape[0] - 1]
    for k in range(xw.shape[0]):
        x = xw[k]
        if x < x_lo or x > x_hi:
            on[k] = False
            for a in range(4):
                dofs[k, a] = 0
                N[k, a] = 0.0
            cloc[k] = 0.0
            continue
        on[k] = True
        e = rail_interp_nb(x, xn, w_dof, t_dof, L, phi, d4, n4)
        for a in range(4):
            dofs[k, a] = d4[a]
            N[k, a] = n4[a]
        e = rail_element_at_nb(x, xn)
        xi = (x - xn[e]) / L[e]
        cloc[k] = clamped_compliance_nb(xi, L[e], EI[e], kGA[e])


class _TrackWindow(NamedTuple):
    """One window of the track side (the fused solver's :func:`~.passage._window_system`) as
    :func:`~._cosim_kernels.track_window_nb` takes it: ``sel`` the sorted index of each local
    DOF, the ``window`` bundle (without the sorted → local map the kernel takes last, filled
    in per use), the ``supports`` and ``readers`` bundles, and the global number of each of
    its springs (``srows``)."""

    sel: IntArray
    window: tuple[Any, ...]
    supports: tuple[Any, ...]
    readers: tuple[Any, ...]
    srows: IntArray


class TrackSide:
    """The detailed track of one site (and degradation) under prescribed moving wheel forces.

    Build once per TrackModel (a static solve under gravity with the exact active set);
    :meth:`respond` then integrates a passage with HHT-α. The track is integrated on the fused
    solver's moving window (``window``, default True: the track within ``margin_m`` of the
    outermost wheels plus the shift length, :class:`~.passage.PassageOptions` defaults; the
    rest at its static state), so the track side and :func:`~.passage.simulate_passage`
    make the same truncation; ``window=False`` integrates the whole track as one window.
    Each window's effective stiffness, with the trackbed springs in their static contact
    state, is factorised once (sparse LDLᵀ in the along-x ordering, ``_window_system``) and
    kept for the next passage (up to ``max_cache`` windows, the oldest dropped); the springs
    whose contact state differs from the static one are a low-rank change of that factor
    (:mod:`~.lowrank`), and the contact set is iterated per step until the corrected state
    confirms it, so the trackbed springs obey their laws exactly at every step.
    """

    def __init__(self, track: TrackModel, options: CosimOptions | None = None, max_cache: int = 64,
                 read_points: ReadPoints | None = None, window: bool = True) -> None:
        """``read_points``: also record the bearer displacement at these points (their rows
        over the track's DOFs, e.g. ``track.sensor_points(layout)``), as ``simulate_passage``
        does with its ``read_points``."""
        from crossover_twin.core.solver.passage import PassageOptions

        self.track = track
        self.read_points = read_points
        self.opt = options or CosimOptions()
        self.window = bool(window)
        g = solve_gravity(track, StaticSolver(track))
        self.u_static = np.asarray(g.u, dtype=np.float64)
        sup = track.supports
        self._ref = np.asarray(g.active, dtype=bool)
        rails = [track.rails[n] for n in track.running_rails]
        self._rails = rails
        fixed = np.zeros(track.n_dof, dtype=bool)
        for r in rails:
            for nd in (0, -1):
                fixed[r.w_dof[nd]] = True
                fixed[r.t_dof[nd]] = True
        self._free = np.nonzero(~fixed)[0]
        nf = self._free.size
        self._pos = np.full(track.n_dof, -1, dtype=np.int64)
        self._pos[self._free] = np.arange(nf)
        P = sp.csr_matrix((np.ones(nf), (np.arange(nf), self._free)), shape=(nf, track.n_dof))
        self._Kl = (P @ track.K @ P.T).tocsr()
        self._B = (sup.B @ P.T).tocsr()
        self._Bt = self._B.T.tocsr()
        self._k = sup.k.astype(np.float64)
        self._popt = PassageOptions(dt_s=self.opt.dt_s, alpha=self.opt.alpha,
                                    record_every=self.opt.record_every, window=self.window)
        self._sorted: Any = None
        self._n_seat = int(track.seat.shape[0])
        self._max_cache = max(1, int(max_cache))
        self._windows: dict[tuple[int, ...], _TrackWindow] = {}
        self.n_factorisations = 0
        """Window factors computed so far (a cached window is factorised once)."""
        self.n_contact_cycles = 0
        self._path: tuple[tuple[Any, ...], tuple[IntArray, FloatArray, FloatArray, FloatArray]] | None = None
        self.lev_ends = np.array(
            [[float(self.u_static[r.w_dof[0]]), float(self.u_static[r.w_dof[-1]])] for r in rails]
        )
        """(2, 2) rail level [m, down] at the start and end of running rails 0 (cess) and 1 (6ft)."""

    @property
    def _srt(self) -> Any:
        """The track in the fused solver's along-x ordering (``passage._sorted_system``), made on
        first use: a track side built only for its static answers (``composite_stiffness``)
        does not need it."""
        if self._sorted is None:
            from crossover_twin.core.solver.passage import _sorted_system

            self._sorted = _sorted_system(self.track, self._popt, self._rails, self.u_static,
                                          self._ref.astype(np.int64), self.read_points)
        return self._sorted

    @property
    def x_range(self) -> tuple[float, float]:
        """(start, end) [m] of the running rails (both)."""
        return (max(r.x_min for r in self._rails), min(r.x_max for r in self._rails))

    def start_level(self) -> float:
        """Mean rail level at the start of the running rails [m, down] (where the train stands)."""
        return float(np.mean(self.lev_ends[:, 0]))

    def composite_stiffness(self, load_n: float = 100e3) -> SeatStiffness:
        """Composite stiffness of the model this track side integrates, per rail seat.

        100 kN (``load_n``) on the rail above each seat, linear supports in the gravity contact
        set, running-rail end nodes held (as in the integration): ``k = load / Δw_rail``.
        Away from the ends it equals the static composite stiffness of the site; at a seat
        whose rail node is held it is ``inf``. This is what ``track_simulator`` publishes as
        TrackState, so the vehicle's equivalent track matches the detailed one near the ends.
        """
        lu = self._static_lu()
        R = self.track.rail_seat.tocsr()
        rail_dof = R.indices[R.indptr[:-1]]
        S = self.track.seat
        n_seat = rail_dof.size
        loc = self._pos[rail_dof]
        rows = np.nonzero(loc >= 0)[0]
        F = np.zeros((self._free.size, rows.size))
        F[loc[rows], np.arange(rows.size)] = load_n
        dU = np.zeros((self.track.n_dof, rows.size))
        if rows.size:
            dU[self._free] = lu.solve(F)
        rail = np.zeros(n_seat)
        bear = np.zeros(n_seat)
        rail[rows] = dU[rail_dof[rows], np.arange(rows.size)]
        Sd = S[rows] @ dU
        bear[rows] = Sd[np.arange(rows.size), np.arange(rows.size)]
        with np.errstate(divide="ignore"):
            k = np.where(rail > 0.0, load_n / np.where(rail > 0.0, rail, 1.0), math.inf)
        si = self.track.seat_info
        return SeatStiffness(
            np.asarray(si.line),
            np.asarray(si.bearer, dtype=np.int64),
            np.asarray(si.side),
            np.asarray(si.x, dtype=np.float64),
            np.asarray(si.y, dtype=np.float64),
            np.asarray(k, dtype=np.float64),
            rail,
            bear,
            load_n,
        )

    def _static_lu(self) -> spla.SuperLU:
        """LU of the static stiffness with the linear supports of the gravity contact set (the
        running-rail end nodes held): the factor both static responses below solve with."""
        ka = np.where(self._ref, self._k, 0.0)
        Ks = (self._Kl + self._Bt @ sp.diags(ka) @ self._B).tocsc()
        try:
            return spla.splu(Ks, permc_spec="COLAMD")
        except RuntimeError as exc:
            raise SolverError(f"static track stiffness is singular ({exc})") from None

    def rail_static_response(self, rail: int, x: float, load_n: float = 100e3) -> FloatArray:
        """(2,) static displacement increase [m, down] of running rails 0 (cess) and 1 (6ft) at
        their nodes nearest ``x`` under ``load_n`` [N] on rail ``rail`` there (linear supports
        in the gravity contact set, rail ends held, as :meth:`composite_stiffness`). Entry
        ``1 - rail`` is the cess–6ft cross-compliance times the load; e.g. (0.12e-3, 1.36e-3)
        for 100 kN on the 6ft rail at the default site's nose."""
        if rail not in (0, 1):
            raise SolverError(f"rail = {rail} is not allowed (allowed: 0 cess, 1 6ft)")
        lu = self._static_lu()
        nodes = [int(np.argmin(np.abs(r.x - x))) for r in self._rails]
        F = np.zeros(self._free.size)
        i = int(self._pos[self._rails[rail].w_dof[nodes[rail]]])
        if i < 0:
            raise SolverError(f"the {RAIL_SIDES[rail]} rail node nearest x = {x} m is held (a rail end)")
        F[i] = load_n
        u = np.zeros(self.track.n_dof)
        u[self._free] = lu.solve(F)
        return np.array([u[r.w_dof[n]] for r, n in zip(self._rails, nodes, strict=True)], dtype=np.float64)

    def _window(self, ranges: list[tuple[int, int, float, float]], g2l: IntArray) -> _TrackWindow:
        """The window of the index ranges ``ranges`` (``g2l``: sorted → local, filled in),
        built with the fused solver's window rule and factor, cached by its ranges."""
        from crossover_twin.core.solver import _kernels as kn
        from crossover_twin.core.solver.passage import _rows_in, _window_system

        key = tuple(v for a, b, _, _ in ranges for v in (a, b))
        kept = self._windows.get(key)
        if kept is not None:
            g2l[:] = -1
            g2l[kept.sel] = np.arange(kept.sel.size)
            return kept
        srt = self._srt
        sel, _lo, _hi, fac, Uw, MCw, _gmap, sup_b, readers, _bal, _p = _window_system(
            srt, self.track, self.u_static, self._ref.astype(np.int64), ranges, g2l)
        fLp, fLi, fLx, fUp, fUi, fUx = fac
        pLp, pLi, pLv, pL10, _a, _b, _c, _d, pD0, pD1 = kn.build_pairs(fLp, fLi, fLx, fUp, fUi, fUx)
        sp_lo, sp_hi = srt.sp_span
        srows = _rows_in(sp_lo, sp_hi, g2l).astype(np.int64)
        win = _TrackWindow(
            sel,
            (fLp, fLi, fLx, fUp, fUi, fUx, pLp, pLi, pLv, pL10, pD0, pD1, *Uw, *MCw),
            (*sup_b[:9], sup_b[10], sup_b[11], srows),
            readers[:5],
            srows,
        )
        self.n_factorisations += 1
        if len(self._windows) >= self._max_cache:
            self._windows.pop(next(iter(self._windows)))
        self._windows[key] = win
        return win

    def _paths(self, forces: MovingForces) -> tuple[IntArray, FloatArray, FloatArray, FloatArray]:
        """The wheels' paths over the running rails for the positions of ``forces`` (kept for
        the next call with the same positions: the iterations of one passage): each sample's
        rail DOFs in the sorted numbering (n_samples, n_wheels, 4; 0 where unused), their
        interpolation weights (0 off the rails and on a held end node), the in-element
        compliance [m/N] and the static rail level under the wheel [m, down] (the end level off
        the rails), (n_samples, n_wheels)."""
        key = (forces.x0_m.tobytes(), np.asarray(forces.side).tobytes(), float(forces.speed_m_s),
               float(forces.dt_s), forces.n_samples)
        if self._path is not None and self._path[0] == key:
            return self._path[1]
        ns1, nw = forces.n_samples, forces.n_wheels
        xw = forces.positions()
        dofs = np.zeros((ns1, nw, 4), dtype=np.int64)
        Nw = np.zeros((ns1, nw, 4))
        cloc = np.zeros((ns1, nw))
        on = np.zeros((ns1, nw), dtype=bool)
        for j in range(nw):
            r = self._rails[int(forces.side[j])]
            d_j = np.zeros((ns1, 4), dtype=np.int64)
            n_j = np.zeros((ns1, 4))
            c_j = np.zeros(ns1)
            o_j = np.zeros(ns1, dtype=np.bool_)
            _wheel_interp_nb(
                np.ascontiguousarray(xw[:, j]),
                r.x,
                r.w_dof,
                r.t_dof,
                r.L,
                r.phi,
                np.asarray(r.EI, np.float64),
                np.asarray(r.kGA, np.float64),
                d_j,
                n_j,
                c_j,
                o_j,
            )
            dofs[:, j], Nw[:, j], cloc[:, j], on[:, j] = d_j, n_j, c_j, o_j
        loc = self._srt.pos[dofs]  # sorted index, or -1 on a held end node
        level = np.einsum("kja,kja->kj", Nw, self.u_static[dofs])
        for j in range(nw):
            ri = int(forces.side[j])
            off_rail = ~on[:, j]
            before = xw[:, j] < self._rails[ri].x_min
            level[off_rail & before, j] = self.lev_ends[ri, 0]
            level[off_rail & ~before, j] = self.lev_ends[ri, 1]
        on_w = on[:, :, None] & (loc >= 0)
        path = (np.ascontiguousarray(np.where(on_w, loc, 0), dtype=np.int64),
                np.ascontiguousarray(np.where(on_w, Nw, 0.0)), cloc, level)
        self._path = (key, path)
        return path

    def respond(self, forces: MovingForces, x_front0_m: float | None = None) -> TrackResponse:
        """Integrate the track under ``forces`` (its dt must equal the options' dt).

        Window after window (the fused solver's ranges for these wheel positions), each in the
        numba kernel :func:`~._cosim_kernels.track_window_nb`; the state is carried over DOF by
        DOF, a spring leaving the window returns to its static state. The window moves each
        time the front passes another ``shift_m``, counted from ``x_front0_m`` [m] at sample 0
        (default: the first wheel; ``simulate_passage`` counts from the train's front, which
        can move a window's switch by one step where the sums round differently)."""
        import time

        from crossover_twin.core.solver.passage import N_COLUMN_SLOTS, _window_ranges

        T0 = time.perf_counter()
        if forces.direction != 1:
            raise SolverError(
                f"direction = {forces.direction} is not supported (allowed: 1, forward on the Down line)"
            )
        if abs(forces.dt_s - self.opt.dt_s) > 1e-9 * self.opt.dt_s:
            raise SolverError(f"forces dt_s = {forces.dt_s} differs from the track's dt_s = {self.opt.dt_s}")
        Pw = np.asarray(forces.force_n, dtype=np.float64)
        if Pw.ndim != 2 or Pw.shape[0] < 2 or not np.all(np.isfinite(Pw)):
            raise SolverError("wheel-rail forces must be a finite (n_samples >= 2, n_wheels) array")
        ns1, nw = Pw.shape
        n_steps = ns1 - 1
        srt = self._srt
        nf = srt.order.size
        loc, wN, cloc, base = self._paths(forces)
        # rail level under each wheel at rest: the static sag plus the in-element compliance
        # under the wheel's own force (the end level off the rails)
        base = base + cloc * Pw
        loads = (loc, np.ascontiguousarray(wN * Pw[:, :, None]), wN, np.ascontiguousarray(base))

        c = self.opt.scheme()
        dt = self.opt.dt_s
        rec = int(self.opt.record_every)
        n_rec = n_steps // rec + 1
        seat_out = np.tile(srt.seat_s_all, (n_rec, 1))
        defl = np.empty((ns1, nw))
        defl[0] = base[0]
        du_g, dv_g, da_g = (np.zeros(nf) for _ in range(3))
        act_g = self._ref.copy()
        e_g = np.zeros(self._ref.size)
        counts = np.zeros(3, dtype=np.int64)
        g2l = np.full(nf, -1, dtype=np.int64)
        front0 = float(np.max(forces.x0_m)) if x_front0_m is None else float(x_front0_m)
        if not (math.isfinite(front0) and front0 >= float(np.max(forces.x0_m))):
            raise SolverError(f"x_front0_m = {front0} is not allowed (allowed: finite, >= the first wheel's "
                              f"x {float(np.max(forces.x0_m)):g} m)")
        off = front0 - np.asarray(forces.x0_m, dtype=np.float64)
        popt = self._popt
        speed = float(forces.speed_m_s)
        slot_buf = np.zeros(0)
        k = 0
        x_k = front0
        while k < n_steps:
            if self.window:
                ranges = _window_ranges(x_k, off, popt, srt.x_sorted)
                x_switch = x_k + popt.shift_m
            else:
                ranges = [(0, nf, -np.inf, np.inf)]
                x_switch = np.inf
            win = self._window(ranges, g2l)
            sel = win.sel
            out_mask = np.ones(act_g.size, dtype=bool)
            out_mask[win.srows] = False  # springs outside the window are at their static state
            act_g[out_mask] = self._ref[out_mask]
            e_g[out_mask] = 0.0
            du, dv, da = du_g[sel], dv_g[sel], da_g[sel]
            n, n_sp = sel.size, win.srows.size
            if slot_buf.size < N_COLUMN_SLOTS * n:
                slot_buf = np.zeros(N_COLUMN_SLOTS * n)
            work = (slot_buf[:N_COLUMN_SLOTS * n].reshape(N_COLUMN_SLOTS, n),
                    np.full(n_sp, -1, dtype=np.int64),
                    np.zeros((ck.MAX_CONTACT_ITERATIONS + 1, n_sp), dtype=np.bool_))
            try:
                k = ck.track_window_nb((k, n_steps, dt, speed, front0, float(x_switch), c, rec),
                                       (*win.window, g2l), win.supports, win.readers, loads,
                                       (du, dv, da, act_g, e_g), work, (defl, seat_out, counts))
            except np.linalg.LinAlgError:  # an exact zero pivot of the capacitance matrix
                counts[2] = ck.FAIL_UNSUPPORTED
            if counts[2]:
                why = {ck.FAIL_WHEEL_OUTSIDE: "a loaded wheel is outside the track window",
                       ck.FAIL_SLOTS: f"more springs changed contact state than the {N_COLUMN_SLOTS} "
                                      "compliance-column slots (passage.N_COLUMN_SLOTS)",
                       ck.FAIL_UNSUPPORTED: "the contact set leaves the track unsupported"}[int(counts[2])]
                raise SolverError(f"track side: {why} at step {k} (t = {k * dt:.4f} s)")
            du_g[:] = 0.0
            dv_g[:] = 0.0
            da_g[:] = 0.0
            du_g[sel], dv_g[sel], da_g[sel] = du, dv, da
            x_k = x_switch
        if not (np.all(np.isfinite(defl)) and np.all(np.isfinite(seat_out))):
            raise SolverError("track integration produced non-finite values")
        self.n_contact_cycles = int(counts[1])
        ns = self._n_seat
        points = None if self.read_points is None else np.ascontiguousarray(seat_out[:, ns:])
        return TrackResponse(defl, np.ascontiguousarray(seat_out[:, :ns]), rec * dt, forces.iteration,
                             int(counts[0]), time.perf_counter() - T0, points)


# ----------------------------------------------------------------------------------------------
# the vehicle on the equivalent track
# ----------------------------------------------------------------------------------------------


def relative_change(new: FloatArray, old: FloatArray | None) -> float:
    """``max|new − old| / max|new|`` (NaN without ``old``): the force change between iterates."""
    if old is None or old.shape != new.shape:
        return math.nan
    scale = float(np.max(np.abs(new)))
    return float(np.max(np.abs(new - old)) / scale) if scale > 0 else 0.0


def interface_residual(detailed_m: FloatArray, seen_m: FloatArray) -> float:
    """Mismatch of the two halves at the contact [-]: ``max|e| / max|w − w̄_0|`` with
    ``e = w − s − ē_0``, ``w`` (n_samples, n_wheels) the detailed track's rail deflection under
    the wheels [m, down], ``s`` the rail level the wheels ran on in the vehicle side (the
    equivalent track's deflection plus the correction), ``ē_0`` the mean of ``e`` over the
    wheels at sample 0 (a common rail level moves the train rigidly and changes no force) and
    ``w̄_0`` the mean of ``w`` at sample 0 (the scale is the deflection under the wheels from
    the level the train starts on). Zero only when both halves give every wheel the same rail
    at every sample."""
    w = np.asarray(detailed_m, dtype=np.float64)
    s = np.asarray(seen_m, dtype=np.float64)
    if w.shape != s.shape or w.ndim != 2 or w.shape[0] < 1:
        raise SolverError(f"rail deflection has shape {w.shape}, the vehicle side's {s.shape}")
    e = w - s
    e -= float(np.mean(e[0]))
    scale = float(np.max(np.abs(w - float(np.mean(w[0])))))
    if not scale > 0.0:
        return 0.0 if float(np.max(np.abs(e))) == 0.0 else math.inf
    return float(np.max(np.abs(e)) / scale)


def equivalent_track_model(
    equivalent: EquivalentTrack,
    params: TrackParams | None = None,
    section: RailSection | None = None,
    fit_iterations: int = 30,
    fit_tolerance: float = 1e-3,
    site: SiteLayout | None = None,
    site_detail: str = "line",
    elements_per_span: int | None = None,
) -> TrackModel:
    """A plain discretely supported track whose composite stiffness matches ``equivalent``.

    One rigid sleeper at every seat position of the line (cess and 6ft seats at the same x),
    the two running rails (56E1, pads as the site's defaults) and one trackbed spring per
    sleeper end, fitted (multiplicative fixed point, ``k ← k · (k_target / k_model)``) until
    the composite stiffness of the model — computed as track_simulator computes TrackState,
    rail ends held — is within ``fit_tolerance`` of the target at every seat that is not held.
    The rail beams, pads and sleeper masses give it the dynamics of a real track, so the
    wheels' forces on it are close to those on the detailed model and the coupling iteration
    converges in a few steps.

    ``site``: the track parameters (pads, G44 mass) default to the site's, and the running
    rails of ``equivalent.line`` take the site's rail sections WITH their zone factors (switch:
    stock + switch rail 1 → 2; crossing: Table 4.2, area × 1.6–3.0, inertia × 2.1–4.5 over
    46.7–51.4 m on the default site). The wheels' impact forces at the S&C trajectories (switch
    transfer, wing rail, nose) depend on the running rail's mass and bending stiffness under the
    wheel (the P1/P2 mass), which a plain 56E1 rail lacks: on the crop x 30–60 m with the nose
    trajectory the plain-rail equivalent gave a first-guess peak contact force of 95.0 kN
    against 129.3 kN fused (−26 %), with the crossing sections 130.7 kN (+1.0 %).

    ``site_detail`` (with ``site``), measured against the fused solver with the S&C
    trajectories (docs/journal/decisions-2026.md, "Split coupling with S&C"; Manchester, 40 m/s, dt 0.2 ms):

    * ``"rails"``: only the rail sections above; rigid G44 sleepers with one trackbed spring
      under each rail seat. Such a sleeper has NO cess–6ft cross-compliance (a 6ft load does not
      move the cess rail); on the detailed site's jointed long bearers it is ~8 % of the direct
      deflection (0.12 of 1.36 mm at the nose), so the cess wheels' response to the 6ft impact
      is wrong: peaks fine (whole site +0.6 % / +0.8 %) but per-seat peak bearer displacements
      off by up to 12 % of the peak (RMS 2.6 % on the crop x 30–60 m).
    * ``"joints"``: also, where the site has a JOINTED long bearer, that bearer as on site — its
      line's part (semi-flexible, the site's extent and mass, the two running rails' seats,
      trackbed fitted) joined to the other line's part (extent, mass, USP, trackbed as on
      site; no rails on it) with the site's connection preset. Crop: per seat ≤ 5.0 % (RMS
      1.0 %); whole site still 11.6 % at the switch panel (bearers 16–27 carry the diverging
      rails, which tie them together).
    * ``"line"`` (default): every bearer of the line as on site (kind, extent, mass; trackbed
      fitted) and the site's other rails of the line (the diverging rails, sections as on
      site) on their seats on those bearers and on the jointed parts. Whole site: peak bearer
      displacement −0.03 %, peak contact force −0.5 %, per seat ≤ 1.9 % (RMS 0.2 %). This is
      the site's geometry without the other line's running rails and the bearers only that
      line has: 3086 of the detailed 3506 DOF; the split's two halves then differ in what the
      TrackState cannot carry — the trackbed as fitted linear springs instead of the
      degradation's voids, gaps, lift-off and joint states.
    """
    p = params or (site.params if site is not None else TrackParams())
    sec = section or RailSection()
    xc, kc = equivalent.x[0], equivalent.k[0]
    x6, k6 = equivalent.x[1], equivalent.k[1]
    xs = np.unique(np.concatenate([xc, x6]))
    if xs.size < 4:
        raise SolverError(f"equivalent track needs at least 4 seat positions (got {xs.size})")

    def target(xr: FloatArray, kr: FloatArray) -> FloatArray:
        with np.errstate(divide="ignore"):
            return np.asarray(1.0 / np.interp(xs, xr, 1.0 / kr), dtype=np.float64)

    tc, t6 = target(xc, kc), target(x6, k6)
    h = p.rail_y_half
    rails = (
        RailSpec("down_cess", "down", "cess", sec, running=True),
        RailSpec("down_6ft", "down", "6ft", sec, running=True),
    )
    # start: a sleeper end on a Winkler-like share of the composite stiffness
    kb_c = np.where(np.isfinite(tc), 0.6 * tc, 0.6 * float(np.median(tc[np.isfinite(tc)])))
    kb_6 = np.where(np.isfinite(t6), 0.6 * t6, 0.6 * float(np.median(t6[np.isfinite(t6)])))
    if site is not None:
        run = {r.side: r for r in site.rails if r.running and r.line == equivalent.line}

        def sited(spec: RailSpec) -> RailSpec:
            src = run.get(spec.side)
            return spec if src is None else replace(spec, section=src.section, factors=src.factors)

        rails = (sited(rails[0]), sited(rails[1]))
    if site_detail not in SITE_DETAILS:
        raise SolverError(
            f"site_detail = {site_detail!r} is not allowed (allowed: {', '.join(SITE_DETAILS)})"
        )
    joints, plain_b, extra_rails = _site_bearers(site, equivalent.line, xs, site_detail)
    line_y = site.line_y if (joints or plain_b) and site is not None else (("down", 0.0),)
    seats = (("down_cess", -h), ("down_6ft", h))
    extra_names = {r.name for r in extra_rails}

    opts = CosimOptions()
    model: TrackModel | None = None
    prev: list[tuple[FloatArray, FloatArray] | None] = [None, None]
    for _ in range(max(1, fit_iterations)):
        parts = _equivalent_bearers(xs, kb_c, kb_6, joints, plain_b, seats, extra_names, p)
        lay = SiteLayout(
            "equivalent", rails + extra_rails, tuple(parts), replace(p, tensionless=False), line_y
        )
        model = build_track(lay, elements_per_span=elements_per_span)
        st = TrackSide(model, opts).composite_stiffness()
        err = _refit_trackbed(st, ((kb_c, tc), (kb_6, t6)), prev)
        if err < fit_tolerance:
            break
    assert model is not None
    return model


def _site_bearers(
    site: SiteLayout | None, line: str, xs: FloatArray, site_detail: str
) -> tuple[dict[int, tuple[Bearer, Bearer]], dict[int, Bearer], tuple[RailSpec, ...]]:
    """The site's bearers the equivalent track copies, by seat position index: the jointed long
    bearers as (this line's part, the other line's part) (``"joints"``, ``"line"``), every other
    bearer of the line (``"line"``), and the site's other rails seated on them (``"line"``)."""
    joints: dict[int, tuple[Bearer, Bearer]] = {}
    if site is not None and site_detail in ("joints", "line"):
        own = [b for b in site.bearers if b.line == line]
        bx = np.array([b.x for b in own])
        for i, x in enumerate(xs):
            j = int(np.argmin(np.abs(bx - x))) if bx.size else -1
            if j < 0 or abs(bx[j] - x) > 1e-3:
                continue
            b = own[j]
            if b.kind == "long" and b.joint_y is not None and site.has_joint(b.number):
                other = next(o for o in site.bearers if o.line != b.line and o.number == b.number)
                joints[i] = (b, other)
    plain_b: dict[int, Bearer] = {}
    extra_rails: tuple[RailSpec, ...] = ()
    if site is not None and site_detail == "line":
        own = [b for b in site.bearers if b.line == line]
        bx = np.array([b.x for b in own])
        for i, x in enumerate(xs):
            j = int(np.argmin(np.abs(bx - x))) if bx.size else -1
            if j >= 0 and abs(bx[j] - x) <= 1e-3 and i not in joints:
                plain_b[i] = own[j]
        on = list(plain_b.values()) + [q for pr in joints.values() for q in pr]
        used = {nm for b in on for nm, _ in b.seats}
        extra_rails = tuple(r for r in site.rails if not r.running and r.name in used)
    return joints, plain_b, extra_rails


def _equivalent_bearers(
    xs: FloatArray, kb_c: FloatArray, kb_6: FloatArray, joints: dict[int, tuple[Bearer, Bearer]],
    plain_b: dict[int, Bearer], seats: tuple[tuple[str, float], ...], extra_names: set[str], p: TrackParams,
) -> list[Bearer]:
    """The equivalent track's bearers at the seat positions ``xs`` with trackbed springs
    ``kb_c``, ``kb_6``: a copied site bearer where there is one, else a rigid G44 sleeper."""

    def extra(b: Bearer) -> tuple[tuple[str, float], ...]:
        return tuple((nm, y) for nm, y in b.seats if nm in extra_names)

    parts: list[Bearer] = []
    for i, x in enumerate(xs):
        kc_i, k6_i = float(kb_c[i]), float(kb_6[i])
        if i in joints:
            b, other = joints[i]
            parts.append(
                replace(b, number=i, seats=seats + extra(b), usp="none", k_cess=kc_i, k_6ft=k6_i)
            )
            parts.append(replace(other, number=i, seats=extra(other)))
            continue
        if i in plain_b:
            b = plain_b[i]
            parts.append(replace(b, number=i, seats=seats + extra(b), usp="none", k_cess=kc_i, k_6ft=k6_i,
                                 joint_y=None))
            continue
        parts.append(Bearer("down", i, float(x), -p.g44_length / 2, p.g44_length / 2, "sleeper", "none",
                            seats, k_cess=kc_i, k_6ft=k6_i))
    return parts


def _refit_trackbed(
    st: SeatStiffness, beds: tuple[tuple[FloatArray, FloatArray], tuple[FloatArray, FloatArray]],
    prev: list[tuple[FloatArray, FloatArray] | None],
) -> float:
    """One fixed-point step of the trackbed springs (cess, 6ft), in place, towards the target
    composite stiffness; returns the largest relative misfit before the step."""
    err = 0.0
    for r, (side, (kb, tt)) in enumerate(zip(("cess", "6ft"), beds, strict=True)):
        m = (st.line == "down") & (st.side == side)
        order = np.argsort(st.x[m])
        km = st.k[m][order]
        ok = np.isfinite(km) & np.isfinite(tt)
        ratio = np.ones_like(km)
        ratio[ok] = tt[ok] / km[ok]
        err = max(err, float(np.max(np.abs(ratio[ok] - 1.0))) if np.any(ok) else 0.0)
        # k_composite ~ k_bed^a locally (a ~ 0.5-0.8): step with the secant exponent 1/a
        # from the last iteration (1.5 where it is not defined), clipped to [1, 4]
        expo = np.full(km.size, 1.5)
        last = prev[r]
        if last is not None:
            kb0, km0 = last
            with np.errstate(divide="ignore", invalid="ignore"):
                a = np.log(kb / kb0) / np.log(km / km0)
            good = ok & np.isfinite(a) & (np.abs(np.log(kb / kb0)) > 1e-6)
            expo[good] = np.clip(a[good], 1.0, 4.0)
        prev[r] = (kb.copy(), km.copy())
        kb *= np.clip(ratio, 0.5, 2.0) ** expo
        np.clip(kb, 1e5, 1e11, out=kb)
    return err


@dataclass(frozen=True)
class WarmStart:
    """Where a passage's coupling ended, to start the next passage of the same train at the same
    speed from (:meth:`VehicleSide.warm_start`, :meth:`VehicleSide.first_guess`)."""

    grid_x0_m: float
    """x of the first point of the correction's grid [m]."""
    correction_m: FloatArray
    """(n_wheels, n_grid) correction of each wheel along x [m, down]."""
    force_n: FloatArray | None = None
    """(n_samples, n_wheels) the forces that correction gave [N]: the reference of the first
    guess's force change when the track did not change; None when it did (the first guess
    then has no force change and the passage iterates at least once)."""

    def without_forces(self) -> WarmStart:
        """The same correction for a changed track (no force reference)."""
        return replace(self, force_n=None)


class VehicleSide:
    """The train of one passage on the equivalent track, with the coupling iteration.

    The equivalent track is :func:`equivalent_track_model` (a plain discretely supported track
    with the composite stiffness of the TrackState and, given ``site``, the site's running-rail
    sections), and the train runs on it with the fused
    solver (:func:`crossover_twin.core.solver.passage.simulate_passage`: same HHT-α, Hertz law
    and start as the detailed track side), in a moving window of the track within
    ``CosimOptions.vehicle_margin_m`` of each bogie's wheels. The correction ``Δ`` between the
    detailed and the equivalent rail deflection under the wheels enters the contact as an extra
    vertical trajectory of each wheel (tabulated along x, one row per wheel: a per-wheel
    ``Excitation``), so at the fixed point every wheel sees the detailed track under it.

    ``first_guess(warm)`` gives iteration 0 (from an earlier passage's end, :meth:`warm_start`);
    each ``update(rail_deflection)`` (the detailed track's answer to the latest forces) measures
    that iterate's interface residual and gives the next iteration, or None when the latest
    iterate is the passage's result: ``converged`` (its interface residual and its force change
    below the tolerance), ``stalled`` (the forces stopped changing, the interface residual did
    not fall below the tolerance) or ``exhausted`` (``max_iterations`` reached). :meth:`result`
    is then that iterate with its own residual.
    """

    def __init__(
        self,
        train: TrainModel,
        equivalent: EquivalentTrack,
        speed_m_s: float,
        options: CosimOptions | None = None,
        excitation: Excitation | None = None,
        x_front0_m: float | None = None,
        x_end_m: float | None = None,
        model: TrackModel | None = None,
        site: SiteLayout | None = None,
    ) -> None:
        if not (math.isfinite(speed_m_s) and 0.0 < speed_m_s <= 100.0):
            raise SolverError(f"speed = {speed_m_s} m/s is not allowed (allowed: 0 < speed <= 100 m/s)")
        self.train = train
        self.eq = equivalent
        self.speed = float(speed_m_s)
        self.opt = options or CosimOptions()
        self.excitation = excitation
        off = np.asarray(train.wheel_offset_m, dtype=np.float64)
        self.off = off
        x0, x1 = equivalent.x_range
        # as the fused solver's defaults: the whole train on the rigid run-in at t = 0, the last
        # wheel 0.5 m past the end at the last sample
        self.x_front0 = float(x_front0_m) if x_front0_m is not None else x0 - 0.5 - float(off.min())
        self.x_end = float(x_end_m) if x_end_m is not None else x1 + 0.5
        self.n_steps = int(
            np.ceil((self.x_end + float(off.max()) - self.x_front0) / (self.speed * self.opt.dt_s))
        )
        if self.n_steps < 1 or self.n_steps > 5_000_000:
            raise SolverError(f"passage of {self.n_steps} steps is not allowed (allowed: 1 to 5e6)")
        self.model = model or equivalent_track_model(equivalent, site=site)
        # the correction lives on a grid along x per running rail
        dx = 2e-3  # finer than the S&C trajectories (5 mm) and the travel per step
        lo = self.x_front0 - float(off.max()) - 1.0
        # the front wheel ends at x_end + (max - min offset); outside the table the
        # excitation is 0, so a grid that stops short puts a step under the leading wheels
        hi = self.x_end + float(off.max() - off.min()) + 1.0
        self._gx: FloatArray = np.asarray(
            lo + dx * np.arange(int(np.ceil((hi - lo) / dx)) + 1), dtype=np.float64
        )
        nw = int(off.size)
        self._corr = np.zeros((nw, self._gx.size))
        """(n_wheels, n_grid) correction [m, down] of each wheel along x (its own trajectory)."""
        self._base = np.zeros((nw, self._gx.size))
        """(n_wheels, n_grid) the excitation each wheel reads (its rail's row, or its own)."""
        if excitation is not None:
            rows = excitation.rows_of(np.asarray(train.wheel_side, dtype=np.int64))
            for j in range(nw):
                self._base[j] = excitation.at(self._gx, int(rows[j]))
        self.iteration = -1
        self.warm_started = False
        """The latest first guess started from an earlier passage's correction."""
        self.residual = math.nan
        """Interface residual of the latest iterate (NaN until the detailed track answered it)."""
        self.change = math.nan
        """Force change ``max|P_i − P_(i−1)| / max|P_i|`` of the latest iterate (NaN for the first)."""
        self.history: list[float] = []
        """Interface residual of every iterate the detailed track answered, from the first guess."""
        self.changes: list[float] = []
        """Force change of every iterate after the first guess (and of a first guess warm-started
        with forces)."""
        self._seen: FloatArray | None = None
        self._forces: MovingForces | None = None
        self._P: FloatArray | None = None
        self._w_eq: FloatArray | None = None
        self.last_result: object | None = None
        self._r_prev: FloatArray | None = None
        self._omega: float | None = None
        self.omegas: list[float] = []
        """Relaxation factor of every update (NaN for a quasi-Newton update), for the logs."""
        self._hist_r: list[FloatArray] = []
        self._hist_t: list[FloatArray] = []

    @property
    def wheel_x0(self) -> FloatArray:
        return np.asarray(self.x_front0 - self.off, dtype=np.float64)

    @property
    def converged(self) -> bool:
        tol = self.opt.tolerance
        return bool(math.isfinite(self.residual) and self.residual < tol
                    and math.isfinite(self.change) and self.change < tol)

    @property
    def exhausted(self) -> bool:
        return self.iteration >= self.opt.max_iterations

    @property
    def stalled(self) -> bool:
        """The forces stopped changing (force change below the tolerance) while the interface
        residual stays above it: further iterations would not move it (with one correction per
        rail the S&C crop's residual stayed at 2.6 % to three digits for six more iterations);
        the passage ends there, not converged."""
        tol = self.opt.tolerance
        return bool(math.isfinite(self.change) and self.change < tol and not self.converged)

    @property
    def done(self) -> bool:
        return self.converged or self.exhausted or self.stalled

    def _run(self) -> MovingForces:
        from crossover_twin.core.solver.passage import PassageOptions, simulate_passage

        ex = make_wheel_excitation(self._gx, self._base + self._corr)
        po = PassageOptions(
            dt_s=self.opt.dt_s,
            alpha=self.opt.alpha,
            record_every=max(1, self.opt.record_every),
            x_start_m=self.x_front0,
            x_end_m=self.x_end,
            contact=self.opt.contact,
            margin_m=self.opt.vehicle_margin_m,
            sub_windows=self.opt.vehicle_sub_windows,
            shift_m=self.opt.vehicle_shift_m,
        )
        res = simulate_passage(self.model, self.train, self.speed, excitation=ex, options=po)
        if res.n_steps != self.n_steps:
            raise SolverError(f"equivalent passage has {res.n_steps} steps, expected {self.n_steps}")
        P = np.asarray(res.contact_force, dtype=np.float64)
        if not np.all(np.isfinite(P)):
            raise SolverError(
                f"vehicle integration produced non-finite forces (iteration {self.iteration + 1})"
            )
        old = self._P
        self._P = P
        self._w_eq = np.asarray(res.rail_deflection, dtype=np.float64)
        self._seen = self._w_eq + self._correction_at_wheels(self._corr)
        self.last_result = res
        self.iteration += 1
        prev = self.residual
        self.residual = math.nan
        self.change = relative_change(P, old)
        if self.iteration > 0 or math.isfinite(self.change):
            self.changes.append(self.change)
        self._forces = MovingForces(
            self.opt.dt_s,
            self.speed,
            self.wheel_x0,
            np.asarray(self.train.wheel_side, dtype=np.int64),
            P,
            self.iteration,
            prev,
            1,
            self.eq.line,
        )
        return self._forces

    def _correction_at_wheels(self, corr: FloatArray) -> FloatArray:
        """(n_samples, n_wheels) correction [m] under each wheel along its path (as the contact
        reads the excitation table: linear between grid points)."""
        assert self._w_eq is not None
        t = self.speed * self.opt.dt_s * np.arange(self._w_eq.shape[0], dtype=np.float64)
        out = np.empty_like(self._w_eq)
        for j in range(out.shape[1]):
            out[:, j] = np.interp(self.wheel_x0[j] + t, self._gx, corr[j])
        return out

    @property
    def vehicle_rail(self) -> FloatArray | None:
        """(n_samples, n_wheels) rail level [m, down] the wheels of the latest iterate ran on."""
        return self._seen

    def assess(self, rail_deflection_m: FloatArray) -> float:
        """Interface residual of the latest iterate, given the detailed track's rail deflection
        under the wheels for its forces (:func:`interface_residual`); kept in ``residual`` and
        ``history``."""
        if self._seen is None:
            raise SolverError("update() before first_guess()")
        w = np.asarray(rail_deflection_m, dtype=np.float64)
        if w.shape != self._seen.shape:
            raise SolverError(f"rail deflection has shape {w.shape}, the forces have {self._seen.shape}")
        if not np.all(np.isfinite(w)):
            raise SolverError("rail deflection contains non-finite values")
        self.residual = interface_residual(w, self._seen)
        self.history.append(self.residual)
        return self.residual

    def result(self) -> MovingForces:
        """The latest iterate with its own interface residual (the passage's forces once
        :meth:`update` returned None)."""
        if self._forces is None:
            raise SolverError("result() before first_guess()")
        return replace(self._forces, residual=self.residual)

    def first_guess(self, warm: WarmStart | None = None) -> MovingForces:
        """Iteration 0: the train on the equivalent track, with no correction, or with the
        correction ``warm`` ended on (:meth:`warm_start` of an earlier passage of the same train
        at the same speed on this equivalent; ignored when its grid is not this passage's).
        With ``warm.force_n`` (the track did not change) the first guess's force change is
        measured against those forces, so a passage that repeats the last one ends after one
        run of each half."""
        self._corr = np.zeros_like(self._base)
        self._r_prev, self._omega, self.omegas = None, None, []
        self._hist_r, self._hist_t = [], []
        self._P, self.iteration, self.residual = None, -1, math.nan
        self.history, self.changes = [], []
        self.warm_started = False
        if warm is not None and warm.correction_m.shape == self._corr.shape and math.isclose(
                warm.grid_x0_m, float(self._gx[0]), abs_tol=1e-9):
            self._corr = np.array(warm.correction_m, dtype=np.float64)
            self.warm_started = True
            if warm.force_n is not None and warm.force_n.shape == (self.n_steps + 1, self._corr.shape[0]):
                self._P = np.asarray(warm.force_n, dtype=np.float64)
        return self._run()

    def warm_start(self) -> WarmStart:
        """The latest iterate's correction and forces (the next passage's :meth:`first_guess`)."""
        if self._P is None:
            raise SolverError("warm_start() before first_guess()")
        return WarmStart(float(self._gx[0]), self._corr.copy(), self._P.copy())

    def target_correction(self, rail_deflection_m: FloatArray) -> FloatArray:
        """(n_wheels, n_grid) correction of each wheel along x that would make the latest
        equivalent run see ``rail_deflection_m`` (the detailed track's answer to its forces).

        ``Δ_j(x) = w_detailed − w_equivalent`` of wheel j is interpolated along that wheel's own
        path onto the grid (linear in x, so the result is as smooth as the deflections; before
        and after the path the end values are held). The mean over the wheels at the first
        sample is removed: a common rail level moves the train rigidly and changes no force, and
        the train starts in static equilibrium at the equivalent track's level. The differences
        between the wheels at the start are kept: the fused solver and the equivalent run both
        lift the train to the MEAN start level of the two rails, so a level difference between
        cess and 6ft at the run-in gives the same roll start-up transient in both. At the fixed
        point every wheel runs on the detailed track's rail under it.
        """
        w = np.asarray(rail_deflection_m, dtype=np.float64)
        if self._w_eq is None:
            raise SolverError("update() before first_guess()")
        if w.shape != self._w_eq.shape:
            raise SolverError(f"rail deflection has shape {w.shape}, the forces have {self._w_eq.shape}")
        if not np.all(np.isfinite(w)):
            raise SolverError("rail deflection contains non-finite values")
        d = w - self._w_eq  # detailed minus equivalent, per wheel and sample
        t = self.speed * self.opt.dt_s * np.arange(w.shape[0], dtype=np.float64)
        gx = self._gx
        out = np.empty((w.shape[1], gx.size))
        for j in range(w.shape[1]):
            out[j] = np.interp(gx, self.wheel_x0[j] + t, d[:, j])
        out -= float(np.mean(d[0]))
        if self.opt.smoothing_m > 0.0:
            from scipy.ndimage import gaussian_filter1d

            sig = self.opt.smoothing_m / float(gx[1] - gx[0])
            out = gaussian_filter1d(out, sig, axis=1, mode="nearest")
        return np.asarray(out, dtype=np.float64)

    def update(self, rail_deflection_m: FloatArray) -> MovingForces | None:
        """Next iteration from the detailed track's rail deflection for the latest forces, or
        None when the latest iterate is the result (:meth:`assess` first; ``done``).

        Fixed point ``c = T(c)`` with ``T`` = :meth:`target_correction` of the run made with
        correction ``c``; ``r = T(c) − c`` is its residual. ``CosimOptions.coupling``:

        * ``"fixed"`` (default): ``c ← c + ω r`` with the constant ω (``relaxation``, 1).
        * ``"iqn-ils"``: interface quasi-Newton with an inverse Jacobian from a
          least-squares model (Degroote et al. 2009): the first update is relaxed,
          ``c ← c + ω r`` (ω = ``relaxation``); later ones solve
          ``min_α |ΔR α + r_i|`` over the differences of all earlier residuals ``ΔR`` and
          outputs ``ΔT`` and take ``c ← T(c_i) + ΔT α``.
        * ``"aitken"``: ``c ← c + ω_i r_i`` with Aitken's Δ² factor
          ``ω_i = −ω_(i−1) r_(i−1)·(r_i − r_(i−1)) / |r_i − r_(i−1)|²`` clipped to [0.05, 1].

        With the plain-beam equivalent (``site`` None) every update diverged on the crossover
        without the smoothing of :meth:`target_correction` (measured, fixed ω = 1 and 0.5,
        Aitken, IQN-ILS): its mismatch there lies largely at the sleeper-passing frequency,
        next to the wheel-on-track (P2) resonance, where the stiff contact's gain on it is
        above one (docs/journal/decisions-2026.md, "ROS twin"). Such a model needs
        ``smoothing_m`` (e.g. 0.4 m).
        """
        self.assess(rail_deflection_m)
        if self.done:
            return None
        target = self.target_correction(rail_deflection_m)
        r = target - self._corr
        mode = self.opt.coupling
        self._hist_r.append(r.ravel().copy())
        self._hist_t.append(target.ravel().copy())
        om = self.opt.relaxation
        if mode == "iqn-ils" and len(self._hist_r) > 1:
            R = np.array(self._hist_r)
            Tt = np.array(self._hist_t)
            dR = (R[-1][None, :] - R[:-1]).T  # newest minus each earlier one
            dT = (Tt[-1][None, :] - Tt[:-1]).T
            alpha, *_ = np.linalg.lstsq(dR, -R[-1], rcond=1e-10)
            new = (Tt[-1] + dT @ alpha).reshape(self._corr.shape)
            om = float("nan")
        else:
            if mode == "aitken" and self._r_prev is not None and self._omega is not None:
                dr = r - self._r_prev
                den = float(np.sum(dr * dr))
                om = self._omega if den <= 0.0 else -self._omega * float(np.sum(self._r_prev * dr)) / den
                om = float(min(1.0, max(0.05, om)))
            new = self._corr + om * r
        self._omega, self._r_prev = om, r
        self.omegas.append(om)
        self._corr = np.asarray(new, dtype=np.float64)
        return self._run()


# ----------------------------------------------------------------------------------------------
# the loop in one process (tests, benchmark, and the reference for the node graph)
# ----------------------------------------------------------------------------------------------


@dataclass
class CosimResult:
    """Converged (or last) iteration of a split passage."""

    forces: MovingForces
    response: TrackResponse
    residuals: list[float]
    """Interface residual of every iterate, from the first guess (:func:`interface_residual`)."""
    iterations: int
    converged: bool
    x_front0_m: float
    n_steps: int
    wall_s: float
    force_changes: list[float] = field(default_factory=list)
    """Force change of every iterate after the first guess (and of a first guess warm-started
    with forces)."""
    vehicle_rail_m: FloatArray | None = None
    """(n_samples, n_wheels) rail level [m, down] the wheels ran on in the vehicle side for
    ``forces`` (the equivalent's deflection plus the correction): what
    ``response.rail_deflection_m`` is compared with."""
    warm: WarmStart | None = None
    """Where the coupling ended (:meth:`VehicleSide.warm_start`): the next passage's start."""
    warm_started: bool = False
    """The passage started from an earlier passage's correction."""
    vehicle_s: list[float] = field(default_factory=list)
    """Wall time [s] of each vehicle run (first guess, then one per update)."""
    track_s: list[float] = field(default_factory=list)
    """Wall time [s] of each detailed-track integration."""
    equivalent_model: TrackModel | None = None
    """The equivalent track model the vehicle side ran on (``cosimulate(model=)`` of the next
    passage on the same TrackState)."""


def equivalent_from_track(
    track: TrackModel,
    line: str = "down",
    options: CosimOptions | None = None,
    track_side: TrackSide | None = None,
) -> EquivalentTrack:
    """The equivalent track of a TrackModel: what track_simulator publishes as TrackState."""
    ts = track_side or TrackSide(track, options)
    return ts.composite_stiffness().equivalent(line)


def cosimulate(
    track: TrackModel,
    train: TrainModel,
    speed_m_s: float,
    options: CosimOptions | None = None,
    excitation: Excitation | None = None,
    equivalent: EquivalentTrack | None = None,
    track_side: TrackSide | None = None,
    x_front0_m: float | None = None,
    x_end_m: float | None = None,
    site: SiteLayout | None | bool = True,
    warm: WarmStart | None = None,
    model: TrackModel | None = None,
) -> CosimResult:
    """Run the split passage to convergence in one process (exactly the node graph's steps).

    ``site``: the layout the equivalent track takes (:func:`equivalent_track_model`, default
    ``site_detail="line"``: rail sections, bearers, joints and diverging rails of the line);
    True (default) = ``track.layout``, as vehicle_contact does when it is given the site; None
    or False = rigid G44 sleepers on plain 56E1 rails (the session-2 equivalent, which misses
    the impact forces of the S&C trajectories). ``model``: the equivalent track model already
    fitted (as vehicle_contact keeps it per TrackState). ``warm``: start from an earlier
    passage's end (:attr:`CosimResult.warm`; :meth:`VehicleSide.first_guess`)."""
    import time

    T0 = time.perf_counter()
    opt = options or CosimOptions()
    ts = track_side or TrackSide(track, opt)
    eq = equivalent or equivalent_from_track(track, track_side=ts)
    lay: SiteLayout | None = (
        track.layout if site is True else (site if isinstance(site, SiteLayout) else None)
    )
    veh = VehicleSide(train, eq, speed_m_s, opt, excitation, x_front0_m, x_end_m, model=model, site=lay)
    tv: list[float] = []
    tt: list[float] = []
    t = time.perf_counter()
    forces = veh.first_guess(warm)
    tv.append(time.perf_counter() - t)
    t = time.perf_counter()
    resp = ts.respond(forces)
    tt.append(time.perf_counter() - t)
    while True:
        t = time.perf_counter()
        nxt = veh.update(resp.rail_deflection_m)
        if nxt is None:
            break
        tv.append(time.perf_counter() - t)
        forces = nxt
        t = time.perf_counter()
        resp = ts.respond(forces)
        tt.append(time.perf_counter() - t)
    return CosimResult(
        veh.result(),
        resp,
        list(veh.history),
        veh.iteration,
        veh.converged,
        veh.x_front0,
        veh.n_steps,
        time.perf_counter() - T0,
        list(veh.changes),
        veh.vehicle_rail,
        veh.warm_start(),
        veh.warm_started,
        tv,
        tt,
        veh.model,
    )
