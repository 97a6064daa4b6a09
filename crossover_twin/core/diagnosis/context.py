"""What the stages of one diagnosis round share, passed to each stage explicitly.

A round starts from the calibrated θ with the effects applied so far: its no-candidate evaluation
``ev0`` sets J0 (:func:`~.objective.objective`), the data count n and the mean error every
candidate is compared with. The caches hold what later stages reuse instead of solving again:
screened residuals by (θ, candidate), the no-effect reference refits by (parameters, freed gaps),
and each refined candidate's own refit for the profile.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from crossover_twin.core.calibration.failure import FailureMap
from crossover_twin.core.calibration.problem import CalibrationProblem, Evaluation
from crossover_twin.core.diagnosis.candidates import Applied
from crossover_twin.core.diagnosis.objective import lowrank_max, objective, residual_vector
from crossover_twin.core.diagnosis.settings import DiagnosisSettings

FloatArray = NDArray[np.float64]


class Refit(NamedTuple):
    """A local refit's result: penalised misfit J, θ, the evaluation there, and the refitted gaps
    of the applied voids that were freed with it (in the order they were freed)."""

    j: float
    theta: FloatArray
    ev: Evaluation
    gaps: tuple[float, ...] = ()


class OwnFit(NamedTuple):
    """A refined candidate's own refit, kept for the profile: the value and start it was made
    from, the voids freed with it, and its result."""

    values: tuple[float, ...]
    start: bytes
    free: tuple[int, ...]
    fit: Refit


@dataclass
class Round:
    prob: CalibrationProblem
    theta: FloatArray
    fmap: FailureMap
    applied: Applied
    settings: DiagnosisSettings
    threshold: float
    """The score an effect must clear this round: the lookahead's trigger and the words of the
    matched readings' decision use it."""
    ev0: Evaluation
    j0: float
    n: int
    e0: float
    lf0: Callable[[FloatArray], FloatArray] | None
    screened: dict[bytes, tuple[FloatArray, float]] = field(default_factory=dict)
    """(θ, candidate state) → (penalised residuals, mean |error| %)."""
    references: dict[bytes, Refit] = field(default_factory=dict)
    """(parameters, freed voids) → the no-effect reference refit from the round's θ."""
    own_fits: dict[int, OwnFit] = field(default_factory=dict)
    """id(candidate) → its refit in the refine stage."""

    @classmethod
    def start(
        cls,
        prob: CalibrationProblem,
        theta: FloatArray,
        fmap: FailureMap,
        applied: Applied,
        settings: DiagnosisSettings,
        threshold: float,
    ) -> Round:
        lf0 = applied.load_field()
        ev0 = prob.evaluate(theta, extra=applied.state, load_field=lf0)
        j0, n = objective(prob, ev0, theta, hl_sigma=settings.hl_sigma)
        e0 = prob.errors(ev0.pred)[0]
        return cls(prob, theta, fmap, applied, settings, threshold, ev0, j0, n, e0, lf0)

    @property
    def lowrank(self) -> int:
        return lowrank_max(self.prob, self.settings)

    def baseline_residuals(self, th: FloatArray) -> FloatArray:
        """Penalised residuals at θ with the effects applied so far (no candidate)."""
        key = th.tobytes()
        if key not in self.screened:
            ev = self.prob.evaluate(
                th, extra=self.applied.state, load_field=self.lf0, max_lowrank=self.lowrank
            )
            self.screened[key] = (residual_vector(self.prob, ev, th), self.prob.errors(ev.pred)[0])
        return self.screened[key][0]
