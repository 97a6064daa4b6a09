"""Void growth under traffic: a cumulative ballast-settlement law, fitted to campaigns, and when
each void passes a threshold.

The law. Sato's cumulative settlement law (Sato, Y. (1995), "Japanese studies on deterioration of
ballasted track", *Vehicle System Dynamics* 24 (sup1), 197–208; reviewed in Dahlberg, T. (2001),
"Some railroad settlement models — a critical review", *Proc. IMechE Part F* 215, 289–300)
writes the settlement after N load cycles as

    s(N) = γ (1 − exp(−α N)) + β N,

a consolidation term that is spent within the first months after tamping, and a linear term
whose rate β grows with the load on the ballast. For that rate we take the power of the ballast
force of the Varandas-type law (Varandas, J. N., Hölscher, P. and Silva, M. A. G. (2014),
"Settlement of ballasted track under traffic loading: application to transition zones",
*Proc. IMechE Part F* 228 (3), 242–259: settlement per cycle ∝ (F / F₀)^m):

    β(F) = β_ref · (F / F_ref)^m.

A void under a bearer side is the settlement of that support that its rail and bearer bridge
over, so on a site in service (consolidation spent) its gap grows as

    g_i(N) = g0_i + β_ref · (F_i / F_ref)^m · N,                       (:func:`void_gap`)

N axle passes since the reference campaign, F_i the ballast force the model computes at that
bearer side under an axle (without the void: the load the sound support would carry, higher
at the switch and the nose, thesis §6.1 Fig. 6.3), F_ref = :data:`F_REF_N`. The parameters
g0_i (one per void), ln β_ref and m (shared by the site's voids) are fitted by weighted least
squares to the gaps of two or more campaigns with their stated uncertainties
(:func:`fit_void_growth`); m needs voids of different ballast forces and is otherwise held
(``m_fixed``). The threshold crossing ``N* = (g_thr − g0_i) / β(F_i)`` and its interval come
from draws of the fitted parameters (:func:`threshold_crossing`). Units: gaps [m], forces [N],
N [axle passes].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from crossover_twin.errors import config_error

FloatArray = NDArray[np.float64]

F_REF_N = 40e3
"""Reference ballast force [N]: about what a plain-line bearer side of the default site carries
in the 100 kN-per-rail load case of :func:`ballast_force_under_axle` (37-42 kN)."""
Z90 = 1.6448536269514722
"""Two-sided 90 % normal quantile."""


def void_gap(
    g0: float | FloatArray, beta_ref: float, m: float, force: float | FloatArray, n_axles: float | FloatArray
) -> FloatArray:
    """Gap [m] after ``n_axles`` axle passes of a void that had ``g0`` [m] at N = 0, under
    ballast force ``force`` [N]: the long-term branch of the law (module docstring)."""
    f = np.asarray(force, dtype=np.float64)
    return np.asarray(g0 + beta_ref * (f / F_REF_N) ** m * np.asarray(n_axles, dtype=np.float64))


@dataclass(frozen=True)
class VoidHistory:
    """One void's measured gaps over the campaigns."""

    key: str
    """Where it is, e.g. ``"down 47 6ft"``."""
    force_n: float
    """Ballast force the model computes at that bearer side under an axle, without the void [N]."""
    n_axles: FloatArray
    """Axle passes of each campaign since the reference [-], one per measured gap."""
    gap_m: FloatArray
    """Fitted gap of each campaign [m]."""
    sigma_m: FloatArray
    """Standard uncertainty of each gap [m] (e.g. the 90 % interval's half-width / 1.645)."""


@dataclass(frozen=True)
class GrowthFit:
    """The fitted law: estimate, covariance and 90 % intervals of (g0_1..g0_k, ln β_ref, m)."""

    keys: tuple[str, ...]
    forces_n: FloatArray
    params: FloatArray
    """(k + 2,) g0 of each void [m], ln β_ref [ln(m per axle)], m [-]."""
    cov: FloatArray
    """(k + 2, k + 2) covariance (m held: zero row and column)."""
    m_fitted: bool
    chi2: float
    dof: int
    extra: dict[str, float] = field(default_factory=dict)

    @property
    def beta_ref(self) -> float:
        """Gap growth rate under F_REF_N [m per axle pass]."""
        return float(math.exp(self.params[-2]))

    @property
    def m(self) -> float:
        return float(self.params[-1])

    def interval(self, i: int) -> tuple[float, float]:
        """90 % interval of parameter ``i`` (normal approximation)."""
        s = math.sqrt(max(float(self.cov[i, i]), 0.0))
        return float(self.params[i] - Z90 * s), float(self.params[i] + Z90 * s)

    def rate(self, i: int) -> float:
        """Gap growth rate of void ``i`` [m per axle pass]."""
        return float(self.beta_ref * (self.forces_n[i] / F_REF_N) ** self.m)


