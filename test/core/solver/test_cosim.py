"""The split (co-simulated) passage the ROS nodes run, against the fused in-process solver.

Small plain track (30 sleepers, 18.85 m), one Manchester car at 40 m/s, dt = 0.2 ms: each
half is checked on its own (the track half under the fused solver's own contact forces must
reproduce the fused track response), then the whole coupling loop (peaks within the issue's
2 % / 5 %).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from crossover_twin.core.layout import plain_layout
from crossover_twin.core.solver.cosim import (
    CosimOptions,
    EquivalentTrack,
    MovingForces,
    TrackSide,
    VehicleSide,
    cosimulate,
    relative_change,
)
from crossover_twin.core.solver.passage import PassageOptions, simulate_passage
from crossover_twin.core.solver.static import composite_stiffness
from crossover_twin.core.track.assembly import build_track
from crossover_twin.core.vehicle import Consist, VehicleParams, build_train
from crossover_twin.errors import SolverError

DT = 2e-4
SPEED = 40.0


@pytest.fixture(scope="module")
def setup():  # type: ignore[no-untyped-def]
    track = build_track(plain_layout(n_sleepers=30))
    train = build_train(Consist("one", (VehicleParams(),)))
    opt = CosimOptions(dt_s=DT, record_every=5)
    ts = TrackSide(track, opt)
    eq = ts.composite_stiffness().equivalent()
    veh = VehicleSide(train, eq, SPEED, opt)
    fused = simulate_passage(track, train, SPEED, options=PassageOptions(
        dt_s=DT, record_every=5, x_start_m=veh.x_front0, x_end_m=veh.x_end))
    return track, train, opt, ts, eq, veh, fused


@pytest.mark.parametrize("window", [True, False])
def test_track_side_reproduces_fused_track_under_its_forces(setup, window: bool) -> None:  # type: ignore[no-untyped-def]
    track, train, opt, ts, eq, veh, _ = setup
    # the fused solver's moving window (the track side's default) and the whole track
    fused = simulate_passage(track, train, SPEED, options=PassageOptions(
        dt_s=DT, record_every=5, x_start_m=veh.x_front0, x_end_m=veh.x_end, window=window))
    assert fused.n_steps == veh.n_steps
    forces = MovingForces(DT, SPEED, veh.wheel_x0, train.wheel_side, fused.contact_force.astype(np.float64))
    # the windows counted from the train's front, as the fused solver counts them
    r = (ts if window else TrackSide(track, opt, window=False)).respond(forces, x_front0_m=veh.x_front0)
    # same HHT-α, interpolation, held rail ends and window rule: equal to rounding (fused stores float32)
    tol = 1e-6
    scale_w = float(np.abs(fused.rail_deflection).max())
    assert np.abs(r.rail_deflection_m - fused.rail_deflection).max() < tol * scale_w
    scale_s = float(np.abs(fused.seat_displacement).max())
    assert r.seat_displacement_m.shape == fused.seat_displacement.shape
    assert np.abs(r.seat_displacement_m - fused.seat_displacement).max() < tol * scale_s


def test_seat_stiffness_is_the_composite_stiffness_with_held_rail_ends(setup) -> None:  # type: ignore[no-untyped-def]
    track, train, opt, ts, eq, veh, fused = setup
    st = ts.composite_stiffness()
    ref = composite_stiffness(track)
    held = ~np.isfinite(st.k)
    # the two end sleepers carry the held rail nodes
    assert sorted(set(st.bearer[held].tolist())) == [0, 29]
    inner = (st.bearer >= 5) & (st.bearer <= 24)
    for b in np.unique(st.bearer[inner]):
        for side in ("cess", "6ft"):
            m = (st.bearer == b) & (st.side == side)
            assert st.k[m][0] == pytest.approx(ref.get("down", int(b), side), rel=5e-3)


def test_split_passage_agrees_with_fused_solver(setup) -> None:  # type: ignore[no-untyped-def]
    track, train, opt, ts, eq, veh, fused = setup
    res = cosimulate(track, train, SPEED, opt, equivalent=eq, track_side=ts)
    assert res.converged and res.iterations >= 1
    assert res.residuals[-1] < opt.tolerance
    peak_seat_f = float(fused.seat_displacement.max())
    peak_seat_c = float(res.response.seat_displacement_m.max())
    assert abs(peak_seat_c / peak_seat_f - 1.0) < 0.02
    peak_p_f = float(fused.contact_force.max())
    peak_p_c = float(res.forces.force_n.max())
    assert abs(peak_p_c / peak_p_f - 1.0) < 0.05
    # static loads: every wheel starts with the same static load as in the fused run
    np.testing.assert_allclose(res.forces.force_n[0], fused.contact_force[0], rtol=1e-5)


def test_bad_inputs_raise_solver_error(setup) -> None:  # type: ignore[no-untyped-def]
    track, train, opt, ts, eq, veh, fused = setup
    with pytest.raises(SolverError):
        CosimOptions(dt_s=0.0)
    with pytest.raises(SolverError):
        VehicleSide(train, eq, -5.0, opt)
    bad = MovingForces(DT, SPEED, veh.wheel_x0, train.wheel_side, np.full((10, 8), np.nan))
    with pytest.raises(SolverError):
        ts.respond(bad)
    rev = MovingForces(DT, SPEED, veh.wheel_x0, train.wheel_side, np.zeros((10, 8)), direction=-1)
    with pytest.raises(SolverError):
        ts.respond(rev)
    with pytest.raises(SolverError):
        EquivalentTrack((np.array([0.0]), np.array([0.0, 1.0])), (np.array([1e7]), np.array([1e7, 1e7])))
    assert math.isnan(relative_change(np.ones(3), None))
    assert relative_change(np.array([2.0, 1.0]), np.array([1.0, 1.0])) == pytest.approx(0.5)


def test_validation_case_split_plain_passes() -> None:
    from crossover_twin.analysis.validation.twin import split_plain

    checks = split_plain()
    got = [(c.name, c.value, c.reference) for c in checks]
    assert len(checks) == 2 and all(c.passed for c in checks), got


def test_a_warm_start_of_another_passage_geometry_is_not_used(setup) -> None:  # type: ignore[no-untyped-def]
    """A correction tabulated for another start (another speed's run has another grid) is not
    applied: the first guess is the cold one, bit for bit."""
    track, train, opt, ts, eq, veh, _ = setup
    cold = veh.first_guess()
    other = VehicleSide(train, eq, SPEED, opt, x_front0_m=veh.x_front0 - 1.0, model=veh.model)
    other.first_guess()
    warm = other.warm_start()
    again = veh.first_guess(warm)
    assert not veh.warm_started
    assert np.array_equal(again.force_n, cold.force_n)
    assert math.isnan(veh.change)
