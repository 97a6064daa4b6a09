"""The surrogate-vs-dynamic check (core/calibration/dynamic_check.py)."""

from __future__ import annotations

import numpy as np

from crossover_twin.core.calibration.dynamic_check import axle_train_of, surrogate_vs_dynamic
from crossover_twin.core.track.assembly import build_track
from crossover_twin.core.vehicle import build_train
from crossover_twin.io.site import load_site
from crossover_twin.io.vehicles import get_consist


def test_axle_train_sums_the_two_wheels_of_each_wheelset() -> None:
    at = axle_train_of(np.array([1.5, 1.5, 4.0, 4.0]), np.array([50e3, 52e3, 49e3, 51e3]), "t")
    assert at.offsets == (0.0, 2.5)
    assert at.axle_loads == (102e3, 100e3)


def test_surrogate_equals_the_dynamic_passage_at_low_speed_and_departs_at_speed() -> None:
    """A slow wheelset is quasi-static: both models give the same bearer peaks (raw); at 45 m/s
    the dynamic peaks are larger (sleeper-passing excitation and track inertia), so the check
    must see a difference there — otherwise it would not be comparing two different solvers."""
    track = build_track(load_site("plain"), elements_per_span=2)
    train = build_train(get_consist("wheelset"))
    slow = surrogate_vs_dynamic(track, train, 5.0)
    r = slow.rel_pct(processed=False, min_peak_m=0.1e-3)
    r = r[np.isfinite(r)]
    assert r.size >= 10
    assert abs(float(np.median(r))) < 0.5, np.median(r)
    assert float(np.percentile(np.abs(r), 90)) < 1.5
    fast = surrogate_vs_dynamic(track, train, 45.0)
    rf = fast.rel_pct(processed=False, min_peak_m=0.1e-3)
    assert float(np.nanmedian(rf)) < -1.0  # surrogate below the dynamic peaks
    assert sum(slow.train.axle_loads) == sum(fast.train.axle_loads) > 0
