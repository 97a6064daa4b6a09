"""``crossover-twin import``: the committed logger folder into a site bag, its summary, and the
site check of the bag (io/site_check.py) in ``process --site`` and ``calibrate``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from crossover_twin.cli.main import main
from crossover_twin.core.sensors.mems import G0
from crossover_twin.io.logger_csv import read_logger_csv
from crossover_twin.io.site import load_site
from crossover_twin.io.site_bag import read_site_bag
from crossover_twin.io.site_check import site_fingerprint, site_misfit

ROOT = Path(__file__).resolve().parents[2]
LOGGERS = ROOT / "bags" / "examples" / "loggers"
START = "1700000000"


def _import(out: Path, *extra: str) -> int:
    layout = str(LOGGERS / "sensors.yaml")
    return main(["import", str(LOGGERS), "--layout", layout, "--out", str(out), *extra])


def test_import_writes_the_bag_and_its_summary(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag_dir, js = tmp_path / "bag", tmp_path / "summary.json"
    assert _import(bag_dir, "--start", START, "--site", "default", "--json", str(js)) == 0
    text = capsys.readouterr().out
    assert "4 files" in text and "samples" in text and "gaps" in text
    bag = read_site_bag(bag_dir)
    assert bag.site == "default" and bag.site_fingerprint == site_fingerprint(load_site("default"))
    summary = json.loads(js.read_text())
    for f in summary["files"]:
        lg = read_logger_csv(LOGGERS / f"{f['sensor']}.csv")
        t, a = bag.streams[f["sensor"]]
        # every row became one sample, at the logger start + the CSV time, counts / 256 g
        assert t.size == lg.t_s.size == f["samples"]
        assert bag.t0_ns == pytest.approx((1_700_000_000 + lg.t_s[0]) * 1e9, abs=1e3)
        assert np.allclose(a, lg.counts[:, 2] / 256.0 * G0)
        assert f["rate_hz"] == pytest.approx(400.0, rel=1e-3)
    # the imported campaign processes: both passages, a speed from the array
    assert main(["process", str(bag_dir), "--json", str(tmp_path / "p.json"), "--site", "default"]) == 0
    p = json.loads((tmp_path / "p.json").read_text())
    assert len(p["passages"]) == 2 and all(x["speed_m_per_s"] for x in p["passages"])


def test_gaps_and_clock_notes_are_counted(tmp_path: Path) -> None:
    from crossover_twin.io.logger_csv import LoggerCsv, file_summary

    t = np.arange(4000) / 400.0
    t = np.concatenate([t[:1000], t[1100:]])  # 100 samples missing: one gap of 0.25 s
    lg = LoggerCsv(t * 1.01, np.zeros((t.size, 3)))  # and a clock 1 % slow
    s = file_summary("X", tmp_path / "x.csv", lg, 400.0)
    assert s.n_gaps == 1 and s.gap_s == pytest.approx(100 * 1.01 / 400.0, rel=1e-6)
    assert any("Hz" in n for n in s.notes)


def test_bad_imports_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # relative times without --start
    assert _import(tmp_path / "a") == 2
    err = capsys.readouterr().err
    assert "--start" in err and err.count("\n") == 1
    # a file that is no sensor of the layout
    d = tmp_path / "loggers"
    d.mkdir()
    (d / "D999_cess.csv").write_text("0,0,0,256\n0.0025,0,0,256\n")
    rc = main(
        [
            "import",
            str(d),
            "--layout",
            str(LOGGERS / "sensors.yaml"),
            "--out",
            str(tmp_path / "b"),
            "--start",
            START,
        ]
    )
    err = capsys.readouterr().err
    assert rc == 2 and "D999_cess.csv" in err and err.count("\n") == 1
    # the layout does not fit the site named
    assert _import(tmp_path / "c", "--start", START, "--site", "plain") == 2
    assert "does not fit the site" in capsys.readouterr().err
    assert not any((tmp_path / n).exists() for n in "abc")


def test_site_check_tells_sites_apart() -> None:
    default, plain = load_site("default"), load_site("plain")
    lay = read_site_bag(LOGGERS.parent / "site_example").layout
    assert site_fingerprint(default) != site_fingerprint(plain)
    # a fingerprint decides when there is one
    assert site_misfit(lay, site_fingerprint(default), default) is None
    assert "not for 'plain'" in str(site_misfit(lay, site_fingerprint(default), plain))
    # without one, the chainages: the example bag's are not the default site's
    assert "x_m" in str(site_misfit(lay, None, default))


def test_calibrate_refuses_another_sites_bag(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag_dir = tmp_path / "bag"
    assert _import(bag_dir, "--start", START, "--site", "default") == 0
    capsys.readouterr()
    rc = main(["calibrate", str(bag_dir), "--site", "plain", "--report", str(tmp_path / "rep")])
    err = capsys.readouterr().err
    assert rc == 2 and "fingerprint" in err and "--force" in err and err.count("\n") == 1
    assert not (tmp_path / "rep").exists()
