"""Vertical excitation of the wheels: the effective trajectory ``η(x)`` per running rail.

``η`` (m) is positive when the running surface under the wheel lies LOWER than design
(the wheel drops), consistent with w positive downwards; the contact compression is
``δ = w_wheel − w_rail − η``. Three sources add up (all functions of x only, so a wheel's
excitation is known once its position is):

1. **Track irregularity** — measured (a TRC-like profile sampled every 0.2 m per rail, see
   :func:`irregularity_from_samples`) or synthetic (:func:`synthetic_irregularity`, a sum of
   harmonics with random phases from the German "low disturbance" vertical-profile spectrum,
   ``S(Ω) = A Ω_c² / ((Ω² + Ω_r²)(Ω² + Ω_c²))``, A = 4.032e-7 m·rad, Ω_c = 0.8246 rad/m,
   Ω_r = 0.0206 rad/m, one-sided, m²/(rad/m)).
2. **S&C geometry** as an effective wheel trajectory on the affected rail (:class:`SandCGeometry`):

   * switch transfer zone: a raised-cosine dip (depth ``switch_depth_m``, length
     ``switch_length_m``) starting ``switch_offset_m`` after the switch toe — the wheel
     rolling from the stock rail onto the lowered switch blade;
   * wing-rail dip: from ``wing_length_m`` before the transfer point the wheel descends
     along the wing rail by ``wing_depth_m`` (quadratic, smooth entry);
   * nose impact: at the transfer point (``nose_offset_m`` past the nose tip) the wheel meets
     the nose and climbs back to design level over ``nose_length_m`` (quadratic, smooth exit).
     The slope change at the transfer point, ``2α = 2 d (1/L_wing + 1/L_nose)``, drives the
     P1/P2 impact; the defaults (d = 1.0 mm, L = 0.6 m / 0.6 m → 2α = 6.7 mrad) give a peak of
     2–3× the static wheel load at 50 m/s for the Manchester vehicle and the Mark IV-like
     coach (checked in the passage validation; 1.2 mm gave 3.0× and 3.2×).

   A train passing a turnout **trailing** (from the heel of the switch to its toe, from the
   nose onto the wing rail: the Up line's turnout of the crossover for a train towards +x)
   meets the same trajectories mirrored about the toe / the nose tip (``trailing=True``):
   the transfer point is ``nose_offset_m`` before the tip, the wheel descends along the nose
   over ``nose_length_m`` and climbs the wing rail over ``wing_length_m`` (the same slope
   change 2α at the transfer point).
3. **Local defects**: weld dips (:func:`weld_dip`, raised cosine) and dipped joints
   (:func:`dipped_joint`, the V-shaped Jenkins dip with total angle 2α).

Everything is tabulated on one uniform grid per rail (:class:`Excitation`) that the numba
integrator samples by linear interpolation. A per-wheel table (``Excitation.per_wheel``: one row
per wheel, :func:`make_wheel_excitation`) gives each wheel its own trajectory along its own path;
the split passage's vehicle side runs on it (the detailed track's rail under every wheel).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from crossover_twin.errors import config_error

FloatArray = NDArray[np.float64]

GERMAN_LOW = (4.032e-7, 0.8246, 0.0206)
"""(A [m·rad], Ω_c [rad/m], Ω_r [rad/m]) of the German low-disturbance vertical spectrum."""
GERMAN_HIGH = (1.080e-6, 0.8246, 0.0206)
"""Same spectrum, high-disturbance level."""


@dataclass(frozen=True)
class Excitation:
    """η on a uniform grid for the two running rails (row 0 cess, row 1 6ft), or per wheel
    (``per_wheel``: row j for wheel j of the train, whichever rail it runs on)."""

    x0: float
    """x of the first grid point [m] (Down-line chainage)."""
    dx: float
    """Grid spacing [m]; e.g. 0.005 m."""
    eta: FloatArray
    """(2, n) trajectory [m] per rail (or (n_wheels, n) per wheel), positive = surface lower
    than design."""
    per_wheel: bool = False
    """Rows are the train's wheels (in ``TrainModel`` order), not the two rails."""

    def rows_of(self, wheel_side: NDArray[np.int64]) -> NDArray[np.int64]:
        """(n_wheels,) row of ``eta`` each wheel reads: its rail (0 cess, 1 6ft), or its own row
        for a per-wheel table (whose row count must then equal the number of wheels)."""
        side = np.asarray(wheel_side, dtype=np.int64)
        if not self.per_wheel:
            return side
        if self.eta.shape[0] != side.size:
            raise config_error("excitation eta", f"{self.eta.shape[0]} per-wheel rows",
                               f"one per wheel of the train ({side.size})")
        return np.arange(side.size, dtype=np.int64)

    @property
    def x(self) -> FloatArray:
        return np.asarray(self.x0 + self.dx * np.arange(self.eta.shape[1]), dtype=np.float64)

    def at(self, x: FloatArray | float, side: int) -> FloatArray:
        """η [m] at positions ``x`` on rail ``side`` (0 cess, 1 6ft; the wheel's index for a
        per-wheel table); 0 outside the grid."""
        xs = np.ascontiguousarray(np.atleast_1d(np.asarray(x, dtype=np.float64)))
        return eta_at_many_nb(xs, float(self.x0), float(self.dx), np.ascontiguousarray(self.eta[side]))


