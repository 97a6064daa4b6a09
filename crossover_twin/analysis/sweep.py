"""Parameter sweeps on Dask: many passage simulations, one table.

A sweep spec (YAML, docs/sweeps.md) has a ``base`` scenario and ``variants`` (a list, each
optionally with its own ``grid``) and/or a top-level ``grid`` (every combination). Each variant
edits the scenario: train speed or consist, USP type, Down–Up connection design, uniform
trackbed stiffness, or any degradation entries. Every variant is one call of
:func:`run_variant` — the same path as ``crossover-twin simulate`` (load site → build track →
degradation → S&C excitation → :func:`~crossover_twin.core.solver.passage.simulate_passage`) —
run on a Dask cluster: a LocalCluster of worker processes on 127.0.0.1 by default, or any
scheduler address. The metrics of each passage come back as one row of a
:class:`~crossover_twin.analysis.bagtables.Table`.

Units in the spec are those of the degradation file (kN/mm per sleeper end, mm) plus MN/m and
MN·m/rad for connection springs (as thesis §6.4 states the sandwich joint); in the table they
are mm, kN, kN·m, as the column names say.
"""

from __future__ import annotations

import copy
import itertools
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from crossover_twin.errors import ConfigError, config_error, shown

KINDS = ("passage", "calibration")
BASE_KEYS = {
    "site",
    "consist",
    "speed_m_per_s",
    "dt_s",
    "bearers",
    "elements_per_span",
    "degradation",
    "trackbed_kN_per_mm",
    "sandc",
    "probes",
    "alpha",
    "n_passages",
    "seed",
    "max_effects",
}
VARIANT_KEYS = {
    "name",
    "speed_m_per_s",
    "consist",
    "dt_s",
    "trackbed_kN_per_mm",
    "usp",
    "connection",
    "degradation",
    "grid",
    "seed",
    "n_passages",
    "max_effects",
}
#: Edits that only mean something for one kind of sweep.
PASSAGE_ONLY = {"speed_m_per_s", "consist", "dt_s", "elements_per_span", "sandc", "probes", "alpha"}
CALIBRATION_ONLY = {"seed", "n_passages", "max_effects"}
#: Columns of a calibration row (after variant and params).
CALIBRATION_COLUMNS = (
    "baseline_error_pct",
    "final_error_pct",
    "error_ratio",
    "n_steps",
    "effects_found",
    "truth",
    "n_sensors",
    "n_passages_used",
    "wall_campaign_s",
    "wall_calibrate_s",
)
SPEC_KEYS = {"sweep", "description", "kind", "base", "variants", "grid"}

#: Columns every passage row has (after the variant's name and parameters).
METRIC_COLUMNS = (
    "nose_6ft_movement_mm",
    "nose_6ft_displacement_mm",
    "max_6ft_movement_mm",
    "max_6ft_movement_bearer",
    "plain_ballast_kN",
    "closure_ballast_cess_kN",
    "switch_ballast_6ft_kN",
    "nose_ballast_6ft_kN",
    "max_connection_force_kN",
    "max_connection_force_bearer",
    "max_connection_torque_kNm",
    "max_connection_torque_bearer",
    "nose_connection_force_kN",
    "nose_connection_torque_kNm",
    "nose_contact_6ft_kN",
    "nose_contact_ratio",
    "peak_contact_kN",
    "static_wheel_load_kN",
    "n_dof",
    "n_steps",
    "wall_s",
)
NOSE_BEARER = 47  # bearer under the crossing nose (DESIGN §3)


@dataclass(frozen=True)
class Variant:
    """One scenario of a sweep: ``name`` and the edits (a plain, picklable mapping)."""

    name: str
    edits: dict[str, Any]


@dataclass(frozen=True)
class SweepSpec:
    """A parsed, validated sweep spec."""

    name: str
    kind: str
    base: dict[str, Any]
    variants: tuple[Variant, ...]
    source: str
    description: str = ""


# --- the spec -------------------------------------------------------------------------------


def _set_dotted(d: dict[str, Any], key: str, value: Any) -> None:
    parts = key.split(".")
    for p in parts[:-1]:
        d = d.setdefault(p, {})
        if not isinstance(d, dict):
            raise ConfigError(f"grid key {shown(key)}: {p} is not a mapping")
    d[parts[-1]] = value


