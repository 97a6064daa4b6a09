"""Bulk read of ``sensor_msgs/msg/Imu`` samples from an indexed MCAP file, with numpy.

A site bag holds one small Imu message per sample (tens of millions in a day). Reading them one
message at a time through a generic reader costs microseconds each; here a whole chunk is
handled at once:

1. the file's summary section (chunk indexes, channels, schemas, statistics) is read from its
   footer (:func:`read_summary`);
2. per chunk, the message index records give each wanted channel's (log time, offset) pairs;
   the chunk is decompressed once and every message record is checked against its index entry
   (opcode, channel id, log time) with array operations;
3. a CDR Imu whose length is the one its ``frame_id`` implies, with a little-endian CDR
   encapsulation header and the expected string length, has its stamp and
   ``linear_acceleration.z`` at fixed offsets (:func:`imu_layout`): these are read as arrays;
   any other message goes through the per-message decoder passed in.

The samples of one channel come out in the order the rosbags reader yields them (log time;
equal log times in file order), so the result is the per-message reader's, array for array.
Anything this reader does not expect at the container level (no summary, no message indexes, an
index that disagrees with its chunk, a compression it does not know) returns ``None``: the
caller then reads the bag message by message.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

import numpy as np
from numpy.typing import NDArray

CDR_LE = (0, 1)
"""First two bytes of a little-endian plain-CDR encapsulation header."""


def imu_layout(frame_id: str) -> tuple[int, int]:
    """(offset of orientation.x, total length) of a little-endian CDR Imu with this frame_id."""
    n_str = len(frame_id.encode("utf-8")) + 1
    body = 8 + 4 + n_str  # stamp (sec, nanosec), string length, string + NUL
    body += (-body) % 8  # float64 alignment, relative to the data start
    start = 4 + body  # after the 4-byte encapsulation header
    return start, start + 37 * 8  # 4 quaternion + 9 + 3 + 9 + 3 + 9 float64


ACCEL_Z = 200 + 16
"""Offset of ``linear_acceleration.z`` from orientation.x [bytes]: 4 + 9 + 3 + 9 float64, then x, y."""


@dataclass
class ImuSamples:
    """What one sensor's messages gave: stamps [ns], z acceleration [m/s²], and the counts the
    site-bag reader reports."""

    stamp_ns: list[NDArray[np.int64]] = field(default_factory=list)
    accel_z: list[NDArray[np.float64]] = field(default_factory=list)
    log_ns: list[NDArray[np.int64]] = field(default_factory=list)
    frame_mismatch: int = 0
    undecodable: int = 0


Decoded = tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]
"""Decoded messages in file order: stamps [ns], z acceleration [m/s²], log times [ns], sensor slots."""

SlowDecode = Callable[[bytes], tuple[int, float, str] | None]
"""Per-message decoder: raw CDR → (stamp ns, z acceleration, frame_id), or None if undecodable."""


def decode_imu_rows(
    buf: NDArray[np.uint8], ds: NDArray[np.int64], frame_id: str, slow: SlowDecode, out: ImuSamples,
    log_ns: NDArray[np.int64],
) -> None:
    """Append to ``out`` the Imu messages of sensor ``frame_id`` that start at byte offsets ``ds``
    of ``buf`` and have the length :func:`imu_layout` gives (log times ``log_ns``): the ones with
    the expected CDR header and string length by array reads, the others by ``slow``."""
    dl = np.full(ds.size, imu_layout(frame_id)[1], dtype=np.int64)
    res = {frame_id: out}
    slots = np.zeros(ds.size, dtype=np.int64)
    decoded = _decode_chunk(buf, ds, dl, log_ns, slots, [frame_id], frame_tables([frame_id]), slow, res)
    _distribute([decoded], [frame_id], res)


MAGIC = b"\x89MCAP0\r\n"


@dataclass(frozen=True)
class ChunkIndex:
    """One MCAP ChunkIndex record (the fields this reader uses)."""

    chunk_start_offset: int
    chunk_length: int
    message_index_offsets: dict[int, int]
    message_index_length: int
    compression: str


@dataclass(frozen=True)
class Summary:
    """An MCAP file's summary section: channels (id → topic, message encoding, schema id),
    schema names, chunk indexes and the per-channel message counts of its statistics."""

    channels: dict[int, tuple[str, str, int]]
    schemas: dict[int, str]
    chunks: list[ChunkIndex]
    channel_message_counts: dict[int, int] | None


def _string(b: bytes, at: int) -> tuple[str, int]:
    n = struct.unpack_from("<I", b, at)[0]
    return b[at + 4 : at + 4 + n].decode("utf-8"), at + 4 + n


def _map_u16_u64(b: bytes, at: int) -> tuple[dict[int, int], int]:
    n = struct.unpack_from("<I", b, at)[0]
    if n % 10:
        raise ValueError("map<uint16, uint64> of a length not a multiple of 10")
    return {k: v for k, v in struct.iter_unpack("<HQ", b[at + 4 : at + 4 + n])}, at + 4 + n


def read_summary(fh: BinaryIO) -> Summary | None:
    """The summary section of the MCAP file ``fh`` (from its footer), or None without one."""
    fh.seek(0, 2)
    size = fh.tell()
    if size < 8 + 29 + 8:
        return None
    fh.seek(size - 8 - 29)
    foot = fh.read(29 + 8)
    if foot[29:] != MAGIC or foot[0] != 0x02:
        return None
    summary_start, offset_start = struct.unpack_from("<QQ", foot, 9)
    end = offset_start or size - 8 - 29
    if not 0 < summary_start <= end <= size:
        return None
    fh.seek(summary_start)
    b = fh.read(end - summary_start)
    channels: dict[int, tuple[str, str, int]] = {}
    schemas: dict[int, str] = {}
    chunks: list[ChunkIndex] = []
    counts: dict[int, int] | None = None
    at = 0
    while at + 9 <= len(b):
        op, n = b[at], struct.unpack_from("<Q", b, at + 1)[0]
        body = at + 9
        if op == 0x03:  # Schema: id, name, encoding, data
            sid = struct.unpack_from("<H", b, body)[0]
            schemas[sid], _ = _string(b, body + 2)
        elif op == 0x04:  # Channel: id, schema id, topic, message encoding, metadata
            cid, sch = struct.unpack_from("<HH", b, body)
            topic, q = _string(b, body + 4)
            enc, _ = _string(b, q)
            channels[cid] = (topic, enc, sch)
        elif op == 0x08:  # ChunkIndex
            _, _, start, length = struct.unpack_from("<QQQQ", b, body)
            offsets, q = _map_u16_u64(b, body + 32)
            mi_len = struct.unpack_from("<Q", b, q)[0]
            comp, _ = _string(b, q + 8)
            chunks.append(ChunkIndex(start, length, offsets, mi_len, comp))
        elif op == 0x0B:  # Statistics: counts and times, then per-channel message counts
            counts, _ = _map_u16_u64(b, body + 8 + 2 + 4 * 4 + 16)
        at = body + n
    return Summary(channels, schemas, chunks, counts)


def read_imu_channels(
    mcap_path: Path,
    channels: Mapping[int, str],
    slow: SlowDecode,
    decompress: Callable[[bytes, str, int, int], bytes],
) -> dict[str, ImuSamples] | None:
    """Samples of the MCAP channels ``{channel id: sensor id (= frame_id)}`` of ``mcap_path``.

    ``decompress(data, compression, uncompressed_size, crc)`` returns a chunk's records (and
    refuses a size or checksum mismatch). ``None`` when the file is not an indexed MCAP this
    reader handles (see the module docstring)."""
    sids = sorted(set(channels.values()))
    slot = {sid: k for k, sid in enumerate(sids)}
    ch_slot = {cid: slot[sid] for cid, sid in channels.items()}
    res = {sid: ImuSamples() for sid in sids}
    frames = frame_tables(sids)
    lut = np.full(1 << 16, -1, dtype=np.int64)  # MCAP channel id (uint16) -> sensor slot
    for cid, k in ch_slot.items():
        if not 0 <= cid < lut.size:
            return None
        lut[cid] = k
    with open(mcap_path, "rb") as fh:
        try:
            summary = read_summary(fh)
        except (ValueError, struct.error, UnicodeDecodeError):  # damaged: the message reader decides
            return None
        if summary is None or not summary.chunks or summary.channel_message_counts is None:
            return None
        counts = summary.channel_message_counts
        seen = dict.fromkeys(channels, 0)
        batch: list[Decoded] = []  # decoded chunks not yet split by sensor
        n_batch = 0
        for ci in sorted(summary.chunks, key=lambda c: c.chunk_start_offset):
            mine = [c for c in ci.message_index_offsets if c in channels]
            if not mine:
                continue
            fh.seek(ci.chunk_start_offset)
            rec = fh.read(ci.chunk_length + ci.message_index_length)
            if len(rec) != ci.chunk_length + ci.message_index_length or rec[0] != 0x06:
                return None
            _, _, size, crc = struct.unpack_from("<QQQI", rec, 9)
            n_comp = struct.unpack_from("<I", rec, 37)[0]
            compression = rec[41 : 41 + n_comp].decode("utf-8", "replace")
            n_data = struct.unpack_from("<Q", rec, 41 + n_comp)[0]
            if 49 + n_comp + n_data > ci.chunk_length or compression != ci.compression:
                return None
            buf = np.frombuffer(decompress(rec[49 + n_comp : 49 + n_comp + n_data], compression, size, crc),
                                dtype=np.uint8)
            # every wanted channel's index entries of this chunk: (log time, offset), its slot
            parts, slots, n_pairs = [], [], []
            for cid in mine:
                at = ci.message_index_offsets[cid] - ci.chunk_start_offset
                if at < ci.chunk_length or at + 15 > len(rec) or rec[at] != 0x07:
                    return None
                rcid, n_bytes = struct.unpack_from("<HI", rec, at + 9)
                if rcid != cid or at + 15 + n_bytes > len(rec) or n_bytes % 16:
                    return None
                parts.append(rec[at + 15 : at + 15 + n_bytes])
                slots.append(ch_slot[cid])
                n_pairs.append(n_bytes // 16)
                seen[cid] += n_bytes // 16
            pairs = np.frombuffer(b"".join(parts), dtype="<u8").reshape(-1, 2)
            off = pairs[:, 1].astype(np.int64)
            order = np.argsort(off, kind="stable")  # file order within the chunk
            off = off[order]
            log = pairs[:, 0].astype(np.int64)[order]
            slt = np.repeat(np.asarray(slots, dtype=np.int64), n_pairs)[order]
            if off.size == 0:
                continue
            if off[0] < 0 or off[-1] + 31 > buf.size:
                return None
            hdr = np.ascontiguousarray(buf[off[:, None] + np.arange(31)])
            rec_len = hdr[:, 1:9].copy().view("<u8").ravel().astype(np.int64)
            cids = hdr[:, 9:11].copy().view("<u2").ravel()
            ok = (hdr[:, 0] == 0x05) & (rec_len >= 22) & (off + 9 + rec_len <= buf.size)
            ok &= np.array_equal(hdr[:, 15:23].copy().view("<u8").ravel().astype(np.int64), log)
            ok &= lut[cids] == slt
            if not np.all(ok):
                return None
            batch.append(_decode_chunk(buf, off + 31, rec_len - 22, log, slt, sids, frames, slow, res))
            n_batch += off.size
            if n_batch >= 1 << 20:
                _distribute(batch, sids, res)
                n_batch = 0
    if any(seen[c] != counts.get(c, 0) for c in channels):
        return None  # the indexes do not cover every message of the channel
    _distribute(batch, sids, res)
    for s in res.values():
        if s.stamp_ns:
            # the per-message reader yields log-time order, equal log times in file order (chunks
            # may overlap in time; ties go to the earlier chunk): a stable sort of the file order
            log = np.concatenate(s.log_ns)
            order = np.argsort(log, kind="stable")
            s.stamp_ns = [np.concatenate(s.stamp_ns)[order]]
            s.accel_z = [np.concatenate(s.accel_z)[order]]
            s.log_ns = [log[order]]
    return res


Frames = tuple[NDArray[np.int64], dict[int, tuple[NDArray[np.uint8], int, int]]]
"""Per sensor slot the frame-id length + 1; per such length the expected frame-id bytes of every
slot (rows of other lengths zero), the offset of orientation.x and the message length."""


def frame_tables(sids: list[str]) -> Frames:
    """The :data:`Frames` of the sensors ``sids`` (sensors whose frame ids have one length share
    one layout: one array read per length)."""
    n_str = np.asarray([len(s.encode("utf-8")) + 1 for s in sids], dtype=np.int64)
    tables = {}
    for ns_i in sorted({int(v) for v in n_str}):
        fid = np.zeros((len(sids), ns_i), dtype=np.uint8)
        members = [k for k, v in enumerate(n_str) if v == ns_i]
        for k in members:
            fid[k, : ns_i - 1] = np.frombuffer(sids[k].encode("utf-8"), np.uint8)
        start, total = imu_layout(sids[members[0]])
        tables[ns_i] = (fid, start, total)
    return n_str, tables


def _decode_chunk(
    buf: NDArray[np.uint8], ds: NDArray[np.int64], dl: NDArray[np.int64], log: NDArray[np.int64],
    slt: NDArray[np.int64], sids: list[str], frames: Frames, slow: SlowDecode, res: dict[str, ImuSamples],
) -> Decoded:
    """The Imu messages of one chunk (data at ``ds``, length ``dl``, sensor ``sids[slt]``) decoded:
    (stamps [ns], z acceleration [m/s²], log times [ns], sensor slots) of the decodable ones in
    file order; frame-id mismatches and undecodable messages are counted in ``res``."""
    n = ds.size
    t = np.empty(n, dtype=np.int64)
    z = np.empty(n, dtype=np.float64)
    keep = np.ones(n, dtype=bool)
    done = np.zeros(n, dtype=bool)
    n_str, tables = frames
    ns_row = n_str[slt] if len(tables) > 1 else None
    for ns_i, (fid, start, total) in tables.items():
        rows = np.flatnonzero((dl == total) if ns_row is None else (ns_row == ns_i) & (dl == total))
        if rows.size == 0:
            continue
        head = np.ascontiguousarray(buf[ds[rows][:, None] + np.arange(16 + ns_i)])
        fast = (head[:, 0] == CDR_LE[0]) & (head[:, 1] == CDR_LE[1])
        fast &= head[:, 12:16].copy().view("<u4").ravel() == ns_i
        fast &= head[:, 16 + ns_i - 1] == 0
        rf = rows[fast]
        hf = head[fast]
        sec = hf[:, 4:8].copy().view("<i4").ravel().astype(np.int64)
        nsec = hf[:, 8:12].copy().view("<u4").ravel().astype(np.int64)
        t[rf] = sec * 1_000_000_000 + nsec
        zb = np.ascontiguousarray(buf[ds[rf][:, None] + (start + ACCEL_Z + np.arange(8))])
        z[rf] = zb.view("<f8").ravel()
        mism = np.any(hf[:, 16 : 16 + ns_i - 1] != fid[slt[rf], : ns_i - 1], axis=1)
        if mism.any():
            for k, c in zip(*np.unique(slt[rf][mism], return_counts=True), strict=True):
                res[sids[int(k)]].frame_mismatch += int(c)
        done[rf] = True
    for k in np.flatnonzero(~done):
        d0 = int(ds[k])
        m = slow(bytes(buf[d0 : d0 + int(dl[k])]))
        s = res[sids[int(slt[k])]]
        if m is None:
            s.undecodable += 1
            keep[k] = False
            continue
        t[k], z[k] = m[0], m[1]
        if m[2] != sids[int(slt[k])]:
            s.frame_mismatch += 1
    return t[keep], z[keep], log[keep], slt[keep]


def _distribute(batch: list[Decoded], sids: list[str], res: dict[str, ImuSamples]) -> None:
    """Append the decoded chunks of ``batch`` to their sensors in ``res``, keeping the file order,
    and empty it."""
    if not batch:
        return
    t = np.concatenate([b[0] for b in batch])
    z = np.concatenate([b[1] for b in batch])
    log = np.concatenate([b[2] for b in batch])
    slt = np.concatenate([b[3] for b in batch])
    batch.clear()
    order = np.argsort(slt, kind="stable")
    so = slt[order]
    cuts = np.flatnonzero(np.diff(so)) + 1
    for idx in np.split(order, cuts):
        if idx.size:
            s = res[sids[int(slt[idx[0]])]]
            s.stamp_ns.append(t[idx])
            s.accel_z.append(z[idx])
            s.log_ns.append(log[idx])
