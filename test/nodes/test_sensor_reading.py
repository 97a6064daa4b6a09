"""The nodes read each logger where it is glued, as the core does.

Over the crossing of the default site (x 30-60 m, the long bearers 38-60 of both lines), one
logger on every third long-bearer side, 0.15 m in from the bearer end (the campaigns' loggers:
``scenario.sensors_for``). The node path: track_simulator's TrackSide with the sensors' read
points (``TrackModel.sensor_points``) in the split passage the graph runs (``cosimulate``), its
BearerMotion message, and bearer_sensors' choice of reading (``sensor_reading``). The core
reading: the fused ``simulate_passage(read_points=)`` of the same passage. The glued readings
must agree with the core's as well as the split passage's rail seats, or its track side's own
answer at the read points, agree with the fused passage's (the split coupling's own error,
measured in the same run), where the spline through the rail seats (what bearer_sensors used
to emulate) is off by more than a factor of 2 near a long bearer's end.
"""

from __future__ import annotations

import numpy as np
import pytest

from crossover_twin.nodes import conversions as cv
from crossover_twin.nodes.bearer_sensors import sensor_reading

SPEED = 40.0


def _peak(w: np.ndarray) -> float:
    return float(np.max(w) - w[0])


@pytest.fixture(scope="module")
def passage() -> dict:
    from crossover_twin.core.scenario import sensors_for
    from crossover_twin.core.solver.cosim import CosimOptions, TrackSide, cosimulate
    from crossover_twin.core.solver.passage import PassageOptions, simulate_passage, site_excitation_for
    from crossover_twin.core.track.assembly import build_track
    from crossover_twin.core.vehicle import build_train
    from crossover_twin.io.vehicles import get_consist
    from crossover_twin.nodes.track_simulator import site_layout

    track = build_track(site_layout("default", 30.0, 60.0))
    sides = [(b.line, b.number, side) for b in track.layout.bearers if b.kind == "long"
             for side in ("cess", "6ft")]
    sensors = sensors_for(track, sides[::3])
    points = track.sensor_points(sensors)
    train = build_train(get_consist("manchester"))
    opt = CosimOptions(dt_s=2e-4, record_every=5)
    exc = site_excitation_for(track, use_sandc=True)
    split = cosimulate(track, train, SPEED, options=opt, track_side=TrackSide(track, opt, read_points=points),
                       excitation=exc)
    fused = simulate_passage(track, train, SPEED, excitation=exc, read_points=points, options=PassageOptions(
        dt_s=opt.dt_s, record_every=opt.record_every, x_start_m=split.x_front0_m))
    msg = cv.bearer_motion_to_msg(split.response, track.seat_info, 1, 0, 0.0, 0,
                                  sensor_ids=tuple(s.sensor_id for s in sensors))
    flexible = {(b.line, b.number): b.kind == "long" and track.layout.params.flexible_long_bearers
                for b in track.layout.bearers}
    seats = [abs(_peak(split.response.seat_displacement_m[:, j]) / _peak(fused.seat_displacement[:, j]) - 1.0)
             for j in range(split.response.seat_displacement_m.shape[1])
             if _peak(fused.seat_displacement[:, j]) >= 0.2e-3]
    # the split coupling's own error at the read points (the track side's answer there, before
    # any message or reading)
    pf = np.asarray(fused.point_displacement, dtype=np.float64)
    pts = [abs(_peak(split.response.point_displacement_m[:, k]) / _peak(pf[:, k]) - 1.0)
           for k in range(pf.shape[1]) if _peak(pf[:, k]) >= 0.2e-3]
    return {"sensors": sensors, "bm": cv.bearer_motion_from_msg(msg), "fused": fused, "flexible": flexible,
            "seat_error": max(seats), "point_error": max(pts)}


def test_glued_readings_agree_with_the_core_reading(passage: dict) -> None:
    bm, fused = passage["bm"], passage["fused"]
    core = np.asarray(fused.point_displacement, dtype=np.float64)
    assert core.shape == bm["sensor_displacement_m"].shape
    worst_glued, worst_seats = 0.0, 0.0
    for k, s in enumerate(passage["sensors"]):
        w, how = sensor_reading(bm, s, passage["flexible"][(s.line, s.bearer)])
        assert how == "glued"
        ref = _peak(core[:, k])
        if ref < 0.2e-3:  # the loggers far from the loaded line move too little to compare
            continue
        worst_glued = max(worst_glued, abs(_peak(w) / ref - 1.0))
        seats = dict(bm, sensor_id=[])  # a BearerMotion without the sensors' readings
        w_seats, how_seats = sensor_reading(seats, s, passage["flexible"][(s.line, s.bearer)])
        assert how_seats == "seats"
        worst_seats = max(worst_seats, abs(_peak(w_seats) / ref - 1.0))
    # split against fused coupling: no worse than the coupling's own error on the rail seats or
    # at the read points of the same passage (the message's float32 rounding aside)
    coupling = max(passage["seat_error"], passage["point_error"])
    assert worst_glued <= coupling + 1e-5, (worst_glued, passage["seat_error"], passage["point_error"])
    # and the rail-seat emulation it replaces is far off near the long bearers' ends
    assert worst_seats > 1.0, worst_seats


def test_a_sensor_without_a_reading_is_read_from_the_seats() -> None:
    from crossover_twin.core.sensors.layout import SensorSpec

    bm = {"sensor_id": ["a"], "sensor_displacement_m": np.array([[1.0], [2.0]]),
          "line": np.array(["down", "down"]), "bearer": np.array([3, 3]), "side": np.array(["cess", "6ft"]),
          "y": np.array([-0.75, 0.75]), "displacement_m": np.array([[1.0, 3.0], [2.0, 4.0]])}
    a = SensorSpec("a", "down", 3, "cess", -0.75, 400.0, 4.0, "mems", 1.95)
    b = SensorSpec("b", "down", 3, "cess", 0.0, 400.0, 4.0, "mems", 1.95)  # rigid: the mean of the seats
    c = SensorSpec("c", "down", 9, "cess", 0.0, 400.0, 4.0, "mems", 5.85)
    w, how = sensor_reading(bm, a, False)
    assert how == "glued" and list(w) == [1.0, 2.0]
    w, how = sensor_reading(bm, b, False)
    assert how == "seats" and np.allclose(w, [2.0, 3.0])
    w, how = sensor_reading(bm, c, False)
    assert how == "none" and list(w) == [0.0, 0.0]
