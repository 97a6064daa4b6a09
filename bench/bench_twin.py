"""The node graph under load: passages through every node and the recorder, sensors at 400 Hz.

ours = ``crossover-twin up --passages N --record DIR`` (track_simulator, vehicle_contact,
bearer_sensors, calibrator, recorder as separate processes) on the plain site cropped so that
the default placement gives ``n_sensors`` MEMS sensors at 400 Hz; time = wall time per passage
from publication to its BearerMotion (the coupling loop across processes), read from the
launcher's output. baseline = the same split passage in ONE process (``cosimulate``: the same
TrackSide / VehicleSide steps, no messages), in the same run. ratio = baseline / ours (< 1:
the graph costs that much over the in-process loop).

Also reported: lost samples = Imu samples bearer_sensors queued (its log) minus Imu messages in
the bag; CPU = user + sys of every process of the graph (reaped children of the launcher).
Quick: 20 sensors, 1 passage; full: 80 sensors, 3 passages. This is NOT the issue's 5-minute
continuous 80 x 400 Hz load (the graph emits only during passages); bench_recorder.py measures
the recorder alone at that rate.

Second row, ``twin_split_vs_fused_crossover``: the split passage (``cosimulate``, the node
graph's steps in one process) on the DEFAULT crossover against the fused solver
(``simulate_passage``) in the same run: ours = cosimulate wall time, baseline = fused wall
time, and the agreement (peak bearer displacement within 2 %, peak contact force within
5 %), coupling iterations and residuals in ``extra``. Quick: the crossover part cropped to
x = 30–60 m (long bearers, nose, Up line); full: the whole site. One Manchester car at 40 m/s,
dt 0.2 ms, no S&C geometry excitation.

Third row, ``twin_split_vs_fused_sandc``: the same WITH the S&C wheel trajectories (switch
transfer, wing-rail dip, nose: ``site_excitation_for``, given to both solvers; vehicle_contact
builds the same excitation from its ``site`` parameter). The split passage's equivalent track
carries the site's running-rail sections (crossing zone factors), without which the nose
impact force is −26 %.

Rows ``twin_track_side_vs_fused_crop`` / ``_site``: the track side alone (``TrackSide.respond``
under the vehicle side's first-guess forces, its window factors kept from a warm-up respond, as
track_simulator keeps its TrackSide between passages) against a warm fused passage on the same
track with the S&C trajectories, timed in turn in the same run; ratio = fused / respond. Quick:
the crop; full: the crop and the whole site.

Rows ``twin_graph_vs_fused_crop`` / ``_site``: the node graph itself (``up --site default
[--crop 30:60] --passages 2``, no recording, no calibration) against the fused solver on the
same track and S&C excitation, in the same run: ours = the launcher's time of the second (warm)
passage, baseline = a warm ``simulate_passage``; ratio = fused / graph. Quick: the crop; full:
the crop and the whole site.
"""

from __future__ import annotations

import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SPEED = 40.0
DT = 2e-4


