"""Generic rosbag2 (MCAP storage) writing and reading with rosbags, and recovery after a crash.

What is here (no rclpy: this module works without a ROS runtime):

* :func:`typestore` — the ROS 2 Jazzy standard types plus ``crossover_twin_msgs`` registered from
  the ``.msg`` text, found by :func:`msg_dir` (installed share directory first, then the
  checkout's ``msg_defs/msg``). Types of other installed interface packages are registered on
  demand from their ``share/<pkg>/msg/*.msg`` (:func:`ensure_type`).
* :class:`BagWriter` — a rosbag2 directory (``metadata.yaml`` + ``<name>.mcap``, CDR) written
  from raw CDR bytes or from rosbags message objects, with the real QoS profiles in the
  metadata and RIHS01 type hashes. :meth:`BagWriter.flush` pushes everything received so far to
  the file, so that a SIGKILL loses at most what came after the last flush.
* :func:`read_raw` / :func:`bag_topics` — raw CDR out of a bag (player, analysis), with one-line
  :class:`~crossover_twin.errors.BagError` for missing, truncated or corrupt bags.
* :func:`recover` — after a SIGKILL there is no ``metadata.yaml`` and the MCAP has no summary:
  stream-read the MCAP record by record up to the damage and write a complete new bag.

Timestamps are integer nanoseconds (bag log time), everywhere.
"""

from __future__ import annotations

import itertools
import os
import struct
import sys
from collections import defaultdict
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from io import BytesIO
from pathlib import Path
from typing import Any

from rosbags.interfaces import Qos
from rosbags.rosbag2 import Reader, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from crossover_twin.errors import BagError

MSG_PACKAGE = "crossover_twin_msgs"
_CHECKOUT_MSG_DIR = Path(__file__).resolve().parents[2] / "msg_defs" / "msg"


# --- types ----------------------------------------------------------------------------------

def _share_prefixes() -> list[Path]:
    """Install prefixes to look in: AMENT_PREFIX_PATH (colcon/ament), then this Python's prefix."""
    out = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    out.append(Path(sys.prefix))
    return out


def msg_dir() -> Path:
    """Directory with the ``crossover_twin_msgs`` ``.msg`` files.

    The installed share directory comes first, because it describes what the installed Python
    message classes actually serialise; the checkout's ``msg_defs/msg`` is the fallback for an
    editable checkout where the interface package is not built yet.
    """
    candidates = [p / "share" / MSG_PACKAGE / "msg" for p in _share_prefixes()]
    candidates.append(_CHECKOUT_MSG_DIR)
    for c in candidates:
        if any(c.glob("*.msg")):
            return c
    raise BagError(f"{MSG_PACKAGE} .msg files not found (looked in: {', '.join(map(str, candidates))})")


def custom_type_texts(directory: Path | None = None) -> dict[str, str]:
    """``{"crossover_twin_msgs/msg/Name": msg text}`` for every .msg of our package."""
    d = directory or msg_dir()
    return {f"{MSG_PACKAGE}/msg/{p.stem}": p.read_text(encoding="utf-8") for p in sorted(d.glob("*.msg"))}


def _register_texts(store: Typestore, texts: dict[str, str]) -> None:
    types: dict[str, Any] = {}
    for name, text in texts.items():
        types.update(get_types_from_msg(text, name))
    store.register(types)


