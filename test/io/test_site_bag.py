"""Site-bag contract (DESIGN §6): round trip, readers interoperate, bad input is reported."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.enums import StoragePlugin
from rosbags.typesys import Stores, get_typestore

from crossover_twin.cli.main import main as cli_main
from crossover_twin.core.sensors import MemsParams
from crossover_twin.core.sensors.synthetic import double_bowl_campaign
from crossover_twin.errors import BagError, ConfigError
from crossover_twin.io import site_bag as sb
from crossover_twin.io.imu_bulk import ImuSamples, decode_imu_rows

EPOCH = 1_559_347_200_000_000_000
STORE = get_typestore(Stores.ROS2_JAZZY)


@pytest.fixture(scope="module")
def campaign():  # type: ignore[no-untyped-def]
    return double_bowl_campaign(
        n_sensors=4, n_passages=2, seed=3, spacing_m=5.2, quiet_s=6.0, mems=MemsParams(range_g=4.0)
    )


def _ns(camp) -> dict:  # type: ignore[no-untyped-def]
    return {k: (EPOCH + np.rint(t * 1e9).astype(np.int64), a) for k, (t, a) in camp.streams.items()}


@pytest.fixture(scope="module")
def bag(campaign, tmp_path_factory) -> Path:  # type: ignore[no-untyped-def]
    p = tmp_path_factory.mktemp("bags") / "site"
    ev = [
        sb.PassageEvent(EPOCH + int(s * 1e9), i + 1, "synthetic", 50.0)
        for i, s in enumerate(campaign.passage_starts_s)
    ]
    sb.write_site_bag(p, campaign.layout, _ns(campaign), ev, site="unit-test")
    return p


def test_encode_matches_rosbags_serializer() -> None:
    Imu, Hdr, Tm = (
        STORE.types[n] for n in ("sensor_msgs/msg/Imu", "std_msgs/msg/Header", "builtin_interfaces/msg/Time")
    )
    Q, V = STORE.types["geometry_msgs/msg/Quaternion"], STORE.types["geometry_msgs/msg/Vector3"]
    for fid in ("a", "D045_6ft", "sensor_0123456"):
        t_ns, acc = 1_559_347_200_123_456_789, (0.5, -0.25, 9.7)
        cov = np.zeros(9)
        cov[0] = -1
        m = Imu(
            header=Hdr(stamp=Tm(sec=t_ns // 10**9, nanosec=t_ns % 10**9), frame_id=fid),
            orientation=Q(x=0.0, y=0.0, z=0.0, w=1.0),
            orientation_covariance=cov,
            angular_velocity=V(x=0.0, y=0.0, z=0.0),
            angular_velocity_covariance=cov.copy(),
            linear_acceleration=V(x=acc[0], y=acc[1], z=acc[2]),
            linear_acceleration_covariance=np.zeros(9),
        )
        ref = STORE.serialize_cdr(m, "sensor_msgs/msg/Imu")
        ours = sb.encode_imu(np.array([t_ns]), fid, np.array([acc]))[0].tobytes()
        assert ours == bytes(ref)
        got = ImuSamples()
        buf = np.frombuffer(ours, np.uint8)
        decode_imu_rows(buf, np.array([0]), fid, lambda raw: None, got, np.array([0]))
        assert got.stamp_ns[0][0] == t_ns and got.accel_z[0][0] == acc[2]
        assert got.frame_mismatch == 0 and got.undecodable == 0


def test_round_trip(bag: Path, campaign) -> None:  # type: ignore[no-untyped-def]
    assert sorted(x.name for x in bag.iterdir()) == ["metadata.yaml", "sensors.yaml", "site.mcap"]
    b = sb.read_site_bag(bag)
    assert b.layout == campaign.layout and b.layout_source == "sensors.yaml" and b.issues == {}
    for k, (t, a) in campaign.streams.items():
        t2, a2 = b.streams[k]
        assert np.array_equal(a2, a)
        assert np.allclose(t2 + b.t0_ns * 1e-9 - EPOCH * 1e-9, t, atol=2e-6)
    if b.passages:  # TrainPassage is there when crossover_twin_msgs is available
        assert [p.passage_id for p in b.passages] == [1, 2] and b.passages[0].speed_m_per_s == 50.0


def test_other_readers_decode_it(bag: Path) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as r:  # types from the bag itself
        conns = [c for c in r.connections if c.topic == sb.imu_topic("D040_cess")]
        _, ts, raw = next(r.messages(connections=conns))
        m = r.deserialize(raw, conns[0].msgtype)
        assert m.header.frame_id == "D040_cess" and m.orientation_covariance[0] == -1.0
        assert m.linear_acceleration.z == pytest.approx(9.81, abs=0.5)
        assert ts == m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
    with open(bag / "site.mcap", "rb") as fh:
        rd = make_reader(fh, decoder_factories=[DecoderFactory()])
        for schema, _channel, _, msg in rd.iter_decoded_messages(topics=[sb.LAYOUT_TOPIC]):
            assert schema.name == "std_msgs/msg/String" and "D040_cess" in msg.data
            break
        else:
            pytest.fail("no latched layout message")


def test_latched_layout_qos_and_fallback(bag: Path, tmp_path: Path) -> None:
    meta = (bag / "metadata.yaml").read_text()
    assert "transient_local" in meta or "durability: 1" in meta
    import shutil

    p = tmp_path / "no_yaml"
    shutil.copytree(bag, p)
    (p / "sensors.yaml").unlink()
    b = sb.read_site_bag(p)
    assert b.layout_source == sb.LAYOUT_TOPIC and "layout_source" in b.issues
    assert set(b.streams) == set(b.layout.ids)


def _raw_bag(path: Path, topics: dict[str, tuple[str, list[tuple[int, bytes]]]]) -> None:
    w = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    w.open()
    for topic, (typ, msgs) in topics.items():
        c = w.add_connection(topic, typ, typestore=STORE)
        for t, data in msgs:
            w.write(c, t, data)
    w.close()


def test_no_layout_is_a_one_line_error(tmp_path: Path) -> None:
    p = tmp_path / "nolayout"
    _raw_bag(
        p,
        {
            sb.imu_topic("A1"): (
                "sensor_msgs/msg/Imu",
                [(EPOCH, sb.encode_imu(np.array([EPOCH]), "A1", np.array([9.81]))[0].tobytes())],
            )
        },
    )
    with pytest.raises(BagError, match="no sensor layout") as e:
        sb.read_site_bag(p)
    assert "\n" not in str(e.value)


def test_odd_content_is_reported(campaign, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    p = tmp_path / "odd"
    ns = _ns(campaign)
    t, a = ns["D041_cess"]
    t, a = t.copy(), a.copy()
    t[100], t[101] = t[101], t[100]  # out of order
    a[500:503] = np.nan  # NaN samples
    rows = {k: sb.encode_imu(tt, k, aa) for k, (tt, aa) in {**ns, "D041_cess": (t, a)}.items()}
    stray = sb.encode_imu(np.array([EPOCH]), "X999", np.array([9.8]))[0].tobytes()
    s_msg = STORE.serialize_cdr(STORE.types["std_msgs/msg/String"](data="hello"), "std_msgs/msg/String")
    topics = {
        sb.imu_topic(k): (
            "sensor_msgs/msg/Imu",
            [(int(tt), r.tobytes()) for tt, r in zip(ns[k][0], rows[k], strict=True)],
        )
        for k in rows
    }
    topics[sb.imu_topic("X999")] = ("sensor_msgs/msg/Imu", [(EPOCH, stray)])
    topics["/weather"] = ("std_msgs/msg/String", [(EPOCH, bytes(s_msg))])
    topics[sb.imu_topic("D042_cess") + "x"] = ("std_msgs/msg/String", [(EPOCH, bytes(s_msg))])
    _raw_bag(p, topics)
    (p / "sensors.yaml").write_text(sb.layout_to_yaml_text(campaign.layout))
    b = sb.read_site_bag(p)
    assert b.issues["sensors_not_in_layout"] == ["X999"]
    assert "/weather" in b.issues["unknown_topics"]
    assert b.issues["out_of_order"] == {"D041_cess": 1} and b.issues["nan_samples"] == {"D041_cess": 3}
    assert np.all(np.diff(b.streams["D041_cess"][0]) > 0)
    out = tmp_path / "odd.json"
    assert cli_main(["process", str(p), "--json", str(out)]) == 0
    rep = json.loads(out.read_text())
    assert rep["sensors"]["D041_cess"]["ingest"]["nan"] == 3 and rep["bag_issues"]["sensors_not_in_layout"]


def test_corrupt_and_truncated_bags(bag: Path, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    import shutil

    for kind in ("truncated", "corrupt", "no_metadata"):
        p = tmp_path / kind
        shutil.copytree(bag, p)
        f = p / "site.mcap"
        data = f.read_bytes()
        if kind == "truncated":
            f.write_bytes(data[: len(data) // 2])
        elif kind == "corrupt":
            f.write_bytes(data[:2000] + bytes(len(data) - 4000) + data[-2000:])
        else:
            (p / "metadata.yaml").unlink()
        with pytest.raises(BagError) as e:
            sb.read_site_bag(p)
        assert "\n" not in str(e.value) and str(p) in str(e.value)
        assert cli_main(["process", str(p), "--json", str(tmp_path / f"{kind}.json")]) == 2
        assert not (tmp_path / f"{kind}.json").exists()
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "Traceback" not in err


@pytest.mark.parametrize(
    "text,field",
    [
        ("sensors: []", "sensors"),
        ("sensors: [{id: A1, line: down, bearer: 4, side: left, lateral_offset_m: 1}]", "side"),
        (
            "sensors: [{id: A1, line: down, bearer: 4, side: cess, lateral_offset_m: 1, range_g: -2}]",
            "range_g",
        ),
        ("sensors: [{id: A1, line: down, bearer: 4.5, side: cess, lateral_offset_m: 1}]", "bearer"),
        (
            "sensors: [{id: A1, line: down, bearer: 4, side: cess, lateral_offset_m: 1, colour: red}]",
            "colour",
        ),
        ("sensors: [{id: '../x', line: down, bearer: 4, side: cess, lateral_offset_m: 1}]", "id"),
        ("sensors: [{id: A1, line: down, bearer: 4, side: cess}]", "lateral_offset_m"),
        (
            "sensors: [{id: A1, line: down, bearer: 4, side: cess, lateral_offset_m: 1}, "
            "{id: A1, line: up, bearer: 4, side: cess, lateral_offset_m: 1}]",
            "twice",
        ),
        (": : :", "YAML"),
    ],
)
def test_layout_yaml_errors(text: str, field: str) -> None:
    with pytest.raises(ConfigError, match=field) as e:
        sb.layout_from_yaml_text(text, "s.yaml")
    assert str(e.value).startswith("s.yaml: ") and "\n" not in str(e.value)


def test_process_cli_output(bag: Path, tmp_path: Path) -> None:
    out = tmp_path / "p.json"
    assert cli_main(["process", str(bag), "--json", str(out)]) == 0
    rep = json.loads(out.read_text())
    assert len(rep["passages"]) == 2
    for p in rep["passages"]:
        assert p["speed_m_per_s"] == pytest.approx(50.0, rel=0.02) and p["direction"] == "down"
    s = rep["sensors"]["D040_cess"]
    assert (s["line"], s["bearer"], s["side"]) == ("down", 40, "cess")
    assert s["deflection_mm"]["n_used"] == 2 and 0.3 < s["deflection_mm"]["mean"] < 3.0
    assert s["deflection_mm"]["spread"] is not None and len(s["passages"]) == 2
    assert all(q["speed_m_per_s"] is not None for q in s["passages"])
    out2 = tmp_path / "p2.json"
    assert cli_main(["process", str(bag), "--json", str(out2), "--chunk-s", "0.5"]) == 0
    rep2 = json.loads(out2.read_text())
    assert rep2["sensors"] == rep["sensors"] and rep2["passages"] == rep["passages"]
