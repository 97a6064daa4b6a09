#!/usr/bin/env python3
"""Generate the bad-input corpus ``test/bad_inputs/`` (issue 9) from committed inputs.

Every case is a directory holding its input files and ``case.yaml``::

    description: what is wrong
    argv: [process, "{case}/bag", --json, "{out}/p.json"]   # crossover-twin arguments
    expect: error        # error: non-zero exit + one stderr line; ok: exit 0 (a tolerated oddity)
    mentions:            # what the one error line must contain (file, field, value, allowed)
      file: "{case}/bag"
      field: nan_samples
    outputs: []          # expect: ok only - files that must exist in {out} afterwards
    output_contains: {}  # expect: ok only - {file: [substrings]}

``{case}`` is the case directory, ``{out}`` a fresh output directory (it holds a file written
before the run that must stay untouched), ``{corpus}`` the corpus root. The bag cases are built
from a 2 s, 2-sensor crop of ``bags/examples/site_example`` (the first passage) so that the
corpus stays small. Run from the repository root::

    .venv/bin/python tools/make_bad_inputs.py          # rewrites test/bad_inputs/
"""

from __future__ import annotations

import shutil
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rosbags.rosbag2 import Writer  # noqa: E402
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from crossover_twin.core.sensors.layout import SensorLayout  # noqa: E402
from crossover_twin.io.site_bag import (  # noqa: E402
    IMU_TYPE,
    LAYOUT_TOPIC,
    QOS_LATCHED,
    QOS_SENSOR,
    STRING_TYPE,
    encode_imu,
    imu_topic,
    layout_to_yaml_text,
    read_site_bag,
)

OUT = ROOT / "test" / "bad_inputs"
EXAMPLE = ROOT / "bags" / "examples" / "site_example"
SENSORS = ("D030_cess", "D030_6ft")
CROP_S = (7.6, 9.6)  # the first passage of the example bag is at 8.13 s
STD = get_typestore(Stores.ROS2_JAZZY)

Streams = dict[str, tuple[np.ndarray, np.ndarray]]


def _base() -> tuple[SensorLayout, Streams]:
    bag = read_site_bag(EXAMPLE)
    lay = SensorLayout.of([s for s in bag.layout if s.sensor_id in SENSORS])
    streams: Streams = {}
    for sid in SENSORS:
        t, a = bag.streams[sid]
        m = (t >= CROP_S[0]) & (t < CROP_S[1])
        streams[sid] = (bag.t0_ns + np.rint(t[m] * 1e9).astype(np.int64), a[m].copy())
    return lay, streams


def write_bag(
    path: Path,
    layout_text: str | None,
    streams: Streams,
    *,
    layout_topic: bool = True,
    sensors_yaml: bool = True,
    extra: list[tuple[str, str, list[tuple[int, bytes]]]] = (),  # type: ignore[assignment]
    frame_ids: dict[str, str] | None = None,
    log_times: dict[str, np.ndarray] | None = None,
) -> None:
    """A rosbag2 MCAP directory written directly (so that it may break the contract on purpose)."""
    if path.exists():
        shutil.rmtree(path)
    w = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    w.set_custom_data("crossover_twin.site_bag_version", "1")
    w.open()
    conns = {
        sid: w.add_connection(imu_topic(sid), IMU_TYPE, typestore=STD, offered_qos_profiles=[QOS_SENSOR])
        for sid in streams
    }
    t_first = min(int(t.min()) for t, _ in streams.values() if t.size)
    if layout_topic and layout_text is not None:
        lc = w.add_connection(LAYOUT_TOPIC, STRING_TYPE, typestore=STD, offered_qos_profiles=[QOS_LATCHED])
        w.write(lc, t_first, STD.serialize_cdr(STD.types[STRING_TYPE](data=layout_text), STRING_TYPE))
    for topic, msgtype, msgs in extra:
        c = w.add_connection(topic, msgtype, typestore=STD, msgdef="float64 x\n", rihs01="RIHS01_" + "0" * 64)
        for t, raw in msgs:
            w.write(c, t, raw)
    rows = []
    for sid, (t, a) in streams.items():
        enc = encode_imu(t, (frame_ids or {}).get(sid, sid), a)
        lt = (log_times or {}).get(sid, t)  # receive time; a jumping sensor clock only moves the stamps
        rows += [(int(ti), sid, enc[i].tobytes()) for i, ti in enumerate(lt.tolist())]
    for t, sid, raw in sorted(rows, key=lambda r: r[0]):
        w.write(conns[sid], t, raw)
    w.close()
    if sensors_yaml and layout_text is not None:
        (path / "sensors.yaml").write_text(layout_text, encoding="utf-8")


def alias_bomb(indent: str = "", levels: int = 9, width: int = 9) -> str:
    """YAML list items (at ``indent``) of anchors, each holding ``width`` aliases of the one
    before: a "billion laughs" document, ``width ** levels`` strings once expanded."""
    lines = [f"{indent}- &l0 [" + ", ".join(['"lol"'] * width) + "]"]
    for i in range(1, levels):
        lines.append(f"{indent}- &l{i} [" + ", ".join([f"*l{i - 1}"] * width) + "]")
    return "\n".join(lines) + "\n"


def mcap_of(bag: Path) -> Path:
    return next(bag.glob("*.mcap"))


def case(
    name: str,
    description: str,
    argv: list[str],
    *,
    expect: str = "error",
    mentions: dict[str, str] | None = None,
    files: dict[str, str] | None = None,
    outputs: list[str] | None = None,
    output_contains: dict[str, list[str]] | None = None,
    output_differs: dict[str, list[str]] | None = None,
) -> Path:
    d = OUT / name
    d.mkdir(parents=True, exist_ok=True)
    for rel, text in (files or {}).items():
        (d / rel).parent.mkdir(parents=True, exist_ok=True)
        (d / rel).write_text(text, encoding="utf-8")
    doc: dict[str, Any] = {"description": description, "argv": argv, "expect": expect}
    if mentions:
        doc["mentions"] = mentions
    if outputs:
        doc["outputs"] = outputs
    if output_contains:
        doc["output_contains"] = output_contains
    if output_differs:
        doc["output_differs"] = output_differs
    (d / "case.yaml").write_text(
        "# generated by tools/make_bad_inputs.py - edit the generator, not this file\n"
        + yaml.safe_dump(doc, sort_keys=False, width=200, allow_unicode=True),
        encoding="utf-8",
    )
    return d


PROCESS = ["process", "{case}/bag", "--json", "{out}/p.json"]
STRICT = [*PROCESS, "--strict"]


