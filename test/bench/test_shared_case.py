"""The peers' shared case in bench/shared_case: the committed site file is its generator's 70 m
output, and the case is the one the peers ran (UIC60 on sleepers every 0.65 m, 60.95 kN per
wheel)."""

from __future__ import annotations

import sys

import pytest
from conftest import ROOT

sys.path.insert(0, str(ROOT))
from bench import shared_case as sc  # noqa: E402
from crossover_twin.io.site import load_site  # noqa: E402
from crossover_twin.io.vehicles import get_consist  # noqa: E402


def test_site_file_is_the_generators_70_m_track() -> None:
    assert sc.SITE.read_text(encoding="utf-8") == sc.site_text(70.0)
    lay = load_site(str(sc.SITE))
    xs = sorted(b.x for b in lay.bearers)
    assert len(xs) == 108 and xs[-1] - xs[0] == pytest.approx(107 * 0.65)
    assert {(r.section.name, r.section.I, r.section.mass) for r in lay.rails} == {("60E1", 3.0383e-5, 60.21)}


def test_consist_is_one_wheelset_at_the_peers_wheel_load() -> None:
    c = get_consist(sc.CONSIST, sc.VEHICLES)
    (veh,) = c.vehicles
    assert veh.n_axles() == 1
    assert veh.static_wheel_load_N() == pytest.approx(sc.WHEEL_LOAD_N, rel=1e-4)
