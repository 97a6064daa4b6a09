"""Read a site YAML (``config/site_*.yaml``) into a validated :class:`SiteLayout`.

Units at this edge: kN/mm, GPa, m, kg (see config/site_default.yaml for every key). Every
problem is one line naming the file, the field, the value and what is allowed. Unknown keys
are errors (a typo must not silently fall back to a default).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

from crossover_twin.core.layout import (
    BEARER_KINDS,
    SIDE_NAMES,
    USP_NAMES,
    Bearer,
    RailSection,
    RailSpec,
    SectionFactor,
    SiteLayout,
    TrackParams,
)
from crossover_twin.errors import ConfigError, config_error
from crossover_twin.io.paths import resolve
from crossover_twin.io.yaml_text import parse_yaml

_PARAMS = {  # yaml key -> (TrackParams field, scale to SI, lo, hi) ; hi/lo in yaml units
    "pad_k_kN_per_mm": ("pad_k", 1e6, 1.0, 5000.0),
    "pad_loss_factor": ("pad_loss", 1.0, 0.0, 5.0),
    "damping_ref_Hz": ("f_damping", 1.0, 1.0, 5000.0),
    "trackbed_k_kN_per_mm": ("trackbed_k", 1e6, 0.1, 5000.0),
    "trackbed_loss_factor": ("trackbed_loss", 1.0, 0.0, 5.0),
    "usp_soft_kN_per_mm": ("usp_soft", 1e6, 0.1, 5000.0),
    "usp_medium_kN_per_mm": ("usp_medium", 1e6, 0.1, 5000.0),
    "elements_per_span": ("elements_per_span", 1, 1, 4),
    "g44_mass_kg": ("g44_mass", 1.0, 10.0, 5000.0),
    "g44_length_m": ("g44_length", 1.0, 0.5, 10.0),
    "bearer_height_m": ("bearer_h", 1.0, 0.05, 1.0),
    "bearer_width_m": ("bearer_w", 1.0, 0.05, 1.0),
    "bearer_E_GPa": ("bearer_E", 1e9, 1.0, 300.0),
    "bearer_max_segment_m": ("bearer_max_segment", 1.0, 0.05, 2.0),
    "rail_half_spacing_m": ("rail_y_half", 1.0, 0.3, 1.5),
}
_PARAM_FLAGS = {"flexible_long_bearers": "flexible_long_bearers", "tensionless_supports": "tensionless"}
_SECTION = {  # yaml key -> (RailSection field, scale, lo, hi)
    "E_GPa": ("E", 1e9, 10.0, 1000.0),
    "poisson": ("nu", 1.0, 0.0, 0.5),
    "shear_coefficient": ("kappa", 1.0, 0.05, 2.0),
    "area_m2": ("A", 1.0, 1e-4, 1.0),
    "inertia_m4": ("I", 1.0, 1e-7, 1e-2),
    "mass_kg_per_m": ("mass", 1.0, 1.0, 2000.0),
}
_TOP = {"site", "description", "lines", "features", "params", "sections", "rails", "bearers"}
_RAIL = {"line", "side", "section", "running", "factors", "note"}
_FACTOR = {"from_x_m", "to_x_m", "area", "inertia", "note"}
_BEARER = {
    "line",
    "number",
    "x_m",
    "y_min_m",
    "length_m",
    "kind",
    "usp",
    "rails",
    "joint_y_m",
    "trackbed_kN_per_mm",
    "mass_kg",
}


class _Ctx:
    def __init__(self, source: str) -> None:
        self.src = source

    def err(self, field: str, value: object, allowed: str) -> ConfigError:
        return config_error(field, value, allowed, self.src)

    def mapping(self, field: str, v: Any, keys: set[str] | None = None) -> dict[str, Any]:
        if not isinstance(v, dict):
            raise self.err(field, v, "a mapping")
        if keys is not None:
            for k in v:
                if k not in keys:
                    raise self.err(
                        f"{field}.{k}" if field else str(k),
                        v[k],
                        "no such key; allowed keys: " + ", ".join(sorted(keys)),
                    )
        return v

    def number(
        self, field: str, v: Any, lo: float = -math.inf, hi: float = math.inf, integer: bool = False
    ) -> float:
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise self.err(field, v, "a number" + ("(integer)" if integer else ""))
        if integer and not float(v).is_integer():
            raise self.err(field, v, "an integer")
        if not math.isfinite(float(v)) or not lo <= float(v) <= hi:
            rng = f"finite, {lo:g} to {hi:g}" if math.isfinite(lo) and math.isfinite(hi) else "finite"
            raise self.err(field, v, rng)
        return float(v)

    def choice(self, field: str, v: Any, allowed: tuple[str, ...]) -> str:
        if not isinstance(v, str) or v not in allowed:
            raise self.err(field, v, "one of " + ", ".join(allowed))
        return v

    def flag(self, field: str, v: Any) -> bool:
        if not isinstance(v, bool):
            raise self.err(field, v, "true or false")
        return v


def load_yaml(path: Path) -> Any:
    """The data of a YAML file, read by the project's strict loader (:mod:`.yaml_text`)."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: cannot read (not UTF-8 text)") from None
    return parse_yaml(text, str(path))


