"""vehicle_contact's warm start (no ROS graph): which earlier passage's end a new passage starts
from — the same consist at the same speed; with its forces only on the same TrackState
revision (then a repeated passage converges on its first guess), else its correction alone."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from crossover_twin.core.solver.cosim import WarmStart
from crossover_twin.nodes.vehicle_contact import VehicleContact


def _node(revision: int) -> SimpleNamespace:
    warm = WarmStart(-30.0, np.full((8, 5), 1e-4), np.full((7, 8), 6e4))
    return SimpleNamespace(revision=revision, _warm={("manchester", 40.0): (2, warm)})


def test_same_consist_speed_and_revision_gives_correction_and_forces() -> None:
    got = VehicleContact._warm_for(_node(2), {"consist": "manchester", "speed_m_s": 40.0})  # type: ignore[arg-type]
    assert got is not None and got.force_n is not None
    assert np.array_equal(got.correction_m, np.full((8, 5), 1e-4))


def test_a_new_revision_keeps_the_correction_without_the_forces() -> None:
    got = VehicleContact._warm_for(_node(3), {"consist": "manchester", "speed_m_s": 40.0})  # type: ignore[arg-type]
    assert got is not None and got.force_n is None
    assert np.array_equal(got.correction_m, np.full((8, 5), 1e-4))


def test_another_speed_or_consist_starts_cold() -> None:
    node = _node(2)
    assert VehicleContact._warm_for(node, {"consist": "manchester", "speed_m_s": 45.0}) is None  # type: ignore[arg-type]
    assert VehicleContact._warm_for(node, {"consist": "mk4", "speed_m_s": 40.0}) is None  # type: ignore[arg-type]
