"""Sensor processing and site-bag reading throughput.

1. ``processing``: the whole chain (detection, windows, 2–40 Hz zero-phase band-pass, double
   integration, datum, axles, array speed) over an emulated campaign (20 sensors, 6 passages, also
   with ``quick``), in samples per second,
   against raw ``scipy.signal.sosfiltfilt`` of the same 2–40 Hz filter on the same samples.
2. ``bag read``: 80 sensors × 400 Hz × 10 min (1 min with ``quick``) written to a temporary site
   bag, then read back into arrays by :func:`read_site_bag` (chunks decoded in bulk); baseline:
   the same call with ``per_message=True`` (the rosbags reader and the generic CDR decoder, one
   message at a time); iterating the raw messages alone is in ``extra``.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
from scipy import signal

from bench._proc import loadavg as _loadavg
from crossover_twin.core.processing import process_streams
from crossover_twin.core.processing.filters import bandpass_sos
from crossover_twin.core.sensors import G0, MemsParams, SensorLayout, SensorSpec
from crossover_twin.core.sensors.synthetic import double_bowl_campaign
from crossover_twin.io.site_bag import SiteBagWriter, read_site_bag


def _processing(quick: bool) -> dict:
    del quick  # the chain's case is small at full size (the reference case); only the bag is cut
    n_s, n_p = 20, 6
    camp = double_bowl_campaign(n_sensors=n_s, n_passages=n_p, spacing_m=3.25, mems=MemsParams(range_g=4.0))
    n = sum(t.size for t, _ in camp.streams.values())
    process_streams(camp.layout, camp.streams)  # warm-up (numba, caches)
    sos = bandpass_sos(400.0)
    # CPU time, the best of 7 alternating rounds: a shared machine inflates single runs unevenly
    ours_all, base_all = [], []
    for _ in range(7):
        t0 = time.process_time()
        ps = process_streams(camp.layout, camp.streams)
        ours_all.append(time.process_time() - t0)
        t0 = time.process_time()
        for _, a in camp.streams.values():
            signal.sosfiltfilt(sos, a)
        base_all.append(time.process_time() - t0)
    ours, base = min(ours_all), min(base_all)
    return {
        "name": "processing chain",
        "what": f"{n_s} sensors x {n_p} passages at 400 Hz, {n} samples (CPU, best of 7 alternating rounds)",
        "ours_s": ours,
        "baseline": "scipy.signal.sosfiltfilt (2-40 Hz) on the same samples",
        "baseline_s": base,
        "ratio": base / ours,
        "dof": None,
        "steps": n,
        "notes": f"{n / ours:.3g} samples/s (chain) vs {n / base:.3g} samples/s (filter only): "
        f"{base / ours:.0%} of the filter's throughput "
        f"(target 30 %: {'met' if base / ours >= 0.3 else 'missed'}); "
        f"{len(ps)} passages found",
        "extra": {"samples_per_s": n / ours, "baseline_samples_per_s": n / base, "loadavg": _loadavg(),
                  "ours_cpu_s_all": [round(x, 4) for x in ours_all],
                  "baseline_cpu_s_all": [round(x, 4) for x in base_all]},
    }


def _bag(quick: bool) -> dict:
    n_s, fs = 80, 400.0
    minutes = 1.0 if quick else 10.0
    layout = SensorLayout.of(
        [
            SensorSpec(f"S{i:03d}", "down", i + 1, "cess" if i % 2 else "6ft", 0.0, x_m=0.65 * i)
            for i in range(n_s)
        ]
    )
    rng = np.random.default_rng(0)
    epoch = 1_559_347_200_000_000_000
    with tempfile.TemporaryDirectory(prefix="bench_sensors_") as d:
        path = Path(d) / "bag"
        t_w = time.perf_counter()
        with SiteBagWriter(path, layout) as w:
            block = int(10 * fs)
            for b in range(int(minutes * 60 * fs) // block):
                k = np.arange(b * block, (b + 1) * block)
                ns = epoch + np.rint(k / fs * 1e9).astype(np.int64)
                w.write_interleaved({s: (ns, G0 + rng.normal(0, 0.06, k.size)) for s in layout.ids})
        t_w = time.perf_counter() - t_w
        size = sum(f.stat().st_size for f in path.iterdir())
        # CPU time (the reads are single-threaded; a loaded machine inflates wall time unevenly)
        w0, t0 = time.perf_counter(), time.process_time()
        bag = read_site_bag(path)
        ours, ours_wall = time.process_time() - t0, time.perf_counter() - w0
        n = sum(t.size for t, _ in bag.streams.values())
        w0, t0 = time.perf_counter(), time.process_time()
        ref = read_site_bag(path, per_message=True)
        base, base_wall = time.process_time() - t0, time.perf_counter() - w0
        same = all(np.array_equal(ref.streams[k][0], bag.streams[k][0])
                   and np.array_equal(ref.streams[k][1], bag.streams[k][1]) for k in ref.streams)
        from rosbags.rosbag2 import Reader

        t0 = time.perf_counter()
        cnt = 0
        with Reader(path) as r:
            for _ in r.messages():
                cnt += 1
        raw = time.perf_counter() - t0
    return {
        "name": "site bag read",
        "what": f"{n_s} sensors x 400 Hz x {minutes:g} min ({n} Imu messages), CPU time",
        "ours_s": ours,
        "baseline": "read_site_bag(per_message=True): rosbags reader, each message decoded by the "
                    "generic CDR decoder",
        "baseline_s": base,
        "ratio": base / ours,
        "dof": None,
        "steps": n,
        "notes": f"{n / ours:.3g} samples/s into arrays "
        f"(target 1e6: {'met' if n / ours >= 1e6 else 'missed'}) "
        f"vs {n / base:.3g} per message; same "
        f"arrays: {same}; iterating the raw messages alone with rosbags: {raw:.1f} s; "
        f"bag {size / 1e6:.0f} MB (zstd), written in {t_w:.0f} s",
        "extra": {"samples_per_s": n / ours, "per_message_samples_per_s": n / base, "same_arrays": same,
                  "ours_wall_s": ours_wall, "per_message_wall_s": base_wall, "loadavg": _loadavg(),
                  "rosbags_raw_iteration_s": raw, "write_s": t_w, "bag_mb": size / 1e6, "raw_messages": cnt},
    }


def run(quick: bool) -> list[dict]:
    return [_processing(quick), _bag(quick)]