def _expand_grid(
    prefix: str, edits: dict[str, Any], grid: Mapping[str, Sequence[Any]], src: str
) -> list[Variant]:
    if not isinstance(grid, Mapping) or not grid:
        raise config_error(f"{prefix}.grid", grid, "a mapping key -> list of values", src)
    keys = list(grid)
    for k in keys:
        if not isinstance(grid[k], list) or not grid[k]:
            raise config_error(f"{prefix}.grid.{k}", grid[k], "a non-empty list of values", src)
        if k.split(".")[0] not in VARIANT_KEYS - {"name", "grid"}:
            raise config_error(
                f"{prefix}.grid",
                k,
                "keys of a variant: "
                + ", ".join(sorted(VARIANT_KEYS - {"name", "grid"}))
                + " (dotted for nested, e.g. connection.roll_MNm_per_rad)",
                src,
            )
    out = []
    for combo in itertools.product(*(grid[k] for k in keys)):
        e = copy.deepcopy(edits)
        for k, v in zip(keys, combo, strict=True):
            _set_dotted(e, k, v)
        label = ",".join(f"{k.split('.')[-1]}={v}" for k, v in zip(keys, combo, strict=True))
        out.append(Variant(label, e))
    return out


def parse_spec(doc: Any, source: str = "sweep spec", base_dir: Path | None = None) -> SweepSpec:
    """Check a spec mapping and expand its variants (names must be unique)."""
    src = source
    if not isinstance(doc, Mapping):
        raise config_error("(top level)", type(doc).__name__, "a mapping with base and variants/grid", src)
    unknown = set(doc) - SPEC_KEYS
    if unknown:
        raise config_error(sorted(unknown)[0], "(unknown key)", ", ".join(sorted(SPEC_KEYS)), src)
    kind = doc.get("kind", "passage")
    if kind not in KINDS:
        raise config_error("kind", kind, " or ".join(KINDS), src)
    base = dict(doc.get("base") or {})
    bad = set(base) - BASE_KEYS
    if bad:
        raise config_error(f"base.{sorted(bad)[0]}", "(unknown key)", ", ".join(sorted(BASE_KEYS)), src)
    base.setdefault("site", "default")
    if kind == "passage":
        bad = set(base) & CALIBRATION_ONLY
        if bad:
            raise config_error(
                f"base.{sorted(bad)[0]}", base[sorted(bad)[0]], "only in kind: calibration", src
            )
        base.setdefault("consist", "mark4")
        base.setdefault("speed_m_per_s", 50.0)
        base.setdefault("dt_s", 1e-4)
        base.setdefault("bearers", "all")
        base.setdefault("elements_per_span", 2)
        base.setdefault("sandc", True)
    else:
        bad = set(base) & PASSAGE_ONLY
        if bad:
            raise config_error(f"base.{sorted(bad)[0]}", base[sorted(bad)[0]], "only in kind: passage", src)
        base.setdefault("bearers", "40:54")
        base.setdefault("n_passages", 4)
        base.setdefault("seed", 3)
        base.setdefault("max_effects", 1)
        if not (isinstance(base["bearers"], str) and ":" in base["bearers"]):
            raise config_error(
                "base.bearers", base["bearers"], "A:B (a calibration runs on a cropped site)", src
            )
    # relative file paths are relative to the spec file
    for key in ("site", "degradation"):
        v = base.get(key)
        if (
            isinstance(v, str)
            and base_dir is not None
            and (v.endswith((".yaml", ".yml")))
            and not Path(v).is_absolute()
        ):
            base[key] = str((base_dir / v).resolve())
    _check_edits("base", base, src)
    variants: list[Variant] = []
    raw = doc.get("variants")
    if raw is not None and (not isinstance(raw, list) or not raw):
        raise config_error("variants", raw, "a non-empty list of variants", src)
    for i, v in enumerate(raw or []):
        if not isinstance(v, Mapping):
            raise config_error(f"variants[{i}]", v, "a mapping (name + edits)", src)
        bad = set(v) - VARIANT_KEYS
        if bad:
            raise config_error(
                f"variants[{i}].{sorted(bad)[0]}", "(unknown key)", ", ".join(sorted(VARIANT_KEYS)), src
            )
        name = str(v.get("name") or f"variant{i}")
        edits = {k: copy.deepcopy(x) for k, x in v.items() if k not in ("name", "grid")}
        if "grid" in v:
            for g in _expand_grid(f"variants[{i}]", edits, v["grid"], src):
                variants.append(Variant(f"{name}[{g.name}]", g.edits))
        else:
            variants.append(Variant(name, edits))
    if "grid" in doc:
        seeds = variants or [Variant("", {})]
        variants = []
        for s in seeds:
            for g in _expand_grid("grid", s.edits, doc["grid"], src):
                variants.append(Variant(f"{s.name}[{g.name}]" if s.name else g.name, g.edits))
    if not variants:
        raise config_error("variants", None, "at least one variant (a variants list or a grid)", src)
    names = [v.name for v in variants]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise config_error("variants[].name", dup[0], "unique names", src)
    wrong = CALIBRATION_ONLY if kind == "passage" else PASSAGE_ONLY
    for i, v in enumerate(variants):
        _check_edits(f"variants[{i}] ({v.name})", v.edits, src)
        bad = set(v.edits) & wrong
        if bad:
            k = sorted(bad)[0]
            raise config_error(f"variants[{i}] ({v.name}).{k}", v.edits[k], f"not in kind: {kind}", src)
    return SweepSpec(
        str(doc.get("sweep") or "sweep"), kind, base, tuple(variants), src, str(doc.get("description") or "")
    )


