"""Failure map: where the calibrated model still fails, per bearer and side, and how sure we are.

Per sensor: residual (model − measured, m and %), its uncertainty (spread over passages / √n
with the model-form floor and the loggers' gain prior: ``CalibrationProblem.sigma``),
z = residual / uncertainty, whether the stiffness parameter of that side sits at a bound, the
cess/6ft asymmetry measured against modelled, the passage spread, the heavy/light axle ratio
measured against modelled (load non-proportionality), and the quality flags.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crossover_twin.core.calibration.data import Measurements, row_nanmean
from crossover_twin.core.calibration.problem import CalibrationProblem, Evaluation, MethodResult

Z_FAIL = 3.0  # |z| beyond which a residual is outside the uncertainty
REL_FAIL = 0.05  # and at least this relative error


@dataclass(frozen=True)
class FailureRow:
    """One sensor of the failure map (lengths in m)."""

    sensor_id: str
    line: str
    bearer: int
    side: str
    measured: float
    model: float
    residual: float
    rel: float
    sigma: float
    z: float
    at_lower: bool
    at_upper: bool
    asym_meas: float  # 6ft/cess measured deflection ratio of the bearer (NaN if one missing)
    asym_model: float
    spread_rel: float
    heavy_light_meas: float
    heavy_light_model: float
    flags: tuple[str, ...]
    flagged: bool
    valid: bool

    @property
    def fails(self) -> bool:
        return self.valid and abs(self.z) > Z_FAIL and abs(self.rel) > REL_FAIL


StiffnessEntry = tuple[str, int, str, float]
"""(line, bearer, side, k): a calibrated trackbed stiffness, k in N/m per sleeper end (e.g. 4e7)."""


@dataclass(frozen=True)
class FailureMap:
    rows: tuple[FailureRow, ...]
    stiffness: tuple[StiffnessEntry, ...] = ()
    """The calibrated trackbed stiffness of every parameter (what the baseline absorbed): a
    broad soft zone here is the stiffness map's own description of e.g. a soft Up bed."""

    def stiffness_of(self, line: str) -> dict[tuple[int, str], float]:
        """{(bearer, side): k [N/m]} of one line."""
        return {(b, s): k for ln, b, s, k in self.stiffness if ln == line}

    def hot(self, under: bool | None = True, limit: int = 6) -> list[FailureRow]:
        """Failing sensors, worst first; ``under`` True: model deflects too little (measured
        more), False: too much, None: either. Sides at the lower stiffness bound count too."""
        rows = [r for r in self.rows if r.valid and (r.fails or r.at_lower)]
        if len(rows) < 3:  # too few outright failures: the worst residuals still mark the places
            have = {r.sensor_id for r in rows}
            rest = sorted(
                (r for r in self.rows if r.valid and r.sensor_id not in have and abs(r.z) > 1.5),
                key=lambda r: -abs(r.z),
            )
            rows += rest[: 3 - len(rows)]
        if under is True:
            rows = [r for r in rows if r.residual < 0 or r.at_lower]
        elif under is False:
            rows = [r for r in rows if r.residual > 0]
        rows.sort(key=lambda r: -(abs(r.z) + (10.0 if r.at_lower else 0.0)))
        return rows[:limit]

    def n_failing(self) -> int:
        return sum(r.fails for r in self.rows)

    def table(self, only_failing: bool = True) -> str:
        head = (
            f"{'sensor':<14}{'meas mm':>9}{'model mm':>9}{'err %':>8}{'z':>7}{'bound':>7}"
            f"{'6ft/cess m':>11}{'model':>7}{'spread%':>8}{'hl m':>6}{'hl mod':>7}  flags"
        )
        out = [head]
        for r in self.rows:
            if only_failing and not (r.fails or r.at_lower or r.flagged):
                continue
            bound = "low" if r.at_lower else ("high" if r.at_upper else "")
            out.append(
                f"{r.sensor_id:<14}{r.measured * 1e3:>9.3f}{r.model * 1e3:>9.3f}{r.rel * 100:>8.1f}"
                f"{r.z:>7.1f}{bound:>7}{r.asym_meas:>11.2f}{r.asym_model:>7.2f}{r.spread_rel * 100:>8.1f}"
                f"{r.heavy_light_meas:>6.2f}{r.heavy_light_model:>7.2f}  {','.join(r.flags)}"
            )
        return "\n".join(out)


def failure_map(
    prob: CalibrationProblem,
    ev: Evaluation,
    res: MethodResult | None = None,
    meas: Measurements | None = None,
) -> FailureMap:
    m = meas or prob.meas
    # the uncertainty of the comparison: the spread over passages/√n with the problem's model-form
    # floor, and the loggers' gain prior in quadrature (CalibrationProblem.sigma, the objective's σ)
    y, sig = m.mean(), prob.sigma(m)
    valid = m.valid
    with np.errstate(all="ignore"):
        spread = m.spread() / y
        hl_meas = row_nanmean(m.heavy_light) if m.heavy_light.size else np.full(len(m.sensors), np.nan)
    at_lo = res.at_lower if res is not None else np.zeros(len(prob.keys), dtype=bool)
    at_hi = res.at_upper if res is not None else np.zeros(len(prob.keys), dtype=bool)
    idx = {(s.line, s.bearer, s.side): i for i, s in enumerate(m.sensors)}
    rows = []
    for i, s in enumerate(m.sensors):
        p = prob.sensor_param[i]
        other = idx.get((s.line, s.bearer, "cess" if s.side == "6ft" else "6ft"))
        a_m = a_p = float("nan")
        if other is not None:
            six, ces = (i, other) if s.side == "6ft" else (other, i)
            with np.errstate(all="ignore"):
                a_m = float(y[six] / y[ces])
                a_p = float(ev.pred[six] / ev.pred[ces])
        r = float(ev.pred[i] - y[i]) if np.isfinite(y[i]) else float("nan")
        excl = {"saturated", "clipped", "missing_data", "below_noise_floor", "clock_jump"}
        rows.append(
            FailureRow(
                s.sensor_id,
                s.line,
                s.bearer,
                s.side,
                float(y[i]),
                float(ev.pred[i]),
                r,
                float(r / y[i]) if np.isfinite(y[i]) and y[i] else float("nan"),
                float(sig[i]),
                float(r / sig[i]) if np.isfinite(r) else float("nan"),
                bool(p >= 0 and at_lo[p]),
                bool(p >= 0 and at_hi[p]),
                a_m,
                a_p,
                float(np.nan_to_num(spread[i])),
                float(hl_meas[i]),
                float(ev.heavy_light[i]),
                m.flags[i],
                bool(set(m.flags[i]) & excl),
                bool(valid[i]),
            )
        )
    th = res.theta if res is not None else ev.theta
    stiff: tuple[StiffnessEntry, ...] = ()
    if th is not None and len(th) == len(prob.keys):
        stiff = tuple((k[0], k[1], k[2], float(np.exp(t))) for k, t in zip(prob.keys, th, strict=True))
    return FailureMap(tuple(rows), stiff)
