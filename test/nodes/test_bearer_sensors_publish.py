"""bearer_sensors' publishing path: a passage's samples go out as CDR rows built once per
sample, each when due, in due-time order, every sample exactly once."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Imu

from crossover_twin.io.site_bag import encode_imu
from crossover_twin.nodes.bearer_sensors import _Block


class _Pub:
    def __init__(self, log: list[tuple[str, bytes]], name: str) -> None:
        self.log, self.name = log, name

    def publish(self, data: bytes) -> None:
        assert type(data) is bytes  # raw CDR: rclpy's publish_raw path
        self.log.append((self.name, data))


def test_block_publishes_each_sample_once_when_due_in_due_order() -> None:
    log: list[tuple[str, bytes]] = []
    ids = ["d41_cess", "d41_6ft", "d46_cess"]
    rng = np.random.default_rng(3)
    rows, dues = [], []
    for k, sid in enumerate(ids):
        n = 40 + 7 * k
        stamps = 1_700_000_000_000_000_000 + np.arange(n, dtype=np.int64) * 2_500_000
        rows.append(encode_imu(stamps, sid, 9.8 + rng.standard_normal(n)))
        # sensors start at different times and the middle one is paced twice as fast
        dues.append(10_000 * k + np.arange(n, dtype=np.int64) * (1_000 if k == 1 else 2_000))
    block = _Block.of(7, rows, [_Pub(log, sid) for sid in ids], dues)
    assert block.size == sum(d.size for d in dues)

    sent = 0
    for now in (-1, 0, 15_000, 15_000, 40_000, 10**9):
        got = block.publish_due(now)
        sent += got
        # everything due by now is out, nothing due later
        assert sent == sum(int(np.count_nonzero(d <= now)) for d in dues)
    assert block.finished and sent == block.size and len(log) == block.size

    # the order is by due time; equal due times go sensor by sensor
    due_of = {(ids[k], rows[k][i].tobytes()): (int(dues[k][i]), k)
              for k in range(3) for i in range(dues[k].size)}
    keys = [due_of[e] for e in log]
    assert keys == sorted(keys)
    # each sensor's rows exactly once, in stamp order, bytes as encode_imu built them
    for k, sid in enumerate(ids):
        mine = [d for name, d in log if name == sid]
        assert mine == [r.tobytes() for r in rows[k]]
        msg = deserialize_message(mine[-1], Imu)
        assert msg.header.frame_id == sid


def test_empty_block_is_finished() -> None:
    block = _Block.of(1, [], [], [])
    assert block.size == 0 and block.finished and block.publish_due(10**18) == 0


def test_a_failed_publish_sends_no_sample_twice() -> None:
    log: list[tuple[str, bytes]] = []

    class _Flaky(_Pub):
        fail_at = 5

        def publish(self, data: bytes) -> None:
            if len(log) == self.fail_at:
                self.fail_at = -1
                raise RuntimeError("publisher gone")
            super().publish(data)

    n = 12
    rows = [encode_imu(1_000 + np.arange(n, dtype=np.int64), "s0", np.zeros(n))]
    block = _Block.of(1, rows, [_Flaky(log, "s0")], [np.arange(n, dtype=np.int64)])
    with pytest.raises(RuntimeError, match="publisher gone"):
        block.publish_due(100)
    assert block.cursor == 5 and len(log) == 5
    assert block.publish_due(100) == n - 5 and block.finished
    assert [d for _, d in log] == [r.tobytes() for r in rows[0]]