def _num(where: str, v: Any, lo: float, hi: float, src: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and lo <= v <= hi):
        raise config_error(where, v, f"a number in [{lo:g}, {hi:g}]", src)
    return float(v)


def _check_edits(where: str, e: Mapping[str, Any], src: str) -> None:
    """Range checks that can be done without the site (the site checks the rest)."""
    if "speed_m_per_s" in e:
        _num(f"{where}.speed_m_per_s", e["speed_m_per_s"], 0.1, 100.0, src)
    if "dt_s" in e:
        _num(f"{where}.dt_s", e["dt_s"], 1e-6, 1e-3, src)
    if "trackbed_kN_per_mm" in e and e["trackbed_kN_per_mm"] is not None:
        _num(f"{where}.trackbed_kN_per_mm", e["trackbed_kN_per_mm"], 1.0, 1e4, src)
    for key, lo, hi in (("n_passages", 1, 50), ("seed", 0, 2**31), ("max_effects", 0, 10)):
        if key in e and (isinstance(e[key], bool) or not isinstance(e[key], int) or not lo <= e[key] <= hi):
            raise config_error(f"{where}.{key}", e[key], f"an integer {lo} to {hi}", src)
    if "elements_per_span" in e and e["elements_per_span"] not in (1, 2, 3, 4):
        raise config_error(f"{where}.elements_per_span", e["elements_per_span"], "1 to 4", src)
    if "usp" in e:
        items = e["usp"] if isinstance(e["usp"], list) else [e["usp"]]
        for j, u in enumerate(items):
            if not isinstance(u, Mapping) or u.get("type") not in ("none", "soft", "medium"):
                raise config_error(
                    f"{where}.usp[{j}].type",
                    (u or {}).get("type") if isinstance(u, Mapping) else u,
                    "one of none, soft, medium",
                    src,
                )
    if "connection" in e:
        c = e["connection"]
        if not isinstance(c, Mapping):
            raise config_error(
                f"{where}.connection", c, "a mapping: state, or vertical_MN_per_m + roll_MNm_per_rad", src
            )
        if "state" in c:
            if c["state"] not in ("rigid", "degraded", "broken", "pinned"):
                raise config_error(
                    f"{where}.connection.state", c["state"], "rigid, degraded, broken, pinned", src
                )
        else:
            for k in ("vertical_MN_per_m", "roll_MNm_per_rad"):
                if k not in c:
                    raise config_error(f"{where}.connection.{k}", None, "a number ≥ 0 (or give a state)", src)
                _num(f"{where}.connection.{k}", c[k], 0.0, 1e9, src)


def load_spec(path: str | os.PathLike[str]) -> SweepSpec:
    """Read and check a sweep spec file (one-line ConfigError on anything wrong)."""
    from crossover_twin.io.yaml_text import parse_yaml

    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{p}: sweep spec does not exist")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p}: cannot read sweep spec ({type(exc).__name__})") from None
    return parse_spec(parse_yaml(text, str(p)), str(p), p.parent)


