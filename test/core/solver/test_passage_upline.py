"""The dynamic passage on the Up line (core/solver/passage.py ``line="up"``)."""

from __future__ import annotations

import numpy as np
import pytest

from crossover_twin.core.calibration.dynamic_check import surrogate_vs_dynamic
from crossover_twin.core.excitation import SandCGeometry, grid
from crossover_twin.core.layout import Bearer, RailSpec, SiteLayout, TrackParams
from crossover_twin.core.solver.passage import (
    SANDC_FEATURES,
    PassageOptions,
    passage_track,
    running_rails_of,
    simulate_passage,
    site_excitation_for,
)
from crossover_twin.core.track.assembly import build_track
from crossover_twin.core.vehicle import build_train
from crossover_twin.errors import ConfigError
from crossover_twin.io.site import load_site
from crossover_twin.io.vehicles import get_consist

UP_Y = 3.4


def _two_lines(n: int = 40, spacing: float = 0.65) -> SiteLayout:
    """Two plain lines, the Up line the Down line mirrored about y = UP_Y / 2 (cess outwards on
    both), each on its own sleepers."""
    p = TrackParams()
    h = p.rail_y_half
    rails = tuple(RailSpec(f"{ln}_{side}", ln, side, running=True) for ln in ("down", "up")
                  for side in ("cess", "6ft"))
    down = tuple(Bearer("down", i, i * spacing, -1.3, 1.3, "sleeper", "none",
                        (("down_cess", -h), ("down_6ft", h))) for i in range(n))
    up = tuple(Bearer("up", i, i * spacing, UP_Y - 1.3, UP_Y + 1.3, "sleeper", "none",
                      (("up_6ft", UP_Y - h), ("up_cess", UP_Y + h))) for i in range(n))
    return SiteLayout("two_lines", rails, down + up, p, (("down", 0.0), ("up", UP_Y)))


def test_running_rails_of_each_line_and_a_line_without_rails_is_refused() -> None:
    track = build_track(_two_lines(12))
    assert running_rails_of(track, "down") == ("down_cess", "down_6ft")
    assert running_rails_of(track, "up") == ("up_cess", "up_6ft")
    with pytest.raises(ConfigError, match=r"^passage line = 'left' .*down, up"):
        running_rails_of(track, "left")
    plain = build_track(load_site("plain"))
    with pytest.raises(ConfigError, match=r"^running rails of the up line = .*up_cess"):
        running_rails_of(plain, "up")


def test_down_and_up_passages_on_mirrored_lines_give_mirrored_seat_peaks() -> None:
    """The Up line is the Down line mirrored: an Up passage moves the Up seats exactly as a Down
    passage moves the Down seats (to round-off), and leaves the other line's sleepers at rest."""
    track = build_track(_two_lines(), elements_per_span=2)
    train = build_train(get_consist("manchester"))
    opt = PassageOptions(record_every=2)
    res = {ln: simulate_passage(track, train, 40.0, options=opt, line=ln) for ln in ("down", "up")}
    keys = [(b, s) for b in range(5, 35) for s in ("cess", "6ft")]
    dn = np.array([res["down"].seat_peak("down", b, s) - res["down"].static_seat[res["down"].seat_keys.index(
        ("down", b, s))] for b, s in keys])
    up = np.array([res["up"].seat_peak("up", b, s) - res["up"].static_seat[res["up"].seat_keys.index(
        ("up", b, s))] for b, s in keys])
    assert float(dn.min()) > 0.3e-3  # the train loads the sleepers
    np.testing.assert_allclose(up, dn, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(res["up"].peak_contact, res["down"].peak_contact, rtol=1e-9)
    # the other line's sleepers stay at their static position
    other = [res["up"].seat_keys.index(("down", b, s)) for b, s in keys]
    moved = res["up"].peak_seat_max[other] - res["up"].static_seat[other]
    assert float(np.max(np.abs(moved))) < 1e-12


def test_a_slow_up_passage_is_the_quasi_static_model_of_an_up_train() -> None:
    """On the default site (Up sleepers and the Up parts of the joined long bearers) a slow
    wheelset on the Up rails gives the quasi-static surrogate's Up-seat peaks; at speed the two
    depart (the check compares two different solvers on the Up line)."""
    track = build_track(load_site("default"), elements_per_span=2)
    train = build_train(get_consist("wheelset"))
    slow = surrogate_vs_dynamic(track, train, 5.0, line="up")
    assert {k[0] for k in slow.keys} == {"up"} and len(slow.keys) >= 40
    assert any(38 <= k[1] <= 65 for k in slow.keys)  # joined bearers are read
    r = slow.rel_pct(processed=False, min_peak_m=0.1e-3)
    r = r[np.isfinite(r)]
    assert r.size >= 30
    assert abs(float(np.median(r))) < 0.5, np.median(r)
    assert float(np.percentile(np.abs(r), 90)) < 1.5, np.percentile(np.abs(r), 90)
    fast = surrogate_vs_dynamic(track, train, 45.0, line="up")
    assert float(np.nanmedian(fast.rel_pct(processed=False, min_peak_m=0.1e-3))) < -1.0


def test_the_up_nose_is_passed_trailing_the_down_nose_facing() -> None:
    """The Up line's S&C trajectory is the Down one mirrored about the nose tip: the transfer
    point before the tip (an Up train runs from the nose onto the wing rail), the same depth and
    slope change; site_excitation_for puts it at the layout's up_nose on the Up 6ft rail."""
    g = SandCGeometry()
    x = grid(40.0, 60.0, 0.001)
    x_nose = 50.0
    facing = g.crossing(x, x_nose)
    trailing = g.crossing(x, x_nose, trailing=True)
    np.testing.assert_allclose(trailing, g.crossing(2 * x_nose - x, x_nose))
    assert float(x[np.argmax(facing)]) == pytest.approx(x_nose + g.nose_offset_m, abs=2e-3)
    assert float(x[np.argmax(trailing)]) == pytest.approx(x_nose - g.nose_offset_m, abs=2e-3)
    assert float(trailing.max()) == pytest.approx(g.wing_depth_m, rel=1e-3)
    sw = g.switch(x, x_nose, trailing=True)
    assert float(x[sw > 0].max()) <= x_nose - g.switch_offset_m + 1e-9
    track = build_track(load_site("default"))
    assert SANDC_FEATURES["up"][:2] == ("up_switch_toe", "up_nose")
    up = site_excitation_for(track, line="up")
    x_up = float(track.layout.feature("up_nose"))
    i = int(np.argmax(up.eta[1]))
    assert float(up.x[i]) == pytest.approx(x_up - g.nose_offset_m, abs=0.01)
    assert float(np.abs(up.eta[0]).max()) == 0.0  # the cess rail is plain
    down = site_excitation_for(track)
    lay = track.layout
    np.testing.assert_allclose(down.eta[1], g.switch(down.x, lay.feature("switch_toe"))
                               + g.crossing(down.x, lay.feature("nose")), atol=1e-15)


def test_passage_track_for_an_up_passage_keeps_the_running_mesh_on_the_up_rails() -> None:
    lay = load_site("default")
    dn = passage_track(lay)
    up = passage_track(lay, line="up")
    assert up.rails["up_cess"].x.size > dn.rails["up_cess"].x.size
    assert up.rails["down_cess"].x.size == dn.rails["down_cess"].x.size
