"""Fault injection across processes: ``kill -9`` one node of ``crossover-twin up`` in
the middle of a passage; the launcher must report it, restart it per its policy, and the run
must still finish its passages with a readable bag.

Each case runs a small graph (plain site cropped to 6 sleepers, dt 0.5 ms, 12 sensors at 400 Hz)
for two passages and kills one node during the first, at a moment read from the graph itself
(a node's log line or the launcher's), never after a blind sleep. Every process is in its own
process group and is killed with it when the test ends, pass or fail.

What is checked, per node killed:
* the launcher prints ``up: node NAME (pid P) died: signal 9 (SIGKILL)`` and ``up: restarted
  NAME (pid Q, ...)`` with Q != P, finishes both passages, and exits 1 with a last line
  ``up: failed: node NAME (pid P) signal 9 (SIGKILL)`` (a run in which a node died failed);
* the closing lines count each passage's sensor samples: published = recorded + lost, none lost
  where nothing could lose them, the recorded counts adding up to the bag's;
* the bag is readable (rosbags and the MCAP summary); every passage has exactly one
  BearerMotion (no passage result lost or counted twice) and no Imu sample is in it twice;
* recorder: the killed recorder's bag directory is left as it was (not clobbered), is recovered
  into ``bag.recovered``, and the restarted recorder wrote a separate, finalised ``bag.1``;
* track_simulator: the restarted node reloads the DegradationState from its state file and the
  TrackState it publishes carries the latest degradation revision.
"""

from __future__ import annotations

import os
import re
import signal
import time
from collections import Counter
from pathlib import Path

import pytest
from ros_testutil import PY, Proc, pick_domain, processes, ros_env

from crossover_twin.cli.up import RestartPolicy, describe_exit, restart_policies, segment_dir
from crossover_twin.errors import ConfigError

pytestmark = pytest.mark.ros

STATE_REVISION = 3


def _params(tmp: Path, restart: str = "on-failure") -> Path:
    site = "    site: plain\n    crop_x0_m: -0.1\n    crop_x1_m: 3.3\n"
    p = tmp / "twin.yaml"
    p.write_text(
        "/track_simulator:\n  ros__parameters:\n" + site
        + f"    state_file: {tmp / 'state.yaml'}\n    record_interval_s: 0.001\n"
        "/vehicle_contact:\n  ros__parameters:\n    dt_s: 0.0005\n    tolerance: 0.01\n"
        "    max_iterations: 4\n    record_interval_s: 0.001\n    answer_timeout_s: 3.0\n"
        "/bearer_sensors:\n  ros__parameters:\n" + site
        + "    default_every_n: 1\n    rest_s: 0.3\n    rate: 1.0\n"
        # calibrate_every 0: no passage waits for a calibration (test_ros_up_loop.py checks that)
        "/calibrator:\n  ros__parameters:\n    poll_period_s: 0.5\n    calibrate_every: 0\n"
        "/recorder:\n  ros__parameters:\n    flush_period_s: 0.2\n"
        f"/launcher:\n  ros__parameters:\n    restart: {restart}\n    max_restarts: 3\n    backoff_s: 0.2\n",
        encoding="utf-8")
    return p


def _seed_state(tmp: Path) -> None:
    """A state file with revision 3: what track_simulator must come back with after a kill."""
    from crossover_twin.core import degradation as dg
    from crossover_twin.nodes.track_simulator import write_state_file

    write_state_file(tmp / "state.yaml", dg.DegradationState(source="test seed"), STATE_REVISION)


def _wait_log(path: Path, pattern: str, timeout: float, up: Proc) -> None:
    """Wait until a node's log file has a line matching ``pattern`` (the file is the event)."""
    rx = re.compile(pattern)
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if path.exists() and any(rx.search(line) for line in path.read_text(errors="replace").splitlines()):
            return
        if up.p.poll() is not None:
            break
        time.sleep(0.05)
    raise AssertionError(f"no {pattern!r} in {path.name} within {timeout} s;\n{up.log()}")


def _pids(line: str) -> dict[str, int]:
    return {m.group(1): int(m.group(2)) for m in re.finditer(r"(\w+) \(pid (\d+)[,)]", line)}


def _imu_duplicates(bag: Path) -> int:
    from crossover_twin.io import bags

    seen: Counter[tuple[str, bytes]] = Counter()
    for topic, _, _, raw in bags.read_raw(bag):
        if topic.endswith("/imu"):
            seen[(topic, bytes(raw[4:12]))] += 1  # CDR header stamp (sec, nanosec)
    return sum(n - 1 for n in seen.values() if n > 1)


