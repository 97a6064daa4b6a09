"""analyze: a sensor's rate comes from its sample stamps, not from the log-time span with the idle
gaps between triggered records; ``--plot`` adds the along-track view."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from crossover_twin.analysis.bagtables import open_bag
from crossover_twin.core.sensors import SensorLayout, SensorSpec
from crossover_twin.io.site_bag import write_site_bag


def test_rate_from_the_stamps_of_records_with_gaps(tmp_path: Path) -> None:
    lay = SensorLayout.of([SensorSpec("D045_cess", "down", 45, "cess", -1.1, x_m=47.4756)])
    t0 = 1_700_000_000_000_000_000
    n = 800  # two records of 2 s at 400 Hz, 6 s apart
    t = np.concatenate([np.arange(n), np.arange(n) + 3200]) * 2_500_000 + t0
    a = np.full(t.size, 9.80665)
    write_site_bag(tmp_path / "bag", lay, {"D045_cess": (t, a)})
    rows = {r["name"]: r for r in open_bag(tmp_path / "bag").topics().rows()}
    r = rows["/site/sensors/D045_cess/imu"]
    assert r["rate_hz"] == pytest.approx(400.0, rel=1e-9)
    # the log-time span counts the idle 6 s: 1599 steps over 9.9975 s
    assert r["log_rate_hz"] == pytest.approx((2 * n - 1) / ((t[-1] - t[0]) * 1e-9), rel=1e-9)
    assert r["log_rate_hz"] < 200.0


def test_plot_writes_the_along_track_view(tmp_path: Path) -> None:
    from crossover_twin.cli.analyze import plot_all

    root = Path(__file__).resolve().parents[2]
    files = plot_all(open_bag(root / "bags" / "examples" / "site_example"), tmp_path / "plots")
    assert (tmp_path / "plots" / "along_track.png") in files
