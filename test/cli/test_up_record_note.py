"""`up --record`'s closing lines: per passage and per sensor, the samples published, recorded and
lost, from the bag's header stamps against bearer_sensors' emitted notes."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from crossover_twin.cli.up import passage_sample_lines, recorded_per_passage
from crossover_twin.io.bags import bag_topics, read_raw
from crossover_twin.nodes import topics
from crossover_twin.nodes.bearer_sensors import Emitted, emitted_text, parse_emitted

GOOD = Path(__file__).resolve().parents[1] / "bad_inputs" / "control_bag_ok" / "bag"


def _stamps(bag: Path) -> dict[str, np.ndarray]:
    """Header stamps per sensor, decoded independently of the code under test (rosbags)."""
    from rosbags.highlevel import AnyReader

    out: dict[str, list[int]] = {}
    with AnyReader([bag]) as r:
        conns = [c for c in r.connections if topics.sensor_id_of(c.topic)]
        for c, _, raw in r.messages(connections=conns):
            m = r.deserialize(raw, c.msgtype)
            out.setdefault(str(topics.sensor_id_of(c.topic)), []).append(
                m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec)
    return {k: np.sort(np.asarray(v, dtype=np.int64)) for k, v in out.items()}


def _two_passages(bag: Path) -> tuple[Emitted, Emitted]:
    """The bag's samples split at the middle of its time span into two passages' notes."""
    st = _stamps(bag)
    t0 = min(int(v[0]) for v in st.values())
    t1 = max(int(v[-1]) for v in st.values())
    mid = (t0 + t1) // 2
    a = {sid: int((v <= mid).sum()) for sid, v in st.items()}
    b = {sid: int((v > mid).sum()) for sid, v in st.items()}
    return (Emitted(1, sum(a.values()), t0, mid, a), Emitted(2, sum(b.values()), mid + 1, t1, b))


def test_emitted_note_round_trip() -> None:
    e = Emitted(7, 12, 5, 9, {"d010_cess": 5, "d010_6ft": 7})
    assert parse_emitted(emitted_text(e)) == e
    assert parse_emitted("passage_id=7 samples=12") is None


def test_counts_per_passage_and_sensor_from_the_stamps() -> None:
    p1, p2 = _two_passages(GOOD)
    assert p1.samples > 100 and p2.samples > 100
    got, outside = recorded_per_passage([GOOD], {1: p1, 2: p2})
    assert got == {1: p1.per_sensor, 2: p2.per_sensor} and outside == 0
    lines = passage_sample_lines([GOOD], [1, 2], {1: p1, 2: p2}, 1)
    assert lines == [f"passage 1: {p1.samples} sensor samples published, {p1.samples} recorded, 0 lost",
                     f"passage 2: {p2.samples} sensor samples published, {p2.samples} recorded, 0 lost"]


def test_one_passage_surplus_never_hides_another_passage_loss() -> None:
    p1, p2 = _two_passages(GOOD)
    sid = sorted(p1.per_sensor)[0]
    # passage 1 announced 4 more samples of one sensor than the bag holds (lost); passage 2
    # announced 4 fewer than the bag holds: the totals agree, the loss must still show
    lost1 = p1._replace(samples=p1.samples + 4, per_sensor={**p1.per_sensor, sid: p1.per_sensor[sid] + 4})
    short2 = p2._replace(samples=p2.samples - 4, per_sensor={**p2.per_sensor, sid: p2.per_sensor[sid] - 4})
    assert lost1.samples + short2.samples == p1.samples + p2.samples
    lines = passage_sample_lines([GOOD], [1, 2], {1: lost1, 2: short2}, 1)
    assert lines[0].startswith(f"passage 1: {lost1.samples} sensor samples published, {p1.samples} "
                               f"recorded, 4 lost (")
    assert f"{sid} 4 of {lost1.per_sensor[sid]}" in lines[0]
    assert lines[1].endswith("; 4 recorded more than once or not published")
    assert "(the recorder restarted" in passage_sample_lines([GOOD], [1], {1: lost1}, 2)[0]


def test_samples_of_no_passage_and_passage_without_note_are_said() -> None:
    p1, _ = _two_passages(GOOD)
    lines = passage_sample_lines([GOOD], [1, 2], {1: p1}, 1)
    assert lines[1].startswith("passage 2: sensor samples not all published")
    n_imu = sum(t.count for t in bag_topics(GOOD) if topics.sensor_id_of(t.name))
    assert lines[2].startswith(f"{n_imu - p1.samples} recorded sensor samples belong to no announced passage")


def test_no_passage_announced_counts_every_sample_outside() -> None:
    got, outside = recorded_per_passage([GOOD], {})
    n_imu = sum(t.count for t in bag_topics(GOOD) if topics.sensor_id_of(t.name))
    assert got == {} and outside == n_imu
    lines = passage_sample_lines([GOOD], [5], {}, 1)
    assert lines[0].startswith("passage 5: sensor samples not all published")
    assert lines[1].startswith(f"{n_imu} recorded sensor samples belong to no announced passage")


def test_two_segments_add_up(tmp_path: Path) -> None:
    p1, p2 = _two_passages(GOOD)
    seg2 = tmp_path / "bag.1"
    shutil.copytree(GOOD, seg2)
    got, _ = recorded_per_passage([GOOD, seg2], {1: p1, 2: p2})
    assert got[1] == {k: 2 * v for k, v in p1.per_sensor.items()}
    # the raw reader the launcher uses sees the same messages rosbags does
    assert sum(1 for _ in read_raw(GOOD, [t.name for t in bag_topics(GOOD)])) >= p1.samples + p2.samples


def test_unreadable_segment_is_said_not_raised(tmp_path: Path) -> None:
    p1, _ = _two_passages(GOOD)
    bad = tmp_path / "bag"
    shutil.copytree(GOOD, bad)
    (bad / "metadata.yaml").write_text("{{{", encoding="utf-8")
    lines = passage_sample_lines([bad], [1], {1: p1}, 1)
    assert len(lines) == 1 and lines[0].startswith("could not count the recorded sensor samples:")
    assert "\n" not in lines[0]