def _bearer_motion_ids(bag: Path) -> list[int]:
    from crossover_twin.io import bags

    return [int(m.passage_id) for _, _, m in bags.read_messages(bag, ["/twin/bearer_motion"])]


# --- where in the passage each node is killed ------------------------------------------------
# (log file to watch or None for the launcher's stdout, the pattern; {pid} = first passage id)
KILL_AT = {
    # vehicle_contact is computing coupling iteration 1 (track_simulator answered iteration 0)
    "vehicle_contact": ("track_simulator.log", r"passage {pid} iteration 0:"),
    # track_simulator is integrating iteration 1 (vehicle_contact sent it; on the plain track the
    # passage's result, which the FINAL forces then repeat)
    "track_simulator": ("vehicle_contact.log", r"passage {pid} iteration 1: residual"),
    # bearer_sensors is emitting the passage's samples at 400 Hz (takes ~1.6 s)
    "bearer_sensors": (None, "up: passage {pid} done"),
    # the calibrator is receiving the samples
    "calibrator": (None, "up: passage {pid} done"),
    # the recorder is recording the samples
    "recorder": (None, "up: passage {pid} done"),
}


@pytest.mark.parametrize("victim", list(KILL_AT))
def test_kill_node_mid_passage_is_restarted(tmp_path: Path, victim: str) -> None:
    params = _params(tmp_path)
    _seed_state(tmp_path)
    bag = tmp_path / "bag"
    logs = tmp_path / "logs"
    env = ros_env(pick_domain())
    env["CROSSOVER_TWIN_LOG_DIR"] = str(logs)
    with processes() as procs:
        up = Proc([PY, "-m", "crossover_twin.cli.main", "up", "--params", str(params), "--passages", "2",
                   "--record", str(bag), "--timeout", "60", "--stop-timeout", "5",
                   "--run-dir", str(tmp_path / "run")], env)
        procs.append(up)
        pids = _pids(up.wait_line("up: started", timeout=30))
        assert set(pids) == {"track_simulator", "vehicle_contact", "bearer_sensors", "calibrator", "recorder"}
        first = int(up.wait_line("up: passage", timeout=90).split()[2])
        log, pattern = KILL_AT[victim]
        pattern = pattern.format(pid=first)
        if log is None:
            up.wait_line(pattern, timeout=60)
        else:
            _wait_log(logs / log, pattern, 60, up)
        os.kill(pids[victim], signal.SIGKILL)
        died = up.wait_line(f"up: node {victim} (pid {pids[victim]}) died", timeout=20)
        assert died.endswith("signal 9 (SIGKILL)"), died
        restarted = up.wait_line(f"up: restarted {victim} (pid", timeout=20)
        assert _pids(restarted)[victim] != pids[victim]
        assert up.wait(timeout=120) == 1, up.log()
    out = "\n".join(up.lines)
    assert up.lines[-1] == f"up: failed: node {victim} (pid {pids[victim]}) signal 9 (SIGKILL)", out
    done = re.findall(r"up: passage (\d+) done", out)
    assert len(done) == 2 and len(set(done)) == 2, out

    from crossover_twin.io import bags

    if victim == "recorder":
        # the killed recorder's bag is left alone, recovered beside it; the new one is separate
        assert not (bag / "metadata.yaml").exists() and list(bag.glob("*.mcap"))
        rec = bag.with_name("bag.recovered")
        assert re.search(rf"up: recovered \d+ messages of {re.escape(str(bag))} into {re.escape(str(rec))}",
                         out)
        assert sum(t.count for t in bags.bag_topics(rec)) > 0
        seg = segment_dir(bag, 1)
        assert (seg / "metadata.yaml").exists()
        ids = _bearer_motion_ids(rec) + _bearer_motion_ids(seg)
        for b in (rec, seg):
            assert _imu_duplicates(b) == 0
        assert int(done[1]) in _bearer_motion_ids(seg)
    else:
        ids = _bearer_motion_ids(bag)
        assert _imu_duplicates(bag) == 0
        from mcap.reader import make_reader

        with next(bag.glob("*.mcap")).open("rb") as fh:
            summary = make_reader(fh, validate_crcs=True).get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == sum(t.count for t in bags.bag_topics(bag))
    # every passage result once: the recorder may have missed one only while it was dead
    counts = Counter(ids)
    assert all(n == 1 for n in counts.values()), counts
    if victim != "recorder":
        assert set(counts) == {int(d) for d in done}, (counts, done)

    if victim == "track_simulator":
        ts_log = (logs / "track_simulator.log").read_text()
        assert ts_log.count(f"reloaded degradation revision {STATE_REVISION}") == 2, ts_log[-3000:]
        states = [int(m.degradation_revision) for _, _, m in bags.read_messages(bag, ["/twin/track_state"])]
        degs = [int(m.revision) for _, _, m in bags.read_messages(bag, ["/twin/degradation"])]
        assert states and states[-1] == max([STATE_REVISION, *degs]), (states, degs)
    if victim == "bearer_sensors":
        # the second passage's samples are all there (the first's, cut by the kill, are not)
        n2 = int(re.search(rf"up: passage {done[1]}: (\d+) sensor samples published", out).group(1))
        n_imu = sum(t.count for t in bags.bag_topics(bag) if t.name.endswith("/imu"))
        assert n_imu >= n2 > 1000
        assert f"up: passage {done[0]}: sensor samples not all published" in out

    # the loss per passage: the recorded counts are the bag's own (no sample twice, none invented)
    segs = [bag.with_name("bag.recovered"), segment_dir(bag, 1)] if victim == "recorder" else [bag]
    n_bag = sum(t.count for b in segs for t in bags.bag_topics(b) if t.name.endswith("/imu"))
    counted = _passage_counts(out)
    assert set(counted) >= ({int(done[1])} if victim == "bearer_sensors" else {int(d) for d in done}), out
    outside = re.search(r"up: (\d+) recorded sensor samples belong to no announced passage", out)
    assert sum(rec for _, rec, _ in counted.values()) + (int(outside.group(1)) if outside else 0) == n_bag
    for pid, (pub, rec, lost) in counted.items():
        assert pub == rec + lost, (pid, pub, rec, lost)
        if victim != "recorder" or pid == int(done[1]):
            # nothing could lose these: the recorder was up and matched all along
            assert lost == 0, (victim, pid, pub, rec, lost)


