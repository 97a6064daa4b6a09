"""The auto loop's evaluation savings (decisions S6-LOOP-0..3): the grid walk of a screened
candidate finds the whole grid's best value on a unimodal profile with fewer evaluations; the
problem's one-entry cache never hands one load field's evaluation to another (that test is in
test_calibration_store.py, beside the cache's other tests)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from crossover_twin.core.calibration.diagnosis import Applied, _screen_grid, _screen_walk
from crossover_twin.core.degradation import DegradationState, Void
from crossover_twin.core.effects.base import Effect, ParamSpec, Place

GRID = (0.5e-3, 1.0e-3, 1.5e-3, 2.0e-3, 3.0e-3, 4.0e-3)


class _Gap(Effect):
    """A stand-in effect: one gap parameter (m) carried in a Void."""

    name = "gap_walk_standin"
    params = (ParamSpec("gap", "m", 0.0, 0.01, GRID),)

    def state(self, place: Place, values: tuple[float, ...]) -> DegradationState:
        return DegradationState(voids=(Void("down", 1, "6ft", float(values[0])),))


@dataclass
class _Ev:
    pred: np.ndarray


@dataclass
class _Layout:
    bearers: list = field(default_factory=list)


@dataclass
class _Base:
    layout: _Layout = field(default_factory=_Layout)


class _Prob:
    """pred = y + (gap/1 mm − g*)²·b: the misfit is smallest at g* (unimodal over the grid)."""

    def __init__(self, g_star: float) -> None:
        self.y = np.array([1.0, 2.0, 3.0])
        self.b = np.array([0.01, 0.02, -0.01])
        self.g_star = g_star
        self.base = _Base()
        self.n_eval = 0

    def evaluate(self, th, extra=None, load_field=None, max_lowrank=0):  # type: ignore[no-untyped-def]
        self.n_eval += 1
        g = sum(v.gap for v in extra.voids) * 1e3
        return _Ev(self.y + (g - self.g_star) ** 2 * self.b)

    def residuals(self, pred, theta, theta0):  # type: ignore[no-untyped-def]
        return (pred - self.y) / 0.01

    def theta_initial(self) -> np.ndarray:
        return np.zeros(1)

    def errors(self, pred: np.ndarray) -> tuple[float, float]:
        return float(np.mean(np.abs(pred - self.y) / self.y) * 100), 0.0


def _both(g_star: float, start: float) -> tuple[object, object, int, int]:
    th, eff, place, app = np.zeros(1), _Gap(), Place("down", (1,), "6ft"), Applied()
    pw, pg = _Prob(g_star), _Prob(g_star)
    walk = _screen_walk(pw, eff, place, th, app, 100.0, 10, 0.0, start, {})  # type: ignore[arg-type]
    grid = _screen_grid(pg, eff, place, th, app, 100.0, 10, 0.0, eff.grid(), {})  # type: ignore[arg-type]
    return walk, grid, pw.n_eval, pg.n_eval


def test_walk_finds_the_grid_best_of_a_unimodal_profile_with_fewer_evaluations() -> None:
    for g_star, start in ((1.5, 1.4e-3), (3.1, 1.0e-3), (0.4, 4.0e-3), (4.5, 0.5e-3)):
        walk, grid, n_walk, n_grid = _both(g_star, start)
        assert walk is not None and grid is not None
        assert walk.values == grid.values  # type: ignore[attr-defined]
        assert abs(walk.score - grid.score) < 1e-12  # type: ignore[attr-defined]
        assert n_grid == len(GRID)
    # started next to the optimum, three values are solved instead of six
    assert _both(1.5, 1.4e-3)[2] == 3
    # the optimum at the far end: the walk goes all the way (never more than the grid)
    assert _both(4.5, 0.5e-3)[2] == len(GRID)