# --- one variant (runs on a Dask worker) ---------------------------------------------------


def _bearer_list(spec: Any, fitted: list[int], all_numbers: list[int], where: str) -> list[int]:
    if spec is None or spec == "fitted":
        return fitted
    if spec == "all":
        return all_numbers
    if isinstance(spec, str) and ":" in spec:
        a, b = (int(x) for x in spec.split(":"))
        return [n for n in all_numbers if a <= n <= b]
    if isinstance(spec, list):
        return [int(x) for x in spec]
    raise ConfigError(f"{where}.bearers = {shown(spec)} is not allowed (allowed: A:B, a list, all, fitted)")


def variant_state(layout: Any, base: Mapping[str, Any], edits: Mapping[str, Any]) -> Any:
    """The DegradationState of a variant on ``layout`` (base degradation + the edits)."""
    from crossover_twin.core import degradation as dg
    from crossover_twin.io.degradation import load_degradation, parse_degradation

    state = dg.DegradationState(source="sweep")
    for where, e in (("base", base), ("variant", edits)):
        d = e.get("degradation")
        if isinstance(d, str):
            state = state.merged(load_degradation(d, layout))
        elif isinstance(d, Mapping):
            state = state.merged(parse_degradation(dict(d), f"{where}.degradation", layout))
    k = edits.get("trackbed_kN_per_mm", base.get("trackbed_kN_per_mm"))
    if k is not None:
        tb = tuple(
            dg.TrackbedStiffness(b.line, b.number, side, float(k) * 1e6)
            for b in layout.bearers
            for side in ("cess", "6ft")
        )
        state = dg.DegradationState(
            state.voids, state.connections, tb + state.trackbed, state.usp, state.welds, state.source
        )
    if "usp" in edits:
        items = edits["usp"] if isinstance(edits["usp"], list) else [edits["usp"]]
        usp = []
        for j, u in enumerate(items):
            lines = ("down", "up") if u.get("line", "all") == "all" else (u["line"],)
            for line in lines:
                bs = layout.bearers_of(line)
                nums = _bearer_list(
                    u.get("bearers"),
                    [b.number for b in bs if b.usp != "none"],
                    [b.number for b in bs],
                    f"usp[{j}]",
                )
                have = {b.number for b in bs}
                usp += [dg.UspState(line, n, str(u["type"])) for n in nums if n in have]
        state = dg.DegradationState(
            state.voids, state.connections, state.trackbed, state.usp + tuple(usp), state.welds, state.source
        )
    if "connection" in edits:
        c = edits["connection"]
        joints = layout.joints()
        nums = _bearer_list(c.get("bearers"), joints, joints, "connection")
        if "state" in c:
            conns = tuple(dg.ConnectionState(n, str(c["state"])) for n in nums if n in joints)
        else:
            kv, kr = float(c["vertical_MN_per_m"]) * 1e6, float(c["roll_MNm_per_rad"]) * 1e6
            conns = tuple(dg.ConnectionState(n, None, kv, kr) for n in nums if n in joints)
        state = dg.DegradationState(
            state.voids, state.connections + conns, state.trackbed, state.usp, state.welds, state.source
        )
    state.validate(layout)
    return state


def _nanmax_at(values: list[tuple[int, float]]) -> tuple[float, int]:
    if not values:
        return math.nan, -1
    b, v = max(values, key=lambda t: t[1])
    return v, b


