"""Recorder across processes: records discovered /site and /twin topics into a bag that rosbags
and mcap both read; finalises on SIGINT; after SIGKILL the flushed part is recoverable."""

from __future__ import annotations

import re
import signal
from pathlib import Path

import pytest
from ros_helper_publisher import LAYOUT
from ros_testutil import HERE, PY, Proc, pick_domain, processes, ros_env

from crossover_twin.io import bags
from crossover_twin.nodes import topics

pytestmark = pytest.mark.ros

SENSOR = "d45_6ft"
IMU = topics.imu_topic(SENSOR)


def _recorder(out: Path, env: dict[str, str], flush_s: float) -> Proc:
    return Proc([PY, "-m", "crossover_twin.nodes.recorder", "--ros-args", "-p", f"output:={out}",
                 "-p", "discovery_period_s:=0.1", "-p", f"flush_period_s:={flush_s}"], env)


def _flushed(line: str) -> int:
    m = re.search(r"flushed: (\d+) messages", line)
    assert m, line
    return int(m.group(1))


def _imu_x_from_mcap(mcap_file: Path) -> list[float]:
    """Decode the Imu samples with the mcap library (CRCs validated), independent of rosbags."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    xs = []
    with mcap_file.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()], validate_crcs=True)
        for _, channel, _, msg in reader.iter_decoded_messages(topics=[IMU]):
            assert channel.topic == IMU
            xs.append(msg.linear_acceleration.x)
    return xs


def test_recorder_sigint_finalises_readable_bag(tmp_path: Path) -> None:
    n = 400
    out = tmp_path / "bag"
    env = ros_env(pick_domain())
    with processes() as procs:
        pub = Proc([PY, str(HERE / "ros_helper_publisher.py"), str(n), "400", SENSOR], env)
        procs.append(pub)
        pub.wait_line("DEGRADATION_PUBLISHED", timeout=30)
        rec = _recorder(out, env, 0.2)
        procs.append(rec)
        pub.wait_line("IMU_MATCHED", timeout=40)  # the recorder's raw subscription matched
        pub.wait_line("IMU_DONE", timeout=30)
        # Wait (on the recorder's own report) until every sample is in, then stop it with SIGINT.
        while _flushed(rec.wait_line("flushed:", timeout=20, stderr=True, contains=True)) < n + 2:
            pass
        rec.signal(signal.SIGINT)
        assert rec.wait(timeout=20) == 0, rec.log()

    assert (out / "metadata.yaml").is_file()
    info = {t.name: t for t in bags.bag_topics(out)}
    assert set(info) == {topics.DEGRADATION, IMU, topics.SENSOR_LAYOUT}
    assert info[IMU].count == n and info[topics.DEGRADATION].count == 1
    # The latched layout was recorded and also written as the bag's sensors.yaml (DESIGN §6).
    assert (out / "sensors.yaml").read_text() == LAYOUT.format(sensor=SENSOR)
    # Real offered QoS of the publishers as DDS discovery reports them (history/depth are not
    # part of discovery: rmw reports UNKNOWN/0, exactly as rosbag2 records them), and
    # rosidl-equal type hashes.
    deg_q, imu_q = info[topics.DEGRADATION].qos_profiles[0], info[IMU].qos_profiles[0]
    assert (deg_q.durability.name, deg_q.reliability.name) == ("TRANSIENT_LOCAL", "RELIABLE")
    assert (imu_q.durability.name, imu_q.reliability.name) == ("VOLATILE", "RELIABLE")
    assert info[topics.DEGRADATION].rihs01 == bags.type_hash("crossover_twin_msgs/msg/DegradationState")
    assert info[IMU].rihs01 == bags.type_hash("sensor_msgs/msg/Imu")

    # rosbags AnyReader (types from the bag itself) ...
    from rosbags.highlevel import AnyReader

    with AnyReader([out]) as r:
        msgs = {c.topic: [r.deserialize(raw, c.msgtype) for _, _, raw in r.messages(connections=[c])]
                for c in r.connections if c.topic != topics.SENSOR_LAYOUT}
    assert [m.linear_acceleration.x for m in msgs[IMU]] == [float(i) for i in range(n)]
    deg = msgs[topics.DEGRADATION][0]
    assert deg.revision == 7 and [(v.bearer, v.side, v.gap_m) for v in deg.voids] == [(45, "6ft", 3e-3),
                                                                                       (50, "cess", 1.5e-3)]
    # ... and mcap + mcap-ros2-support read the same file.
    assert _imu_x_from_mcap(next(out.glob("*.mcap"))) == [float(i) for i in range(n)]


def test_recorder_sigkill_then_recover(tmp_path: Path) -> None:
    n = 2000  # 5 s at 400 Hz: the recorder is killed in the middle
    out = tmp_path / "bag"
    env = ros_env(pick_domain())
    with processes() as procs:
        pub = Proc([PY, str(HERE / "ros_helper_publisher.py"), str(n), "400", SENSOR], env)
        procs.append(pub)
        pub.wait_line("DEGRADATION_PUBLISHED", timeout=30)
        rec = _recorder(out, env, 0.2)
        procs.append(rec)
        pub.wait_line("IMU_MATCHED", timeout=40)
        flushed = 0
        while flushed < 400:
            flushed = _flushed(rec.wait_line("flushed:", timeout=20, stderr=True, contains=True))
        rec.signal(signal.SIGKILL)
        rec.wait(timeout=10)
        assert "IMU_DONE" not in "\n".join(pub.lines), "stream ended before the kill: not mid-recording"

    assert not (out / "metadata.yaml").exists()  # killed: never finalised
    with pytest.raises(bags.BagError, match="metadata.yaml is missing"):
        bags.bag_topics(out)
    res = bags.recover(out)
    assert res.per_topic.get(topics.DEGRADATION) == 1
    n_imu = res.per_topic[IMU]
    assert res.messages >= flushed, (res.messages, flushed)  # everything reported flushed was recovered
    assert n_imu < n
    xs = [m.linear_acceleration.x for _, _, m in bags.read_messages(res.path, [IMU])]
    assert xs == [float(i) for i in range(n_imu)]  # a gap-free prefix of the stream
    assert _imu_x_from_mcap(next(res.path.glob("*.mcap"))) == xs
    imu_q = {t.name: t for t in bags.bag_topics(res.path)}[IMU].qos_profiles[0]
    assert (imu_q.durability.name, imu_q.reliability.name) == ("VOLATILE", "RELIABLE")


@pytest.mark.parametrize("compress", [False, True])
def test_fast_write_path_equals_rosbags_writer(tmp_path: Path, compress: bool) -> None:
    """BagWriter.write_raw writes MCAP message records and closes chunks itself (recorder
    throughput); the file must hold, record for record, what rosbags' own Writer.write,
    close_chunk and close write, with flushes between and chunks closed at 1 MiB."""
    from mcap.reader import make_reader
    from mcap.records import Metadata
    from mcap.stream_reader import StreamReader

    msgs = [(f"/site/sensors/s{k % 7}/imu", 1_000_000_000 + 2_500_000 * k, bytes([k % 251]) * (40 + k % 9))
            for k in range(40000)]  # 2.6 MB: chunks closed at 1 MiB and by the flushes
    fast = bags.BagWriter(tmp_path / "fast", compress=compress).open()
    slow = bags.BagWriter(tmp_path / "slow", compress=compress).open()
    slow._mcap = None  # rosbags' own path throughout: Writer.write, close_chunk, close
    for w in (fast, slow):
        for k in range(7):
            w.add_topic(f"/site/sensors/s{k}/imu", "sensor_msgs/msg/Imu")
    for i, (topic, t, data) in enumerate(msgs):
        fast.write_raw(topic, t, data)
        slow._writer.write(slow._topics[topic].connection, t, data)  # rosbags' own path
        slow._topics[topic].count += 1
        if i % 17000 == 16999:
            assert fast.counts() == slow.counts()
            fast.flush()
            slow.flush()
    fast.add_topic("/site/late", "std_msgs/msg/String")  # a last chunk with no messages
    slow.add_topic("/site/late", "std_msgs/msg/String")
    fast.close()
    slow.close()

    def records(d: Path) -> list[object]:
        with next(d.glob("*.mcap")).open("rb") as fh:
            # the Metadata record holds the file's own name (fast.mcap / slow.mcap)
            return [r for r in StreamReader(fh, emit_chunks=True).records if not isinstance(r, Metadata)]

    fast_records = records(tmp_path / "fast")
    assert len(fast_records) > 20
    assert fast_records == records(tmp_path / "slow")

    with next((tmp_path / "fast").glob("*.mcap")).open("rb") as fh:
        r = make_reader(fh, validate_crcs=True)
        assert [(c.topic, m.log_time, m.data) for _, c, m in r.iter_messages(log_time_order=False)] == msgs
        summary = r.get_summary()
        assert summary is not None and len(summary.chunk_indexes) >= 4
    assert {t.name: t.count for t in bags.bag_topics(tmp_path / "fast")} == \
        {t.name: t.count for t in bags.bag_topics(tmp_path / "slow")}
    assert (tmp_path / "fast" / "metadata.yaml").read_text().replace("fast", "slow") == \
        (tmp_path / "slow" / "metadata.yaml").read_text()


def test_reading_an_absent_topic_yields_nothing(tmp_path: Path) -> None:
    """rosbags reads every connection when given an empty list; ours must not."""
    with bags.BagWriter(tmp_path / "b") as w:
        w.add_topic(IMU, "sensor_msgs/msg/Imu")
        w.write_raw(IMU, 1, bytes(8))
    assert list(bags.read_raw(tmp_path / "b", ["/twin/bearer_motion"])) == []
    assert list(bags.read_messages(tmp_path / "b", ["/twin/bearer_motion"])) == []
    assert len(list(bags.read_raw(tmp_path / "b", [IMU]))) == 1


def test_bag_schemas_are_ros2msg_for_foxglove(tmp_path: Path) -> None:
    """docs/foxglove.md: our MCAP channels are cdr with ros2msg schemas holding the full
    definitions (nested types too), so Foxglove decodes them without ROS; checked with the mcap
    reader and decoded with mcap-ros2-support."""
    from crossover_twin_msgs.msg import DegradationState, VoidEntry
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu

    imu = Imu()
    imu.linear_acceleration.z = 9.81
    deg = DegradationState(revision=4, voids=[VoidEntry(line="down", bearer=3, side="cess", gap_m=2e-3)])
    with bags.BagWriter(tmp_path / "b") as w:
        w.add_topic(IMU, "sensor_msgs/msg/Imu")
        w.add_topic(topics.DEGRADATION, "crossover_twin_msgs/msg/DegradationState")
        w.write_raw(IMU, 10, serialize_message(imu))
        w.write_raw(topics.DEGRADATION, 20, serialize_message(deg))
    with next((tmp_path / "b").glob("*.mcap")).open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()], validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None
        assert reader.get_header().profile == "ros2"
        schemas = {s.name: s for s in summary.schemas.values()}
        for ch in summary.channels.values():
            assert ch.message_encoding == "cdr"
            assert summary.schemas[ch.schema_id].encoding == "ros2msg"
        imu_def = schemas["sensor_msgs/msg/Imu"].data.decode()
        assert "geometry_msgs/Vector3 linear_acceleration" in imu_def and "MSG: std_msgs/Header" in imu_def
        assert "MSG: crossover_twin_msgs/VoidEntry" in schemas["crossover_twin_msgs/msg/DegradationState"
                                                                ].data.decode()
        got = {c.topic: m for _, c, _, m in reader.iter_decoded_messages()}
    assert got[IMU].linear_acceleration.z == 9.81
    assert got[topics.DEGRADATION].revision == 4 and got[topics.DEGRADATION].voids[0].gap_m == 2e-3


def test_write_failure_stops_the_recording_and_keeps_what_was_written(tmp_path: Path) -> None:
    """A write that fails mid-take (e.g. disk full) stops the recording without an exception;
    every message written before it is in the finalised bag."""
    import time

    import rclpy
    from rclpy.duration import Duration
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from std_msgs.msg import String

    from crossover_twin.nodes import qos
    from crossover_twin.nodes.recorder import Recorder

    topic, n_ok, n_sent = "/site/test_text", 30, 50
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=pick_domain())
    try:
        src = Node("source", context=ctx)
        pub = src.create_publisher(String, topic, qos.EVENTS)
        rec = Recorder(context=ctx, parameter_overrides=[Parameter("output", value=str(tmp_path / "bag"))])
        deadline = time.monotonic() + 30
        while (topic not in rec._subs or pub.get_subscription_count() < 1) and time.monotonic() < deadline:
            rec._discover()
            time.sleep(0.05)
        assert pub.get_subscription_count() >= 1, "the recorder's reader never matched"
        for i in range(n_sent):
            pub.publish(String(data=f"m{i}"))
        assert pub.wait_for_all_acked(Duration(seconds=20))

        write, calls = rec._bag.write_raw, [0]

        def failing(t: str, t_ns: int, data: bytes) -> None:
            calls[0] += 1
            if calls[0] > n_ok:
                raise OSError(28, "No space left on device")
            write(t, t_ns, data)

        rec._bag.write_raw = failing  # type: ignore[method-assign]
        assert rec.take_all() == n_ok
        assert rec.failed and rec.done
        assert rec.take_all() == 0  # nothing more is taken once writing failed
        out = rec.close()
        rec._reader.destroy_node()
        rec.destroy_node()
        src.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
    texts = [m.data for _, _, m in bags.read_messages(out, [topic])]
    assert texts == [f"m{i}" for i in range(n_ok)]
