"""The peers' shared case, scaling with track length, memory, a profile of ``simulate`` and the
banded-solve limit.

1. ``shared_per_step`` — the shared case (bench/shared_case: 70 m plain UIC60 track, one
   wheelset at 60.95 kN per wheel, 50 m/s, dt 0.1 ms, the default mesh and moving window), the
   passage alone in this process after a warm-up, CPU time per step; baseline: real time (ratio
   = real-time factor by CPU). The peer's figures (ROSE, timed from outside the project, see
   :data:`bench.shared_case.ROSE`) are set beside it in ``extra``.
2. ``shared_whole_process`` — ``crossover-twin simulate`` of the same case as a whole process
   (start-up, assembly, passage, summary.json and passage.npz), wall, CPU and peak RSS; against
   real time, with ROSE's whole process beside it. With ``CROSSOVER_TWIN_PEER_CMD`` set (a
   command running the peer on this case), the peer is timed alternately here as well; CI never
   sets it.
3. ``scaling_<L>m`` — cost per simulated second on the shared case's track at 70, 140, 280 and
   560 m (the moving window keeps it flat), and a text table.
4. ``simulate_profile`` — cProfile of ``crossover-twin simulate`` on the default site (in process,
   warm): the functions with the most own time and the most cumulative time, as text.
5. ``banded_solve_limit`` — the default crossover's passage per step against one LAPACK banded
   Cholesky solve (``dpbtrs``) per Newton iteration of a window of the largest window's size
   and the track's bandwidth after reverse Cuthill–McKee ordering, timed here.
"""

from __future__ import annotations

import os
import shlex
import tempfile
import time
from pathlib import Path

import numpy as np

from bench import shared_case as sc
from bench._proc import BIN, loadavg, stats, timed

TWIN = str(BIN / "crossover-twin")


def _shared_inputs(site_path: Path):
    from crossover_twin.core.solver.passage import PassageOptions, passage_track, site_excitation_for
    from crossover_twin.core.vehicle import build_train
    from crossover_twin.io.site import load_site
    from crossover_twin.io.vehicles import get_consist

    opt = PassageOptions.for_mesh("accurate", dt_s=sc.DT_S)
    track = passage_track(load_site(str(site_path)), opt)
    ex = site_excitation_for(track, use_sandc=False)
    train = build_train(get_consist(sc.CONSIST, sc.VEHICLES))
    return opt, track, ex, train


def _passage_cpu(site_path: Path, reps: int) -> tuple[float, float, object]:
    """(best CPU s, best wall s, result) of the passage on ``site_path`` after a warm-up."""
    from dataclasses import replace

    from crossover_twin.core.solver.passage import simulate_passage

    opt, track, ex, train = _shared_inputs(site_path)
    simulate_passage(track, train, sc.SPEED_M_S, excitation=ex, options=replace(opt, x_end_m=5.0))
    cpus, walls, res = [], [], None
    for _ in range(reps):
        c0, t0 = time.process_time(), time.perf_counter()
        res = simulate_passage(track, train, sc.SPEED_M_S, excitation=ex, options=opt)
        cpus.append(time.process_time() - c0)
        walls.append(time.perf_counter() - t0)
    return min(cpus), min(walls), res


def _per_step(reps: int) -> dict:
    cpu, wall, res = _passage_cpu(sc.SITE, reps)
    us = 1e6 * cpu / res.n_steps
    rose = sc.ROSE["ms_per_step_min"] * 1e3
    return {
        "name": "shared_per_step",
        "what": "shared case: 70 m plain UIC60, pads 120 / trackbed 40 kN/mm per seat, one wheelset at "
                "60.95 kN per wheel, 50 m/s, dt 0.1 ms, default mesh and moving window; passage only, "
                f"CPU, best of {reps}",
        "ours_s": cpu,
        "baseline": "real time (simulated duration)",
        "baseline_s": res.simulated_s,
        "ratio": res.simulated_s / cpu,
        "dof": res.n_dof,
        "steps": res.n_steps,
        "notes": f"{us:.1f} µs per step; ROSE {rose:.0f} µs per step (timed outside the project): "
                 f"{rose / us:.0f}x (target 100x); window ≤ {res.n_dof_window_max} DOF",
        "extra": {"us_per_step_cpu": us, "us_per_step_wall": 1e6 * wall / res.n_steps,
                  "vs_rose_per_step": rose / us, "rose_us_per_step": rose,
                  "cpu_s_per_simulated_s": cpu / res.simulated_s,
                  "peak_contact_kN": float(res.peak_contact.max()) / 1e3,
                  "loadavg": loadavg()},
    }


