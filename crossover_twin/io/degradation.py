"""Degradation YAML <-> :class:`DegradationState`. kN/mm and mm at this edge.

```yaml
voids:       [{line: down, bearer: 45, side: 6ft, gap_mm: 3.0}]
connections: [{bearer: 47, state: broken}]      # rigid|degraded|broken|pinned, or explicit:
             # {bearer: 47, vertical_MN_per_mm: 50, roll_MNm_per_rad: 30}
trackbed:    [{line: down, bearer: 3, side: cess, k_kN_per_mm: 5}]
usp:         [{line: down, bearer: 40, type: none}]     # none|soft|medium
welds:       [{line: down, rail: 6ft, x_m: 17.5, depth_mm: 0.5, length_m: 1.0}]
```
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import yaml

from crossover_twin.core.degradation import (
    ConnectionState,
    DegradationState,
    TrackbedStiffness,
    UspState,
    Void,
    WeldDip,
)
from crossover_twin.core.layout import SiteLayout
from crossover_twin.errors import ConfigError, config_error
from crossover_twin.io.atomic import atomic_write_text
from crossover_twin.io.yaml_text import parse_yaml

_KEYS = {
    "voids": {"line", "bearer", "side", "gap_mm"},
    "connections": {"bearer", "state", "vertical_MN_per_mm", "roll_MNm_per_rad"},
    "trackbed": {"line", "bearer", "side", "k_kN_per_mm"},
    "usp": {"line", "bearer", "type"},
    "welds": {"line", "rail", "x_m", "depth_mm", "length_m"},
}


def _num(src: str, field: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise config_error(field, v, "a number", src)
    if not math.isfinite(float(v)):
        raise config_error(field, v, "a finite number", src)
    if float(v) < 0:
        raise config_error(field, v, "≥ 0", src)
    return float(v)


def _int(src: str, field: str, v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int | float) or not float(v).is_integer():
        raise config_error(field, v, "an integer bearer number", src)
    return int(v)


def _str(src: str, field: str, v: Any, allowed: tuple[str, ...]) -> str:
    if not isinstance(v, str) or v not in allowed:
        raise config_error(field, v, "one of " + ", ".join(allowed), src)
    return v


def parse_degradation(
    doc: Any, source: str = "degradation", layout: SiteLayout | None = None
) -> DegradationState:
    """Build a DegradationState from parsed YAML; validate against ``layout`` if given."""
    src = source
    if doc is None:
        doc = {}
    if not isinstance(doc, dict):
        raise config_error("(top level)", type(doc).__name__, "a mapping with keys " + ", ".join(_KEYS), src)
    for k in doc:
        if k not in _KEYS:
            raise config_error(str(k), doc[k], "no such key; allowed: " + ", ".join(_KEYS), src)
    lists: dict[str, list[dict[str, Any]]] = {}
    for k in _KEYS:
        v = doc.get(k) or []
        if not isinstance(v, list):
            raise config_error(k, v, "a list of mappings", src)
        for i, e in enumerate(v):
            if not isinstance(e, dict):
                raise config_error(f"{k}[{i}]", e, "a mapping", src)
            for kk in e:
                if kk not in _KEYS[k]:
                    raise config_error(
                        f"{k}[{i}].{kk}", e[kk], "no such key; allowed: " + ", ".join(sorted(_KEYS[k])), src
                    )
        lists[k] = v

    def req(kind: str, i: int, e: dict[str, Any], key: str) -> Any:
        if key not in e:
            raise config_error(f"{kind}[{i}].{key}", None, "a required key", src)
        return e[key]

    lines, sides = ("down", "up"), ("cess", "6ft")
    voids = tuple(
        Void(
            _str(src, f"voids[{i}].line", req("voids", i, e, "line"), lines),
            _int(src, f"voids[{i}].bearer", req("voids", i, e, "bearer")),
            _str(src, f"voids[{i}].side", req("voids", i, e, "side"), sides),
            _num(src, f"voids[{i}].gap_mm", req("voids", i, e, "gap_mm")) * 1e-3,
        )
        for i, e in enumerate(lists["voids"])
    )
    conns = []
    for i, e in enumerate(lists["connections"]):
        b = _int(src, f"connections[{i}].bearer", req("connections", i, e, "bearer"))
        st = e.get("state")
        if st is not None:
            st = _str(src, f"connections[{i}].state", st, ("rigid", "degraded", "broken", "pinned"))
        kv = e.get("vertical_MN_per_mm")
        kr = e.get("roll_MNm_per_rad")
        kv_si = _num(src, f"connections[{i}].vertical_MN_per_mm", kv) * 1e9 if kv is not None else None
        kr_si = _num(src, f"connections[{i}].roll_MNm_per_rad", kr) * 1e6 if kr is not None else None
        if st is None and (kv_si is None or kr_si is None):
            raise config_error(
                f"connections[{i}]", e, "a state, or both vertical_MN_per_mm and roll_MNm_per_rad", src
            )
        conns.append(ConnectionState(b, st, kv_si, kr_si))
    trackbed = []
    for i, e in enumerate(lists["trackbed"]):
        k = _num(src, f"trackbed[{i}].k_kN_per_mm", req("trackbed", i, e, "k_kN_per_mm"))
        if k <= 0:
            raise config_error(f"trackbed[{i}].k_kN_per_mm", k, "> 0", src)
        trackbed.append(
            TrackbedStiffness(
                _str(src, f"trackbed[{i}].line", req("trackbed", i, e, "line"), lines),
                _int(src, f"trackbed[{i}].bearer", req("trackbed", i, e, "bearer")),
                _str(src, f"trackbed[{i}].side", req("trackbed", i, e, "side"), sides),
                k * 1e6,
            )
        )
    usp = tuple(
        UspState(
            _str(src, f"usp[{i}].line", req("usp", i, e, "line"), lines),
            _int(src, f"usp[{i}].bearer", req("usp", i, e, "bearer")),
            _str(src, f"usp[{i}].type", req("usp", i, e, "type"), ("none", "soft", "medium")),
        )
        for i, e in enumerate(lists["usp"])
    )
    welds = []
    for i, e in enumerate(lists["welds"]):
        xv = req("welds", i, e, "x_m")
        if isinstance(xv, bool) or not isinstance(xv, int | float) or not math.isfinite(float(xv)):
            raise config_error(f"welds[{i}].x_m", xv, "a finite number (m)", src)
        welds.append(
            WeldDip(
                _str(src, f"welds[{i}].line", req("welds", i, e, "line"), lines),
                _str(src, f"welds[{i}].rail", req("welds", i, e, "rail"), sides),
                float(xv),
                _num(src, f"welds[{i}].depth_mm", req("welds", i, e, "depth_mm")) * 1e-3,
                _num(src, f"welds[{i}].length_m", req("welds", i, e, "length_m")),
            )
        )
    state = DegradationState(voids, tuple(conns), tuple(trackbed), usp, tuple(welds), source=src)
    if layout is not None:
        state.validate(layout)
    return state


def load_degradation(path: str | os.PathLike[str], layout: SiteLayout | None = None) -> DegradationState:
    """Read a degradation YAML file (validated against ``layout`` when given)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read degradation file ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{p}: cannot read degradation file (not UTF-8 text)") from None
    return parse_degradation(parse_yaml(text, str(p)), str(p), layout)