@lru_cache(maxsize=1)
def typestore() -> Typestore:
    """Jazzy standard types + crossover_twin_msgs (cached; extended by :func:`ensure_type`)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    _register_texts(store, custom_type_texts())
    return store


def _find_installed_msg(typename: str) -> Path | None:
    parts = typename.split("/")
    if len(parts) != 3 or parts[1] != "msg":
        return None
    pkg, _, name = parts
    for prefix in _share_prefixes():
        f = prefix / "share" / pkg / "msg" / f"{name}.msg"
        if f.is_file():
            return f
    return None


def ensure_type(typename: str, store: Typestore | None = None) -> bool:
    """Make ``typename`` known to the typestore, reading installed .msg files if needed.

    Returns False when the type (or one it depends on) cannot be found: the caller skips such
    topics with a warning instead of failing.
    """
    store = store or typestore()
    pending = [typename]
    texts: dict[str, str] = {}
    while pending:
        name = pending.pop()
        if name in store.fielddefs or name in texts:
            continue
        f = _find_installed_msg(name)
        if f is None:
            return False
        text = f.read_text(encoding="utf-8")
        texts[name] = text
        for dep_name, (_, fields) in get_types_from_msg(text, name).items():
            for _, fdesc in fields:
                pending.extend(_nested_names(fdesc))
            if dep_name != name:
                pending.append(dep_name)
    if texts:
        try:
            _register_texts(store, texts)
        except Exception:  # rosbags raises its own TypesysError on bad definitions
            return False
    return typename in store.fielddefs


def _nested_names(fdesc: Any) -> list[str]:
    """Type names referenced by a rosbags field description (nested messages, arrays of them)."""
    kind, rest = fdesc[0], fdesc[1]
    kname = getattr(kind, "name", str(kind))
    if kname == "NAME":
        return [rest]
    if kname in ("ARRAY", "SEQUENCE"):
        return _nested_names(rest[0])
    return []


def type_hash(typename: str) -> str:
    """RIHS01 type hash of a known type (equal to rosidl's, checked in the tests)."""
    return typestore().hash_rihs01(typename)


# --- writing --------------------------------------------------------------------------------

@dataclass
class _Topic:
    connection: Any
    msgtype: str
    count: int = 0


@dataclass
class BagWriter:
    """A rosbag2 directory with MCAP storage, written message by message.

    Use as a context manager, or call :meth:`open` and :meth:`close` (close writes
    metadata.yaml and the MCAP summary: a bag is complete only after it). ``path`` must not
    exist yet (rosbag2 never overwrites).
    """

    path: Path
    """Bag directory to create (e.g. bags/runs/2024-05-01T10-00-00)."""
    custom_data: dict[str, str] = field(default_factory=dict)
    """Free key/value strings stored in metadata.yaml (e.g. {"producer": "recorder"})."""
    compress: bool = False
    """zstd-compress every MCAP chunk (as site bags are: docs/site-bag-format.md)."""

    def __post_init__(self) -> None:
        self.path = Path(self.path)
        self._writer: Writer | None = None
        self._mcap: Any = None
        self._topics: dict[str, _Topic] = {}

    # lifecycle
    def open(self) -> BagWriter:
        if self.path.exists():
            raise BagError(f"{self.path}: output bag exists already (choose a new directory)")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        w = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        if self.compress:
            w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        for k, v in self.custom_data.items():
            w.set_custom_data(k, v)
        try:
            w.open()
        except Exception as exc:
            raise BagError(f"{self.path}: cannot create bag: {exc}") from None
        self._writer = w
        storage = getattr(w, "storage", None)
        # MCAP storage, no per-message compression: message records go straight into the chunk
        self._mcap = storage if type(storage).__name__ == "McapWriter" \
            and w.compression_mode.name in ("NONE", "STORAGE") else None
        return self

    def __enter__(self) -> BagWriter:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def is_open(self) -> bool:
        return self._writer is not None

    def close(self) -> None:
        """Finalise: MCAP summary + footer and metadata.yaml. Safe to call twice."""
        w, self._writer = self._writer, None
        if w is not None:
            storage = getattr(w, "storage", None)
            _zero_empty_chunk_times(storage)
            if self._mcap is not None and self._mcap.chunk.bio.tell():
                _close_chunk(w, self._mcap)
            w.close()

    # topics
    def has_topic(self, topic: str) -> bool:
        return topic in self._topics

    def add_topic(self, topic: str, msgtype: str, qos_profiles: Sequence[Qos] = (),
                  *, msgdef: str | None = None, rihs01: str | None = None) -> None:
        """Declare a topic. ``qos_profiles`` are the offered profiles of its publishers.

        Without ``msgdef``/``rihs01`` the type must be known to :func:`typestore` (standard,
        ours, or installed: see :func:`ensure_type`); otherwise BagError.
        """
        w = self._require_open()
        if topic in self._topics:
            return
        kwargs: dict[str, Any]
        if msgdef is not None and rihs01 is not None:
            kwargs = {"msgdef": msgdef, "rihs01": rihs01}
        else:
            if not ensure_type(msgtype):
                raise BagError(f"{topic}: message type {msgtype!r} is unknown (no .msg found)")
            kwargs = {"typestore": typestore()}
        conn = w.add_connection(topic, msgtype, offered_qos_profiles=list(qos_profiles), **kwargs)
        self._topics[topic] = _Topic(conn, msgtype)

    # messages
    def write_raw(self, topic: str, t_ns: int, data: bytes | memoryview) -> None:
        """Write one CDR-serialised message received (or stamped) at ``t_ns`` [ns since epoch]."""
        w = self._require_open()
        try:
            top = self._topics[topic]
        except KeyError:
            raise BagError(f"{self.path}: topic {topic!r} was not added before writing") from None
        if self._mcap is not None:
            _write_mcap_message(w, self._mcap, top.connection.id, int(t_ns), data)
        else:
            w.write(top.connection, int(t_ns), data)
            top.count += 1

    def write(self, topic: str, t_ns: int, msg: object) -> None:
        """Serialise a rosbags message object (from :func:`typestore`) and write it."""
        top = self._topics.get(topic)
        if top is None:
            raise BagError(f"{self.path}: topic {topic!r} was not added before writing")
        self.write_raw(topic, t_ns, typestore().serialize_cdr(msg, top.msgtype))

    def counts(self) -> dict[str, int]:
        """Messages written per topic so far."""
        if self._mcap is not None:
            # the closed chunks' messages are in the channel statistics, the pending one's in
            # its message index (_write_mcap_message, _close_chunk)
            stats, pending = self._mcap.channel_stats, self._mcap.chunk.msgs
            return {k: stats[v.connection.id] + len(pending.get(v.connection.id, ()))
                    for k, v in self._topics.items()}
        return {k: v.count for k, v in self._topics.items()}

    def flush(self) -> None:
        """Push every message written so far into the .mcap file on disk.

        rosbags collects messages in a chunk of up to 1 MiB in memory; this closes the pending
        chunk and flushes the file, so a SIGKILL afterwards loses nothing written before it
        (see :func:`recover`). Relies on the MCAP writer of rosbags 0.11 (pinned).
        """
        w = self._require_open()
        storage = getattr(w, "storage", None)
        chunk = getattr(storage, "chunk", None)
        if storage is None or chunk is None:
            return
        if chunk.bio.tell():
            _zero_empty_chunk_times(storage)
            if self._mcap is not None:
                _close_chunk(w, storage)
            else:
                storage.close_chunk()
        storage.bio.flush()
        os.fsync(storage.bio.fileno())

    def _require_open(self) -> Writer:
        if self._writer is None:
            raise BagError(f"{self.path}: bag is not open for writing")
        return self._writer


def _zero_empty_chunk_times(storage: Any) -> None:
    """A pending MCAP chunk without messages (only schema and channel records: a topic added
    after the last message) gets message start and end time 0, as the MCAP specification wants
    of a chunk with no messages; rosbags 0.11 (pinned) would write its initial 2**63 - 1 and 0."""
    chunk = getattr(storage, "chunk", None)
    if chunk is not None and not any(chunk.msgs.values()):
        chunk.message_start_time = 0
        chunk.message_end_time = 0


# --- reading --------------------------------------------------------------------------------

_MCAP_MESSAGE = struct.Struct("<BQHIQQ")  # opcode, record length, channel id, sequence, log/publish time
_OP_LEN = struct.Struct("<BQ")  # a record's opcode and length
_U32, _U64, _U64x3 = struct.Struct("<I"), struct.Struct("<Q"), struct.Struct("<QQQ")
_CHUNK_LIMIT = 2**20  # rosbags closes a chunk past 1 MiB; so do we


def _write_mcap_message(w: Any, storage: Any, cid: int, t: int, data: bytes | memoryview) -> None:
    """``Writer.write`` of rosbags 0.11 (pinned) for MCAP storage, without its per-message costs.

    rosbags checks ``connection in self.connections`` (a list of dataclasses compared field by
    field: O(topics) per message), builds each record in a fresh BytesIO and updates six
    statistics per message. Here the same Message record (op 0x05) goes straight into the
    pending chunk with its message-index entry and the chunk's time range; the writer's and the
    storage's counts and time ranges are brought up to date from the chunk when it is closed
    (:func:`_close_chunk`), so close() and the summary are rosbags' own. test_ros_recorder checks
    that a bag written this way equals, record for record, one written through Writer.write.
    """
    chunk = storage.chunk
    if t < chunk.message_start_time:
        chunk.message_start_time = t
    if t > chunk.message_end_time:
        chunk.message_end_time = t
    bio = chunk.bio
    chunk.msgs[cid].append((t, bio.tell()))
    bio.write(_MCAP_MESSAGE.pack(0x05, 22 + len(data), cid, 0, t, t))
    bio.write(data)
    if bio.tell() > _CHUNK_LIMIT:
        _close_chunk(w, storage)


def _close_chunk(w: Any, storage: Any) -> None:
    """``McapWriter.close_chunk`` of rosbags 0.11 (pinned) for a chunk filled by
    :func:`_write_mcap_message`: first the statistics that function leaves to the chunk's end
    (message counts per channel, time ranges of the writer and the storage), then the same
    records (Chunk, one MessageIndex per channel, the ChunkIndex kept for the summary), each
    message index packed in one call instead of two writes per message."""
    chunk = storage.chunk
    if any(chunk.msgs.values()):
        t0, t1 = chunk.message_start_time, chunk.message_end_time
        w.min_timestamp = min(w.min_timestamp, t0)
        w.max_timestamp = max(w.max_timestamp, t1)
        storage.message_start_time = min(storage.message_start_time, t0)
        storage.message_end_time = max(storage.message_end_time, t1)
    for cid, msgs in chunk.msgs.items():
        w.counts[cid] += len(msgs)
        storage.channel_stats[cid] += len(msgs)
    raw = chunk.bio.getvalue()
    size = len(raw)
    compressed = storage.compressor(raw)
    name = storage.compression.encode()
    bio = storage.bio
    chunk_start = bio.tell()
    body = _U64x3.pack(chunk.message_start_time, chunk.message_end_time, size) + _U32.pack(0) \
        + _U32.pack(len(name)) + name + _U64.pack(len(compressed))
    bio.write(_OP_LEN.pack(0x06, len(body) + len(compressed)))
    bio.write(body)
    bio.write(compressed)
    chunk_end = bio.tell()
    offsets = []
    for cid, msgs in chunk.msgs.items():
        offsets.append((cid, bio.tell()))
        n = len(msgs)
        bio.write(_OP_LEN.pack(0x07, 6 + 16 * n))
        bio.write(struct.pack(f"<HI{2 * n}Q", cid, 16 * n, *itertools.chain.from_iterable(msgs)))
    rec = BytesIO()
    rec.write(_U64x3.pack(chunk.message_start_time, chunk.message_end_time, chunk_start))
    rec.write(_U64.pack(chunk_end - chunk_start))
    rec.write(_U32.pack(len(offsets) * 10))
    for cid, offset in offsets:
        rec.write(struct.pack("<HQ", cid, offset))
    rec.write(_U64.pack(bio.tell() - chunk_end))
    rec.write(_U32.pack(len(name)) + name)
    rec.write(struct.pack("<QQ", len(compressed), size))
    storage.chunks.append(rec)
    storage.chunk = type(chunk)(2**63 - 1, 0, BytesIO(), defaultdict(list))


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag, as the player and analysis need it."""

    name: str
    """Topic name (e.g. "/twin/degradation")."""
    msgtype: str
    """Type name (e.g. "crossover_twin_msgs/msg/DegradationState")."""
    count: int
    """Number of messages in the bag (e.g. 3)."""
    qos_profiles: tuple[Qos, ...]
    """Offered QoS profiles recorded in metadata.yaml (possibly empty)."""
    rihs01: str
    """RIHS01 type hash from metadata.yaml ('' if the bag has none)."""


def _open_reader(path: Path) -> Reader:
    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: bag does not exist")
    if path.is_dir() and not (path / "metadata.yaml").is_file():
        hint = " (an interrupted recording? run `crossover-twin record --recover` on it)" \
            if any(path.glob("*.mcap")) else ""
        raise BagError(f"{path}: not a rosbag2 directory, metadata.yaml is missing{hint}")
    try:
        reader = Reader(path)
        reader.open()
    except Exception as exc:
        raise BagError(f"{path}: cannot open bag: {_one_line(exc)}") from None
    return reader


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def bag_topics(path: str | os.PathLike[str]) -> list[TopicInfo]:
    """Topics of a bag with their types, counts, offered QoS and hashes."""
    reader = _open_reader(Path(path))
    try:
        out = []
        for c in reader.connections:
            out.append(TopicInfo(c.topic, c.msgtype, c.msgcount,
                                 tuple(getattr(c.ext, "offered_qos_profiles", ()) or ()), c.digest or ""))
        return out
    finally:
        reader.close()


def bag_time_range(path: str | os.PathLike[str]) -> tuple[int, int]:
    """(first, last) message log time [ns] of a bag (both inclusive)."""
    reader = _open_reader(Path(path))
    try:
        if not reader.message_count:
            raise BagError(f"{path}: bag holds no messages")
        # rosbags' end_time is one past the last message.
        return int(reader.start_time), int(reader.end_time) - 1
    finally:
        reader.close()


def read_raw(path: str | os.PathLike[str], topics: Iterable[str] | None = None
             ) -> Iterator[tuple[str, str, int, bytes]]:
    """Yield ``(topic, msgtype, t_ns, cdr_bytes)`` in log-time order.

    A truncated or corrupt storage file raises a one-line BagError at the point of damage.
    """
    path = Path(path)
    reader = _open_reader(path)
    try:
        wanted = set(topics) if topics is not None else None
        conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
        if not conns:  # rosbags reads every connection when given none
            return
        try:
            for conn, t_ns, raw in reader.messages(connections=conns):
                yield conn.topic, conn.msgtype, int(t_ns), bytes(raw)
        except BagError:
            raise
        except Exception as exc:
            raise BagError(f"{path}: bag is corrupt or truncated: {_one_line(exc)}") from None
    finally:
        reader.close()


def read_messages(path: str | os.PathLike[str], topics: Iterable[str] | None = None
                  ) -> Iterator[tuple[str, int, object]]:
    """Yield ``(topic, t_ns, message)`` deserialised with the bag's own type definitions."""
    from rosbags.highlevel import AnyReader

    path = Path(path)
    _open_reader(path).close()  # the one-line errors for missing/incomplete bags
    try:
        with AnyReader([path]) as reader:
            wanted = set(topics) if topics is not None else None
            conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
            if not conns:  # rosbags reads every connection when given none
                return
            for conn, t_ns, raw in reader.messages(connections=conns):
                yield conn.topic, int(t_ns), reader.deserialize(raw, conn.msgtype)
    except BagError:
        raise
    except Exception as exc:
        raise BagError(f"{path}: cannot read bag: {_one_line(exc)}") from None


# --- recovery after SIGKILL -----------------------------------------------------------------

@dataclass(frozen=True)
class RecoveryResult:
    """What :func:`recover` salvaged."""

    path: Path
    """The new, complete bag directory."""
    messages: int
    """Messages recovered (e.g. 3990)."""
    per_topic: dict[str, int]
    """Messages recovered per topic."""
    damaged_tail: bool
    """True if the MCAP ended in an incomplete record (the usual state after SIGKILL)."""


def _mcap_file(src: Path) -> Path:
    if src.is_file() and src.suffix == ".mcap":
        return src
    files = sorted(src.glob("*.mcap")) if src.is_dir() else []
    if not files:
        raise BagError(f"{src}: no .mcap file to recover")
    if len(files) > 1:
        raise BagError(f"{src}: {len(files)} .mcap files; pass the one to recover")
    return files[0]


def recover(src: str | os.PathLike[str], dst: str | os.PathLike[str] | None = None) -> RecoveryResult:
    """Salvage an interrupted recording into a complete bag at ``dst``.

    ``src`` is the bag directory left by a killed recorder (an .mcap without summary and no
    metadata.yaml) or the .mcap itself. Records are read in file order until the first
    incomplete one; schemas, channels (with their offered QoS) and every complete message
    before the damage are written to a new bag (default: ``<src>.recovered``). ``src`` is left
    untouched. Type hashes are recomputed from the message definitions stored in the MCAP.
    """
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    src = Path(src)
    mcap_path = _mcap_file(src)
    bag_dir = mcap_path.parent if src.is_file() else src
    out = Path(dst) if dst is not None else bag_dir.with_name(bag_dir.name + ".recovered")

    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    store = get_typestore(Stores.EMPTY)
    per_topic: dict[str, int] = {}
    damaged = False
    total = 0
    with mcap_path.open("rb") as fh, BagWriter(out, custom_data={"recovered_from": str(mcap_path)},
                                               compress=True) as bag:
        records = StreamReader(fh, skip_magic=False, emit_chunks=False, validate_crcs=True).records
        while True:
            try:
                rec = next(records)
            except StopIteration:
                break
            except (McapError, EOFError, struct.error, ValueError, OSError, IndexError):
                damaged = True
                break
            if isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                channels[rec.id] = rec
            elif isinstance(rec, Message):
                ch = channels.get(rec.channel_id)
                if ch is None:
                    continue
                if not bag.has_topic(ch.topic):
                    sc = schemas.get(ch.schema_id)
                    if sc is None:
                        continue
                    msgdef = sc.data.decode("utf-8")
                    if sc.name not in store.fielddefs:
                        store.register(get_types_from_msg(msgdef, sc.name))
                    qos = _qos_from_channel_metadata(ch.metadata.get("offered_qos_profiles", ""))
                    bag.add_topic(ch.topic, sc.name, qos, msgdef=msgdef, rihs01=store.hash_rihs01(sc.name))
                bag.write_raw(ch.topic, rec.log_time, rec.data)
                per_topic[ch.topic] = per_topic.get(ch.topic, 0) + 1
                total += 1
    return RecoveryResult(out, total, per_topic, damaged)


def _qos_from_channel_metadata(text: str) -> list[Qos]:
    """Parse the ``offered_qos_profiles`` YAML that rosbags/rosbag2 put in MCAP channel metadata."""
    from rosbags.rosbag2.metadata import parse_qos

    try:
        return parse_qos(text) if text.strip() else []
    except Exception:  # unreadable QoS is not worth losing the messages for
        return []
