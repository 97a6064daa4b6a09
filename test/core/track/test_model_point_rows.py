"""TrackModel.point_rows / sensor_points: a logger read where it is glued on its bearer.

The long-bearer reference is the closed-form beam on a Winkler foundation of
:mod:`crossover_twin.analysis.validation.bearer_reading` (independent of the finite elements).
"""

from __future__ import annotations

import numpy as np
import pytest

from crossover_twin.analysis.validation.bearer_reading import bearer_reading, lone_long_bearer
from crossover_twin.core.sensors.layout import SensorSpec
from crossover_twin.core.solver.static import StaticSolver
from crossover_twin.core.track.assembly import build_track
from crossover_twin.errors import ConfigError
from crossover_twin.io.site import load_site


@pytest.mark.parametrize("seg", [0.4, 0.05])
@pytest.mark.parametrize("share_6ft", [1.0, 0.2])
def test_long_bearer_reading_matches_beam_on_winkler(seg: float, share_6ft: float) -> None:
    _, lay = lone_long_bearer(seg)
    b = lay.bearer("down", 38)
    h = lay.params.rail_y_half
    # sensor places: the ends, 0.15 m in from them, between nodes, under the rails
    y_out = np.array([b.y_min, b.y_min + 0.15, -0.4, 0.0, 0.31, h, b.y_max - 0.15, b.y_max])
    got, ref, straight = bearer_reading(seg, share_6ft, y_out)
    scale = float(np.max(np.abs(ref)))
    # the chain carries the bed on discrete springs: it converges to the continuous foundation
    tol = 0.04 if seg > 0.1 else 0.003
    np.testing.assert_allclose(got, ref, atol=tol * scale, rtol=0.0)
    # the check discriminates: a straight bearer through the two rail seats misses the beam
    assert np.max(np.abs(straight - ref)) > 2 * tol * scale


def test_rigid_sleeper_reads_vertical_and_roll() -> None:
    m = build_track(load_site("plain"))
    si = m.seat_info
    i, j = si.index("down", 10, "cess"), si.index("down", 10, "6ft")
    f = m.f_gravity.copy()
    f += 80e3 * m.seat[i].toarray()[0]  # one-sided load: the sleeper rolls
    u = StaticSolver(m).solve(f).u
    wc, w6 = float((m.seat[i] @ u)[0]), float((m.seat[j] @ u)[0])
    b = m.layout.bearer("down", 10)
    y = b.y_min + 0.1
    lin = wc + (w6 - wc) * (y - si.y[i]) / (si.y[j] - si.y[i])
    got = float((m.point_rows([("down", 10, y)]) @ u)[0])
    assert got == pytest.approx(lin, rel=1e-9)
    assert abs(got - wc) > 1e-3 * abs(wc)  # the roll is taken in


def test_point_rows_at_the_seats_are_the_seat_rows() -> None:
    m = build_track(load_site("default"))
    si = m.seat_info
    pts = [(str(a), int(b), float(y)) for a, b, y in zip(si.line, si.bearer, si.y, strict=True)]
    rows = m.point_rows(pts)
    assert abs(rows - m.seat).max() < 1e-12


def test_sensor_off_its_bearer_is_one_line() -> None:
    m = build_track(load_site("default"))
    s = SensorSpec("D045_6ft", "down", 45, "6ft", 1.9)
    with pytest.raises(ConfigError) as e:
        m.sensor_points([s])
    msg = str(e.value)
    assert "\n" not in msg
    assert "D045_6ft" in msg and "lateral_offset_m" in msg and "1.9" in msg and "-1.300 to 1.300" in msg


def test_calibration_refuses_a_sensor_off_its_bearer() -> None:
    from crossover_twin.core.calibration.data import Measurements, PassageInfo, SensorRecord
    from crossover_twin.core.calibration.forward import intercity_train
    from crossover_twin.core.calibration.problem import CalibrationProblem

    m = build_track(load_site("plain"))
    train = intercity_train(1)
    one = np.full((1, 1), 1e-3)
    meas = Measurements((SensorRecord("D010_cess", "down", 10, "cess", -2.0),),
                        (PassageInfo(0, 40.0, train.name),), one, one * np.nan, one * 0.0, ((),))
    with pytest.raises(ConfigError, match=r"D010_cess: lateral_offset_m = -2\.0 is not allowed"):
        CalibrationProblem(m, meas, {train.name: train})


def test_validation_case_passes() -> None:
    from crossover_twin.analysis.validation.bearer_reading import long_bearer_offset

    checks = long_bearer_offset()
    assert len(checks) == 2 and all(c.passed for c in checks), [(c.name, c.value) for c in checks]