def _params(tmp: Path, n_sensors: int) -> tuple[Path, float]:
    n_sleepers = max(4, n_sensors // 2)
    x1 = 0.65 * (n_sleepers - 1) + 0.05
    common = f"    site: plain\n    crop_x0_m: -0.1\n    crop_x1_m: {x1}\n"
    p = tmp / "twin.yaml"
    p.write_text(
        "/track_simulator:\n  ros__parameters:\n" + common
        + "/vehicle_contact:\n  ros__parameters:\n" + f"    dt_s: {DT}\n" + common
        + "/bearer_sensors:\n  ros__parameters:\n" + common + "    default_every_n: 1\n    rate: 1.0\n"
        + "/calibrator:\n  ros__parameters:\n    poll_period_s: 0.5\n", encoding="utf-8")
    return p, x1


def _baseline(x1: float) -> float:
    from crossover_twin.core.solver.cosim import CosimOptions, cosimulate
    from crossover_twin.core.track.assembly import build_track
    from crossover_twin.core.vehicle import build_train
    from crossover_twin.io.vehicles import get_consist
    from crossover_twin.nodes.track_simulator import site_layout

    track = build_track(site_layout("plain", -0.1, x1))
    train = build_train(get_consist("manchester"))
    opt = CosimOptions(dt_s=DT, record_every=5)
    cosimulate(track, train, SPEED, opt)  # warm-up (numba caches, factorisations)
    t0 = time.perf_counter()
    cosimulate(track, train, SPEED, opt)
    return time.perf_counter() - t0


def _graph(n_sensors: int, n_passages: int) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        params, x1 = _params(tmp, n_sensors)
        env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                   ROS_DOMAIN_ID=str(100 + os.getpid() % 100), CROSSOVER_TWIN_LOG_DIR=str(tmp / "logs"))
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "crossover_twin.cli.main", "up", "--params", str(params),
                            "--passages", str(n_passages), "--record", str(tmp / "bag"), "--timeout", "300"],
                           env=env, capture_output=True, text=True, timeout=900, cwd=ROOT)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if r.returncode != 0:
            raise RuntimeError(f"up failed ({r.returncode}): {r.stdout[-2000:]} {r.stderr[-2000:]}")
        per = [float(x) for x in re.findall(r"passage \d+ done in ([0-9.]+) s", r.stdout)]
        log = (tmp / "logs" / "bearer_sensors.log").read_text(encoding="utf-8")
        queued = sum(int(x) for x in re.findall(r"(\d+) samples queued", log))
        from rosbags.highlevel import AnyReader

        with AnyReader([tmp / "bag"]) as reader:
            recorded = sum(c.msgcount for c in reader.connections if c.topic.endswith("/imu"))
            n_imu = sum(1 for c in reader.connections if c.topic.endswith("/imu"))
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        return {"per_passage_s": sum(per) / max(1, len(per)), "wall_s": wall, "queued": queued,
                "recorded": recorded, "lost": queued - recorded, "cpu_s": cpu, "n_imu": n_imu, "x1": x1}


def split_vs_fused(x0: float = 0.0, x1: float = 0.0, speed: float = SPEED, dt: float = DT,
                   consist: str = "manchester", sandc: bool = False) -> dict[str, object]:
    """cosimulate against simulate_passage on the default site cropped to [x0, x1] (x1 <= x0:
    all), with the S&C wheel trajectories in both if ``sandc``: wall times, peaks, relative
    errors (also the largest per-seat peak difference, % of the peak), iterations, residuals, the
    time of each vehicle run and track integration, and the same passage repeated from where it
    ended (``warm``, as vehicle_contact starts a passage of the same consist and speed)."""
    import numpy as np

    from crossover_twin.core.solver.cosim import CosimOptions, TrackSide, VehicleSide, cosimulate
    from crossover_twin.core.solver.passage import PassageOptions, simulate_passage, site_excitation_for
    from crossover_twin.core.track.assembly import build_track
    from crossover_twin.core.vehicle import build_train
    from crossover_twin.io.vehicles import get_consist
    from crossover_twin.nodes.track_simulator import site_layout

    track = build_track(site_layout("default", x0, x1))
    train = build_train(get_consist(consist))
    opt = CosimOptions(dt_s=dt, record_every=max(1, int(round(1e-3 / dt))))
    t0 = time.perf_counter()
    ts = TrackSide(track, opt)
    eq = ts.composite_stiffness().equivalent()
    exc = site_excitation_for(track) if sandc else None
    res = cosimulate(track, train, speed, opt, excitation=exc, equivalent=eq, track_side=ts)
    t_split = time.perf_counter() - t0
    veh = VehicleSide(train, eq, speed, opt, model=track)  # start/end of the split run only
    t0 = time.perf_counter()
    fused = simulate_passage(track, train, speed, excitation=exc, options=PassageOptions(
        dt_s=dt, record_every=opt.record_every, x_start_m=veh.x_front0, x_end_m=veh.x_end))
    t_fused = time.perf_counter() - t0
    w_f, p_f = float(fused.seat_displacement.max()), float(fused.contact_force.max())
    w_c, p_c = float(res.response.seat_displacement_m.max()), float(res.forces.force_n.max())
    seat = np.abs(res.response.seat_displacement_m.max(axis=0) - fused.seat_displacement.max(axis=0))
    # the same passage again from where this one ended (vehicle_contact: same consist and speed)
    again = cosimulate(track, train, speed, opt, excitation=exc, equivalent=eq, track_side=ts, warm=res.warm,
                       model=res.equivalent_model)
    return {"sandc": sandc, "seat_max_diff_pct": 100 * float(seat.max()) / w_f,
            "vehicle_run_s": [round(t, 4) for t in res.vehicle_s],
            "track_respond_s": [round(t, 4) for t in res.track_s],
            "repeat_s": again.wall_s, "repeat_iterations": again.iterations,
            "repeat_converged": again.converged,
            "n_dof": track.n_dof, "n_steps": res.n_steps, "split_s": t_split, "fused_s": t_fused,
            "iterations": res.iterations, "converged": res.converged,
            "residuals": [round(r, 6) for r in res.residuals],
            "peak_w_split_mm": w_c * 1e3, "peak_w_fused_mm": w_f * 1e3, "err_w": w_c / w_f - 1.0,
            "peak_p_split_kN": p_c / 1e3, "peak_p_fused_kN": p_f / 1e3, "err_p": p_c / p_f - 1.0}


