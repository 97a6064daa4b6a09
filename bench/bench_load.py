"""Sustained load (issues 6, 9 and 20): 80 sensors x 400 Hz into the recorder, counting lost samples.

A publisher process (``python -m bench.bench_recorder publish``: 80 ``sensor_msgs/Imu`` topics,
reliable, the twin's SENSOR QoS, pre-serialised CDR published raw, paced at 400 Hz) streams for
``duration`` seconds into the recorder node as shipped (another process, zstd MCAP bag on disk).
Lost samples = published - recorded (target 0); the recorder also counts gaps in the
publishers' sequence numbers as it goes (its ``flushed: ...; k lost before the recorder``
lines), which gives the count lost up to any time of the run: the full run reports it at 5 min
and at 10 min from one run.

CPU = user + sys of each process from wait4 (start-up included), also as a fraction of one core
over the stream (target: recorder <= 0.5 core). ``recorder_vs_publisher`` = recorder CPU /
publisher CPU for the same stream in the same run (what recording costs against what producing
the stream costs). Where the recorder's CPU goes: each thread's CPU from /proc just before the
recorder is stopped (its Python thread: take, sequence check, MCAP write, chunk compression;
the Fast DDS threads: shared-memory and UDP receive, heartbeats and acknowledgements).

ours = recorder CPU s; baseline = the publisher's CPU s (the cost of producing what the recorder
takes in); ratio = baseline / ours. Quick: 20 s; full: 600 s; ``python -m bench.bench_load
--seconds S`` runs S seconds (development runs). The machine must be otherwise idle for a
meaningful zero: with 2 cores shared, a recorder starved of CPU for longer than its queue
(queue_depth 4000 = 10 s at 400 Hz) loses samples.
"""

from __future__ import annotations

import os
import random
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from bench.bench_recorder import start_recorder

ROOT = Path(__file__).resolve().parents[1]
N_SENSORS = 80
RATE = 400.0


def _thread_cpu_s(pid: int) -> dict[str, float]:
    """CPU seconds (user + sys) of each live thread of ``pid`` by thread name, summed over threads
    of one name with their numbers dropped (``dds.shm.123`` -> ``dds.shm``); {} off Linux."""
    out: dict[str, float] = {}
    tick = os.sysconf("SC_CLK_TCK")
    try:
        tasks = list(Path(f"/proc/{pid}/task").iterdir())
    except OSError:
        return out
    for t in tasks:
        try:
            stat = (t / "stat").read_text()
        except OSError:
            continue
        name = re.sub(r"[.]?\d+$", "", stat[stat.index("(") + 1:stat.rindex(")")]) or "?"
        fields = stat[stat.rindex(")") + 2:].split()
        out[name] = out.get(name, 0.0) + (int(fields[11]) + int(fields[12])) / tick
    return dict(sorted(out.items(), key=lambda kv: -kv[1]))


def _run(duration: float) -> dict:
    from crossover_twin.io import bags

    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1",
               ROS_DOMAIN_ID=str(random.randint(11, 101)))
    env.pop("CROSSOVER_TWIN_RECORDER_TAKE", None)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bag"
        rec = start_recorder(out, env)
        timeline: list[tuple[float, int, int]] = []  # (s since stream start, flushed, lost)
        t_start = [0.0]

        def pump() -> None:
            assert rec.stderr is not None
            for line in rec.stderr:
                m = re.search(r"flushed: (\d+) messages on \d+ topics(?:; (\d+) lost)?", line)
                if m:
                    timeline.append((time.monotonic() - t_start[0], int(m.group(1)), int(m.group(2) or 0)))

        threading.Thread(target=pump, daemon=True).start()
        try:
            t_start[0] = time.monotonic()
            load_start = os.getloadavg()[0]
            pub = subprocess.Popen([sys.executable, "-m", "bench.bench_recorder", "publish", str(N_SENSORS),
                                    str(RATE), str(duration)], env=env, cwd=ROOT, stdout=subprocess.PIPE,
                                   stderr=subprocess.DEVNULL, text=True, start_new_session=True)
            assert pub.stdout is not None
            published = 0
            for line in pub.stdout:
                m = re.search(r"PUBLISHED (\d+)", line)
                if m:
                    published = int(m.group(1))
            _, _, pub_usage = os.wait4(pub.pid, 0)
            stream_wall_s = time.monotonic() - t_start[0]
            load_end = os.getloadavg()[0]
            deadline = time.monotonic() + 30
            while (not timeline or timeline[-1][1] < published) and time.monotonic() < deadline:
                time.sleep(0.2)
            threads = _thread_cpu_s(rec.pid)
            os.killpg(rec.pid, signal.SIGINT)
            _, status, rec_usage = os.wait4(rec.pid, 0)
        finally:
            for p in (rec,):
                if p.poll() is None:
                    os.killpg(p.pid, signal.SIGKILL)
        recorded = sum(t.count for t in bags.bag_topics(out) if t.name.endswith("/imu")) \
            if (out / "metadata.yaml").exists() else 0

    def lost_at(t: float) -> int | None:
        before = [x for x in timeline if x[0] <= t]
        return before[-1][2] if before and timeline[-1][0] >= t else None

    return {
        "duration_s": duration, "published": published, "recorded": recorded, "lost": published - recorded,
        "lost_seq_gaps": timeline[-1][2] if timeline else None,
        "lost_by_300s": lost_at(300.0), "lost_by_600s": lost_at(600.0),
        "recorder_cpu_s": rec_usage.ru_utime + rec_usage.ru_stime,
        "publisher_cpu_s": pub_usage.ru_utime + pub_usage.ru_stime,
        "recorder_threads_cpu_s": {k: round(v, 2) for k, v in threads.items() if v >= 0.01},
        "recorder_maxrss_mb": rec_usage.ru_maxrss / 1024.0,
        "recorder_exit": os.waitstatus_to_exitcode(status),
        # a publisher short of CPU falls behind its 400 Hz and the stream lasts longer
        "stream_wall_s": round(stream_wall_s, 1),
        "load_avg_1min_start": round(load_start, 2), "load_avg_1min_end": round(load_end, 2),
    }


