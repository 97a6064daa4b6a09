"""Public entry points of the calibrator (for the CLI, the ROS calibrator node and the demo).

* :func:`calibrate_campaign` ``(meas, layout, init_state=None, auto=True, adds=(), trains=None)
  -> LoopResult``: baseline trackbed-stiffness calibration (bounded least squares, smoothness
  prior), failure map, ranked diagnosis, then the ``adds`` and (``auto``) the best candidate
  while its score exceeds ``min_score``; ``LoopResult.final_state`` is the DegradationState to
  publish, ``.steps`` the error per step, ``.diagnosis`` the first ranking.
* :func:`auto_loop` the same with ``auto=True``.

Each sensor's gain (its logger's residual scale error) is a nuisance parameter with a Gaussian
prior of ``gain_sigma``; the reported errors count the fitted gains as part of
the model (``CalibrationProblem.errors(pred, with_gains=False)`` gives the track model alone).

``meas`` comes from :func:`crossover_twin.core.calibration.data.from_passages` (processed site
passages); ``trains`` maps the consist names of the passages to AxleTrains
(:mod:`crossover_twin.api` finds them as the calibrate command does: events, the vehicles file,
identification from the array).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from crossover_twin.core.calibration.data import Measurements
from crossover_twin.core.calibration.forward import AxleTrain
from crossover_twin.core.calibration.problem import CalibrationProblem
from crossover_twin.core.degradation import DegradationState
from crossover_twin.core.diagnosis.candidates import Candidate
from crossover_twin.core.diagnosis.hypotheses import auto_loop as checked_loop
from crossover_twin.core.diagnosis.loop import LoopResult, run_loop
from crossover_twin.core.diagnosis.settings import DEFAULT, DiagnosisSettings
from crossover_twin.core.layout import SiteLayout
from crossover_twin.core.track.assembly import build_track
from crossover_twin.errors import config_error


def calibration_problem(
    meas: Measurements,
    layout: SiteLayout,
    trains: dict[str, AxleTrain] | None,
    init_state: DegradationState | None = None,
    gain_sigma: float | None = None,
) -> CalibrationProblem:
    """The calibration problem of ``meas`` on ``layout`` (the stiffness baseline, the sensors'
    gains, each passage's train from ``trains``), before any fit; ``gain_sigma`` as in
    :func:`calibrate_campaign`."""
    if trains is None:
        raise config_error("trains", None, "{consist name: AxleTrain} for every passage's train "
                           "(crossover_twin.api.calibrate_campaign resolves them as calibrate does)")
    return CalibrationProblem(build_track(layout), meas, trains, state=init_state, gain_sigma=gain_sigma)


def diagnose(
    prob: CalibrationProblem,
    auto: bool = True,
    adds: Sequence[Candidate] = (),
    settings: DiagnosisSettings = DEFAULT,
    progress: Callable[[str], None] | None = None,
) -> LoopResult:
    """Calibrate ``prob``, map the failures, diagnose and add ``adds`` and (``auto``) the best
    candidates: the rough-bed check of :func:`~.hypotheses.auto_loop` when nothing is given."""
    if auto and not adds:
        return checked_loop(prob, progress=progress, settings=settings)
    return run_loop(prob, adds=list(adds), auto=auto, progress=progress, settings=settings)


def calibrate_campaign(
    meas: Measurements,
    layout: SiteLayout,
    init_state: DegradationState | None = None,
    auto: bool = True,
    adds: Sequence[Candidate] = (),
    trains: dict[str, AxleTrain] | None = None,
    settings: DiagnosisSettings = DEFAULT,
    progress: Callable[[str], None] | None = None,
    gain_sigma: float | None = None,
) -> LoopResult:
    """Calibrate, map the failures, diagnose and add effects (see the module docstring):
    :func:`diagnose` of :func:`calibration_problem`, quasi-static (``crossover_twin.api`` also
    chooses the dynamic correction). ``gain_sigma``: prior σ of each sensor's gain [-] (None:
    ``problem.GAIN_SIGMA`` = 0.01, the loggers' stated calibration residual; 0: no gains)."""
    prob = calibration_problem(meas, layout, trains, init_state, gain_sigma)
    return diagnose(prob, auto, adds, settings, progress)


def auto_loop(
    meas: Measurements, layout: SiteLayout, init_state: DegradationState | None = None, **kw: object
) -> LoopResult:
    """:func:`calibrate_campaign` with ``auto=True``."""
    return calibrate_campaign(meas, layout, init_state, True, **kw)  # type: ignore[arg-type]