def _whole(n: int) -> dict:
    peer = os.environ.get("CROSSOVER_TWIN_PEER_CMD", "").strip()
    ours, peer_runs = [], []
    simulated = float("nan")
    with tempfile.TemporaryDirectory(prefix="bench_shared_") as d:
        cmd = [TWIN, "simulate", "--site", str(sc.SITE), "--vehicles", str(sc.VEHICLES), "--consist",
               sc.CONSIST, "--speed", f"{sc.SPEED_M_S:g}", "--dt", f"{sc.DT_S:g}", "--no-sandc"]
        timed([*cmd, "--out", str(Path(d) / "warm")])
        for i in range(n):
            r = timed([*cmd, "--out", str(Path(d) / f"r{i}")])
            if r.returncode != 0:
                raise RuntimeError(f"simulate failed: {r.stdout[-500:]}")
            ours.append(r)
            if peer:
                peer_runs.append(timed(shlex.split(peer), timeout=3600))
        import json

        simulated = json.loads((Path(d) / "r0" / "summary.json").read_text())["simulated_s"]
    w = stats([r.wall_s for r in ours])
    c = stats([r.cpu_s for r in ours])
    rss = max(r.maxrss_mb for r in ours)
    rose_whole, rose_rss = sc.ROSE["whole_process_s_min"], sc.ROSE["peak_rss_mb"]
    extra = {"wall_s_min_med_max": list(w), "cpu_s_min_med_max": list(c), "peak_rss_mb": rss,
             "realtime_factor_whole": simulated / w[1], "vs_rose_whole_min": rose_whole / w[0],
             "rose_whole_s_min": rose_whole, "rose_peak_rss_mb": rose_rss, "loadavg": loadavg()}
    note = (f"ROSE {rose_whole:.1f} s whole process (min, timed outside the project): "
            f"{rose_whole / w[0]:.1f}x by min (target 30x); peak RSS {rss:.0f} MB vs ROSE {rose_rss:.0f} MB")
    if peer_runs:
        pw = stats([r.wall_s for r in peer_runs])
        extra.update({"peer_cmd": peer, "peer_wall_s_min_med_max": list(pw),
                      "peer_peak_rss_mb": max(r.maxrss_mb for r in peer_runs),
                      "vs_peer_measured_min": pw[0] / w[0]})
        note += f"; peer timed here: {pw[0]:.1f} s min, {pw[0] / w[0]:.1f}x"
    return {
        "name": "shared_whole_process",
        "what": f"crossover-twin simulate of the shared case, whole process (start-up to passage.npz), "
                f"median of {n}",
        "ours_s": w[1],
        "baseline": "real time (simulated duration)",
        "baseline_s": simulated,
        "ratio": simulated / w[1],
        "dof": None,
        "steps": None,
        "notes": note,
        "extra": extra,
    }


def _scaling(quick: bool) -> list[dict]:
    rows, table = [], ["length | DOF | window DOF | steps | CPU s | CPU s per simulated s | real-time factor",
                       "---|---|---|---|---|---|---"]
    reps = 1 if quick else 3
    with tempfile.TemporaryDirectory(prefix="bench_scaling_") as d:
        for length in (70.0, 140.0, 280.0, 560.0):
            p = Path(d) / f"site_{length:g}m.yaml"
            p.write_text(sc.site_text(length), encoding="utf-8")
            cpu, _, res = _passage_cpu(p, reps)
            per = cpu / res.simulated_s
            table.append(f"{length:g} m | {res.n_dof} | {res.n_dof_window_max} | {res.n_steps} | "
                         f"{cpu:.3f} | {per:.3f} | {1 / per:.2f}")
            rows.append({
                "name": f"scaling_{length:g}m",
                "what": f"shared case on {length:g} m of plain track, passage only, CPU, best of {reps}",
                "ours_s": cpu,
                "baseline": "real time (simulated duration)",
                "baseline_s": res.simulated_s,
                "ratio": res.simulated_s / cpu,
                "dof": res.n_dof,
                "steps": res.n_steps,
                "notes": f"{per:.3f} CPU s per simulated s; window ≤ {res.n_dof_window_max} DOF",
                "extra": {"cpu_s_per_simulated_s": per, "loadavg": loadavg()},
            })
    first = rows[0]["extra"]["cpu_s_per_simulated_s"]
    for r in rows:
        r["extra"]["relative_to_70m"] = r["extra"]["cpu_s_per_simulated_s"] / first
    per = [r["extra"]["cpu_s_per_simulated_s"] for r in rows]
    table.append(f"largest / smallest cost per simulated second: {max(per) / min(per):.2f}")
    rows[-1]["text"] = "\n".join(table)
    return rows


