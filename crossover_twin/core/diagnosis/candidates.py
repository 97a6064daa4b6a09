"""The records a diagnosis works with: a candidate effect at a place and its scores, the
re-scoring terms it carries, the effects applied so far, and a step of the loop."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from crossover_twin.core.calibration.problem import Evaluation
from crossover_twin.core.degradation import DegradationState
from crossover_twin.core.effects import Effect, Place
from crossover_twin.errors import ConfigError, SolverError

FloatArray = NDArray[np.float64]

NOT_VIABLE = (SolverError, np.linalg.LinAlgError, ConfigError, FloatingPointError)
"""What a candidate's model raises when it is numerically not viable (a singular system, no
contact settled, a value outside its bound): such a candidate is simply not it. Anything else is
a coding error and surfaces."""


@dataclass
class Candidate:
    effect: Effect
    place: Place
    values: tuple[float, ...]
    score: float
    err_before: float
    err_after: float
    evidence: str = ""
    theta: FloatArray | None = field(default=None, repr=False)
    linear: bool = False  # score and value from the linearised screening (not yet re-solved)
    probe: float = float("nan")  # the parameter value of the linearised screening's column
    screen_score: float = float("nan")  # the score at the neutral θ, before the local refit
    j_ref: float = float("nan")  # penalised misfit J of the reference (no candidate, same local refit)
    j_fit: float = float("nan")  # J with the candidate after its local refit: score = j_ref − j_fit − p ln n
    partner: Candidate | None = None
    """A second effect added together with this one (a pair, :mod:`.pairs`): ``score`` is
    then the weaker member's score given the other, both at the pair's joint refit."""
    nb_gaps: dict[int, float] = field(default_factory=dict)
    """Refitted gaps (m) of already applied neighbour voids, by index in ``Applied.state.voids``:
    taken over when this candidate is added."""
    matched: MatchedScore | None = None
    """Set when the candidate was re-scored with the cross-line matched readings."""
    passages: PassageScore | None = None
    """Set when the candidate was re-scored with the passage-consistency term."""
    ref_eval: Evaluation | None = field(default=None, repr=False)
    """The model evaluation of the reference that set ``j_ref`` (the same local refit without the
    candidate, or the diagnosis's starting point when that was lower), kept and cleared as
    ``fit_eval``."""
    fit_eval: Evaluation | None = field(default=None, repr=False)
    """The model evaluation at ``theta`` of the local refit that set ``j_fit`` (with any refitted
    neighbour gaps), kept within one :func:`~.pipeline.diagnose` call for the passage re-scoring and
    cleared before it returns (an evaluation holds the sweeps: ~10 MB on the full site)."""

    def as_dict(self) -> dict[str, object]:
        out: dict[str, object] = {
            "effect": self.effect.name,
            "line": self.place.line,
            "bearers": list(self.place.bearers) or None,
            "side": self.place.side,
            "score": round(self.score, 2),
            "evidence": self.evidence,
            "params": self.effect.params_dict(self.values)
            or ({"fault": self.place.detail} if self.effect.data_effect else None),
        }
        if self.partner is not None:
            out["together_with"] = self.partner.as_dict()
        if self.matched is not None:
            out["peak_only_score"] = (
                round(self.matched.peak_score, 2) if np.isfinite(self.matched.peak_score) else None
            )
            out["cross_line_readings"] = self.matched.n_readings
        if self.passages is not None:
            out["passage_consistency"] = {
                "chi2_ref": round(self.passages.chi2_ref, 2),
                "chi2_fit": round(self.passages.chi2_fit, 2),
                "n_terms": self.passages.n_terms,
                "n_passages": self.passages.n_passages,
                "sigma_mm": round(self.passages.sigma * 1e3, 4),
            }
        return out


@dataclass(frozen=True)
class MatchedScore:
    """A candidate's re-scoring with the cross-line matched readings: the
    peak-only score it had (NaN: proposed by the readings themselves), the readings' χ² near the
    place at the reference's and the candidate's local refit, how many readings were near the
    place and how many were added to the BIC data count."""

    peak_score: float
    chi2_ref: float
    chi2_fit: float
    n_near: int
    n_readings: int


@dataclass(frozen=True)
class PassageScore:
    """A candidate's re-scoring with the passage-consistency term (
    :mod:`~crossover_twin.core.calibration.consistency`): the χ² of the per-passage deviations
    at the candidate's reference (the model its ``j_ref`` came from: the same local refit
    without the candidate, or the diagnosis's starting point) and with the candidate at its
    local refit, both with the σ of the diagnosis's starting point; ``n_terms`` the deviation
    terms added to the BIC data count, ``n_passages`` the passages (load factors fitted),
    ``sigma`` m the per-record σ, ``before`` the score without the term, ``sensor`` /
    ``sensor_drop`` the sensor whose χ² fell most and by how much (negative: rose), e.g.
    ``D047_6ft`` 2.1."""

    chi2_ref: float
    chi2_fit: float
    n_terms: int
    n_passages: int
    sigma: float
    before: float
    sensor: str
    sensor_drop: float


@dataclass
class Step:
    name: str
    effects_added: list[dict[str, object]]
    mean_abs_error_pct: float
    rms_error_mm: float
    n_full_solves: int
    wall_s: float
    n_lowrank: int = 0

    def as_dict(self) -> dict[str, object]:
        return {
            "name": self.name,
            "effects_added": self.effects_added,
            "mean_abs_error_pct": round(self.mean_abs_error_pct, 3),
            "rms_error_mm": round(self.rms_error_mm, 5),
            "n_full_solves": self.n_full_solves,
            "n_lowrank_solves": self.n_lowrank,
            "wall_s": round(self.wall_s, 2),
        }


@dataclass
class Applied:
    """The effects added so far: a state fragment, load fields and data edits."""

    state: DegradationState = field(default_factory=DegradationState)
    fields: list[Callable[[FloatArray], FloatArray]] = field(default_factory=list)
    records: list[dict[str, object]] = field(default_factory=list)

    def load_field(self) -> Callable[[FloatArray], FloatArray] | None:
        if not self.fields:
            return None
        fs = list(self.fields)
        if len(fs) == 1:
            return fs[0]
        if any(getattr(f, "speed_dependent", False) for f in fs):  # a weld dip among them
            from crossover_twin.core.effects.weld_dip import combine

            return combine(fs)

        def comb(x: FloatArray) -> FloatArray:
            out = np.ones_like(x)
            for f in fs:
                out = out * f(x)
            return out

        return comb


def is_rule(c: Candidate) -> bool:
    """A candidate whose score is not a misfit drop: a dead-sensor flag (score = its passages)."""
    return bool(c.effect.data_effect and c.place.detail == "dead")


def with_effect(
    applied: Applied, eff: Effect, place: Place, vals: tuple[float, ...], layout: object
) -> tuple[DegradationState, Callable[[FloatArray], FloatArray] | None]:
    """The state and the combined load field of the effects applied so far plus ``eff`` at
    ``place`` with ``vals``: what a candidate's model evaluation takes as ``extra``/``load_field``."""
    extra = applied.state.merged(eff.state(place, vals))
    lf = eff.load_field(layout, place, vals)  # type: ignore[arg-type]
    comb = Applied(extra, applied.fields + ([lf] if lf is not None else [])).load_field()
    return extra, comb
