"""Consistency across passages: the passage-to-passage variation as evidence.

The diagnosis's objective fits each sensor's MEAN over its passages. What varies from passage
to passage at one sensor is thrown away there, although a model can say something about it:
the processing chain's response and a speed-dependent weld dip's dynamic increment change with
each passage's speed, and a sleeper end hanging over a gap responds non-proportionally to the
passage's (unknown) passenger load. This module scores that variation.

For each usable record (sensor i valid, passage j on the sensor's own line, finite peak):

* measured deviation  d_ij = m_ij − m̄_i  (m̄_i the mean over the sensor's usable passages);
* model deviation     e_ij = m̄_i·(q_ij/q̄_i − 1),  q_ij = p_ij·s_j^ε_i
  with p_ij the model's per-passage peak at the nominal load (``Evaluation.per_passage``),
  s_j the passage's load factor RELATIVE to the campaign (a nuisance parameter, common to all
  sensors of the passage) and ε_i the model's load elasticity d ln p_i / d ln(load) (1 for a
  linear support; from a second evaluation at a scaled load, see the diagnosis);
* residual            r_ij = d_ij − e_ij, χ² = Σ r_ij² / σ².

The model's deviation is scaled to the MEASURED mean m̄_i: only the relative pattern over the
passages is compared, so a sensor's mean misfit (the mean term's business) does not leak in;
and Σ_j d_ij = Σ_j e_ij = 0 per sensor, so the term is orthogonal to the mean term (no double
counting). Each sensor contributes n_i − 1 independent terms.

Load factor: s_j = median over the passage's records of (m_ij/m̄_i)/(p_ij/p̄_i), raised to
1/ε_i (robust: a few anomalous sensors do not move it). σ: ONE absolute σ for every record,
pooled from the data by the median absolute residual, corrected for the lost degree of freedom
of each sensor's mean, 1.4826·median(|r_ij|/√(1 − 1/n_i)), with a floor (the campaign's median
quiet lead-in noise rms, ``Measurements.noise``: a passage's peak cannot be known better than
its record's noise; ABS_FLOOR_PASS where the noise is not known). The diagnosis estimates σ
ONCE, at the reference model (no candidate), and scores every candidate with that σ.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crossover_twin.core.calibration.data import Measurements

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

MAD_TO_SIGMA = 1.4826  # -, σ of a normal distribution over its median absolute deviation
ABS_FLOOR_PASS = 2e-5
"""Floor of the per-record σ [m] when the campaign's noise is not known: 0.02 mm, the
objective's absolute floor (problem.ABS_FLOOR, decision C7). Where it is known the floor is the
median quiet lead-in noise rms (measured 0.026-0.027 mm on the hidden-effect crops; the pooled
MAD σ above it: 0.027-0.032 mm on the crops, 0.041 mm on the full-site bench campaign)."""
MIN_RECORDS = 2  # usable passages a sensor needs to contribute (one has no deviation)


@dataclass(frozen=True)
class Consistency:
    """The passage-consistency misfit of one model against one campaign.

    ``chi2`` -, Σ r²/σ² over the usable records, e.g. 300 for 330 terms; ``n_terms`` the
    independent deviation terms Σ (n_i − 1), e.g. 330 (12 passages × 30 sensors); ``n_load`` the
    load factors estimated (passages with a record), e.g. 12; ``sigma`` m the per-record σ used,
    e.g. 1.4e-5; ``load`` (n_passage,) -, the relative load factors s_j (median 1, ±0.04 on the
    campaigns; 1 where a passage has no record); ``per_sensor`` (n_sensor,) -, each sensor's χ²
    (0 where it has no terms); ``resid`` (n_sensor, n_passage) -, r_ij/σ (NaN where no record);
    ``mask`` the records used."""

    chi2: float
    n_terms: int
    n_load: int
    sigma: float
    load: FloatArray
    per_sensor: FloatArray
    resid: FloatArray
    mask: BoolArray

    @property
    def dof(self) -> int:
        """Degrees of freedom of ``chi2`` [-]: the terms less the load factors beyond the first
        (a common scale of all s_j is absorbed by the sensor means), at least 1."""
        return max(self.n_terms - max(self.n_load - 1, 0), 1)


def usable_records(meas: Measurements) -> BoolArray:
    """(n_sensor, n_passage) the records the term uses: a valid sensor (the objective's set),
    a finite processed peak, the passage on the sensor's own line, and the sensor with at least
    MIN_RECORDS such records."""
    ok = np.isfinite(np.asarray(meas.peak, dtype=np.float64)) & meas.valid[:, None] & ~meas.cross_line()
    ok &= (np.sum(ok, axis=1) >= MIN_RECORDS)[:, None]
    return np.asarray(ok, dtype=bool)


def _row_mean(a: FloatArray, mask: BoolArray) -> FloatArray:
    cnt = np.sum(mask, axis=1)
    with np.errstate(all="ignore"):
        out = np.sum(np.where(mask, a, 0.0), axis=1) / cnt
    return np.asarray(np.where(cnt > 0, out, np.nan), dtype=np.float64)


def load_factors(
    peak: FloatArray, model: FloatArray, mask: BoolArray, elasticity: FloatArray | None = None
) -> FloatArray:
    """(n_passage,) -, each passage's load factor relative to the campaign: the median over its
    records of (m_ij/m̄_i)/(p_ij/p̄_i), each raised to 1/ε_i (``elasticity``, None: 1), then
    divided by their median over the passages (the overall level is the sensor means'). 1
    where a passage has no record."""
    m = np.asarray(peak, dtype=np.float64)
    p = np.asarray(model, dtype=np.float64)
    ok = mask & np.isfinite(p) & (p > 0) & (m > 0)
    mb, pb = _row_mean(m, ok), _row_mean(p, ok)
    with np.errstate(all="ignore"):
        ratio = (m / mb[:, None]) / (p / pb[:, None])
        if elasticity is not None:
            eps = np.asarray(elasticity, dtype=np.float64)
            eps = np.where(np.isfinite(eps) & (eps > 0.2), eps, 1.0)
            ratio = ratio ** (1.0 / eps[:, None])
    ratio = np.where(ok & np.isfinite(ratio) & (ratio > 0), ratio, np.nan)
    s = np.ones(m.shape[1])
    for j in range(m.shape[1]):
        col = ratio[:, j]
        col = col[np.isfinite(col)]
        if col.size:
            s[j] = float(np.median(col))
    have = np.any(np.isfinite(ratio), axis=0)
    if have.any():
        s = np.where(have, s / float(np.median(s[have])), 1.0)
    return np.asarray(s, dtype=np.float64)


def pooled_sigma(resid: FloatArray, mask: BoolArray, floor: float) -> float:
    """One σ [m] for every record: MAD_TO_SIGMA × the median of |r_ij|/√(1 − 1/n_i) over the
    records (the deviation from a mean of n_i values has variance σ²(1 − 1/n_i)), at least
    ``floor``."""
    n_i = np.sum(mask, axis=1).astype(np.float64)
    with np.errstate(all="ignore"):
        z = np.abs(resid) / np.sqrt(np.maximum(1.0 - 1.0 / n_i, 1e-12))[:, None]
    vals = z[mask & np.isfinite(z)]
    if vals.size == 0:
        return float(floor)
    return float(max(MAD_TO_SIGMA * float(np.median(vals)), floor))


def noise_floor_sigma(meas: Measurements) -> float:
    """The σ floor [m]: the median over sensors of the quiet lead-in noise rms
    (``Measurements.noise``), or ABS_FLOOR_PASS when it is not known."""
    if meas.noise is None:
        return ABS_FLOOR_PASS
    nz = np.asarray(meas.noise, dtype=np.float64)
    nz = nz[np.isfinite(nz) & (nz > 0)]
    return float(np.median(nz)) if nz.size else ABS_FLOOR_PASS


def consistency(
    meas: Measurements,
    per_passage: FloatArray,
    elasticity: FloatArray | None = None,
    sigma: float | None = None,
    mask: BoolArray | None = None,
) -> Consistency:
    """The passage-consistency misfit of the model ``per_passage`` (n_sensor, n_passage) m
    (nominal load) with load elasticities ``elasticity`` (n_sensor,) - (None: 1, a linear
    model) against ``meas``. ``sigma`` m: the per-record σ (None: pooled from these residuals,
    :func:`pooled_sigma`, with the :func:`noise_floor_sigma` floor); ``mask`` the records (None:
    :func:`usable_records`)."""
    mk = usable_records(meas) if mask is None else np.asarray(mask, dtype=bool)
    m = np.asarray(meas.peak, dtype=np.float64)
    p = np.asarray(per_passage, dtype=np.float64)
    mk = mk & np.isfinite(p) & (p > 0)
    mk &= (np.sum(mk, axis=1) >= MIN_RECORDS)[:, None]
    s = load_factors(m, p, mk, elasticity)
    eps = np.ones(m.shape[0]) if elasticity is None else np.asarray(elasticity, dtype=np.float64)
    eps = np.where(np.isfinite(eps) & (eps > 0.2), eps, 1.0)
    q = np.where(mk, p * s[None, :] ** eps[:, None], np.nan)
    mb, qb = _row_mean(m, mk), _row_mean(q, mk)
    with np.errstate(all="ignore"):
        d = m - mb[:, None]
        e = mb[:, None] * (q / qb[:, None] - 1.0)
        r = np.where(mk, d - e, np.nan)
    sig = pooled_sigma(r, mk, noise_floor_sigma(meas)) if sigma is None else float(sigma)
    z = r / sig
    per = np.nansum(np.where(mk, z * z, 0.0), axis=1)
    n_i = np.sum(mk, axis=1)
    n_terms = int(np.sum(np.maximum(n_i - 1, 0)))
    n_load = int(np.count_nonzero(mk.any(axis=0)))
    return Consistency(
        float(per.sum()),
        n_terms,
        n_load,
        sig,
        s,
        np.asarray(per, dtype=np.float64),
        np.asarray(z, dtype=np.float64),
        np.asarray(mk, dtype=bool),
    )


__all__ = [
    "ABS_FLOOR_PASS",
    "Consistency",
    "consistency",
    "load_factors",
    "noise_floor_sigma",
    "pooled_sigma",
    "usable_records",
]
