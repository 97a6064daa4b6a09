"""The Python API resolves each passage's train as the calibrate command does
(crossover_twin/api.py, io/traffic.campaign_measurements): the event's consist looked up
in the vehicles library, else identified from the array; the matched readings of mixed traffic
are read with each event's own train. On one synthetic campaign of three trains (a Class 91 +
2 Mark IV, the Manchester vehicle, a freight train in no library) on the 40-54 crop."""

from __future__ import annotations

import numpy as np
import pytest

from crossover_twin import api
from crossover_twin.core.calibration.forward import AxleTrain, bogie_vehicle, intercity_train
from crossover_twin.core.diagnosis.hidden import crop_for
from crossover_twin.core.processing.matched import matched_readings
from crossover_twin.core.processing.pipeline import process_streams
from crossover_twin.core.scenario import CampaignSpec, default_sensor_places, run_campaign, sensors_for
from crossover_twin.core.track.assembly import build_track
from crossover_twin.errors import ConfigError
from crossover_twin.io.site import load_site
from crossover_twin.io.traffic import CampaignEvents
from crossover_twin.io.vehicles import axle_train


def freight() -> AxleTrain:
    offs: list[float] = []
    loads: list[float] = []
    for k in range(3):
        o, lo = bogie_vehicle(k * 16.0, 16.0, 11.0, 1.83, 22.5e3 * 9.81)
        offs += o
        loads += lo
    return AxleTrain("freight3", tuple(x - min(offs) for x in offs), tuple(loads))


TRAINS = [intercity_train(2), axle_train("manchester"), freight()]


@pytest.fixture(scope="module")
def campaign():  # type: ignore[no-untyped-def]
    lay = crop_for(load_site("default"), (40, 54))
    truth = build_track(lay)
    sl = sensors_for(truth, default_sensor_places(truth, down=(42, 52), up_measured=False))
    camp = run_campaign(truth, sl, TRAINS, CampaignSpec(n_passages=3, seed=5, load_sigma=0.0))
    ps = process_streams(sl, camp.streams)
    assert len(ps) == 3
    return lay, sl, camp, ps


def test_without_events_each_train_is_identified(campaign) -> None:  # type: ignore[no-untyped-def]
    lay, sl, _, ps = campaign
    data = api.campaign_data(ps, sl, lay, coaches=2)
    hows = [i.how for i in data.traffic.ids]
    assert hows == ["matched", "matched", "measured"]
    assert data.traffic.names[:2] == ["class91+2xmk4", "manchester"]
    assert not data.matched and data.matched_note == "no sample streams given"


def test_event_consists_are_looked_up_in_the_vehicles_file(campaign) -> None:  # type: ignore[no-untyped-def]
    lay, sl, camp, ps = campaign
    ev = CampaignEvents([t for t, _, _ in camp.passages], ["", "manchester", ""], ["down"] * 3,
                        [float("nan")] * 3)
    data = api.campaign_data(ps, sl, lay, ev, coaches=2)
    assert [i.how for i in data.traffic.ids] == ["matched", "event", "measured"]
    assert data.traffic.trains["manchester"].offsets == TRAINS[1].offsets
    with pytest.raises(ConfigError, match="vehicles.yaml: consist = 'no-such-train'"):
        api.campaign_data(ps, sl, lay, CampaignEvents(ev.t_s, ["no-such-train", "", ""], ev.lines, ev.speeds))


def test_calibrate_campaign_resolves_names_without_trains(campaign) -> None:  # type: ignore[no-untyped-def]
    """Measurements naming a consist of the vehicles file calibrate without ``trains=``, with
    that consist's axles: the baseline fits better than with every passage taken as the
    intercity (the old name parsing refused 'manchester' outright)."""
    from crossover_twin.core.calibration.data import from_passages
    from crossover_twin.core.diagnosis.api import calibrate_campaign as core_calibrate

    lay, sl, camp, ps = campaign
    meas = from_passages(ps[:2], sl, ["class91+2xmk4", "manchester"],
                         speeds=[v for _, v, _ in camp.passages[:2]])
    right = api.calibrate_campaign(meas, lay, auto=False)
    wrong = api.calibrate_campaign(meas, lay, auto=False, trains={"class91+2xmk4": TRAINS[0],
                                                                  "manchester": TRAINS[0]})
    assert right.steps[0].mean_abs_error_pct < wrong.steps[0].mean_abs_error_pct
    with pytest.raises(ConfigError, match="trains"):
        core_calibrate(meas, lay, auto=False)


