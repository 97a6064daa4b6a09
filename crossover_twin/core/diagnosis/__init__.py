"""Diagnosis: which physical effect the calibrated model is missing, and how sure that is.

The stages of a round (:mod:`.pipeline`): :mod:`.screening`, :mod:`.refit`, :mod:`.rescoring`,
:mod:`.pairs`, :mod:`.words`; the add loop (:mod:`.loop`) with its evidence (:mod:`.evidence`)
and intervals (:mod:`.intervals`, :mod:`.uncertainty`); the rough-bed check (:mod:`.hypotheses`);
campaign planning (:mod:`.detectability`); the hidden-effect yardstick (:mod:`.hidden`). Every
tunable is in :class:`~.settings.DiagnosisSettings`.
"""

from crossover_twin.core.diagnosis.candidates import Applied, Candidate, Step
from crossover_twin.core.diagnosis.loop import LoopResult, run_loop
from crossover_twin.core.diagnosis.pipeline import diagnose
from crossover_twin.core.diagnosis.settings import DEFAULT, DiagnosisSettings

__all__ = [
    "DEFAULT",
    "Applied",
    "Candidate",
    "DiagnosisSettings",
    "LoopResult",
    "Step",
    "diagnose",
    "run_loop",
]