def _passage_counts(out: str) -> dict[int, tuple[int, int, int]]:
    """passage id -> (published, recorded, lost) from the launcher's closing lines."""
    return {int(m.group(1)): (int(m.group(2)), int(m.group(3)), int(m.group(4))) for m in re.finditer(
        r"up: passage (\d+): (\d+) sensor samples published, (\d+) recorded, (\d+) lost", out)}


def test_ctrl_c_mid_passage_counts_what_was_recorded(tmp_path: Path) -> None:
    """SIGINT to the launcher while passage 1's samples stream: every node stops on SIGINT, the
    bag is finalised, the closing lines say passage 2 never ran, and the exit code says the
    run was interrupted (128 + 2)."""
    params = _params(tmp_path)
    bag = tmp_path / "bag"
    env = ros_env(pick_domain())
    with processes() as procs:
        up = Proc([PY, "-m", "crossover_twin.cli.main", "up", "--params", str(params), "--passages", "2",
                   "--record", str(bag), "--timeout", "60", "--stop-timeout", "5",
                   "--run-dir", str(tmp_path / "run")], env)
        procs.append(up)
        first = int(up.wait_line("up: passage", timeout=90).split()[2])
        up.wait_line(f"up: passage {first} done", timeout=60)
        up.signal(signal.SIGINT)
        assert up.wait(timeout=60) == 128 + signal.SIGINT, up.log()
    out = "\n".join(up.lines)
    assert not any(line.startswith("up: failed") for line in up.lines), out  # every node stopped on SIGINT
    assert (bag / "metadata.yaml").exists()
    assert f"up: passage {first} ran on degradation revision 0" in out, out
    assert len([line for line in up.lines if re.fullmatch(r"up: passage \d+ published", line)]) == 1, out
    from crossover_twin.io import bags

    n_bag = sum(t.count for t in bags.bag_topics(bag) if t.name.endswith("/imu"))
    counted = _passage_counts(out)
    if first in counted:  # its emitted note came before the signal: counted per sensor
        pub, rec, lost = counted[first]
        assert pub == rec + lost and rec <= n_bag
    else:
        assert f"up: passage {first}: sensor samples not all published" in out, out


def test_policy_never_stops_the_graph(tmp_path: Path) -> None:
    params = _params(tmp_path, restart="never")
    env = ros_env(pick_domain())
    with processes() as procs:
        up = Proc([PY, "-m", "crossover_twin.cli.main", "up", "--params", str(params),
                   "--timeout", "60", "--stop-timeout", "5"], env)
        procs.append(up)
        pids = _pids(up.wait_line("up: started", timeout=30))
        up.wait_line("up: graph matched", timeout=90)
        os.kill(pids["calibrator"], signal.SIGKILL)
        up.wait_line(f"up: node calibrator (pid {pids['calibrator']}) died: signal 9 (SIGKILL)", timeout=20)
        up.wait_line("up: calibrator: restart policy never: shutting down", timeout=5)
        assert up.wait(timeout=60) == 1
        assert not any(line.startswith(("up: restarted", "up: restarting")) for line in up.lines)
        for pid in pids.values():  # every node is gone with the launcher
            with pytest.raises(ProcessLookupError):
                os.kill(pid, 0)


