"""Weld dip: the wheel-over-dip force model and the speed-dependent quasi-static load field,
checked against the coupled dynamic passage solver.

* (a) the model's contact-force increment ΔF(x; v) against the dynamic solver's contact force
  with minus without the dip (``simulate_passage``, ``PassageOptions.fast()``, plain crop, no
  S&C geometry): the peak increment and its position after the weld, Class 91 and Mark IV
  wheels, 3 speeds;
* (b) the same model with a rigid contact on a Jenkins dipped joint against Jenkins' P2
  formula (P2 ∝ 2α v), 3 speeds;
* (c) bearer-deflection increments of the quasi-static surrogate with the OLD field (speed-
  independent, 1 + a·triangle over 2 m, a = depth / 2 mm) and the NEW field (speed-dependent)
  against the dynamic solver's, rms over the 5 bearers around the weld, 3 speeds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crossover_twin.analysis.validation import Check, case

AREA = "weld"
DEPTH = 0.3e-3  # m, the weld-dip experiment's depth
LENGTH = 1.0  # m
SPEEDS = (35.0, 45.0, 55.0)
PLAIN = ((-16, -2), -9)  # crop (first, last Down bearer), weld bearer
PANEL = ((40, 54), 45)
OLD_DEPTH_PER_UNIT = 2e-3  # m per unit load increment of the old field (its assumption)
PEAK_TOL = 0.30  # relative, (a)
POS_TOL = 0.15  # m, (a)
P2_TOL = 0.05  # relative, (b)


@dataclass
class _Runs:
    x0: float
    bearers: list[int]
    dyn_pct: dict[float, list[float]]  # speed -> % change of each bearer's 6ft peak
    qs_old_pct: dict[float, list[float]]
    qs_new_pct: dict[float, list[float]]
    force: dict[float, list[tuple[str, float, float, float, float]]]  # label, dyn pk, pos, model pk, pos


def _runs(crop: tuple[int, int], b0: int, speeds: tuple[float, ...], with_force: bool) -> _Runs:
    """Dynamic passages (Class 91 + 1 Mark IV, fast mesh, no S&C geometry) with and without the
    dip on the 6ft rail at Down bearer ``b0``, and the quasi-static surrogate's sweeps with the
    old and the new field, on the calibrator's model of the same crop."""
    import warnings

    from crossover_twin.core.calibration.forward import (
        COACH_WHEELSET,
        LOCO_WHEELSET,
        QuasiStaticSurrogate,
        intercity_train,
    )
    from crossover_twin.core.degradation import DegradationState, WeldDip
    from crossover_twin.core.diagnosis.hidden import crop_for
    from crossover_twin.core.effects.weld_dip import WeldLoadField, track_at
    from crossover_twin.core.solver.p2 import Wheel, dip_force
    from crossover_twin.core.solver.passage import PassageOptions, simulate_passage, site_excitation_for
    from crossover_twin.core.track.assembly import build_track
    from crossover_twin.core.vehicle import build_train
    from crossover_twin.io.site import load_site
    from crossover_twin.io.vehicles import site_traffic_consist

    site = load_site("default")
    small = crop_for(site, crop)
    x0 = {b.number: b.x for b in small.bearers_of("down")}[b0]
    nums = [b.number for b in small.bearers_of("down")]
    i0 = nums.index(b0)
    bearers = nums[i0 - 2 : i0 + 3]
    consist = site_traffic_consist(1, "weld-check")
    vmodel = build_train(consist)
    base = build_track(small)
    dyn = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for depth in (0.0, DEPTH):
            st = DegradationState(welds=(WeldDip("down", "6ft", x0, depth, LENGTH),)) if depth else None
            tr = base.with_degradation(st)
            for v in speeds:
                dyn[(depth, v)] = simulate_passage(
                    tr, vmodel, v, excitation=site_excitation_for(tr, use_sandc=False),
                    options=PassageOptions.fast(),
                )
    out = _Runs(x0, bearers, {}, {}, {}, {})
    rows = np.array([base.seat_info.index("down", b, "6ft") for b in bearers], dtype=np.int64)
    sur = QuasiStaticSurrogate(base, rows)
    train = intercity_train(1)
    a = DEPTH / OLD_DEPTH_PER_UNIT

    def old(x: np.ndarray) -> np.ndarray:
        return np.asarray(1.0 + a * np.clip(1.0 - np.abs(x - x0) / 1.0, 0.0, 1.0))

    old.rail_side = "6ft"  # type: ignore[attr-defined]
    q0 = sur.sweep(train).raw_peak
    qo = sur.sweep(train, load_field=old).raw_peak
    new = WeldLoadField("down", "6ft", x0, DEPTH, LENGTH)
    for v in speeds:
        r0, r1 = dyn[(0.0, v)], dyn[(DEPTH, v)]
        keys = r0.seat_keys
        pk = []
        for r in (r0, r1):
            js = [keys.index(("down", b, "6ft")) for b in bearers]
            pk.append(np.array([float(np.max(r.seat_displacement[:, j] - r.static_seat[j])) for j in js]))
        out.dyn_pct[v] = list(100.0 * (pk[1] / pk[0] - 1.0))
        qn = sur.sweep(train, load_field=new.at_speed(v, base)).raw_peak
        out.qs_old_pct[v] = list(100.0 * (qo / q0 - 1.0))
        out.qs_new_pct[v] = list(100.0 * (qn / q0 - 1.0))
        if with_force:
            labs = r0.wheel_labels
            rows_f = []
            for lab, ws in (("v0.a1.6ft", LOCO_WHEELSET), ("v1.a1.6ft", COACH_WHEELSET)):
                w = labs.index(lab)
                xw = r0.x_front - r0.wheel_offset_m[w]
                win = (xw - x0 > -1.0) & (xw - x0 < 3.0)
                d_all = r1.contact_force[:, w].astype(float) - r0.contact_force[:, w].astype(float)
                dF = np.where(win, d_all, 0.0)
                P = float(r0.static_wheel_load_N[w])
                et = track_at(base, "down_6ft", x0)
                wh = Wheel(0.5 * ws[0], P, k_primary=ws[1], c_primary=ws[2])
                fm = dip_force(xw - x0, v, DEPTH, LENGTH, wh, et)
                i, k = int(np.argmax(dF)), int(np.argmax(fm))
                rows_f.append((lab, float(dF[i]), float(xw[i] - x0), float(fm[k]), float(xw[k] - x0)))
            out.force[v] = rows_f
    return out


