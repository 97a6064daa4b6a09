"""A USP of any kind replaces the layout's on a bearer, whatever kinds the site already has."""

from __future__ import annotations

import numpy as np

from crossover_twin.core.degradation import DegradationState, UspState
from crossover_twin.core.laws import series_stiffness_array
from crossover_twin.core.track.assembly import build_track
from crossover_twin.io.site import load_site


def test_medium_usp_on_a_site_without_one_uses_the_medium_stiffness() -> None:
    lay = load_site("plain")
    base = build_track(lay)
    kinds = set(base.basis.usp.tolist())
    assert "medium" not in kinds  # the case that used to cut "medium" to the basis dtype's width
    b = int(base.supports.bearer[base.supports.line == "down"][len(base.supports.bearer) // 4])
    for kind, k_usp in (("medium", lay.params.usp_medium), ("soft", lay.params.usp_soft)):
        model = base.with_degradation(DegradationState(usp=(UspState("down", b, kind),)))
        m = (model.supports.line == "down") & (model.supports.bearer == b)
        want = series_stiffness_array(base.basis.k_side[m], np.full(int(m.sum()), k_usp))
        # the support springs of that bearer are the trackbed in series with the USP (eq. 4.4)
        k_have = model.supports.k[m]
        k_bare = base.supports.k[m]
        assert np.all(k_have < k_bare)
        np.testing.assert_allclose(k_have / k_bare, want / base.basis.k_side[m], rtol=1e-9)