def _profile() -> dict:
    from bench.bench_flame import profile_simulate

    st, wall = profile_simulate("bench_profile_")
    total = st.total_tt
    root = str(Path(__file__).resolve().parents[1]) + "/"

    def lines(key: str, n: int) -> list[str]:
        st.sort_stats(key)
        out = []
        for func in st.fcn_list[:n]:
            cc, nc, tt, ct, _ = st.stats[func]
            fn, ln, name = func
            where = fn.replace(root, "").split("site-packages/")[-1]
            out.append(f"{ct:7.3f} s cum {tt:7.3f} s own {100 * ct / total:5.1f} %  {nc:>7} calls  "
                       f"{where}:{ln}({name})")
        return out

    text = "\n".join(["by own time:", *lines("tottime", 14), "",
                      "by cumulative time:", *lines("cumulative", 16)])
    return {
        "name": "simulate_profile",
        "what": "cProfile of crossover-twin simulate --site default --consist manchester --speed 50, "
                "in process, warm (imports already done)",
        "ours_s": wall,
        "baseline": "—",
        "baseline_s": None,
        "ratio": None,
        "dof": None,
        "steps": None,
        "notes": "the text below: where a warm simulate spends its time (profiler overhead included)",
        "text": text,
        "extra": {"profiled_total_s": total, "loadavg": loadavg()},
    }


def _banded_limit(reps: int) -> dict:
    from dataclasses import replace

    import scipy.linalg as sla
    from scipy.sparse.csgraph import reverse_cuthill_mckee

    from crossover_twin.core.solver.passage import (
        PassageOptions,
        passage_track,
        simulate_passage,
        site_excitation_for,
    )
    from crossover_twin.core.vehicle import build_train
    from crossover_twin.io.site import load_site
    from crossover_twin.io.vehicles import get_consist

    opt = PassageOptions.for_mesh("accurate")
    track = passage_track(load_site("default"), opt)
    ex = site_excitation_for(track)
    train = build_train(get_consist("manchester"))
    simulate_passage(track, train, 50.0, excitation=ex, options=replace(opt, x_end_m=5.0))
    cpus, res = [], None
    for _ in range(reps):
        c0 = time.process_time()
        res = simulate_passage(track, train, 50.0, excitation=ex, options=opt)
        cpus.append(time.process_time() - c0)
    assert res is not None
    per_step = min(cpus) / res.n_steps
    K = track.K.tocsr()
    perm = reverse_cuthill_mckee(K, symmetric_mode=True)
    Kp = K[perm][:, perm].tocoo()
    b = int(np.max(np.abs(Kp.row - Kp.col)))
    n = int(res.n_dof_window_max)
    rng = np.random.default_rng(0)
    ab = rng.uniform(-1.0, 1.0, (b + 1, n)) * 0.1
    ab[b] = 2.0 * (b + 1)  # diagonally dominant: positive definite
    cb = sla.cholesky_banded(ab, lower=False)
    rhs = rng.normal(size=n)
    sla.cho_solve_banded((cb, False), rhs)
    m = 200 if reps > 1 else 50
    t0 = time.process_time()
    for _ in range(m):
        sla.cho_solve_banded((cb, False), rhs, check_finite=False)
    t_solve = (time.process_time() - t0) / m
    iters = res.newton_iterations / res.n_steps
    limit = iters * t_solve
    flops = iters * 4.0 * n * b
    return {
        "name": "banded_solve_limit",
        "what": f"default crossover, manchester 50 m/s, default mesh: passage CPU per step against "
                f"{iters:.2f} banded Cholesky solves (LAPACK dpbtrs) of n = {n} (largest window), "
                f"half-bandwidth {b} (RCM of the whole track)",
        "ours_s": per_step,
        "baseline": "the banded solves alone, timed here",
        "baseline_s": limit,
        "ratio": limit / per_step,
        "dof": res.n_dof,
        "steps": res.n_steps,
        "notes": f"{1e6 * per_step:.1f} µs per step vs {1e6 * limit:.1f} µs for the solves "
                 f"({flops / 1e6:.2f} Mflop per step at the largest window); ratio > 1: faster than one "
                 "full banded solve per Newton iteration",
        "extra": {"us_per_step_cpu": 1e6 * per_step, "us_banded_solve": 1e6 * t_solve,
                  "newton_iterations_per_step": iters, "window_dof_max": n, "half_bandwidth_rcm": b,
                  "gflops_if_banded": flops / per_step / 1e9, "loadavg": loadavg()},
    }


def run(quick: bool = False) -> list[dict]:
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    reps = 2 if quick else 5
    rows = [_per_step(reps), _whole(3 if quick else 5)]
    rows += _scaling(quick)
    rows.append(_profile())
    rows.append(_banded_limit(1 if quick else 3))
    return rows
