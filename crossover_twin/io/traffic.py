"""The trains of a campaign: each processed passage's consist, from its consist event when the
bag has one, else identified from the array (:mod:`crossover_twin.core.vehicle.identify`).

A passage whose measured axle spacing matches no known consist is modelled with that spacing
and loads estimated from its axle peaks; their level comes from the campaign's passages of
known trains: per sensor, the known passages' measured-to-model peak ratio (how the base model
is off at that sensor) corrects the measured train's own ratio, so the level is the one that
makes its peaks consistent with the known trains' on the same bearers. A campaign with no known
train keeps a nominal level (:data:`NOMINAL_AXLE_LOAD_N`) and says so.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from crossover_twin.core.calibration.data import Measurements, PassageInfo, event_of
from crossover_twin.core.calibration.forward import AxleTrain, QuasiStaticSurrogate, processed_peaks
from crossover_twin.core.processing.params import DEFAULT_PARAMS
from crossover_twin.core.processing.pipeline import PassageResult
from crossover_twin.core.sensors.layout import SensorLayout
from crossover_twin.core.track.model import TrackModel
from crossover_twin.core.vehicle.identify import (
    Identification,
    identify,
    measured_axles,
    measured_loads,
    pair_resolution_m,
    rescaled,
)

if TYPE_CHECKING:  # pragma: no cover
    from crossover_twin.io.site_bag import SiteBag

NOMINAL_AXLE_LOAD_N = 130e3
"""N, the mean axle load a measured train takes when the campaign has no known train to set it:
13.3 t, between a Mark IV coach (10.25 t) and a Class 91 (21 t) axle."""


@dataclass
class Traffic:
    """The campaign's trains: ``names`` the consist of each processed passage (in order),
    ``trains`` name → AxleTrain, ``ids`` how each was found, ``level`` how each measured
    train's load level was set, ``resolution_m`` per passage the closest two axles its array
    resolves (m, NaN for a passage its event named; :func:`axle_resolution`)."""

    names: list[str]
    trains: dict[str, AxleTrain]
    ids: list[Identification]
    level: dict[str, str] = field(default_factory=dict)
    resolution_m: list[float] = field(default_factory=list)

    @property
    def speeds(self) -> list[float]:
        """m/s, each passage's speed from its match (NaN where none: an event, a measured or an
        assumed train)."""
        return [i.speed for i in self.ids]

    def rows(self, passage_ids: Sequence[int]) -> list[dict[str, object]]:
        """One row per processed passage: its id, train, how it was found, the match or the
        measured spacing, and for a measured train how its loads were set."""
        out = []
        res = self.resolution_m or [float("nan")] * len(self.ids)
        for pid, ident, r in zip(passage_ids, self.ids, res, strict=True):
            row: dict[str, object] = {"passage": int(pid), **ident.as_dict()}
            if math.isfinite(r):
                row["axle_resolution_m"] = round(float(r), 2)
            if ident.name in self.level:
                row["loads"] = self.level[ident.name]
            out.append(row)
        return out

    def summary(self) -> str:
        """One line: how many passages of which train, and how they were found."""
        count: dict[tuple[str, str], int] = {}
        for i in self.ids:
            key = (i.name if i.how != "measured" else "measured spacing", i.how)
            count[key] = count.get(key, 0) + 1
        ranked = sorted(count.items(), key=lambda t: -t[1])
        return "; ".join(f"{n} x {name} ({how})" for (name, how), n in ranked)

    def resolution_note(self) -> str:
        """One line on the identified passages' axle resolution ("" when none was identified),
        e.g. ``axles closer than 2.1 m read as one (the array's resolution)``."""
        res = [r for r, i in zip(self.resolution_m, self.ids, strict=False)
               if i.how != "event" and math.isfinite(r)]
        if not res:
            return ""
        lo, hi = f"{min(res):.1f}", f"{max(res):.1f}"
        span = lo if lo == hi else f"{lo}-{hi}"
        return f"identified trains: axles closer than {span} m read as one (the array's resolution)"


def campaign_traffic(
    passages: Sequence[PassageResult],
    t_events: Sequence[float],
    event_consists: Sequence[str],
    library: Mapping[str, AxleTrain],
    default: AxleTrain,
    resolve: object = None,
) -> Traffic:
    """Each passage's train: its event's consist (``resolve(name) -> AxleTrain`` when the name
    is not in ``library``), else identified against ``library``; a measured train at the nominal
    level (:func:`set_levels` sets it from the known trains once the measurements exist)."""
    k_of = event_of(passages, t_events) if len(t_events) else [-1] * len(passages)
    consists = [str(event_consists[k]) if 0 <= k < len(event_consists) and event_consists[k] else ""
                for k in k_of]
    return passage_traffic(passages, consists, library, default, resolve)


def passage_traffic(
    passages: Sequence[PassageResult],
    consists: Sequence[str],
    library: Mapping[str, AxleTrain],
    default: AxleTrain,
    resolve: object = None,
) -> Traffic:
    """:func:`campaign_traffic` with each passage's consist given (``""``: no event, the train
    is identified from the array)."""
    if len(consists) != len(passages):
        from crossover_twin.errors import config_error

        raise config_error("consists", f"{len(consists)} for {len(passages)} passages", "one per passage")
    trains: dict[str, AxleTrain] = {}
    names: list[str] = []
    ids: list[Identification] = []
    level: dict[str, str] = {}
    for p, consist in zip(passages, consists, strict=True):
        if consist:
            if consist not in trains:
                t = library.get(consist)
                if t is None:
                    t = resolve(consist) if callable(resolve) else None
                if t is None:
                    t = default if consist == default.name else None
                if t is None:
                    from crossover_twin.errors import config_error

                    raise config_error("passage consist", consist, "a consist of the vehicles file")
                trains[consist] = t
            names.append(consist)
            ids.append(Identification(consist, "event"))
            continue
        ws = [w for w in p.windows.values() if w.usable]
        v = float(p.speed.speed_m_s)
        axles = (
            measured_axles([w.axle_times_s for w in ws], [w.axle_peaks_m for w in ws], v)
            if math.isfinite(v) and v > 0
            else None
        )
        ident = identify(axles, library, default.name, f"measured-p{p.index}", v)
        if ident.how == "matched":
            trains[ident.name] = library[ident.name]
        elif ident.how == "assumed":
            trains[ident.name] = default
        else:
            assert axles is not None
            loads = measured_loads(axles, NOMINAL_AXLE_LOAD_N)
            trains[ident.name] = AxleTrain(ident.name, axles.offsets, loads)
            level[ident.name] = f"nominal mean axle load {NOMINAL_AXLE_LOAD_N / 1e3:.0f} kN (no known train)"
        names.append(ident.name)
        ids.append(ident)
    # the array's speed error, measured on the matched passages, corrects the measured ones
    scales = [i.scale for i in ids if i.how == "matched"]
    if scales:
        s = float(np.median(scales))
        for j, (p, i) in enumerate(zip(passages, ids, strict=True)):
            if i.how == "measured":
                ids[j] = rescaled(i, s, float(p.speed.speed_m_s))
                t = trains[i.name]
                assert ids[j].measured is not None
                trains[i.name] = AxleTrain(i.name, ids[j].measured.offsets, t.axle_loads)
    return Traffic(names, trains, ids, level)


def set_levels(traffic: Traffic, meas: Measurements, model: TrackModel) -> Traffic:
    """The measured trains' load level from the campaign's known trains (module docstring);
    unchanged when the campaign has none, or a measured train no sensor saw with a known one."""
    measured = [n for n in traffic.trains if n in traffic.level]
    known = [j for j, p in enumerate(meas.passages) if p.train not in traffic.level]
    if not measured or not known:
        return traffic
    sur = QuasiStaticSurrogate(model, model.sensor_points(meas.sensors), dx=0.1)

    def model_peaks(p: PassageInfo, train: AxleTrain) -> np.ndarray:
        return np.asarray(processed_peaks(sur.sweep(train, line=p.line), p.speed), dtype=np.float64)

    with np.errstate(invalid="ignore", divide="ignore"):
        ps = meas.passages
        ts = traffic.trains
        ratio_k = np.array([meas.peak[:, j] / model_peaks(ps[j], ts[ps[j].train]) for j in known]).T
        ok = np.isfinite(ratio_k) & (ratio_k > 0)
        off = np.full(ratio_k.shape[0], np.nan)
        seen = ok.any(axis=1)  # sensors no known passage was read at stay NaN
        off[seen] = np.nanmedian(np.where(ok, ratio_k, np.nan)[seen], axis=1)
    trains = dict(traffic.trains)
    level = dict(traffic.level)
    for name in measured:
        js = [j for j, p in enumerate(meas.passages) if p.train == name]
        t = trains[name]
        with np.errstate(invalid="ignore", divide="ignore"):
            r = np.array([meas.peak[:, j] / (off * model_peaks(meas.passages[j], t)) for j in js]).ravel()
        r = r[np.isfinite(r) & (r > 0)]
        if r.size < 3:
            continue
        f = float(np.median(r))
        trains[name] = replace(t, axle_loads=tuple(a * f for a in t.axle_loads))
        mean_kn = float(np.mean(trains[name].axle_loads)) / 1e3
        level[name] = f"mean axle load {mean_kn:.0f} kN from the known trains' peaks ({r.size} readings)"
    return Traffic(traffic.names, trains, traffic.ids, level)


def with_match_speeds(meas: Measurements, traffic: Traffic, passage_ids: Sequence[int]) -> Measurements:
    """``meas`` with each passage that had only the array's speed estimate at the speed its
    identification corrected (``speed_source`` ``"axles"``: its own match, or for a measured
    train the campaign's matches)."""
    by_id = {int(pid): i for pid, i in zip(passage_ids, traffic.ids, strict=True)}
    infos = []
    for p in meas.passages:
        i = by_id.get(p.passage_id)
        if i is not None and p.speed_source == "array" and math.isfinite(i.speed) and i.speed > 0:
            p = replace(p, speed=float(i.speed), speed_source="axles")
        infos.append(p)
    return replace(meas, passages=tuple(infos))


@dataclass(frozen=True)
class CampaignEvents:
    """A campaign's passage events (the bag's ``/site/train_passage``), each list one per event
    in time order: ``t_s`` s on the streams' clock, ``consists`` the consist name (``""``:
    none), ``lines`` ``down``/``up``, ``speeds`` m/s (NaN: none)."""

    t_s: Sequence[float] = ()
    consists: Sequence[str] = ()
    lines: Sequence[str] = ()
    speeds: Sequence[float] = ()


@dataclass(frozen=True)
class CampaignData:
    """What a campaign's processed passages give the calibration: ``meas`` (with each passage's
    train and speed), ``traffic`` (its trains, and how each was found), ``matched`` whether the
    matched readings were made (or why not)."""

    meas: Measurements
    traffic: Traffic
    matched: bool
    matched_note: str = ""


def campaign_measurements(
    passages: Sequence[PassageResult],
    sensors: SensorLayout,
    model: TrackModel | Callable[[], TrackModel],
    events: CampaignEvents,
    library: Mapping[str, AxleTrain],
    default: AxleTrain,
    resolve: object = None,
    streams: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None,
    consists: Sequence[str] | None = None,
    lines: Sequence[str] | None = None,
    speeds: Sequence[float] | None = None,
) -> CampaignData:
    """The measurements of a campaign with each passage's train resolved the one way every
    entry uses (the calibrate command, :mod:`crossover_twin.api`, the calibrator node): its
    event's consist (``library``, else ``resolve(name)``), else identified from the array;
    ``consists`` (one per passage, ``""`` = identify) replaces the events' consists when the
    caller matched passages to events itself, as ``lines`` and ``speeds`` (m/s, NaN: the
    array's) replace theirs. ``model`` is the site's TrackModel or a function that builds it
    (called only when a measured train's load level is set from the known trains). With
    ``streams`` and every event carrying a speed, every sensor is read at every event with that
    event's own train (matched readings)."""
    from crossover_twin.core.calibration.data import from_passages, lines_by_time, speeds_by_time

    t_ev = list(events.t_s)
    if consists is None:
        traffic = campaign_traffic(passages, t_ev, list(events.consists), library, default, resolve)
    else:
        traffic = passage_traffic(passages, consists, library, default, resolve)
    if lines is None:
        lines = lines_by_time(passages, t_ev, list(events.lines)) if t_ev else ["down"] * len(passages)
    if speeds is None:
        speeds = (speeds_by_time(passages, t_ev, list(events.speeds)) if t_ev
                  else [float("nan")] * len(passages))
    matched_kw: dict[str, object] = {}
    note = ""
    ev_speeds = [float(v) for v in events.speeds]
    if streams is None:
        note = "no sample streams given"
    elif not t_ev:
        note = "no passage events"
    elif not all(math.isfinite(v) and v > 0 for v in ev_speeds):
        note = "an event without a speed"
    else:
        from crossover_twin.core.processing.matched import matched_readings

        k_of = event_of(passages, t_ev)
        offsets = [event_train(k, k_of, traffic, events, library, default, resolve).offsets
                   for k in range(len(t_ev))]
        matched_kw = {"matched": matched_readings(sensors, streams, t_ev, ev_speeds, offsets),
                      "events": k_of}
    meas = from_passages(passages, sensors, traffic.names, lines=lines, cross_line=len(set(lines)) <= 1,
                         speeds=speeds, **matched_kw)  # type: ignore[arg-type]
    meas = with_match_speeds(meas, traffic, [int(p.index) for p in passages])
    built: list[TrackModel] = []

    def the_model() -> TrackModel:
        if not built:
            built.append(model() if callable(model) else model)
        return built[0]

    if traffic.level:
        traffic = set_levels(traffic, meas, the_model())
    if any(i.how != "event" for i in traffic.ids):
        per_line = {ln: axle_resolution(the_model(), sensors, ln) for ln in sorted(set(lines))}
        f_high = DEFAULT_PARAMS.f_high_hz
        traffic = replace(traffic, resolution_m=[
            max(per_line[ln], float(p.speed.speed_m_s) / f_high)
            if i.how != "event" and math.isfinite(float(p.speed.speed_m_s)) else float("nan")
            for p, i, ln in zip(passages, traffic.ids, lines, strict=True)])
    return CampaignData(meas, traffic, bool(matched_kw), note)


def axle_resolution(model: TrackModel, sensors: SensorLayout, line: str) -> float:
    """m, the closest two equal axles the array resolves on ``line``: the median over the line's
    sensors of :func:`~crossover_twin.core.vehicle.identify.pair_resolution_m` on each sensor's
    quasi-static influence line (its bearer's deflection under one axle, the bowl the rail and
    the support make; USPs and soft beds widen it) at the axle finder's prominence. The chain's
    low-pass limits it further at speed (``v / f_high``, applied per passage). NaN without a
    sensor on the line."""
    own = SensorLayout.of([s for s in sensors if s.line == line])
    if not len(own):
        return float("nan")
    sur = QuasiStaticSurrogate(model, model.sensor_points(own), line=line, dx=0.05)
    sw = sur.sweep(AxleTrain("one axle", (0.0,), (100e3,)))
    d = [pair_resolution_m(sw.w[k], sw.dx, DEFAULT_PARAMS.axle_min_prominence) for k in range(sw.w.shape[0])]
    d = [v for v in d if math.isfinite(v)]
    return float(np.median(d)) if d else float("nan")


def event_train(
    k: int,
    k_of: Sequence[int],
    traffic: Traffic,
    events: CampaignEvents,
    library: Mapping[str, AxleTrain],
    default: AxleTrain,
    resolve: object = None,
) -> AxleTrain:
    """The train of event ``k``: that of the processed passage it was matched to (its consist,
    or the train identified for it), else its own consist, else ``default``."""
    for j, kk in enumerate(k_of):
        if kk == k:
            return traffic.trains[traffic.names[j]]
    name = str(events.consists[k]) if k < len(events.consists) else ""
    t = library.get(name) if name else None
    if t is None and name and callable(resolve):
        t = resolve(name)
    return t if t is not None else default


def bag_events(bag: SiteBag) -> CampaignEvents:
    """A site bag's passage events in time order, on its streams' clock (one-line error for
    an event whose line is neither down nor up)."""
    from crossover_twin.errors import ConfigError

    evs = sorted(bag.passages, key=lambda e: e.t_ns)
    for e in evs:
        if e.line not in ("down", "up"):
            raise ConfigError(
                f"{bag.path}: passage {e.passage_id} line = {e.line!r} is not allowed (allowed: down, up)"
            )
    return CampaignEvents(
        [(e.t_ns - bag.t0_ns) * 1e-9 for e in evs],
        [str(e.consist or "") for e in evs],
        [e.line for e in evs],
        [float(e.speed_m_per_s) for e in evs],
    )


def passage_campaign(
    passages: Sequence[PassageResult],
    sensors: SensorLayout,
    model: TrackModel | Callable[[], TrackModel],
    consists: Sequence[str],
    lines: Sequence[str],
    speeds: Sequence[float],
    library: Mapping[str, AxleTrain],
    default: AxleTrain,
    resolve: object = None,
    keep_assumed: bool = True,
) -> tuple[CampaignData, list[int]]:
    """:func:`campaign_measurements` of passages matched to their events by the caller (the
    calibrator node): one consist (``""``: identify from the array), line and speed (NaN: the
    array's) per passage. Without ``keep_assumed`` a passage whose train neither its consist
    nor the array gives is left out. Returns the data and the indices of the passages kept."""
    from crossover_twin.errors import ConfigError

    def run(idx: list[int]) -> CampaignData:
        return campaign_measurements(
            [passages[j] for j in idx], sensors, model, CampaignEvents(), library, default, resolve,
            consists=[consists[j] for j in idx], lines=[lines[j] for j in idx],
            speeds=[speeds[j] for j in idx])

    idx = list(range(len(passages)))
    data = run(idx)
    if keep_assumed:
        return data, idx
    kept = [j for j, i in zip(idx, data.traffic.ids, strict=True) if i.how != "assumed"]
    if not kept:
        raise ConfigError("no passage has a train: no consist event, the array resolved no axle spacing "
                          "(allowed: passage events, or default_consist)")
    return (data, idx) if len(kept) == len(idx) else (run(kept), kept)


def passage_notes(traffic: Traffic, passage_ids: Sequence[int], labels: Sequence[str]) -> list[str]:
    """One line per passage saying its train and how it was found, e.g. ``passage 3: train
    manchester (matched: match_rms_m 0.07, scale 1.02, ...)``; ``labels`` name the passages."""
    out = []
    for label, row in zip(labels, traffic.rows(passage_ids), strict=True):
        detail = ", ".join(f"{k} {v}" for k, v in row.items() if k not in ("passage", "train", "how"))
        out.append(f"passage {label}: train {row['train']} ({row['how']}{': ' + detail if detail else ''})")
    return out