def force_checks(speeds: tuple[float, ...] = SPEEDS) -> list[Check]:
    """(a) on the plain crop at ``speeds``."""
    r = _runs(PLAIN[0], PLAIN[1], speeds, True)
    out = []
    for v in speeds:
        for lab, fd, xd, fm, xm in r.force[v]:
            rel = abs(fm - fd) / abs(fd)
            ok = rel <= PEAK_TOL and abs(xm - xd) <= POS_TOL
            out.append(Check(
                AREA, f"wheel-over-dip ΔF vs dynamic contact force, {lab}, {v:g} m/s (0.3 mm x 1 m dip)",
                "simulate_passage fast mesh, contact force with minus without the dip (plain crop "
                "-16..-2, dip at -9 6ft)", round(fd / 1e3, 2), round(fm / 1e3, 2), "kN",
                f"peak increment ±{PEAK_TOL:.0%}, its position after the weld centre ±{POS_TOL} m",
                ok, note=f"peak position: dynamic {xd:+.2f} m, model {xm:+.2f} m",
                details={"dyn_pos_m": round(xd, 3), "model_pos_m": round(xm, 3), "rel_err": round(rel, 3)},
            ))
    return out


def p2_checks(speeds: tuple[float, ...] = SPEEDS) -> list[Check]:
    """(b): the model with a rigid contact on a Jenkins dipped joint (2α = 10 mrad, 6 m
    quadratic approach on each side) against Jenkins' P2 = 2αv √(M/(M+m)) [1 − πc/(4√(k(M+m)))]
    √(k M), the P2 read as the track spring force k_t·max z_r."""
    from crossover_twin.core.excitation import dipped_joint
    from crossover_twin.core.solver.p2 import DT_S, EffectiveTrack, Wheel, response_of_trajectory

    et = EffectiveTrack(72e6, 230.0, 3.35e4, 34.5)  # the plain line's fit (effective_track)
    wh = Wheel(1300.0, 100e3, 0.5)
    out = []
    vals = {}
    for v in speeds:
        n = int(1.6 / DT_S)
        x = -0.4 * v + v * DT_S * np.arange(n)
        f, z = response_of_trajectory(dipped_joint(x, 0.0, 0.005, 6.0), DT_S, wh, et, rigid_contact=True)
        p2 = et.k * float(np.max(z))
        mu, mt, kt, ct = wh.m_unsprung, et.m, et.k, et.c
        damp = 1.0 - np.pi * ct / (4.0 * np.sqrt(kt * (mu + mt)))
        ref = 0.01 * v * np.sqrt(mu / (mu + mt)) * damp * np.sqrt(kt * mu)
        vals[v] = p2
        out.append(Check(
            AREA, f"P2 of a dipped joint (2α = 10 mrad) at {v:g} m/s, rigid contact",
            "Jenkins et al. 1974 P2 formula (closed form)", round(float(ref) / 1e3, 2), round(p2 / 1e3, 2),
            "kN", f"±{P2_TOL:.0%}", abs(p2 / ref - 1.0) <= P2_TOL,
            note="Class 91 half wheelset 1300 kg; track k 72 MN/m, m 230 kg, c 33.5 kN·s/m",
        ))
    lo, hi = min(speeds), max(speeds)
    ratio = vals[hi] / vals[lo]
    out.append(Check(
        AREA, f"P2 ∝ v: P2({hi:g}) / P2({lo:g}) of the model", "Jenkins: P2 − P0 ∝ 2α v",
        round(hi / lo, 4), round(ratio, 4), "-", "±3 %", abs(ratio / (hi / lo) - 1.0) <= 0.03,
    ))
    return out