def test_matched_readings_use_each_events_train(campaign) -> None:  # type: ignore[no-untyped-def]
    """With events carrying speeds, mixed traffic gets matched readings, each event read at its
    own train's axles: the Manchester passage read at its own two bogies reads more deflection
    than at the intercity's axle times (which fall between its axles)."""
    lay, sl, camp, ps = campaign
    t_ev = [t for t, _, _ in camp.passages]
    v_ev = [v for _, v, _ in camp.passages]
    ev = CampaignEvents(t_ev, ["class91+2xmk4", "manchester", ""], ["down"] * 3, v_ev)
    data = api.campaign_data(ps, sl, lay, ev, coaches=2, streams=camp.streams)
    assert data.matched and data.meas.matched is not None
    own = matched_readings(sl, camp.streams, t_ev[1:2], v_ev[1:2], [TRAINS[1].offsets])
    other = matched_readings(sl, camp.streams, t_ev[1:2], v_ev[1:2], TRAINS[0].offsets)
    down = [s.sensor_id for s in sl if s.line == "down"]
    r_own = np.array([own[s][0].value_m for s in down])
    r_other = np.array([other[s][0].value_m for s in down])
    assert np.nanmedian(r_own) > 1.2 * np.nanmedian(r_other)
    # the campaign's matched readings of the Manchester passage are the own-train ones (within
    # what the logger clock offset, measured there over all three events, moves them)
    j = [p.passage_id for p in data.meas.passages].index(1)
    k = [s.sensor_id for s in data.meas.sensors]
    got = np.array([data.meas.matched[k.index(s), j] for s in down])
    assert np.allclose(got, r_own, rtol=0.03, atol=5e-6, equal_nan=True)


def test_the_calibrator_nodes_campaign(campaign) -> None:  # type: ignore[no-untyped-def]
    """What the calibrator node calls (io/traffic.passage_campaign, passage_notes): passages
    without a consist are identified from the array; one whose axles the array cannot resolve
    (here: no speed estimate) takes the default consist, or is left out without one; each
    passage's train and how it was found is one log line."""
    from dataclasses import replace

    from crossover_twin.io.traffic import passage_campaign, passage_notes

    lay, sl, camp, ps = campaign
    blind = replace(ps[2], speed=replace(ps[2].speed, speed_m_s=float("nan")))
    passages = [ps[0], ps[1], blind]
    library, default = api.known_trains(coaches=2)
    args = (passages, sl, lambda: build_track(lay), ["", "manchester", ""], ["down"] * 3,
            [float("nan"), float("nan"), camp.passages[2][1]], library, default)
    data, kept = passage_campaign(*args, resolve=api.resolver(), keep_assumed=True)
    assert kept == [0, 1, 2]
    assert [i.how for i in data.traffic.ids] == ["matched", "event", "assumed"]
    assert data.traffic.names[2] == default.name
    data, kept = passage_campaign(*args, resolve=api.resolver(), keep_assumed=False)
    assert kept == [0, 1] and [i.how for i in data.traffic.ids] == ["matched", "event"]
    notes = passage_notes(data.traffic, [p.index for p in passages[:2]], ["7", "?"])
    assert notes[0].startswith("passage 7: train class91+2xmk4 (matched: match_rms_m ")
    assert notes[1] == "passage ?: train manchester (event)"


