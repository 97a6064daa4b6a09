"""Which train passed, from the sensor array alone (for passages without a consist event, e.g.
imported loggers).

Each sensor's processed record gives the times of the axle peaks it resolved; the array's speed
turns them into distances behind the first axle. The windows that resolved the most common
number of axles are combined by their median (a sensor that merged two close axles, or missed
one under a light coach, resolves fewer and is left out), giving the measured axle spacing.
Axles closer than the array resolves come out as one peak at their bogie's centre, so such a
train is measured as its bogies: two axles show as two peaks only when the dip of the bearer's
deflection between them reaches the axle finder's prominence, and the deflection bowl under one
axle is wide (the rail spreads the load; USPs and soft beds widen it): about 2.1 m on the
crossing panel's USP bearers, 1.4 m on plain sleepers of the default site, so a 1.83 m freight
wheelbase merges there (:func:`pair_resolution_m`; the chain's 40 Hz low-pass adds v / 40 Hz,
1.4 m at 55 m/s). That spacing is matched to the known consists: same number of axles, and after the best
common scale within ``SCALE_TOL`` (the speed estimate's error scales every distance alike) an
rms distance of at most ``MATCH_TOL_M``. With no match, the measured spacing is used with axle
loads estimated from the axle peaks (their relative sizes; the level is set by the caller, from
the campaign's known trains or a nominal load, because a bearer's deflection alone cannot tell
a heavier train on a stiff bed from a lighter one on a soft bed).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from crossover_twin.errors import config_error

FloatArray = NDArray[np.float64]

MATCH_TOL_M = 0.35
"""m, largest rms distance between the measured and a known consist's axle positions for a
match, e.g. 0.35: the array resolves axle positions to ~0.1 m at 40 m/s (a 400 Hz sample is
0.1 m), while the nearest consists of the library differ by metres (a Mark IV's 2.6 m
wheelbase against a Class 91's 3.35 m)."""
SCALE_TOL = 0.20
"""-, largest departure from 1 of the common scale between the measured and a known spacing in
a match, e.g. 0.20: the array's speed estimate, which sets the scale, is within ~1 % of the
true speed (fitted on the loaded line's sensors; it read 4-13 % high on the demo's crop when
the Up sensors took part), and skewed influence lines can still move it by a few %; the
spacing's pattern (wheelbases against bogie centres and vehicle lengths) still
tells the trains apart, and a match's scale corrects the speed (:attr:`Identification.speed`)."""
MIN_WINDOWS = 3
"""Sensor windows that must agree on the axle count before the spacing is trusted."""


class AxleSpacing(Protocol):
    """A consist as the quasi-static model sees it (an ``AxleTrain``)."""

    @property
    def name(self) -> str: ...
    @property
    def offsets(self) -> tuple[float, ...]: ...
    @property
    def axle_loads(self) -> tuple[float, ...]: ...


@dataclass(frozen=True)
class MeasuredAxles:
    """The axle spacing one passage's array resolved.

    ``offsets`` m behind the first axle (0 first), e.g. (0, 3.35, 10.5, ...); ``spread`` m, the
    largest median absolute deviation over the windows used (how well they agree), e.g. 0.05;
    ``rel_loads`` -, each axle's peak relative to the mean of its window, median over the
    windows (1 on average), e.g. 1.6 under a locomotive, 0.8 under its coaches; ``n_windows``
    the windows combined."""

    offsets: tuple[float, ...]
    spread: float
    rel_loads: tuple[float, ...]
    n_windows: int


@dataclass(frozen=True)
class Identification:
    """What a passage's train was taken to be, and how.

    ``how``: ``"event"`` (the passage's consist event named it), ``"matched"`` (the measured
    spacing matched the known consist ``name``), ``"measured"`` (no match: the measured spacing
    with estimated axle loads, named ``name``), ``"assumed"`` (no event and no usable spacing:
    the default consist ``name``); ``rms_m`` the rms distance of the match (m, NaN when none),
    ``scale`` the scale applied to the array's distances and speed (-: the match's own, or for
    a measured train the campaign's median over its matches; NaN: none), ``measured`` the
    spacing the array resolved (None when it resolved none)."""

    name: str
    how: str
    rms_m: float = float("nan")
    scale: float = float("nan")
    measured: MeasuredAxles | None = None
    speed: float = float("nan")
    """m/s, the passage's speed corrected by ``scale`` (the known spacing over the measured one:
    the array's speed error scales every measured distance alike), NaN when not corrected."""

    def as_dict(self) -> dict[str, object]:
        out: dict[str, object] = {"train": self.name, "how": self.how}
        if np.isfinite(self.rms_m):
            out["match_rms_m"] = round(float(self.rms_m), 3)
        if np.isfinite(self.scale):
            out["scale"] = round(float(self.scale), 4)
        if np.isfinite(self.speed):
            out["speed_m_s"] = round(float(self.speed), 3)
        if self.measured is not None:
            out["measured_axles"] = len(self.measured.offsets)
            out["measured_length_m"] = round(float(self.measured.offsets[-1]), 2)
            out["windows"] = self.measured.n_windows
        return out


def measured_axles(
    axle_times: Sequence[Sequence[float]], axle_peaks: Sequence[Sequence[float]], speed: float
) -> MeasuredAxles | None:
    """The axle spacing of one passage from its windows' axle times (s) and peaks (m) at the
    array's ``speed`` (m/s); None when fewer than :data:`MIN_WINDOWS` windows agree on a count
    of at least two axles."""
    if not (np.isfinite(speed) and speed > 0):
        raise config_error("passage speed", speed, "a positive number of m/s")
    if len(axle_times) != len(axle_peaks):
        raise config_error("axle_peaks", f"{len(axle_peaks)} windows for {len(axle_times)}", "one per window")
    counts = Counter(len(t) for t in axle_times if len(t) >= 2)
    if not counts:
        return None
    # the most common count; of equally common ones the largest (a missed axle is likelier
    # than an invented one)
    n = max(counts, key=lambda k: (counts[k], k))
    use = [i for i, t in enumerate(axle_times) if len(t) == n]
    if len(use) < MIN_WINDOWS:
        return None
    t = np.array([axle_times[i] for i in use], dtype=np.float64)
    x = (t - t[:, :1]) * float(speed)
    off = np.median(x, axis=0)
    spread = float(np.max(np.median(np.abs(x - off), axis=0)))
    pk = np.array([axle_peaks[i] for i in use], dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = pk / np.mean(pk, axis=1, keepdims=True)
    rel_med = np.nanmedian(np.where(np.isfinite(rel) & (rel > 0), rel, np.nan), axis=0)
    rel_med = np.where(np.isfinite(rel_med), rel_med, 1.0)
    rel_med = rel_med / float(np.mean(rel_med))
    return MeasuredAxles(tuple(float(v) for v in off), spread, tuple(float(v) for v in rel_med), len(use))


def match_consist(
    axles: MeasuredAxles, library: Mapping[str, AxleSpacing]
) -> tuple[str, float, float] | None:
    """The known consist whose axle positions are nearest the measured ones: ``(name, rms m,
    scale)``, or None when none has the same number of axles within :data:`MATCH_TOL_M` at a
    common scale within :data:`SCALE_TOL`."""
    xm = np.asarray(axles.offsets, dtype=np.float64)
    best: tuple[str, float, float] | None = None
    for name, t in library.items():
        xl = np.asarray(t.offsets, dtype=np.float64) - float(min(t.offsets))
        xl = np.sort(xl)
        if xl.size != xm.size:
            continue
        # least-squares common scale of the measured positions onto the known ones
        s = float(np.dot(xm, xl) / max(float(np.dot(xm, xm)), 1e-12))
        if abs(s - 1.0) > SCALE_TOL:
            continue
        rms = float(np.sqrt(np.mean((s * xm - xl) ** 2)))
        if rms <= MATCH_TOL_M and (best is None or rms < best[1]):
            best = (name, rms, s)
    return best


def identify(
    axles: MeasuredAxles | None,
    library: Mapping[str, AxleSpacing],
    default: str,
    unknown_name: str,
    speed: float = float("nan"),
) -> Identification:
    """A passage without a consist event: matched to ``library``, else its measured spacing
    (named ``unknown_name``), else (no spacing resolved) the ``default`` consist; ``speed`` m/s
    the array's estimate the spacing was measured at (a match corrects it by its scale)."""
    if axles is None:
        return Identification(default, "assumed")
    got = match_consist(axles, library)
    if got is not None:
        return Identification(got[0], "matched", got[1], got[2], axles, float(speed) * got[2])
    return Identification(unknown_name, "measured", measured=axles)


def measured_loads(axles: MeasuredAxles, mean_axle_load: float) -> tuple[float, ...]:
    """Axle loads (N) of a measured train: the relative axle peaks scaled to ``mean_axle_load``
    (N, e.g. 120e3), each kept within 0.3-3x of it (a peak read next to a merged pair is not a
    load)."""
    if not (np.isfinite(mean_axle_load) and mean_axle_load > 0):
        raise config_error("mean axle load", mean_axle_load, "a positive number of N")
    rel = np.clip(np.asarray(axles.rel_loads, dtype=np.float64), 0.3, 3.0)
    rel = rel / float(np.mean(rel))
    return tuple(float(v) * float(mean_axle_load) for v in rel)


def rescaled(ident: Identification, scale: float, speed: float) -> Identification:
    """A measured train's identification with its spacing and the array's ``speed`` (m/s)
    corrected by ``scale`` (-, the campaign's matches' median: the same array measured every
    passage)."""
    if ident.measured is None or not (np.isfinite(scale) and scale > 0):
        return ident
    m, f = ident.measured, float(scale)
    axles = MeasuredAxles(tuple(float(x) * f for x in m.offsets), m.spread * f, m.rel_loads, m.n_windows)
    return Identification(ident.name, ident.how, ident.rms_m, f, axles, float(speed) * f)


def pair_resolution_m(w: FloatArray, dx: float, prominence: float, max_m: float = 8.0) -> float:
    """m, the smallest spacing at which two equal axles show as two peaks in a sensor's record:
    ``w`` (n,) its deflection under one axle at positions ``dx`` m apart (the influence line),
    ``prominence`` the axle finder's (the dip between the two peaks must reach this fraction of
    their height, e.g. 0.15). Closer axles come out as one peak at their centre. NaN when no
    spacing up to ``max_m`` separates them."""
    y = np.asarray(w, dtype=np.float64).ravel()
    if y.size < 3 or not np.isfinite(y).all() or float(np.max(y)) <= 0 or dx <= 0:
        return float("nan")
    p = int(np.argmax(y))  # the axle over the sensor
    for k in range(1, int(max_m / dx) + 1):
        s = np.zeros(y.size + k)
        s[: y.size] += y
        s[k:] += y
        top = float(np.max(s))
        mid = p + k // 2  # the pair's record is symmetric about the middle of the two axles
        a = int(np.argmax(s[: mid + 1]))  # the first axle's peak, and the second's
        b = mid + int(np.argmax(s[mid:]))
        if b > a + 1 and top - float(np.min(s[a : b + 1])) >= prominence * top:
            return k * float(dx)
    return float("nan")
