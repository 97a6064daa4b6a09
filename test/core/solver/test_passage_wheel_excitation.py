"""The per-wheel form of the excitation (``Excitation.per_wheel``): each wheel reads its own row.

Plain track (20 sleepers), one Manchester car at 40 m/s, dt = 0.2 ms, a weld dip on the 6ft
rail. A per-wheel table whose row j is the rail row wheel j runs on must give the per-rail
passage bit for bit (the two forms only choose the row a wheel reads); a dip given to one wheel
alone must change that wheel's force at the dip and leave the other wheels of its rail, which
pass the same x later, without it.
"""

from __future__ import annotations

import numpy as np
import pytest

from crossover_twin.core.excitation import make_wheel_excitation, site_excitation, weld_dip
from crossover_twin.core.layout import plain_layout
from crossover_twin.core.solver.passage import PassageOptions, simulate_passage
from crossover_twin.core.track.assembly import build_track
from crossover_twin.core.vehicle import Consist, VehicleParams, build_train
from crossover_twin.errors import ConfigError

DT = 2e-4
SPEED = 40.0
X_WELD = 6.5


@pytest.fixture(scope="module")
def plain():  # type: ignore[no-untyped-def]
    track = build_track(plain_layout(n_sleepers=20))
    train = build_train(Consist("one", (VehicleParams(),)))
    opt = PassageOptions(dt_s=DT, record_every=5)
    x_hi = float(track.layout.bearers[-1].x) + float(train.wheel_offset_m.max()) + 2.0
    rail = site_excitation(-30.0, x_hi, welds=((1, X_WELD, 1e-3, 0.3),))
    return track, train, opt, rail


def test_per_wheel_rows_of_the_rails_give_the_per_rail_passage_bit_for_bit(plain) -> None:  # type: ignore[no-untyped-def]
    track, train, opt, rail = plain
    side = np.asarray(train.wheel_side, dtype=np.int64)
    wheel = make_wheel_excitation(rail.x, rail.eta[side])
    a = simulate_passage(track, train, SPEED, excitation=rail, options=opt)
    b = simulate_passage(track, train, SPEED, excitation=wheel, options=opt)
    assert float(np.max(a.contact_force)) > 1.2 * float(np.mean(a.static_wheel_load_N))  # the dip acts
    assert np.array_equal(a.contact_force, b.contact_force)
    assert np.array_equal(a.rail_deflection, b.rail_deflection)
    assert np.array_equal(a.seat_displacement, b.seat_displacement)


def test_a_dip_on_one_wheel_row_is_felt_by_that_wheel_only(plain) -> None:  # type: ignore[no-untyped-def]
    track, train, opt, rail = plain
    side = np.asarray(train.wheel_side, dtype=np.int64)
    smooth = make_wheel_excitation(rail.x, np.zeros((side.size, rail.x.size)))
    lead = int(np.argmin(np.where(side == 1, train.wheel_offset_m, np.inf)))  # leading 6ft wheel
    eta = np.zeros((side.size, rail.x.size))
    eta[lead] = weld_dip(rail.x, X_WELD, 1e-3, 0.3)
    one = make_wheel_excitation(rail.x, eta)
    a = simulate_passage(track, train, SPEED, excitation=smooth, options=opt)
    b = simulate_passage(track, train, SPEED, excitation=one, options=opt)
    xw = a.x_front[:, None] - np.asarray(train.wheel_offset_m)[None, :]
    at_dip = np.abs(xw - X_WELD) < 0.3
    dP = np.abs(b.contact_force - a.contact_force)
    others = [j for j in range(side.size) if side[j] == 1 and j != lead]
    assert float(np.max(np.where(at_dip[:, lead], dP[:, lead], 0.0))) > 5e3  # the impact of the dip
    for j in others:  # the same x, later, without a dip: only the track's ringing reaches them
        assert float(np.max(np.where(at_dip[:, j], dP[:, j], 0.0))) < 0.1 * float(
            np.max(np.where(at_dip[:, lead], dP[:, lead], 0.0)))


def test_per_wheel_table_needs_one_row_per_wheel(plain) -> None:  # type: ignore[no-untyped-def]
    track, train, opt, rail = plain
    bad = make_wheel_excitation(rail.x, np.zeros((3, rail.x.size)))
    with pytest.raises(ConfigError, match="per-wheel rows"):
        simulate_passage(track, train, SPEED, excitation=bad, options=opt)
    with pytest.raises(ConfigError, match="points per wheel"):
        make_wheel_excitation(rail.x, np.zeros((3, rail.x.size - 1)))
