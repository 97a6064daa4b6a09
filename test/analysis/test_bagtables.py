"""The Python analysis API on the three kinds of bag: site bag, twin recording, run log."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np
import pytest
from analysis_bag_fixtures import PEAKS, REPORT, write_twin_bag

from crossover_twin.analysis import Table, open_bag
from crossover_twin.analysis.runlog import write_run_log
from crossover_twin.errors import BagError
from crossover_twin.io.site_bag import read_site_bag

ROOT = Path(__file__).resolve().parents[2]
SITE = ROOT / "bags" / "examples" / "site_example"


@pytest.fixture(scope="module")
def site_bag():
    return open_bag(SITE)


def test_site_topics_rates_match_the_samples(site_bag):
    top = site_bag.topics()
    rows = {r["name"]: r for r in top.rows()}
    sb = read_site_bag(SITE)
    for spec in sb.layout:
        r = rows[f"/site/sensors/{spec.sensor_id}/imu"]
        t = sb.streams[spec.sensor_id][0]
        assert r["count"] == t.size
        # sample rate from the stamps themselves: 400 Hz logger, within 0.5 %
        assert r["rate_hz"] == pytest.approx(spec.sample_rate_hz, rel=5e-3)
        assert r["first_ns"] <= r["last_ns"]
    assert site_bag.kinds == ["site"]
    assert math.isnan(rows["/site/sensor_layout"]["rate_hz"])  # one message: no rate


def test_indexed_topic_stats_equal_a_full_scan(site_bag, tmp_path):
    from crossover_twin.analysis.bagtables import _indexed_stats

    assert _indexed_stats(SITE) is not None  # the fast path is taken for an indexed MCAP
    assert site_bag._stats == site_bag._scanned_stats()
    twin = open_bag(write_twin_bag(tmp_path / "twin"))
    assert twin._stats == twin._scanned_stats()


def test_site_passages_and_deflections(site_bag):
    ps = site_bag.passages()
    assert len(ps) == 3
    assert list(ps["source"]) == ["event"] * 3
    assert list(ps["speed_m_per_s"]) == [50.0, 45.0, 40.0]
    assert np.all(np.diff(ps["t_s"]) > 0)
    # the detected axle count equals the synthetic consist's 4 vehicles x 4 axles
    assert list(ps["n_axles_detected"]) == [16, 16, 16]
    assert list(ps["n_axles"]) == [16, 16, 16]  # consist not in vehicles.yaml: the detected count
    d = site_bag.bearer_deflections()
    assert len(d) == 3 * 6
    assert set(d["passage"]) == {1, 2, 3}
    assert set(d["source"]) == {"measured"}
    assert np.all(d["peak_mm"] > 0.3) and np.all(d["peak_mm"] < 5.0)
    # same numbers as `crossover-twin process` (the calibrator's chain)
    from crossover_twin.cli.process import process_bag

    rep = process_bag(SITE)
    for sid, s in rep["sensors"].items():
        ours = d.where(d["sensor_id"] == sid)["peak_mm"]
        theirs = [p["peak_mm"] for p in s["passages"]]
        np.testing.assert_allclose(ours, theirs, atol=1e-4)
    assert len(site_bag.degradation_states()) == 0
    assert len(site_bag.calibration_errors()) == 0


def test_twin_recording(tmp_path):
    bag = open_bag(write_twin_bag(tmp_path / "twin", n_passages=2))
    assert "twin" in bag.kinds
    ps = bag.passages()
    assert list(ps["passage_id"]) == [1, 2]
    assert list(ps["speed_m_per_s"]) == [40.0, 45.0]
    assert list(ps["n_axles"]) == [4, 4]  # from the manchester consist (one 4-axle vehicle)
    assert list(ps["n_axles_detected"]) == [-1, -1]  # no sensor streams in this bag
    d = bag.bearer_deflections()
    assert len(d) == 2 * len(PEAKS)
    for r in d.rows():
        p = r["passage"] - 1
        # movement from the first sample: the 0.5 mm static sag is not counted
        assert r["peak_mm"] == pytest.approx(PEAKS[(r["line"], r["bearer"], r["side"])] * 1e3 * (1 + 0.1 * p),
                                             rel=1e-3)
        assert r["source"] == "model"
    dg = bag.degradation_states()
    assert list(dg["revision"]) == [0, 1]
    assert list(dg["n_voids"]) == [0, 1]
    assert "void down 45 6ft 2 mm" in dg["entries"][1]
    assert dg["trackbed_mean_kN_per_mm"][1] == pytest.approx(30.0)
    ent = bag.degradation_entries()
    assert set(ent["kind"]) == {"void", "trackbed"}


def test_run_log_calibration_errors(tmp_path):
    log = write_run_log(REPORT, tmp_path / "log", t0_ns=1_000_000_000_000, step_s=2.0)
    bag = open_bag(log)
    assert bag.kinds == ["runlog"]
    ce = bag.calibration_errors()
    assert list(ce["step"]) == [0, 1]
    assert list(ce["mean_abs_error_pct"]) == [20.0, 8.0]
    np.testing.assert_allclose(ce["rms_error_mm"], [0.3, 0.12], rtol=1e-12)
    # each step appears at the time of the first report holding it
    np.testing.assert_allclose(ce["t_s"], [0.0, 2.0])
    dg = bag.degradation_states()
    assert len(dg) == 1 and dg["n_voids"][0] == 1


def test_table_exports(tmp_path):
    t = Table({"a": [1, 2], "b": ["x", "y"], "c": [0.5, float("nan")]}, "t")
    rec = t.to_records()
    assert rec["a"].tolist() == [1, 2] and rec["b"].tolist() == ["x", "y"]
    text = t.to_csv(tmp_path / "t.csv")
    rows = list(csv.DictReader(io.StringIO(text)))
    assert rows == [{"a": "1", "b": "x", "c": "0.5"}, {"a": "2", "b": "y", "c": ""}]
    assert (tmp_path / "t.csv").read_text() == text
    with pytest.raises(ValueError):
        Table({"a": [1], "b": [1, 2]})


def test_bad_bags(tmp_path):
    with pytest.raises(BagError, match="does not exist"):
        open_bag(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match="metadata.yaml"):
        open_bag(tmp_path / "empty")


def test_mcap_file_opens_its_bag_directory(tmp_path):
    d = write_twin_bag(tmp_path / "twin")
    (f,) = d.glob("*.mcap")
    assert open_bag(f).path == d
    bare = tmp_path / "bare.mcap"
    bare.write_bytes(f.read_bytes())
    b = open_bag(bare)  # no metadata.yaml next to it: read as a plain MCAP
    assert list(b.passages()["passage_id"]) == [1, 2]
    assert b._stats == open_bag(d)._stats


def test_site_bag_without_passage_events_lists_the_detected_passages(tmp_path, site_bag):
    """A site bag with sensor streams and no /site/train_passage (every imported logger campaign):
    the passages come from the sensor streams, with the direction as a TrainPassage sign."""
    from crossover_twin.io.site_bag import SiteBagWriter

    sb = read_site_bag(SITE)
    with SiteBagWriter(tmp_path / "no_events", sb.layout, passage_events=False) as w:
        w.write_interleaved(
            {sid: (sb.t0_ns + np.rint(t * 1e9).astype(np.int64), a) for sid, (t, a) in sb.streams.items()}
        )
    bag = open_bag(tmp_path / "no_events")
    ps = bag.passages()
    assert list(ps["source"]) == ["detected"] * 3
    # the example's three trains run on the Down line towards +x at 50, 45 and 40 m/s
    assert list(ps["direction"]) == [1, 1, 1]
    np.testing.assert_allclose(ps["speed_m_per_s"], [50.0, 45.0, 40.0], rtol=0.05)
    assert list(ps["n_axles"]) == [16, 16, 16]
    np.testing.assert_allclose(ps["t_s"], site_bag.passages()["t_s"], atol=1.0)
