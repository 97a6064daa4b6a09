"""Verification of the track core. Every reference is computed inside the case."""

from __future__ import annotations

import math
from dataclasses import replace
from functools import lru_cache

import numpy as np
import scipy.integrate as si
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from crossover_twin.analysis.validation import Check, case, rel_err
from crossover_twin.core.degradation import DegradationState, UspState, Void
from crossover_twin.core.laws import series_stiffness
from crossover_twin.core.layout import RailSection, SiteLayout, TrackParams, plain_layout
from crossover_twin.core.solver.receptance import receptance
from crossover_twin.core.solver.static import (
    StaticSolver,
    composite_stiffness,
    is_symmetric,
    point_load_vector,
    solve_gravity,
)
from crossover_twin.core.track.assembly import build_track
from crossover_twin.core.track.model import TrackModel

AREA = "track"
FloatArray = NDArray[np.float64]
UIC60 = RailSection("60E1", E=210e9, nu=0.3, kappa=0.4, A=7.67e-3, I=3.055e-5, mass=60.21)
EULER60 = replace(UIC60, name="60E1 (Euler)", kappa=1e9)


def _winkler_w0(EI: float, k: float, F: float) -> float:
    """Zimmermann / Winkler: w0 = F β / (2k), β = (k / 4EI)^¼ (Euler–Bernoulli beam)."""
    beta = (k / (4 * EI)) ** 0.25
    return F * beta / (2 * k)


def _timoshenko_winkler_w0(EI: float, kGA: float, k: float, F: float) -> float:
    """Timoshenko beam on a Winkler foundation, static point load, by Fourier integral:
    w0 = (F/π) ∫₀^∞ dξ / (k + EIξ⁴ / (1 + EIξ²/κGA))."""
    val, _ = si.quad(lambda q: 1.0 / (k + EI * q**4 / (1 + EI * q * q / kGA)), 0, np.inf, limit=400)
    return F * val / math.pi


