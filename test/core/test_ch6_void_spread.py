"""The Fig. 5.21 void spread is defined in metres (core/degradation.py VoidSpread), not in
spring steps: the same void covers the same length of bearer on any chain mesh."""

from __future__ import annotations

import numpy as np
import pytest

from crossover_twin.analysis.validation import track as TV
from crossover_twin.core.degradation import VOID_SPREAD, DegradationState, Void, VoidSpread
from crossover_twin.core.track.assembly import build_track
from crossover_twin.io.site import load_site


def test_profile_levels_in_metres() -> None:
    sp = VoidSpread(body_length=0.6)
    d = np.array([0.0, 0.29, 0.31, 0.89, 0.91, 2.0])
    np.testing.assert_allclose(sp.same_part(3e-3, d), [3e-3, 3e-3, 2.5e-3, 2.5e-3, 0.0, 0.0])
    # a gap smaller than the step leaves nothing on the adjacent bodies (never negative)
    np.testing.assert_allclose(sp.same_part(0.4e-3, d), [0.4e-3, 0.4e-3, 0.0, 0.0, 0.0, 0.0])
    assert sp.reach() == pytest.approx(0.9)
    assert VOID_SPREAD.body_length == pytest.approx(6.0 / 10)  # thesis bearer 38: 10 bodies, 6 m


def _gapped_length(m, line: str, bearer: int) -> float:  # type: ignore[no-untyped-def]
    """Length (m) of bearer part with a gap: the springs' share of their side times the side length
    (the springs of a part tile it, so this is the measure of the gapped set)."""
    s = m.supports
    sel = (s.line == line) & (s.bearer == bearer) & (s.gap > 0)
    lay = m.layout
    b = lay.bearer(line, bearer)
    yc = lay.centre_y(line)
    side_len = {"cess": yc - b.y_min, "6ft": b.y_max - yc} if line == "down" else {
        "cess": b.y_max - yc, "6ft": yc - b.y_min}
    return float(sum(m.basis.frac[i] * side_len[str(s.side[i])] for i in np.nonzero(sel)[0]))


@pytest.mark.parametrize("support", ["nodes", "gauss"])
def test_void_covers_the_same_metres_on_any_chain(support: str) -> None:
    site = load_site("default")
    void = DegradationState(voids=(Void("down", 47, "6ft", 3e-3),))
    lengths = []
    for seg in (0.4, 0.2, 0.1, 0.05):
        m = build_track(site, bearer_max_segment=seg, bearer_support=support).with_degradation(void)
        lengths.append(_gapped_length(m, "down", 47) + _gapped_length(m, "up", 47))
    # the continuous extent: rail at 0.753, 0.9 m either way, cut by the cess end / the collar at
    # 1.3 m on the Down part, then one 0.6 m body on the Up part: (1.3 − (0.753 − 0.9)) + 0.6
    exact = (1.3 - (0.753 - 0.9)) + 0.6
    assert lengths[-1] == pytest.approx(exact, abs=0.05)
    # refining the chain converges to it (the old spring-step spread halved with each halving)
    errs = [abs(v - exact) for v in lengths]
    assert errs[-1] <= errs[0] + 1e-12
    assert max(lengths) / min(lengths) < 1.3


def test_fig523_static_increase_converges_with_the_chain() -> None:
    inc = {}
    for seg in (0.2, 0.1, 0.05):
        c, s6, _ = TV._void_increase(TV._single_bearer(True, seg=seg, support="gauss"))
        inc[seg] = (c, s6)
    # 6ft rail seat: successive refinements agree within 2 % (cess, a small number: 0.03 mm)
    assert inc[0.1][1] == pytest.approx(inc[0.05][1], rel=0.02)
    assert inc[0.2][1] == pytest.approx(inc[0.05][1], rel=0.03)
    assert abs(inc[0.1][0] - inc[0.05][0]) < 3e-5
    assert 0 < inc[0.05][0] < inc[0.05][1] < 2.5e-3


def test_collar_crossing_only_when_the_collar_is_inside_the_void() -> None:
    site = load_site("default")
    m = build_track(site)
    s = m.supports
    # bearer 45: collar 1.3 m, 0.547 m from the 6ft rail, inside the 0.9 m reach -> crosses
    d45 = m.with_degradation(DegradationState(voids=(Void("down", 45, "6ft", 3e-3),)))
    up45 = (s.line == "up") & (s.bearer == 45)
    assert np.any(d45.supports.gap[up45] > 0)
    assert d45.supports.gap[up45].max() == pytest.approx(2e-3)
    # a bearer whose collar lies beyond the reach: no gap on its Up part
    reach = VOID_SPREAD.reach() + 0.05
    far = [b for b in site.joints() if abs(site.bearer("down", b).joint_y - 0.753) > reach]
    assert far, "the default site has collars far from the Down 6ft rail"
    b = far[0]
    dfar = m.with_degradation(DegradationState(voids=(Void("down", b, "6ft", 3e-3),)))
    assert not np.any(dfar.supports.gap[(s.line == "up") & (s.bearer == b)] > 0)
    # a 1 mm void has nothing left to give across the collar (gap − 1 mm = 0)
    d1 = m.with_degradation(DegradationState(voids=(Void("down", 45, "6ft", 1e-3),)))
    assert not np.any(d1.supports.gap[up45] > 0)
