"""Wheel over a dip: the dynamic contact-force increment of an unsprung mass on a linearised
Hertz spring running over a rail-top dip, on an effective track taken from OUR track model.

Model (vertical, positive DOWN, linear about the static state; the Jenkins et al. 1974 P1/P2
model plus the wheel's primary suspension to a bogie held still, whose own bounce at ~5 Hz is
far below the 20–60 Hz a dip excites):

* the wheel (unsprung mass ``M_u`` per wheel, half a wheelset; primary ``k_p``, ``c_p`` of its
  axlebox) obeys ``M_u z̈_w + c_p ż_w + k_p z_w = −ΔF``. The primary damper matters: a Class 91's
  15 kN·s/m adds ~45 % to the track's ~33 kN·s/m at the weld, and without it the model's P2
  ringing decays too slowly against the coupled dynamic solver (validation area ``weld``);
* the contact is the Hertz law linearised at the static wheel load ``P``:
  ``ΔF = k_H (z_w − z_r − η)``, ``k_H = 1.5 C_H^(2/3) P^(1/3)`` (:mod:`crossover_twin.core.contact`),
  ``η(x)`` the dip (positive = the running surface lies lower, as :mod:`~crossover_twin.core.excitation`);
* the rail under the wheel responds through the track's point receptance ``H_t(ω)`` of the
  assembled :class:`~crossover_twin.core.track.model.TrackModel` at the weld, tabulated from
  0 to 200 Hz (:func:`tabulated_track`). A single-degree-of-freedom fit
  ``1/(k_t − ω² m_t + iω c_t)`` (:func:`effective_track`, the parameters of Jenkins' formula)
  is close on plain line but not on the crossing panel's long bearers, whose receptance is
  more damped above ~50 Hz (at 55 m/s it put the peak ΔF at 1.9× the dynamic solver's).

In the frequency domain (time t = x / v, ``η̂(ω)`` the dip as seen by the moving wheel):

    ΔF̂(ω) = −η̂(ω) / (1/k_H + H_t(ω) − R_w(ω)),   R_w = −1/(k_p − ω² M_u + iω c_p)

so ΔF is linear in the dip depth; it is evaluated by FFT on a long zero-padded record
(:func:`dip_force`). With a rigid contact (``1/k_H = 0``) and a V-shaped dip of total angle
2α this is the model behind Jenkins' P2 formula (:func:`jenkins_p2`), the independent check.
The wheel first unloads into the dip (η̈ > 0 in its first half) and the P2-type rebound lands
a speed-dependent distance after it. Limits: linear (no loss of contact: ΔF ≥ −P is only
clipped by the caller), stationary receptance (the moving load's sleeper-passing variation
and the track's wave propagation at these speeds are neglected).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl
from numpy.typing import NDArray

from crossover_twin.core.contact import hertz_constant
from crossover_twin.core.excitation import weld_dip
from crossover_twin.core.laws import hertz, hertz_compression
from crossover_twin.core.solver.static import StaticSolver
from crossover_twin.core.track.model import TrackModel
from crossover_twin.errors import config_error

FloatArray = NDArray[np.float64]


class Track(Protocol):
    """Anything with a vertical point receptance H_t(ω) [m/N] (+ down per + down force)."""

    def receptance(self, omega: FloatArray) -> NDArray[np.complex128]: ...


DT_S = 1.0e-4
"""Time step of the FFT record [s]; 0.1 ms (10 kHz: the P2 band is 20–60 Hz, P1 of a smooth
1 m dip is not excited above ~200 Hz at 55 m/s)."""
RECORD_S = 0.8
"""Length of the FFT record [s] (zero padding: the response decays in ~30 ms); e.g. 0.8 s."""
LEAD_S = 0.05
"""Time of the record before the wheel reaches the dip [s]; e.g. 0.05 s."""


@dataclass(frozen=True)
class EffectiveTrack:
    """Single-degree-of-freedom fit of a track's vertical point receptance at one rail point.

    ``k`` N/m static point stiffness, e.g. 70e6 (plain line of the default site); ``m`` kg
    participating mass, e.g. 250; ``c`` N·s/m damping, e.g. 4e4; ``f_fit`` Hz the frequency
    of the dynamic fit point, e.g. 33 (the coupled wheel–track P2 frequency)."""

    k: float
    m: float
    c: float
    f_fit: float

    def receptance(self, omega: FloatArray) -> NDArray[np.complex128]:
        """H_t(ω) [m/N], displacement down per force down."""
        w = np.asarray(omega, dtype=np.float64)
        return np.asarray(1.0 / (self.k - w * w * self.m + 1j * w * self.c), dtype=np.complex128)


@dataclass(frozen=True)
class Wheel:
    """One wheel as the dip model sees it: ``m_unsprung`` kg (half a wheelset, e.g. 1300 for a
    2600 kg Class 91 wheelset), ``load`` N static wheel load (+ down, e.g. 103e3), ``radius``
    m rolling radius for the Hertz constant (e.g. 0.46), ``rail_crown_radius`` m (0.3)."""

    m_unsprung: float
    load: float
    radius: float = 0.46
    rail_crown_radius: float = 0.30
    k_primary: float = 0.0
    """Primary vertical stiffness of the wheel's axlebox [N/m], e.g. 2.6e6 (Class 91); the bogie
    above it is held still (its ~5 Hz bounce is far below the 20–60 Hz of the dip)."""
    c_primary: float = 0.0
    """Primary vertical damping of the wheel's axlebox [N·s/m], e.g. 15e3 (Class 91)."""

    def receptance(self, omega: FloatArray) -> NDArray[np.complex128]:
        """Wheel displacement (+ down) per contact force on the wheel (+ up on it) [m/N]:
        ``−1/(k_p − ω² M_u + iω c_p)`` (``1/(M_u ω²)`` for a free unsprung mass)."""
        w = np.asarray(omega, dtype=np.float64)
        return np.asarray(
            -1.0 / (self.k_primary - w * w * self.m_unsprung + 1j * w * self.c_primary), dtype=np.complex128
        )

    def k_hertz(self) -> float:
        """Linearised Hertz stiffness dP/dδ at the static load [N/m], ~1.4e9 for 100 kN."""
        ch = hertz_constant(self.radius, self.rail_crown_radius)
        return float(hertz(hertz_compression(max(self.load, 1.0), ch), ch)[1])