def test_each_identified_passage_states_the_arrays_axle_resolution(campaign) -> None:  # type: ignore[no-untyped-def]
    """The freight's 1.83 m wheelbase is below the resolution the campaign states for its
    passage (it is measured as its bogies), the Manchester vehicle's 2.56 m above it (all four
    axles resolved); a passage its event names states none."""
    lay, sl, camp, ps = campaign
    ev = CampaignEvents([t for t, _, _ in camp.passages], ["class91+2xmk4", "", ""], ["down"] * 3,
                        [float("nan")] * 3)
    data = api.campaign_data(ps, sl, lay, ev, coaches=2)
    tr = data.traffic
    assert [i.how for i in tr.ids] == ["event", "matched", "measured"]
    res = tr.resolution_m
    assert not np.isfinite(res[0])
    assert 1.83 < res[2] < 2.56 and 1.83 < res[1] < 2.56
    assert len(tr.trains[tr.names[2]].offsets) == len(freight().offsets) // 2
    assert len(tr.trains[tr.names[1]].offsets) == 4
    rows = tr.rows([p.index for p in ps])
    assert "axle_resolution_m" not in rows[0] and rows[2]["axle_resolution_m"] == round(res[2], 2)
    assert "read as one" in tr.resolution_note() and "read as one" not in tr.summary()


def test_pair_resolution_of_a_known_bowl() -> None:
    """Two Winkler bowls e^-b|x|(cos b|x| + sin b|x|) show a 15 % dip from pi/(2b)-ish apart:
    the spacing found separates them and one step less does not."""
    from crossover_twin.core.vehicle.identify import pair_resolution_m

    beta, dx = 1.2, 0.01
    x = np.arange(-6.0, 6.0, dx)
    u = beta * np.abs(x)
    w = np.exp(-u) * (np.cos(u) + np.sin(u))
    d = pair_resolution_m(w, dx, 0.15)

    def dip(spacing: float) -> float:
        k = int(round(spacing / dx))
        s = np.zeros(w.size + k)
        s[: w.size] += w
        s[k:] += w
        c = int(np.argmax(w)) + k // 2
        return float((s.max() - s[c]) / s.max())

    assert dip(d) >= 0.15 > dip(d - dx)
    assert 1.6 < d < 2.2
    assert np.isnan(pair_resolution_m(np.zeros(50), dx, 0.15))


def test_calibrate_campaign_chooses_the_dynamic_correction(campaign) -> None:  # type: ignore[no-untyped-def]
    """``dynamic="auto"`` (the default) runs the dynamic check the calibrate command runs: on
    this campaign made by the quasi-static model the factors do not lower the misfit by the
    floor, so they are left off and the loop runs quasi-static; ``on`` applies them; mixed
    traffic is not checked under ``auto`` and refused under ``on``."""
    from crossover_twin.core.calibration.data import from_passages

    lay, sl, camp, ps = campaign
    meas = from_passages(ps[:1], sl, ["class91+2xmk4"], speeds=[camp.passages[0][1]])
    auto = api.calibrate_campaign(meas, lay, auto=False)
    d = auto.dynamic
    assert d["mode"] == "auto" and d["checked"] is True and d["applied"] is False
    assert float(d["misfit_quasi_static"]) - float(d["misfit_dynamic"]) <= float(d["min_gain"])
    assert str(d["said"]).startswith("dynamic correction left off")
    off = api.calibrate_campaign(meas, lay, auto=False, dynamic="off")
    assert off.dynamic["applied"] is False
    assert off.steps[0].mean_abs_error_pct == auto.steps[0].mean_abs_error_pct
    on = api.calibrate_campaign(meas, lay, auto=False, dynamic="on")
    assert on.dynamic["applied"] is True
    assert on.steps[0].mean_abs_error_pct != auto.steps[0].mean_abs_error_pct
    mixed = from_passages(ps[:2], sl, ["class91+2xmk4", "manchester"],
                          speeds=[v for _, v, _ in camp.passages[:2]])
    assert api.calibrate_campaign(mixed, lay, auto=False).dynamic["checked"] is False
    with pytest.raises(ConfigError, match="--dynamic: trains"):
        api.calibrate_campaign(mixed, lay, auto=False, dynamic="on")
    with pytest.raises(ConfigError, match="dynamic"):
        api.calibrate_campaign(meas, lay, auto=False, dynamic="sometimes")