@njit(cache=True)
def eta_at_nb(x: float, x0: float, dx: float, row: FloatArray) -> float:
    """Linear interpolation of one rail's η at x (0 outside the table)."""
    s = (x - x0) / dx
    n = row.shape[0]
    if s <= 0.0 or s >= n - 1:
        return 0.0
    i = int(s)
    f = s - i
    return row[i] * (1.0 - f) + row[i + 1] * f


@njit(cache=True)
def eta_at_many_nb(xs: FloatArray, x0: float, dx: float, row: FloatArray) -> FloatArray:
    """:func:`eta_at_nb` at every position of ``xs`` (same shape)."""
    out = np.empty_like(xs)
    flat_x, flat_out = xs.ravel(), out.ravel()
    for i in range(flat_x.size):
        flat_out[i] = eta_at_nb(flat_x[i], x0, dx, row)
    return out


def grid(x_min: float, x_max: float, dx: float = 0.005) -> FloatArray:
    """Uniform grid covering [x_min, x_max] [m]."""
    n = int(np.ceil((x_max - x_min) / dx)) + 1
    return np.asarray(x_min + dx * np.arange(n), dtype=np.float64)


def _uniform_step(x: FloatArray) -> float:
    """The step [m] of the uniform grid ``x`` (a ConfigError if it is not uniform)."""
    dx = float(x[1] - x[0])
    if not np.allclose(np.diff(x), dx, rtol=1e-9, atol=1e-12):
        raise config_error("excitation x", f"steps {np.diff(x).min():g} to {np.diff(x).max():g} m",
                           "a uniform grid")
    return dx


def _finite(eta: FloatArray) -> FloatArray:
    if not np.all(np.isfinite(eta)):
        raise config_error("excitation eta", f"{int(np.sum(~np.isfinite(eta)))} non-finite values",
                           "finite values")
    return eta


def make_excitation(x: FloatArray, eta_cess: FloatArray, eta_6ft: FloatArray) -> Excitation:
    """Wrap tabulated trajectories (on the uniform grid ``x``) as an :class:`Excitation`."""
    x = np.asarray(x, dtype=float)
    dx = _uniform_step(x)
    eta = _finite(np.vstack([np.asarray(eta_cess, float), np.asarray(eta_6ft, float)]))
    return Excitation(float(x[0]), dx, eta)


def make_wheel_excitation(x: FloatArray, eta_wheels: FloatArray) -> Excitation:
    """Wrap one tabulated trajectory per wheel (``eta_wheels`` (n_wheels, n) on the uniform grid
    ``x``, row j read by wheel j of the train) as a per-wheel :class:`Excitation`."""
    x = np.asarray(x, dtype=float)
    dx = _uniform_step(x)
    eta = np.atleast_2d(np.asarray(eta_wheels, dtype=float))
    if eta.shape[1] != x.size:
        raise config_error("excitation eta", f"{eta.shape[1]} points per wheel", f"{x.size} (the grid)")
    return Excitation(float(x[0]), dx, np.ascontiguousarray(_finite(eta)), per_wheel=True)


def raised_cosine(x: FloatArray, x_start: float, length: float, depth: float) -> FloatArray:
    """Dip ``depth/2·(1 − cos 2π s/L)`` for 0 ≤ s = x − x_start ≤ L, else 0 [m]."""
    s = (np.asarray(x, float) - x_start) / length
    out = 0.5 * depth * (1.0 - np.cos(2.0 * np.pi * s))
    return np.where((s >= 0.0) & (s <= 1.0), out, 0.0)


