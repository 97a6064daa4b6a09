"""Dynamic correction of the quasi-static surrogate (core/calibration/dynamic_correction.py)."""

from __future__ import annotations

import numpy as np

from crossover_twin.core.calibration.data import Measurements, PassageInfo, SensorRecord
from crossover_twin.core.calibration.dynamic_correction import (
    DynamicFactors,
    LineFactors,
    choose_dynamic,
    dynamic_factors,
    passage_factors,
    speed_grid,
)
from crossover_twin.core.calibration.forward import (
    AxleTrain,
    QuasiStaticSurrogate,
    intercity_train,
    processed_peaks,
)
from crossover_twin.core.calibration.problem import CalibrationProblem
from crossover_twin.core.diagnosis.hidden import crop_for
from crossover_twin.core.layout import Bearer, RailSpec, SiteLayout, TrackParams, plain_layout
from crossover_twin.core.track.assembly import build_track
from crossover_twin.io.site import load_site
from crossover_twin.io.vehicles import site_traffic_consist


def test_speed_grid_covers_the_speeds_at_most_a_step_apart() -> None:
    g = speed_grid([41.0, 35.0, 55.0])
    assert g[0] == 35.0 and g[-1] == 55.0 and np.all(np.diff(g) <= 7.5 + 1e-12)
    assert list(speed_grid([40.0, 40.0])) == [40.0]
    df = DynamicFactors(np.array([35.0, 45.0]), np.array([[1.0, 1.2], [1.0, 1.0]]), 0.0)
    np.testing.assert_allclose(df.at(40.0), [1.1, 1.0])
    np.testing.assert_allclose(df.at(60.0), [1.2, 1.0])  # constant beyond the grid
    pf = passage_factors(df, [40.0, 40.0], ["down", "up"])
    np.testing.assert_allclose(pf, [[1.1, 1.0], [1.0, 1.0]])
    up = DynamicFactors(np.array([40.0]), np.array([[0.9], [1.5]]), 1.0, "up")
    both = LineFactors({"up": up, "down": df})
    np.testing.assert_allclose(passage_factors(both, [40.0, 40.0, 60.0], ["down", "up", "down"]),
                               [[1.1, 0.9, 1.2], [1.0, 1.5, 1.0]])
    assert both.lines == ["down", "up"] and list(both.speeds) == [35.0, 45.0, 40.0]
    assert both.factor.shape == (2, 3) and both.cpu_s == 1.0
    assert both.said() == "down at 35.0, 45.0 m/s; up at 40.0 m/s"


def _two_lines(n: int) -> SiteLayout:
    """Two plain lines on their own sleepers, the Up line the Down line mirrored (cess outwards)."""
    p = TrackParams()
    h, yu = p.rail_y_half, 3.4
    rails = tuple(RailSpec(f"{ln}_{sd}", ln, sd, running=True)
                  for ln in ("down", "up") for sd in ("cess", "6ft"))
    down = tuple(Bearer("down", i, 0.65 * i, -1.3, 1.3, "sleeper", "none",
                        (("down_cess", -h), ("down_6ft", h))) for i in range(n))
    up = tuple(Bearer("up", i, 0.65 * i, yu - 1.3, yu + 1.3, "sleeper", "none",
                      (("up_6ft", yu - h), ("up_cess", yu + h))) for i in range(n))
    bearers = down + up
    return SiteLayout("two_lines", rails, bearers, p, (("down", 0.0), ("up", yu)))


def test_up_factors_are_one_in_the_slow_limit_and_show_the_up_nose_impact_at_speed() -> None:
    """As the Down factors: a slow Up train on plain track is quasi-static; at 45 m/s over the
    crossover the Up 6ft side of the bearers under the Up nose moves more than the quasi-static
    model of the Up train says, the Up cess side away from it hardly."""
    train = intercity_train(0)
    consist = site_traffic_consist(0, train.name)
    plain = build_track(_two_lines(50))
    rows = np.array([plain.seat_info.index("up", b, s) for b in range(18, 33) for s in ("cess", "6ft")])
    slow = dynamic_factors(plain, rows, train, consist, [15.0], sandc=False, line="up")
    assert slow.line == "up"
    assert abs(float(np.median(slow.factor)) - 1.0) < 0.03, slow.factor.ravel()
    lay = load_site("default")
    crop = build_track(crop_for(lay, (40, 62)))
    x_nose = float(lay.feature("up_nose"))
    under = sorted(crop.layout.bearers_of("up"), key=lambda b: abs(b.x - x_nose))[:3]
    nose = [("up", b.number, "6ft") for b in under]
    far = [("up", b, "cess") for b in (43, 44)]
    rows = np.array([crop.seat_info.index(*k) for k in nose + far])
    fast = dynamic_factors(crop, rows, train, consist, [45.0], line="up")
    assert float(np.max(fast.factor[:3, 0])) > 1.2, fast.factor.ravel()
    assert np.all(np.abs(fast.factor[3:, 0] - 1.0) < 0.15), fast.factor.ravel()


