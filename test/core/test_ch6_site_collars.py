"""Where the default site's collars (Down–Up joints) sit: thesis §4.2.2, §4.4.2, §6.4.1, §6.4.2."""

from __future__ import annotations

import pytest

from crossover_twin.io.site import load_site


def test_collars_of_38_to_49_at_1_3_m_and_all_between_the_diverging_rails() -> None:
    site = load_site("default")
    joints = site.joints()
    assert joints == list(range(38, 66))
    for n in joints:
        dn, up = site.bearer("down", n), site.bearer("up", n)
        jy = dn.joint_y
        assert jy is not None and up.joint_y == pytest.approx(jy)
        # the parts meet at the collar: Down part ends there, Up part starts there (total 6 m)
        assert dn.y_max == pytest.approx(jy) and up.y_min == pytest.approx(jy)
        assert dn.length + up.length == pytest.approx(6.0, abs=1e-3)
        if n <= 49:  # §6.4.2 (nose bearer: "connection at 1.3 m"), one body layout for 38-49 (§4.4.2)
            assert jy == pytest.approx(1.3)
            assert dn.y_centre == pytest.approx(0.0)  # §6.4.1: centred on the Down track
        # "between the rails of the diverging route" (§4.2.2), and never under a rail seat
        left = [y for r, y in dn.seats if r.startswith("div_left")]
        right = [y for r, y in up.seats if r.startswith("div_right")]
        if left:
            assert max(left) < jy
        if right:
            assert jy < min(right)
        seats = [y for _, y in dn.seats + up.seats]
        assert min(abs(y - jy) for y in seats) > 0.1
