"""The diagnosis's screening (core/diagnosis/screening.py) and the soft-Up-bed places, on small
stand-ins (no track model): the Gauss-Newton value and predicted misfit of one sensitivity column,
the runs of soft joined Up bearers read from the calibrated stiffness map, and the grid walk of a
screened candidate: the whole grid's best value on a unimodal profile with fewer evaluations."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from crossover_twin.core.calibration.failure import FailureMap
from crossover_twin.core.degradation import DegradationState, Void
from crossover_twin.core.diagnosis.candidates import Applied
from crossover_twin.core.diagnosis.context import Round
from crossover_twin.core.diagnosis.objective import penalty
from crossover_twin.core.diagnosis.screening import screen_grid, screen_linear, screen_walk
from crossover_twin.core.diagnosis.settings import DEFAULT
from crossover_twin.core.effects.adjacent_track_support import AdjacentTrackSupport, soft_runs
from crossover_twin.core.effects.base import Effect, ParamSpec, Place


class _Gap(Effect):
    """A stand-in effect: one gap parameter (m) carried in a Void."""

    name = "gap_standin"
    params = (ParamSpec("gap", "m", 0.0, 0.01, (0.5e-3, 1.0e-3, 2.0e-3, 4.0e-3)),)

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
    """pred = a + b·(gap/1 mm) + c·(gap/1 mm)², residuals (pred − y)/σ (no regularisation)."""

    def __init__(self, y: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> None:
        self.y, self.a, self.b, self.c = y, a, b, c
        self.sig = np.full_like(y, 0.01)
        self.base = _Base()
        self.n_eval = 0

    def evaluate(self, th, extra=None, load_field=None, max_lowrank=0):  # type: ignore[no-untyped-def]
        self.n_eval += 1
        g = sum(v.gap for v in extra.voids) * 1e3 if extra is not None else 0.0
        return _Ev(self.a + self.b * g + self.c * g * g)

    def residuals(self, pred, theta, theta0):  # type: ignore[no-untyped-def]
        return (pred - self.y) / self.sig

    def theta_initial(self) -> np.ndarray:
        return np.zeros(1)

    def errors(self, pred: np.ndarray) -> tuple[float, float]:
        return float(np.mean(np.abs(pred - self.y) / self.y) * 100), 0.0


def _round(prob: _Prob, j0: float, app: Applied) -> Round:
    """A round on the stand-in: J0 given, n = 10 data, no failure map."""
    ev0 = _Ev(prob.a)  # not counted as a solve: the round's own evaluation is made before screening
    return Round(prob, np.zeros(1), None, app, DEFAULT, 10.0, ev0, j0, 10, 0.0, None)  # type: ignore[arg-type]


def _run(prob: _Prob) -> tuple[object, object, float]:
    th = np.zeros(1)
    eff, place, app = _Gap(), Place("down", (1,), "6ft"), Applied()
    r0 = prob.residuals(prob.evaluate(th, extra=app.state).pred, th, th)
    j0 = float(r0 @ r0)
    lin = screen_linear(_round(prob, j0, app), eff, place, th)
    grid = screen_grid(_round(prob, j0, app), eff, place, th, eff.grid())
    return lin, grid, j0


def test_linear_screening_recovers_the_value_of_a_linear_effect() -> None:
    rng = np.random.default_rng(1)
    a = 1.0 + rng.random(10)
    b = 0.05 * rng.random(10)
    y = a + b * 1.3  # the data carry a 1.3 mm gap, which is not a grid value
    prob = _Prob(y, a, b, np.zeros(10))
    lin, grid, j0 = _run(prob)
    assert lin is not None and grid is not None
    # exact for a linear model: the Gauss-Newton value and a zero misfit (score = J0 - penalty)
    assert abs(lin.values[0] - 1.3e-3) < 1e-9
    assert abs(lin.score - (j0 - penalty(10, 1))) < 1e-6 * j0
    assert lin.score > grid.score  # the grid's best (1.0 or 2.0 mm) misses the data
    assert lin.linear and lin.probe == 2.0e-3  # the grid's middle value by distance from 0


def test_linear_screening_on_a_curved_effect_is_not_worse_than_its_probe() -> None:
    rng = np.random.default_rng(2)
    a = 1.0 + rng.random(10)
    b = 0.05 * rng.random(10)
    c = 0.02 * rng.random(10)
    y = a + b * 0.8 + c * 0.64
    prob = _Prob(y, a, b, c)
    lin, grid, j0 = _run(prob)
    assert lin is not None and grid is not None
    # the score is never below the exact misfit at the probe, and it took two evaluations
    rp = prob.residuals(
        prob.evaluate(None, extra=_Gap().state(Place("down", (1,), "6ft"), (2e-3,))).pred, 0, 0
    )
    assert lin.score >= j0 - float(rp @ rp) - penalty(10, 1) - 1e-9
    assert 0.5e-3 < lin.values[0] < 1.3e-3  # near the true 0.8 mm (the secant underestimates curvature)


class _JointLayout:
    def __init__(self, nums: list[int]) -> None:
        self.nums = nums

    def joints(self) -> list[int]:
        return list(self.nums)


def _fmap(up_k: dict[int, float]) -> FailureMap:
    st = tuple(("up", b, s, k) for b, k in up_k.items() for s in ("cess", "6ft"))
    return FailureMap((), st)


def test_soft_up_runs_from_the_stiffness_map() -> None:
    lay = _JointLayout(list(range(40, 55)))
    k = {b: 40e6 for b in range(40, 55)}
    assert soft_runs(lay, _fmap(k)) == []  # a sound bed: nothing
    for b, v in {
        43: 31e6,
        44: 16e6,
        45: 11e6,
        46: 10e6,
        47: 10e6,
        48: 10e6,
        49: 11e6,
        50: 16e6,
        51: 30e6,
    }.items():
        k[b] = v
    # 43 and 51 are 22-25 % softer than the sound bed: inside the 2-sigma smoothness spread
    assert soft_runs(lay, _fmap(k)) == [(44, 45, 46, 47, 48, 49, 50)]
    places = AdjacentTrackSupport().places(lay, _fmap(k))
    blocks = [p.bearers for p in places]
    assert blocks[:3] == [tuple(range(44, 51)), tuple(range(45, 50)), tuple(range(43, 52))]
    assert all(p.line == "up" for p in places)
    # a single soft bearer is not a block (a usp or void explains one bearer)
    k1 = {b: 40e6 for b in range(40, 55)}
    k1[47] = 10e6
    assert soft_runs(lay, _fmap(k1)) == []


FINE_GRID = (0.5e-3, 1.0e-3, 1.5e-3, 2.0e-3, 3.0e-3, 4.0e-3)


class _GapFine(_Gap):
    """The same stand-in effect on a six-value grid."""

    name = "gap_walk_standin"
    params = (ParamSpec("gap", "m", 0.0, 0.01, FINE_GRID),)


def _unimodal(g_star: float) -> _Prob:
    """pred = y + (gap/1 mm − g*)²·b, written as a + b'·g + c·g²: the misfit is smallest at g*."""
    y = np.array([1.0, 2.0, 3.0])
    b = np.array([0.01, 0.02, -0.01])
    return _Prob(y, y + b * g_star**2, -2.0 * b * g_star, b)


