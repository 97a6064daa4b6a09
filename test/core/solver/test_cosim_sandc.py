"""The split (co-simulated) passage WITH the S&C wheel trajectories against the fused solver
(peak bearer displacement within 2 %, peak contact force within 5 %).

The default site cropped to x = 30–60 m (long bearers, the cast crossing on the 6ft rail over
46.7–51.4 m, the nose trajectory: wing-rail dip and nose impact at 49.4 m), one Manchester car at
40 m/s, dt = 0.2 ms, the same ``site_excitation_for`` excitation in both solvers. An equivalent
of plain 56E1 rails misses the impact force by −26 % in its first guess; the equivalent takes
the site (``site_detail="line"``: the running-rail sections — crossing
zone factors, the rail mass and bending stiffness under the wheel —, the line's bearers as on
site with their joints and the diverging rails; trackbed fitted to the TrackState). The
correction is per wheel, so the coupling's fixed point is the detailed track's rail under every
wheel: the interface residual falls below the tolerance (measured 2.9 → 1.6 → 0.36 → 0.11 %,
converged after 3 updates; with one correction per rail it stalled at 1.4 %). Measured against
the fused solver: peak bearer displacement +0.03 %, peak contact force +0.02 %, per seat
≤ 0.45 % of the peak (per rail: −0.56 %, −0.32 %, 1.8 %). Whole-site numbers:
bench/bench_twin.py and the validation case ``split_site_sandc``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from crossover_twin.core.solver.cosim import (
    CosimOptions,
    TrackSide,
    VehicleSide,
    cosimulate,
    equivalent_track_model,
)
from crossover_twin.core.solver.passage import PassageOptions, simulate_passage, site_excitation_for
from crossover_twin.core.track.assembly import build_track
from crossover_twin.core.vehicle import build_train
from crossover_twin.io.vehicles import get_consist
from crossover_twin.nodes.track_simulator import site_layout

DT = 2e-4
SPEED = 40.0


@pytest.fixture(scope="module")
def nose():  # type: ignore[no-untyped-def]
    track = build_track(site_layout("default", 30.0, 60.0))
    train = build_train(get_consist("manchester"))
    opt = CosimOptions(dt_s=DT, record_every=5)
    ts = TrackSide(track, opt)
    eq = ts.composite_stiffness().equivalent()
    exc = site_excitation_for(track)
    model = equivalent_track_model(eq, site=track.layout)  # as cosimulate fits it by default
    res = cosimulate(track, train, SPEED, opt, excitation=exc, equivalent=eq, track_side=ts, model=model)
    veh = VehicleSide(train, eq, SPEED, opt, model=track)  # the split run's start and end only
    fused = simulate_passage(track, train, SPEED, excitation=exc, options=PassageOptions(
        dt_s=DT, record_every=5, x_start_m=veh.x_front0, x_end_m=veh.x_end))
    return track, train, opt, eq, exc, res, fused, veh, ts, model


@pytest.fixture(scope="module")
def rails_model(nose):  # type: ignore[no-untyped-def]
    """The equivalent with the site's rail sections only (rigid G44 sleepers)."""
    track, _, _, eq = nose[:4]
    return equivalent_track_model(eq, site=track.layout, site_detail="rails")


def test_crop_has_the_nose_trajectory_and_the_crossing_sections(nose) -> None:  # type: ignore[no-untyped-def]
    track, _, _, _, exc = nose[:5]
    x_nose = track.layout.feature("nose")
    assert x_nose is not None and 30.0 < x_nose < 60.0
    # the trajectory dips on the 6ft rail (rail 1) before the transfer point, not on the cess rail
    assert float(exc.at(x_nose + 0.2, 1)[0]) > 0.5e-3
    assert float(np.abs(exc.at(np.linspace(31.0, 59.0, 500), 0)).max()) == 0.0
    six = track.layout.rail("down_6ft")
    assert max(f.area0 for f in six.factors) > 2.5  # the crossing is ~3x the 56E1 mass


def test_interface_residual_converges_below_the_tolerance(nose) -> None:  # type: ignore[no-untyped-def]
    """With the nose impact the wheels of one rail meet different rails at one x (the leading
    wheel's impact is not the trailing wheel's): the per-wheel correction carries that, so the
    interface residual — every wheel's rail in the vehicle side against the detailed track's
    under it — falls below the tolerance and the passage converges."""
    _, _, opt, _, _, res, _, _ = nose[:8]
    assert res.converged
    assert res.residuals[-1] < opt.tolerance
    assert res.residuals[-1] < 0.1 * res.residuals[0]
    assert res.force_changes[-1] < opt.tolerance
    assert res.forces.residual == res.residuals[-1]
    assert res.iterations <= 4
    # the rail every wheel ran on is the detailed track's under it, wheel by wheel
    w, s = res.response.rail_deflection_m, res.vehicle_rail_m
    assert s is not None
    e = (w - s) - float(np.mean((w - s)[0]))
    scale = float(np.max(np.abs(w - float(np.mean(w[0])))))
    assert float(np.max(np.abs(e), axis=0).max()) < opt.tolerance * scale


def test_a_repeated_passage_starts_at_the_last_ones_end(nose) -> None:  # type: ignore[no-untyped-def]
    """The next passage of the same train at the same speed on the same track, started from the
    last one's correction and forces, converges on its first guess with the same forces; with
    the correction alone (the track changed) it needs an update, not a cold start's three."""
    track, train, opt, eq, exc, res, _, _, ts, model = nose
    again = cosimulate(track, train, SPEED, opt, excitation=exc, equivalent=eq, track_side=ts,
                       model=model, warm=res.warm)
    assert again.warm_started and again.converged and again.iterations == 0
    assert np.array_equal(again.forces.force_n, res.forces.force_n)
    assert again.residuals == [res.residuals[-1]]
    assert res.warm is not None
    part = cosimulate(track, train, SPEED, opt, excitation=exc, equivalent=eq, track_side=ts,
                      model=model, warm=res.warm.without_forces())
    assert part.warm_started and part.converged and part.iterations == 1
    assert part.residuals[0] < opt.tolerance  # already at the fixed point; the update confirms it