def weld_dip(x: FloatArray, x_centre: float, depth: float, length: float) -> FloatArray:
    """Weld dip centred at ``x_centre``: raised cosine of ``depth`` [m] over ``length`` [m]."""
    return raised_cosine(x, x_centre - 0.5 * length, length, depth)


def dipped_joint(x: FloatArray, x_joint: float, half_angle: float, half_length: float) -> FloatArray:
    """Jenkins dipped joint: both rail ends bent down with slope ``half_angle`` (α, rad) at
    the joint, so the total angle change there is 2α. The dip is quadratic on each side,
    ``η = d (1 − |x − x_j| / ℓ)²`` with ``d = α ℓ / 2`` (ℓ = ``half_length``), which enters
    and leaves smoothly (no slope step except at the joint)."""
    d = 0.5 * half_angle * half_length
    u = np.abs(np.asarray(x, float) - x_joint) / half_length
    return np.where(u < 1.0, d * (1.0 - u) ** 2, 0.0)


@dataclass(frozen=True)
class SandCGeometry:
    """Parameters of the S&C effective wheel trajectories (see the module docstring)."""

    switch_offset_m: float = 2.0
    """Start of the transfer dip after the switch toe [m]; e.g. 2 m."""
    switch_length_m: float = 1.5
    """Length of the switch transfer dip [m]; e.g. 1.5 m."""
    switch_depth_m: float = 1.5e-3
    """Depth of the switch transfer dip [m]; e.g. 1.5 mm."""
    wing_length_m: float = 0.6
    """Length of the wing-rail descent before the transfer point [m]; e.g. 0.6 m."""
    wing_depth_m: float = 1.0e-3
    """Depth reached at the transfer point [m]; e.g. 1.0 mm."""
    nose_offset_m: float = 0.3
    """Transfer point (wing rail → nose) past the nose tip [m]; e.g. 0.3 m."""
    nose_length_m: float = 0.6
    """Length of the climb on the nose back to design level [m]; e.g. 0.6 m."""
    rail: int = 1
    """Running rail that carries the switch blade and crossing: 0 cess, 1 6ft (thesis Fig. 6.2)."""

    def impact_angle_rad(self) -> float:
        """Total slope change 2α at the transfer point [rad]."""
        return 2.0 * self.wing_depth_m * (1.0 / self.wing_length_m + 1.0 / self.nose_length_m)

    def switch(self, x: FloatArray, x_toe: float, trailing: bool = False) -> FloatArray:
        """Switch transfer dip [m] on ``x`` for the toe at ``x_toe``; ``trailing``: passed from
        the heel (the dip mirrored about the toe, on its −x side)."""
        x = np.asarray(x, float)
        if trailing:
            x = 2.0 * x_toe - x
        return raised_cosine(x, x_toe + self.switch_offset_m, self.switch_length_m, self.switch_depth_m)

    def crossing(self, x: FloatArray, x_nose: float, trailing: bool = False) -> FloatArray:
        """Wing-rail dip and nose climb [m] on ``x`` for the nose tip at ``x_nose``;
        ``trailing``: passed from the nose onto the wing rail (mirrored about the tip)."""
        x = np.asarray(x, float)
        if trailing:
            x = 2.0 * x_nose - x
        xt = x_nose + self.nose_offset_m
        d = self.wing_depth_m
        up = (x - (xt - self.wing_length_m)) / self.wing_length_m
        dn = (x - xt) / self.nose_length_m
        out = np.zeros_like(x)
        m1 = (up >= 0.0) & (x < xt)
        out[m1] = d * up[m1] ** 2
        m2 = (dn >= 0.0) & (dn <= 1.0)
        out[m2] = d * (1.0 - dn[m2]) ** 2
        return out