#: the issue's bound on the recorder for this stream [cores]
RECORDER_CORE_BOUND = 0.5


def run(quick: bool, duration: float | None = None) -> list[dict]:
    duration = duration or (20.0 if quick else 600.0)
    r = _run(duration)
    cores = r["recorder_cpu_s"] / duration
    pub_cores = r["publisher_cpu_s"] / duration
    vs_pub = r["recorder_cpu_s"] / r["publisher_cpu_s"] if r["publisher_cpu_s"] > 0 else None
    r["recorder_cores"], r["publisher_cores"] = round(cores, 3), round(pub_cores, 3)
    r["recorder_vs_publisher"] = None if vs_pub is None else round(vs_pub, 3)
    five = "" if r["lost_by_300s"] is None else f"; lost by 5 min {r['lost_by_300s']}"
    met = "met" if cores <= RECORDER_CORE_BOUND and r["lost"] == 0 else "not met"
    threads = ", ".join(f"{k} {v / duration:.2f}" for k, v in r["recorder_threads_cpu_s"].items()
                        if v / duration >= 0.005)
    return [{
        "name": "load_80x400",
        "what": f"{N_SENSORS} Imu topics x {RATE:.0f} Hz for {duration:.0f} s "
                f"({N_SENSORS * RATE:.0f} msg/s) from a publisher process into the recorder",
        "ours_s": r["recorder_cpu_s"],
        "baseline": "the publisher process's CPU for the same stream (same run)",
        "baseline_s": r["publisher_cpu_s"],
        "ratio": r["publisher_cpu_s"] / r["recorder_cpu_s"] if r["recorder_cpu_s"] > 0 else None,
        "dof": None,
        "steps": r["published"],
        "notes": (f"published {r['published']}, recorded {r['recorded']}, lost {r['lost']} (sequence gaps "
                  f"seen by the recorder {r['lost_seq_gaps']}){five}; recorder {cores:.2f} core, publisher "
                  f"{pub_cores:.2f} core (CPU s / stream s, start-up included), recorder / publisher CPU "
                  f"{'—' if vs_pub is None else f'{vs_pub:.2f}'}; zero loss and recorder <= "
                  f"{RECORDER_CORE_BOUND} core: {met}; the recorder's threads in cores: {threads}; "
                  f"recorder max RSS {r['recorder_maxrss_mb']:.0f} MB; the stream took "
                  f"{r['stream_wall_s']:.0f} s of wall time at load average {r['load_avg_1min_start']:.1f}"
                  f"-{r['load_avg_1min_end']:.1f} on {os.cpu_count()} cores (the machine's, not only ours)"),
        "extra": r,
    }]


if __name__ == "__main__":
    import argparse
    import json

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="the 600 s run")
    ap.add_argument("--seconds", type=float, help="stream for this many seconds instead")
    a = ap.parse_args()
    print(json.dumps(run(quick=not a.full, duration=a.seconds), indent=2))
