"""Reading a logger where it is glued on its bearer (``TrackModel.point_rows``).

The reference for a semi-flexible long bearer is independent of the finite elements: the
closed-form transfer matrix of an Euler–Bernoulli beam on a Winkler foundation (piecewise
constant modulus, free ends, point loads), ``EI w'''' + k_f w = Σ P δ(y − a)``, solved by
shooting with the exact matrix exponential of each uniform stretch. The calibration case shows
what reading the loggers at their offsets is worth on a campaign whose loggers sit near the
bearer ends, as site teams glue them.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from crossover_twin.analysis.validation import Check, case
from crossover_twin.core.layout import SiteLayout
from crossover_twin.core.solver.static import StaticSolver
from crossover_twin.core.track.assembly import build_track
from crossover_twin.core.track.model import TrackModel

AREA = "sensors"
FloatArray = NDArray[np.float64]


def beam_on_winkler(y0: float, y1: float, EI: float, kf: list[tuple[float, float, float]],
                    loads: list[tuple[float, float]], y_out: FloatArray) -> FloatArray:
    """w(``y_out``) [m, + down] of a free-free Euler–Bernoulli beam on [y0, y1] m with bending
    stiffness ``EI`` [N·m²] on a Winkler foundation of stretches ``kf`` (a, b, modulus N/m²),
    under point loads ``loads`` (y m, P N). State z = (w, w', w'', w'''); a load makes the jump
    ``EI Δw''' = P``; the free ends have ``w'' = w''' = 0``."""

    def step(k: float, length: float) -> FloatArray:
        a = np.zeros((4, 4))
        a[0, 1] = a[1, 2] = a[2, 3] = 1.0
        a[3, 0] = -k / EI
        return np.asarray(sla.expm(a * length))

    def k_at(y: float) -> float:
        for a, b, k in kf:
            if a - 1e-12 <= y <= b + 1e-12:
                return k
        raise ValueError(f"y = {y} m is on no foundation stretch")

    pts = {y0, y1, *(a for a, _, _ in kf), *(b for _, b, _ in kf), *(y for y, _ in loads),
           *(float(y) for y in y_out)}
    breaks = sorted(b for b in pts if y0 - 1e-12 <= b <= y1 + 1e-12)

    def shoot(z0: FloatArray, with_loads: bool) -> dict[float, FloatArray]:
        z = z0.copy()
        out = {breaks[0]: z.copy()}
        for a, b in zip(breaks[:-1], breaks[1:], strict=True):
            if with_loads:
                for yl, pl in loads:
                    if abs(yl - a) < 1e-12:
                        z = z + np.array([0.0, 0.0, 0.0, pl / EI])
            z = step(k_at(0.5 * (a + b)), b - a) @ z
            out[b] = z.copy()
        return out

    e = np.eye(4)
    end = shoot(np.zeros(4), True)[breaks[-1]]
    cols = [shoot(e[i], False)[breaks[-1]] for i in (0, 1)]
    c = np.linalg.solve(np.column_stack([v[2:] for v in cols]), -end[2:])
    states = shoot(c[0] * e[0] + c[1] * e[1], True)
    return np.array([states[min(states, key=lambda b: abs(b - y))][0] for y in y_out])


def lone_long_bearer(seg: float) -> tuple[TrackModel, SiteLayout]:
    """Bearer 38 of the default site alone (its Down and Up parts, the collar broken so the
    Down part is a free beam), no rails, no USP, linear trackbed, the shear made negligible
    (an Euler–Bernoulli beam); ``seg`` [m] the chain's largest segment."""
    from crossover_twin.io.site import load_site

    site = load_site("default")
    parts = tuple(replace(site.bearer(ln, 38), seats=(), usp="none") for ln in ("down", "up"))
    params = replace(site.params, tensionless=False, bearer_kappa=1e6, connection="broken")
    lay = SiteLayout("bearer38", (), parts, params, site.line_y)
    return build_track(lay, bearer_max_segment=seg, bearer_support="nodes"), lay


