"""``core/contact.py``: the Hertz constant, set in one place, reaches every path that uses it.

The constant C_H is computed by :meth:`HertzContact.c_h` and passed at run time to the law
(``core/laws.py``) by the static equilibrium of the train, the coupled passage and the
calibrator's dynamic check; it is never a numba compile-time constant, so a cached kernel
cannot hide a change. One softer :class:`HertzContact` must move all three.
"""

from __future__ import annotations

import numpy as np
import pytest

from crossover_twin.core.calibration.dynamic_check import surrogate_vs_dynamic
from crossover_twin.core.contact import STEEL_E_PA, HertzContact
from crossover_twin.core.solver.passage import PassageOptions, simulate_passage
from crossover_twin.core.track.assembly import build_track
from crossover_twin.core.vehicle import build_train, static_on_rigid_rails
from crossover_twin.io.site import load_site
from crossover_twin.io.vehicles import get_consist

SOFT = HertzContact(E_Pa=STEEL_E_PA / 4.0)
"""C_H / 4: E* enters C_H linearly (Hertz, Johnson §4.2)."""


def test_c_h_is_linear_in_the_modulus() -> None:
    assert SOFT.c_h() == pytest.approx(HertzContact().c_h() / 4.0, rel=1e-9)


def test_one_hertz_constant_moves_the_static_the_passage_and_the_calibration() -> None:
    track = build_track(load_site("plain"), elements_per_span=2)
    train = build_train(get_consist("wheelset"))
    base, soft = HertzContact(), SOFT

    # static: the wheels sit deeper by (C / C_soft)^(2/3) = 4^(2/3) under the same load
    d = {c: train.wheel_g @ static_on_rigid_rails(train, c.c_h()) for c in (base, soft)}
    np.testing.assert_allclose(d[soft] / d[base], 4.0 ** (2.0 / 3.0), rtol=1e-6)

    # passage: the same static wheel loads, another contact-force history
    run = {c: simulate_passage(track, train, 45.0, options=PassageOptions(contact=c, x_end_m=25.0))
           for c in (base, soft)}
    np.testing.assert_allclose(run[soft].static_wheel_load_N, run[base].static_wheel_load_N, rtol=1e-9)
    dP = np.abs(run[soft].contact_force.astype(float) - run[base].contact_force.astype(float)).max()
    assert dP > 1e-3 * float(run[base].static_wheel_load_N.max())

    # calibration: the dynamic check's passage peaks move; its quasi-static surrogate (no Hertz
    # spring: rigid wheel loads, the same to round-off) does not
    chk = {c: surrogate_vs_dynamic(track, train, 45.0, options=PassageOptions(contact=c))
           for c in (base, soft)}
    np.testing.assert_allclose(chk[soft].raw_surrogate, chk[base].raw_surrogate, rtol=1e-12)
    moved = np.abs(chk[soft].raw_dynamic / chk[base].raw_dynamic - 1.0)
    assert float(np.nanmax(moved)) > 1e-4