def test_split_passage_with_sandc_agrees_with_fused(nose) -> None:  # type: ignore[no-untyped-def]
    _, _, opt, _, _, res, fused, veh = nose[:8]
    w_f, w_c = float(fused.seat_displacement.max()), float(res.response.seat_displacement_m.max())
    p_f, p_c = float(fused.contact_force.max()), float(res.forces.force_n.max())
    # the nose impact is the largest force of the passage (well above the ~55 kN static load)
    assert p_f > 2.0 * float(fused.static_wheel_load_N.mean())
    assert abs(w_c / w_f - 1.0) < 0.02, (w_c, w_f)
    assert abs(p_c / p_f - 1.0) < 0.05, (p_c, p_f)
    # the impact itself: the largest force of the 6ft wheels over the crossing (x 47-52 m)
    k = np.arange(res.forces.n_samples)[:, None]
    xw = veh.wheel_x0[None, :] + SPEED * DT * k
    cross = (xw > 47.0) & (xw < 52.0) & (np.asarray(veh.train.wheel_side)[None, :] == 1)
    pin_f = float(np.where(cross, fused.contact_force, 0.0).max())
    pin_c = float(np.where(cross, res.forces.force_n, 0.0).max())
    assert abs(pin_c / pin_f - 1.0) < 0.05, (pin_c, pin_f)
    # seat by seat (measured 0.45 % of the peak; 1.8 % with one correction per rail, which
    # left the interface 1.4 % from the detailed track)
    per_seat = np.abs(res.response.seat_displacement_m.max(axis=0) - fused.seat_displacement.max(axis=0))
    assert float(per_seat.max()) < 0.01 * w_f


def test_plain_rail_equivalent_misses_the_impact(nose, rails_model) -> None:  # type: ignore[no-untyped-def]
    """Why the sections matter: the first guess on plain 56E1 rails is far off at the nose,
    the first guess on the site's sections is already close (before any correction)."""
    track, train, opt, eq, exc, _, fused = nose[:7]
    p_f = float(fused.contact_force.max())
    plain = VehicleSide(train, eq, SPEED, opt, excitation=exc, model=equivalent_track_model(eq))
    sect = VehicleSide(train, eq, SPEED, opt, excitation=exc, model=rails_model)
    p_plain = float(plain.first_guess().force_n.max())
    p_sect = float(sect.first_guess().force_n.max())
    assert p_plain / p_f - 1.0 < -0.15, (p_plain, p_f)
    assert abs(p_sect / p_f - 1.0) < 0.05, (p_sect, p_f)


def test_equivalent_has_the_cross_compliance_of_the_jointed_bearers(nose, rails_model) -> None:  # type: ignore[no-untyped-def]
    """At the nose a 6ft load moves the cess rail on the detailed (jointed, semi-flexible long
    bearers) track; the equivalent reproduces that with the site's joints and not without."""
    track, _, opt, eq = nose[:4]
    x = 49.8661  # bearer 48, just past the transfer point
    det = nose[8].rail_static_response(1, x)
    joined = TrackSide(equivalent_track_model(eq, site=track.layout, site_detail="joints"),
                       opt).rail_static_response(1, x)
    rigid = TrackSide(rails_model, opt).rail_static_response(1, x)
    assert det[0] > 0.05 * det[1]  # the cross term is not negligible on the detailed track
    assert joined[1] == pytest.approx(det[1], rel=5e-3)  # direct: the composite-stiffness fit
    assert joined[0] == pytest.approx(det[0], rel=0.15)
    assert abs(rigid[0]) < 1e-3 * det[1]  # rigid sleeper, one spring per rail: no cross term


def test_unknown_site_detail_is_a_solver_error(nose) -> None:  # type: ignore[no-untyped-def]
    from crossover_twin.errors import SolverError

    track, _, _, eq = nose[:4]
    with pytest.raises(SolverError, match="site_detail"):
        equivalent_track_model(eq, site=track.layout, site_detail="everything")


def test_reduced_vehicle_window_converges_to_the_same_passage(nose) -> None:  # type: ignore[no-untyped-def]
    """The vehicle side integrates only the equivalent track within 3 m of each bogie's wheels
    (``CosimOptions`` defaults); the fixed point is set by the detailed track, so the full
    window (5 m beyond the outermost wheels, as the fused solver) converges to the same forces
    and bearer motion within the coupling's tolerance, though its first guess is closer."""
    track, train, opt, eq, exc, res, fused, _, ts, model = nose
    full = cosimulate(track, train, SPEED, replace(opt, vehicle_margin_m=5.0, vehicle_sub_windows=False),
                      excitation=exc, equivalent=eq, track_side=ts, model=model)
    assert full.converged and res.converged
    assert full.residuals[0] < res.residuals[0]  # the truncated window's first guess is further off
    p = float(full.forces.force_n.max())
    assert float(np.abs(res.forces.force_n - full.forces.force_n).max()) < 2 * opt.tolerance * p
    w = float(full.response.seat_displacement_m.max())
    ours, theirs = res.response.seat_displacement_m, full.response.seat_displacement_m
    per_seat = np.abs(ours.max(axis=0) - theirs.max(axis=0))
    assert float(per_seat.max()) < opt.tolerance * w