def fit_void_growth(
    history: list[VoidHistory], m_fixed: float | None = None, m_start: float = 1.0
) -> GrowthFit:
    """Weighted least squares of :func:`void_gap` to every void's gaps.

    ``m_fixed``: hold the force exponent (it is held anyway when the voids' forces differ by
    less than 10 %, where the data cannot tell m from β_ref). Raises ``ConfigError`` (a
    ``ValueError``) without at least two campaigns of one void with a positive growth to fit.
    """
    if not history:
        raise config_error("void history", [], "at least one void")
    k = len(history)
    forces = np.array([h.force_n for h in history], dtype=np.float64)
    if not np.all(np.isfinite(forces) & (forces > 0)):
        raise config_error("ballast force", forces.min() if forces.size else None, "finite and > 0 N")
    n_obs = sum(int(h.gap_m.size) for h in history)
    spread = float(forces.max() / forces.min())
    fit_m = m_fixed is None and k >= 2 and spread > 1.1
    m0 = m_start if m_fixed is None else float(m_fixed)
    n_free = k + 1 + int(fit_m)
    if n_obs <= n_free - 1 or max(h.gap_m.size for h in history) < 2:
        raise config_error("campaigns of a void", max(h.gap_m.size for h in history),
                           "at least two campaigns of one void, more observations than parameters")
    # start: g0 from the first gap, β_ref from the mean slope
    slopes = []
    for h in history:
        if h.gap_m.size >= 2 and np.ptp(h.n_axles) > 0:
            s = np.polyfit(h.n_axles, h.gap_m, 1)[0] / (h.force_n / F_REF_N) ** m0
            if s > 0:
                slopes.append(s)
    ln_b0 = math.log(float(np.median(slopes))) if slopes else math.log(1e-12)
    x0 = np.concatenate([[float(h.gap_m[0]) for h in history], [ln_b0], [m0] if fit_m else []])

    def resid(x: FloatArray) -> FloatArray:
        m = x[k + 1] if fit_m else m0
        out = []
        for i, h in enumerate(history):
            g = void_gap(x[i], math.exp(x[k]), m, h.force_n, h.n_axles)
            out.append((g - h.gap_m) / h.sigma_m)
        return np.concatenate(out)

    sol = least_squares(resid, x0, method="lm", x_scale="jac")
    J = sol.jac
    cov_free = np.linalg.pinv(J.T @ J)
    cov = np.zeros((k + 2, k + 2))
    cov[: k + 1 + int(fit_m), : k + 1 + int(fit_m)] = cov_free
    params = np.concatenate([sol.x[: k + 1], [sol.x[k + 1] if fit_m else m0]])
    r = resid(sol.x)
    return GrowthFit(
        tuple(h.key for h in history),
        forces,
        params,
        cov,
        fit_m,
        float(r @ r),
        int(r.size - n_free),
    )


@dataclass(frozen=True)
class Crossing:
    """When a void's gap passes a threshold [axle passes from the reference campaign]."""

    key: str
    n_axles: float
    """Estimate (inf: it does not grow; 0: already past)."""
    interval: tuple[float, float]
    """90 % interval (from parameter draws; inf when under 5 % of the draws grow to it)."""


def threshold_crossing(
    fit: GrowthFit, threshold_m: float, n_draws: int = 4000, seed: int = 0
) -> list[Crossing]:
    """Per void, the axle passes at which its gap reaches ``threshold_m`` [m], with a 90 %
    interval from ``n_draws`` draws of the fitted parameters (normal, the fit's covariance)."""
    rng = np.random.default_rng(seed)
    k = len(fit.keys)
    draws = rng.multivariate_normal(fit.params, fit.cov, size=n_draws, method="eigh")
    out = []

    def n_star(force: float, g0: FloatArray, ln_b: FloatArray, m: FloatArray) -> FloatArray:
        rate = np.exp(ln_b) * (force / F_REF_N) ** m
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            n = np.where(g0 >= threshold_m, 0.0, (threshold_m - g0) / rate)
        return np.where(np.isfinite(n) & (n >= 0), n, np.inf)

    for i, key in enumerate(fit.keys):
        f = float(fit.forces_n[i])
        est = float(n_star(f, np.array(fit.params[i]), np.array(fit.params[k]), np.array(fit.params[k + 1])))
        samples = n_star(f, draws[:, i], draws[:, k], draws[:, k + 1])
        lo, hi = (float(v) for v in np.quantile(samples, [0.05, 0.95]))
        out.append(Crossing(key, est, (lo, hi)))
    return out


def ballast_force_under_axle(
    model: object, places: list[tuple[str, int, str]], load_per_rail: float = 100e3
) -> FloatArray:
    """Ballast force [N] at each ``(line, bearer, side)`` when ``load_per_rail`` [N] stands on
    each running rail of that line above that bearer (the thesis' 100 kN static load case,
    §6.1), less the gravity preload: the share of an axle that bearer side carries (about 43 %
    of a wheel load on plain line, more at the switch and the nose). ``model`` is a
    :class:`~crossover_twin.core.track.model.TrackModel` (give it without the voids: the force
    the sound support carries)."""
    from crossover_twin.core.solver.static import StaticSolver, solve_gravity

    solver = StaticSolver(model)  # type: ignore[arg-type]
    g = solve_gravity(model, solver)  # type: ignore[arg-type]
    si = model.seat_info  # type: ignore[attr-defined]
    R = model.rail_seat  # type: ignore[attr-defined]
    rail_dof = R.indices[R.indptr[:-1]]
    S, labels = model.supports.side_matrix()  # type: ignore[attr-defined]
    row_of = {lab: i for i, lab in enumerate(labels)}
    base = S @ g.support_force
    out = np.full(len(places), np.nan)
    for j, (line, bearer, side) in enumerate(places):
        rows = np.nonzero((si.line == line) & (si.bearer == bearer))[0]
        key = (line, int(bearer), side)
        if rows.size == 0 or key not in row_of:
            continue
        f = np.array(model.f_gravity, dtype=np.float64)  # type: ignore[attr-defined]
        np.add.at(f, rail_dof[rows], load_per_rail)
        res = solver.solve(f, u0=g.u)
        out[j] = float((S @ res.support_force)[row_of[key]] - base[row_of[key]])
    return out
