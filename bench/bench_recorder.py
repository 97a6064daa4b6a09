"""Recorder load: N Imu topics at 400 Hz from another process into the recorder's MCAP bag.

ours = the recorder as shipped (data subscriptions polled with take, no executor callback per
message); baseline = the same recorder with one rclpy EventsExecutor callback per message
(``CROSSOVER_TWIN_RECORDER_TAKE=callback``), in the same run. Time is the
recorder process's CPU (user + sys, from wait4) for the whole recording, start-up included.
Lost samples = published - recorded. The publisher's CPU (user + sys of its process, from the
children's rusage) is measured in the same run: ``recorder_vs_publisher`` is the recorder's CPU
over the publisher's for the same stream (the ratio the recorder is judged by; 1 = the recorder costs
what producing the stream costs). Full: 80 sensors x 400 Hz x 20 s (32 000 msg/s, the site's
sensor count); quick: 20 sensors x 400 Hz x 4 s.

The publisher side is ``python -m bench.bench_recorder publish N RATE SECONDS``.
"""

from __future__ import annotations

import os
import random
import re
import resource
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _publish(n_sensors: int, rate: float, duration: float) -> None:
    """The sensor stream as bearer_sensors sends it: per sensor ``sensor_msgs/Imu`` on
    ``/site/sensors/sNN/imu`` (frame_id = sensor id, stamp = sample time, z acceleration about
    g with noise), the twin's SENSOR QoS, paced at ``rate`` per sensor. The CDR bytes are built
    once per message, a second of samples per sensor at a time (io/site_bag.encode_imu, as
    bearer_sensors does), and published raw: no message object, no serialisation per publish."""
    import numpy as np
    import rclpy
    from rclpy.duration import Duration
    from sensor_msgs.msg import Imu

    from crossover_twin.io.site_bag import encode_imu
    from crossover_twin.nodes import qos, topics
    from crossover_twin.nodes.graph import use_twin_dds_profile, wait_for_subscribers

    use_twin_dds_profile()  # config/fastdds.xml: 100 ms heartbeat
    rclpy.init()
    node = rclpy.create_node("bench_publisher")
    ids = [f"s{i:02d}" for i in range(n_sensors)]
    pubs = [node.create_publisher(Imu, topics.imu_topic(sid), qos.SENSOR) for sid in ids]
    for p in pubs:
        if not wait_for_subscribers(node, p, 1, timeout_s=60.0):
            print("NOT_MATCHED", flush=True)
            return
    rng = np.random.default_rng(1)
    block = max(1, int(round(rate)))  # samples per sensor built at a time (1 s)
    total = int(duration * rate) + 1  # samples per sensor: k = 0 .. duration * rate
    t0_ns, t0, k = time.time_ns(), time.monotonic(), 0
    while k < total:
        m = min(block, total - k)
        stamps = t0_ns + np.rint((k + np.arange(m)) / rate * 1e9).astype(np.int64)
        rows = [[r.tobytes() for r in encode_imu(stamps, sid, 9.80665 + 0.05 * rng.standard_normal(m))]
                for sid in ids]
        for j in range(m):
            while time.monotonic() < t0 + (k + j) / rate:
                time.sleep(0.0003)
            for p, r in zip(pubs, rows, strict=True):
                p.publish(r[j])
        k += m
    # reliable: stay until every subscriber has acknowledged every sample (a writer that goes
    # away earlier takes its unacknowledged samples with it)
    acked = all(p.wait_for_all_acked(Duration(seconds=30)) for p in pubs)
    print(f"PUBLISHED {k * n_sensors} acked={acked}", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


def start_recorder(out: Path, env: dict[str, str]) -> subprocess.Popen[str]:
    """The recorder node as shipped, writing ``out``, in its own process group; its log lines
    (``flushed: ...``) come on stderr."""
    return subprocess.Popen([sys.executable, "-m", "crossover_twin.nodes.recorder", "--ros-args",
                             "-p", f"output:={out}", "-p", "discovery_period_s:=0.2"],
                            env=env, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)


def _one(take: str, n_sensors: int, rate: float, duration: float) -> dict[str, float]:
    from crossover_twin.io import bags

    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1",
               ROS_DOMAIN_ID=str(random.randint(11, 101)), CROSSOVER_TWIN_RECORDER_TAKE=take)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bag"
        rec = start_recorder(out, env)
        flushed = [0]

        def pump() -> None:
            assert rec.stderr is not None
            for line in rec.stderr:
                m = re.search(r"flushed: (\d+) messages", line)
                if m:
                    flushed[0] = int(m.group(1))

        threading.Thread(target=pump, daemon=True).start()
        before = resource.getrusage(resource.RUSAGE_CHILDREN)  # the recorder is not reaped yet
        pub = subprocess.run([sys.executable, "-m", "bench.bench_recorder", "publish", str(n_sensors),
                              str(rate), str(duration)], env=env, cwd=ROOT, capture_output=True, text=True,
                             timeout=duration + 120)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        pub_cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        m = re.search(r"PUBLISHED (\d+)", pub.stdout)
        published = int(m.group(1)) if m else 0
        deadline = time.monotonic() + 15
        while flushed[0] < published and time.monotonic() < deadline:
            time.sleep(0.2)
        os.killpg(rec.pid, signal.SIGINT)
        _, status, usage = os.wait4(rec.pid, 0)
        recorded = sum(t.count for t in bags.bag_topics(out)) if (out / "metadata.yaml").exists() else 0
    return {"cpu_s": usage.ru_utime + usage.ru_stime, "published": published, "recorded": recorded,
            "exit": os.waitstatus_to_exitcode(status), "publisher_cpu_s": pub_cpu}


def run(quick: bool) -> list[dict]:
    n_sensors, rate, duration = (20, 400.0, 4.0) if quick else (80, 400.0, 20.0)
    ours = _one("poll", n_sensors, rate, duration)
    base = _one("callback", n_sensors, rate, duration)
    msgs = n_sensors * rate
    return [{
        "name": "recorder_load",
        "what": (f"{n_sensors} Imu topics x {rate:.0f} Hz x {duration:.0f} s ({msgs:.0f} msg/s) "
                 "from another process into the recorder"),
        "ours_s": ours["cpu_s"],
        "baseline": "same recorder, one EventsExecutor callback per message",
        "baseline_s": base["cpu_s"],
        "ratio": base["cpu_s"] / ours["cpu_s"] if ours["cpu_s"] > 0 else None,
        "dof": None,
        "steps": ours["published"],
        "recorder_vs_publisher": (ours["cpu_s"] / ours["publisher_cpu_s"]
                                  if ours["publisher_cpu_s"] > 0 else None),
        "notes": (f"recorder CPU s; recorder / publisher CPU {ours['cpu_s']:.2f} / "
                  f"{ours['publisher_cpu_s']:.2f} s; lost samples: "
                  f"ours {ours['published'] - ours['recorded']}, "
                  f"baseline {base['published'] - base['recorded']}; ours used "
                  f"{ours['cpu_s'] / duration:.2f} core-s per s of stream (start-up included)"),
        "extra": {"ours": ours, "baseline": base},
    }]


if __name__ == "__main__":
    if len(sys.argv) == 5 and sys.argv[1] == "publish":
        _publish(int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4]))
    else:
        import json

        print(json.dumps(run(quick="--quick" in sys.argv), indent=2))
