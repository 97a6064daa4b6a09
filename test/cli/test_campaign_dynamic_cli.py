"""``campaign --truth dynamic --lines down,up`` on a crop: dynamic passages on both lines."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from crossover_twin.cli.main import main
from crossover_twin.core.calibration.data import from_passages
from crossover_twin.core.processing.params import ProcessingParams
from crossover_twin.core.processing.pipeline import process_streams
from crossover_twin.io.site_bag import read_site_bag


def test_dynamic_campaign_with_trains_on_both_lines(tmp_path: Path) -> None:
    out = tmp_path / "bag"
    rc = main(["campaign", "--site", "default", "--bearers", "42:54", "--truth", "dynamic", "--lines",
               "down,up", "--passages", "2", "--coaches", "0", "--speed", "40", "--logger-range", "16",
               "--logger-filter-order", "8", "--out", str(out)])
    assert rc == 0
    bag = read_site_bag(out)
    assert [p.line for p in bag.passages] == ["down", "up"]
    # the Up cess loggers ride on the Up rails' seats: the site chain reads them deflected by the
    # Up passage, hardly by the Down one (loggers that do not alias the nose impact: ±16 g, 8th order)
    found = process_streams(bag.layout, bag.streams, ProcessingParams(antialias_order=8))
    meas = from_passages(found, bag.layout, "t", lines=["down", "up"], speeds=[40.0, 40.0])
    rows = [i for i, s in enumerate(meas.sensors)
            if s.line == "up" and s.side == "cess" and 45 <= s.bearer <= 51]
    assert len(rows) >= 5
    pk = meas.peak[rows]  # NaN: below the logger's noise floor
    assert np.all(pk[:, 1] > 0.5e-3), pk
    assert np.all(np.isnan(pk[:, 0]) | (np.abs(pk[:, 0]) < pk[:, 1] / 4)), pk


def test_dynamic_up_train_on_a_crop_without_up_rails_is_one_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["campaign", "--site", "default", "--bearers", "1:20", "--truth", "dynamic", "--lines", "up",
               "--passages", "1", "--out", str(tmp_path / "b")])
    assert rc != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--lines" in err[0] and "up" in err[0], err
