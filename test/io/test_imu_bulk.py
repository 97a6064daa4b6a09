"""The bulk Imu read of a site bag (io/imu_bulk.py) against the message-by-message reader with the
generic CDR decoder: the same streams, issues and passages, array for array."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.typesys import Stores, get_typestore

from crossover_twin.core.sensors import G0, SensorLayout, SensorSpec
from crossover_twin.io import site_bag as sb

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "bags" / "examples" / "site_example"
STORE = get_typestore(Stores.ROS2_JAZZY)
EPOCH = 1_559_347_200_000_000_000


def _same(path: Path) -> sb.SiteBag:
    bulk = sb.read_site_bag(path)
    ref = sb.read_site_bag(path, per_message=True)
    assert bulk.streams.keys() == ref.streams.keys()
    for k, (t, a) in ref.streams.items():
        assert np.array_equal(bulk.streams[k][0], t), k
        assert np.array_equal(bulk.streams[k][1], a, equal_nan=True), k
    assert bulk.issues == ref.issues and bulk.t0_ns == ref.t0_ns and bulk.passages == ref.passages
    assert bulk.layout == ref.layout
    return bulk


def _used_bulk(path: Path) -> bool:
    with Reader(path) as r:
        conns = {c.id: (sb.sensor_id_of(c.topic), c) for c in r.connections if sb.sensor_id_of(c.topic)}
    return sb._read_imu_bulk(path, conns, lambda raw: None) is not None


def test_example_bag_reads_the_same_in_bulk() -> None:
    assert _used_bulk(EXAMPLE)
    b = _same(EXAMPLE)
    assert sum(t.size for t, _ in b.streams.values()) > 50_000


def _imu(t_ns: int, frame_id: str, z: float, big_endian: bool = False) -> bytes:
    if not big_endian:
        return sb.encode_imu(np.array([t_ns]), frame_id, np.array([z]))[0].tobytes()
    m = STORE.types["sensor_msgs/msg/Imu"](
        header=STORE.types["std_msgs/msg/Header"](
            stamp=STORE.types["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9),
            frame_id=frame_id),
        orientation=STORE.types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        orientation_covariance=np.zeros(9),
        angular_velocity=STORE.types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
        angular_velocity_covariance=np.zeros(9),
        linear_acceleration=STORE.types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=z),
        linear_acceleration_covariance=np.zeros(9),
    )
    raw = bytes(STORE.serialize_cdr(m, "sensor_msgs/msg/Imu", little_endian=False))
    assert raw[:2] == b"\x00\x00"  # CDR_BE
    return raw


@pytest.mark.parametrize("compress", [True, False])
def test_edge_cases_read_the_same_in_bulk(tmp_path: Path, compress: bool) -> None:
    """Frame-id mismatches (same and different string length), frame ids of two lengths,
    big-endian CDR, a truncated message, log times out of order and equal across sensors, a NaN
    sample, a sensor with no data and one not in the layout, several chunks."""
    ids = ["S001", "S002", "S003", "S004", "D045_6ft"]  # frame ids of two lengths
    layout = SensorLayout.of([SensorSpec(s, "down", i + 1, "cess", 0.0, x_m=0.65 * i)
                              for i, s in enumerate(ids)])
    path = tmp_path / "bag"
    w = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    if compress:
        w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    w.open()
    live = [*ids[:3], ids[4]]
    conns = {s: w.add_connection(sb.imu_topic(s), sb.IMU_TYPE, typestore=STORE) for s in [*live, "S099"]}
    rng = np.random.default_rng(7)
    n = 4000  # about 1.4 MB of messages: more than one chunk
    for k in range(n):
        t = EPOCH + k * 2_500_000
        for j, s in enumerate(live):
            frame, z, be, log = s, G0 + rng.normal(0, 0.1), False, t
            if s == "S001" and k % 97 == 5:
                frame = "S00X"  # same length, other id
            if s == "S001" and k % 101 == 7:
                frame = "S0011"  # another string length, same message length
            if s == "S002" and k % 89 == 3:
                be = True
            if s == "S003" and k == 1000:
                z = float("nan")
            raw = _imu(t + j, frame, z, be)
            if s == "S002" and k == 2000:
                raw = raw[:40]  # truncated: undecodable
            if s == "S003" and k in (10, 11):
                log = t - 5_000_000  # written late: out of log-time order
            w.write(conns[s], log, raw)
        if k % 500 == 0:
            w.write(conns["S099"], t, _imu(t, "S099", G0))
    w.close()
    (path / sb.SENSORS_YAML).write_text(sb.layout_to_yaml_text(layout), encoding="utf-8")
    assert _used_bulk(path)
    b = _same(path)
    assert b.issues["frame_id_mismatch"]["S001"] > 0 and b.issues["undecodable"] == {"S002": 1}
    assert b.issues["sensors_without_data"] == ["S004"] and b.issues["sensors_not_in_layout"] == ["S099"]
    assert b.issues["nan_samples"] == {"S003": 1}
    assert b.streams["S002"][0].size == n - 1 and b.streams["S001"][0].size == n
    assert b.streams["D045_6ft"][0].size == n
