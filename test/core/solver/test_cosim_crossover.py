"""The split (co-simulated) passage on the CROSSOVER part of the default site against the fused
solver (peak bearer displacement within 2 %, peak contact force within 5 %).

The default site cropped to x = 30–60 m (long bearers 38–65, collars, the crossing nose at
49.1 m, the Up line on the long bearers; 1862 DOF), one Manchester car at 40 m/s, dt = 0.2 ms,
no S&C geometry excitation (with it: test_cosim_sandc.py). The iteration converges because
the correction is set, not accumulated, its grid covers the leading wheels' run-out (no step
under them) and its sleeper-passing part is not fed back through the stiff contact next to the
wheel-on-track resonance. The full-site numbers are in bench/bench_twin.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from crossover_twin.core.solver.cosim import CosimOptions, TrackSide, VehicleSide, cosimulate
from crossover_twin.core.solver.passage import PassageOptions, simulate_passage
from crossover_twin.core.track.assembly import build_track
from crossover_twin.core.vehicle import build_train
from crossover_twin.io.vehicles import get_consist
from crossover_twin.nodes.track_simulator import site_layout

DT = 2e-4
SPEED = 40.0


@pytest.fixture(scope="module")
def crossover():  # type: ignore[no-untyped-def]
    track = build_track(site_layout("default", 30.0, 60.0))
    train = build_train(get_consist("manchester"))
    opt = CosimOptions(dt_s=DT, record_every=5)
    ts = TrackSide(track, opt)
    eq = ts.composite_stiffness().equivalent()
    res = cosimulate(track, train, SPEED, opt, equivalent=eq, track_side=ts)
    veh = VehicleSide(train, eq, SPEED, opt, model=track)  # the split run's start and end only
    fused = simulate_passage(track, train, SPEED, options=PassageOptions(
        dt_s=DT, record_every=5, x_start_m=veh.x_front0, x_end_m=veh.x_end))
    return track, res, fused, veh


def test_crossover_has_the_features_that_broke_the_plain_equivalent(crossover) -> None:  # type: ignore[no-untyped-def]
    track = crossover[0]
    kinds = {b.kind for b in track.layout.bearers}
    assert "long" in kinds
    assert {b.line for b in track.layout.bearers} == {"down", "up"}


def test_split_passage_converges_on_the_crossover(crossover) -> None:  # type: ignore[no-untyped-def]
    _, res, _, _ = crossover
    assert res.converged, res.residuals
    assert res.residuals[-1] < 0.01
    assert res.iterations <= 4


def test_split_passage_agrees_with_fused_on_the_crossover(crossover) -> None:  # type: ignore[no-untyped-def]
    track, res, fused, veh = crossover
    w_f, w_c = float(fused.seat_displacement.max()), float(res.response.seat_displacement_m.max())
    p_f, p_c = float(fused.contact_force.max()), float(res.forces.force_n.max())
    assert abs(w_c / w_f - 1.0) < 0.02, (w_c, w_f)
    assert abs(p_c / p_f - 1.0) < 0.05, (p_c, p_f)
    # the same, with the wheels on the crossover part only (x 31.3-58.6 m: away from the
    # run-in transient, which both share)
    k = np.arange(res.forces.n_samples)[:, None]
    xw = veh.wheel_x0[None, :] + SPEED * DT * k
    inside = (xw > 31.3) & (xw < 58.6)
    pin_f = float(np.where(inside, fused.contact_force, 0.0).max())
    pin_c = float(np.where(inside, res.forces.force_n, 0.0).max())
    assert abs(pin_c / pin_f - 1.0) < 0.05, (pin_c, pin_f)
    # and seat by seat: every seat's peak within 5 % of the largest peak
    per_seat = np.abs(res.response.seat_displacement_m.max(axis=0) - fused.seat_displacement.max(axis=0))
    assert float(per_seat.max()) < 0.05 * w_f


def test_reported_residual_is_the_interface_mismatch(crossover) -> None:  # type: ignore[no-untyped-def]
    """The residual says how far the two halves disagree under the wheels: the detailed rail
    deflection for the result's forces against the rail the wheels ran on in the vehicle side.
    The per-rail correction leaves a floor, so it is not zero; the force change between the
    last two iterates can be (IQN-ILS reaches the per-rail fixed point in two updates)."""
    _, res, _, _ = crossover
    w, s = res.response.rail_deflection_m, res.vehicle_rail_m
    e = w - s
    e -= e[0].mean()
    real = float(np.abs(e).max() / np.abs(w - w[0].mean()).max())
    assert real > 1e-4
    assert res.forces.residual == pytest.approx(real, rel=1e-9)
    assert res.residuals[-1] == pytest.approx(real, rel=1e-9)
    assert len(res.residuals) == res.iterations + 1
    if res.converged:
        assert real < CosimOptions().tolerance
        assert res.force_changes[-1] < CosimOptions().tolerance


def test_converged_split_agrees_with_fused_under_the_wheels(crossover) -> None:  # type: ignore[no-untyped-def]
    """Converged means agreement to the tolerance at the interface: the detailed track's rail
    deflection under the wheels against the fused solver's, and every seat's peak bearer
    displacement, within 1 % of the deflection."""
    _, res, fused, _ = crossover
    tol = CosimOptions().tolerance
    assert res.converged
    w_c = res.response.rail_deflection_m
    w_f = np.asarray(fused.rail_deflection, dtype=np.float64)
    scale = float(np.abs(w_f - w_f[0].mean()).max())
    assert float(np.abs(w_c - w_f).max()) < tol * scale
    per_seat = np.abs(res.response.seat_displacement_m.max(axis=0) - fused.seat_displacement.max(axis=0))
    assert float(per_seat.max()) < tol * float(fused.seat_displacement.max())
