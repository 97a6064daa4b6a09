"""Check a node-graph parameters file (config/twin.yaml) before any node is started.

The file is a ROS 2 params file: ``/<node>: {ros__parameters: {name: value}}`` (``/**`` applies
to every node). Each parameter the nodes declare is listed here with its type and allowed range,
so that a misspelt name, a wrong type, a negative or absurd value (e.g. a time step given in ms)
is one line naming the file, the field, the value and the range — instead of a node dying after
the graph has started.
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


_S = Param("str")
_SITE = Param("str", role="site")
_FILE = Param("str", role="file")
_X = Param("float", -1e4, 1e4, unit="m")


def _pos(hi: float, unit: str = "s") -> Param:
    return Param("float", 0.0, hi, lo_open=True, unit=unit)


SCHEMA: dict[str, dict[str, Param]] = {
    "track_simulator": {
        "site": _SITE,
        "crop_x0_m": _X,
        "crop_x1_m": _X,
        "state_file": _S,
        "initial_degradation": _FILE,
        "record_interval_s": _pos(0.1),
    },
    "vehicle_contact": {
        "vehicles_file": _FILE,
        "dt_s": _pos(1e-3),
        "tolerance": Param("float", 0.0, 1.0, lo_open=True),
        "max_iterations": Param("int", 1, 100),
        "record_interval_s": _pos(0.1),
        "state_file": _S, "answer_timeout_s": Param("float", 0.0, 3600.0, unit="s"),
        # S3-COSIM (additive): the site of the equivalent's rail sections and the S&C excitation
        # ("" = none, so not role="site"; a wrong name is logged by the node at the first passage)
        "site": _S, "crop_x0_m": _X, "crop_x1_m": _X, "sandc_excitation": Param("bool"),
        "equivalent_detail": _S,
    },
    "bearer_sensors": {
        "site": _SITE,
        "crop_x0_m": _X,
        "crop_x1_m": _X,
        "sensors_file": _FILE,
        "default_every_n": Param("int", 1, 1000),
        "seed": Param("int", 0, 2**63 - 1),
        "range_g": Param("float", 0.5, 200.0, unit="g"),
        "rest_s": Param("float", 0.0, 600.0, unit="s"),
        "rate": Param("float", -1e3, 1e3, unit="x real time"),
    },
    "calibrator": {
        "bag": _S,
        "poll_period_s": _pos(60.0),
        "site": _SITE,
        "crop_x0_m": _X,
        "crop_x1_m": _X,
        "calibrate_every": Param("int", 0, 10000),  # 0 = never calibrate
        "max_passages": Param("int", 1, 100000),
        "auto": Param("bool"),
        "initial_degradation": _FILE,
        "default_consist": _S,
        "vehicles_file": _FILE,
        "match_window_s": _pos(3600.0),
        "idle_close_s": Param("float", 0.0, 3600.0, unit="s"),  # 0 = off
        "force_site": Param("bool"),  # process a bag whose sensors.yaml does not fit the site
    },
    "recorder": {
        "output": _S,
        "prefixes": Param("str_list"),
        "discovery_period_s": _pos(60.0),
        "flush_period_s": _pos(3600.0),
        "max_duration_s": Param("float", 0.0, 1e7, unit="s"),
        "poll_period_s": _pos(10.0),
        "queue_depth": Param("int", 1, 1_000_000),
    },
    "player": {
        "bag": _S,
        "rate": _pos(1000.0, "x real time"),
        "loop": Param("bool"),
        "wait_for_subscribers": Param("int", 0, 1000),
        "wait_timeout_s": _pos(3600.0),
        "tick_s": _pos(1.0),
    },
    "foxglove_bridge": {
        "host": _S,
        "port": Param("int", 0, 65535),
        "prefixes": Param("str_list"),
        "discovery_period_s": _pos(60.0),
        "allow_remote": Param("bool"),
        "max_backlog": Param("int", 1, 1_000_000),
    },
}
#: Blocks that are not ROS nodes (read by ``crossover-twin up`` itself).
LAUNCHER_KEYS = ("/launcher",)
#: ROS parameters every node has; allowed in any block.
_ROS_COMMON = {"use_sim_time": Param("bool")}


def _allowed(p: Param) -> str:
    if p.kind == "bool":
        return "true or false"
    if p.kind == "str_list":
        return "a list of strings"
    if p.kind == "str":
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
        bad = not isinstance(v, str)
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