def track_side_vs_fused(x0: float = 0.0, x1: float = 0.0, repeats: int = 5) -> dict[str, object]:
    """``TrackSide.respond`` (the track side of a split passage: the detailed track under the
    vehicle side's first-guess forces) against a whole fused passage (``simulate_passage``) on
    the default site cropped to [x0, x1] (x1 <= x0: all), S&C trajectories, in the same run:
    the two timed in turn ``repeats`` times after one warm-up each (numba caches loaded, the
    track side's window factors made by the warm-up); the medians, the pairwise ratios' median
    and the cold first respond (window factors included)."""
    import numpy as np

    from crossover_twin.core.solver.cosim import CosimOptions, TrackSide, VehicleSide
    from crossover_twin.core.solver.passage import PassageOptions, simulate_passage, site_excitation_for
    from crossover_twin.core.track.assembly import build_track
    from crossover_twin.core.vehicle import build_train
    from crossover_twin.io.vehicles import get_consist
    from crossover_twin.nodes.track_simulator import site_layout

    track = build_track(site_layout("default", x0, x1))
    train = build_train(get_consist("manchester"))
    opt = CosimOptions(dt_s=DT, record_every=5)
    ts = TrackSide(track, opt)
    exc = site_excitation_for(track)
    veh = VehicleSide(train, ts.composite_stiffness().equivalent(), SPEED, opt, exc, site=track.layout)
    forces = veh.first_guess()
    po = PassageOptions(dt_s=DT, record_every=5, x_start_m=veh.x_front0, x_end_m=veh.x_end)
    t0 = time.perf_counter()
    r = ts.respond(forces)
    first = time.perf_counter() - t0
    simulate_passage(track, train, SPEED, excitation=exc, options=po)
    t_ts, t_fu = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        ts.respond(forces)
        t_ts.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        simulate_passage(track, train, SPEED, excitation=exc, options=po)
        t_fu.append(time.perf_counter() - t0)
    a, b = np.array(t_ts), np.array(t_fu)
    return {"respond_s": float(np.median(a)), "fused_s": float(np.median(b)),
            "respond_over_fused": float(np.median(a / b)),
            "respond_min_max_s": (float(a.min()), float(a.max())),
            "fused_min_max_s": (float(b.min()), float(b.max())), "first_respond_s": first,
            "window_factors": ts.n_factorisations, "contact_set_changes": r.n_active_set_changes,
            "n_dof": track.n_dof, "n_steps": forces.n_samples - 1, "crop_x_m": (x0, x1),
            "load_avg": os.getloadavg()[0]}


