"""`up --record`'s closing line: the bag's sensor samples against what bearer_sensors published."""

from __future__ import annotations

import shutil
from pathlib import Path

from rosbags.highlevel import AnyReader

from crossover_twin.cli.up import recorded_samples_note

GOOD = Path(__file__).resolve().parents[1] / "bad_inputs" / "control_bag_ok" / "bag"


def _imu_count(bag: Path) -> int:
    with AnyReader([bag]) as r:
        return sum(c.msgcount for c in r.connections if c.topic.endswith("/imu"))


def test_note_compares_the_bag_with_the_published_count(tmp_path: Path) -> None:
    n = _imu_count(GOOD)
    assert n > 100
    assert recorded_samples_note([GOOD], n, 1) == (
        f"the recording holds {n} of the {n} sensor samples published (all)")
    assert recorded_samples_note([GOOD], n + 4, 1) == (
        f"the recording holds {n} of the {n + 4} sensor samples published: 4 missing")
    assert "the recorder restarted" in recorded_samples_note([GOOD], n + 4, 2)
    # two segments add up; a passage cut off by a restart was published but never announced
    seg2 = tmp_path / "bag.1"
    shutil.copytree(GOOD, seg2)
    assert recorded_samples_note([GOOD, seg2], 2 * n, 2).endswith("(all)")
    assert "3 more than the passages announced" in recorded_samples_note([GOOD], n - 3, 1)


def test_unreadable_segment_is_said_not_raised(tmp_path: Path) -> None:
    bad = tmp_path / "bag"
    shutil.copytree(GOOD, bad)
    (bad / "metadata.yaml").write_text("{{{", encoding="utf-8")
    note = recorded_samples_note([bad], 10, 1)
    assert note.startswith("could not count the recorded sensor samples:") and "\n" not in note