@dataclass(frozen=True)
class TabulatedTrack:
    """A track's vertical point receptance at one rail point, tabulated: ``freqs_hz`` (n,) Hz
    from 0, e.g. 0, 5, ... 200; ``h`` (n,) m/N complex. Linear interpolation between the
    points, the last value above them (the dip's content above ~200 Hz is < 1e-3 of its peak
    at 55 m/s; the contact spring dominates there)."""

    freqs_hz: FloatArray
    h: NDArray[np.complex128]

    def receptance(self, omega: FloatArray) -> NDArray[np.complex128]:
        f = np.asarray(omega, dtype=np.float64) / (2.0 * np.pi)
        re = np.interp(f, self.freqs_hz, self.h.real)
        im = np.interp(f, self.freqs_hz, self.h.imag)
        return np.asarray(re + 1j * im, dtype=np.complex128)


RECEPTANCE_F_MAX_HZ = 200.0
"""Highest frequency of :func:`tabulated_track` [Hz]; a 1 m dip at 55 m/s excites up to ~110 Hz."""
RECEPTANCE_DF_HZ = 5.0
"""Frequency step of :func:`tabulated_track` [Hz]; the track's receptance is smooth at this scale
below its pinned-pinned resonance (~1 kHz): 2.5 Hz moved the validation's peak ΔF by < 0.1 %."""


def tabulated_track(model: TrackModel, rail: str, x: float) -> TabulatedTrack:
    """:class:`TabulatedTrack` of ``model`` at (``rail``, ``x``): 0 to RECEPTANCE_F_MAX_HZ in
    RECEPTANCE_DF_HZ steps (41 sparse complex factorisations, ~0.3 s on the full default site)."""
    fr = np.arange(0.0, RECEPTANCE_F_MAX_HZ + 0.5 * RECEPTANCE_DF_HZ, RECEPTANCE_DF_HZ)
    return TabulatedTrack(np.asarray(fr, dtype=np.float64), point_receptance(model, rail, x, fr))


def point_receptance(model: TrackModel, rail: str, x: float, freqs_hz: FloatArray) -> NDArray[np.complex128]:
    """Vertical point receptance [m/N] of ``model``'s rail ``rail`` at ``x`` (m) at ``freqs_hz``:
    ``N (K − ω² M + iω C)⁻¹ Nᵀ`` with the supports in their gravity contact state (one sparse
    complex factorisation per frequency)."""
    g = StaticSolver(model).solve(model.f_gravity)
    K = model.K_with_supports(g.active)
    C = model.C_with_supports(g.active)
    M = model.M
    dofs, N = model.rails[rail].interp(float(x))
    f = np.zeros(model.n_dof, dtype=np.complex128)
    f[dofs] = N
    out = np.empty(len(freqs_hz), dtype=np.complex128)
    for i, fr in enumerate(np.asarray(freqs_hz, dtype=np.float64)):
        w = 2.0 * np.pi * float(fr)
        A = sp.csc_matrix(K - (w * w) * M + (1j * w) * C)
        u = spl.splu(A).solve(f)
        out[i] = complex(np.asarray(u)[dofs] @ N)
    return out


