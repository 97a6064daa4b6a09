"""Train identification from the sensor array (core/vehicle/identify.py): on synthetic passages
of three trains (emulated loggers, processed by the site chain) the axle spacing's shape is
within 0.2 m rms of the true one (0.5 m of the bogie centres where a wheelbase is shorter
than the array resolves) and a match corrects the array's speed to within 0.5 %; each library train
is matched to itself and a train not in the library is not matched to anything; without
consist events, a campaign of mixed traffic is identified passage by passage."""

from __future__ import annotations

import numpy as np
import pytest

from crossover_twin.core.calibration.forward import AxleTrain, bogie_vehicle, intercity_train
from crossover_twin.core.diagnosis.hidden import crop_for
from crossover_twin.core.processing.pipeline import process_streams
from crossover_twin.core.scenario import CampaignSpec, default_sensor_places, run_campaign, sensors_for
from crossover_twin.core.track.assembly import build_track
from crossover_twin.core.vehicle.identify import (
    MeasuredAxles,
    identify,
    match_consist,
    measured_axles,
    measured_loads,
)
from crossover_twin.errors import ConfigError
from crossover_twin.io.site import load_site
from crossover_twin.io.traffic import campaign_traffic
from crossover_twin.io.vehicles import axle_trains


def freight() -> AxleTrain:
    """Three 16 m wagons, 11 m bogie centres, 1.83 m wheelbase, 22.5 t axles: in no library."""
    offs: list[float] = []
    loads: list[float] = []
    for k in range(3):
        o, lo = bogie_vehicle(k * 16.0, 16.0, 11.0, 1.83, 22.5e3 * 9.81)
        offs += o
        loads += lo
    return AxleTrain("freight3", tuple(x - min(offs) for x in offs), tuple(loads))


LIBRARY = {"class91+2xmk4": intercity_train(2), **axle_trains()}
TRAINS = [intercity_train(2), LIBRARY["manchester"], freight()]


@pytest.fixture(scope="module")
def campaign():  # type: ignore[no-untyped-def]
    """One campaign of the three trains in turn (speeds drawn in 35-55 m/s), processed."""
    lay = crop_for(load_site("default"), (40, 54))
    truth = build_track(lay)
    sl = sensors_for(truth, default_sensor_places(truth, down=(42, 52), up_measured=False))
    camp = run_campaign(truth, sl, TRAINS, CampaignSpec(n_passages=3, seed=5, load_sigma=0.0))
    return camp, process_streams(sl, camp.streams)


@pytest.fixture(scope="module")
def passages(campaign):  # type: ignore[no-untyped-def]
    assert len(campaign[1]) == len(TRAINS)
    return campaign[1]


@pytest.fixture(scope="module")
def speeds(campaign):  # type: ignore[no-untyped-def]
    return [v for _, v, _ in campaign[0].passages]


def _axles(p):  # type: ignore[no-untyped-def]
    ws = [w for w in p.windows.values() if w.usable]
    return measured_axles([w.axle_times_s for w in ws], [w.axle_peaks_m for w in ws], p.speed.speed_m_s)


@pytest.mark.parametrize("k", range(len(TRAINS)))
def test_speed_and_spacing_recovered(passages, speeds, k: int) -> None:  # type: ignore[no-untyped-def]
    """The array's own speed is within 8 % on this 10-bearer crop (its error scales every
    measured distance alike); the spacing's shape, at its best common scale, is within 0.2 m
    rms of the truth (0.5 m for merged bogies); a library train's match corrects the speed to
    within 0.5 %."""
    p = passages[k]
    assert abs(p.speed.speed_m_s / speeds[k] - 1.0) < 0.08
    ax = _axles(p)
    assert ax is not None and ax.n_windows >= 10
    true = np.asarray(TRAINS[k].offsets)
    if k == 2:
        # the freight's 1.83 m wheelbase is closer than the bearers' deflection bowls let the
        # axle finder separate (~2.1 m on this crop's USP bearers): the array resolves its
        # bogies, at their centres
        true = 0.5 * (true[0::2] + true[1::2]) - 0.5 * (true[0] + true[1])
    assert len(ax.offsets) == true.size
    xm = np.asarray(ax.offsets)
    scale = float(np.dot(xm, true) / np.dot(xm, xm))
    # a merged pair's peak lies off its bogie's centre where the next bogie is near (5 m)
    assert float(np.sqrt(np.mean((scale * xm - true) ** 2))) < (0.5 if k == 2 else 0.2)
    ident = identify(ax, LIBRARY, "class91+2xmk4", "measured", p.speed.speed_m_s)
    if k < 2:
        assert abs(ident.speed / speeds[k] - 1.0) < 0.005


def test_library_trains_match_and_the_stranger_does_not(passages) -> None:  # type: ignore[no-untyped-def]
    got = [match_consist(_axles(p), LIBRARY) for p in passages]
    assert got[0] is not None and got[0][0] == "class91+2xmk4"
    assert got[1] is not None and got[1][0] == "manchester"
    assert got[2] is None
    ident = identify(_axles(passages[2]), LIBRARY, "class91+2xmk4", "measured-p0")
    assert ident.how == "measured" and ident.name == "measured-p0"


def test_measured_loads_follow_the_axle_peaks(passages) -> None:  # type: ignore[no-untyped-def]
    """The locomotive's 21 t axles read heavier than the coaches' 10.25 t in the relative loads."""
    ax = _axles(passages[0])
    loads = np.asarray(measured_loads(ax, 130e3))
    assert abs(float(np.mean(loads)) - 130e3) < 1.0
    assert float(np.mean(loads[:4])) > 1.3 * float(np.mean(loads[4:]))


def test_campaign_without_events_is_identified_per_passage(campaign, passages) -> None:  # type: ignore[no-untyped-def]
    tr = campaign_traffic(passages, [], [], LIBRARY, intercity_train(2))
    assert [i.how for i in tr.ids] == ["matched", "matched", "measured"]
    assert tr.names[:2] == ["class91+2xmk4", "manchester"]
    assert len(tr.trains[tr.names[2]].offsets) == len(freight().offsets) // 2  # its bogies
    # an event's consist wins over the data
    t_ev = [t for t, _, _ in campaign[0].passages]
    tr = campaign_traffic(passages, t_ev, ["manchester", "", ""], LIBRARY, intercity_train(2))
    assert [i.how for i in tr.ids] == ["event", "matched", "measured"] and tr.names[0] == "manchester"


def test_too_few_agreeing_windows_and_bad_speed() -> None:
    assert measured_axles([[0.0, 0.1], [0.0, 0.1, 0.2]], [[1.0, 1.0], [1.0, 1.0, 1.0]], 40.0) is None
    with pytest.raises(ConfigError):
        measured_axles([[0.0, 0.1]], [[1.0, 1.0]], float("nan"))
    ax = MeasuredAxles((0.0, 2.0), 0.0, (1.0, 1.0), 3)
    assert identify(None, LIBRARY, "class91+2xmk4", "x").how == "assumed"
    assert match_consist(ax, LIBRARY) is None
