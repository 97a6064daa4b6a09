"""Regenerate bags/examples/loggers: four logger CSV files and their sensors.yaml, for the README's
``crossover-twin import`` example.

The data are a synthetic campaign of the default site (``crossover-twin campaign --site default
--bearers 38:58 --passages 3 --seed 5``): four of its emulated loggers (Down bearers 42, 46 and 50
cess, 46 6ft), written as triggered X16-type loggers write them — one CSV per logger, seconds
from the logger start and raw counts (256 per g), a record around each of the first two train
passages and nothing in between (the import reports those as gaps). Run from the repository root::

    .venv/bin/python bags/examples/make_example_loggers.py
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from crossover_twin.core.sensors.layout import SensorLayout  # noqa: E402
from crossover_twin.core.sensors.mems import G0  # noqa: E402
from crossover_twin.io.site_bag import layout_to_yaml_text, read_site_bag  # noqa: E402

SENSORS = ("D042_cess", "D046_cess", "D046_6ft", "D050_cess")
WINDOW_S = (-5.0, 8.0)  # record from 5 s before a passage event to 8 s after it
PASSAGES = 2
COUNTS_PER_G = 256.0
START_UNIX_S = 1_700_000_000  # the campaign's clock origin (cli/campaign.py)


def main(out: Path) -> Path:
    with tempfile.TemporaryDirectory() as tmp:
        bag_dir = Path(tmp) / "bag"
        subprocess.run(
            [sys.executable, "-m", "crossover_twin.cli.main", "campaign", "--site", "default",
             "--bearers", "38:58", "--passages", "3", "--seed", "5", "--out", str(bag_dir)],
            check=True,
        )
        bag = read_site_bag(bag_dir)
    t_ev = [(e.t_ns - bag.t0_ns) * 1e-9 for e in sorted(bag.passages, key=lambda e: e.t_ns)][:PASSAGES]
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    t_start = bag.t0_ns * 1e-9 - START_UNIX_S  # the logger start is the campaign's clock origin
    for sid in SENSORS:
        t, a = bag.streams[sid]
        keep = np.zeros(t.size, bool)
        for te in t_ev:
            keep |= (t >= te + WINDOW_S[0]) & (t < te + WINDOW_S[1])
        counts = np.rint(a[keep] / G0 * COUNTS_PER_G).astype(int)
        rows = [f"{ti + t_start:.4f},0,0,{c}" for ti, c in zip(t[keep], counts, strict=True)]
        head = (
            f";Title, synthetic X16-type logger {sid} (crossover_twin example)\n"
            f";Sample rate 400 Hz, full resolution {COUNTS_PER_G:g} counts/g, z up\n"
            f";Start time (Unix s) {START_UNIX_S}\n"
            "Time,Ax,Ay,Az\n"
        )
        (out / f"{sid}.csv").write_text(head + "\n".join(rows) + "\n", encoding="utf-8")
    lay = SensorLayout.of([bag.layout[s] for s in SENSORS])
    (out / "sensors.yaml").write_text(layout_to_yaml_text(lay), encoding="utf-8")
    print(f"wrote {out}: {len(SENSORS)} loggers, {len(t_ev)} passages")
    return out


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent / "loggers")
