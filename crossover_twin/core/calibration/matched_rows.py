"""The matched readings as extra data rows of a candidate's score.

The calibrator's objective fits the detector's PEAKS of each sensor under its own line's
trains. The matched readings (:mod:`crossover_twin.core.processing.matched`)
also read every sensor at the OTHER line's passages, where its motion (0.01-0.05 mm) is below
the detector's floor. This module turns them into rows (model − measured)/σ for the re-scoring
of diagnosis candidates (:func:`crossover_twin.core.diagnosis.pipeline.diagnose`), kept out
of the stiffness objective because one model reading costs ~2.3 ms (44 sensors × 20 passages
≈ 2 s per evaluation): only a few candidates are re-scored with them.

Which readings: finite value and σ, the sensor not excluded, its logger's clock measured
(``clock_unaligned`` readings are biased low by the unknown offset), and the passage on the
other line (the own-line readings carry what the peaks already hold). The model's reading uses
the nominal train of the passage's consist (the calibrator does not know a passage's load
factor, ±4 %: far below σ on readings of 0.01-0.05 mm).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crossover_twin.core.calibration.data import Measurements, model_matched
from crossover_twin.core.calibration.problem import CalibrationProblem, Evaluation, passage_group

FloatArray = NDArray[np.float64]


def matched_mask(meas: Measurements, cross_only: bool = True) -> NDArray[np.bool_]:
    """(n_sensor, n_passage) the matched readings to use: finite value and sigma, the sensor not
    excluded nor ``clock_unaligned``, and (``cross_only``) the passage on the other line without
    a usable peak of the sensor (the readings the peak objective does not already hold). All
    False without matched readings."""
    if meas.matched is None or meas.matched_sigma is None:
        return np.zeros(meas.peak.shape, dtype=bool)
    ok = np.isfinite(meas.matched) & np.isfinite(meas.matched_sigma) & (meas.matched_sigma > 0)
    ex = set(meas.excluded)
    flags = meas.matched_flags or ((),) * len(meas.sensors)
    good = np.array(
        [s.sensor_id not in ex and "clock_unaligned" not in flags[i] for i, s in enumerate(meas.sensors)],
        dtype=bool,
    )
    ok &= good[:, None]
    if cross_only:
        # the other line's passages the detector did not measure: where it gave a peak (a
        # logger near the collar under the other line's trains), the peak objective holds it,
        # and the reading, taken at axle times on a steep influence line, carries the logger
        # clock's error (5 ms is 0.2 m at 40 m/s) that its noise sigma does not
        ok &= meas.cross_line() & ~np.isfinite(np.asarray(meas.peak, dtype=np.float64))
    return np.asarray(ok, dtype=bool)


def model_matched_all(prob: CalibrationProblem, ev: Evaluation, mask: NDArray[np.bool_]) -> FloatArray:
    """(n_sensor, n_passage) m the model's matched readings where ``mask`` (NaN elsewhere), from
    the evaluation's sweeps (one per consist and line) at each passage's speed."""
    m = prob.meas
    out = np.full(mask.shape, np.nan)
    xs = prob.base.seat_info.x[prob.seat_rows]
    for j, p in enumerate(m.passages):
        # a speed-dependent field (weld dip): the sweep of this passage's speed node
        node = next((k for k, js in ev.sweep_passages.items() if j in js), None)
        sw = ev.sweeps[node if node is not None else passage_group(p)]
        offs = prob.trains[p.train].offsets
        for i in np.flatnonzero(mask[:, j]):
            out[i, j] = model_matched(sw.X, sw.w[i], float(xs[i]), p.speed, offs)
    return out


@dataclass(frozen=True)
class MatchedRows:
    """The cross-line matched readings of a problem as data rows: ``mask`` (n_sensor,
    n_passage) which are used, ``y`` [m, + down] the readings (0 where unused), ``sigma`` [m]
    their noise σ (1 where unused, e.g. 1.4e-5 per passage), ``bearer`` (n_sensor,) each
    sensor's bearer number."""

    mask: NDArray[np.bool_]
    y: FloatArray
    sigma: FloatArray
    bearer: NDArray[np.int64]

    @property
    def n(self) -> int:
        """Number of readings used (the data count they add to the BIC n)."""
        return int(np.count_nonzero(self.mask))

    def near(self, bearers: tuple[int, ...], span: int) -> NDArray[np.bool_]:
        """The used readings of sensors within ``span`` bearer numbers of ``bearers``."""
        s = np.array([any(abs(int(b) - pb) <= span for pb in bearers) for b in self.bearer], dtype=bool)
        return np.asarray(self.mask & s[:, None], dtype=bool)

    def residuals(
        self, prob: CalibrationProblem, ev: Evaluation, mask: NDArray[np.bool_] | None = None
    ) -> FloatArray:
        """(model − measured)/σ of the readings in ``mask`` (default all used), flat."""
        mk = self.mask if mask is None else mask
        if not mk.any():
            return np.zeros(0)
        return np.asarray(((model_matched_all(prob, ev, mk) - self.y) / self.sigma)[mk], dtype=np.float64)

    def chi2(self, prob: CalibrationProblem, ev: Evaluation, mask: NDArray[np.bool_] | None = None) -> float:
        """Σ residuals² of the readings in ``mask`` (default all used)."""
        r = self.residuals(prob, ev, mask)
        return float(r @ r)


def matched_rows(meas: Measurements, rel: float = 0.0) -> MatchedRows | None:
    """The rows of ``meas``'s matched readings (:func:`matched_mask`), None when it has none
    usable (no matched readings, or a one-line campaign whose other-line loggers' clocks could
    not be measured). ``rel`` [-]: the relative uncertainty of the model's reading (model form
    and logger gain, e.g. 0.032), added in quadrature to each reading's noise σ as the peaks'
    σ has it (a logger near the collar reads the other line's trains at 0.1-0.3 mm, where 3 %
    is several times its noise)."""
    mask = matched_mask(meas)
    if not mask.any():
        return None
    assert meas.matched is not None and meas.matched_sigma is not None
    y = np.where(mask, meas.matched, 0.0)
    sigma = np.sqrt(np.where(mask, meas.matched_sigma, 1.0) ** 2 + (rel * y) ** 2)
    return MatchedRows(
        mask,
        y,
        sigma,
        np.array([s.bearer for s in meas.sensors], dtype=np.int64),
    )


__all__ = ["MatchedRows", "matched_mask", "matched_rows", "model_matched_all"]