def load_site(spec: str | os.PathLike[str]) -> SiteLayout:
    """Read and validate a site file (path or built-in name such as ``default``)."""
    path = resolve(spec, "site")
    return parse_site(load_yaml(path), str(path))


def parse_site(doc: Any, source: str = "site") -> SiteLayout:
    c = _Ctx(source)
    top = c.mapping("", doc, _TOP)
    for req in ("site", "rails", "bearers"):
        if req not in top:
            raise c.err(req, None, "a required key")
    name = top["site"]
    if not isinstance(name, str) or not name:
        raise c.err("site", name, "a non-empty name")

    # lines
    lines_doc = c.mapping("lines", top.get("lines", {"down_y_m": 0.0}), {"down_y_m", "up_y_m"})
    line_y = [("down", c.number("lines.down_y_m", lines_doc.get("down_y_m", 0.0), -50, 50))]
    if "up_y_m" in lines_doc:
        line_y.append(("up", c.number("lines.up_y_m", lines_doc["up_y_m"], -50, 50)))
    lines_present = {ln for ln, _ in line_y}

    # params
    pd = c.mapping("params", top.get("params", {}), set(_PARAMS) | set(_PARAM_FLAGS) | {"connection"})
    kw: dict[str, Any] = {}
    for k, v in pd.items():
        if k in _PARAMS:
            fld, scale, lo, hi = _PARAMS[k]
            val = c.number(f"params.{k}", v, lo, hi, integer=isinstance(scale, int))
            kw[fld] = int(val) if isinstance(scale, int) else val * scale
        elif k in _PARAM_FLAGS:
            kw[_PARAM_FLAGS[k]] = c.flag(f"params.{k}", v)
        else:
            kw["connection"] = c.choice("params.connection", v, ("rigid", "degraded", "broken", "pinned"))
    params = TrackParams(**kw)

    # sections
    sections: dict[str, RailSection] = {"56E1": RailSection()}
    for sname, sd in c.mapping("sections", top.get("sections", {})).items():
        sd = c.mapping(f"sections.{sname}", sd, set(_SECTION))
        skw: dict[str, Any] = {}
        for k, v in sd.items():
            fld, scale, lo, hi = _SECTION[k]
            skw[fld] = c.number(f"sections.{sname}.{k}", v, lo, hi) * scale
        sections[str(sname)] = RailSection(name=str(sname), **skw)

    # rails
    rails: list[RailSpec] = []
    for rname, rd in c.mapping("rails", top["rails"]).items():
        f = f"rails.{rname}"
        rd = c.mapping(f, rd, _RAIL)
        line = c.choice(f"{f}.line", rd.get("line"), tuple(sorted(lines_present)))
        side = c.choice(f"{f}.side", rd.get("side"), SIDE_NAMES)
        sec = c.choice(f"{f}.section", rd.get("section", "56E1"), tuple(sections))
        factors = []
        fl = rd.get("factors", []) or []
        if not isinstance(fl, list):
            raise c.err(f"{f}.factors", fl, "a list")
        for i, fd in enumerate(fl):
            ff = f"{f}.factors[{i}]"
            fd = c.mapping(ff, fd, _FACTOR)
            x0 = c.number(f"{ff}.from_x_m", fd.get("from_x_m"), -1e4, 1e4)
            x1 = c.number(f"{ff}.to_x_m", fd.get("to_x_m"), x0, 1e4)
            ramps = []
            for key in ("area", "inertia"):
                rv = fd.get(key, [1.0, 1.0])
                if isinstance(rv, int | float) and not isinstance(rv, bool):
                    rv = [rv, rv]
                if not isinstance(rv, list) or len(rv) != 2:
                    raise c.err(f"{ff}.{key}", rv, "a number or [start, end]")
                ramps.append([c.number(f"{ff}.{key}", v, 0.1, 50.0) for v in rv])
            factors.append(SectionFactor(x0, x1, ramps[0][0], ramps[0][1], ramps[1][0], ramps[1][1]))
        running = c.flag(f"{f}.running", rd.get("running", False))
        rails.append(RailSpec(str(rname), line, side, sections[sec], tuple(factors), running))
    rail_names = {r.name for r in rails}
    for ln in lines_present:
        for sd_ in SIDE_NAMES:
            if sum(r.running and r.line == ln and r.side == sd_ for r in rails) > 1:
                raise c.err("rails", f"{ln} {sd_}", "at most one running rail per line side")
    if not any(r.running and r.line == "down" for r in rails):
        raise c.err("rails", "no running Down rail", "running: true on down cess and 6ft rails")

    # bearers
    bl = top["bearers"]
    if not isinstance(bl, list) or not bl:
        raise c.err("bearers", bl, "a non-empty list")
    bearers: list[Bearer] = []
    seen: set[tuple[str, int]] = set()
    for i, bd in enumerate(bl):
        f = f"bearers[{i}]"
        bd = c.mapping(f, bd, _BEARER)
        for req in ("line", "number", "x_m", "length_m", "rails"):
            if req not in bd:
                raise c.err(f"{f}.{req}", None, "a required key")
        line = c.choice(f"{f}.line", bd["line"], tuple(sorted(lines_present)))
        num = int(c.number(f"{f}.number", bd["number"], -10000, 10000, integer=True))
        f = f"bearers[{i}] ({line} {num})"
        if (line, num) in seen:
            raise c.err(f"{f}.number", num, f"unique on the {line} line (duplicate)")
        seen.add((line, num))
        x = c.number(f"{f}.x_m", bd["x_m"], -1e4, 1e4)
        length = c.number(f"{f}.length_m", bd["length_m"], 0.3, 12.0)
        yc = dict(line_y)[line]
        y_min = c.number(f"{f}.y_min_m", bd.get("y_min_m", yc - length / 2), -50, 50)
        y_max = y_min + length
        kind = c.choice(f"{f}.kind", bd.get("kind", "sleeper"), BEARER_KINDS)
        usp = c.choice(f"{f}.usp", bd.get("usp", "none"), USP_NAMES)
        seats = []
        for rn, yv in c.mapping(f"{f}.rails", bd["rails"]).items():
            if rn not in rail_names:
                raise c.err(
                    f"{f}.rails.{rn}", yv, "a rail defined under rails: " + ", ".join(sorted(rail_names))
                )
            y = c.number(f"{f}.rails.{rn}", yv, y_min + 1e-3, y_max - 1e-3)
            seats.append((str(rn), y))
        joint_y = None
        if "joint_y_m" in bd:
            joint_y = c.number(f"{f}.joint_y_m", bd["joint_y_m"], y_min - 1e-6, y_max + 1e-6)
        k_cess = k_6ft = None
        if "trackbed_kN_per_mm" in bd:
            td = c.mapping(f"{f}.trackbed_kN_per_mm", bd["trackbed_kN_per_mm"], set(SIDE_NAMES))
            if "cess" in td:
                k_cess = c.number(f"{f}.trackbed_kN_per_mm.cess", td["cess"], 0.1, 5000.0) * 1e6
            if "6ft" in td:
                k_6ft = c.number(f"{f}.trackbed_kN_per_mm.6ft", td["6ft"], 0.1, 5000.0) * 1e6
        mass = None
        if "mass_kg" in bd:
            mass = c.number(f"{f}.mass_kg", bd["mass_kg"], 10.0, 10000.0)
        bearers.append(
            Bearer(line, num, x, y_min, y_max, kind, usp, tuple(seats), joint_y, k_cess, k_6ft, mass)
        )

    # joints come in pairs at the same x and y
    down_j = {b.number: b for b in bearers if b.line == "down" and b.joint_y is not None}
    up_j = {b.number: b for b in bearers if b.line == "up" and b.joint_y is not None}
    for num in sorted(set(down_j) ^ set(up_j)):
        raise c.err(
            f"bearers (joint {num}).joint_y_m", num, "a jointed bearer on BOTH lines with the same number"
        )
    for num, bdn in down_j.items():
        bup = up_j[num]
        if abs(bdn.x - bup.x) > 1e-3 or abs(float(bdn.joint_y) - float(bup.joint_y)) > 1e-3:  # type: ignore[arg-type]
            raise c.err(
                f"bearers (joint {num}).joint_y_m", bup.joint_y, "the same x and joint_y on both lines"
            )

    feats = []
    for k, v in c.mapping("features", top.get("features", {})).items():
        feats.append((str(k).removesuffix("_x_m"), c.number(f"features.{k}", v, -1e4, 1e4)))
    for ln in lines_present:
        if sum(b.line == ln for b in bearers) == 0:
            raise c.err("bearers", ln, f"at least one bearer on the {ln} line")
    return SiteLayout(str(name), tuple(rails), tuple(bearers), params, tuple(line_y), source, tuple(feats))