def passage_metrics(res: Any, layout: Any) -> dict[str, Any]:
    """Scalar results of one passage (mm, kN, kN·m); NaN where the site lacks the feature."""
    import numpy as np

    def seat(line: str, b: int, side: str) -> tuple[float, float]:
        try:
            i = res.seat_keys.index((line, b, side))
        except ValueError:
            return math.nan, math.nan
        return float(res.peak_seat_max[i] - res.static_seat[i]), float(res.peak_seat_max[i])

    def ballast(line: str, b: int, side: str) -> float:
        try:
            return float(res.peak_ballast[res.side_keys.index((line, b, side))])
        except ValueError:
            return math.nan

    def mean(vals: list[float]) -> float:
        v = [x for x in vals if math.isfinite(x)]
        return float(np.mean(v)) if v else math.nan

    def mx(vals: list[float]) -> float:
        v = [x for x in vals if math.isfinite(x)]
        return float(max(v)) if v else math.nan

    xb = {b.number: b.x for b in layout.bearers_of("down")}
    toe, nose = layout.feature("switch_toe"), layout.feature("nose")
    sw_b = [n for n, x in xb.items() if toe is not None and toe + 1.0 <= x <= toe + 6.0]
    no_b = [n for n, x in xb.items() if nose is not None and nose - 0.5 <= x <= nose + 2.5]
    mov6 = [(n, seat("down", n, "6ft")[0]) for n in xb if 38 <= n <= 65]
    mov6 = [(n, v) for n, v in mov6 if math.isfinite(v)]
    m6, b6 = _nanmax_at(mov6)
    nose_mov, nose_disp = seat("down", NOSE_BEARER, "6ft")
    joints = [int(b) for b in res.joint_bearers]
    cf = [(b, float(res.peak_connection_force[j])) for j, b in enumerate(joints)]
    ct = [(b, float(res.peak_connection_torque[j])) for j, b in enumerate(joints)]
    fmax, fb = _nanmax_at(cf)
    tmax, tb = _nanmax_at(ct)
    nf = dict(cf).get(NOSE_BEARER, math.nan)
    nt = dict(ct).get(NOSE_BEARER, math.nan)
    P0 = float(np.mean(res.static_wheel_load_N))
    w6 = [i for i, lab in enumerate(res.wheel_labels) if lab.endswith("6ft")]
    pn = res.contact_peak_between(nose - 1.0, nose + 2.0, w6) if nose is not None else math.nan
    plain = [ballast("down", n, s) for n in range(1, 9) for s in ("cess", "6ft")]
    return {
        "nose_6ft_movement_mm": nose_mov * 1e3,
        "nose_6ft_displacement_mm": nose_disp * 1e3,
        "max_6ft_movement_mm": m6 * 1e3,
        "max_6ft_movement_bearer": b6,
        "plain_ballast_kN": mean(plain) / 1e3,
        "closure_ballast_cess_kN": mean([ballast("down", n, "cess") for n in range(17, 38)]) / 1e3,
        "switch_ballast_6ft_kN": mx([ballast("down", n, "6ft") for n in sw_b]) / 1e3,
        "nose_ballast_6ft_kN": mx([ballast("down", n, "6ft") for n in no_b]) / 1e3,
        "max_connection_force_kN": fmax / 1e3,
        "max_connection_force_bearer": fb,
        "max_connection_torque_kNm": tmax / 1e3,
        "max_connection_torque_bearer": tb,
        "nose_connection_force_kN": nf / 1e3,
        "nose_connection_torque_kNm": nt / 1e3,
        "nose_contact_6ft_kN": pn / 1e3 if pn else math.nan,
        "nose_contact_ratio": pn / P0 if pn else math.nan,
        "peak_contact_kN": float(np.max(res.peak_contact)) / 1e3,
        "static_wheel_load_kN": P0 / 1e3,
        "n_dof": int(res.n_dof),
        "n_steps": int(res.n_steps),
        "wall_s": float(res.wall_s),
    }