def test_factors_are_one_in_the_slow_limit_and_show_the_nose_impact_at_speed() -> None:
    """A slow train is quasi-static (factors ≈ 1 on plain track); at 45 m/s over the crossing
    the nose bearers' 6ft side moves more than the quasi-static model says (impact loads)."""
    train = intercity_train(0)
    consist = site_traffic_consist(0, train.name)
    plain = build_track(plain_layout(n_sleepers=50))
    rows = np.array([plain.seat_info.index("down", b, s) for b in range(18, 33) for s in ("cess", "6ft")])
    slow = dynamic_factors(plain, rows, train, consist, [15.0], sandc=False)
    assert abs(float(np.median(slow.factor)) - 1.0) < 0.03, slow.factor.ravel()
    crop = build_track(crop_for(load_site("default"), (40, 56)))
    nose = [("down", b, "6ft") for b in (47, 48, 49)]
    far = [("down", b, "cess") for b in (42, 43)]
    rows = np.array([crop.seat_info.index(*k) for k in nose + far])
    fast = dynamic_factors(crop, rows, train, consist, [45.0])
    assert float(np.max(fast.factor[:3, 0])) > 1.2, fast.factor.ravel()
    assert np.all(np.abs(fast.factor[3:, 0] - 1.0) < 0.15), fast.factor.ravel()


def test_problem_scales_predictions_and_jacobian_by_the_factors() -> None:
    m = build_track(plain_layout(n_sleepers=30))
    train = AxleTrain("bogie2", (0.0, 2.6, 16.0, 18.6), (100e3,) * 4)
    places = [("down", b, s) for b in range(10, 20) for s in ("cess", "6ft")]
    rows = np.array([m.seat_info.index(*p) for p in places])
    y = processed_peaks(QuasiStaticSurrogate(m, rows, dx=0.1).sweep(train), 40.0)
    n = len(places)
    meas = Measurements(tuple(SensorRecord(f"s{i}", *p) for i, p in enumerate(places)),
                        (PassageInfo(0, 40.0, train.name),), y[:, None], np.full((n, 1), np.nan),
                        np.zeros((n, 1)), tuple(() for _ in places))
    plain = CalibrationProblem(m, meas, {train.name: train})
    scaled = CalibrationProblem(m, meas, {train.name: train})
    f = np.linspace(0.9, 1.3, n)[:, None]
    scaled.dyn_factor = f
    th = plain.theta_initial()
    a, b = plain.evaluate(th, jac=True), scaled.evaluate(th, jac=True)
    np.testing.assert_allclose(b.pred, a.pred * f[:, 0], rtol=1e-12)
    np.testing.assert_allclose(b.jac, a.jac * f, rtol=1e-10, atol=1e-18)


def test_the_data_choose_the_dynamic_correction() -> None:
    """``--dynamic auto``: on peaks that carry the dynamic factors (as a real train's do) the
    corrected baseline fits better and the factors are kept; on peaks of the quasi-static model
    itself they are left off (the factors would be an error of their own)."""
    crop = build_track(crop_for(load_site("default"), (40, 56)))
    train = intercity_train(2)
    consist = site_traffic_consist(2, train.name)
    places = [("down", b, s) for b in range(42, 55) for s in ("cess", "6ft")]
    rows = np.array([crop.seat_info.index(*p) for p in places])
    speeds = (40.0, 40.0, 40.0)
    qs = processed_peaks(QuasiStaticSurrogate(crop, rows, dx=0.1).sweep(train), speeds[0])
    factor = dynamic_factors(crop, rows, train, consist, [speeds[0]]).factor[:, 0]
    n = len(places)

    def problem(peaks: np.ndarray) -> CalibrationProblem:
        meas = Measurements(
            tuple(SensorRecord(f"s{i}", *p) for i, p in enumerate(places)),
            tuple(PassageInfo(k, v, train.name) for k, v in enumerate(speeds)),
            np.repeat(peaks[:, None], len(speeds), axis=1), np.full((n, len(speeds)), np.nan),
            np.zeros((n, len(speeds))), tuple(() for _ in places))
        return CalibrationProblem(crop, meas, {train.name: train})

    dyn = problem(qs * factor)
    chosen = choose_dynamic(dyn, train, consist, 10.0)
    assert chosen is not None and chosen.applied, chosen
    assert chosen.misfit_static - chosen.misfit_dynamic > 10.0
    assert dyn.dyn_factor is not None
    static = problem(qs)
    chosen = choose_dynamic(static, train, consist, 10.0)
    assert chosen is not None and not chosen.applied, chosen
    assert static.dyn_factor is None
