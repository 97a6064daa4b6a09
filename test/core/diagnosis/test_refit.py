"""The local refits (core/diagnosis/refit.py): the Gauss-Newton step on effect parameters (the
pair fit and the refit of an applied neighbour void's gap), and the bookkeeping when a candidate
re-sizes an applied void (core/diagnosis/loop.py), on small stand-ins (no track model)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crossover_twin.core.degradation import DegradationState, Void
from crossover_twin.core.diagnosis.candidates import Applied, Candidate
from crossover_twin.core.diagnosis.loop import apply_candidate as _apply
from crossover_twin.core.diagnosis.objective import without_voids as _without_voids
from crossover_twin.core.diagnosis.refit import gn_local_extra as _gn_local_extra
from crossover_twin.core.effects import all_effects
from crossover_twin.core.effects.base import Place


@dataclass
class _Ev:
    pred: np.ndarray
    jac: np.ndarray


class _Meas:
    def __init__(self, n: int) -> None:
        self.valid = np.ones(n, dtype=bool)
        self._sig = np.full(n, 0.01)

    def sigma(self, rel_floor: float = 0.0) -> np.ndarray:
        return self._sig


class _Prob:
    """pred = a + B·(gaps/1 mm), one stiffness parameter that does nothing (jacobian 0), no
    smoothness pairs; residuals (pred − y)/σ then the prior row LAM_PRIOR·θ (θ = 0)."""

    def __init__(self, y: np.ndarray, a: np.ndarray, B: np.ndarray) -> None:
        self.y, self.a, self.B = y, a, B
        self.meas = _Meas(y.size)
        self.pairs = np.zeros((0, 2), dtype=np.int64)
        self.keys = [("down", 1, "6ft")]

    def pred(self, gaps: np.ndarray) -> np.ndarray:
        return self.a + self.B @ (gaps * 1e3)

    def theta_initial(self) -> np.ndarray:
        return np.zeros(1)

    def sigma(self) -> np.ndarray:  # the data σ of the objective (CalibrationProblem.sigma)
        return self.meas.sigma()

    def residuals(self, pred, theta, theta0):  # type: ignore[no-untyped-def]
        return np.r_[(pred - self.y) / 0.01, 0.05 * (theta - theta0)]


def test_gauss_newton_on_effect_parameters_reaches_the_values_of_a_linear_model() -> None:
    rng = np.random.default_rng(4)
    n = 12
    a = 1.0 + rng.random(n)
    B = 0.05 * rng.random((n, 2))
    truth = np.array([2.5e-3, 1.7e-3])
    prob = _Prob(a + B @ (truth * 1e3), a, B)
    g = np.array([3.0e-3, 1.0e-3])  # e.g. an over-sized applied void and an under-sized candidate
    th = np.zeros(1)
    idx = np.zeros(0, dtype=np.int64)  # the stiffness held fixed: only the effect parameters move
    scale = np.full(2, 1e-3)
    lo, hi = np.zeros(2), np.full(2, 1e-2)
    for _ in range(6):
        ev = _Ev(prob.pred(g), np.zeros((n, 1)))
        th, g = _gn_local_extra(
            prob, ev, th, idx, g, lambda q: _Ev(prob.pred(q), np.zeros((n, 1))), scale, lo, hi
        )  # type: ignore[arg-type]
    # the damping (0.1 on a mm scale against χ² weights of 1e4) biases each step by < 1e-3 of it
    assert np.all(np.abs(g - truth) < 1e-6), g


def test_gauss_newton_step_is_clipped_to_the_scale_and_the_bounds() -> None:
    n = 4
    a = np.ones(n)
    B = np.full((n, 1), 0.05)
    prob = _Prob(a + B @ np.array([8.0]), a, B)  # the data want 8 mm
    g = np.array([0.5e-3])
    ev = _Ev(prob.pred(g), np.zeros((n, 1)))
    _, g1 = _gn_local_extra(
        prob,
        ev,
        np.zeros(1),
        np.zeros(0, dtype=np.int64),
        g,
        lambda q: _Ev(prob.pred(q), np.zeros((n, 1))),
        np.full(1, 1e-3),
        np.zeros(1),
        np.full(1, 1.2e-3),
    )
    assert abs(g1[0] - 1.2e-3) < 1e-12  # one step of at most 1 mm, then the upper bound


class _NoLayout:
    class base:  # noqa: N801 - a stand-in namespace
        layout = None

    meas = None


def test_a_refitted_neighbour_gap_replaces_the_applied_void_and_keeps_the_step_history() -> None:
    void = all_effects()["void"]
    prob = _NoLayout()
    app = Applied()
    first = Candidate(void, Place("down", (47,), "6ft"), (3.0e-3,), 38.0, 1.07, 1.11)
    _apply(prob, app, first)  # type: ignore[arg-type]
    step1 = list(app.records)  # what the first step reported
    second = Candidate(void, Place("down", (48,), "6ft"), (2.0e-3,), 20.0, 1.07, 0.9)
    second.nb_gaps = {0: 2.4e-3}
    _apply(prob, app, second)  # type: ignore[arg-type]
    gaps = {(v.bearer, v.side): v.gap for v in app.state.voids}
    assert gaps == {(47, "6ft"): 2.4e-3, (48, "6ft"): 2.0e-3}  # re-sized, not a second 47 entry
    assert [r["params"] for r in app.records] == [{"gap_mm": 2.4}, {"gap_mm": 2.0}]
    assert step1[0]["params"] == {"gap_mm": 3.0}  # the first step's record is not rewritten


def test_without_voids_removes_only_the_named_sides() -> None:
    st = DegradationState(voids=(Void("down", 47, "6ft", 3e-3), Void("down", 47, "cess", 1e-3)))
    out = _without_voids(st, {("down", 47, "6ft")})
    assert out.voids == (Void("down", 47, "cess", 1e-3),)
