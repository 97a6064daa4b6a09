"""The interface residual of the split passage (cosim.interface_residual): zero only when both
halves give every wheel the same rail, blind to a common level, relative to the deflection."""

from __future__ import annotations

import numpy as np
import pytest

from crossover_twin.core.solver.cosim import interface_residual


def _bowl() -> np.ndarray:
    t = np.linspace(0.0, 1.0, 200)[:, None]
    return 1e-3 * np.exp(-((t - np.array([0.3, 0.5, 0.7])) / 0.1) ** 2)


def test_identical_rails_give_zero() -> None:
    w = _bowl()
    assert interface_residual(w, w.copy()) == 0.0


def test_a_common_level_changes_nothing() -> None:
    w = _bowl()
    assert interface_residual(w, w + 2e-4) == pytest.approx(0.0, abs=1e-12)


def test_one_wheel_off_by_one_percent_reads_one_percent() -> None:
    w = _bowl()
    s = w.copy()
    s[:, 1] -= 0.01 * float(np.abs(w).max()) * np.sin(np.linspace(0.0, np.pi, w.shape[0]))
    assert interface_residual(w, s) == pytest.approx(0.01, rel=1e-3)
