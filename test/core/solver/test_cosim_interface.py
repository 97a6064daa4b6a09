"""The interface residual of the split passage (cosim.interface_residual): zero only when both
halves give every wheel the same rail, blind to a common level, relative to the deflection."""

from __future__ import annotations

import numpy as np
import pytest

from crossover_twin.core.solver.cosim import interface_residual


def _bowl() -> np.ndarray:
    t = np.linspace(0.0, 1.0, 200)[:, None]
    return 1e-3 * np.exp(-((t - np.array([0.3, 0.5, 0.7])) / 0.1) ** 2)


def test_identical_rails_give_zero() -> None:
    w = _bowl()
    assert interface_residual(w, w.copy()) == 0.0


def test_a_common_level_changes_nothing() -> None:
    w = _bowl()
    assert interface_residual(w, w + 2e-4) == pytest.approx(0.0, abs=1e-12)


def test_one_wheel_off_by_one_percent_reads_one_percent() -> None:
    w = _bowl()
    s = w.copy()
    s[:, 1] -= 0.01 * float(np.abs(w).max()) * np.sin(np.linspace(0.0, np.pi, w.shape[0]))
    assert interface_residual(w, s) == pytest.approx(0.01, rel=1e-3)


def test_track_kernel_equals_the_contact_set_step_with_voids(monkeypatch: pytest.MonkeyPatch) -> None:
    """TrackSide.respond steps in a numba kernel while the contact set holds and hands a step
    that changes it to the contact-set iteration; the result equals running that iteration on
    every step (voided bearers at the nose: the springs close and reopen under the wheels)."""
    from crossover_twin.core.degradation import DegradationState, Void
    from crossover_twin.core.solver import _cosim_kernels
    from crossover_twin.core.solver.cosim import CosimOptions, TrackSide, VehicleSide
    from crossover_twin.core.track.assembly import build_track
    from crossover_twin.core.vehicle import Consist, VehicleParams, build_train
    from crossover_twin.nodes.track_simulator import site_layout

    voids = DegradationState(voids=tuple(Void("down", b, "6ft", 1e-3) for b in (45, 47, 48, 49)))
    track = build_track(site_layout("default", 30.0, 60.0)).with_degradation(voids)
    train = build_train(Consist("one", (VehicleParams(),)))
    opt = CosimOptions(dt_s=2e-4, record_every=5)
    ts = TrackSide(track, opt)
    forces = VehicleSide(train, ts.composite_stiffness().equivalent(), 40.0, opt).first_guess()
    fast = ts.respond(forces)
    assert fast.n_active_set_changes > 0

    def every_step(k: int, *args: object) -> int:
        return k  # hand every step to the contact-set iteration

    monkeypatch.setattr(_cosim_kernels, "track_steps_nb", every_step)
    slow = TrackSide(track, opt).respond(forces)
    assert slow.n_active_set_changes == fast.n_active_set_changes
    scale = float(np.abs(slow.rail_deflection_m).max())
    assert np.abs(fast.rail_deflection_m - slow.rail_deflection_m).max() < 1e-9 * scale
    assert np.abs(fast.seat_displacement_m - slow.seat_displacement_m).max() < 1e-9 * scale
