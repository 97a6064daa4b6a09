"""The calibrator takes each passage's speed from its TrainPassage event when the bag carries
one, else from the sensor array, and records which (PassageInfo.speed_source)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crossover_twin.core.calibration.data import from_passages, speeds_by_time
from crossover_twin.core.processing.pipeline import PassageResult
from crossover_twin.core.processing.speed import SpeedEstimate
from crossover_twin.core.sensors.layout import SensorLayout, SensorSpec


def _layout() -> SensorLayout:
    return SensorLayout.of([SensorSpec("s1", "down", 45, "cess", 0.0, 400.0, 4.0, "mems", 47.5)])


def _passage(i: int, t0: float, v: float) -> PassageResult:
    return PassageResult(i, t0, t0 + 3.0, {}, SpeedEstimate(v, "down", 3, 0.1), 20)


def test_event_speed_is_used_and_recorded_else_array() -> None:
    found = [_passage(0, 10.0, 47.0), _passage(1, 30.0, 44.0), _passage(2, 50.0, math.nan)]
    t_ev = [9.5, 29.5, 49.5]
    sp = speeds_by_time(found, t_ev, [40.0, math.nan, 38.0])
    assert sp[0] == 40.0 and math.isnan(sp[1]) and sp[2] == 38.0
    m = from_passages(found, _layout(), "t", speeds=sp)
    got = [(p.passage_id, p.speed, p.speed_source) for p in m.passages]
    # passage 2 has no array estimate but its event speed: kept
    assert got == [(0, 40.0, "event"), (1, 44.0, "array"), (2, 38.0, "event")]
    assert m.passages[0].array_speed == pytest.approx(47.0)
    # without events: the array estimate, and a passage with neither speed is left out
    m0 = from_passages(found, _layout(), "t")
    assert [(p.passage_id, p.speed_source) for p in m0.passages] == [(0, "array"), (1, "array")]
    assert np.all(np.isnan(m0.peak))


def test_no_events_give_no_speed() -> None:
    found = [_passage(0, 10.0, 47.0)]
    assert all(math.isnan(v) for v in speeds_by_time(found, [], []))
    with pytest.raises(ValueError):
        from_passages(found, _layout(), "t", speeds=[1.0, 2.0])


def test_no_passage_with_a_speed_is_one_line() -> None:
    """Passages with neither an event speed nor an array estimate cannot be modelled: when none
    is left, one line says why (not a calibration of nothing reporting a NaN error)."""
    from crossover_twin.errors import ConfigError

    found = [_passage(0, 10.0, math.nan), _passage(1, 30.0, math.nan)]
    with pytest.raises(ConfigError, match="none of 2 passages") as err:
        from_passages(found, _layout(), "t")
    assert "\n" not in str(err.value) and "TrainPassage" in str(err.value)