def effective_track(
    model: TrackModel, rail: str, x: float, m_unsprung: float, n_iter: int = 2
) -> EffectiveTrack:
    """Fit :class:`EffectiveTrack` to ``model``'s receptance at (``rail``, ``x``): ``k`` from
    the static value, ``m`` and ``c`` from the dynamic stiffness 1/H at the coupled frequency
    f = √(k/(m_u + m))/2π (``m_unsprung`` kg per wheel), iterated ``n_iter`` times from m = 0."""
    h0 = point_receptance(model, rail, x, np.array([0.0]))[0]
    k = 1.0 / float(h0.real)
    m, c, f = 0.0, 0.0, 0.0
    for _ in range(max(1, n_iter)):
        f = float(np.sqrt(k / (m_unsprung + m)) / (2.0 * np.pi))
        w = 2.0 * np.pi * f
        z = 1.0 / point_receptance(model, rail, x, np.array([f]))[0]
        m = max((k - float(z.real)) / (w * w), 0.0)
        c = max(float(z.imag) / w, 0.0)
    return EffectiveTrack(k, m, c, f)


def force_of_trajectory(
    eta_t: FloatArray, dt: float, wheel: Wheel, track: Track, rigid_contact: bool = False
) -> FloatArray:
    """ΔF(t) [N, + down = more load] of the wheel for the dip trajectory ``eta_t`` (m, + down,
    sampled at ``dt`` s, zero at both ends: pad it) by FFT. ``rigid_contact``: 1/k_H = 0."""
    return response_of_trajectory(eta_t, dt, wheel, track, rigid_contact)[0]


def response_of_trajectory(
    eta_t: FloatArray, dt: float, wheel: Wheel, track: Track, rigid_contact: bool = False
) -> tuple[FloatArray, FloatArray]:
    """(ΔF(t) [N, + down], rail deflection under the wheel z_r(t) [m, + down]) as
    :func:`force_of_trajectory`; ``z_r = H_t ΔF``."""
    n = int(eta_t.size)
    e_hat = np.fft.rfft(np.asarray(eta_t, dtype=np.float64))
    w = np.asarray(2.0 * np.pi * np.fft.rfftfreq(n, dt), dtype=np.float64)
    den = np.zeros(w.size, dtype=np.complex128)
    ok = w > 0.0
    # contact: ΔF = k_H (z_w − z_r − η), z_w = R_w ΔF, z_r = H_t ΔF
    hertz = 0.0 if rigid_contact else 1.0 / wheel.k_hertz()
    den[ok] = hertz + track.receptance(w[ok]) - wheel.receptance(w[ok])
    f_hat = np.zeros(w.size, dtype=np.complex128)
    f_hat[ok] = -e_hat[ok] / den[ok]  # ω = 0: no static force change (the wheel follows the dip)
    z_hat = np.zeros(w.size, dtype=np.complex128)
    z_hat[ok] = track.receptance(w[ok]) * f_hat[ok]
    return (
        np.asarray(np.fft.irfft(f_hat, n), dtype=np.float64),
        np.asarray(np.fft.irfft(z_hat, n), dtype=np.float64),
    )


def dip_force(
    x_rel: FloatArray,
    speed: float,
    depth: float,
    length: float,
    wheel: Wheel,
    track: Track,
    rigid_contact: bool = False,
) -> FloatArray:
    """ΔF [N, + down] when the wheel is at ``x_rel`` (m from the dip centre, direction of
    travel) of a raised-cosine dip (:func:`~crossover_twin.core.excitation.weld_dip`) of
    ``depth`` (m, + down) and ``length`` (m) at ``speed`` (m/s). 0 before the dip and beyond
    the record (RECORD_S − LEAD_S after the dip's start)."""
    if speed <= 0.0 or length <= 0.0:
        raise config_error("speed" if speed <= 0.0 else "dip length", speed if speed <= 0.0 else length,
                           "> 0 (m/s, m)")
    n = int(round(RECORD_S / DT_S))
    t = DT_S * np.arange(n)
    # wheel position relative to the dip centre
    xr = np.asarray(-0.5 * length - LEAD_S * speed + speed * t, dtype=np.float64)
    eta = weld_dip(xr, 0.0, float(depth), float(length))
    f = force_of_trajectory(eta, DT_S, wheel, track, rigid_contact)
    q = np.asarray(x_rel, dtype=np.float64)
    return np.asarray(np.interp(q, xr, f, left=0.0, right=0.0), dtype=np.float64)


def jenkins_p2(two_alpha: float, speed: float, wheel: Wheel, track: EffectiveTrack) -> float:
    """Jenkins et al. (1974) P2 increment [N] over the static load for a dipped joint of total
    angle ``two_alpha`` (rad) at ``speed`` (m/s):
    ``2α v √(M_u/(M_u+m_t)) [1 − π c_t / (4 √(k_t (M_u+m_t)))] √(k_t M_u)``."""
    mu, mt, kt, ct = wheel.m_unsprung, track.m, track.k, track.c
    return float(
        two_alpha * speed * np.sqrt(mu / (mu + mt)) * (1.0 - np.pi * ct / (4.0 * np.sqrt(kt * (mu + mt))))
        * np.sqrt(kt * mu)
    )
