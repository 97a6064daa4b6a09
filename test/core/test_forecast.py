"""The void-growth law and its fit (core/forecast.py): recovered from a history made by the law,
intervals that cover, threshold crossings, and the ballast force it is driven by."""

from __future__ import annotations

import numpy as np
import pytest

from crossover_twin.analysis.validation.forecast import (
    FORCES_N,
    G0_M,
    TRUTH,
    forecast_recovers_the_law,
    synthetic_history,
)
from crossover_twin.core.forecast import (
    F_REF_N,
    ballast_force_under_axle,
    fit_void_growth,
    threshold_crossing,
)


def test_validation_case_passes() -> None:
    checks = forecast_recovers_the_law()
    assert all(c.passed for c in checks), [(c.name, c.value, c.tolerance) for c in checks if not c.passed]


def test_noise_free_history_is_fitted_exactly() -> None:
    fit = fit_void_growth(synthetic_history(0, sigma_m=1e-9))
    k = len(fit.keys)
    assert fit.beta_ref == pytest.approx(TRUTH["beta_ref"], rel=1e-4)
    assert fit.m == pytest.approx(TRUTH["m"], abs=1e-4)
    assert np.allclose(fit.params[:k], G0_M, atol=1e-8)
    cross = threshold_crossing(fit, 3e-3)
    for c, f, g0 in zip(cross, FORCES_N, G0_M, strict=True):
        n_true = (3e-3 - g0) / (TRUTH["beta_ref"] * (f / F_REF_N) ** TRUTH["m"])
        assert c.n_axles == pytest.approx(n_true, rel=1e-3)
        assert c.interval[0] <= n_true <= c.interval[1]


def test_m_is_held_when_the_forces_do_not_differ() -> None:
    hist = synthetic_history(3)
    same = [type(h)(h.key, 30e3, h.n_axles, h.gap_m, h.sigma_m) for h in hist]
    fit = fit_void_growth(same)
    assert not fit.m_fitted and fit.m == 1.0
    with pytest.raises(ValueError):
        fit_void_growth([type(h)(h.key, h.force_n, h.n_axles[:1], h.gap_m[:1], h.sigma_m[:1]) for h in hist])


def test_ballast_force_under_an_axle_on_plain_track() -> None:
    from crossover_twin.core.layout import plain_layout
    from crossover_twin.core.track.assembly import build_track

    model = build_track(plain_layout(n_sleepers=40))
    f = ballast_force_under_axle(model, [("down", 20, "cess"), ("down", 20, "6ft"), ("down", 99, "cess")])
    # symmetric track: both ends alike; a bearer side carries part of its rail's 100 kN (the
    # thesis' 25 kN of a ~58 kN wheel, 43 %, is the same share), the rest goes to the neighbours
    assert f[0] == pytest.approx(f[1], rel=1e-6)
    assert 0.3 * 100e3 < f[0] < 0.6 * 100e3
    assert np.isnan(f[2])
