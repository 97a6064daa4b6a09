"""The constitutive laws of the vehicle–track model, each written once.

Every numba kernel and every Python path of core evaluates these laws by calling the functions
here; ``test/core/test_laws.py`` checks each against its reference and fails when one of the
formulas is written out anywhere else in the package. To change a law, edit it here.

The scalar laws are ``@njit(inline="always")`` so the kernels pay no call; the ``*_array``
helpers apply the same scalar law element by element for the Python paths (arrays of springs
or wheels). Their parameters (C_H, k, gap, ...) are run-time arguments, never numba
compile-time globals, so a cached kernel cannot hide a change of a parameter.

* **Hertz with loss of contact** (thesis eq. 3.12): ``P = C_H max(0, δ)^{3/2}``, δ [m] the
  wheel–rail compression (positive = overlap), C_H [N/m^1.5] from
  :meth:`crossover_twin.core.contact.HertzContact.c_h`, e.g. 0.94e11.
* **The tensionless gap spring** (thesis eq. 5.1 / 5.3, in absolute displacement): a
  trackbed spring of compression d [m] (positive = into the ballast) and gap g ≥ 0 [m] is in
  contact when ``d > g``; its elastic stretch is ``max(0, d − g)``. A linear spring is always in
  contact with stretch d.
* **Eq. 5.2, the equivalent stiffness of a voided rigid bearer**: ``K_eq = K / (1 + gap_mm)``.
* **USP in series** (eq. 4.4): ``1/K_eq = 1/K_USP + 1/K_support``; ``K_USP = ∞`` means no pad.
* **The Kelvin damping rule** (eq. 4.5): a spring k [N/m] with loss factor η at the reference
  frequency f [Hz] gets the dashpot ``c = η k / (2π f)`` [N·s/m] (rail pads: η 0.6 at 250 Hz).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


# -- Hertz ------------------------------------------------------------------------------------
@njit(inline="always", cache=True)
def hertz(delta: float, c_h: float) -> tuple[float, float]:
    """(P [N], dP/dδ [N/m]) of the Hertz law at compression ``delta`` [m]; (0, 0) off the rail."""
    if delta <= 0.0:
        return 0.0, 0.0
    r = np.sqrt(delta)
    return c_h * delta * r, 1.5 * c_h * r


@njit(inline="always", cache=True)
def hertz_compression(P: float, c_h: float) -> float:
    """The compression δ [m] at which the Hertz law carries ``P`` [N] (0 for P ≤ 0)."""
    if P <= 0.0:
        return 0.0
    return (P / c_h) ** (2.0 / 3.0)


@njit(cache=True)
def hertz_array(delta: FloatArray, c_h: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(P, dP/dδ) of :func:`hertz` per element of ``delta`` (n,) with ``c_h`` (n,)."""
    n = delta.shape[0]
    P = np.empty(n)
    dP = np.empty(n)
    for i in range(n):
        P[i], dP[i] = hertz(delta[i], c_h[i])
    return P, dP


@njit(cache=True)
def hertz_compression_array(P: FloatArray, c_h: FloatArray) -> FloatArray:
    """:func:`hertz_compression` per element of ``P`` (n,) with ``c_h`` (n,)."""
    out = np.empty(P.shape[0])
    for i in range(P.shape[0]):
        out[i] = hertz_compression(P[i], c_h[i])
    return out


# -- trackbed springs -------------------------------------------------------------------------
@njit(inline="always", cache=True)
def support_in_contact(d: float, gap: float, nonlinear: bool) -> bool:
    """Whether a trackbed spring of compression ``d`` [m] and ``gap`` [m] carries force."""
    return (not nonlinear) or d > gap


@njit(inline="always", cache=True)
def support_stretch(d: float, gap: float, nonlinear: bool) -> float:
    """Elastic stretch [m] of a trackbed spring: ``max(0, d − gap)`` if tensionless/gapped, else d."""
    if nonlinear:
        p = d - gap
        return p if p > 0.0 else 0.0
    return d


@njit(cache=True)
def support_in_contact_array(d: FloatArray, gap: FloatArray, nonlinear: BoolArray) -> BoolArray:
    """:func:`support_in_contact` per spring."""
    out = np.empty(d.shape[0], dtype=np.bool_)
    for i in range(d.shape[0]):
        out[i] = support_in_contact(d[i], gap[i], nonlinear[i])
    return out


@njit(cache=True)
def support_stretch_array(d: FloatArray, gap: FloatArray, nonlinear: BoolArray) -> FloatArray:
    """:func:`support_stretch` per spring."""
    out = np.empty(d.shape[0])
    for i in range(d.shape[0]):
        out[i] = support_stretch(d[i], gap[i], nonlinear[i])
    return out


@njit(inline="always", cache=True)
def voided_stiffness(k: float, gap_m: float) -> float:
    """Eq. 5.2: stiffness [N/m] of a rigid bearer side over a void of ``gap_m`` [m] (gap in mm)."""
    return k / (1.0 + 1e3 * gap_m)


@njit(inline="always", cache=True, error_model="numpy")
def series_stiffness(k_a: float, k_b: float) -> float:
    """Two springs in series [N/m] (eq. 4.4: a USP under the trackbed); k = ∞ is a rigid link."""
    return 1.0 / (1.0 / k_a + 1.0 / k_b)


@njit(inline="always", cache=True)
def kelvin_damping(k: float, loss_factor: float, f_hz: float) -> float:
    """Eq. 4.5: dashpot [N·s/m] of a Kelvin element of stiffness ``k`` [N/m] and loss factor
    ``loss_factor`` [-] at ``f_hz`` [Hz]."""
    return loss_factor * k / (2.0 * math.pi * f_hz)


@njit(cache=True)
def voided_stiffness_array(k: FloatArray, gap_m: FloatArray) -> FloatArray:
    """:func:`voided_stiffness` per spring."""
    out = np.empty(k.shape[0])
    for i in range(k.shape[0]):
        out[i] = voided_stiffness(k[i], gap_m[i])
    return out


@njit(cache=True)
def series_stiffness_array(k_a: FloatArray, k_b: FloatArray) -> FloatArray:
    """:func:`series_stiffness` per spring."""
    out = np.empty(k_a.shape[0])
    for i in range(k_a.shape[0]):
        out[i] = series_stiffness(k_a[i], k_b[i])
    return out


@njit(cache=True)
def kelvin_damping_array(k: FloatArray, loss_factor: float, f_hz: float) -> FloatArray:
    """:func:`kelvin_damping` per spring."""
    out = np.empty(k.shape[0])
    for i in range(k.shape[0]):
        out[i] = kelvin_damping(k[i], loss_factor, f_hz)
    return out


@njit(cache=True)
def support_in_contact_columns(D: FloatArray, gap: FloatArray, nonlinear: BoolArray) -> BoolArray:
    """:func:`support_in_contact` of ``D`` (n_springs, m): m states of the same springs."""
    out = np.empty(D.shape, dtype=np.bool_)
    for i in range(D.shape[0]):
        for j in range(D.shape[1]):
            out[i, j] = support_in_contact(D[i, j], gap[i], nonlinear[i])
    return out


@njit(cache=True)
def support_stretch_columns(D: FloatArray, gap: FloatArray, nonlinear: BoolArray) -> FloatArray:
    """:func:`support_stretch` of ``D`` (n_springs, m): m states of the same springs."""
    out = np.empty(D.shape)
    for i in range(D.shape[0]):
        for j in range(D.shape[1]):
            out[i, j] = support_stretch(D[i, j], gap[i], nonlinear[i])
    return out