def _plain_w0(
    section: RailSection,
    spacing: float,
    n_el: int = 1,
    kpad: float = 200e6,
    kb: float = 60e6,
    F: float = 100e3,
) -> float:
    scale = spacing / 0.6  # keep the stiffness per metre of the 0.6 m case
    p = TrackParams(pad_k=kpad * scale, trackbed_k=kb * scale, elements_per_span=n_el, tensionless=False)
    n = int(round(96 / spacing)) + 1
    lay = plain_layout("winkler", n, spacing, section, p)
    cs = composite_stiffness(build_track(lay), load=F, bearers=[n // 2])
    return float(cs.rail[0])


@case(AREA, "Winkler/Zimmermann beam on elastic foundation (UIC60, 0.6 m, 100 kN)")
def winkler() -> list[Check]:
    F, kpad, kb, a = 100e3, 200e6, 60e6, 0.6
    ks = kpad * kb / (kpad + kb)
    EI = UIC60.E * UIC60.I
    ref_e = _winkler_w0(EI, ks / a, F)
    ref_t = _timoshenko_winkler_w0(EI, UIC60.kappa * UIC60.G * UIC60.A, ks / a, F)
    src = "Zimmermann: w0 = Fβ/2k, β=(k/4EI)^¼, k = (1/kp+1/kb)⁻¹/a"
    out = []
    w_e06 = _plain_w0(EULER60, 0.6)
    out.append(
        Check(
            AREA,
            "Winkler: Euler rail, discrete sleepers at 0.6 m",
            src,
            ref_e * 1e3,
            w_e06 * 1e3,
            "mm",
            "±2 %",
            rel_err(w_e06, ref_e) <= 0.02,
            "load above a sleeper, both rails 100 kN",
        )
    )
    w_e01 = _plain_w0(EULER60, 0.1)
    out.append(
        Check(
            AREA,
            "Winkler: Euler rail, fine support 0.1 m",
            src,
            ref_e * 1e3,
            w_e01 * 1e3,
            "mm",
            "±0.5 %",
            rel_err(w_e01, ref_e) <= 0.005,
            "support every 0.1 m, same stiffness per metre",
        )
    )
    w_t06 = _plain_w0(UIC60, 0.6)
    out.append(
        Check(
            AREA,
            "Winkler: Timoshenko rail (κ=0.4), sleepers at 0.6 m",
            "Timoshenko beam on Winkler foundation (Fourier integral)",
            ref_t * 1e3,
            w_t06 * 1e3,
            "mm",
            "±2 %",
            rel_err(w_t06, ref_t) <= 0.02,
            f"shear adds {100 * (ref_t / ref_e - 1):.1f} % to the Euler value {ref_e * 1e3:.3f} mm",
        )
    )
    return out


@case(AREA, "Convergence with rail elements per span")
def convergence() -> list[Check]:
    ws = {n: _plain_w0(UIC60, 0.6, n) for n in (1, 2, 4)}
    spread = max(ws.values()) / min(ws.values()) - 1
    out = [
        Check(
            AREA,
            "Static w0 vs elements per span (1, 2, 4)",
            "exact Timoshenko elements: invariant",
            0.0,
            spread,
            "-",
            "spread < 1e-9",
            spread < 1e-9,
            ", ".join(f"{n}: {w * 1e3:.6f} mm" for n, w in ws.items()),
        )
    ]
    ref = _pp_closed_form(0.6)
    f = {n: _pp_from_receptance(n) for n in (2, 4, 6, 8)}
    errs = [f[n] / ref - 1 for n in (2, 4, 6, 8)]
    steps = [abs(f[b] - f[a]) for a, b in ((2, 4), (4, 6), (6, 8))]
    mono = all(b < a for a, b in zip(steps[:-1], steps[1:], strict=True)) and abs(errs[-1]) < 0.01
    out.append(
        Check(
            AREA,
            "Pinned-pinned frequency vs elements per span (2, 4, 6, 8)",
            "Timoshenko closed form",
            ref,
            f[8],
            "Hz",
            "error falls monotonically",
            mono,
            ", ".join(
                f"{n}: {v:.1f} Hz ({100 * e:+.2f} %)" for (n, v), e in zip(f.items(), errs, strict=True)
            ),
        )
    )
    return out


def _pp_closed_form(a: float) -> float:
    """First pinned-pinned bending frequency of a Timoshenko beam of span a (rotary inertia +
    shear): roots of (ρ²I/κG) ω⁴ − (ρI + ρEI/κG) k² ω² − ρA ω² + EI k⁴ = 0, k = π/a."""
    s = UIC60
    rho = s.mass / s.A
    k = math.pi / a
    c4 = rho**2 * s.I / (s.kappa * s.G)
    c2 = -(rho * s.I + rho * s.E * s.I / (s.kappa * s.G)) * k**2 - rho * s.A
    c0 = s.E * s.I * k**4
    r = np.roots([c4, c2, c0])
    return float(math.sqrt(min(r.real)) / (2 * math.pi))


@lru_cache(maxsize=8)
def _pp_from_receptance(n_el: int) -> float:
    p = TrackParams(
        pad_k=270e6,
        pad_loss=0.05,
        trackbed_k=100e6,
        trackbed_loss=0.2,
        g44_mass=325,
        elements_per_span=n_el,
        tensionless=False,
    )
    lay = plain_layout("pp", 61, 0.6, UIC60, p)
    m = build_track(lay)
    x = lay.bearer("down", 30).x + 0.3
    r = receptance(m, "down_cess", x, freq=np.linspace(800, 1400, 241))
    return r.peak_in(800, 1400)


@case(AREA, "Pinned-pinned frequency (UIC60, 0.6 m)")
def pinned_pinned() -> Check:
    ref = _pp_closed_form(0.6)
    f = _pp_from_receptance(4)
    return Check(
        AREA,
        "Pinned-pinned frequency from mid-span receptance, 4 elements/span",
        "Timoshenko simply supported span, closed form",
        ref,
        f,
        "Hz",
        "±3 %",
        rel_err(f, ref) <= 0.03,
        "pads 270 kN/mm, light damping so the peak is sharp",
    )


@case(AREA, "Receptance peaks of the plain track (Table 3.1)")
def receptance_peaks() -> list[Check]:
    # Table 3.1: pad 270 kN/mm, trackbed 100 kN/mm per sleeper end, sleeper 325 kg. The damping
    # values are read as kN·s/m (1.408, 1.451): as printed (kN·s/mm) they would give ζ ≈ 7.
    p = TrackParams(
        pad_k=270e6,
        pad_loss=1408.0 * 2 * math.pi * 250 / 270e6,
        trackbed_k=100e6,
        trackbed_loss=1451.0 * 2 * math.pi * 250 / 100e6,
        g44_mass=325.0,
        elements_per_span=4,
        tensionless=False,
    )
    lay = plain_layout("table31", 81, 0.6, UIC60, p)
    m = build_track(lay)
    x = lay.bearer("down", 40).x
    r = receptance(m, "down_cess", x, freq=np.geomspace(10, 3000, 300))
    f1 = r.peak_in(30, 250)
    f2 = r.peak_in(250, 800)
    return [
        Check(
            AREA,
            "Full-track resonance (point receptance above a sleeper)",
            "the stated range: 80–120 Hz",
            "80–120",
            f1,
            "Hz",
            "inside 80–120 Hz",
            80 <= f1 <= 120,
            "60E1, 0.6 m, Table 3.1",
        ),
        Check(
            AREA,
            "Rail-on-pad resonance",
            "the stated range: 350–500 Hz",
            "350–500",
            f2,
            "Hz",
            "inside 350–500 Hz",
            350 <= f2 <= 500,
            "all peaks 10–3000 Hz: " + ", ".join(f"{v:.0f}" for v in r.peaks(0)),
        ),
    ]


@case(AREA, "USP equivalent trackbed stiffness (Table 4.3)")
def usp_equivalents() -> list[Check]:
    p = TrackParams()
    out = []
    for kind, table in (("soft", 23.6), ("medium", 26.5)):
        ours = series_stiffness(p.trackbed_k, p.usp_k(kind)) / 1e6
        # and through the assembled model: a rigid sleeper with that USP
        lay = plain_layout("usp", 12, 0.65, params=p)
        lay = replace(lay, bearers=tuple(replace(b, usp=kind) for b in lay.bearers))
        k_model = float(build_track(lay).supports.k[0]) / 1e6
        out.append(
            Check(
                AREA,
                f"Trackbed with {kind} USP (eq. 4.4)",
                "thesis Table 4.3",
                table,
                k_model,
                "kN/mm/se",
                "±0.5 % (table is rounded)",
                rel_err(k_model, table) <= 0.005 and abs(ours - k_model) < 1e-9,
            )
        )
    return out


def _single_bearer(flexible: bool, tensionless: bool = True, seg: float | None = None,
                   support: str = "nodes") -> TrackModel:
    """Bearer 38 of the default site alone (Down and Up parts, rigid collar), no rails, no USP,
    40 kN/mm per sleeper end; ``seg``/``support``: chain spacing (m) and trackbed quadrature."""
    from crossover_twin.io.site import load_site

    site = load_site("default")
    parts = [
        replace(site.bearer(ln, 38), seats=(), usp="none", k_cess=None, k_6ft=None) for ln in ("down", "up")
    ]
    lay = SiteLayout("bearer38", (), tuple(parts), replace(site.params, tensionless=tensionless), site.line_y)
    return build_track(lay, flexible_long_bearers=flexible, bearer_max_segment=seg, bearer_support=support)


def _void_increase(m: TrackModel, gap_m: float = 2.5e-3) -> tuple[float, float, TrackModel]:
    """(increase under the cess rail, under the 6ft rail) [m] of bearer 38 under 5.7 t per Down
    rail when a ``gap_m`` void is put under its Down 6ft side (Fig. 5.21 spread), and the
    voided model."""
    h = 0.753
    gap = m.with_degradation(DegradationState(voids=(Void("down", 38, "6ft", gap_m),)))
    u0 = StaticSolver(m).solve(_bearer38_load(m)).u
    u1 = StaticSolver(gap).solve(_bearer38_load(gap)).u
    inc_c = _bearer_disp(gap, u1, "down", -h) - _bearer_disp(m, u0, "down", -h)
    inc_6 = _bearer_disp(gap, u1, "down", h) - _bearer_disp(m, u0, "down", h)
    return inc_c, inc_6, gap


def _bearer_disp(m: TrackModel, u: np.ndarray, line: str, y: float) -> float:
    flexible, ys, w, r = m.params["bearer_dofs"][(line, 38)]
    if not flexible:
        return float(u[w[0]] + u[r[0]] * (y - ys[0]))
    return float(u[w[int(np.argmin(np.abs(ys - y)))]])


def _bearer38_load(m: TrackModel, P: float = 5.7e3 * 9.81) -> np.ndarray:
    f = m.f_gravity.copy()
    h = m.layout.params.rail_y_half
    flexible, ys, w, r = m.params["bearer_dofs"][("down", 38)]
    for y in (-h, h):
        if flexible:
            f[w[int(np.argmin(np.abs(ys - y)))]] += P
        else:
            f[w[0]] += P
            f[r[0]] += P * (y - ys[0])
    return f


@case(AREA, "Single long bearer 38: rigid vs semi-flexible, 2.5 mm void, lift-off")
def long_bearer() -> list[Check]:
    h = 0.753
    res = {}
    for flex in (False, True):
        m = _single_bearer(flex)
        u = StaticSolver(m).solve(_bearer38_load(m)).u
        res[flex] = (_bearer_disp(m, u, "down", -h), _bearer_disp(m, u, "down", h))
    d_cess = abs(res[True][0] - res[False][0])
    d_6ft = abs(res[True][1] - res[False][1])
    out = [
        Check(
            AREA,
            "Bearer 38, 5.7 t per rail: rigid vs semi-flexible differ mainly under the 6ft rail",
            "thesis Fig. 4.16",
            "Δ6ft > Δcess (absolute values)",
            f"Δcess {d_cess * 1e3:.3f}, Δ6ft {d_6ft * 1e3:.3f}",
            "mm",
            "direction",
            d_6ft > d_cess,
            f"rigid: cess {res[False][0] * 1e3:.3f} / 6ft {res[False][1] * 1e3:.3f} mm; semi-flexible: cess "
            f"{res[True][0] * 1e3:.3f} / 6ft {res[True][1] * 1e3:.3f} mm",
        )
    ]
    m = _single_bearer(True)
    inc_c, inc_6, gap = _void_increase(m)
    # the void is spread in metres (core/degradation.py VoidSpread): the same case on a 0.1 m
    # chain with Gauss-point supports is the mesh-converged value of the same model
    fine_c, fine_6, _ = _void_increase(_single_bearer(True, seg=0.1, support="gauss"))
    n_gapped = int(np.sum(gap.supports.gap > 0))
    conv = f"0.1 m Gauss chain: 6ft +{fine_6 * 1e3:.3f} / cess +{fine_c * 1e3:.3f} mm"
    out.append(
        Check(
            AREA,
            "2.5 mm void (Fig. 5.21 spread): increase under the 6ft rail",
            "thesis Fig. 5.23: +1.4 mm",
            1.4,
            inc_6 * 1e3,
            "mm",
            "±40 %",
            abs(inc_6 * 1e3 - 1.4) <= 0.4 * 1.4,
            f"{n_gapped} springs gapped (2.5 / 2.0 / 1.5 mm over 0.6 m thesis bodies, in metres); {conv}",
        )
    )
    out.append(
        Check(
            AREA,
            "2.5 mm void: increase under the cess rail",
            "thesis Fig. 5.23: +0.6 mm",
            0.6,
            inc_c * 1e3,
            "mm",
            "±40 %",
            abs(inc_c * 1e3 - 0.6) <= 0.4 * 0.6,
            conv,
        )
    )
    # tensionless: a Down-only load lifts the far (Up cess) end; its support force is then zero
    far = np.nonzero((m.supports.line == "up") & (m.supports.y > m.supports.y.max() - 0.3))[0]
    lin = _single_bearer(True, tensionless=False)
    s, sl = StaticSolver(m), StaticSolver(lin)
    d57 = float((m.supports.B[far] @ s.solve(_bearer38_load(m)).u).min())
    mult, lifted, detail = 0.0, False, ""
    # the smallest load (in steps) at which the far end lifts: its tensionless springs then carry
    # nothing while the same springs, linear, would pull
    for mult in (1.0, 2.0, 3.0, 4.0, 6.0, 8.0):
        r = s.solve(_bearer38_load(m, P=mult * 5.7e3 * 9.81))
        d_far = m.supports.B[far] @ r.u
        u_lin = sl.solve(_bearer38_load(lin, P=mult * 5.7e3 * 9.81)).u
        f_lin = lin.supports.force(lin.supports.B @ u_lin)[far]
        if np.all(d_far < 0) and np.all(f_lin < 0):
            lifted = bool(np.all(r.support_force[far] == 0.0))
            detail = (
                f"lifts {-d_far.max() * 1e3:.3f} mm with force {r.support_force[far].max():.1f} N, a linear "
                f"spring would pull {-f_lin.min() / 1e3:.2f} kN ({r.iterations} active-set iterations)"
            )
            break
    out.append(
        Check(
            AREA,
            "Tensionless support: far end of bearer 38 lifts under a Down-only load",
            "thesis §5.2.2 / Fig. 5.16",
            "lift, force 0",
            f"lifts from {mult:g} × 5.7 t per rail",
            "-",
            "mechanism: d < 0 ⇒ F = 0 (linear spring would pull)",
            lifted,
            f"at 5.7 t the far end stays compressed by {d57 * 1e3:.3f} mm (gravity preload of the "
            f"{m.layout.bearer('up', 38).length:.2f} m Up part exceeds the uplift in our geometry); "
            f"at {mult:g} × 5.7 t it {detail}",
        )
    )
    return out


@lru_cache(maxsize=4)
def _trend_sweep(k_tb: float) -> dict[tuple[int, str], float]:
    from crossover_twin.io.site import load_site

    site = load_site("default")
    lay = replace(site, params=replace(site.params, trackbed_k=k_tb))
    lay = replace(lay, bearers=tuple(replace(b, k_cess=None, k_6ft=None) for b in lay.bearers))
    m = build_track(lay)
    m = m.with_degradation(
        DegradationState(usp=tuple(UspState(b.line, b.number, "none") for b in lay.bearers))
    )
    cs = composite_stiffness(m, lines=("down",))
    return {(int(b), str(s)): float(k) for b, s, k in zip(cs.bearer, cs.side, cs.k, strict=True)}


@case(AREA, "Composite-stiffness trends of §6.1 (default site, no USP, rigid joints)", slow=False)
def composite_trends() -> list[Check]:
    k40, k20 = _trend_sweep(40e6), _trend_sweep(20e6)

    def ratio(b: int) -> float:
        return float(np.mean([k40[(b, s)] / k20[(b, s)] for s in ("cess", "6ft")]) - 1)

    out = []
    for b, ref in ((47, 0.30), (13, 0.53)):
        r = ratio(b)
        out.append(
            Check(
                AREA,
                f"40 vs 20 kN/mm/se at bearer {b}",
                "thesis §6.1",
                ref * 100,
                r * 100,
                "%",
                "±10 points",
                abs(r - ref) <= 0.10,
                f"cess {k40[(b, 'cess')] / 1e6:.1f}/{k20[(b, 'cess')] / 1e6:.1f}, 6ft "
                f"{k40[(b, '6ft')] / 1e6:.1f}/{k20[(b, '6ft')] / 1e6:.1f} kN/mm",
            )
        )

    def asym(lo: int, hi: int) -> float:
        return float(
            np.mean([k40[(b, "6ft")] - k40[(b, "cess")] for b in range(lo, hi + 1) if (b, "6ft") in k40])
        )

    a_plain, a_switch, a_long = asym(-10, 0), asym(14, 37), asym(38, 65)
    out.append(
        Check(
            AREA,
            "6ft stiffer than cess where bearers lengthen and the diverging rail adds bending",
            "thesis §6.1",
            "plain < switch (14–37) < jointed (38–65)",
            f"{a_plain / 1e6:.2f} / {a_switch / 1e6:.2f} / {a_long / 1e6:.2f}",
            "kN/mm",
            "direction",
            a_plain < a_switch < a_long,
            "mean k(6ft) − k(cess) per zone",
        )
    )
    zone = {b: k for (b, s), k in k40.items() if s == "6ft" and 1 <= b <= 117}
    b_max = max(zone, key=lambda b: zone[b])
    out.append(
        Check(
            AREA,
            "Stiffest point of the S&C (6ft rail) is at the crossing",
            "thesis §6.1: bearers 45–51",
            "45–51",
            b_max,
            "bearer",
            "inside 45–51",
            45 <= b_max <= 51,
            f"{zone[b_max] / 1e6:.1f} kN/mm",
        )
    )
    return out


@case(AREA, "Invariants: symmetry, positive definiteness, zero-gap support")
def invariants() -> list[Check]:
    from crossover_twin.io.site import load_site

    m = build_track(load_site("plain"))
    cs = composite_stiffness(m, bearers=list(range(20, 90, 7)))
    kc = cs.k[cs.side == "cess"]
    k6 = cs.k[cs.side == "6ft"]
    d = float(np.max(np.abs(kc / k6 - 1)))
    out = [
        Check(
            AREA,
            "Symmetric plain track: equal composite stiffness on both rails",
            "symmetry",
            0.0,
            d,
            "-",
            "< 1e-9",
            d < 1e-9,
        )
    ]
    md = build_track(load_site("default"))
    sym = is_symmetric(md.K) and is_symmetric(md.M) and is_symmetric(md.C)
    Ks = md.K_with_supports().tocsc()
    lam = spla.eigsh(Ks, k=1, sigma=-1.0, which="LM", return_eigenvectors=False)[0]
    out.append(
        Check(
            AREA,
            "Default site: K, M, C symmetric; K + supports positive definite",
            "FE theory",
            "> 0",
            float(lam),
            "N/m",
            "symmetric and λ_min > 0",
            bool(sym and lam > 0),
            f"{md.n_dof} DOF, {md.supports.n} supports",
        )
    )
    # zero-gap void on linear supports == tensionless springs there
    lin = build_track(load_site("default"), tensionless=False)
    targets = [(ln, b, s) for ln, b in (("down", 45), ("down", 20), ("up", 47)) for s in ("cess", "6ft")]
    z = lin.with_degradation(DegradationState(voids=tuple(Void(ln, b, s, 0.0) for ln, b, s in targets)))
    mask = z.supports.tensionless.copy()
    t = replace(lin, supports=replace(lin.supports, tensionless=mask))
    f = lin.f_gravity + point_load_vector(
        lin,
        [
            ("down_cess", lin.layout.bearer("down", 45).x, 2e5),
            ("down_6ft", lin.layout.bearer("down", 45).x, 2e5),
        ],
    )
    uz = StaticSolver(z).solve(f).u
    ut = StaticSolver(t).solve(f).u
    diff = float(np.max(np.abs(uz - ut)) / np.max(np.abs(ut)))
    lift = int(np.sum(~StaticSolver(z).active_of(uz)))
    out.append(
        Check(
            AREA,
            "Gapped support with zero gap equals a tensionless support",
            "eq. 5.3 with gap = 0",
            0.0,
            diff,
            "-",
            "< 1e-12 relative",
            diff < 1e-12 and mask.sum() > 0,
            f"{int(mask.sum())} springs affected, {lift} lifted under 200 kN per rail",
        )
    )
    g = solve_gravity(md)
    out.append(
        Check(
            AREA,
            "Gravity equilibrium: support forces carry the self-weight",
            "statics",
            float(md.f_gravity.sum()),
            float(g.support_force.sum()),
            "N",
            "±1e-9 relative",
            rel_err(float(g.support_force.sum()), float(md.f_gravity.sum())) < 1e-9,
        )
    )
    return out


# ---------------------------------------------------------------------------------------------
# Modal solver and the static / dynamic solvers against each other
# ---------------------------------------------------------------------------------------------


def _beam_KM(
    section: RailSection, length: float, n_el: int, rotary: bool = True
) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """K, M (DOFs [w0, θ0, w1, θ1, ...]) of a free uniform beam of ``n_el`` Timoshenko elements
    (``rotary``: include the rotary inertia ρI)."""
    from crossover_twin.core.track.beam import element_matrices

    L = np.full(n_el, length / n_el)
    s = section
    EI = np.full(n_el, s.E * s.I)
    kGA = np.full(n_el, s.kappa * s.G * s.A)
    rhoA = np.full(n_el, s.mass)
    rhoI = np.full(n_el, s.mass / s.A * s.I if rotary else 0.0)
    Ke, Me, _ = element_matrices(EI, kGA, rhoA, rhoI, L)
    dofs = 2 * np.arange(n_el)[:, None] + np.arange(4)[None, :]
    r = np.repeat(dofs, 4, axis=1).ravel()
    c = np.tile(dofs, (1, 4)).ravel()
    n = 2 * (n_el + 1)
    K = sp.csr_matrix((Ke.ravel(), (r, c)), shape=(n, n))
    M = sp.csr_matrix((Me.ravel(), (r, c)), shape=(n, n))
    return K, M


def _ss_timoshenko(section: RailSection, span: float, mode: int) -> float:
    """Mode ``mode`` (bending branch) of a simply supported Timoshenko beam, closed form: the
    lower root of (ρ²I/κG) ω⁴ − (ρI + ρEI/κG) k² ω² − ρA ω² + EI k⁴ = 0 with k = mode·π/span."""
    s = section
    rho = s.mass / s.A
    k = mode * math.pi / span
    c4 = rho**2 * s.I / (s.kappa * s.G)
    c2 = -(rho * s.I + rho * s.E * s.I / (s.kappa * s.G)) * k**2 - rho * s.A
    r = np.roots([c4, c2, s.E * s.I * k**4])
    return float(math.sqrt(min(r.real)) / (2 * math.pi))


@case(AREA, "Modal solver: beam natural frequencies against closed forms")
def modal_beams() -> list[Check]:
    from crossover_twin.core.solver.modal import modes

    out = []
    # simply supported Timoshenko UIC60, 1.8 m (three sleeper spans: shear and rotary inertia matter)
    span, n_el = 1.8, 24
    K, M = _beam_KM(UIC60, span, n_el)
    keep = np.setdiff1d(np.arange(K.shape[0]), [0, 2 * n_el])  # w = 0 at both ends
    md = modes(K[keep][:, keep], M[keep][:, keep], n_modes=3)
    for i in range(3):
        ref = _ss_timoshenko(UIC60, span, i + 1)
        eb = _ss_timoshenko(EULER60, span, i + 1)
        out.append(
            Check(
                AREA,
                f"Simply supported Timoshenko beam (UIC60, {span} m), mode {i + 1}",
                "closed form, k = nπ/L (Timoshenko frequency equation)",
                ref,
                float(md.freq[i]),
                "Hz",
                "±0.5 %",
                rel_err(float(md.freq[i]), ref) <= 0.005,
                f"{n_el} elements; Euler–Bernoulli would give {eb:.0f} Hz ({(eb / ref - 1) * 100:+.0f} %)",
            )
        )
    # order of convergence of mode 3 (consistent mass of the interdependent element: O(h²))
    errs = []
    for ne in (12, 24, 48):
        Kc, Mc = _beam_KM(UIC60, span, ne)
        kp = np.setdiff1d(np.arange(Kc.shape[0]), [0, 2 * ne])
        errs.append(
            rel_err(
                float(modes(Kc[kp][:, kp], Mc[kp][:, kp], n_modes=3).freq[2]), _ss_timoshenko(UIC60, span, 3)
            )
        )
    order = math.log2(math.sqrt(errs[0] * errs[1]) / math.sqrt(errs[1] * errs[2]))
    out.append(
        Check(
            AREA,
            "Simply supported Timoshenko beam, mode 3: observed order of convergence",
            "FE theory (consistent mass, interdependent interpolation): 2",
            2.0,
            order,
            "-",
            "1.8 to 2.2, error → 0",
            1.8 <= order <= 2.2 and errs[2] < errs[1] < errs[0],
            "errors at 12/24/48 elements: "
            + ", ".join(f"{e * 100:.3f} %" for e in errs)
            + " (≈ 4 elements per half-wave gives 1 %: rail modes near pinned-pinned at 2 "
            "elements per span are a few % high)",
        )
    )
    # free-free Euler–Bernoulli beam, 10 m: 2 rigid-body modes, then (βL)² √(EI/ρA) / (2π L²)
    length, n_el = 10.0, 40
    K, M = _beam_KM(EULER60, length, n_el, rotary=False)  # the closed form has no rotary inertia
    md = modes(K, M, n_modes=4)
    c = math.sqrt(EULER60.E * EULER60.I / EULER60.mass) / (2 * math.pi * length**2)
    rigid = float(np.max(md.freq[:2]))
    bl_first = 4.730040745
    for i, bl in enumerate((4.730040745, 7.853204624)):
        ref = bl**2 * c
        val = float(md.freq[2 + i])
        out.append(
            Check(
                AREA,
                f"Free-free Euler–Bernoulli beam (60E1, κ→∞, {length:.0f} m), flexible mode {i + 1}",
                f"closed form, βL = {bl:.4f}",
                ref,
                val,
                "Hz",
                "±0.1 %; two rigid-body modes below 1e-3 f₁",
                rel_err(val, ref) <= 0.001 and rigid < 1e-3 * bl_first**2 * c,
                f"{n_el} elements, no rotary inertia; rigid-body modes at {rigid:.2e} Hz",
            )
        )
    return out


@lru_cache(maxsize=1)
def _plain_modes() -> tuple[TrackModel, FloatArray, FloatArray]:
    from crossover_twin.core.solver.modal import modal_analysis
    from crossover_twin.io.site import load_site

    m = build_track(load_site("plain"))
    md = modal_analysis(m, n_modes=12)
    return m, md.freq, md.shapes


@case(AREA, "Modal solver on the plain site: mass-normalised modes, agreement with the receptance")
def modal_plain() -> list[Check]:
    m, freq, shapes = _plain_modes()
    active = solve_gravity(m).active
    Kt = m.K_with_supports(active)
    G = shapes.T @ (m.M @ shapes)
    orth = float(np.max(np.abs(G - np.eye(G.shape[0]))))
    Kd = shapes.T @ (Kt @ shapes)
    w2 = (2 * np.pi * freq) ** 2
    kdiag = float(np.max(np.abs(Kd - np.diag(w2))) / w2.max())
    out = [
        Check(
            AREA,
            "Plain site modes are M-orthonormal (ΦᵀMΦ = I)",
            "generalised eigenproblem theory",
            0.0,
            orth,
            "-",
            "largest entry of ΦᵀMΦ − I below 1e-8",
            orth < 1e-8,
            f"12 lowest modes, {m.n_dof} DOF",
        ),
        Check(
            AREA,
            "Plain site modes diagonalise K (ΦᵀKΦ = diag ω²)",
            "generalised eigenproblem theory",
            0.0,
            kdiag,
            "-",
            "< 1e-8 of ω²_max",
            kdiag < 1e-8,
        ),
    ]
    # the lowest mode is the lower edge of the full-track (bounce) band; the point receptance
    # of the lightly damped track peaks there (modes accumulate at a band edge)
    lay = m.layout
    x = lay.bearer("down", 54).x
    f1 = float(freq[0])
    grid = np.linspace(0.85 * f1, 1.15 * f1, 241)
    light = replace(m, C=m.C * 0.02, supports=replace(m.supports, c=m.supports.c * 0.02))
    r_light = receptance(light, "down_cess", x, freq=grid)
    p_light = r_light.peak_in(grid[1], grid[-2])
    r_full = receptance(m, "down_cess", x, freq=grid)
    p_full = r_full.peak_in(grid[1], grid[-2])
    out.append(
        Check(
            AREA,
            "Lowest plain-site mode = point-receptance peak (damping × 0.02)",
            "modal analysis (undamped, same model)",
            f1,
            p_light,
            "Hz",
            "±0.5 %",
            rel_err(p_light, f1) <= 0.005,
            f"above sleeper 54, down_cess; band of 12 modes {freq[0]:.2f}–{freq[-1]:.2f} Hz",
        )
    )
    out.append(
        Check(
            AREA,
            "Lowest plain-site mode vs the damped receptance peak (site damping)",
            "modal analysis (undamped, same model)",
            f1,
            p_full,
            "Hz",
            "within 5 %, at or below the undamped band edge",
            rel_err(p_full, f1) <= 0.05 and p_full <= f1 * 1.001,
            "loss factors 0.6 (pads) and 1.0 (trackbed) move the peak down",
        )
    )
    return out


@case(AREA, "Low-frequency receptance equals the static compliance (plain site)")
def receptance_static_limit() -> list[Check]:
    from crossover_twin.io.site import load_site

    m = build_track(load_site("plain"))
    lay = m.layout
    x = lay.bearer("down", 54).x
    P = 1e3  # small: no lift-off, so the static problem is the linearised one
    res = StaticSolver(m).solve(m.f_gravity + point_load_vector(m, [("down_cess", x, P)]))
    g = solve_gravity(m)
    seat = m.seat_info.index("down", 54, "cess")
    static = float((m.rail_seat[seat] @ (res.u - g.u))[0]) / P
    r = receptance(m, "down_cess", x, freq=np.array([0.05, 0.1]))
    h0 = float(np.abs(r.H[0, 0]))
    return Check(
        AREA,
        "Point receptance at 0.05 Hz = static compliance (1 kN, tensionless solver)",
        "static solver, same model",
        static * 1e9,
        h0 * 1e9,
        "mm/MN",
        "±0.1 %",
        rel_err(h0, static) <= 1e-3 and bool(np.all(res.active == g.active)),
        "rail above sleeper 54, cess; no support changed contact",
    )