def graph_vs_fused(crop: tuple[float, float] | None, n_passages: int = 2) -> dict[str, object]:
    """``up --site default [--crop A:B] --passages N`` (no recording, no calibration: the graph's
    coupling loop alone) against the fused solver on the same track, train, speed, dt and S&C
    excitation, in the same run. The graph's time is the launcher's "done in" of the LAST passage
    (warm: numba caches loaded, factorisations and the equivalent track made); the fused time
    is a warm simulate_passage from the split passage's start to its end."""
    from crossover_twin.core.solver.cosim import CosimOptions, VehicleSide, equivalent_from_track
    from crossover_twin.core.solver.passage import PassageOptions, simulate_passage, site_excitation_for
    from crossover_twin.core.track.assembly import build_track
    from crossover_twin.core.vehicle import build_train
    from crossover_twin.io.vehicles import get_consist
    from crossover_twin.nodes.track_simulator import site_layout

    x0, x1 = crop if crop is not None else (0.0, 0.0)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        p = tmp / "twin.yaml"
        # config/twin.yaml's values where it sets them (dt, tolerance, iterations), site via --site/--crop
        p.write_text("/vehicle_contact:\n  ros__parameters:\n    dt_s: 0.0002\n"
                     "/bearer_sensors:\n  ros__parameters:\n    rate: 0.0\n"
                     "/calibrator:\n  ros__parameters:\n    calibrate_every: 0\n", encoding="utf-8")
        env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                   ROS_DOMAIN_ID=str(100 + (os.getpid() + 7) % 100))
        argv = [sys.executable, "-m", "crossover_twin.cli.main", "up", "--site", "default",
                "--params", str(p), "--passages", str(n_passages), "--timeout", "900",
                "--run-dir", str(tmp / "run")]
        if crop is not None:
            argv += ["--crop", f"{x0:g}:{x1:g}"]
        t0 = time.perf_counter()
        r = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=3600, cwd=ROOT)
        wall = time.perf_counter() - t0
        if r.returncode != 0:
            raise RuntimeError(f"up failed ({r.returncode}): {r.stdout[-2000:]} {r.stderr[-2000:]}")
        per = [float(x) for x in re.findall(r"passage \d+ done in ([0-9.]+) s", r.stdout)]
        vlog = (tmp / "run" / "logs" / "vehicle_contact.log").read_text(encoding="utf-8")
        iters = [int(x) for x in re.findall(r"done on revision \d+: (\d+) iterations", vlog)]
    # the fused passage, same case: the track the nodes build (site_layout of the same crop)
    track = build_track(site_layout("default", x0, x1))
    train = build_train(get_consist("manchester"))
    opt = CosimOptions(dt_s=DT, record_every=5)
    veh = VehicleSide(train, equivalent_from_track(track), SPEED, opt, model=track)
    exc = site_excitation_for(track)
    po = PassageOptions(dt_s=DT, record_every=5, x_start_m=veh.x_front0, x_end_m=veh.x_end)
    simulate_passage(track, train, SPEED, excitation=exc, options=po)  # warm-up
    t0 = time.perf_counter()
    simulate_passage(track, train, SPEED, excitation=exc, options=po)
    fused = time.perf_counter() - t0
    return {"graph_last_passage_s": per[-1] if per else float("nan"), "graph_passages_s": per,
            "iterations": iters, "up_wall_s": wall, "fused_s": fused, "n_dof": track.n_dof,
            "crop_x_m": (x0, x1)}