def bearer_reading(seg: float, share_6ft: float, y_out: FloatArray, P: float = 60e3
                   ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(model, beam reference, straight line through the two rail seats) [m] at ``y_out`` on
    the lone long bearer (:func:`lone_long_bearer`) under ``P`` on the cess rail and
    ``share_6ft·P`` on the 6ft rail."""
    m, lay = lone_long_bearer(seg)
    b = lay.bearer("down", 38)
    p = lay.params
    h = p.rail_y_half
    loads = [(-h, P), (h, share_6ft * P)]
    f = np.zeros(m.n_dof)
    for y, pl in loads:
        f += pl * m.point_rows([("down", 38, y)]).toarray()[0]
    u = StaticSolver(m).solve(f).u
    got = np.asarray(m.point_rows([("down", 38, float(y)) for y in y_out]) @ u)
    EI = p.bearer_E * p.bearer_w * p.bearer_h**3 / 12.0
    yc = lay.centre_y("down")
    kf = [(b.y_min, yc, p.trackbed_k / (yc - b.y_min)), (yc, b.y_max, p.trackbed_k / (b.y_max - yc))]
    ref = beam_on_winkler(b.y_min, b.y_max, EI, kf, loads, np.asarray(y_out, dtype=np.float64))
    w_rails = m.point_rows([("down", 38, -h), ("down", 38, h)]) @ u
    straight = w_rails[0] + (w_rails[1] - w_rails[0]) * (np.asarray(y_out) + h) / (2 * h)
    return got, ref, np.asarray(straight)


@case(AREA, "logger on a long bearer read at its offset vs a beam on a Winkler foundation")
def long_bearer_offset() -> list[Check]:
    m, lay = lone_long_bearer(0.4)
    b = lay.bearer("down", 38)
    y_out = np.array([b.y_min, b.y_min + 0.15, -0.4, 0.0, 0.31, 0.753, b.y_max - 0.15, b.y_max])
    out = []
    for seg, tol in ((0.4, 0.04), (0.05, 0.003)):
        got, ref, straight = bearer_reading(seg, 0.2, y_out)
        scale = float(np.max(np.abs(ref)))
        err = float(np.max(np.abs(got - ref)) / scale)
        miss = float(np.max(np.abs(straight - ref)) / scale)
        out.append(Check(
            AREA,
            f"long bearer 38 (chain ≤ {seg:g} m), 60 kN cess + 12 kN 6ft: largest reading error",
            "closed-form beam on a Winkler foundation (free ends, Euler–Bernoulli)",
            0.0,
            100.0 * err,
            "% of the largest deflection",
            f"≤ {100 * tol:g} %",
            err <= tol,
            f"at 8 places from end to end, 0.15 m from each end among them; a straight bearer "
            f"through the two rail seats misses by {100 * miss:.1f} %",
        ))
    return out


@case(AREA, "loggers near the bearer ends: the calibrator reads them where they are", slow=True)
def end_loggers_control() -> list[Check]:
    from dataclasses import replace as dc_replace

    from crossover_twin.core.calibration.problem import CalibrationProblem
    from crossover_twin.core.diagnosis import DiagnosisSettings, run_loop
    from crossover_twin.core.diagnosis.hidden import CASES, case_campaign
    from crossover_twin.io.site import load_site

    c = CASES["control"]
    cc = case_campaign(c, load_site("default"))
    insets = sorted({round(abs(s.lateral_offset_m), 3) for s in cc.sensors})
    errs = {}
    for mode in ("offset", "rail"):
        prob = cc.problem(c)
        if mode == "rail":
            meas = dc_replace(prob.meas, sensors=tuple(dc_replace(s, lateral_offset_m=None)
                                                       for s in prob.meas.sensors))
            prob = CalibrationProblem(build_track(cc.layout), meas, {cc.train.name: cc.train})
        loop = run_loop(prob, auto=True, settings=DiagnosisSettings(max_effects=c.max_effects, matched=False))
        errs[mode] = (loop.steps[0].mean_abs_error_pct, len(loop.applied.records))
    return [Check(
        AREA,
        "control crop 40-54, loggers 0.15 m from their bearer ends: baseline error read at the offsets",
        "the same campaign read under the rails (what ignoring lateral_offset_m gives)",
        errs["rail"][0],
        errs["offset"][0],
        "%",
        "below a tenth of the rail reading, nothing added",
        errs["offset"][0] < 0.1 * errs["rail"][0] and errs["offset"][1] == 0,
        f"|y| of the loggers {insets} m; effects added: {errs['offset'][1]} at the offsets, "
        f"{errs['rail'][1]} under the rails",
    )]
