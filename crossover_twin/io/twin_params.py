"""The parameters of every node of the twin's graph: one declarative spec per node, the single
source of the node's declarations (``nodes/params.declare_spec``) and of the check
``crossover-twin up`` makes of a parameters file (config/twin.yaml) before any node starts.

The file is a ROS 2 params file: ``/<node>: {ros__parameters: {name: value}}`` (``/**`` applies
to every node). Each parameter is listed here with its type, default and allowed range, so that
a misspelt name, a wrong type, a negative or absurd value (e.g. a time step given in ms) is one
line naming the file, the field, the value and the range — the same line whether the launcher
finds it in the file or the node finds it in its parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from crossover_twin.errors import ConfigError, config_error


@dataclass(frozen=True)
class Param:
    """What one node parameter may be."""

    kind: str
    """"str", "float", "int", "bool" or "str_list"."""
    default: Any
    """The value a node takes when the parameters do not set it (of ``kind``)."""
    lo: float = -math.inf
    """Smallest allowed value (numbers) [the parameter's unit]."""
    hi: float = math.inf
    """Largest allowed value (numbers) [the parameter's unit]."""
    lo_open: bool = False
    """True: the value must be > lo (not ≥)."""
    role: str = ""
    """"site" (site name or file), "file" (existing file when not ""), or ""."""
    unit: str = ""
    """Unit shown in messages, e.g. "s"."""
    choices: tuple[str, ...] = ()
    """Allowed values of a string parameter (empty: any string)."""


_SITE_PREFIXES = ["/site/", "/twin/"]  # nodes/topics.py SITE_PREFIX, TWIN_PREFIX


def _str(default: str = "", role: str = "", choices: tuple[str, ...] = ()) -> Param:
    return Param("str", default, role=role, choices=choices)


def _x(default: float = 0.0) -> Param:
    return Param("float", default, -1e4, 1e4, unit="m")


def _pos(default: float, hi: float, unit: str = "s") -> Param:
    return Param("float", default, 0.0, hi, lo_open=True, unit=unit)


def _num(default: float, lo: float, hi: float, unit: str = "s") -> Param:
    return Param("float", default, lo, hi, unit=unit)


def _int(default: int, lo: int, hi: int) -> Param:
    return Param("int", default, lo, hi)


def _site_block(default: str) -> dict[str, Param]:
    return {"site": _str(default, role="site"), "crop_x0_m": _x(), "crop_x1_m": _x()}


SCHEMA: dict[str, dict[str, Param]] = {
    "track_simulator": {
        **_site_block("default"),
        "state_file": _str(),
        "initial_degradation": _str(role="file"),
        # the MEMS emulator needs the bearer motion at >= 800 Hz
        "record_interval_s": _pos(1e-3, 1.25e-3),
    },
    "vehicle_contact": {
        "vehicles_file": _str(role="file"),
        "dt_s": _pos(1e-4, 1e-3),
        "tolerance": Param("float", 1e-2, 0.0, 1.0, lo_open=True),
        "max_iterations": _int(6, 1, 100),
        "record_interval_s": _pos(1e-3, 1.25e-3),
        "state_file": _str(),
        "answer_timeout_s": _num(60.0, 0.0, 3600.0),
        # the site of the equivalent's rail sections and the S&C excitation ("" = none)
        "site": _str(""), "crop_x0_m": _x(), "crop_x1_m": _x(),
        "sandc_excitation": Param("bool", True),
        "equivalent_detail": _str("line", choices=("rails", "joints", "line")),
    },
    "bearer_sensors": {
        **_site_block("default"),
        "sensors_file": _str(role="file"),
        "default_every_n": _int(5, 1, 1000),
        "seed": _int(1, 0, 2**63 - 1),
        "range_g": _num(4.0, 0.5, 200.0, "g"),
        "rest_s": _num(1.0, 0.0, 60.0),
        "rate": _num(1.0, -1e3, 1e3, "x real time"),
    },
    "calibrator": {
        "bag": _str(),
        "poll_period_s": _pos(0.5, 60.0),
        **_site_block("default"),
        "calibrate_every": _int(1, 0, 1000),  # 0 = never calibrate
        "max_passages": _int(10, 1, 1000),
        "auto": Param("bool", True),
        "dynamic": _str("auto", choices=("auto", "on", "off")),  # crossover_twin.api.DYNAMIC_MODES
        "initial_degradation": _str(role="file"),
        "default_consist": _str(),
        "vehicles_file": _str(role="file"),
        "match_window_s": _pos(30.0, 3600.0),
        "idle_close_s": _num(5.0, 0.0, 3600.0),  # 0 = off
        "force_site": Param("bool", False),  # process a bag whose sensors.yaml does not fit the site
    },
    "recorder": {
        "output": _str(),
        "prefixes": Param("str_list", list(_SITE_PREFIXES)),
        "discovery_period_s": _pos(0.5, 60.0),
        "flush_period_s": _pos(1.0, 3600.0),
        "max_duration_s": _num(0.0, 0.0, 1e7),
        "poll_period_s": _pos(0.005, 0.1),
        "queue_depth": _int(4000, 10, 100_000),
    },
    "player": {
        "bag": _str(),
        "rate": _pos(1.0, 1000.0, "x real time"),
        "loop": Param("bool", False),
        "wait_for_subscribers": _int(0, 0, 1000),
        "wait_timeout_s": _num(10.0, 0.0, 3600.0),
        "tick_s": _pos(0.002, 1.0),
    },
    "foxglove_bridge": {
        "host": _str("127.0.0.1"),
        "port": _int(8765, 0, 65535),
        "prefixes": Param("str_list", list(_SITE_PREFIXES)),
        "discovery_period_s": _pos(0.5, 60.0),
        "allow_remote": Param("bool", False),
        "max_backlog": _int(1024, 1, 1_000_000),
    },
}
#: Blocks that are not ROS nodes (read by ``crossover-twin up`` itself).
LAUNCHER_KEYS = ("/launcher",)
#: ROS parameters every node has; allowed in any block.
_ROS_COMMON = {"use_sim_time": Param("bool", False)}


def _allowed(p: Param) -> str:
    if p.kind == "bool":
        return "true or false"
    if p.kind == "str_list":
        return "a list of strings"
    if p.kind == "str":
        if p.choices:
            return "one of " + ", ".join(p.choices)
        return {"site": "a built-in site name or a site YAML file", "file": '"" or an existing file'}.get(
            p.role, "a string"
        )
    lo = f"> {p.lo:g}" if p.lo_open else f"≥ {p.lo:g}"
    what = "an integer" if p.kind == "int" else "a number"
    unit = f" {p.unit}" if p.unit else ""
    return f"{what} {lo} and ≤ {p.hi:g}{unit}"


def check_value(node: str, name: str, v: Any, p: Param, source: str) -> None:
    """Raise a one-line ConfigError when ``v`` is not allowed for parameter ``name``."""
    field = f"{node}.{name}"
    bad = False
    if p.kind == "bool":
        bad = not isinstance(v, bool)
    elif p.kind == "str_list":
        bad = not (isinstance(v, list) and all(isinstance(x, str) for x in v))
    elif p.kind == "str":
        bad = not isinstance(v, str) or bool(p.choices and v not in p.choices)
        if not bad and v and p.role == "file" and not Path(v).is_file():
            raise config_error(field, v, '"" or an existing file (this one does not exist)', source)
        if not bad and p.role == "site":
            from crossover_twin.io.paths import resolve

            try:
                resolve(v, "site")
            except ConfigError:
                bad = True
    elif p.kind == "int":
        bad = isinstance(v, bool) or not isinstance(v, int) or not p.lo <= v <= p.hi
    else:
        bad = (
            isinstance(v, bool)
            or not isinstance(v, int | float)
            or not math.isfinite(float(v))
            or not (v > p.lo if p.lo_open else v >= p.lo)
            or v > p.hi
        )
    if bad:
        raise config_error(field, v, _allowed(p), source)


def check_twin_params(doc: Any, source: str) -> None:
    """Check a parsed params file: known nodes, known parameters, types and ranges."""
    if not isinstance(doc, dict):
        raise config_error("<document>", type(doc).__name__, "a mapping of /<node>: ros__parameters:", source)
    nodes = ", ".join("/" + n for n in SCHEMA)
    for key, block in doc.items():
        node = str(key).lstrip("/")
        if key in LAUNCHER_KEYS:
            continue  # the launcher's own block (restart policies), checked by cli/up.py
        if key != "/**" and node not in SCHEMA:
            raise config_error(str(key), "(a node block)", f"one of {nodes}, /**, /launcher", source)
        if not isinstance(block, dict) or set(block) != {"ros__parameters"}:
            raise config_error(f"{key}", block, "{ros__parameters: {name: value}}", source)
        params = block["ros__parameters"]
        if params is None:
            continue
        if not isinstance(params, dict):
            raise config_error(f"{key}.ros__parameters", params, "a mapping name: value", source)
        known: dict[str, Param] = dict(_ROS_COMMON)
        if key == "/**":
            for sch in SCHEMA.values():
                known.update(sch)
        else:
            known.update(SCHEMA[node])
        for name, v in params.items():
            if name not in known:
                raise config_error(
                    f"{key}.{name}",
                    v,
                    "parameters " + ", ".join(sorted(set(known) - set(_ROS_COMMON))),
                    source,
                )
            check_value(str(key), str(name), v, known[name], source)
