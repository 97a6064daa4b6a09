"""Campaigns with a dynamic truth (core/scenario.py DynamicTruth)."""

from __future__ import annotations

import numpy as np
import pytest

from crossover_twin.core.calibration.forward import intercity_train
from crossover_twin.core.scenario import (
    CampaignSpec,
    DynamicTruth,
    consist_for,
    default_sensor_places,
    run_campaign,
    sensors_for,
)
from crossover_twin.core.track.assembly import build_track
from crossover_twin.core.vehicle import GRAVITY, Consist, build_train, static_on_rigid_rails
from crossover_twin.errors import ConfigError
from crossover_twin.io.site import load_site
from crossover_twin.io.vehicles import get_consist


def _consist(n_coaches: int) -> Consist:
    loco, coach = get_consist("class91").vehicles[0], get_consist("mark4").vehicles[0]
    return Consist("t", (loco,) + (coach,) * n_coaches)


def test_consist_for_carries_the_axle_loads_of_the_nominal_train_times_the_load_factor() -> None:
    train = intercity_train(2)
    c = consist_for(train, _consist(2), load_factor=1.05)
    model = build_train(c)
    uv = static_on_rigid_rails(model, 1e12)  # stiff contact: the wheel loads of the static state
    wheel = model.wheel_g @ uv
    loads = 1e12 * np.maximum(wheel, 0.0) ** 1.5
    assert loads.sum() == pytest.approx(1.05 * sum(train.axle_loads), rel=1e-6)
    for i, v in enumerate(c.vehicles):  # the payload is on the body: bogies, wheelsets as given
        total = v.body_mass_kg + 2 * v.bogie_mass_kg + 4 * v.wheelset_mass_kg
        assert total * GRAVITY == pytest.approx(1.05 * sum(train.axle_loads[4 * i : 4 * i + 4]), rel=1e-12)
    with pytest.raises(ConfigError, match=r"^train .* axles = 16 .*4 axles each"):
        consist_for(intercity_train(3), _consist(2))


def test_slow_dynamic_campaign_on_both_lines_has_the_quasi_static_peaks() -> None:
    """Passages alternating Down / Up on the crossing panel (joined long bearers): at 10 m/s each
    dynamic passage moves every sensor as the quasi-static truth of a train on the same line
    does, and the Up passage loads the Up loggers more than the Down one (a passage run on the
    wrong line's rails, or the Down trajectories on the Up line, would not)."""
    from crossover_twin.core.diagnosis.hidden import crop_for

    truth = build_track(crop_for(load_site("default"), (38, 60)), elements_per_span=4)
    # 4 bearers clear of the rail ends (the rigid run-in against the surrogate's end taper)
    places = [p for p in default_sensor_places(truth, down=(43, 55)) if 42 <= p[1] <= 55]
    sl = sensors_for(truth, places)
    train = intercity_train(0)
    kw = {"n_passages": 2, "seed": 3, "speed": 10.0, "load_sigma": 0.0, "lines": ("down", "up")}
    qs = run_campaign(truth, sl, train, CampaignSpec(**kw))
    dyn = run_campaign(truth, sl, train, CampaignSpec(**kw, dynamic=DynamicTruth(_consist(0), sandc=False)))
    assert dyn.lines == ["down", "up"]
    big = qs.truth_peaks > 0.2e-3
    rel = np.where(big, (qs.truth_peaks - dyn.truth_peaks) / dyn.truth_peaks, 0.0)
    own = np.array([[s.line == ln for ln in dyn.lines] for s in sl])
    assert big[:, 1].sum() >= 20
    # the passage's own line to 2.5 %; the other line, moved through the collars, to 5 %
    assert np.max(np.abs(rel[own])) < 0.025, rel[own]
    assert np.max(np.abs(rel[~own])) < 0.05, rel[~own]
    for line, own in (("down", 0), ("up", 1)):  # each passage loads its own line's cess rail
        cess = np.array([s.line == line and s.side == "cess" for s in sl])
        assert np.all(dyn.truth_peaks[cess, own] > 20 * dyn.truth_peaks[cess, 1 - own])


def test_slow_dynamic_campaign_has_the_quasi_static_peaks() -> None:
    """At 10 m/s the dynamic bearer motion is quasi-static: the truth peaks of the two campaign
    kinds agree per sensor (a wrong seat column or position mapping would not)."""
    truth = build_track(load_site("plain"), elements_per_span=4)
    places = [p for p in default_sensor_places(truth) if p[0] == "down"][8:40]
    sl = sensors_for(truth, places)
    train = intercity_train(0)
    spec = CampaignSpec(n_passages=1, seed=2, speed=10.0, load_sigma=0.0)
    qs = run_campaign(truth, sl, train, spec)
    dyn = run_campaign(truth, sl, train, CampaignSpec(n_passages=1, seed=2, speed=10.0, load_sigma=0.0,
                                                     dynamic=DynamicTruth(_consist(0), sandc=False)))
    rel = (qs.truth_peaks[:, 0] - dyn.truth_peaks[:, 0]) / dyn.truth_peaks[:, 0]
    assert np.max(np.abs(rel)) < 0.015, rel
    # the sensors' records cover the passage in both (same sensors, same logger draws)
    assert set(dyn.streams) == set(qs.streams)
    for t, a in dyn.streams.values():
        assert t.size == a.size and np.all(np.diff(t) > 0)
