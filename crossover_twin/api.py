"""The Python API of a campaign's calibration, with each passage's train resolved as the
``calibrate`` command resolves it.

* :func:`known_trains` ``(vehicles=None, coaches=4) -> (library, default)``: the consists a
  passage may be (every consist of the vehicles file, default ``config/vehicles.yaml``, and
  the Class 91 + ``coaches`` Mark IV intercity), and the one a passage takes when neither an
  event names its train nor the array identifies it.
* :func:`campaign_data` ``(passages, sensors, layout, events=None, ...) -> CampaignData``: the
  measurements of processed passages (``core.processing.process_streams``), each passage's
  train from its event's consist, else identified from the array's axle times and speed
  (matched to the library, or its measured spacing), with the matched readings when the
  streams are given and every event carries a speed.
* :func:`bag_campaign` ``(bag, layout, ...) -> CampaignData``: the same from a site bag read by
  ``io.site_bag.read_site_bag``.
* :func:`dynamic_correction` ``(prob, mode="auto", min_gain=10) -> dict``: the dynamic
  correction of the quasi-static model (``core.calibration.dynamic_correction``), set on the
  problem when ``mode`` is ``on``, or ``auto`` and the data ask for it; what was chosen, with
  its one line (``said``).
* :func:`calibrate_campaign` ``(data, layout, ..., dynamic="auto") -> LoopResult``: the dynamic
  correction as ``calibrate --dynamic`` chooses it, then calibrate, map the failures, diagnose
  and add effects (``core.diagnosis.api``) on a :class:`CampaignData`, or on ``Measurements``
  whose train names are looked up in the library; ``LoopResult.dynamic`` says what was chosen.

Example::

    from crossover_twin import api
    from crossover_twin.core.processing import process_streams
    from crossover_twin.io.site import load_site
    from crossover_twin.io.site_bag import read_site_bag

    site = load_site("default")
    bag = read_site_bag("bags/campaign")
    data = api.bag_campaign(bag, site, process_streams(bag.layout, bag.streams))
    print(data.traffic.summary())
    loop = api.calibrate_campaign(data, site)
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING

from crossover_twin.errors import ConfigError, config_error, shown

if TYPE_CHECKING:  # pragma: no cover
    from crossover_twin.core.calibration.data import Measurements
    from crossover_twin.core.calibration.forward import AxleTrain
    from crossover_twin.core.calibration.problem import CalibrationProblem
    from crossover_twin.core.degradation import DegradationState
    from crossover_twin.core.diagnosis import Candidate, LoopResult
    from crossover_twin.core.layout import SiteLayout
    from crossover_twin.core.processing.pipeline import PassageResult
    from crossover_twin.core.sensors.layout import SensorLayout
    from crossover_twin.io.site_bag import SiteBag
    from crossover_twin.io.traffic import CampaignData, CampaignEvents

PathLike = str | os.PathLike[str]

DYNAMIC_MODES = ("auto", "on", "off")
"""``dynamic`` of :func:`calibrate_campaign` (``calibrate --dynamic``): choose by the data, always,
never."""


def known_trains(
    vehicles: PathLike | None = None, coaches: int = 4
) -> tuple[dict[str, AxleTrain], AxleTrain]:
    """The library of known consists and the default one (module docstring)."""
    from crossover_twin.core.calibration.forward import intercity_train
    from crossover_twin.io.vehicles import axle_trains

    default = intercity_train(coaches)
    return {default.name: default, **axle_trains(vehicles)}, default


def resolver(vehicles: PathLike | None = None) -> Callable[[str], AxleTrain]:
    """A consist name (an event's) → its AxleTrain: the intercity ``class91+Nxmk4`` names, else
    the vehicles file's consist (one-line error for an unknown name)."""
    from crossover_twin.io.vehicles import axle_train

    return lambda name: axle_train(name, vehicles)


def campaign_data(
    passages: Sequence[PassageResult],
    sensors: SensorLayout,
    layout: SiteLayout,
    events: CampaignEvents | None = None,
    *,
    vehicles: PathLike | None = None,
    coaches: int = 4,
    streams: Mapping[str, tuple[object, object]] | None = None,
    consists: Sequence[str] | None = None,
) -> CampaignData:
    """The campaign's measurements and trains (module docstring); ``consists`` one per passage
    (``""``: identify) when the caller matched passages to events itself."""
    from crossover_twin.core.track.assembly import build_track
    from crossover_twin.io.traffic import CampaignEvents, campaign_measurements

    library, default = known_trains(vehicles, coaches)
    return campaign_measurements(
        passages, sensors, build_track(layout), events if events is not None else CampaignEvents(),
        library, default, resolve=resolver(vehicles), streams=streams,  # type: ignore[arg-type]
        consists=consists,
    )


def bag_campaign(
    bag: SiteBag,
    layout: SiteLayout,
    passages: Sequence[PassageResult],
    *,
    vehicles: PathLike | None = None,
    coaches: int = 4,
    matched: bool = True,
) -> CampaignData:
    """:func:`campaign_data` of a site bag's processed ``passages`` with its events (and its
    streams for the matched readings unless ``matched`` is False), as ``calibrate`` makes it."""
    from crossover_twin.io.traffic import bag_events

    return campaign_data(passages, bag.layout, layout, bag_events(bag), vehicles=vehicles,
                         coaches=coaches, streams=bag.streams if matched else None)


def dynamic_correction(prob: CalibrationProblem, mode: str = "auto",
                       min_gain: float | None = None) -> dict[str, object]:
    """The dynamic correction of ``prob`` (set on it in place) by ``mode``: ``auto`` keeps it when
    it lowers the stiffness baseline's penalised misfit by more than ``min_gain`` (None: the
    diagnosis' ``min_score``, the floor an added effect must pass), ``on`` always, ``off`` never.
    It runs a coupled passage of one Class 91 + Mark IV consist: with other trains, ``auto`` does
    not check it and ``on`` is refused (one line). Returns what report.json records of it, with
    ``said``, its one line."""
    import numpy as np

    from crossover_twin.core.calibration.dynamic_correction import choose_dynamic, correct_problem
    from crossover_twin.core.diagnosis.settings import DEFAULT
    from crossover_twin.io.vehicles import site_traffic_consist

    if mode not in DYNAMIC_MODES:
        raise config_error("dynamic", mode, " | ".join(DYNAMIC_MODES))
    if mode == "off":
        return {"mode": mode, "applied": False, "checked": False, "said": "dynamic correction: off"}
    used = list(dict.fromkeys(p.train for p in prob.meas.passages))
    train = prob.trains[used[0]] if len(used) == 1 else None
    if train is None or not train.name.endswith("xmk4"):
        if mode == "on":
            raise ConfigError(f"--dynamic: trains = {shown(', '.join(used))} are not allowed (allowed: one "
                              "Class 91 + Mark IV consist for every passage)")
        return {"mode": mode, "applied": False, "checked": False,
                "said": f"dynamic correction: not checked (trains {', '.join(used)}: the dynamic passage "
                        "runs one Class 91 + Mark IV consist for every passage)"}
    gain = DEFAULT.min_score if min_gain is None else float(min_gain)
    consist = site_traffic_consist((len(train.axle_loads) - 4) // 4, train.name)
    none = {"mode": mode, "applied": False, "checked": False,
            "said": "dynamic correction: no passage, none applied"}
    if mode == "auto":
        choice = choose_dynamic(prob, train, consist, gain)
        if choice is None:
            return none
        return {"mode": mode, "applied": choice.applied, "checked": True,
                "misfit_quasi_static": round(choice.misfit_static, 2),
                "misfit_dynamic": round(choice.misfit_dynamic, 2), "min_gain": choice.min_gain,
                "speeds_m_s": [round(float(v), 2) for v in choice.factors.speeds], "said": choice.summary()}
    df = correct_problem(prob, train, consist)
    if df is None:
        return none
    said = (f"dynamic correction: {df.speeds.size} dynamic passage(s) at "
            f"{', '.join(f'{v:.1f}' for v in df.speeds)} m/s, factors "
            f"{float(np.min(df.factor)):.2f}-{float(np.max(df.factor)):.2f} ({df.cpu_s:.1f} s CPU)")
    return {"mode": mode, "applied": True, "checked": False,
            "speeds_m_s": [round(float(v), 2) for v in df.speeds], "said": said}


def calibrate_campaign(
    data: CampaignData | Measurements,
    layout: SiteLayout,
    init_state: DegradationState | None = None,
    auto: bool = True,
    adds: Sequence[Candidate] = (),
    trains: Mapping[str, AxleTrain] | None = None,
    *,
    vehicles: PathLike | None = None,
    coaches: int = 4,
    dynamic: str = "auto",
    gain_sigma: float | None = None,
    **kw: object,
) -> LoopResult:
    """Calibrate ``data`` on the site ``layout`` (module docstring). With ``Measurements`` and no
    ``trains``, each passage's train name is looked up as an event's consist is (the library of
    :func:`known_trains`, else the vehicles file). ``dynamic``: :func:`dynamic_correction`'s mode
    (its record in ``LoopResult.dynamic``); ``gain_sigma`` as ``core.diagnosis.api``; ``kw``:
    ``settings``, ``progress`` of ``core.diagnosis.api.diagnose``."""
    from crossover_twin.core.diagnosis.api import calibration_problem, diagnose
    from crossover_twin.core.diagnosis.settings import DEFAULT
    from crossover_twin.io.traffic import CampaignData

    if dynamic not in DYNAMIC_MODES:
        raise config_error("dynamic", dynamic, " | ".join(DYNAMIC_MODES))
    if isinstance(data, CampaignData):
        meas, found = data.meas, dict(data.traffic.trains)
    else:
        meas, found = data, None
    if trains is not None:
        found = dict(trains)
    if found is None:
        library, default = known_trains(vehicles, coaches)
        resolve = resolver(vehicles)
        found = {}
        for name in sorted({p.train for p in meas.passages}):
            t = library.get(name) or (default if name == default.name else None) or resolve(name)
            found[name] = t
    missing = sorted({p.train for p in meas.passages} - set(found))
    if missing:
        raise config_error("passage train", missing[0], "a consist of trains= or of the vehicles file")
    prob = calibration_problem(meas, layout, found, init_state, gain_sigma)
    settings = kw.get("settings", DEFAULT)
    record = dynamic_correction(prob, dynamic, settings.min_score)  # type: ignore[attr-defined]
    loop = diagnose(prob, auto, adds, **kw)  # type: ignore[arg-type]
    loop.dynamic = record
    return loop