def run_calibration_variant(base: Mapping[str, Any], variant: Variant) -> dict[str, Any]:
    """A hidden-truth calibration: the variant's edits (degradation, usp, connection, trackbed)
    are the TRUTH; a campaign is made from it on the cropped site (finer mesh, emulated MEMS,
    varying speeds and loads) and the calibrator's auto loop runs on the processed data only
    (:func:`crossover_twin.core.diagnosis.hidden.run_case`, as the hidden-effect tests)."""
    from crossover_twin.core.diagnosis.hidden import HiddenCase, run_case
    from crossover_twin.io.degradation import degradation_to_dict
    from crossover_twin.io.site import load_site

    t0 = time.perf_counter()
    e = variant.edits
    layout = load_site(str(base["site"]))
    a, b = (int(x) for x in str(base["bearers"]).split(":"))
    truth = variant_state(layout, base, e)
    case = HiddenCase(
        variant.name,
        (a, b),
        truth,
        (),
        n_passages=int(e.get("n_passages", base["n_passages"])),
        seed=int(e.get("seed", base["seed"])),
        max_effects=int(e.get("max_effects", base["max_effects"])),
    )
    import warnings

    with warnings.catch_warnings():
        # numpy's warnings about all-NaN rows (sensors without a usable passage) say nothing the
        # row does not; calibrate hides them the same way
        warnings.filterwarnings("ignore", "Mean of empty slice|Degrees of freedom", RuntimeWarning)
        res = run_case(case, layout)
    found = "; ".join(" ".join(str(x) for x in f if x is not None) for f in res.found)
    tr = degradation_to_dict(truth)
    truth_words = "; ".join(
        f"{k[:-1] if k.endswith('s') else k} " + " ".join(str(v) for v in item.values())
        for k, items in tr.items()
        if k != "trackbed"
        for item in items
    )
    if tr.get("trackbed"):
        truth_words = (truth_words + "; " if truth_words else "") + f"trackbed entries {len(tr['trackbed'])}"
    return {
        "variant": variant.name,
        "params": describe_edits(e),
        "baseline_error_pct": float(res.baseline_err_pct),
        "final_error_pct": float(res.final_err_pct),
        "error_ratio": float(res.error_ratio),
        "n_steps": len(res.loop.steps),
        "effects_found": found or "(none)",
        "truth": truth_words or "(as designed)",
        "n_sensors": int(len(res.meas.sensors)) if hasattr(res.meas, "sensors") else -1,
        "n_passages_used": int(case.n_passages),
        "wall_campaign_s": float(res.wall_s.get("campaign", math.nan)),
        "wall_calibrate_s": float(res.wall_s.get("calibrate", math.nan)),
        "wall_total_s": time.perf_counter() - t0,
    }


def run_variant(base: Mapping[str, Any], variant: Variant) -> dict[str, Any]:
    """Simulate one variant's passage and return its row (``variant``, ``params``, metrics,
    probes). Runs on a worker: everything it needs travels in its arguments."""
    from crossover_twin.core.solver.passage import (
        PassageOptions,
        passage_track,
        simulate_passage,
        site_excitation_for,
    )
    from crossover_twin.core.vehicle import build_train
    from crossover_twin.io.site import load_site
    from crossover_twin.io.vehicles import get_consist

    t0 = time.perf_counter()
    e = variant.edits
    layout = load_site(str(base["site"]))
    if base.get("bearers", "all") != "all":
        from crossover_twin.cli.campaign import crop_arg

        layout = crop_arg(layout, str(base["bearers"]))
    state = variant_state(layout, base, e)
    eps = int(base.get("elements_per_span", 2))
    # the passage mesh (Down trains): eps elements per span on the Down running rails
    idle = min(eps, PassageOptions().idle_elements_per_span)
    track = passage_track(layout, PassageOptions(elements_per_span=eps, idle_elements_per_span=idle)) \
        .with_degradation(state)
    ex = site_excitation_for(track, use_sandc=bool(base.get("sandc", True)))
    consist = str(e.get("consist", base["consist"]))
    speed = float(e.get("speed_m_per_s", base["speed_m_per_s"]))
    kw: dict[str, Any] = {"dt_s": float(e.get("dt_s", base["dt_s"])), "elements_per_span": eps}
    if base.get("alpha") is not None:
        kw["alpha"] = float(base["alpha"])
    res = simulate_passage(
        track, build_train(get_consist(consist)), speed, excitation=ex, options=PassageOptions(**kw)
    )
    row: dict[str, Any] = {
        "variant": variant.name,
        "consist": consist,
        "speed_m_per_s": speed,
        "params": describe_edits(e),
    }
    row.update(passage_metrics(res, layout))
    for p in base.get("probes") or []:
        line, b, side = str(p.get("line", "down")), int(p["bearer"]), str(p["side"])
        tag = f"{line}{b}_{side}"
        try:
            i = res.seat_keys.index((line, b, side))
            row[f"movement_mm_{tag}"] = float(res.peak_seat_max[i] - res.static_seat[i]) * 1e3
        except ValueError:
            row[f"movement_mm_{tag}"] = math.nan
        try:
            row[f"ballast_kN_{tag}"] = float(res.peak_ballast[res.side_keys.index((line, b, side))]) / 1e3
        except ValueError:
            row[f"ballast_kN_{tag}"] = math.nan
    row["wall_total_s"] = time.perf_counter() - t0
    return row


