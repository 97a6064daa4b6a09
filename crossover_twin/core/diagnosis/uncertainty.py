"""Uncertainty of what the calibration tells the user: 90 % intervals and place weights.

* :func:`profile_interval` — the profile-likelihood interval of one parameter: given ``f(x)``,
  the penalised misfit J minimised over the nuisance parameters with ``x`` held fixed, the
  interval is where ``f`` stays within CHI2_90 (2.71, the χ²₁ 90 % quantile) of its minimum.
  Each side is bracketed outwards from the estimate (the next trial extrapolated from
  ``√(f − f_min)``, which is linear in ``x`` for a quadratic profile), then the crossing is
  found by regula falsi on ``√(f − f_min) − √2.71`` inside the bracket; the interval is clipped
  at the parameter's bounds, and a side whose bound is reached before the rise says so.
* :func:`place_weights` — the BIC-style posterior over alternative places of one effect: the
  diagnosis scores are penalised misfit drops (≈ −2 ln of the likelihood ratio with the BIC
  penalty), so a place's weight is ∝ exp(score/2), normalised over the places compared.
* :func:`laplace_intervals` — the Laplace approximation of the stiffness posterior at a fit:
  θ = ln k has covariance (Aᵀ A)⁻¹, A the penalised system's Jacobian (the data rows J/σ and
  the prior rows M), and the 90 % interval of k is exp(θ ± 1.645 σ_θ), clipped at the bounds.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crossover_twin.errors import config_error

FloatArray = NDArray[np.float64]

CHI2_90 = 2.705543454095404
"""The χ²₁ 90 % quantile: a profile's 90 % interval is where J stays within this of its minimum."""
Z90 = 1.6448536269514722
"""The standard normal 95 % quantile: a two-sided 90 % interval is ±Z90 σ."""
RISE_TOL = 0.1
"""A crossing is accepted when √(J − J_min) is within this fraction of √CHI2_90 (J within
about ±20 % of the 2.71 rise, i.e. the end within ~10 % of its distance from the estimate)."""
PLACE_MIN_WEIGHT = 0.01
"""Places with a smaller weight are not listed."""


@dataclass(frozen=True)
class ProfileInterval:
    """A profile interval: ``lo``..``hi`` (where J − ``j_min`` = ``rise`` by interpolation),
    ``lo_end`` / ``hi_end`` how each end was set (``"rise"``: J rose by ``rise``; ``"bound"``: the
    parameter's bound was reached first; ``"open"``: the evaluation budget ran out first, the
    end is the farthest value tried), ``x_min`` / ``j_min`` the lowest profile point found,
    ``points`` every (x, J) evaluated."""

    lo: float
    hi: float
    lo_end: str
    hi_end: str
    x_min: float
    j_min: float
    rise: float
    points: tuple[tuple[float, float], ...]

    @property
    def n_evals(self) -> int:
        return len(self.points)


