"""The void-growth forecast (core/forecast.py) on a synthetic history made by its own law.

Four voids under ballast forces of 25-45 kN, gaps measured in three campaigns (years 0, 3, 6 at
660 000 axle passes a year) with Gaussian noise of the stated sigma; the fit must recover the
law's parameters within their stated 90 % intervals, and over many such histories those
intervals must cover the truth about 90 % of the time (the intervals mean what they say).
"""

from __future__ import annotations

import numpy as np

from crossover_twin.analysis.validation import Check, case
from crossover_twin.core.forecast import F_REF_N, VoidHistory, fit_void_growth, threshold_crossing, void_gap

AREA = "forecast"
TRUTH = {"beta_ref": 4e-10, "m": 1.5}
FORCES_N = (25e3, 32e3, 38e3, 45e3)
G0_M = (1.0e-3, 1.5e-3, 0.8e-3, 1.2e-3)
YEARS = (0.0, 3.0, 6.0)
AXLES_PER_YEAR = 6.6e5
SIGMA_M = 0.08e-3


def synthetic_history(seed: int, sigma_m: float = SIGMA_M) -> list[VoidHistory]:
    """Gaps made by the law with the truth's parameters plus N(0, sigma) noise."""
    rng = np.random.default_rng(seed)
    n = np.asarray(YEARS) * AXLES_PER_YEAR
    out = []
    for i, (f, g0) in enumerate(zip(FORCES_N, G0_M, strict=True)):
        g = void_gap(g0, TRUTH["beta_ref"], TRUTH["m"], f, n) + rng.normal(0.0, sigma_m, n.size)
        out.append(VoidHistory(f"down {40 + i} 6ft", f, n, g, np.full(n.size, sigma_m)))
    return out


def coverage(n_histories: int = 300) -> tuple[float, float]:
    """Share of histories whose 90 % interval holds the true ln beta_ref, and the true m."""
    hit_b = hit_m = 0
    for seed in range(n_histories):
        fit = fit_void_growth(synthetic_history(seed))
        k = len(fit.keys)
        lo, hi = fit.interval(k)
        hit_b += lo <= np.log(TRUTH["beta_ref"]) <= hi
        lo, hi = fit.interval(k + 1)
        hit_m += lo <= TRUTH["m"] <= hi
    return hit_b / n_histories, hit_m / n_histories


@case(AREA, "settlement law fitted to a synthetic history made by the same law")
def forecast_recovers_the_law() -> list[Check]:
    fit = fit_void_growth(synthetic_history(2019))
    k = len(fit.keys)
    lo_b, hi_b = (float(np.exp(v)) for v in fit.interval(k))
    lo_m, hi_m = fit.interval(k + 1)
    thr = 3e-3
    cross = threshold_crossing(fit, thr)
    true_n = [
        (thr - g0) / (TRUTH["beta_ref"] * (f / F_REF_N) ** TRUTH["m"])
        for f, g0 in zip(FORCES_N, G0_M, strict=True)
    ]
    inside = sum(c.interval[0] <= t <= c.interval[1] for c, t in zip(cross, true_n, strict=True))
    cov_b, cov_m = coverage()
    src = "the law's own parameters (Sato 1995 long-term branch, Varandas et al. 2014 force power)"
    return [
        Check(
            AREA,
            "beta_ref within its 90 % interval",
            src,
            TRUTH["beta_ref"],
            fit.beta_ref,
            "m per axle",
            f"in [{lo_b:.3g}, {hi_b:.3g}]",
            lo_b <= TRUTH["beta_ref"] <= hi_b,
        ),
        Check(
            AREA,
            "m within its 90 % interval",
            src,
            TRUTH["m"],
            round(fit.m, 3),
            "-",
            f"in [{lo_m:.3f}, {hi_m:.3f}]",
            lo_m <= TRUTH["m"] <= hi_m and fit.m_fitted,
        ),
        Check(
            AREA,
            "true threshold crossings (3 mm) within their 90 % intervals",
            "the law, solved for N",
            len(true_n),
            inside,
            "voids",
            f"at least {len(true_n) - 1} of {len(true_n)}",
            inside >= len(true_n) - 1,
        ),
        Check(
            AREA,
            "coverage of the 90 % interval of beta_ref over 300 histories",
            "0.90 by construction",
            0.9,
            round(cov_b, 3),
            "-",
            "0.85 to 0.95",
            0.85 <= cov_b <= 0.95,
        ),
        Check(
            AREA,
            "coverage of the 90 % interval of m over 300 histories",
            "0.90 by construction",
            0.9,
            round(cov_m, 3),
            "-",
            "0.85 to 0.95",
            0.85 <= cov_m <= 0.95,
        ),
    ]
