"""Passage benchmark: the coupled vehicle–track integration.

1. **Target case** — default crossover, ``manchester`` at 50 m/s, dt = 0.1 ms, after JIT
   warm-up, one process (numba is single-threaded here). Baseline: real time (the simulated
   duration), so ``ratio`` is the real-time factor. Targets, by the CPU time of the solve: ≥ 10×
   on the default (accurate) mesh, ≥ 20× on the fast mesh; each row's notes give the verdict. Two
   rows, timed alternately: ``passage_default_manchester_50`` on the fast mesh
   (``PassageOptions.fast()``: 1 el/span, chains 0.6 m, one window range per bogie; validation
   cases ``fast_mesh`` and ``sub_windows``) and ``passage_default_manchester_50_accurate`` on the
   default (accurate) mesh.
2. **Same model, reduced case** — a single wheelset at 50 m/s over a 15 m plain track (the
   track model of ``build_track``, Hertz contact moving through the consistent Timoshenko
   interpolation, tensionless supports, rigid run-in), integrated (a) by our solver and (b)
   by a straightforward ``scipy.integrate.solve_ivp`` (BDF, analytic dense Jacobian, consistent
   mass through a sparse LU, rtol 1e-6). ``ratio`` = BDF time / ours, and the peak contact
   forces of the two are compared in ``extra``.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla


def _reduced_layout(n_sleepers: int = 24):
    from crossover_twin.core.layout import Bearer, RailSpec, SiteLayout

    rails = (
        RailSpec("down_cess", "down", "cess", running=True),
        RailSpec("down_6ft", "down", "6ft", running=True),
    )
    bs = tuple(
        Bearer("down", i, 0.65 * i, -1.3, 1.3, seats=(("down_cess", -0.753), ("down_6ft", 0.753)))
        for i in range(n_sleepers)
    )
    return SiteLayout("bench_plain", rails, bs)


def _bdf_passage(
    track, train, speed: float, t_end: float, x_front0: float, eta_table=None, rtol: float = 1e-6
):
    """Direct first-order formulation of the same model for solve_ivp (BDF)."""
    from scipy.integrate import solve_ivp

    from crossover_twin.core.contact import HertzContact
    from crossover_twin.core.solver.passage import static_track
    from crossover_twin.core.vehicle import static_on_rigid_rails

    u_s, act = static_track(track)
    rails = [track.rails[n] for n in track.running_rails]
    fixed = np.zeros(track.n_dof, bool)
    for r in rails:
        fixed[[r.w_dof[0], r.t_dof[0], r.w_dof[-1], r.t_dof[-1]]] = True
    free = np.nonzero(~fixed)[0]
    pos = np.full(track.n_dof, -1)
    pos[free] = np.arange(free.size)
    nt = free.size
    sup = track.supports
    Mt = track.M[free][:, free].tocsc()
    Kt = track.K[free][:, free].tocsr()
    Ct = track.C[free][:, free].tocsr()
    Bf = sup.B[:, free].tocsr()
    d_s = sup.B @ u_s
    nv = train.n_dof
    ch = HertzContact(float(train.wheel_radius_m[0])).c_h()
    lev = float(u_s[rails[0].w_dof[0]])
    uv0 = static_on_rigid_rails(train, ch)
    uv0[[i for i, lab in enumerate(train.dof_labels) if lab.endswith(".w")]] += lev
    Mv_inv = np.linalg.inv(train.M)
    luM = spla.splu(Mt)
    f_sup_s = sup.force(d_s)

    def contact(t: float, du: np.ndarray, uv: np.ndarray):
        xf = x_front0 + speed * t
        rows = []
        P = np.zeros(train.n_wheels)
        dP = np.zeros(train.n_wheels)
        for w in range(train.n_wheels):
            xw = xf - train.wheel_offset_m[w]
            r = rails[int(train.wheel_side[w])]
            d = float(train.wheel_g[w] @ uv)
            if eta_table is not None:
                d -= float(np.interp(xw, eta_table[0], eta_table[1], left=0.0, right=0.0))
            if r.x_min <= xw <= r.x_max:
                dofs, N = r.interp(xw)
                gff = r.local_compliance(xw)
                wr = float(N @ u_s[dofs]) + sum(N[a] * du[pos[g]] for a, g in enumerate(dofs) if pos[g] >= 0)
                # solve the in-element compliance exactly: δ = d − wr − gff P(δ)
                dl = d - wr
                delta = max(dl, 0.0)
                for _ in range(30):
                    if delta <= 0:
                        break
                    g = delta - dl + gff * ch * delta**1.5
                    delta -= g / (1 + 1.5 * gff * ch * np.sqrt(delta))
                delta = max(delta, 0.0)
                P[w] = ch * delta**1.5
                k = 1.5 * ch * np.sqrt(delta)
                dP[w] = k / (1 + gff * k)
                rows.append((w, dofs, N))
            else:
                delta = max(d - lev, 0.0)
                P[w] = ch * delta**1.5
                dP[w] = 1.5 * ch * np.sqrt(delta)
                rows.append((w, None, None))
        return P, dP, rows

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        du, dv = y[:nt], y[nt : 2 * nt]
        uv, vv = y[2 * nt : 2 * nt + nv], y[2 * nt + nv :]
        P, _, rows = contact(t, du, uv)
        d = d_s + Bf @ du
        fs = sup.force(d, Bf @ dv) - f_sup_s
        ft = -(Kt @ du) - (Ct @ dv) - Bf.T @ fs
        fv = train.f_gravity - train.K @ uv - train.C @ vv
        for w, dofs, N in rows:
            fv -= train.wheel_g[w] * P[w]
            if dofs is not None:
                for a, g in enumerate(dofs):
                    if pos[g] >= 0:
                        ft[pos[g]] += N[a] * P[w]
        return np.concatenate([dv, luM.solve(ft), vv, Mv_inv @ fv])

    Minv_dense = luM.solve(np.eye(nt))

    def jac(t: float, y: np.ndarray) -> np.ndarray:
        du = y[:nt]
        uv = y[2 * nt : 2 * nt + nv]
        P, dP, rows = contact(t, du, uv)
        d = d_s + Bf @ du
        actv = sup.in_contact(d)
        Ks = Kt + Bf.T @ sp.diags(np.where(actv, sup.k, 0.0)) @ Bf
        Cs = Ct + Bf.T @ sp.diags(np.where(actv, sup.c, 0.0)) @ Bf
        Ktot = np.zeros((nt + nv, nt + nv))
        Ktot[:nt, :nt] = Ks.toarray()
        Ktot[nt:, nt:] = train.K
        for w, dofs, N in rows:
            b = np.zeros(nt + nv)
            b[nt:] = train.wheel_g[w]
            if dofs is not None:
                for a, g in enumerate(dofs):
                    if pos[g] >= 0:
                        b[pos[g]] -= N[a]
            Ktot += dP[w] * np.outer(b, b)
        Ctot = np.zeros((nt + nv, nt + nv))
        Ctot[:nt, :nt] = Cs.toarray()
        Ctot[nt:, nt:] = train.C
        Minv = np.zeros((nt + nv, nt + nv))
        Minv[:nt, :nt] = Minv_dense
        Minv[nt:, nt:] = Mv_inv
        n2 = nt + nv
        J = np.zeros((2 * n2, 2 * n2))
        # state order: [du, dv, uv, vv] -> permute to [u, v] blocks
        idx_u = np.r_[np.arange(nt), 2 * nt + np.arange(nv)]
        idx_v = np.r_[nt + np.arange(nt), 2 * nt + nv + np.arange(nv)]
        A = -Minv @ Ktot
        B = -Minv @ Ctot
        J[np.ix_(idx_u, idx_v)] = np.eye(n2)
        J[np.ix_(idx_v, idx_u)] = A
        J[np.ix_(idx_v, idx_v)] = B
        return J

    y0 = np.concatenate([np.zeros(2 * nt), uv0, np.zeros(nv)])
    t_eval = np.arange(0.0, t_end, 1e-4)
    t0 = time.perf_counter()
    sol = solve_ivp(
        rhs,
        (0.0, t_end),
        y0,
        method="BDF",
        jac=jac,
        t_eval=t_eval,
        rtol=rtol,
        atol=np.r_[np.full(nt, 1e-10), np.full(nt, 1e-7), np.full(nv, 1e-10), np.full(nv, 1e-7)],
    )
    wall = time.perf_counter() - t0
    Pk = 0.0
    for i, t in enumerate(sol.t):
        y = sol.y[:, i]
        P, _, _ = contact(t, y[:nt], y[2 * nt : 2 * nt + nv])
        Pk = max(Pk, float(P.max()))
    return wall, Pk, int(sol.nfev), int(2 * (nt + nv)), bool(sol.success)


def _loadavg() -> str:
    """The machine load (``/proc/loadavg``: 1, 5, 15 min) when the rows were timed ("" if
    unknown): CPU time is inflated on a shared machine too."""
    try:
        with open("/proc/loadavg", encoding="ascii") as f:
            return " ".join(f.read().split()[:3])
    except OSError:
        return ""



def _verdict(factor: float, target: float) -> str:
    """The real-time factor by CPU against its target, in words."""
    met = "met" if factor >= target else f"missed by {target / factor:.1f}x"
    return f"real-time factor by CPU {factor:.1f}x (target {target:g}x: {met})"

def run(quick: bool = False) -> list[dict]:
    from crossover_twin.core.excitation import dipped_joint, grid, make_excitation
    from crossover_twin.core.solver.passage import (
        PassageOptions,
        passage_track,
        simulate_passage,
        site_excitation_for,
    )
    from crossover_twin.core.track.assembly import build_track
    from crossover_twin.core.vehicle import build_train
    from crossover_twin.io.site import load_site
    from crossover_twin.io.vehicles import get_consist

    rows: list[dict] = []
    # ---- 1. target case: the fast mesh and the accurate default mesh, timed alternately in this
    # process (same load for both)
    lay = load_site("default")
    train = build_train(get_consist("manchester"))
    cases = []
    for mesh in ("fast", "accurate"):
        opt = PassageOptions.for_mesh(mesh)
        track = passage_track(lay, opt)
        ex = site_excitation_for(track)
        warm = PassageOptions.for_mesh(mesh, x_end_m=5.0)
        simulate_passage(track, train, 50.0, excitation=ex, options=warm)
        cases.append((mesh, opt, track, ex, [], [], []))
    reps = 1 if quick else 5
    for _ in range(reps):
        for _mesh, opt, track, ex, walls, cpus, out in cases:
            c0, t0 = time.process_time(), time.perf_counter()
            res = simulate_passage(track, train, 50.0, excitation=ex, options=opt)
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
            out[:] = [res]
    for mesh, opt, track, _ex, walls, cpus, out in cases:
        res = out[0]
        wall = min(walls)
        cpu = min(cpus)
        fast = mesh == "fast"
        rows.append(
            {
                "name": "passage_default_manchester_50" + ("" if fast else "_accurate"),
                "what": f"default crossover, manchester, 50 m/s, dt {opt.dt_s * 1e3:g} ms, {mesh} mesh "
                f"(PassageOptions.for_mesh({mesh!r})): {opt.elements_per_span} el/span on the Down and "
                f"diverging rails, {min(opt.idle_elements_per_span, opt.elements_per_span)} on the Up rails, "
                f"long-bearer chains ≤ {track.params['bearer_max_segment']:g} m with {opt.bearer_support} "
                f"trackbed support, window {opt.margin_m:g} m"
                + (" per bogie (sub-windows)" if opt.sub_windows else ""),
                "ours_s": wall,
                "baseline": "real time (simulated duration)",
                "baseline_s": res.simulated_s,
                "ratio": res.simulated_s / wall,
                "dof": res.n_dof,
                "steps": res.n_steps,
                "notes": (_verdict(res.simulated_s / cpu, 20.0 if fast else 10.0) + f", {mesh} mesh"
                          + (" (validation case fast_mesh)" if fast else " (the default)"))
                + f"; window ≤ {res.n_dof_window_max} DOF; best of {reps}, timed alternately with the "
                + ("accurate" if fast else "fast") + " mesh",
                "extra": {
                    "mesh": mesh,
                    "sub_windows": bool(opt.sub_windows),
                    "cpu_s": cpu,
                    "cpu_s_all": [round(c, 4) for c in cpus],
                    "loadavg": _loadavg(),
                    "realtime_factor_cpu": res.simulated_s / cpu,
                    "us_per_step": 1e6 * wall / res.n_steps,
                    "us_per_step_cpu": 1e6 * cpu / res.n_steps,
                    "window_dof_max": res.n_dof_window_max,
                    "bearer_support": opt.bearer_support,
                    "bearer_max_segment_m": float(track.params["bearer_max_segment"]),
                    "supports": int(track.supports.n),
                    "newton_iterations_per_step": res.newton_iterations / res.n_steps,
                    "windows": res.n_windows,
                    "window_setup_s": res.timings.get("windows_setup_s", 0.0),
                    "columns_s": res.timings.get("columns_s", 0.0),
                    "peak_contact_kN": float(res.peak_contact.max()) / 1e3,
                    "peak_seat_mm": float(res.peak_seat_max.max()) * 1e3,
                },
            }
        )
    if len(rows) == 2:
        rows[0]["extra"]["speedup_vs_accurate_cpu"] = rows[1]["extra"]["cpu_s"] / rows[0]["extra"]["cpu_s"]
    # ---- 2. same model, reduced case, vs solve_ivp BDF -----------------------------------------
    small = build_track(_reduced_layout(12), elements_per_span=1)
    ws = build_train(get_consist("wheelset"))
    x = grid(-2.0, 20.0, 0.002)
    eta = dipped_joint(x, 4.0, 0.0025, 1.0)
    exs = make_excitation(x, eta, eta)
    x_end = float(small.rails["down_cess"].x_max) - 1.0
    o2 = PassageOptions(window=False, x_end_m=x_end, record_every=1)
    simulate_passage(small, ws, 50.0, excitation=exs, options=o2)
    t0 = time.perf_counter()
    r2 = simulate_passage(small, ws, 50.0, excitation=exs, options=o2)
    ours = time.perf_counter() - t0
    bdf_wall, bdf_pk, nfev, ny, ok = _bdf_passage(
        small, ws, 50.0, float(r2.simulated_s), float(r2.x_front[0]), eta_table=(x, eta)
    )
    rows.append(
        {
            "name": "passage_same_model_vs_bdf",
            "what": f"wheelset 50 m/s over {x_end:.0f} m plain track with a dipped joint (2α = 5 mrad)",
            "ours_s": ours,
            "baseline": "scipy solve_ivp BDF, analytic dense Jacobian, rtol 1e-6",
            "baseline_s": bdf_wall,
            "ratio": bdf_wall / ours,
            "dof": r2.n_dof,
            "steps": r2.n_steps,
            "notes": "same track, contact and support model" + ("" if ok else "; BDF reported failure"),
            "extra": {
                "peak_contact_ours_kN": float(r2.peak_contact.max()) / 1e3,
                "peak_contact_bdf_kN": bdf_pk / 1e3,
                "bdf_rhs_evaluations": nfev,
                "bdf_state_size": ny,
            },
        }
    )
    return rows