def describe_edits(e: Mapping[str, Any]) -> str:
    """A variant's edits in one short line, e.g. "connection: vertical_MN_per_m=10 roll_MNm_per_rad=100"."""
    parts = []
    for k, v in e.items():
        if isinstance(v, Mapping):
            parts.append(f"{k}: " + " ".join(f"{a}={b}" for a, b in v.items()))
        elif isinstance(v, list):
            parts.append(
                f"{k}: "
                + "; ".join(
                    " ".join(f"{a}={b}" for a, b in x.items()) if isinstance(x, Mapping) else str(x)
                    for x in v
                )
            )
        else:
            parts.append(f"{k}={v}")
    return ", ".join(parts) or "(base)"


# --- the sweep on Dask -----------------------------------------------------------------------


def run_sweep(
    spec: SweepSpec,
    scheduler: str | None = None,
    workers: int = 2,
    progress: Callable[[int, int, str], None] | None = None,
) -> tuple[Any, dict[str, Any]]:
    """Run every variant on Dask and gather the rows in spec order.

    ``scheduler`` None: a LocalCluster with ``workers`` single-threaded worker processes bound to
    127.0.0.1, dashboard off, closed afterwards; else the address of a running scheduler
    (``tcp://host:8786``) whose workers have crossover_twin installed. Returns
    ``(Table, info)``; info holds the cluster description and wall time. A variant that fails
    raises its error here (one line: the variant's name and the message).
    """
    from dask.distributed import Client, LocalCluster, as_completed

    from crossover_twin.analysis.bagtables import Table
    from crossover_twin.errors import TwinError

    t0 = time.perf_counter()
    cluster = None
    if scheduler is None:
        if not 1 <= workers <= 256:
            raise config_error("--workers", workers, "1 to 256")
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            host="127.0.0.1",
            silence_logs=40,
        )
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout=20)
        except Exception as exc:
            raise TwinError(
                f"--scheduler = {scheduler!r}: cannot connect ({' '.join(str(exc).split())})"
            ) from None
    try:
        n_workers = len(client.scheduler_info().get("workers", {}))
        futs = {
            client.submit(
                run_variant if spec.kind == "passage" else run_calibration_variant,
                spec.base,
                v,
                key=f"sweep-{i}-{v.name}",
                pure=False,
            ): i
            for i, v in enumerate(spec.variants)
        }
        rows: list[dict[str, Any] | None] = [None] * len(spec.variants)
        done = 0
        for fut in as_completed(futs):
            i = futs[fut]
            try:
                rows[i] = fut.result()
            except TwinError as exc:
                raise type(exc)(f"variant {spec.variants[i].name!r}: {exc}") from None
            done += 1
            if progress is not None:
                progress(done, len(rows), spec.variants[i].name)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    full = [r for r in rows if r is not None]
    names: list[str] = []
    for r in full:
        names += [k for k in r if k not in names]
    for r in full:
        for k in names:
            r.setdefault(k, math.nan)
    info = {
        "sweep": spec.name,
        "spec": spec.source,
        "variants": len(full),
        "scheduler": scheduler or f"LocalCluster({workers} processes, 127.0.0.1)",
        "workers": n_workers,
        "wall_s": time.perf_counter() - t0,
        "base": spec.base,
    }
    return Table.from_rows(full, names, spec.name), info


def write_table(table: Any, out: str | os.PathLike[str]) -> list[Path]:
    """``<out>.csv`` always, ``<out>.parquet`` as well when pyarrow is installed. ``out`` may
    carry a .csv or .parquet suffix (it is replaced)."""
    p = Path(out)
    if p.suffix in (".csv", ".parquet"):
        p = p.with_suffix("")
    csv_path = p.with_name(p.name + ".csv")
    table.to_csv(csv_path)
    written = [csv_path]
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return written
    import io

    from crossover_twin.io.atomic import atomic_write_bytes

    cols = {k: (v.astype(str) if v.dtype == object else v) for k, v in table.columns.items()}
    buf = io.BytesIO()
    pq.write_table(pa.table(cols), buf)
    written.append(atomic_write_bytes(p.with_name(p.name + ".parquet"), buf.getvalue()))
    return written
