"""The array speed of a Down passage on a crop with Up sensors (core/processing/pipeline.py):
the Up loggers see the train through the long bearers and the collars, their records shifted
against their bearers' chainages, so the speed is fitted on the loaded line's sensors. On the
demo's 40-54 crop with its three 2.5 mm voids and every Down and Up bearer measured, each
passage's speed is recovered within 1 % (all sensors together read up to 6 % fast)."""

from __future__ import annotations

import pytest

from crossover_twin.core.calibration.forward import intercity_train
from crossover_twin.core.degradation import DegradationState, Void
from crossover_twin.core.diagnosis.hidden import crop_for
from crossover_twin.core.processing.pipeline import process_streams
from crossover_twin.core.processing.speed import estimate_speed
from crossover_twin.core.scenario import CampaignSpec, default_sensor_places, run_campaign, sensors_for
from crossover_twin.core.track.assembly import build_track
from crossover_twin.io.site import load_site

VOIDS = DegradationState(voids=tuple(Void("down", b, "6ft", 2.5e-3) for b in (45, 47, 48)))


@pytest.fixture(scope="module")
def campaign():  # type: ignore[no-untyped-def]
    lay = crop_for(load_site("default"), (40, 54))
    truth = build_track(lay, elements_per_span=4).with_degradation(VOIDS)
    sl = sensors_for(truth, default_sensor_places(truth, down=(42, 52)), inset_m=None)
    assert {s.line for s in sl} == {"down", "up"}
    camp = run_campaign(truth, sl, [intercity_train(4)] * 3, CampaignSpec(n_passages=3, seed=1))
    return sl, camp, process_streams(sl, camp.streams)


def test_speed_within_one_percent_with_up_sensors(campaign) -> None:  # type: ignore[no-untyped-def]
    sl, camp, ps = campaign
    assert len(ps) == 3
    for p, (_, v, _) in zip(ps, camp.passages, strict=True):
        assert abs(p.speed.speed_m_s / v - 1.0) < 0.01
        assert p.speed.direction == "down"


def test_all_sensors_together_read_fast(campaign) -> None:  # type: ignore[no-untyped-def]
    """The reason: fitted on every sensor of both lines, at least one passage reads > 1 % fast."""
    sl, camp, ps = campaign
    errs = []
    for p, (_, v, _) in zip(ps, camp.passages, strict=True):
        ws = [w for w in p.windows.values()
              if w.trace.size and "missing_data" not in w.flags and "truncated_window" not in w.flags]
        est = estimate_speed([w.trace for w in ws], [w.grid_t0_s for w in ws], ws[0].fs_hz,
                             [float(sl[w.sensor_id].x_m) for w in ws], 2.0)
        errs.append(est.speed_m_s / v - 1.0)
    assert max(errs) > 0.01