def run(quick: bool) -> list[dict]:
    n_sensors, n_passages = (20, 1) if quick else (80, 3)
    g = _graph(n_sensors, n_passages)
    base = _baseline(g["x1"])
    rows = []
    for sandc in (False, True):
        c = split_vs_fused(30.0, 60.0, sandc=sandc) if quick else split_vs_fused(sandc=sandc)
        rows.append({
            "name": "twin_split_vs_fused_" + ("sandc" if sandc else "crossover"),
            "what": "split passage (cosimulate) vs fused solver on the default site "
                    + ("cropped to x 30-60 m" if quick else "(whole site)")
                    + (", S&C wheel trajectories" if sandc else ", no S&C excitation")
                    + f", manchester {SPEED} m/s, dt {DT} s",
            "ours_s": c["split_s"],
            "baseline": "simulate_passage (fused) on the same track, same run",
            "baseline_s": c["fused_s"],
            "ratio": float(c["fused_s"]) / float(c["split_s"]),  # type: ignore[arg-type]
            "dof": c["n_dof"],
            "steps": c["n_steps"],
            "notes": f"peak bearer displacement {100 * float(c['err_w']):+.2f} %, peak contact force "  # type: ignore[arg-type]
                     f"{100 * float(c['err_p']):+.2f} % vs fused; largest per-seat peak difference "  # type: ignore[arg-type]
                     f"{float(c['seat_max_diff_pct']):.1f} % of the peak; {c['iterations']} iterations, "  # type: ignore[arg-type]
                     f"residuals {c['residuals']}",
            "extra": c,
        })
    for crop in ([(30.0, 60.0)] if quick else [(30.0, 60.0), None]):
        c = track_side_vs_fused(*(crop or (0.0, 0.0)))
        t_r, t_f = float(c["respond_s"]), float(c["fused_s"])  # type: ignore[arg-type]
        first, pair = float(c["first_respond_s"]), float(c["respond_over_fused"])  # type: ignore[arg-type]
        load = float(c["load_avg"])  # type: ignore[arg-type]
        rows.append({
            "name": "twin_track_side_vs_fused_" + ("crop" if crop is not None else "site"),
            "what": "TrackSide.respond (warm: window factors kept) under the first-guess forces on the "
                    "default " + (f"site cropped to x {crop[0]:g}-{crop[1]:g} m" if crop is not None
                                  else "site (whole)")
                    + f", S&C wheel trajectories, manchester {SPEED} m/s, dt {DT} s",
            "ours_s": t_r,
            "baseline": "simulate_passage (fused) on the same track and excitation, same run, in turn",
            "baseline_s": t_f,
            "ratio": t_f / t_r,
            "dof": c["n_dof"],
            "steps": c["n_steps"],
            "notes": f"respond / fused {pair:.2f} (median of the pairs); first respond {first:.2f} s with "
                     f"its {c['window_factors']} window factors; {c['contact_set_changes']} contact-set "
                     f"changes; load average {load:.1f}",
            "extra": c,
        })
        c = graph_vs_fused(crop)
        times = float(c["graph_last_passage_s"]) / float(c["fused_s"])  # type: ignore[arg-type]
        rows.append({
            "name": "twin_graph_vs_fused_" + ("crop" if crop is not None else "site"),
            "what": "a warm passage through the node graph (up, no recording, no calibration) on the default "
                    + (f"site cropped to x {crop[0]:g}-{crop[1]:g} m" if crop is not None else "site (whole)")
                    + f", S&C wheel trajectories, manchester {SPEED} m/s, dt {DT} s",
            "ours_s": c["graph_last_passage_s"],
            "baseline": "simulate_passage (fused) on the same track and excitation, same run",
            "baseline_s": c["fused_s"],
            "ratio": float(c["fused_s"]) / float(c["graph_last_passage_s"]),  # type: ignore[arg-type]
            "dof": c["n_dof"],
            "steps": None,
            "notes": f"graph passages {c['graph_passages_s']} s (the last is timed), coupling iterations "
                     f"{c['iterations']}; the graph takes {times:.0f}x the fused solver's time",
            "extra": c,
        })
    return [*rows, {
        "name": "twin_graph_passage",
        "what": f"split passage through the node graph + recorder, {int(g['n_imu'])} sensors x 400 Hz, "
                f"{n_passages} passage(s), plain site {g['x1']:.1f} m, dt {DT} s",
        "ours_s": g["per_passage_s"],
        "baseline": "cosimulate() in one process (same TrackSide/VehicleSide steps)",
        "baseline_s": base,
        "ratio": base / g["per_passage_s"] if g["per_passage_s"] > 0 else float("nan"),
        "dof": None,
        "steps": None,
        "notes": f"lost Imu samples {g['lost']} of {g['queued']}; CPU of the whole graph {g['cpu_s']:.1f} s "
                 f"over {g['wall_s']:.1f} s wall (start-up included)",
        "extra": g,
    }]


if __name__ == "__main__":
    for row in run(quick="--full" not in sys.argv):
        print(row)