def synthetic_irregularity(x: FloatArray, seed: int, spectrum: tuple[float, float, float] = GERMAN_LOW,
                           wavelength_min_m: float = 1.0, wavelength_max_m: float = 70.0,
                           rail_correlation: float = 0.8, n_harmonics: int = 800,
                           ) -> tuple[FloatArray, FloatArray]:
    """Vertical profile of both rails [m] (cess, 6ft) on ``x`` from the spectrum.

    Each rail is ``√ρ·X + √(1−ρ)·Y_rail`` with X, Y independent realisations of the same
    spectrum (ρ = ``rail_correlation``), so each rail keeps the spectrum. Seeded and
    reproducible. Wavenumbers are log-spaced with a random jitter inside each band.
    """
    A, wc, wr = spectrum
    rng = np.random.default_rng(seed)
    k_lo, k_hi = 2 * np.pi / wavelength_max_m, 2 * np.pi / wavelength_min_m
    edges = np.geomspace(k_lo, k_hi, n_harmonics + 1)
    dk = np.diff(edges)

    def one() -> FloatArray:
        k = edges[:-1] + rng.random(n_harmonics) * dk
        S = A * wc ** 2 / ((k ** 2 + wr ** 2) * (k ** 2 + wc ** 2))
        amp = np.sqrt(2.0 * S * dk)
        ph = rng.uniform(0, 2 * np.pi, n_harmonics)
        return np.asarray(np.cos(np.outer(x, k) + ph) @ amp, dtype=np.float64)

    x = np.asarray(x, float)
    common = one()
    yc, y6 = one(), one()
    rho = float(np.clip(rail_correlation, 0.0, 1.0))
    a, b = np.sqrt(rho), np.sqrt(1.0 - rho)
    return a * common + b * yc, a * common + b * y6


def irregularity_from_samples(x_samples: FloatArray, z_samples: FloatArray, x: FloatArray,
                              taper_m: float = 2.0) -> FloatArray:
    """Resample a measured profile (e.g. TRC every 0.2 m) onto ``x`` [m].

    Cubic spline (continuous slope, so no artificial kinks every 0.2 m); outside the
    measured range the profile is 0, reached through a cosine taper of ``taper_m`` so the
    wheel does not meet a step at the ends.
    """
    xs = np.asarray(x_samples, float)
    zs = np.asarray(z_samples, float)
    if xs.ndim != 1 or xs.shape != zs.shape or xs.size < 4:
        raise config_error("irregularity samples", f"x {xs.shape}, z {zs.shape}",
                           "at least 4 samples, x and z of one shape")
    if np.any(np.diff(xs) <= 0):
        raise config_error("irregularity sample positions", "not increasing", "strictly increasing x")
    from scipy.interpolate import CubicSpline  # imported here: only measured profiles need it

    x = np.asarray(x, float)
    out = np.zeros_like(x)
    inside = (x >= xs[0]) & (x <= xs[-1])
    out[inside] = CubicSpline(xs, zs)(x[inside])
    if taper_m > 0:
        w = np.ones_like(x)
        s0 = (x - xs[0]) / taper_m
        s1 = (xs[-1] - x) / taper_m
        w = np.where(s0 < 1, 0.5 * (1 - np.cos(np.pi * np.clip(s0, 0, 1))), w)
        w = np.where(s1 < 1, w * 0.5 * (1 - np.cos(np.pi * np.clip(s1, 0, 1))), w)
        out *= w
    return out


def site_excitation(x_min: float, x_max: float, *, switch_toe_m: float | None = None,
                    nose_m: float | None = None, geometry: SandCGeometry | None = None,
                    irregularity: tuple[FloatArray, FloatArray] | None = None,
                    welds: tuple[tuple[int, float, float, float], ...] = (),
                    dx: float = 0.005, trailing: bool = False) -> Excitation:
    """All excitations of the two running rails on one grid over [x_min, x_max] [m].

    ``switch_toe_m`` / ``nose_m``: x of the switch toe and crossing nose (None = no such
    feature); ``geometry``: their trajectories (None = :class:`SandCGeometry` defaults);
    ``irregularity``: (cess, 6ft) profiles already on this grid (see :func:`grid`);
    ``welds``: (rail 0 cess | 1 6ft, x centre, depth, length) per weld dip [m];
    ``trailing``: the switch and the crossing are passed trailing (see the module docstring).
    """
    x = grid(x_min, x_max, dx)
    eta = np.zeros((2, x.size))
    g = geometry or SandCGeometry()
    if switch_toe_m is not None:
        eta[g.rail] += g.switch(x, switch_toe_m, trailing)
    if nose_m is not None:
        eta[g.rail] += g.crossing(x, nose_m, trailing)
    if irregularity is not None:
        eta[0] += np.asarray(irregularity[0], float)
        eta[1] += np.asarray(irregularity[1], float)
    for side, xc, depth, length in welds:
        eta[int(side)] += weld_dip(x, xc, depth, length)
    return make_excitation(x, eta[0], eta[1])