def _walk_and_grid(g_star: float, start: float) -> tuple[object, object, int, int]:
    th, eff, place, app = np.zeros(1), _GapFine(), Place("down", (1,), "6ft"), Applied()
    pw, pg = _unimodal(g_star), _unimodal(g_star)
    walk = screen_walk(_round(pw, 100.0, app), eff, place, th, start)
    grid = screen_grid(_round(pg, 100.0, app), eff, place, th, eff.grid())
    return walk, grid, pw.n_eval, pg.n_eval


def test_walk_finds_the_grid_best_of_a_unimodal_profile_with_fewer_evaluations() -> None:
    for g_star, start in ((1.5, 1.4e-3), (3.1, 1.0e-3), (0.4, 4.0e-3), (4.5, 0.5e-3)):
        walk, grid, n_walk, n_grid = _walk_and_grid(g_star, start)
        assert walk is not None and grid is not None
        assert walk.values == grid.values  # type: ignore[attr-defined]
        assert abs(walk.score - grid.score) < 1e-12  # type: ignore[attr-defined]
        assert n_grid == len(FINE_GRID)
    # started next to the optimum, three values are solved instead of six
    assert _walk_and_grid(1.5, 1.4e-3)[2] == 3
    # the optimum at the far end: the walk goes all the way (never more than the grid)
    assert _walk_and_grid(4.5, 0.5e-3)[2] == len(FINE_GRID)