def profile_interval(
    f: Callable[[float], float],
    x_hat: float,
    lo: float,
    hi: float,
    step: float,
    rise: float = CHI2_90,
    max_evals: int = 15,
    tol: float | None = None,
) -> ProfileInterval:
    """The profile interval of a parameter estimated at ``x_hat`` within ``lo``..``hi``: where the
    profile ``f`` (J minimised over everything else at a fixed parameter value) rises by ``rise``
    above its minimum. ``step`` is the first trial's distance from ``x_hat`` (the parameter's
    natural scale); each side then needs about 2-4 evaluations. A side whose profile stops
    rising (two trials within 5 % in √ΔJ) is tried at its bound next. When the estimate is not
    the lowest point, one parabolic step through the lowest point and its neighbours, and the
    crossings refined again about the new minimum. ``tol``: a bracket narrower than this is not
    refined further (default ``step``/100). A non-finite ``f`` counts as a rise (the model is
    not viable there). At most ``max_evals`` evaluations in all."""
    if not (math.isfinite(x_hat) and lo <= x_hat <= hi):
        raise config_error("profile_interval x_hat", x_hat, f"a number within {lo:g} ... {hi:g}")
    if not (math.isfinite(step) and step > 0):
        raise config_error("profile_interval step", step, "a number > 0")
    tol = step / 100.0 if tol is None else tol
    pts: dict[float, float] = {}

    def ev(x: float) -> float:
        x = float(min(max(x, lo), hi))
        if x not in pts:
            v = float(f(x))
            pts[x] = v if math.isfinite(v) else math.inf
        return pts[x]

    ev(x_hat)
    s_rise = math.sqrt(rise)

    def j_min() -> float:
        return min(pts.values())

    def s_of(x: float) -> float:
        d = pts[x] - j_min()
        return math.inf if not math.isfinite(d) else math.sqrt(max(d, 0.0))

    def refine(d: float, budget: int, x0: float = x_hat) -> None:
        """Regula falsi on √ΔJ − √rise inside the bracket on the side ``d`` of ``x0``, a
        bisection after the same end was kept twice (a one-sided convergence)."""
        inner, outer = _bracket(pts, x0, d, j_min(), rise)
        kept: list[int] = []
        while inner is not None and outer is not None and len(pts) < budget and abs(outer - inner) > tol:
            g_in, g_out = s_of(inner) - s_rise, s_of(outer) - s_rise
            if abs(g_in) <= RISE_TOL * s_rise or abs(g_out) <= RISE_TOL * s_rise:
                break
            if not math.isfinite(g_out) or kept[-2:] in ([1, 1], [-1, -1]):
                x_new = 0.5 * (inner + outer)
            else:
                t = min(max(-g_in / (g_out - g_in), 0.02), 0.98)
                x_new = inner + t * (outer - inner)
            ev(x_new)
            kept.append(1 if s_of(x_new) >= s_rise else -1)
            inner, outer = _bracket(pts, x0, d, j_min(), rise)

    per_side = max((max_evals - 3) // 2, 1)
    for d in (-1.0, 1.0):
        budget = len(pts) + per_side
        bound = lo if d < 0 else hi
        x_in = x_hat
        dist = step
        # bracket: walk outwards until J rose by ``rise`` or the bound is reached
        while len(pts) < budget and abs(bound - x_in) > 0.0:
            x_out = float(min(max(x_hat + d * dist, lo), hi))
            if (x_out - x_in) * d <= 0.0:
                break
            ev(x_out)
            s = s_of(x_out)
            if s >= s_rise or x_out == bound:
                break
            flat = x_in != x_hat and s <= 1.05 * s_of(x_in)
            x_in = x_out
            if flat:
                # the profile stopped rising (e.g. a gap beyond which the rail seat never
                # touches): only the bound can end this side
                dist = abs(bound - x_hat)
                continue
            # the next trial: where a quadratic profile through the minimum would reach the rise
            # (√ΔJ linear in the distance), a little beyond it, at least 1.5x and at most 4x as far
            grow = 1.15 * s_rise / s if s > 0 else 4.0
            dist = abs(x_out - x_hat) * min(max(grow, 1.5), 4.0)
        refine(d, budget)
    # the estimate may sit off the profile's minimum (a grid value): one parabolic step through
    # the lowest point and its neighbours, and where it is lower, the crossings refined again
    xs = sorted(pts)
    xm = min(xs, key=lambda x: pts[x])
    k = xs.index(xm)
    if 0 < k < len(xs) - 1 and all(math.isfinite(pts[x]) for x in xs[k - 1 : k + 2]):
        (x0, f0), (x1, f1), (x2, f2) = ((x, pts[x]) for x in xs[k - 1 : k + 2])
        den = (x0 - x1) * (x0 - x2) * (x1 - x2)
        qa = (x2 * (f1 - f0) + x1 * (f0 - f2) + x0 * (f2 - f1)) / den
        qb = (x2 * x2 * (f0 - f1) + x1 * x1 * (f2 - f0) + x0 * x0 * (f1 - f2)) / den
        if qa > 0:
            xv = min(max(-qb / (2 * qa), x0), x2)
            if abs(xv - x1) > tol and xv not in pts:
                before = j_min()
                ev(xv)
                if j_min() < before - 0.05 * rise:
                    for d in (-1.0, 1.0):
                        refine(d, len(pts) + 2, xv)
    return _finish(pts, lo, hi, rise)


def _bracket(
    pts: dict[float, float], x0: float, d: float, jm: float, rise: float
) -> tuple[float | None, float | None]:
    """(inner, outer): on the side ``d`` of ``x0``, the first evaluated point whose rise reaches
    ``rise`` (outer) and the evaluated point just inside it (inner); (None, None) without one."""
    side = sorted((x for x in pts if (x - x0) * d >= 0.0), key=lambda x: abs(x - x0))
    prev = None
    for x in side:
        if pts[x] - jm >= rise:
            return prev, x
        prev = x
    return None, None


def _finish(pts: dict[float, float], lo: float, hi: float, rise: float) -> ProfileInterval:
    """The interval from the evaluated points: around the lowest one, on each side the crossing
    of ``rise`` interpolated on √ΔJ between the last point below and the first point above it."""
    jm = min(pts.values())
    x_min = min(x for x in pts if pts[x] == jm)
    ends: list[tuple[float, str]] = []
    for d in (-1.0, 1.0):
        bound = lo if d < 0 else hi
        side = sorted((x for x in pts if (x - x_min) * d >= 0.0), key=lambda x: abs(x - x_min))
        end: tuple[float, str] | None = None
        prev = x_min
        for x in side[1:]:
            dj = pts[x] - jm
            if dj >= rise:
                s0 = math.sqrt(max(pts[prev] - jm, 0.0))
                if math.isfinite(dj):
                    s1 = math.sqrt(dj)
                    t = (math.sqrt(rise) - s0) / (s1 - s0) if s1 > s0 else 1.0
                else:
                    t = 0.5
                end = (prev + t * (x - prev), "rise")
                break
            prev = x
        if end is None:
            far = side[-1]
            end = (far, "bound") if far == bound else (far, "open")
        ends.append(end)
    (a, a_end), (b, b_end) = ends
    pts_sorted = tuple(sorted(pts.items()))
    return ProfileInterval(float(a), float(b), a_end, b_end, float(x_min), float(jm), rise, pts_sorted)


def place_weights(scores: list[float]) -> FloatArray:
    """Weights ∝ exp(score/2) of alternatives whose scores are penalised misfit drops (a
    BIC-style posterior over them), normalised to sum to 1; a non-finite score weighs 0."""
    s = np.asarray(scores, dtype=np.float64)
    ok = np.isfinite(s)
    w = np.zeros(s.shape)
    if not ok.any():
        return w
    w[ok] = np.exp(0.5 * (s[ok] - np.max(s[ok])))
    return np.asarray(w / w.sum())


@dataclass(frozen=True)
class LaplaceIntervals:
    """Per parameter θ = ln k: ``theta`` at the fit, ``sigma`` (posterior σ of θ), ``lo`` / ``hi``
    the 90 % interval of k = exp(θ ± Z90 σ) clipped at ``k_min`` / ``k_max`` (N/m), ``at_bound``
    "lower"/"upper" where the fit itself sits at a stiffness bound (the Gaussian approximation
    does not hold there) else None, ``wall_s`` the time it took."""

    theta: FloatArray
    sigma: FloatArray
    lo: FloatArray
    hi: FloatArray
    at_bound: tuple[str | None, ...]
    wall_s: float = 0.0


def laplace_intervals(
    A: FloatArray, theta: FloatArray, k_min: float, k_max: float, z: float = Z90
) -> LaplaceIntervals:
    """The Laplace intervals of k = exp(θ) from the penalised system's Jacobian ``A`` (rows:
    the data residuals over their σ, then the prior rows; columns: θ): covariance (AᵀA)⁻¹
    (a pseudo-inverse when AᵀA is singular: a parameter nothing constrains gets σ = inf)."""
    A = np.asarray(A, dtype=np.float64)
    th = np.asarray(theta, dtype=np.float64)
    H = A.T @ A
    try:
        L = np.linalg.cholesky(H)
        Linv = np.linalg.solve(L, np.eye(H.shape[0]))
        var = np.sum(Linv * Linv, axis=0)
    except np.linalg.LinAlgError:
        var = np.diag(np.linalg.pinv(H))
        var = np.where(var > 0, var, np.inf)
    sig = np.sqrt(var)
    lo = np.clip(np.exp(th - z * sig), k_min, k_max)
    hi = np.clip(np.exp(th + z * sig), k_min, k_max)
    k = np.exp(th)
    at = tuple("lower" if kk <= k_min * 1.02 else ("upper" if kk >= k_max * 0.98 else None) for kk in k)
    return LaplaceIntervals(th, sig, lo, hi, at)
