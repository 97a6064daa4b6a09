"""Verification of the vehicle model, the contact and the coupled passage solver.

Every reference is computed inside its case: closed forms (Hertz, Jenkins P2), an independent
modal-series solution integrated by scipy (moving sprung mass on a simply supported beam,
Biggs / Yang & Wu), the static solution of the same track (moving load at low speed), the
thesis' published numbers (§3.2.1 axle load, chapter 6 directions). Heavy cases are
``slow=True``; each has a cheap variant (keyword arguments) that the tests call.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.integrate import solve_ivp
from scipy.signal import butter, sosfiltfilt

from crossover_twin.analysis.validation import Check, case, rel_err
from crossover_twin.core.contact import HertzContact, hertz_constant, hertz_constant_empirical
from crossover_twin.core.degradation import ConnectionState, DegradationState, UspState, Void
from crossover_twin.core.excitation import dipped_joint, grid, make_excitation
from crossover_twin.core.laws import hertz_array
from crossover_twin.core.layout import Bearer, SiteLayout
from crossover_twin.core.solver.passage import (
    PassageOptions,
    PassageResult,
    passage_track,
    simulate_passage,
    site_excitation_for,
)
from crossover_twin.core.track.assembly import build_track
from crossover_twin.core.track.beam import element_matrices
from crossover_twin.core.track.model import (
    Connections,
    RailMesh,
    SeatInfo,
    SupportBasis,
    Supports,
    TrackModel,
)
from crossover_twin.core.vehicle import GRAVITY, VehicleParams, build_train
from crossover_twin.core.vehicle.model import TrainModel
from crossover_twin.io.site import load_site
from crossover_twin.io.vehicles import get_consist

AREA = "passage"
EPS = PassageOptions().elements_per_span
"""Rail elements per span of the passage cases (the passage default)."""
IDLE = PassageOptions().idle_elements_per_span
"""Rail elements per span on the rails no Down wheel runs on (the passage default)."""
SUPPORT = PassageOptions().bearer_support
"""Trackbed and mass on the long-bearer chains (the passage default)."""


# ---- shared helpers ----------------------------------------------------------------------
@lru_cache(maxsize=4)
def _layout(name: str) -> SiteLayout:
    return load_site(name)


@lru_cache(maxsize=8)
def _track(name: str, eps: int, idle: int | None = None, seg: float | None = None,
           support: str = SUPPORT) -> TrackModel:
    """The passage mesh: ``eps`` on the Down running rails; on the other rails ``idle``
    (default: the passage default ``IDLE`` with the default ``eps``, else ``eps`` too, so a
    refined or coarsened study changes every rail); long-bearer chains with segments of at
    most ``seg`` m (default: the layout's) carrying trackbed and mass as ``support`` says."""
    if idle is None:
        idle = IDLE if eps == EPS else eps
    return build_track(_layout(name), elements_per_span=eps, idle_elements_per_span=idle,
                       bearer_max_segment=seg, bearer_support=support)


def _train(consist: str) -> TrainModel:
    return build_train(get_consist(consist))


# ---- vehicle and contact --------------------------------------------------------------------
@case(AREA, "Manchester vehicle: masses reproduce the thesis axle load; Hertz constant")
def vehicle_and_contact() -> list[Check]:
    v = VehicleParams()
    sprung_per_axle = (v.body_mass_kg + 2 * v.bogie_mass_kg) / 4 * GRAVITY
    tr = build_train(get_consist("manchester"))
    from crossover_twin.core.vehicle import static_on_rigid_rails

    ch = HertzContact(v.wheel_radius_m).c_h()
    u = static_on_rigid_rails(tr, ch)
    P = hertz_array(np.ascontiguousarray(tr.wheel_g @ u), np.full(tr.n_wheels, ch))[0]
    total = (v.total_mass_kg()) * GRAVITY
    # circular limit: crossed cylinders of equal radius R = a sphere of radius R on a plane,
    # closed form 4/3 E* sqrt(R)
    Estar = 210e9 / (2 * (1 - 0.3**2))
    sphere = 4.0 / 3.0 * Estar * np.sqrt(0.3)
    return [
        Check(
            AREA,
            "Sprung weight per axle (thesis §3.2.1: 91.307 kN)",
            "thesis §3.2.1",
            91.307,
            round(sprung_per_axle / 1e3, 3),
            "kN",
            "±0.1 %",
            rel_err(sprung_per_axle / 1e3, 91.307) < 1e-3,
        ),
        Check(
            AREA,
            "Static wheel loads on rigid rails sum to the vehicle weight",
            "equilibrium",
            round(total / 1e3, 3),
            round(float(P.sum()) / 1e3, 3),
            "kN",
            "±1e-6",
            rel_err(float(P.sum()), total) < 1e-6,
            note=f"each wheel {P.min() / 1e3:.3f}–{P.max() / 1e3:.3f} kN",
        ),
        Check(
            AREA,
            "Hertz C_H, circular limit (R = 0.3 m crossed cylinders)",
            "4/3 E* √R, R = 0.3 m",
            f"{sphere:.4e}",
            f"{hertz_constant(0.3, 0.3):.4e}",
            "N/m^1.5",
            "±1e-6",
            rel_err(hertz_constant(0.3, 0.3), sphere) < 1e-6,
        ),
        Check(
            AREA,
            "Hertz C_H, 0.46 m wheel on 0.3 m crown vs empirical Jenkins formula",
            "δ = 3.86e-8 R^-0.115 P^(2/3)",
            f"{hertz_constant_empirical(0.46):.3e}",
            f"{ch:.3e}",
            "N/m^1.5",
            "±25 % and order 1e11",
            0.75 < ch / hertz_constant_empirical(0.46) < 1.25 and 5e10 < ch < 2e11,
        ),
    ]


# ---- moving constant load at low speed -------------------------------------------------------
def _static_under_load(track: TrackModel, x: float, P: float) -> tuple[float, np.ndarray]:
    """Static rail deflection under a load P on each running rail at x (gravity included,
    supports solved exactly) and the displacement vector."""
    sup = track.supports
    f = track.f_gravity.copy()
    gff = 0.0
    for name in track.running_rails:
        dofs, N = track.rails[name].interp(x)
        f[dofs] += N * P
        gff = track.rails[name].local_compliance(x)
    act = np.ones(sup.n, dtype=bool)
    nl = sup.nonlinear
    for _ in range(50):
        kk = np.where(act, sup.k, 0.0)
        Kt = (track.K + sup.B.T @ sp.diags(kk) @ sup.B).tocsc()
        u = spla.splu(Kt).solve(f + sup.B.T @ (kk * np.where(nl, sup.gap, 0.0)))
        new = sup.in_contact(sup.B @ u)
        if np.array_equal(new, act):
            break
        act = new
    dofs, N = track.rails[track.running_rails[0]].interp(x)
    return float(N @ u[dofs] + gff * P), u


@case(AREA, "Moving constant load at low speed → static solution", slow=True)
def moving_load_static(x_end: float = 45.0, speed: float = 5.0, dt: float = 5e-4) -> list[Check]:
    track = _track("plain", EPS)
    train = _train("wheelset")
    res = simulate_passage(
        track, train, speed, options=PassageOptions(dt_s=dt, x_end_m=x_end, record_every=1)
    )
    P0 = float(res.static_wheel_load_N[0])
    out = []
    worst = 0.0
    xs = np.linspace(25.0, min(x_end, 40.0) - 2.0, 7)
    xw = res.x_front - res.wheel_offset_m[0]
    for x in xs:
        i = int(np.argmin(np.abs(xw - x)))
        w_ref, _ = _static_under_load(track, float(xw[i]), P0)
        worst = max(worst, rel_err(float(res.rail_deflection[i, 0]), w_ref))
    out.append(
        Check(
            AREA,
            "Rail deflection under a wheel at 5 m/s vs static (7 positions)",
            "static solution, same track, supports exact",
            "static",
            f"max dev {worst * 100:.3f} %",
            "%",
            "≤ 1 %",
            worst <= 0.01,
        )
    )
    # peak bearer displacement of a mid bearer vs the largest static value over positions
    b = 35
    xb = float(track.layout.bearer("down", b).x)
    row = res.seat_keys.index(("down", b, "cess"))
    refs = []
    for dx in np.linspace(-0.05, 0.05, 5):
        _, u = _static_under_load(track, xb + dx, P0)
        refs.append(float((track.seat[row] @ u)[0]))
    ref = max(refs)
    val = res.seat_peak("down", b, "cess")
    out.append(
        Check(
            AREA,
            f"Peak bearer displacement, bearer {b} cess, at 5 m/s vs static",
            "static solution, same track",
            round(ref * 1e3, 5),
            round(val * 1e3, 5),
            "mm",
            "±1 %",
            rel_err(val, ref) <= 0.01,
        )
    )
    return out


# ---- Biggs-type moving sprung mass on a simply supported beam --------------------------------
BIGGS = {"L": 25.0, "EI": 2.87e9 * 2.9, "m": 2303.0, "mv": 5750.0, "kv": 1.595e6, "v": 27.78, "mu": 50.0}
"""Yang & Wu (2001) / Biggs (1964) bridge: span 25 m, E = 2.87 GPa, I = 2.9 m⁴, 2303 kg/m;
sprung mass 5750 kg on 1595 kN/m at 100 km/h. ``mu``: our small unsprung mass (kg)."""


def _ss_beam(L: float, EI: float, m: float, n_el: int) -> TrackModel:
    """Two identical simply supported Euler-like beams (cess, 6ft) as a TrackModel."""
    Le = L / n_el
    kGA = 1e4 * 12 * EI / Le**2
    Ke, Me, phi = element_matrices(
        np.full(n_el, EI), np.full(n_el, kGA), np.full(n_el, m), np.zeros(n_el), np.full(n_el, Le)
    )
    nn = n_el + 1
    n = 2 * 2 * nn
    rows, cols, kv, mv = [], [], [], []
    rails = {}
    for r, name in enumerate(("down_cess", "down_6ft")):
        base = 2 * nn * r
        wd = base + 2 * np.arange(nn)
        td = wd + 1
        for e in range(n_el):
            d = np.array([wd[e], td[e], wd[e + 1], td[e + 1]])
            rr, cc = np.meshgrid(d, d, indexing="ij")
            rows.append(rr.ravel())
            cols.append(cc.ravel())
            kv.append(Ke[e].ravel())
            mv.append(Me[e].ravel())
        rails[name] = RailMesh(
            name,
            "down",
            "cess" if r == 0 else "6ft",
            np.linspace(0, L, nn),
            np.zeros(nn),
            wd.astype(np.int64),
            td.astype(np.int64),
            np.full(n_el, Le),
            phi,
            np.full(n_el, EI),
            np.full(n_el, kGA),
            np.full(n_el, m),
            np.zeros(n_el),
        )
    R, Cc = np.concatenate(rows), np.concatenate(cols)
    K = sp.csr_matrix((np.concatenate(kv), (R, Cc)), shape=(n, n))
    M = sp.csr_matrix((np.concatenate(mv), (R, Cc)), shape=(n, n))
    ends = [rails[nm].w_dof[i] for nm in ("down_cess", "down_6ft") for i in (0, -1)]
    B = sp.csr_matrix((np.ones(4), (np.arange(4), ends)), shape=(4, n))
    sup = Supports(
        B=B,
        k=np.full(4, 1e13),
        c=np.zeros(4),
        gap=np.zeros(4),
        tensionless=np.zeros(4, bool),
        line=np.array(["down"] * 4),
        bearer=np.array([0, 1, 0, 1]),
        side=np.array(["cess", "cess", "6ft", "6ft"]),
        weight=np.ones(4),
    )
    mid = rails["down_cess"].w_dof[n_el // 2]
    seat = sp.csr_matrix(([1.0], ([0], [mid])), shape=(1, n))
    e0 = sp.csr_matrix((0, n))
    layout = SiteLayout("biggs", (), (Bearer("down", 0, 0.0, -1.0, 1.0), Bearer("down", 1, L, -1.0, 1.0)))
    z = np.zeros(4)
    basis = SupportBasis(
        z,
        np.array(["none"] * 4),
        z,
        np.zeros(4, bool),
        np.zeros(4, np.int64),
        np.zeros(4, np.int64),
        z,
        np.zeros(4, bool),
    )
    return TrackModel(
        n_dof=n,
        M=M,
        K=K,
        C=sp.csr_matrix((n, n)),
        supports=sup,
        connections=Connections(np.zeros(0, np.int64), e0, e0, np.zeros(0), np.zeros(0), np.zeros(0)),
        rails=rails,
        f_gravity=np.zeros(n),
        seat=seat,
        rail_seat=seat,
        seat_info=SeatInfo(
            np.array(["down"]),
            np.array([0]),
            np.array(["cess"]),
            np.array(["down_cess"]),
            np.array([L / 2]),
            np.zeros(1),
        ),
        layout=layout,
        dof_label=np.array([f"d{i}" for i in range(n)]),
        K_no_conn=K,
        basis=basis,
    )


def _sprung_mass_train(mv: float, kv: float, mu: float) -> TrainModel:
    from crossover_twin.core.vehicle import Consist

    M = np.diag([mv, mu])
    K = kv * np.array([[1.0, -1.0], [-1.0, 1.0]])
    return TrainModel(
        consist=Consist("sprung_mass", (VehicleParams(name="sprung_mass", kind="wheelset"),)),
        M=M,
        K=K,
        C=np.zeros((2, 2)),
        f_gravity=np.array([mv, mu]) * GRAVITY,
        wheel_g=np.array([[0.0, 1.0]]),
        wheel_offset_m=np.array([0.0]),
        wheel_side=np.array([0], np.int64),
        wheel_vehicle=np.array([0], np.int64),
        wheel_axle=np.array([1], np.int64),
        wheel_radius_m=np.array([0.46]),
        dof_labels=("sprung.w", "unsprung.w"),
    )


def biggs_reference(t: np.ndarray, n_modes: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """Modal-series solution (massless contact point): midspan deflection and contact force at
    times ``t`` after the mass enters the span (scipy DOP853, rtol 1e-10)."""
    L, EI, m, mv, kv, v, mu = (BIGGS[k] for k in ("L", "EI", "m", "mv", "kv", "v", "mu"))
    nn = np.arange(1, n_modes + 1)
    w = (nn * np.pi / L) ** 2 * np.sqrt(EI / m)

    def rhs(tt: float, y: np.ndarray) -> np.ndarray:
        q, qd, z, zd = y[:n_modes], y[n_modes : 2 * n_modes], y[-2], y[-1]
        x = v * tt
        on = 0.0 <= x <= L
        ph = np.sin(nn * np.pi * x / L) if on else np.zeros(n_modes)
        wb = float(ph @ q)
        F = (mv + mu) * GRAVITY + kv * (z - wb) if on else 0.0
        qdd = -(w**2) * q + 2.0 / (m * L) * ph * F
        zdd = -kv * (z - wb) / mv
        return np.concatenate([qd, qdd, [zd, zdd]])

    sol = solve_ivp(
        rhs,
        (0.0, float(t[-1])),
        np.zeros(2 * n_modes + 2),
        method="DOP853",
        t_eval=t,
        rtol=1e-10,
        atol=1e-13,
        max_step=1e-3,
    )
    q = sol.y[:n_modes]
    mid = np.sin(nn * np.pi / 2) @ q
    x = v * t
    wb = np.array([np.sin(nn * np.pi * xi / L) @ q[:, i] for i, xi in enumerate(x)])
    F = (mv + mu) * GRAVITY + kv * (sol.y[-2] - wb)
    return mid, F


@case(AREA, "Moving sprung mass on a simply supported beam (Biggs / Yang & Wu) vs modal series")
def biggs(n_el: int = 40, dt: float = 2e-4) -> list[Check]:
    L, v = BIGGS["L"], BIGGS["v"]
    track = _ss_beam(L, BIGGS["EI"], BIGGS["m"], n_el)
    train = _sprung_mass_train(BIGGS["mv"], BIGGS["kv"], BIGGS["mu"])
    opt = PassageOptions(
        dt_s=dt, window=False, hold_rail_ends=False, record_every=1, x_end_m=L + 0.3, alpha=0.0
    )
    res = simulate_passage(track, train, v, options=opt)
    t_in = (0.0 - res.x_front[0]) / v
    on = (res.x_front >= 0.0) & (res.x_front <= L)
    t = res.t_wheel[on] - t_in
    mid_ref, F_ref = biggs_reference(t)
    mid = res.seat_displacement[: res.t_wheel.size][on, 0].astype(float)
    Pk_ref, Pk = float(mid_ref.max()), float(mid.max())
    rms = float(np.sqrt(np.mean((mid - mid_ref) ** 2)) / Pk_ref)
    F = res.contact_force[on, 0].astype(float)
    # contact force: compare after the entry transient of the small unsprung mass (t > 0.1 s)
    late = t > 0.1
    Fp_ref, Fp = float(F_ref[late].max()), float(F[late].max())
    return [
        Check(
            AREA,
            "Biggs: peak midspan deflection",
            "modal series (12 modes), scipy DOP853",
            round(Pk_ref * 1e3, 4),
            round(Pk * 1e3, 4),
            "mm",
            "±2 %",
            rel_err(Pk, Pk_ref) <= 0.02,
        ),
        Check(
            AREA,
            "Biggs: midspan deflection history, RMS difference / peak",
            "modal series",
            0.0,
            round(rms * 100, 3),
            "%",
            "≤ 3 %",
            rms <= 0.03,
        ),
        Check(
            AREA,
            "Biggs: peak contact force on the span (t > 0.1 s)",
            "modal series",
            round(Fp_ref / 1e3, 3),
            round(Fp / 1e3, 3),
            "kN",
            "±2 %",
            rel_err(Fp, Fp_ref) <= 0.02,
        ),
    ]


# ---- Jenkins P1/P2 -------------------------------------------------------------------------
def _track_equivalent(track: TrackModel, x: float, P0: float) -> tuple[float, float, float]:
    """(Kt [N/m], Mt [kg], Ct [N·s/m]) of one rail at x: Kt from the static deflection under
    P0 per rail, Mt and Ct from a least-squares fit of 1/H = Kt − ω²Mt + iωCt to the
    symmetric point receptance over 20–150 Hz (supports linear, as loaded)."""
    w0, _ = _static_under_load(track, x, P0)
    w_g, _ = _static_under_load(track, x, 0.0)
    Kt = P0 / (w0 - w_g)
    sup = track.supports
    Kf = (track.K + sup.stiffness_matrix()).tocsc()
    Cf = (track.C + sup.damping_matrix()).tocsc()
    f = np.zeros(track.n_dof)
    for name in track.running_rails:
        dofs, N = track.rails[name].interp(x)
        f[dofs] += N
    dofs, N = track.rails[track.running_rails[0]].interp(x)
    om = 2 * np.pi * np.linspace(20.0, 150.0, 14)
    inv = []
    for w in om:
        u = spla.spsolve((Kf - w * w * track.M + 1j * w * Cf).tocsc(), f.astype(complex))
        inv.append(1.0 / (N @ u[dofs]))
    inv_a = np.asarray(inv)
    A = np.vstack([np.ones_like(om), -(om**2)]).T
    (k_fit, Mt), *_ = np.linalg.lstsq(A, inv_a.real, rcond=None)
    Ct = float(np.mean(inv_a.imag / om))
    return float(Kt), float(Mt), Ct


def jenkins_p2(P0: float, two_alpha: float, V: float, Mu: float, Kt: float, Mt: float, Ct: float) -> float:
    """Jenkins et al. (1974): P2 = P0 + 2αV √(Mu/(Mu+Mt)) [1 − Ct π / (4 √(Kt (Mu+Mt)))] √(Kt Mu)."""
    return float(
        P0
        + two_alpha
        * V
        * np.sqrt(Mu / (Mu + Mt))
        * (1.0 - Ct * np.pi / (4.0 * np.sqrt(Kt * (Mu + Mt))))
        * np.sqrt(Kt * Mu)
    )


def _dipped_run(
    speed: float, two_alpha: float, x_joint: float = 30.0, half_length: float = 2.0
) -> tuple[float, float, float]:
    """Single wheelset over a dipped joint on plain track: (P1, P2, static) [N]."""
    track = _track("plain", EPS)
    train = _train("wheelset")
    x = grid(-2.0, 75.0, 0.002)
    eta = dipped_joint(x, x_joint, 0.5 * two_alpha, half_length)
    ex = make_excitation(x, eta, eta)
    res = simulate_passage(
        track, train, speed, excitation=ex, options=PassageOptions(x_end_m=x_joint + half_length + 1.0)
    )
    P = res.contact_force[:, 0].astype(float)
    t = res.t_wheel
    tj = float(np.interp(x_joint, res.x_front - res.wheel_offset_m[0], t))
    fs = 1.0 / res.dt_s
    sos = butter(4, 150.0, fs=fs, output="sos")
    Pf = sosfiltfilt(sos, P)
    w1 = (t >= tj) & (t <= tj + 0.0015)
    w2 = (t >= tj) & (t <= tj + 0.025)
    return float(P[w1].max()), float(Pf[w2].max()), float(res.static_wheel_load_N[0])


@case(AREA, "Single wheelset over a dipped joint: Jenkins P1/P2", slow=True)
def jenkins(
    speeds: tuple[float, ...] = (30.0, 40.0, 50.0), angles: tuple[float, ...] = (0.005, 0.01)
) -> list[Check]:
    track = _track("plain", EPS)
    wheelset = get_consist("wheelset").vehicles[0]
    Mu = 0.5 * wheelset.wheelset_mass_kg
    runs: dict[tuple[float, float], tuple[float, float, float]] = {}
    for V in speeds:
        runs[(V, 0.01)] = _dipped_run(V, 0.01)
    for a in angles:
        if (50.0, a) not in runs:
            runs[(50.0, a)] = _dipped_run(50.0, a)
    P0 = runs[(50.0, 0.01)][2]
    Kt, Mt, Ct = _track_equivalent(track, 30.0, P0)
    ref = jenkins_p2(P0, 0.01, 50.0, Mu, Kt, Mt, Ct)
    p2 = runs[(50.0, 0.01)][1]
    p2_speed = [runs[(V, 0.01)][1] for V in speeds]
    p2_angle = [runs[(50.0, a)][1] for a in sorted(angles)]
    details = {f"P2 {V:g} m/s 2a=0.01 [kN]": round(runs[(V, 0.01)][1] / 1e3, 2) for V in speeds}
    details.update({f"P1 {V:g} m/s 2a=0.01 [kN]": round(runs[(V, 0.01)][0] / 1e3, 2) for V in speeds})
    details.update({f"P2 50 m/s 2a={a:g} [kN]": round(runs[(50.0, a)][1] / 1e3, 2) for a in angles})
    details.update(
        {"Kt [MN/m]": round(Kt / 1e6, 2), "Mt [kg]": round(Mt, 1), "Ct [kN s/m]": round(Ct / 1e3, 2)}
    )
    return [
        Check(
            AREA,
            "Jenkins P2 at 2α = 0.01 rad, 50 m/s",
            "Jenkins et al. 1974, our Kt/Mt/Ct",
            round(ref / 1e3, 2),
            round(p2 / 1e3, 2),
            "kN",
            "±25 %",
            rel_err(p2, ref) <= 0.25,
            note=f"P1 = {runs[(50.0, 0.01)][0] / 1e3:.1f} kN; static {P0 / 1e3:.2f} kN",
            details=details,
        ),
        Check(
            AREA,
            "P2 grows with speed (2α = 0.01)",
            "Jenkins trend",
            "increasing",
            " < ".join(f"{p / 1e3:.1f}" for p in p2_speed),
            "kN",
            "direction: up",
            bool(np.all(np.diff(p2_speed) > 0)),
        ),
        Check(
            AREA,
            "P2 grows with dip angle (50 m/s)",
            "Jenkins trend",
            "increasing",
            " < ".join(f"{p / 1e3:.1f}" for p in p2_angle),
            "kN",
            "direction: up",
            bool(np.all(np.diff(p2_angle) > 0)),
        ),
    ]


# ---- smooth track: no element-passing sawtooth --------------------------------------------------
def _ripple(eps: int, consist: str, x_end: float) -> tuple[float, float, dict[float, float]]:
    track = _track("plain", eps)
    train = _train(consist)
    res = simulate_passage(track, train, 50.0, options=PassageOptions(x_end_m=x_end))
    xw = res.x_front - res.wheel_offset_m[0]
    m = (xw > 15.0) & (xw < x_end - 8.0)
    P = res.contact_force[m, 0].astype(float)
    amp = 0.5 * float(P.max() - P.min())
    spec = np.abs(np.fft.rfft((P - P.mean()) * np.hanning(P.size)))
    f = np.fft.rfftfreq(P.size, res.dt_s)
    comp = {}
    for fr in (50.0 / 0.65, 2 * 50.0 / 0.65):
        comp[fr] = float(spec[np.argmin(np.abs(f - fr))])
    return amp, float(P.mean()), comp


@case(AREA, "Smooth plain track: contact-force ripple, no element-passing sawtooth", slow=True)
def smooth_ripple(consist: str = "manchester", x_end: float = 60.0) -> list[Check]:
    fs = 50.0 / 0.65
    runs = {eps: _ripple(eps, consist, x_end) for eps in (1, 2, 4)}
    a1, m1, _ = runs[1]
    a2, _, c2 = runs[2]
    a4, _, c4 = runs[4]
    # an element-passing artefact of the 2-element mesh would sit at 2·fs and vanish at 4 el/span
    r154 = c2[2 * fs] / max(c4[2 * fs], 1e-12)
    return [
        Check(
            AREA,
            "Contact-force ripple on smooth plain track at 50 m/s (stated)",
            "peers on this case: ROSE ±8 kN sawtooth, railFE ±1.5 kN",
            "< ±8 kN",
            f"±{a1 / 1e3:.2f} kN (±{100 * a1 / m1:.2f} % of {m1 / 1e3:.1f} kN)",
            "kN",
            "below the ROSE sawtooth",
            a1 < 8e3,
            note=f"1/2/4 el/span: ±{a1 / 1e3:.2f} / ±{a2 / 1e3:.2f} / ±{a4 / 1e3:.2f} kN; "
            f"sleeper passing {fs:.0f} Hz",
        ),
        Check(
            AREA,
            "Ripple of the default mesh (2 el/span) vs 4 el/span",
            "mesh-independent physics",
            f"±{a4 / 1e3:.2f} kN (4 el/span)",
            f"±{a2 / 1e3:.2f} kN",
            "kN",
            "within 15 %",
            abs(a2 - a4) <= 0.15 * a4,
            note=f"1 el/span: ±{a1 / 1e3:.2f} kN ({100 * (a1 / a4 - 1):+.0f} %): why 2 is the default",
        ),
        Check(
            AREA,
            f"No element-passing component: {2 * fs:.0f} Hz content, 2 vs 4 el/span",
            "an artefact would vanish when the mesh is refined",
            1.0,
            round(r154, 3),
            "ratio",
            "0.8–1.25 (same physics)",
            0.8 <= r154 <= 1.25,
        ),
    ]


# ---- thesis chapter 6 directions -------------------------------------------------------------
def _site_run(consist: str, state: DegradationState | None, dt: float, x_end: float | None,
              use_sandc: bool = True) -> PassageResult:
    track = _track("default", EPS)
    if state is not None:
        track = track.with_degradation(state)
    ex = site_excitation_for(track, use_sandc=use_sandc)
    return simulate_passage(
        track, _train(consist), 50.0, excitation=ex, options=PassageOptions(dt_s=dt, x_end_m=x_end)
    )


def _mean_peak(res: PassageResult, fn: Any, bearers: range, side: str) -> float:
    vals = []
    for b in bearers:
        try:
            vals.append(fn("down", b, side))
        except ValueError:
            pass
    return float(np.mean(vals))


@case(AREA, "Thesis chapter 6 directions (Mark IV-like coach, 50 m/s, default site)", slow=True)
def thesis_ch6(consist: str = "mark4", dt: float = 1e-4, x_end: float | None = None) -> list[Check]:
    lay = _layout("default")
    joints = lay.joints()
    base = _site_run(consist, None, dt, x_end)
    P0 = float(np.mean(base.static_wheel_load_N))
    nose_b = 47
    out: list[Check] = []
    # (a) plain-line ballast force per side
    plain = range(1, 9)
    bal_plain = 0.5 * (
        _mean_peak(base, base.ballast_peak, plain, "cess") + _mean_peak(base, base.ballast_peak, plain, "6ft")
    )
    out.append(
        Check(
            AREA,
            "Ballast force per side on plain line / static wheel load",
            "thesis §6.1: ≈ 43 %",
            43.0,
            round(100 * bal_plain / P0, 1),
            "%",
            "35–50 %",
            35.0 <= 100 * bal_plain / P0 <= 50.0,
            note=f"bearers 1–8, mean peak {bal_plain / 1e3:.2f} kN, wheel {P0 / 1e3:.2f} kN",
        )
    )
    # (b) amplification at switch transfer and nose
    toe, nose = lay.feature("switch_toe"), lay.feature("nose")
    xb = {b.number: b.x for b in lay.bearers_of("down")}
    sw_b = [n for n, x in xb.items() if toe + 1.0 <= x <= toe + 6.0]
    no_b = [n for n, x in xb.items() if nose - 0.5 <= x <= nose + 2.5]
    bal_sw = max(base.ballast_peak("down", b, "6ft") for b in sw_b)
    bal_no = max(base.ballast_peak("down", b, "6ft") for b in no_b)
    out.append(
        Check(
            AREA,
            "Ballast force amplification at the switch transfer (6ft) vs plain",
            "thesis §6.1: +76 %",
            76.0,
            round(100 * (bal_sw / bal_plain - 1), 1),
            "%",
            "direction: up (> +10 %)",
            bal_sw / bal_plain > 1.10,
        )
    )
    out.append(
        Check(
            AREA,
            "Ballast force amplification under the crossing nose (6ft) vs plain",
            "thesis §6.1: +57 %",
            57.0,
            round(100 * (bal_no / bal_plain - 1), 1),
            "%",
            "direction: up (> +10 %)",
            bal_no / bal_plain > 1.10,
        )
    )
    w6 = [i for i, lab in enumerate(base.wheel_labels) if lab.endswith("6ft")]
    p_sw = base.contact_peak_between(toe, toe + 6.0, w6)
    p_no = base.contact_peak_between(nose - 1.0, nose + 2.0, w6)
    out.append(
        Check(
            AREA,
            "Contact force at the nose / static (6ft wheels)",
            "the speed requirement: 2–3× at 50 m/s",
            "2–3",
            round(p_no / P0, 2),
            "×",
            "2–3×",
            2.0 <= p_no / P0 <= 3.0,
            note=f"switch transfer {p_sw / P0:.2f}×",
        )
    )
    # (c) connection force / torque largest near the nose
    cf = {b: base.connection_peaks(b)[0] for b in joints}
    ct = {b: base.connection_peaks(b)[1] for b in joints}
    bmax_f, bmax_t = max(cf, key=lambda b: cf[b]), max(ct, key=lambda b: ct[b])
    rest_f = float(np.median([v for b, v in cf.items() if abs(b - nose_b) > 3]))
    rest_t = float(np.median([v for b, v in ct.items() if abs(b - nose_b) > 3]))
    out.append(
        Check(
            AREA,
            "Connection force: largest joint and ratio to the median of the others",
            "thesis §6.1: nose, ≈ 4×",
            "bearer 45–49, 4×",
            f"bearer {bmax_f}, {cf[bmax_f] / rest_f:.1f}×",
            "-",
            "largest within bearers 44–50",
            44 <= bmax_f <= 50,
            note=f"peak {cf[bmax_f] / 1e3:.2f} kN; median of joints >3 from the nose {rest_f / 1e3:.2f} kN",
        )
    )
    out.append(
        Check(
            AREA,
            "Connection torque: largest joint and ratio to the median of the others",
            "thesis §6.1: nose, ≈ 8×",
            "bearer 45–49, 8×",
            f"bearer {bmax_t}, {ct[bmax_t] / rest_t:.1f}×",
            "-",
            "largest within bearers 44–50",
            44 <= bmax_t <= 50,
            note=f"peak {ct[bmax_t] / 1e3:.2f} kN·m; median {rest_t / 1e3:.2f} kN·m",
        )
    )
    # (c') why: the same run without the S&C trajectories (switch, wing rail, nose). What the
    # nose impact adds at the nose joint, against the joints away from the nose, whose peaks are
    # quasi-static load shares: their torque is the bearer's bending moment at a collar 0.9–1.8 m
    # from the Down 6ft rail (collars 50–65 follow the diverging centreline), about as large as
    # the impact-driven torque at the nose (collar 1.3 m, 0.55 m from the rail: thesis §6.4.2).
    smooth = _site_run(consist, None, dt, x_end, use_sandc=False)
    cf_s = {b: smooth.connection_peaks(b)[0] for b in joints}
    ct_s = {b: smooth.connection_peaks(b)[1] for b in joints}
    seat6 = {b.number: dict(b.seats).get("down_6ft") for b in lay.bearers_of("down")}
    jy = {b.number: b.joint_y for b in lay.bearers_of("down")}
    lever = {b: (jy[b] - seat6[b]) if (jy.get(b) is not None and seat6.get(b) is not None) else float("nan")
             for b in joints}
    rest_t_s = float(np.median([v for b, v in ct_s.items() if abs(b - nose_b) > 3]))
    far_lever = [lever[b] for b in joints if abs(b - nose_b) > 3]
    out.append(
        Check(
            AREA,
            "Connection force at the nose joint (47): with / without the S&C trajectories",
            "thesis §6.1: the nose impact loads the nose joints",
            "> 1",
            round(cf[nose_b] / cf_s[nose_b], 2),
            "×",
            "direction: up (> 1.5×)",
            cf[nose_b] / cf_s[nose_b] > 1.5,
            note=(f"torque {ct[nose_b] / ct_s[nose_b]:.2f}×; joints > 3 from the nose: median torque "
                  f"{rest_t / rest_t_s:.2f}× with / without (quasi-static, collars {min(far_lever):.2f}–"
                  f"{max(far_lever):.2f} m outside the Down 6ft rail seat; nose joint "
                  f"{lever[nose_b]:.2f} m); "
                  f"largest-force joint {bmax_f}: {cf[bmax_f] / cf_s[bmax_f]:.2f}×"),
        )
    )
    # (c'') thesis §6.1 (Fig. 6.5): "for the bearers connecting both tracks, overall the 6ft side
    # deflects less than the cess side"
    jointed = [b for b in joints if lay.has_bearer("down", b)]
    m_c = _mean_peak(base, base.seat_peak, range(min(jointed), max(jointed) + 1), "cess")
    m_6 = _mean_peak(base, base.seat_peak, range(min(jointed), max(jointed) + 1), "6ft")
    n_less = sum(base.seat_peak("down", b, "6ft") < base.seat_peak("down", b, "cess") for b in jointed)
    out.append(
        Check(
            AREA,
            "Jointed bearers: mean peak displacement, 6ft minus cess",
            "thesis §6.1 (Fig. 6.5): the 6ft side deflects less overall",
            "< 0",
            round((m_6 - m_c) * 1e3, 3),
            "mm",
            "direction: 6ft below cess",
            m_6 < m_c,
            note=f"bearers {min(jointed)}–{max(jointed)}: cess {m_c * 1e3:.3f} mm, 6ft {m_6 * 1e3:.3f} mm; "
                 f"6ft below cess on {n_less} of {len(jointed)}",
        )
    )
    # (d) 3 mm void under the 6ft of 45, 47, 48, 49
    void = DegradationState(voids=tuple(Void("down", b, "6ft", 3e-3) for b in (45, 47, 48, 49)))
    rv = _site_run(consist, void, dt, x_end)
    f0, t0 = base.connection_peaks(nose_b)
    f1, t1 = rv.connection_peaks(nose_b)
    out.append(
        Check(
            AREA,
            "3 mm voids (45, 47–49 6ft): joint 47 force change",
            "thesis §6.3: +11 %",
            11.0,
            round(100 * (f1 / f0 - 1), 1),
            "%",
            "direction: up",
            f1 > f0,
        )
    )
    out.append(
        Check(
            AREA,
            "3 mm voids: joint 47 torque change, larger than the force change",
            "thesis §6.3: +67 %",
            67.0,
            round(100 * (t1 / t0 - 1), 1),
            "%",
            "direction: up, > force change",
            t1 > t0 and (t1 / t0) > (f1 / f0),
            note=("Fig. 5.21 spread in metres (core/degradation.py VoidSpread): full gap over the "
                  "0.6 m thesis body under the 6ft rail, 0.5 mm less over the adjacent bodies, 1 mm less "
                  "over the first 0.6 m of the Up part across the collar (without that, the torque "
                  "change was negative: docs/decisions.md, passage-solver speed)"),
        )
    )
    d0 = base.seat_peak("down", nose_b, "6ft")
    d1 = rv.seat_peak("down", nose_b, "6ft")
    out.append(
        Check(
            AREA,
            "3 mm voids: 6ft displacement at the nose (bearer 47)",
            "thesis §6.3: +0.79 mm",
            0.79,
            round((d1 - d0) * 1e3, 3),
            "mm",
            "direction: up",
            d1 > d0,
        )
    )
    # (e) pinned joints
    pinned = DegradationState(connections=tuple(ConnectionState(b, "pinned") for b in joints))
    rp = _site_run(consist, pinned, dt, x_end)
    dp = rp.seat_peak("down", nose_b, "6ft")
    out.append(
        Check(
            AREA,
            "Pinned joints: 6ft displacement at the nose (bearer 47)",
            "thesis §6.4.1: +27 %",
            27.0,
            round(100 * (dp / d0 - 1), 1),
            "%",
            "tens of % up (10–60 %)",
            0.10 <= dp / d0 - 1 <= 0.60,
        )
    )
    c0 = base.seat_peak("down", nose_b, "cess")
    cp = rp.seat_peak("down", nose_b, "cess")
    out.append(
        Check(
            AREA,
            "Pinned joints: the nose bearer's 6ft side changes more than its cess side",
            "thesis §6.4.1: the major difference is on the 6ft side",
            "|Δ6ft| > |Δcess|",
            f"Δ6ft {100 * (dp / d0 - 1):+.1f} %, Δcess {100 * (cp / c0 - 1):+.1f} %",
            "-",
            "direction",
            abs(dp - d0) > abs(cp - c0),
        )
    )
    # (f) USPs lower the ballast forces
    no_usp = DegradationState(
        usp=tuple(UspState("down", b.number, "none") for b in lay.bearers_of("down") if b.usp != "none")
    )
    ru = _site_run(consist, no_usp, dt, x_end)
    closure = range(17, 38)
    bu = _mean_peak(ru, ru.ballast_peak, closure, "cess")
    bb = _mean_peak(base, base.ballast_peak, closure, "cess")
    sw_u = max(ru.ballast_peak("down", b, "6ft") for b in sw_b)
    no_u = max(ru.ballast_peak("down", b, "6ft") for b in no_b)
    out.append(
        Check(
            AREA,
            "USPs: mean ballast force, closure panel 17–37 (cess)",
            "thesis §6.2: −5 %",
            -5.0,
            round(100 * (bb / bu - 1), 1),
            "%",
            "direction: down",
            bb < bu,
        )
    )
    out.append(
        Check(
            AREA,
            "USPs: ballast force peak at the switch (6ft)",
            "thesis §6.2: −20 %",
            -20.0,
            round(100 * (bal_sw / sw_u - 1), 1),
            "%",
            "direction: down",
            bal_sw < sw_u,
        )
    )
    out.append(
        Check(
            AREA,
            "USPs: ballast force peak at the crossing (6ft)",
            "thesis §6.2: −18 to −22 %",
            -20.0,
            round(100 * (bal_no / no_u - 1), 1),
            "%",
            "direction: down",
            bal_no < no_u,
        )
    )
    return out


# ---- time-step convergence study --------------------------------------------------------------
def _study_peaks(res: PassageResult, nose: float) -> tuple[float, float]:
    """The convergence study's two quantities: the largest Down bearer displacement under the
    seats of bearers 1–117 [m] and the largest contact force near the nose [N]."""
    rows = [i for i, k in enumerate(res.seat_keys) if k[0] == "down" and 1 <= k[1] <= 117]
    return float(res.peak_seat_max[rows].max()), res.contact_peak_between(nose - 1.0, nose + 2.0)


@lru_cache(maxsize=8)
def _convergence_peaks(eps: int, dt: float) -> tuple[float, float]:
    """:func:`_study_peaks` of the default-site passage (manchester, 50 m/s) on ``_track(eps)``
    at step ``dt`` (cached: the finest reference serves ``convergence`` and ``fast_mesh``)."""
    track = _track("default", eps)
    res = simulate_passage(track, _train("manchester"), 50.0, excitation=site_excitation_for(track),
                           options=PassageOptions(dt_s=dt))
    return _study_peaks(res, _layout("default").feature("nose"))


@case(AREA, "Time-step and mesh convergence (default site, manchester, 50 m/s)", slow=True)
def convergence(dts: tuple[float, ...] = (2e-4, 1e-4, 5e-5)) -> list[Check]:
    def one(eps: int, dt: float) -> tuple[float, float]:
        return _convergence_peaks(eps, dt)

    ref_d, ref_p = one(4, 5e-5)
    d1, p1 = one(EPS, 1e-4)
    details: dict[str, float | str] = {}
    for dt in dts:
        if dt != 1e-4:
            d, p = one(EPS, dt)
            details[f"{EPS} el/span dt={dt:g}: disp mm / nose P kN"] = f"{d * 1e3:.4f} / {p / 1e3:.2f}"
    d_1, p_1 = one(1, 1e-4)
    details["1 el/span dt=1e-4"] = f"{d_1 * 1e3:.4f} / {p_1 / 1e3:.2f}"
    details["reference 4 el/span dt=5e-5"] = f"{ref_d * 1e3:.4f} / {ref_p / 1e3:.2f}"
    return [
        Check(
            AREA,
            "Peak bearer displacement at dt = 0.1 ms, default mesh vs finest",
            "4 el/span, dt 0.05 ms",
            round(ref_d * 1e3, 4),
            round(d1 * 1e3, 4),
            "mm",
            "±1 %",
            rel_err(d1, ref_d) <= 0.01,
            details=details,
        ),
        Check(
            AREA,
            "Peak contact force at the nose at dt = 0.1 ms, default mesh vs finest",
            "4 el/span, dt 0.05 ms",
            round(ref_p / 1e3, 2),
            round(p1 / 1e3, 2),
            "kN",
            "±3 %",
            rel_err(p1, ref_p) <= 0.03,
        ),
    ]


@case(AREA, "Idle-rail mesh: 1 el/span on the Up rails (no Down wheel runs on them) vs 2 (default site)")
def idle_rail_mesh(consist: str = "manchester", x_end: float | None = None) -> list[Check]:
    """Default-site passage (S&C, 50 m/s, dt 0.1 ms) on the passage mesh (the Up rails at
    ``IDLE`` el/span; the diverging rails stay at ``EPS``: coarsening them too
    moved the joint-43 torque by 3.9 % of the largest joint on the session-4 site) against the
    same passage with every rail at ``EPS``. Tolerances
    are the issue's convergence criteria (displacement 1 %, contact force 3 %); the connection
    peaks per joint are held to 3 % of the largest joint value (no criterion in the issue)."""
    lay = _layout("default")
    nose = lay.feature("nose")
    tr = _train(consist)
    out = {}
    for idle in (EPS, IDLE):
        track = _track("default", EPS, idle)
        res = simulate_passage(track, tr, 50.0, excitation=site_excitation_for(track),
                               options=PassageOptions(x_end_m=x_end))
        rows = [i for i, k in enumerate(res.seat_keys) if k[0] == "down"]
        out[idle] = (float(res.peak_seat_max[rows].max()), res.contact_peak_between(nose - 1.0, nose + 2.0),
                     res.peak_connection_force.copy(), res.peak_connection_torque.copy(),
                     track.n_dof, res.n_dof_window_max)
    d_ref, p_ref, cf_ref, ct_ref, n_ref, w_ref = out[EPS]
    d, p, cf, ct, n, w = out[IDLE]
    dcf = float(np.max(np.abs(cf - cf_ref)) / np.max(np.abs(cf_ref)))
    dct = float(np.max(np.abs(ct - ct_ref)) / np.max(np.abs(ct_ref)))
    details: dict[str, float | str] = {
        "DOF (track) / window max": f"{n_ref} / {w_ref} -> {n} / {w}",
        "largest joint force change, % of the largest": round(100 * dcf, 3),
        "largest joint torque change, % of the largest": round(100 * dct, 3),
    }
    return [
        Check(AREA, f"Peak Down bearer displacement, idle rails {IDLE} vs {EPS} el/span",
              f"all rails {EPS} el/span", round(d_ref * 1e3, 5), round(d * 1e3, 5), "mm", "±1 %",
              rel_err(d, d_ref) <= 0.01, details=details),
        Check(AREA, f"Peak contact force at the nose, idle rails {IDLE} vs {EPS} el/span",
              f"all rails {EPS} el/span", round(p_ref / 1e3, 3), round(p / 1e3, 3), "kN", "±3 %",
              rel_err(p, p_ref) <= 0.03),
        Check(AREA, "Connection force and torque per joint, idle-rail mesh",
              f"all rails {EPS} el/span", 0.0, round(100 * max(dcf, dct), 3), "% of the largest joint",
              "≤ 3 % (force and torque, every joint)", max(dcf, dct) <= 0.03),
    ]


FAST_JOINT_TOL = 0.07
"""Per-joint connection force / torque of the fast mesh against the accurate mesh, as a
fraction of the largest joint: 7 %, the size of the moving window's own error at its default
5 m margin (case ``window_margin``: 6.72 % torque) — the fast mesh may not be read
more finely than the window allows anyway. Not an issue criterion."""


@case(AREA, "Fast passage preset (1 el/span, chains 0.6 m, sub-windows) vs the finest reference and the "
            "accurate mesh (default site, manchester, 50 m/s)", slow=True)
def fast_mesh(ref: tuple[int, float] = (4, 5e-5), x_end: float | None = None,
              joint_tol: float = FAST_JOINT_TOL, chain_ref: float | None = 0.1,
              chain_tol: float = 0.05) -> list[Check]:
    """``PassageOptions.fast()`` (every rail 1 el/span, long-bearer chains ≤ 0.6 m, Gauss
    support; ``passage_track``; one window range per bogie, case
    ``sub_windows``) at dt 0.1 ms. Checks: the issue's convergence criteria —
    peak Down bearer displacement within 1 % and peak contact force at the nose within 3 % of
    the finest reference (``ref`` = (el/span on every rail, dt): 4 el/span, dt 0.05 ms, as the
    case ``convergence``; computed here) — and the per-joint connection force and torque
    against the accurate (default) mesh, as % of the largest joint, within ``joint_tol``
    (:data:`FAST_JOINT_TOL`). With ``chain_ref`` (m): the chain-spacing story of case
    ``connection_chain_convergence`` at the fast mesh's 0.6 m — the same rail mesh with chains
    of ``chain_ref`` as the reference, every joint within ``chain_tol`` (5 %, that case's
    tolerance) of the largest. The tests call a cheap variant (``ref`` on the accurate mesh,
    ``x_end`` past the nose, no chain reference)."""
    lay = _layout("default")
    nose = lay.feature("nose")
    tr = _train("manchester")
    fopt = PassageOptions.fast(x_end_m=x_end)
    ftrack = passage_track(lay, fopt)
    fres = simulate_passage(ftrack, tr, 50.0, excitation=site_excitation_for(ftrack), options=fopt)
    atrack = _track("default", EPS)
    ares = simulate_passage(atrack, tr, 50.0, excitation=site_excitation_for(atrack),
                            options=PassageOptions(x_end_m=x_end))
    if x_end is None:
        ref_d, ref_p = _convergence_peaks(*ref)
    else:
        rtrack = _track("default", ref[0])
        ref_d, ref_p = _study_peaks(simulate_passage(
            rtrack, tr, 50.0, excitation=site_excitation_for(rtrack),
            options=PassageOptions(dt_s=ref[1], x_end_m=x_end)), nose)
    d, p = _study_peaks(fres, nose)
    d_a, p_a = _study_peaks(ares, nose)
    cf_a, ct_a = ares.peak_connection_force, ares.peak_connection_torque
    dcf = np.abs(fres.peak_connection_force - cf_a) / np.max(cf_a)
    dct = np.abs(fres.peak_connection_torque - ct_a) / np.max(ct_a)
    jf, jt = int(ares.joint_bearers[np.argmax(dcf)]), int(ares.joint_bearers[np.argmax(dct)])
    seat = float(np.max(np.abs(fres.peak_seat_max - ares.peak_seat_max)) / np.max(ares.peak_seat_max))
    ref_lbl = f"{ref[0]} el/span, dt {ref[1] * 1e3:g} ms"
    details: dict[str, float | str] = {
        "window DOF max, fast / accurate": f"{fres.n_dof_window_max} / {ares.n_dof_window_max}",
        "track DOF, fast / accurate": f"{ftrack.n_dof} / {atrack.n_dof}",
        "accurate mesh: disp mm / nose P kN": f"{d_a * 1e3:.4f} / {p_a / 1e3:.2f}",
        "largest joint force change, % of the largest (joint)": f"{100 * dcf.max():.2f} ({jf})",
        "largest joint torque change, % of the largest (joint)": f"{100 * dct.max():.2f} ({jt})",
        "largest change of any seat peak, % of the largest": round(100 * seat, 3),
        "largest joint force / torque kN, kN·m: fast / accurate":
            f"{fres.peak_connection_force.max() / 1e3:.3f} / {cf_a.max() / 1e3:.3f}, "
            f"{fres.peak_connection_torque.max() / 1e3:.3f} / {ct_a.max() / 1e3:.3f}",
    }
    worst = max(float(dcf.max()), float(dct.max()))
    chain: list[Check] = []
    if chain_ref is not None:
        seg = float(ftrack.params["bearer_max_segment"])
        ctrack = passage_track(lay, fopt, bearer_max_segment=chain_ref)
        cres = simulate_passage(ctrack, tr, 50.0, excitation=site_excitation_for(ctrack), options=fopt)
        cf_c, ct_c = cres.peak_connection_force, cres.peak_connection_torque
        ccf = np.abs(fres.peak_connection_force - cf_c) / np.max(cf_c)
        cct = np.abs(fres.peak_connection_torque - ct_c) / np.max(ct_c)
        cw = max(float(ccf.max()), float(cct.max()))
        chain.append(Check(
            AREA, f"Connection force and torque per joint, fast mesh chain {seg:g} m vs {chain_ref:g} m",
            f"fast mesh rails, chains {chain_ref:g} m", 0.0, round(100 * cw, 2), "% of the largest joint",
            f"≤ {100 * chain_tol:g} % (force and torque, every joint; as connection_chain_convergence)",
            cw <= chain_tol,
            note=f"force {100 * ccf.max():.2f} % (joint {int(cres.joint_bearers[np.argmax(ccf)])}), torque "
                 f"{100 * cct.max():.2f} % (joint {int(cres.joint_bearers[np.argmax(cct)])}) of the largest "
                 f"joint; window DOF max {cres.n_dof_window_max}"))
    return [
        Check(AREA, "Peak bearer displacement at dt = 0.1 ms, fast mesh vs finest", ref_lbl,
              round(ref_d * 1e3, 4), round(d * 1e3, 4), "mm", "±1 %", rel_err(d, ref_d) <= 0.01,
              details=details),
        Check(AREA, "Peak contact force at the nose at dt = 0.1 ms, fast mesh vs finest", ref_lbl,
              round(ref_p / 1e3, 2), round(p / 1e3, 2), "kN", "±3 %", rel_err(p, ref_p) <= 0.03),
        Check(AREA, "Connection force and torque per joint, fast mesh vs accurate mesh",
              f"accurate mesh ({EPS} el/span, chains {lay.params.bearer_max_segment:g} m)", 0.0,
              round(100 * worst, 2), "% of the largest joint",
              f"≤ {100 * joint_tol:g} % (force and torque, every joint; the 5 m window alone: 6.7 %)",
              worst <= joint_tol,
              note=f"force {100 * dcf.max():.2f} % (joint {jf}), torque {100 * dct.max():.2f} % "
                   f"(joint {jt}) of the largest joint"),
    ] + chain


@case(AREA, "Moving window: margin 5 m and 7 m vs the whole site (default site, manchester, 50 m/s)",
      slow=True)
def window_margin(margins: tuple[float, ...] = (5.0, 7.0), x_end: float | None = None) -> list[Check]:
    """The moving window (track beyond ``margin_m`` of the outermost wheels held at its static
    state) against the same passage integrated over the whole site (``window=False``, the
    reference, computed here). Checks: the issue's convergence criteria on the largest Down
    bearer displacement (1 %) and the nose contact force (3 %) at every margin; the per-joint
    connection peaks are reported (% of the largest joint, no criterion in the issue) — the
    window edge is their largest numerical error at the default 5 m."""
    lay = _layout("default")
    nose = lay.feature("nose")
    tr = _train("manchester")
    track = _track("default", EPS)
    ex = site_excitation_for(track)

    def run(**kw: Any) -> PassageResult:
        return simulate_passage(track, tr, 50.0, excitation=ex, options=PassageOptions(x_end_m=x_end, **kw))

    ref = run(window=False)
    rows = [i for i, k in enumerate(ref.seat_keys) if k[0] == "down"]
    d_ref = float(ref.peak_seat_max[rows].max())
    p_ref = ref.contact_peak_between(nose - 1.0, nose + 2.0)
    out: list[Check] = []
    for m in margins:
        res = run(margin_m=m)
        d = float(res.peak_seat_max[rows].max())
        p = res.contact_peak_between(nose - 1.0, nose + 2.0)
        cf_ref, ct_ref = ref.peak_connection_force, ref.peak_connection_torque
        dcf = np.abs(res.peak_connection_force - cf_ref) / np.max(cf_ref)
        dct = np.abs(res.peak_connection_torque - ct_ref) / np.max(ct_ref)
        seat = float(np.max(np.abs(res.peak_seat_max - ref.peak_seat_max)) / np.max(ref.peak_seat_max))
        jf, jt = int(ref.joint_bearers[np.argmax(dcf)]), int(ref.joint_bearers[np.argmax(dct)])
        details: dict[str, float | str] = {
            "window DOF max (whole site)": f"{res.n_dof_window_max} ({ref.n_dof_window_max})",
            "largest joint force change, % of the largest (joint)": f"{100 * dcf.max():.2f} ({jf})",
            "largest joint torque change, % of the largest (joint)": f"{100 * dct.max():.2f} ({jt})",
            "largest change of any seat peak, % of the largest": round(100 * seat, 3),
        }
        note = (f"joints: force {100 * dcf.max():.2f} % (joint {jf}), torque {100 * dct.max():.2f} % "
                f"(joint {jt}) of the largest joint; every seat peak within {100 * seat:.2f} %")
        out.append(Check(AREA, f"Peak Down bearer displacement, window margin {m:g} m vs whole site",
                         "whole-site integration", round(d_ref * 1e3, 5), round(d * 1e3, 5), "mm", "±1 %",
                         rel_err(d, d_ref) <= 0.01, note=note, details=details))
        out.append(Check(AREA, f"Peak contact force at the nose, window margin {m:g} m vs whole site",
                         "whole-site integration", round(p_ref / 1e3, 3), round(p / 1e3, 3), "kN", "±3 %",
                         rel_err(p, p_ref) <= 0.03))
    return out


@case(AREA, "Sub-windows: one window range per bogie vs one range over the vehicle (default site, "
            "manchester, 50 m/s, fast mesh)", slow=True)
def sub_windows(x_end: float | None = None, joint_tol: float = FAST_JOINT_TOL) -> list[Check]:
    """``PassageOptions(sub_windows=True)`` (the track within ``margin_m`` of each bogie's
    wheels, the rest, including the track between the bogies beyond the margin, at its static
    state) against the same passage with one window range from the last wheel to the first
    (the reference, computed here), both on the fast mesh. Checks: the issue's convergence
    criteria on the largest Down bearer displacement (1 %) and the nose contact force (3 %),
    and the per-joint connection force / torque within ``joint_tol`` of the largest joint (7 %,
    the size of the single window's own error at its 5 m margin, case ``window_margin``).
    Details: both against the whole-site integration (``window=False``) of the same mesh, so
    that the sub-windows' share of the window error is visible."""
    lay = _layout("default")
    nose = lay.feature("nose")
    tr = _train("manchester")
    track = passage_track(lay, PassageOptions.fast())
    ex = site_excitation_for(track)

    def run(**kw: Any) -> PassageResult:
        return simulate_passage(track, tr, 50.0, excitation=ex,
                                options=PassageOptions.fast(x_end_m=x_end, **kw))

    ref = run(sub_windows=False)
    res = run(sub_windows=True)
    whole = run(window=False)
    rows = [i for i, k in enumerate(ref.seat_keys) if k[0] == "down"]

    def joints(a: PassageResult, b: PassageResult) -> tuple[np.ndarray, np.ndarray, float]:
        dcf = np.abs(a.peak_connection_force - b.peak_connection_force) / np.max(b.peak_connection_force)
        dct = np.abs(a.peak_connection_torque - b.peak_connection_torque) / np.max(b.peak_connection_torque)
        seat = float(np.max(np.abs(a.peak_seat_max - b.peak_seat_max)) / np.max(b.peak_seat_max))
        return dcf, dct, seat

    d_ref = float(ref.peak_seat_max[rows].max())
    d = float(res.peak_seat_max[rows].max())
    p_ref = ref.contact_peak_between(nose - 1.0, nose + 2.0)
    p = res.contact_peak_between(nose - 1.0, nose + 2.0)
    dcf, dct, seat = joints(res, ref)
    jf, jt = int(ref.joint_bearers[np.argmax(dcf)]), int(ref.joint_bearers[np.argmax(dct)])
    wcf_s, wct_s, wseat_s = joints(ref, whole)
    wcf, wct, wseat = joints(res, whole)
    worst = max(float(dcf.max()), float(dct.max()))
    details: dict[str, float | str] = {
        "window DOF max, sub-windows / one range / whole site":
            f"{res.n_dof_window_max} / {ref.n_dof_window_max} / {whole.n_dof_window_max}",
        "largest joint force change, % of the largest (joint)": f"{100 * dcf.max():.2f} ({jf})",
        "largest joint torque change, % of the largest (joint)": f"{100 * dct.max():.2f} ({jt})",
        "largest change of any seat peak, % of the largest": round(100 * seat, 3),
        "vs whole site, one range: joint force / torque / seat, % of the largest":
            f"{100 * wcf_s.max():.2f} / {100 * wct_s.max():.2f} / {100 * wseat_s:.2f}",
        "vs whole site, sub-windows: joint force / torque / seat, % of the largest":
            f"{100 * wcf.max():.2f} / {100 * wct.max():.2f} / {100 * wseat:.2f}",
    }
    return [
        Check(AREA, "Peak Down bearer displacement, sub-windows vs one window range (fast mesh)",
              "one window range", round(d_ref * 1e3, 5), round(d * 1e3, 5), "mm", "±1 %",
              rel_err(d, d_ref) <= 0.01, details=details),
        Check(AREA, "Peak contact force at the nose, sub-windows vs one window range (fast mesh)",
              "one window range", round(p_ref / 1e3, 3), round(p / 1e3, 3), "kN", "±3 %",
              rel_err(p, p_ref) <= 0.03),
        Check(AREA, "Connection force and torque per joint, sub-windows vs one window range (fast mesh)",
              "one window range", 0.0, round(100 * worst, 2), "% of the largest joint",
              f"≤ {100 * joint_tol:g} % (force and torque, every joint; the 5 m window alone: 6.7 %)",
              worst <= joint_tol,
              note=f"force {100 * dcf.max():.2f} % (joint {jf}), torque {100 * dct.max():.2f} % (joint {jt}) "
                   f"of the largest joint; every seat peak within {100 * seat:.2f} %; against the whole "
                   f"site: torque {100 * wct_s.max():.2f} % (one range) → {100 * wct.max():.2f} % "
                   "(sub-windows)"),
    ]


# ---- connection peaks against the bearer-chain spacing ------------------------------------
def _richardson(f: np.ndarray, ratio: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """Per joint, from peaks ``f`` (3, n) on chains h, h/ratio, h/ratio²: (observed order p,
    extrapolated value); NaN where the differences do not shrink monotonically or the observed
    order is outside 0.5–4 (near-equal differences at the noise level would extrapolate wildly:
    no estimate)."""
    d1, d2 = f[1] - f[0], f[2] - f[1]
    ok = (d1 * d2 > 0) & (np.abs(d2) < np.abs(d1))
    with np.errstate(divide="ignore", invalid="ignore"):
        p = np.where(ok, np.log(np.abs(d1 / d2)) / np.log(ratio), np.nan)
        ok &= (p >= 0.5) & (p <= 4.0)
        p = np.where(ok, p, np.nan)
        ext = np.where(ok, f[2] + d2 / (ratio ** p - 1.0), np.nan)
    return p, ext


@case(AREA, "Connection force and torque per joint vs the long-bearer chain spacing "
            "(default site, manchester, 50 m/s)", slow=True)
def connection_chain_convergence(segs: tuple[float, ...] = (0.8, 0.4, 0.2, 0.1), x_end: float | None = None,
                                 tol: float = 0.05) -> list[Check]:
    """Peak connection force and roll torque of every joint on the passage mesh with the long
    bearers' node chains at ``segs`` (m, each half the previous; the default 0.4 m among them),
    for the passage default (``SUPPORT``, trackbed at Gauss points, consistent mass) and for
    one spring and lumped mass per node (``"nodes"``). Reference: the finest chain of the
    passage default; a Richardson estimate from the three chains is reported per joint where
    the differences shrink monotonically. Tolerance (issue-4 style): every joint within
    ``tol`` (5 %) of the largest joint value, force and torque; the largest joint the same."""
    lay = _layout("default")
    nose = lay.feature("nose")
    tr = _train("manchester")
    seg0 = float(lay.params.bearer_max_segment)

    def one(seg: float, support: str) -> tuple[np.ndarray, np.ndarray, float, float, int, int, float]:
        track = _track("default", EPS, None, seg, support)
        res = simulate_passage(track, tr, 50.0, excitation=site_excitation_for(track),
                               options=PassageOptions(x_end_m=x_end))
        rows = [i for i, k in enumerate(res.seat_keys) if k[0] == "down"]
        return (res.peak_connection_force.copy(), res.peak_connection_torque.copy(),
                float(res.peak_seat_max[rows].max()), res.contact_peak_between(nose - 1.0, nose + 2.0),
                track.n_dof, res.n_dof_window_max, res.wall_s)

    runs = {s: one(s, SUPPORT) for s in segs}
    lumped = one(seg0, "nodes")
    joints = np.asarray(lay.joints())
    ref_f, ref_t, ref_d, ref_p = runs[segs[-1]][:4]
    sf, st = float(np.max(np.abs(ref_f))), float(np.max(np.abs(ref_t)))

    def dev(r: tuple[Any, ...]) -> tuple[float, float]:
        return (float(np.max(np.abs(r[0] - ref_f))) / sf, float(np.max(np.abs(r[1] - ref_t))) / st)

    details: dict[str, float | str] = {}
    for s in segs:
        r = runs[s]
        df, dt_ = dev(r)
        details[f"{SUPPORT} {s:g} m: DOF / window, wall s; force / torque dev % of largest"] = (
            f"{r[4]} / {r[5]}, {r[6]:.2f}; {100 * df:.2f} / {100 * dt_:.2f}")
    lf, lt = dev(lumped)
    details[f"nodes {seg0:g} m (lumped): force / torque dev % of largest"] = (
        f"{100 * lf:.2f} / {100 * lt:.2f}")
    if len(segs) >= 3:
        fr = np.array([runs[s][0] for s in segs[-3:]])
        trq = np.array([runs[s][1] for s in segs[-3:]])
        for name, arr, scale in (("force", fr, sf), ("torque", trq, st)):
            p, ext = _richardson(arr, segs[-3] / segs[-2])
            ok = np.isfinite(ext)
            if ok.any():
                gap = np.abs(arr[2] - ext)[ok] / scale
                gap0 = np.abs(arr[0] - ext)[ok] / scale
                details[f"Richardson {name} ({segs[-3]:g}/{segs[-2]:g}/{segs[-1]:g} m): joints with an "
                        f"estimate; median order p; largest |chain - estimate| % of largest at "
                        f"{segs[-1]:g} / {segs[-3]:g} m"] = (
                    f"{int(ok.sum())} of {ok.size}; {float(np.median(p[ok])):.2f}; "
                    f"{100 * float(gap.max()):.2f} / {100 * float(gap0.max()):.2f}")
    d_f, d_t = dev(runs[seg0]) if seg0 in runs else (float("nan"), float("nan"))
    r0 = runs.get(seg0, runs[segs[0]])
    same_f = int(joints[np.argmax(r0[0])]) == int(joints[np.argmax(ref_f)])
    same_t = int(joints[np.argmax(r0[1])]) == int(joints[np.argmax(ref_t)])
    ref_lbl = f"{SUPPORT}, chain {segs[-1]:g} m"
    return [
        Check(AREA, f"Connection force per joint, chain {seg0:g} m vs finest", ref_lbl, 0.0,
              round(100 * d_f, 2), "% of the largest joint", f"≤ {100 * tol:g} % (every joint)",
              bool(d_f <= tol), details=details),
        Check(AREA, f"Connection torque per joint, chain {seg0:g} m vs finest", ref_lbl, 0.0,
              round(100 * d_t, 2), "% of the largest joint", f"≤ {100 * tol:g} % (every joint)",
              bool(d_t <= tol)),
        Check(AREA, "Joint with the largest connection force / torque, default chain vs finest",
              ref_lbl, f"{int(joints[np.argmax(ref_f)])} / {int(joints[np.argmax(ref_t)])}",
              f"{int(joints[np.argmax(r0[0])])} / {int(joints[np.argmax(r0[1])])}", "bearer", "same joints",
              same_f and same_t),
        Check(AREA, f"Peak Down bearer displacement, chain {seg0:g} m vs finest", ref_lbl,
              round(ref_d * 1e3, 5), round(r0[2] * 1e3, 5), "mm", "±1 %", rel_err(r0[2], ref_d) <= 0.01),
        Check(AREA, f"Peak contact force at the nose, chain {seg0:g} m vs finest", ref_lbl,
              round(ref_p / 1e3, 3), round(r0[3] / 1e3, 3), "kN", "±3 %", rel_err(r0[3], ref_p) <= 0.03),
    ]