def bag_cases(lay: SensorLayout, streams: Streams) -> None:
    text = layout_to_yaml_text(lay, "default (crop of bags/examples/site_example)")

    def bag_case(name: str, desc: str, argv: list[str] = STRICT, **kw: Any) -> Path:
        return case(name, desc, argv, **kw)

    # a good bag: control cases (the runner must see these succeed)
    d = bag_case(
        "control_bag_ok",
        "a good cropped site bag: process succeeds (control)",
        PROCESS,
        expect="ok",
        outputs=["p.json"],
        output_contains={"p.json": ['"bag_issues": {}']},
    )
    write_bag(d / "bag", text, streams)
    good_mcap = mcap_of(d / "bag").read_bytes()
    n = len(good_mcap)

    def bytes_case(name: str, desc: str, data: bytes, mentions: dict[str, str]) -> None:
        d = bag_case(name, desc, PROCESS, mentions=mentions)
        write_bag(d / "bag", text, streams)
        mcap_of(d / "bag").write_bytes(data)

    bytes_case(
        "bag_truncated_half",
        "MCAP cut at half its length (an interrupted copy)",
        good_mcap[: n // 2],
        {"file": "{case}/bag", "what": "truncated"},
    )
    bytes_case(
        "bag_truncated_header",
        "MCAP cut after 20 bytes",
        good_mcap[:20],
        {"file": "{case}/bag", "what": "truncated"},
    )
    bytes_case("bag_empty_mcap", "MCAP file of zero bytes", b"", {"file": "{case}/bag", "what": "empty"})
    flipped = bytearray(good_mcap)
    for i in range(n // 3, n // 3 + 64):
        flipped[i] ^= 0xFF
    bytes_case(
        "bag_corrupt_flipped",
        "64 bytes inverted inside the chunk data",
        bytes(flipped),
        {"file": "{case}/bag", "what": "corrupt"},
    )
    magic = bytearray(good_mcap)
    magic[:8] = b"NOTMCAP!"
    bytes_case(
        "bag_corrupt_magic", "MCAP magic overwritten", bytes(magic), {"file": "{case}/bag", "what": "corrupt"}
    )

    # metadata.yaml
    d = bag_case(
        "bag_metadata_broken_yaml",
        "metadata.yaml is not YAML",
        PROCESS,
        mentions={"file": "metadata.yaml", "what": "YAML"},
    )
    write_bag(d / "bag", text, streams)
    (d / "bag" / "metadata.yaml").write_text(
        "rosbag2_bagfile_information: [unclosed\n  : : :\n", encoding="utf-8"
    )
    d = bag_case(
        "bag_metadata_wrong_version",
        "metadata.yaml version 999",
        PROCESS,
        mentions={"file": "{case}/bag", "field": "version", "value": "999"},
    )
    write_bag(d / "bag", text, streams)
    meta = (d / "bag" / "metadata.yaml").read_text(encoding="utf-8")
    (d / "bag" / "metadata.yaml").write_text(meta.replace("version: 9", "version: 999"), encoding="utf-8")
    d = bag_case(
        "bag_metadata_path_escape",
        "metadata.yaml names a file outside the bag (../../etc/passwd)",
        PROCESS,
        mentions={"file": "{case}/bag", "field": "relative_file_paths", "value": "../../etc/passwd"},
    )
    write_bag(d / "bag", text, streams)
    meta = (d / "bag" / "metadata.yaml").read_text(encoding="utf-8")
    mname = mcap_of(d / "bag").name
    (d / "bag" / "metadata.yaml").write_text(
        meta.replace(f"- {mname}", "- ../../etc/passwd").replace(f"path: {mname}", "path: ../../etc/passwd"),
        encoding="utf-8",
    )
    d = bag_case(
        "bag_metadata_missing",
        "metadata.yaml missing (recording interrupted)",
        PROCESS,
        mentions={"file": "{case}/bag", "what": "metadata.yaml"},
    )
    write_bag(d / "bag", text, streams)
    (d / "bag" / "metadata.yaml").unlink()
    d = bag_case(
        "bag_metadata_wrong_count",
        "metadata.yaml message counts do not match the MCAP",
        PROCESS,
        expect="ok",
        outputs=["p.json"],
    )
    write_bag(d / "bag", text, streams)
    meta = (d / "bag" / "metadata.yaml").read_text(encoding="utf-8")
    (d / "bag" / "metadata.yaml").write_text(
        meta.replace("message_count: 1601", "message_count: 99"), encoding="utf-8"
    )

    # message types
    d = bag_case(
        "bag_unknown_msgtype",
        "an extra topic of a type nobody knows (--strict rejects)",
        STRICT,
        mentions={
            "file": "{case}/bag",
            "field": "unknown_topics",
            "value": "/site/weather",
            "allowed": "allowed",
        },
    )
    write_bag(
        d / "bag",
        text,
        streams,
        extra=[
            (
                "/site/weather",
                "acme_msgs/msg/Weather",
                [(int(streams[SENSORS[0]][0][0]), b"\x00\x01\x00\x00" + b"\x00" * 8)],
            )
        ],
    )
    bag_case(
        "bag_unknown_msgtype_tolerated",
        "an extra topic of an unknown type: reported, samples used",
        ["process", "{corpus}/bag_unknown_msgtype/bag", "--json", "{out}/p.json"],
        expect="ok",
        outputs=["p.json"],
        output_contains={"p.json": ["unknown_topics", "/site/weather", "acme_msgs/msg/Weather"]},
    )
    d = bag_case(
        "bag_mismatched_type",
        "a sensor topic recorded as std_msgs/msg/Float64 instead of Imu",
        STRICT,
        mentions={
            "file": "{case}/bag",
            "field": "unknown_topics",
            "value": "/site/sensors/D045_cess/imu",
            "allowed": "allowed",
        },
    )
    t0 = int(streams[SENSORS[0]][0][0])
    write_bag(
        d / "bag",
        text,
        streams,
        extra=[
            (
                imu_topic("D045_cess"),
                "std_msgs/msg/Float64",
                [(t0, b"\x00\x01\x00\x00" + np.float64(1.0).tobytes())],
            )
        ],
    )
    d = bag_case(
        "bag_frame_id_mismatch",
        "Imu header.frame_id is another sensor's id",
        STRICT,
        mentions={"file": "{case}/bag", "field": "frame_id_mismatch", "value": "D030_6ft"},
    )
    write_bag(d / "bag", text, streams, frame_ids={"D030_6ft": "D030_cess"})

    # sample values and stamps
    def stream_case(
        name: str, desc: str, mod: Streams, mentions: dict[str, str], tolerated: list[str]
    ) -> None:
        d = bag_case(name, desc, STRICT, mentions=mentions)
        write_bag(d / "bag", text, mod, log_times={k: t for k, (t, _) in streams.items()})
        bag_case(
            name + "_tolerated",
            desc + ": reported, processing goes on (same bag, no --strict)",
            ["process", "{corpus}/" + name + "/bag", "--json", "{out}/p.json"],
            expect="ok",
            outputs=["p.json"],
            output_contains={"p.json": tolerated},
        )

    def mod_a(sid: str, f: Any) -> Streams:
        out = {k: (t.copy(), a.copy()) for k, (t, a) in streams.items()}
        f(out[sid])
        return out

    def put(v: float, i0: int, i1: int) -> Any:
        def f(ta: tuple[np.ndarray, np.ndarray]) -> None:
            ta[1][i0:i1] = v

        return f

    stream_case(
        "bag_nan_samples",
        "40 NaN accelerations on D030_cess",
        mod_a("D030_cess", put(np.nan, 100, 140)),
        {"file": "{case}/bag", "field": "nan_samples", "value": "D030_cess"},
        ["nan_samples", "D030_cess"],
    )
    stream_case(
        "bag_inf_samples",
        "+inf accelerations on D030_6ft",
        mod_a("D030_6ft", put(np.inf, 500, 510)),
        {"file": "{case}/bag", "field": "nan_samples", "value": "D030_6ft"},
        ["nan_samples", "D030_6ft"],
    )

    def jump(ta: tuple[np.ndarray, np.ndarray]) -> None:
        ta[0][400:] -= 5_000_000_000

    stream_case(
        "bag_clock_jump_back",
        "D030_cess clock jumps back 5 s mid-bag",
        mod_a("D030_cess", jump),
        {"file": "{case}/bag", "field": "clock_jumps_backward", "value": "D030_cess"},
        ["clock_jumps_backward", "D030_cess"],
    )

    def fwd(ta: tuple[np.ndarray, np.ndarray]) -> None:
        ta[0][400:] += 3600 * 1_000_000_000

    stream_case(
        "bag_clock_jump_forward",
        "D030_6ft clock jumps forward 1 h mid-bag",
        mod_a("D030_6ft", fwd),
        {"file": "{case}/bag", "field": "clock_jumps_forward", "value": "D030_6ft"},
        ["clock_jumps_forward", "D030_6ft"],
    )

    def dup(ta: tuple[np.ndarray, np.ndarray]) -> None:
        ta[0][301:341] = ta[0][300]

    stream_case(
        "bag_duplicate_stamps",
        "40 samples of D030_cess share one stamp",
        mod_a("D030_cess", dup),
        {"file": "{case}/bag", "field": "duplicate_stamps", "value": "D030_cess"},
        ["duplicate_stamps", "D030_cess"],
    )

    # layout
    d = bag_case(
        "bag_sensor_not_in_layout",
        "Imu topic of D045_cess, which sensors.yaml does not list",
        STRICT,
        mentions={"file": "{case}/bag", "field": "sensors_not_in_layout", "value": "D045_cess"},
    )
    extra_s = dict(streams)
    extra_s["D045_cess"] = (streams["D030_cess"][0].copy(), streams["D030_cess"][1].copy())
    write_bag(d / "bag", text, extra_s)
    d = bag_case(
        "bag_sensors_yaml_missing_no_topic",
        "no sensors.yaml and no /site/sensor_layout topic",
        PROCESS,
        mentions={"file": "{case}/bag", "field": "sensors.yaml", "what": "no sensor layout"},
    )
    write_bag(d / "bag", text, streams, layout_topic=False, sensors_yaml=False)
    d = bag_case(
        "bag_sensors_yaml_missing_topic_used",
        "no sensors.yaml: the latched layout topic is used",
        PROCESS,
        expect="ok",
        outputs=["p.json"],
        output_contains={"p.json": ["layout_source", "/site/sensor_layout"]},
    )
    write_bag(d / "bag", text, streams, sensors_yaml=False)
    d = bag_case(
        "bag_sensors_yaml_bad_side",
        "sensors.yaml: side: left",
        PROCESS,
        mentions={
            "file": "sensors.yaml",
            "field": "sensors[0].side",
            "value": "left",
            "allowed": "cess, 6ft",
        },
    )
    write_bag(d / "bag", text, streams)
    (d / "bag" / "sensors.yaml").write_text(text.replace("side: cess", "side: left", 1), encoding="utf-8")
    d = bag_case(
        "bag_sensors_yaml_unknown_key",
        "sensors.yaml: an unknown key in a sensor",
        PROCESS,
        mentions={"file": "sensors.yaml", "field": "sensors[0].colour", "value": "red"},
    )
    write_bag(d / "bag", text, streams)
    (d / "bag" / "sensors.yaml").write_text(
        text.replace("kind: mems", "kind: mems, colour: red", 1), encoding="utf-8"
    )
    d = bag_case(
        "bag_sensors_yaml_rate_in_khz",
        "sensors.yaml: sample_rate_hz 0.4 (kHz given for Hz)",
        PROCESS,
        mentions={
            "file": "sensors.yaml",
            "field": "sample_rate_hz",
            "value": "0.4",
            "allowed": "50 to 10000 Hz",
        },
    )
    write_bag(d / "bag", text, streams)
    (d / "bag" / "sensors.yaml").write_text(
        text.replace("sample_rate_hz: 400.0", "sample_rate_hz: 0.4", 1), encoding="utf-8"
    )
    d = bag_case(
        "bag_sensors_yaml_malicious_id",
        "sensors.yaml: sensor id ../../etc/x (path traversal)",
        PROCESS,
        mentions={"file": "sensors.yaml", "field": "sensors[0].id", "value": "../../etc/x"},
    )
    write_bag(d / "bag", text, streams)
    (d / "bag" / "sensors.yaml").write_text(
        text.replace("id: D030_cess", "id: ../../etc/x", 1), encoding="utf-8"
    )
    d = bag_case(
        "bag_sensors_yaml_absolute_id",
        "sensors.yaml: sensor id /tmp/evil (absolute path)",
        PROCESS,
        mentions={"file": "sensors.yaml", "field": "sensors[0].id", "value": "/tmp/evil"},
    )
    write_bag(d / "bag", text, streams)
    (d / "bag" / "sensors.yaml").write_text(
        text.replace("id: D030_cess", "id: /tmp/evil", 1), encoding="utf-8"
    )

    d = bag_case(
        "bag_sensors_yaml_alias_bomb",
        "sensors.yaml: a 'billion laughs' alias bomb in its notes",
        PROCESS,
        mentions={"file": "sensors.yaml", "what": "alias", "allowed": "200000 nodes"},
    )
    write_bag(d / "bag", text, streams)
    (d / "bag" / "sensors.yaml").write_text(
        text.replace("sensors:\n", "notes:\n" + alias_bomb("  ") + "sensors:\n", 1), encoding="utf-8"
    )
    d = bag_case(
        "bag_sensors_yaml_duplicate_key",
        "sensors.yaml: side given twice in one sensor (the last one would win)",
        PROCESS,
        mentions={"file": "sensors.yaml", "field": "side", "what": "duplicate key", "allowed": "once"},
    )
    write_bag(d / "bag", text, streams)
    (d / "bag" / "sensors.yaml").write_text(
        text.replace("side: cess,", "side: cess, side: 6ft,", 1), encoding="utf-8"
    )
    # analyze's sample rate counted the idle time between passages (264 Hz for 400 Hz loggers)
    d = case(
        "bag_idle_gap_analyze_rate",
        "analyze a bag with 3 s without samples mid-record (idle between passages): the rate of the "
        "sample stamps, 400 Hz, not the count over the log span",
        ["analyze", "{case}/bag", "--json", "{out}/a.json"],
        expect="ok",
        outputs=["a.json"],
        output_contains={"a.json": ['"rate_hz": 399.9999']},  # 1 / the median stamp step
    )
    idle = {}
    for sid, (t, a) in streams.items():
        half = t.size // 2
        t2 = t.copy()
        t2[half:] += 3_000_000_000
        idle[sid] = (t2, a)
    write_bag(d / "bag", text, idle, log_times={k: t for k, (t, _) in idle.items()})
    case(
        "bag_no_passage_events_analyze",
        "analyze a site bag without /site/train_passage events: the passages the data show",
        ["analyze", "{corpus}/control_bag_ok/bag", "--json", "{out}/a.json"],
        expect="ok",
        outputs=["a.json"],
        output_contains={"a.json": ['"source": "detected"', '"direction": 0']},
    )

    # paths
    case(
        "bag_missing",
        "the bag directory does not exist",
        PROCESS,
        mentions={"file": "{case}/bag", "what": "does not exist"},
    )
    d = case(
        "bag_is_a_file",
        "the .mcap file given instead of the bag directory",
        [
            "process",
            "{corpus}/control_bag_ok/bag/" + mcap_of(OUT / "control_bag_ok" / "bag").name,
            "--json",
            "{out}/p.json",
        ],
        mentions={"file": ".mcap", "what": "rosbag2 directory"},
    )
    # calibrate on a broken bag: the report directory must not be half-written
    case(
        "calibrate_truncated_bag",
        "calibrate on a truncated bag: no half-written report",
        ["calibrate", "{corpus}/bag_truncated_half/bag", "--site", "default", "--report", "{out}/report"],
        mentions={"file": "bag_truncated_half/bag", "what": "truncated"},
    )


def import_and_site_cases(lay: SensorLayout, streams: Streams) -> None:
    """``import`` of a logger folder, and bags that belong to another site (io/site_check.py)."""
    ids = list(lay.ids)
    layout = layout_to_yaml_text(lay)
    row = "\n".join(f"{i / 400.0:.4f},0,0,256" for i in range(8))
    imp = ["import", "{case}/loggers", "--layout", "{case}/loggers/sensors.yaml", "--out", "{out}/bag"]
    case(
        "import_relative_times_without_start",
        "logger CSV times from the logger start, and no --start",
        imp,
        mentions={"file": f"{ids[0]}.csv", "field": "time", "allowed": "--start"},
        files={"loggers/sensors.yaml": layout, f"loggers/{ids[0]}.csv": "Time,Ax,Ay,Az\n" + row + "\n"},
    )
    case(
        "import_file_not_in_layout",
        "a logger file whose name is no sensor id of sensors.yaml",
        [*imp, "--start", "1700000000"],
        mentions={"file": "loggers", "field": "file name", "value": "D999_cess.csv", "allowed": ids[0]},
        files={"loggers/sensors.yaml": layout, "loggers/D999_cess.csv": row + "\n"},
    )
    case(
        "import_bad_row",
        "a logger row with a word where a count goes",
        [*imp, "--start", "1700000000"],
        mentions={"file": f"{ids[0]}.csv", "field": "line 3", "allowed": "numbers"},
        files={
            "loggers/sensors.yaml": layout,
            f"loggers/{ids[0]}.csv": "0.0,0,0,256\n0.0025,0,0,256\n0.005,0,zero,256\n",
        },
    )
    case(
        "import_bad_start",
        "--start that is neither Unix seconds nor an ISO time with a zone",
        [*imp, "--start", "yesterday"],
        mentions={"field": "--start", "value": "yesterday", "allowed": "ISO 8601"},
        files={"loggers/sensors.yaml": layout, f"loggers/{ids[0]}.csv": row + "\n"},
    )
    case(
        "import_layout_not_of_site",
        "loggers laid out on the example bag's chainages, imported for the default site",
        [*imp, "--start", "1700000000", "--site", "default"],
        mentions={"file": "sensors.yaml", "what": "does not fit the site", "value": "x_m",
                  "allowed": "--force"},
        files={"loggers/sensors.yaml": layout, f"loggers/{ids[0]}.csv": row + "\n"},
    )
    # another site's bag: the example bag's chainages are not the default site's (no fingerprint)
    case(
        "calibrate_other_site_chainages",
        "calibrate a bag whose sensors' chainages are not the site's (no fingerprint recorded)",
        ["calibrate", "{corpus}/control_bag_ok/bag", "--site", "default", "--report", "{out}/report"],
        mentions={"file": "control_bag_ok/bag", "what": "does not fit the site", "value": "x_m",
                  "allowed": "--force"},
    )
    # ... and a bag that records the fingerprint of the plain site, calibrated against the default one
    from crossover_twin.io.site import load_site
    from crossover_twin.io.site_check import site_fingerprint

    plain = load_site("plain")
    on_plain = SensorLayout.of(
        [replace(s, bearer=20 + i, x_m=plain.bearer("down", 20 + i).x) for i, s in enumerate(lay)]
    )
    d = case(
        "calibrate_other_site_fingerprint",
        "calibrate a bag laid out on the plain site (its sensors.yaml fingerprint) against the default site",
        ["calibrate", "{case}/bag", "--site", "default", "--report", "{out}/report"],
        mentions={"file": "{case}/bag", "what": "fingerprint", "value": "plain", "allowed": "--force"},
    )
    write_bag(d / "bag", layout_to_yaml_text(on_plain, plain.name, site_fingerprint(plain)), streams)
    case(
        "process_other_site_fingerprint",
        "process --site default on a bag laid out on the plain site",
        ["process", "{corpus}/calibrate_other_site_fingerprint/bag", "--site", "default",
         "--json", "{out}/p.json"],
        mentions={"file": "calibrate_other_site_fingerprint/bag", "what": "fingerprint",
                  "allowed": "--force"},
    )


def campaigns_over_time_cases() -> None:
    """``compare`` and ``forecast`` inputs that are not campaigns, or too few."""
    report = (
        '{"steps": [{"name": "baseline", "effects_added": [], "mean_abs_error_pct": 2.0}], '
        '"final": {"stiffness": [], "degradation": {}}}\n'
    )
    case(
        "cli_compare_one_campaign",
        "compare with a single campaign",
        ["compare", "{case}/r2019", "--out", "{out}/cmp"],
        mentions={"field": "inputs", "allowed": "two or more"},
        files={"r2019/report.json": report},
    )
    case(
        "cli_compare_not_a_campaign",
        "compare given a JSON file that is no calibration report",
        ["compare", "{case}/r2019", "{case}/notes.json", "--out", "{out}/cmp"],
        mentions={"file": "notes.json", "what": "not a calibration report"},
        files={"r2019/report.json": report, "notes.json": '{"hello": 1}\n'},
    )
    case(
        "cli_compare_bag_without_site",
        "compare given a site bag to calibrate, without --site",
        ["compare", "{case}/r2019", "{corpus}/control_bag_ok/bag", "--out", "{out}/cmp"],
        mentions={"file": "control_bag_ok/bag", "field": "--site"},
        files={"r2019/report.json": report},
    )
    case(
        "cli_forecast_negative_threshold",
        "forecast with a negative --threshold-mm",
        ["forecast", "{case}/r2019", "{case}/r2019", "--site", "default", "--threshold-mm", "-3",
         "--out", "{out}/f"],
        mentions={"field": "--threshold-mm", "value": "-3", "allowed": "0 to 50 mm"},
        files={"r2019/report.json": report},
    )
    case(
        "cli_forecast_undated_campaigns",
        "forecast on reports that record no campaign date",
        ["forecast", "{case}/a", "{case}/b", "--site", "default", "--threshold-mm", "3", "--out", "{out}/f"],
        mentions={"field": "inputs", "allowed": "dated campaigns"},
        files={"a/report.json": report, "b/report.json": report},
    )
    case(
        "cli_campaign_bad_date",
        "campaign --date without a time zone",
        ["campaign", "--site", "default", "--date", "2019-06-01T10:00", "--out", "{out}/bag"],
        mentions={"field": "--date", "value": "2019-06-01T10:00", "allowed": "zone"},
    )


def mini_site() -> str:
    lines = (ROOT / "config" / "site_plain.yaml").read_text(encoding="utf-8").splitlines()
    head, bearers = [], []
    for ln in lines:
        if ln.lstrip().startswith("- {line: down, number:"):
            bearers.append(ln)
        else:
            head.append(ln)
    return "\n".join(head + bearers[:12]) + "\n"


def config_cases() -> None:
    site = mini_site()
    st = ["stiffness", "--site", "{case}/site.yaml", "--json", "{out}/s.json"]
    case(
        "control_site_ok",
        "12-sleeper plain site: stiffness succeeds (control)",
        st,
        expect="ok",
        files={"site.yaml": site},
        outputs=["s.json"],
    )
    case(
        "site_unknown_key",
        "site YAML: misspelt top-level key 'bearer'",
        st,
        files={"site.yaml": site + "bearer: []\n"},
        mentions={"file": "site.yaml", "field": "bearer", "allowed": "allowed"},
    )
    case(
        "site_wrong_type",
        "site YAML: pad stiffness is a string",
        st,
        files={"site.yaml": site.replace("pad_k_kN_per_mm: 120", "pad_k_kN_per_mm: stiff")},
        mentions={"file": "site.yaml", "field": "params.pad_k_kN_per_mm", "value": "stiff"},
    )
    case(
        "site_section_not_a_name",
        "site YAML: a rail's section is a list, not a section name",
        st,
        files={"site.yaml": site.replace("down_cess: {line: down, side: cess, section: 56E1",
                                         "down_cess: {line: down, side: cess, section: []", 1)},
        mentions={"file": "site.yaml", "field": "rails.down_cess.section", "allowed": "56E1"},
    )
    case(
        "site_negative_value",
        "site YAML: negative trackbed stiffness",
        st,
        files={"site.yaml": site.replace("trackbed_k_kN_per_mm: 40", "trackbed_k_kN_per_mm: -40")},
        mentions={"file": "site.yaml", "field": "params.trackbed_k_kN_per_mm", "value": "-40"},
    )
    case(
        "site_wrong_units",
        "site YAML: pad stiffness in N/m (1.2e8) where kN/mm is expected",
        st,
        files={"site.yaml": site.replace("pad_k_kN_per_mm: 120", "pad_k_kN_per_mm: 1.2e+8")},
        mentions={"file": "site.yaml", "field": "params.pad_k_kN_per_mm", "value": "120000000"},
    )
    case(
        "site_broken_yaml",
        "site YAML: a tab-indented, unclosed flow mapping",
        st,
        files={"site.yaml": site.replace("lines: {down_y_m: 0.0}", "lines: {down_y_m: 0.0")},
        mentions={"file": "site.yaml", "what": "not valid YAML"},
    )
    case(
        "site_nan_value",
        "site YAML: a bearer x_m of .nan",
        st,
        files={"site.yaml": site.replace("number: 3, x_m: 1.95", "number: 3, x_m: .nan")},
        mentions={"file": "site.yaml", "field": "x_m", "value": "nan"},
    )
    case(
        "site_duplicate_key",
        "site YAML: trackbed stiffness given twice in params (the last would win)",
        st,
        files={
            "site.yaml": site.replace(
                "trackbed_k_kN_per_mm: 40", "trackbed_k_kN_per_mm: 40\n  trackbed_k_kN_per_mm: 4", 1
            )
        },
        mentions={"file": "site.yaml", "field": "trackbed_k_kN_per_mm", "what": "duplicate key"},
    )
    case(
        "site_missing_file",
        "--site names a YAML file that does not exist",
        st,
        mentions={"file": "{case}/site.yaml", "what": "does not exist"},
    )

    deg = [
        "stiffness",
        "--site",
        "{corpus}/control_site_ok/site.yaml",
        "--degradation",
        "{case}/deg.yaml",
        "--json",
        "{out}/s.json",
    ]
    case(
        "degradation_unknown_key",
        "degradation YAML: unknown top-level key 'cracks'",
        deg,
        files={"deg.yaml": "voids: []\ncracks: [{bearer: 3}]\n"},
        mentions={"file": "deg.yaml", "field": "cracks", "allowed": "allowed"},
    )
    case(
        "degradation_wrong_type",
        "degradation YAML: gap_mm is a string",
        deg,
        files={"deg.yaml": "voids:\n  - {line: down, bearer: 4, side: cess, gap_mm: big}\n"},
        mentions={"file": "deg.yaml", "field": "voids[0].gap_mm", "value": "big"},
    )
    case(
        "degradation_negative_gap",
        "degradation YAML: negative void gap",
        deg,
        files={"deg.yaml": "voids:\n  - {line: down, bearer: 4, side: cess, gap_mm: -2}\n"},
        mentions={"file": "deg.yaml", "field": "voids[0].gap_mm", "value": "-2"},
    )
    case(
        "degradation_gap_in_metres",
        "degradation YAML: gap 2500 mm (2.5 m?) - absurd",
        deg,
        files={"deg.yaml": "voids:\n  - {line: down, bearer: 4, side: cess, gap_mm: 2500}\n"},
        mentions={"file": "deg.yaml", "field": "voids[0].gap_mm", "value": "2500"},
    )
    case(
        "degradation_k_in_N_per_m",
        "degradation YAML: trackbed k given in N/m (6e7) for kN/mm",
        deg,
        files={"deg.yaml": "trackbed:\n  - {line: down, bearer: 4, side: cess, k_kN_per_mm: 6.0e+7}\n"},
        mentions={"file": "deg.yaml", "field": "trackbed[0].k_kN_per_mm", "value": "60000000"},
    )
    case(
        "degradation_bearer_not_in_site",
        "degradation YAML: bearer 400 is not in the site",
        deg,
        files={"deg.yaml": "voids:\n  - {line: down, bearer: 400, side: cess, gap_mm: 2}\n"},
        mentions={"file": "deg.yaml", "field": "bearer", "value": "400"},
    )
    case(
        "degradation_bad_side",
        "degradation YAML: side 'left'",
        deg,
        files={"deg.yaml": "voids:\n  - {line: down, bearer: 4, side: left, gap_mm: 2}\n"},
        mentions={"file": "deg.yaml", "field": "voids[0].side", "value": "left", "allowed": "cess"},
    )
    case(
        "degradation_broken_yaml",
        "degradation YAML: not YAML",
        deg,
        files={"deg.yaml": "voids: [\n  {line: down\n"},
        mentions={"file": "deg.yaml", "what": "not valid YAML"},
    )
    case(
        "degradation_duplicate_key",
        "degradation YAML: gap_mm given twice in one void (1.0 then 40.0; the last would win)",
        deg,
        files={
            "deg.yaml": "voids:\n  - line: down\n    bearer: 4\n    side: cess\n    gap_mm: 1.0\n"
            "    gap_mm: 40.0\n"
        },
        mentions={"file": "deg.yaml", "field": "gap_mm", "what": "line 6: duplicate key", "allowed": "once"},
    )
    case(
        "degradation_alias_bomb",
        "degradation YAML: a 'billion laughs' alias bomb as a void's gap_mm",
        deg,
        files={
            "deg.yaml": "voids:\n  - line: down\n    bearer: 4\n    side: cess\n    gap_mm:\n"
            + alias_bomb("      ")
        },
        mentions={"file": "deg.yaml", "what": "alias", "allowed": "200000 nodes"},
    )
    case(
        "degradation_long_value",
        "degradation YAML: gap_mm a 3000-item list (below the alias limit): the line shows its start",
        deg,
        files={
            "deg.yaml": "voids:\n  - line: down\n    bearer: 4\n    side: cess\n    gap_mm:\n"
            + alias_bomb("      ", levels=4, width=8)
        },
        mentions={"file": "deg.yaml", "field": "voids[0].gap_mm", "value": "[['lol', 'lol',"},
    )
    case(
        "degradation_not_a_mapping",
        "degradation YAML: a list at the top",
        deg,
        files={"deg.yaml": "- 1\n- 2\n"},
        mentions={"file": "deg.yaml"},
    )

    veh_text = (ROOT / "config" / "vehicles.yaml").read_text(encoding="utf-8")
    sim = [
        "simulate",
        "--site",
        "{corpus}/control_site_ok/site.yaml",
        "--consist",
        "manchester",
        "--speed",
        "40",
        "--vehicles",
        "{case}/vehicles.yaml",
        "--out",
        "{out}/sim",
    ]
    case(
        "vehicles_unknown_key",
        "vehicles YAML: unknown key in a vehicle body",
        sim,
        files={"vehicles.yaml": veh_text.replace("body: {mass_kg: 32000,", "body: {mas_kg: 32000,", 1)},
        mentions={"file": "vehicles.yaml", "field": "mas_kg", "allowed": "allowed"},
    )
    case(
        "vehicles_negative_mass",
        "vehicles YAML: negative body mass",
        sim,
        files={"vehicles.yaml": veh_text.replace("body: {mass_kg: 32000,", "body: {mass_kg: -32000,", 1)},
        mentions={"file": "vehicles.yaml", "field": "body.mass_kg", "value": "-32000"},
    )
    case(
        "vehicles_mass_in_tonnes",
        "vehicles YAML: body mass 32 (tonnes given for kg)",
        sim,
        files={"vehicles.yaml": veh_text.replace("body: {mass_kg: 32000,", "body: {mass_kg: 32,", 1)},
        mentions={"file": "vehicles.yaml", "field": "body.mass_kg", "value": "32"},
    )
    case(
        "vehicles_wrong_type",
        "vehicles YAML: primary stiffness is a list",
        sim,
        files={
            "vehicles.yaml": veh_text.replace(
                "primary: {k_MN_per_m: 1.22,", "primary: {k_MN_per_m: [1.22],", 1
            )
        },
        mentions={"file": "vehicles.yaml", "field": "primary.k_MN_per_m"},
    )
    case(
        "vehicles_unknown_consist",
        "--consist names a consist the file does not have",
        [*sim[:4], "eurostar", *sim[5:]],
        files={"vehicles.yaml": veh_text},
        mentions={"file": "vehicles.yaml", "field": "consist", "value": "eurostar", "allowed": "manchester"},
    )
    case(
        "vehicles_duplicate_key",
        "vehicles YAML: a consist defined twice (the last would win)",
        sim,
        files={"vehicles.yaml": veh_text + "consists:\n  manchester: [class91]\n"},
        mentions={"file": "vehicles.yaml", "field": "consists", "what": "duplicate key"},
    )
    case(
        "vehicles_broken_yaml",
        "vehicles YAML: not YAML",
        sim,
        files={"vehicles.yaml": "vehicles: {manchester: [\n"},
        mentions={"file": "vehicles.yaml", "what": "not valid YAML"},
    )

    twin = (ROOT / "config" / "twin.yaml").read_text(encoding="utf-8")
    up = ["up", "--params", "{case}/twin.yaml", "--passages", "1", "--timeout", "20"]
    case(
        "twin_unknown_node",
        "twin.yaml: a block for a node that does not exist",
        up,
        files={"twin.yaml": twin + "/track_simulater:\n  ros__parameters:\n    site: plain\n"},
        mentions={"file": "twin.yaml", "field": "/track_simulater", "allowed": "track_simulator"},
    )
    case(
        "twin_unknown_parameter",
        "twin.yaml: misspelt parameter dt (for dt_s)",
        up,
        files={"twin.yaml": twin.replace("    dt_s: 0.0002", "    dt: 0.0002")},
        mentions={"file": "twin.yaml", "field": "/vehicle_contact.dt", "allowed": "dt_s"},
    )
    case(
        "twin_wrong_type",
        "twin.yaml: max_iterations is a string",
        up,
        files={"twin.yaml": twin.replace("max_iterations: 6", "max_iterations: six")},
        mentions={"file": "twin.yaml", "field": "/vehicle_contact.max_iterations", "value": "six"},
    )
    case(
        "twin_dt_zero",
        "twin.yaml: dt_s = 0",
        up,
        files={"twin.yaml": twin.replace("dt_s: 0.0002", "dt_s: 0.0")},
        mentions={"file": "twin.yaml", "field": "/vehicle_contact.dt_s", "value": "0.0"},
    )
    case(
        "twin_dt_in_ms",
        "twin.yaml: dt_s = 0.2 (milliseconds given for seconds)",
        up,
        files={"twin.yaml": twin.replace("dt_s: 0.0002", "dt_s: 0.2")},
        mentions={"file": "twin.yaml", "field": "/vehicle_contact.dt_s", "value": "0.2"},
    )
    case(
        "twin_negative_tolerance",
        "twin.yaml: negative coupling tolerance",
        up,
        files={"twin.yaml": twin.replace("tolerance: 0.01", "tolerance: -0.01")},
        mentions={"file": "twin.yaml", "field": "/vehicle_contact.tolerance", "value": "-0.01"},
    )
    case(
        "twin_bad_site",
        "twin.yaml: track_simulator site names no site",
        up,
        files={"twin.yaml": twin.replace("site: plain", "site: atlantis", 1)},
        mentions={"file": "twin.yaml", "field": "/track_simulator.site", "value": "atlantis"},
    )
    case(
        "twin_duplicate_key",
        "twin.yaml: track_simulator's site given twice (plain, then default)",
        up,
        files={"twin.yaml": twin.replace("site: plain", "site: plain\n    site: default", 1)},
        mentions={"file": "twin.yaml", "field": "site", "what": "duplicate key", "allowed": "once"},
    )
    case(
        "twin_alias_bomb",
        "twin.yaml: a 'billion laughs' alias bomb as track_simulator's site",
        up,
        files={"twin.yaml": twin.replace("site: plain", "site:\n" + alias_bomb("      ").rstrip("\n"), 1)},
        mentions={"file": "twin.yaml", "what": "alias", "allowed": "200000 nodes"},
    )
    case(
        "twin_broken_yaml",
        "twin.yaml: not YAML",
        up,
        files={"twin.yaml": "/track_simulator: [\n"},
        mentions={"file": "twin.yaml", "what": "not valid YAML"},
    )


def cli_cases() -> None:
    site = "{corpus}/control_site_ok/site.yaml"
    sim = ["simulate", "--site", site, "--consist", "manchester", "--out", "{out}/sim"]
    case(
        "cli_negative_speed",
        "simulate --speed -40",
        [*sim, "--speed=-40"],
        mentions={"field": "--speed", "value": "-40", "allowed": "speed"},
    )
    case(
        "cli_nan_speed",
        "simulate --speed nan",
        [*sim, "--speed", "nan"],
        mentions={"field": "--speed", "value": "nan", "allowed": "speed"},
    )
    case(
        "cli_dt_zero",
        "simulate --dt 0",
        [*sim, "--speed", "40", "--dt", "0"],
        mentions={"field": "--dt", "value": "0", "allowed": "dt"},
    )
    case(
        "cli_missing_degradation",
        "simulate --degradation names a missing file",
        [*sim, "--speed", "40", "--degradation", "{case}/nope.yaml"],
        mentions={"file": "nope.yaml", "what": "does not exist"},
    )
    case(
        "cli_speed_not_a_number",
        "simulate --speed fast (argparse)",
        [*sim, "--speed", "fast"],
        mentions={"field": "--speed", "value": "fast"},
    )
    case(
        "cli_bearers_reversed",
        "calibrate --bearers 50:40",
        [
            "calibrate",
            "{corpus}/control_bag_ok/bag",
            "--site",
            "default",
            "--bearers",
            "50:40",
            "--report",
            "{out}/report",
        ],
        mentions={"field": "--bearers", "value": "50:40", "allowed": "B"},
    )
    case(
        "cli_bearers_garbage",
        "campaign --bearers x:y",
        ["campaign", "--site", "default", "--bearers", "x:y", "--out", "{out}/bag"],
        mentions={"field": "--bearers", "value": "x:y", "allowed": "A:B"},
    )
    case(
        "cli_campaign_zero_passages",
        "campaign --passages 0",
        ["campaign", "--site", "default", "--passages", "0", "--out", "{out}/bag"],
        mentions={"field": "--passages", "value": "0", "allowed": "1 to 200"},
    )
    case(
        "cli_campaign_coaches",
        "campaign --coaches 40",
        ["campaign", "--site", "default", "--coaches", "40", "--out", "{out}/bag"],
        mentions={"field": "--coaches", "value": "40", "allowed": "0 to 12"},
    )
    case(
        "cli_campaign_logger_range",
        "campaign --logger-range 3",
        ["campaign", "--site", "default", "--logger-range", "3", "--out", "{out}/bag"],
        mentions={"field": "--logger-range", "value": "3", "allowed": "2, 4, 8 or 16"},
    )
    case(
        "cli_calibrate_gain_sigma",
        "calibrate --gain-sigma 0.5 (above an uncalibrated logger's 10 %)",
        [
            "calibrate",
            "{corpus}/control_bag_ok/bag",
            "--site",
            site,
            "--gain-sigma",
            "0.5",
            "--report",
            "{out}/cal",
        ],
        mentions={"field": "--gain-sigma", "value": "0.5", "allowed": "0 ... 0.1"},
    )
    case(
        "cli_simulate_mesh",
        "simulate --mesh coarse (not a preset)",
        [*sim, "--speed", "40", "--mesh", "coarse"],
        mentions={"field": "--mesh", "value": "coarse", "allowed": "accurate"},
    )
    case(
        "cli_chunk_zero",
        "process --chunk-s 0",
        [*PROCESS[:1], "{corpus}/control_bag_ok/bag", *PROCESS[2:], "--chunk-s", "0"],
        mentions={"field": "--chunk-s", "value": "0", "allowed": "positive"},
    )
    case(
        "cli_load_negative",
        "stiffness --load-kN -100",
        ["stiffness", "--site", site, "--json", "{out}/s.json", "--load-kN=-100"],
        mentions={"field": "--load-kN", "value": "-100", "allowed": "load"},
    )
    case(
        "cli_output_in_missing_parent_is_file",
        "process --json into a path whose parent is a file",
        ["process", "{corpus}/control_bag_ok/bag", "--json", "{out}/keep.txt/p.json"],
        mentions={"file": "keep.txt", "what": "cannot write"},
    )
    # output paths that cannot be written: refused before the work, keep.txt untouched
    bag = "{corpus}/control_bag_ok/bag"
    case(
        "cli_calibrate_report_is_a_file",
        "calibrate --report names an existing file",
        ["calibrate", bag, "--site", "default", "--report", "{out}/keep.txt"],
        mentions={"file": "keep.txt", "field": "--report", "what": "existing file", "allowed": "a directory"},
    )
    case(
        "cli_analyze_plot_is_a_file",
        "analyze --plot names an existing file",
        ["analyze", bag, "--plot", "{out}/keep.txt"],
        mentions={"file": "keep.txt", "field": "--plot", "what": "existing file", "allowed": "a directory"},
    )
    case(
        "cli_analyze_json_is_a_directory",
        "analyze --json names an existing directory",
        ["analyze", bag, "--json", "{out}"],
        mentions={"file": "{out}", "field": "--json", "what": "existing directory", "allowed": "a file"},
    )
    case(
        "cli_stiffness_json_in_a_file",
        "stiffness --json under a path whose parent is a file",
        ["stiffness", "--site", site, "--json", "{out}/keep.txt/s.json"],
        mentions={"file": "keep.txt", "field": "--json", "what": "cannot write"},
    )
    case(
        "cli_simulate_out_is_a_file",
        "simulate --out names an existing file",
        [*sim[:5], "--speed", "40", "--out", "{out}/keep.txt"],
        mentions={"file": "keep.txt", "field": "--out", "what": "existing file", "allowed": "a directory"},
    )
    case(
        "cli_campaign_out_exists",
        "campaign --out names an existing file (a bag is written to a new directory)",
        ["campaign", "--site", "default", "--out", "{out}/keep.txt"],
        mentions={"file": "keep.txt", "field": "--out", "allowed": "a new directory"},
    )
    case(
        "cli_up_record_is_a_file",
        "up --record names an existing file",
        ["up", "--record", "{out}/keep.txt", "--passages", "1"],
        mentions={"file": "keep.txt", "field": "--record", "allowed": "a new directory"},
    )
    case(
        "cli_record_out_in_a_file",
        "record --recover --out under a path whose parent is a file",
        ["record", "--recover", bag, "--out", "{out}/keep.txt/rec"],
        mentions={"file": "keep.txt", "field": "--out", "what": "cannot write"},
    )
    # --add EFFECT:LINE:BEARER[:SIDE][:VALUE]: refused before the bag is read
    add = ["calibrate", bag, "--site", "default", "--report", "{out}/cal", "--add"]
    case(
        "cli_calibrate_add_not_a_number",
        "calibrate --add void:down:45:6ft:abc (the gap is not a number)",
        [*add, "void:down:45:6ft:abc"],
        mentions={"field": "gap", "value": "abc", "allowed": "0 to 10 mm"},
    )
    case(
        "cli_calibrate_add_void_without_side",
        "calibrate --add void:down:45:2 (a void needs cess or 6ft)",
        [*add, "void:down:45:2"],
        mentions={"field": "side", "value": "void:down:45:2", "allowed": "cess or 6ft"},
    )
    case(
        "cli_calibrate_add_usp_not_a_type",
        "calibrate --add usp:down:45:1.5 (the pad type is a code 0, 1, 2)",
        [*add, "usp:down:45:1.5"],
        mentions={"field": "type_index", "value": "1.5", "allowed": "one of 0, 1, 2"},
    )
    case(
        "cli_calibrate_add_bearer_not_in_site",
        "calibrate --add rail_pad:down:999:cess:0.5 (no such bearer)",
        [*add, "rail_pad:down:999:cess:0.5"],
        mentions={"field": "bearer", "value": "999", "allowed": "-22 to 140"},
    )
    # the old failure: --add rail_pad:... changed nothing (Effect.model_edit was never called);
    # three of the committed example loggers (bags/examples/loggers), imported for the default site
    d = case(
        "cli_calibrate_add_rail_pad",
        "calibrate --add rail_pad:down:46:cess:0.25 (a quarter-stiff pad) changes the model's error",
        ["calibrate", "{case}/bag", "--site", "default", "--bearers", "40:52", "--report", "{out}/cal",
         "--add", "rail_pad:down:46:cess:0.25"],
        expect="ok",
        outputs=["cal/report.json"],
        output_contains={"cal/report.json": ['"effect": "rail_pad"', '"stiffness_factor": 0.25']},
        output_differs={"cal/report.json": ["steps.0.mean_abs_error_pct", "steps.1.mean_abs_error_pct"]},
    )
    _import_loggers(d, ("D042_cess", "D046_cess", "D050_cess"))
    case(
        "cli_calibrate_add_bad_fault",
        "calibrate --add sensor_fault:down:45:cess:dead (not a fault kind)",
        [*add, "sensor_fault:down:45:cess:dead"],
        mentions={"field": "fault", "value": "dead", "allowed": "swap, exclude"},
    )
    case(
        "cli_unknown_site_name",
        "stiffness --site atlantis (neither file nor built-in)",
        ["stiffness", "--site", "atlantis", "--json", "{out}/s.json"],
        mentions={"field": "site", "value": "atlantis", "allowed": "built-in"},
    )
    case(
        "cli_up_crop_reversed",
        "up --crop 60:30 (the crossing's crop, ends swapped)",
        ["up", "--site", "default", "--crop", "60:30", "--passages", "1"],
        mentions={"field": "--crop", "value": "60:30", "allowed": "X0 < X1"},
    )
    case(
        "cli_up_foxglove_port",
        "up --foxglove 70000",
        ["up", "--foxglove", "70000", "--passages", "1"],
        mentions={"field": "--foxglove", "value": "70000", "allowed": "0..65535"},
    )


def _import_loggers(d: Path, sensor_ids: tuple[str, ...]) -> None:
    """``d/bag``: the example loggers ``sensor_ids`` imported for the default site."""
    import tempfile

    from crossover_twin.cli.main import main as cli

    src = ROOT / "bags" / "examples" / "loggers"
    with tempfile.TemporaryDirectory() as tmp:
        for sid in sensor_ids:
            shutil.copy(src / f"{sid}.csv", Path(tmp) / f"{sid}.csv")
        rc = cli(["import", tmp, "--layout", str(src / "sensors.yaml"), "--start", "1700000000",
                  "--site", "default", "--out", str(d / "bag"), "--brief"])
    if rc != 0:
        raise SystemExit(f"import of the example loggers into {d} failed ({rc})")


def main() -> int:
    if OUT.exists():
        for p in OUT.iterdir():
            if p.is_dir():
                shutil.rmtree(p)
    OUT.mkdir(parents=True, exist_ok=True)
    lay, streams = _base()
    bag_cases(lay, streams)
    import_and_site_cases(lay, streams)
    campaigns_over_time_cases()
    config_cases()
    cli_cases()
    n = sum(1 for p in OUT.iterdir() if (p / "case.yaml").is_file())
    size = sum(f.stat().st_size for f in OUT.rglob("*") if f.is_file())
    print(f"{n} cases, {size / 1e6:.2f} MB in {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