def field_checks(crop: tuple[int, int], b0: int, speeds: tuple[float, ...] = SPEEDS) -> list[Check]:
    """(c) on one crop: rms over the 5 bearers (6ft) of (surrogate − dynamic) % peak change, old
    and new field, per speed and over all speeds; the new one must be closer overall."""
    r = _runs(crop, b0, speeds, False)
    err_old, err_new = [], []
    out = []
    for v in speeds:
        d = np.array(r.dyn_pct[v])
        eo = float(np.sqrt(np.mean((np.array(r.qs_old_pct[v]) - d) ** 2)))
        en = float(np.sqrt(np.mean((np.array(r.qs_new_pct[v]) - d) ** 2)))
        err_old.append(eo)
        err_new.append(en)
        fmt = ", ".join
        out.append(Check(
            AREA, f"bearer increments, crop {crop[0]}..{crop[1]}, dip at {b0} 6ft, {v:g} m/s: rms error, "
                  "new field",
            "simulate_passage fast mesh: % change of each bearer's 6ft peak (Class 91 + 1 Mark IV)",
            round(eo, 2), round(en, 2), "% (rms over 5 bearers)",
            "reported (reference column = the old field's rms error)", True,
            note=(f"bearers {r.bearers}: dynamic {fmt(f'{x:+.1f}' for x in d)}; new "
                  f"{fmt(f'{x:+.1f}' for x in r.qs_new_pct[v])}; old "
                  f"{fmt(f'{x:+.1f}' for x in r.qs_old_pct[v])}"),
        ))
    ro = float(np.sqrt(np.mean(np.square(err_old))))
    rn = float(np.sqrt(np.mean(np.square(err_new))))
    out.append(Check(
        AREA, f"bearer increments, crop {crop[0]}..{crop[1]}, dip at {b0} 6ft: new field closer than old",
        "the same dynamic passages at " + ", ".join(f"{v:g}" for v in speeds) + " m/s",
        round(ro, 2), round(rn, 2), "% (rms over bearers and speeds)", "new < old", rn < ro,
    ))
    return out


@case(AREA, "wheel-over-dip force model vs the dynamic solver's contact force (plain crop)", slow=True)
def weld_force() -> list[Check]:
    return force_checks()


@case(AREA, "wheel-over-dip model: Jenkins P2 of a dipped joint")
def weld_p2() -> list[Check]:
    return p2_checks()


@case(AREA, "weld dip field: bearer increments vs the dynamic solver (plain crop)", slow=True)
def weld_field_plain() -> list[Check]:
    return field_checks(*PLAIN)


@case(AREA, "weld dip field: bearer increments vs the dynamic solver (crossing panel)", slow=True)
def weld_field_panel() -> list[Check]:
    return field_checks(*PANEL)
