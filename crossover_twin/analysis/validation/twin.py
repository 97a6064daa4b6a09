"""Verification of the ROS twin's split passage: the node graph's coupling steps
(:func:`crossover_twin.core.solver.cosim.cosimulate`, exactly the steps vehicle_contact and
track_simulator run across processes) against the fused in-process solver
(:func:`crossover_twin.core.solver.passage.simulate_passage`), which is the reference,
computed inside each case on the same track, train, speed and start/end positions.

Tolerances: peak bearer displacement within 2 %, peak contact force within 5 %.

With the S&C wheel trajectories (``sandc``: switch transfer, wing-rail dip and nose impact of
:func:`crossover_twin.core.solver.passage.site_excitation_for`, given to both solvers) the
equivalent track of the split passage carries the site's running-rail sections (crossing
zone factors: :func:`crossover_twin.core.solver.cosim.equivalent_track_model`, ``site``);
with plain 56E1 rails it was −26 % on the peak contact force.
"""

from __future__ import annotations

from crossover_twin.analysis.validation import Check, case

AREA = "twin"
SPEED = 40.0
DT = 2e-4


def _compare(site: str, x0: float, x1: float, label: str, sandc: bool = False,
             voids_6ft: tuple[int, ...] = (), void_gap_m: float = 3e-3) -> list[Check]:
    from crossover_twin.core.solver.cosim import CosimOptions, TrackSide, VehicleSide, cosimulate
    from crossover_twin.core.solver.passage import PassageOptions, simulate_passage, site_excitation_for
    from crossover_twin.core.track.assembly import build_track
    from crossover_twin.core.vehicle import build_train
    from crossover_twin.io.vehicles import get_consist
    from crossover_twin.nodes.track_simulator import site_layout

    track = build_track(site_layout(site, x0, x1))
    if voids_6ft:  # the degradation only the detailed track side has (nonlinear gaps)
        from crossover_twin.core import degradation as dg

        track = track.with_degradation(dg.DegradationState(
            voids=tuple(dg.Void("down", b, "6ft", void_gap_m) for b in voids_6ft)))
    train = build_train(get_consist("manchester"))
    opt = CosimOptions(dt_s=DT, record_every=5)
    ts = TrackSide(track, opt)
    eq = ts.composite_stiffness().equivalent()
    exc = site_excitation_for(track) if sandc else None
    res = cosimulate(track, train, SPEED, opt, excitation=exc, equivalent=eq, track_side=ts)
    veh = VehicleSide(train, eq, SPEED, opt, model=track)  # start and end of the split run
    fused = simulate_passage(track, train, SPEED, excitation=exc, options=PassageOptions(
        dt_s=DT, record_every=5, x_start_m=veh.x_front0, x_end_m=veh.x_end))
    w_f, w_c = float(fused.seat_displacement.max()), float(res.response.seat_displacement_m.max())
    p_f, p_c = float(fused.contact_force.max()), float(res.forces.force_n.max())
    per_seat = abs(res.response.seat_displacement_m.max(axis=0) - fused.seat_displacement.max(axis=0))
    exc_note = ("with the site's S&C wheel trajectories (site_excitation_for)" if sandc
                else "no S&C geometry excitation")
    if voids_6ft:
        exc_note += f"; {void_gap_m * 1e3:.0f} mm voids under 6ft of Down bearers {list(voids_6ft)}"
    note = (f"{track.n_dof} DOF, Manchester car {SPEED:.0f} m/s, dt {DT * 1e3:.1f} ms, {exc_note}; "
            f"{res.iterations} coupling iterations, residuals "
            f"{[round(r, 5) for r in res.residuals]}, converged {res.converged}; largest per-seat "
            f"peak difference {100 * float(per_seat.max()) / w_f:.1f} % of the peak")
    return [
        Check(AREA, f"{label}: peak bearer displacement, split vs fused",
              "fused solver simulate_passage (same track, train, start/end)", round(w_f * 1e3, 4),
              round(w_c * 1e3, 4), "mm", "within 2 %", res.converged and abs(w_c / w_f - 1.0) < 0.02,
              note=note, details={"error_pct": round(100 * (w_c / w_f - 1.0), 3)}),
        Check(AREA, f"{label}: peak contact force, split vs fused",
              "fused solver simulate_passage (same track, train, start/end)", round(p_f / 1e3, 3),
              round(p_c / 1e3, 3), "kN", "within 5 %", res.converged and abs(p_c / p_f - 1.0) < 0.05,
              note=note, details={"error_pct": round(100 * (p_c / p_f - 1.0), 3)}),
    ]


@case(AREA, "split passage vs fused solver, plain track (30 sleepers)")
def split_plain() -> list[Check]:
    return _compare("plain", -0.1, 18.9, "plain track, 30 sleepers")


@case(AREA, "split passage vs fused solver, crossover part of the default site", slow=True)
def split_crossover() -> list[Check]:
    return _compare("default", 30.0, 60.0, "default site cropped to x 30-60 m (long bearers, nose, Up line)")


@case(AREA, "split passage vs fused solver with the S&C wheel trajectories, crossover part of the "
      "default site", slow=True)
def split_crossover_sandc() -> list[Check]:
    return _compare("default", 30.0, 60.0, "default site cropped to x 30-60 m, S&C trajectories (nose)",
                    sandc=True)


@case(AREA, "split passage vs fused solver with the S&C wheel trajectories, whole default site", slow=True)
def split_site_sandc() -> list[Check]:
    return _compare("default", 0.0, 0.0, "whole default site, S&C trajectories (switch, nose)", sandc=True)


@case(AREA, "split passage vs fused solver with the S&C wheel trajectories and voids, crossover part of the "
      "default site", slow=True)
def split_crossover_sandc_voids() -> list[Check]:
    return _compare("default", 30.0, 60.0, "default site cropped to x 30-60 m, S&C trajectories, 3 mm voids "
                    "under 6ft of bearers 45, 47, 48, 49 (thesis §6 case)", sandc=True,
                    voids_6ft=(45, 47, 48, 49))
