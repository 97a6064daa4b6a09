"""The MCAP records BagWriter writes (the recorder's and a recovery's bags) follow the MCAP
specification where a doctor looks: a chunk with no messages has start and end time 0, the
statistics count every channel's messages as the file holds them, and the recorder's chunks are
zstd-compressed like every site bag (docs/site-bag-format.md). Read with the `mcap` package
(another implementation than the rosbags writer under test)."""

from __future__ import annotations

from pathlib import Path

from mcap.reader import make_reader

from crossover_twin.io.bags import BagWriter, recover

IMU = "sensor_msgs/msg/Imu"
STR = "std_msgs/msg/String"


def _write(path: Path, compress: bool) -> None:
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    s = ts.types[STR]
    with BagWriter(path, compress=compress) as w:
        w.add_topic("/site/a", STR)
        for k in range(5):
            w.write_raw("/site/a", 1_000 + k, ts.serialize_cdr(s(data=f"m{k}"), STR))
        w.flush()  # a chunk with the messages is on disk
        w.add_topic("/site/b", STR)  # a channel without messages, in a chunk without messages
        w.flush()
        w.add_topic("/site/c", STR)  # and one left pending at close


def _summary(path: Path) -> tuple[object, dict[int, int]]:
    mcap = next(path.glob("*.mcap"))
    with mcap.open("rb") as fh:
        r = make_reader(fh, validate_crcs=True)
        summary = r.get_summary()
        counts: dict[int, int] = {}
        for _, ch, _ in r.iter_messages():
            counts[ch.id] = counts.get(ch.id, 0) + 1
    return summary, counts


def test_empty_chunks_have_zero_times_and_statistics_match(tmp_path: Path) -> None:
    _write(tmp_path / "bag", compress=True)
    summary, counts = _summary(tmp_path / "bag")
    chunks = summary.chunk_indexes  # type: ignore[attr-defined]
    assert len(chunks) >= 2
    empty = [c for c in chunks if not c.message_index_offsets]
    full = [c for c in chunks if c.message_index_offsets]
    assert empty and all(c.message_start_time == 0 and c.message_end_time == 0 for c in empty)
    assert all(c.message_start_time <= c.message_end_time for c in full)
    assert {c.compression for c in chunks} == {"zstd"}
    st = summary.statistics  # type: ignore[attr-defined]
    channels = summary.channels  # type: ignore[attr-defined]
    assert len(channels) == 3 and st.channel_count == 3
    assert {cid: st.channel_message_counts.get(cid, 0) for cid in channels} == \
        {cid: counts.get(cid, 0) for cid in channels}
    assert st.message_count == sum(counts.values()) == 5
    assert (st.message_start_time, st.message_end_time) == (1_000, 1_004)


def test_uncompressed_by_default_and_a_recovery_is_compressed(tmp_path: Path) -> None:
    _write(tmp_path / "raw", compress=False)
    summary, _ = _summary(tmp_path / "raw")
    assert {c.compression for c in summary.chunk_indexes} == {""}  # type: ignore[attr-defined]
    res = recover(tmp_path / "raw", tmp_path / "rec")
    assert res.messages == 5
    summary, counts = _summary(tmp_path / "rec")
    assert {c.compression for c in summary.chunk_indexes} == {"zstd"}  # type: ignore[attr-defined]
    assert sum(counts.values()) == 5