# --- the policy itself (no ROS) --------------------------------------------------------------

def test_restart_policies_from_params() -> None:
    doc = {"/launcher": {"ros__parameters": {
        "restart": "always", "max_restarts": 2, "backoff_s": 0.5, "backoff_max_s": 1.5,
        "recorder": {"restart": "never"}}}}
    pol = restart_policies(doc, "t.yaml")
    assert pol["calibrator"] == RestartPolicy("always", 2, 0.5, 1.5)
    assert pol["recorder"] == RestartPolicy("never", 2, 0.5, 1.5)
    assert [pol["calibrator"].delay_s(k) for k in range(4)] == [0.5, 1.0, 1.5, 1.5]
    assert restart_policies({}, "t.yaml")["track_simulator"] == RestartPolicy()


@pytest.mark.parametrize(("block", "field"), [
    ({"restart": "sometimes"}, "restart"),
    ({"max_restarts": -1}, "max_restarts"),
    ({"max_restarts": 1.5}, "max_restarts"),
    ({"backoff_s": "1"}, "backoff_s"),
    ({"backoff_s": 5.0, "backoff_max_s": 1.0}, "backoff_max_s"),
    ({"restrat": "always"}, "restrat"),
    ({"recorder": {"restart": "twice"}}, "recorder.restart"),
    ({"recorder": 3}, "recorder"),
])
def test_bad_restart_policy_is_one_line_error(block: dict, field: str) -> None:
    with pytest.raises(ConfigError) as e:
        restart_policies({"/launcher": {"ros__parameters": block}}, "twin.yaml")
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith("twin.yaml: ") and f"ros__parameters.{field} = " in msg


def test_describe_exit() -> None:
    assert describe_exit(-9) == "signal 9 (SIGKILL)"
    assert describe_exit(3) == "exit code 3"
    assert describe_exit(0) == "exit code 0"


def test_launcher_keeps_dds_on_localhost_unless_set() -> None:
    from crossover_twin.cli.up import discovery_env

    env, note = discovery_env({"PATH": "/bin"})
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST" and "default" in note
    env, note = discovery_env({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"})
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET" and "environment" in note


def test_enclaves_option_checks_the_keystore(tmp_path: Path) -> None:
    """SROS2 cannot run here (docs/security.md); the launcher's keystore check can be tested."""
    from crossover_twin.cli.up import security_env

    nodes = ["track_simulator", "calibrator"]
    with pytest.raises(ConfigError, match="enclaves/"):
        security_env({}, tmp_path, nodes)
    (tmp_path / "enclaves" / "crossover_twin" / "track_simulator").mkdir(parents=True)
    with pytest.raises(ConfigError, match="enclave /crossover_twin/calibrator"):
        security_env({}, tmp_path, nodes)
    for n in ("calibrator", "launcher"):
        (tmp_path / "enclaves" / "crossover_twin" / n).mkdir(parents=True)
    env: dict[str, str] = {}
    security_env(env, tmp_path, nodes)
    assert env == {"ROS_SECURITY_KEYSTORE": str(tmp_path), "ROS_SECURITY_ENABLE": "true",
                   "ROS_SECURITY_STRATEGY": "Enforce"}


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as fh:
            return fh.read().split(") ")[-1][:1] not in ("Z", "X")  # a zombie has exited
    except FileNotFoundError:
        return False


def test_nodes_die_with_a_killed_launcher(tmp_path: Path) -> None:
    """kill -9 of the launcher must not leave its nodes running headless (they run in their
    own sessions, so only PR_SET_PDEATHSIG takes them down)."""
    params = _params(tmp_path, restart="never")
    env = ros_env(pick_domain())
    with processes() as procs:
        up = Proc([PY, "-m", "crossover_twin.cli.main", "up", "--params", str(params),
                   "--run-dir", str(tmp_path / "run")], env)
        procs.append(up)
        pids = _pids(up.wait_line("up: started", timeout=30))
        assert {"track_simulator", "vehicle_contact", "bearer_sensors", "calibrator"} <= set(pids)
        assert all(_alive(p) for p in pids.values())
        os.kill(up.p.pid, signal.SIGKILL)
        up.p.wait(timeout=10)
        end = time.monotonic() + 30
        while time.monotonic() < end and any(_alive(p) for p in pids.values()):
            time.sleep(0.1)
        left = {n: p for n, p in pids.items() if _alive(p)}
        for p in left.values():  # clean up before failing
            os.kill(p, signal.SIGKILL)
        assert not left, f"nodes left running after the launcher was killed: {left}"
