"""Mixed traffic without consist events: a campaign of three trains of different axle loads and
spacings (a Class 91 + 4 Mark IV and the Manchester benchmark vehicle, both in the library, and
an HST-like power car + 2 coaches that is not) on the void case's crop, each passage identified
from the array (core/vehicle/identify.py, io/traffic.py), calibrates and names the same
effect as the single-consist campaign of the same truth. The mixed campaign has the single
one's four intercity passages and four others. The heavier version (the demo's three voids,
the product's auto loop) is the validation case of analysis/validation/traffic.py."""

from __future__ import annotations

import numpy as np
import pytest

from crossover_twin.analysis.validation.traffic import DEFAULT_TRAIN, calibrate_traffic, hst, mixed_trains
from crossover_twin.core.degradation import DegradationState, Void

TRUTH = DegradationState(voids=(Void("down", 47, "6ft", 2.5e-3),))


@pytest.fixture(scope="module")
def single():  # type: ignore[no-untyped-def]
    return calibrate_traffic([DEFAULT_TRAIN] * 4, TRUTH)


@pytest.fixture(scope="module")
def mixed():  # type: ignore[no-untyped-def]
    return calibrate_traffic(mixed_trains(4), TRUTH)


def test_each_passage_is_identified(mixed) -> None:  # type: ignore[no-untyped-def]
    traffic, meas = mixed.traffic, mixed.meas
    hows = [i.how for i in traffic.ids]
    assert hows == ["matched", "measured", "matched", "matched"] * 2
    assert [traffic.names[j] for j in (0, 2, 3)] == [DEFAULT_TRAIN.name, DEFAULT_TRAIN.name, "manchester"]
    # the speeds corrected by the matches: a matched passage's within 0.5 % of the truth's, a
    # measured one's (the campaign's median scale) within 2 %; the array's own was 6-7 % high
    true_v = [v for _, v, _ in mixed.campaign.passages]
    for p in meas.passages:
        assert p.speed_source == "axles"
        tol = 0.005 if traffic.ids[p.passage_id].how == "matched" else 0.02
        assert abs(p.speed / true_v[p.passage_id] - 1.0) < tol
    # the HST: its spacing within 1.5 % of its length rms (what remains of the speed error
    # scales every distance), its mean axle load within 20 %, set from the known trains' peaks
    h = hst()
    for name in traffic.names[1::4]:
        t = traffic.trains[name]
        assert len(t.offsets) == len(h.offsets)
        rms = float(np.sqrt(np.mean((np.asarray(t.offsets) - np.asarray(h.offsets)) ** 2)))
        assert rms < 0.015 * h.offsets[-1]
        assert abs(float(np.mean(t.axle_loads)) / float(np.mean(h.axle_loads)) - 1.0) < 0.2
        assert "known trains" in traffic.level[name]


def test_mixed_traffic_names_the_same_effect(single, mixed) -> None:  # type: ignore[no-untyped-def]
    assert single.named == [("void", "down", (47,), "6ft")]
    assert mixed.named == single.named
    # and the error falls as it does with one consist
    steps = mixed.loop.steps
    assert steps[-1].mean_abs_error_pct < 0.7 * steps[0].mean_abs_error_pct