def degradation_to_dict(state: DegradationState) -> dict[str, list[dict[str, Any]]]:
    """The YAML content (edge units) of a state; inverse of :func:`parse_degradation`."""
    out: dict[str, list[dict[str, Any]]] = {k: [] for k in _KEYS}
    for v in state.voids:
        out["voids"].append(
            {"line": v.line, "bearer": v.bearer, "side": v.side, "gap_mm": round(v.gap * 1e3, 6)}
        )
    for c in state.connections:
        e: dict[str, Any] = {"bearer": c.bearer}
        if c.state is not None:
            e["state"] = c.state
        if c.kv is not None:
            e["vertical_MN_per_mm"] = c.kv / 1e9
        if c.kr is not None:
            e["roll_MNm_per_rad"] = c.kr / 1e6
        out["connections"].append(e)
    for t in state.trackbed:
        out["trackbed"].append({"line": t.line, "bearer": t.bearer, "side": t.side, "k_kN_per_mm": t.k / 1e6})
    for u in state.usp:
        out["usp"].append({"line": u.line, "bearer": u.bearer, "type": u.type})
    for w in state.welds:
        out["welds"].append(
            {"line": w.line, "rail": w.rail, "x_m": w.x, "depth_mm": w.depth * 1e3, "length_m": w.length}
        )
    return out


def dump_degradation(state: DegradationState) -> str:
    return yaml.safe_dump(degradation_to_dict(state), sort_keys=False, default_flow_style=None)


def save_degradation(path: str | os.PathLike[str], state: DegradationState) -> Path:
    """Write a degradation YAML atomically."""
    return atomic_write_text(path, dump_degradation(state))
