"""DegradationState: the condition of a built track, as data.

Fields mirror the degradation YAML file (read/written by
``crossover_twin.io.degradation`` in kN/mm and mm; SI here):

* ``voids``        gap under a bearer side (m). On a semi-flexible bearer the gap is spread as
                   in thesis Fig. 5.21, IN METRES (``VoidSpread``, independent of our chain
                   mesh): the full gap over one thesis body (0.6 m, §4.4) centred on the rail
                   of that side, 0.5 mm less over the adjacent body on each side (out to 1.5
                   bodies from the rail), nothing beyond; a 6ft void on a jointed bearer whose
                   collar lies inside that extent also puts its gap less 1 mm on the first body
                   (0.6 m) of the other track's part across the collar (thesis §5, text
                   at Fig. 5.21). Each spring takes the profile's value at its own position.
                   On a rigid bearer (two springs only) it is the stiffness reduction of
                   eq. 5.2, K_eq = K / (1 + gap_mm).
* ``connections``  state of a Down–Up joint: a preset (rigid|degraded|broken|pinned) or an
                   explicit vertical (N/m) / roll (N·m/rad) stiffness.
* ``trackbed``     trackbed stiffness of one bearer side WITHOUT USP (N/m per sleeper end);
                   the USP, if any, is added in series (eq. 4.4).
* ``usp``          USP type of a bearer (none|soft|medium), replacing the layout's.
* ``welds``        weld dips (an excitation for the vehicle model; the track ignores them).

This module is data only. :func:`crossover_twin.core.track.degrade.apply_degradation` (what
:meth:`TrackModel.with_degradation` calls) rebuilds only the spring arrays and the connection part
of K, so it costs milliseconds: the calibrator calls it thousands of times.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from crossover_twin.errors import config_error

if TYPE_CHECKING:  # pragma: no cover
    from crossover_twin.core.layout import SiteLayout

SIDES = ("cess", "6ft")
LINES = ("down", "up")
USP_TYPES = ("none", "soft", "medium")

# Connection presets (§5.2.3, §6.4): (vertical N/m, roll N·m/rad). Pinned frees vertical and
# roll (it only holds gauge laterally, which this vertical+roll model does not carry), so in
# this model pinned and broken are the same joint.
CONNECTION_PRESETS: dict[str, tuple[float, float]] = {
    "rigid": (500e9, 300e6),      # 500 MN/mm, 300 MN·m/rad: the steel collar as designed
    "degraded": (50e9, 30e6),     # 50 MN/mm, 30 MN·m/rad (thesis case 3)
    "broken": (0.0, 0.0),
    "pinned": (0.0, 0.0),
}


@dataclass(frozen=True)
class VoidSpread:
    """How a void spreads over a semi-flexible bearer (thesis §5.2.3, text at Fig. 5.21), in
    metres. The thesis bearer is a chain of rigid bodies, one bushing at each body centre, one
    body under each rail, bodies at most half the track base (0.753 m) long (§4.4.2); bearer 38
    (the body layout of 38–49, where the chapter-6 voids are) has 10 bodies over its 6.0 m
    (§4.4.3), so a body is 0.6 m on average. Its void is "the gap below the rail, 0.5 mm less
    on the two adjacent bushings, and possibly an extra bushing of the other track, 1 mm less".
    Read on that body layout, the profile is a function of the lateral distance d from the
    rail: our springs (nodes or Gauss points, any chain spacing) sample it at their positions,
    so the void covers the same metres on any mesh (it converges as the chain is refined)."""

    body_length: float = 0.6  # m, thesis body (bushing spacing): bearer 38, 6.0 m in 10 bodies (§4.4.3)
    step: float = 0.5e-3  # m, gap reduction on the adjacent bodies (Fig. 5.21 text: 0.5 mm)
    cross_step: float = 1.0e-3  # m, reduction on the other track's body across the collar (1 mm)

    def same_part(self, gap: float, d: NDArray[np.float64]) -> NDArray[np.float64]:
        """Gap (m) at lateral distance ``d`` (m, ≥ 0) from the rail, on the rail's own part:
        ``gap`` for d ≤ ℓ/2, ``gap − step`` for ℓ/2 < d ≤ 3ℓ/2 (never < 0), 0 beyond."""
        h = 0.5 * self.body_length
        g = np.where(d <= h + 1e-9, gap, np.where(d <= 3.0 * h + 1e-9, gap - self.step, 0.0))
        return np.asarray(np.maximum(g, 0.0), dtype=np.float64)

    def reach(self) -> float:
        """Largest distance from the rail (m) the void covers on its own part (1.5 bodies)."""
        return 1.5 * self.body_length


VOID_SPREAD = VoidSpread()
"""The one place the Fig. 5.21 spread is defined (the calibrator's void effect uses it too)."""


@dataclass(frozen=True)
class Void:
    """A gap under one bearer side. ``gap`` (m, ≥ 0), e.g. 2.5e-3."""

    line: str
    bearer: int
    side: str
    gap: float


@dataclass(frozen=True)
class ConnectionState:
    """A Down–Up joint state: ``state`` preset name, or explicit ``kv`` (N/m, e.g. 5e10) and
    ``kr`` (N·m/rad, e.g. 3e7). Explicit values win over the preset."""

    bearer: int
    state: str | None = None
    kv: float | None = None
    kr: float | None = None

    def stiffness(self) -> tuple[float, float]:
        kv, kr = CONNECTION_PRESETS[self.state] if self.state else (math.nan, math.nan)
        kv = self.kv if self.kv is not None else kv
        kr = self.kr if self.kr is not None else kr
        return float(kv), float(kr)


@dataclass(frozen=True)
class TrackbedStiffness:
    """Trackbed stiffness of one bearer side without USP, ``k`` (N/m per sleeper end, e.g. 4e7)."""

    line: str
    bearer: int
    side: str
    k: float


@dataclass(frozen=True)
class UspState:
    """USP of a bearer: ``type`` none|soft|medium."""

    line: str
    bearer: int
    type: str


@dataclass(frozen=True)
class WeldDip:
    """A weld dip on a rail: ``rail`` cess|6ft of ``line``; ``x`` (m) centre along the Down
    line; ``depth`` (m, e.g. 0.5e-3, positive = dip downwards); ``length`` (m, e.g. 1.0)."""

    line: str
    rail: str
    x: float
    depth: float
    length: float


@dataclass(frozen=True)
class DegradationState:
    """The whole degradation state (empty = as designed)."""

    voids: tuple[Void, ...] = ()
    connections: tuple[ConnectionState, ...] = ()
    trackbed: tuple[TrackbedStiffness, ...] = ()
    usp: tuple[UspState, ...] = ()
    welds: tuple[WeldDip, ...] = ()
    source: str | None = field(default=None, compare=False)

    def merged(self, other: DegradationState) -> DegradationState:
        """This state with ``other``'s entries appended (later entries win)."""
        return DegradationState(self.voids + other.voids, self.connections + other.connections,
                                self.trackbed + other.trackbed, self.usp + other.usp,
                                self.welds + other.welds, self.source)

    def validate(self, layout: SiteLayout) -> None:
        """Raise a one-line ConfigError for anything that does not fit ``layout``."""
        src = self.source or "degradation"

        def bearer_ok(kind: str, i: int, line: str, bearer: int) -> None:
            if line not in LINES:
                raise config_error(f"{kind}[{i}].line", line, "one of down, up", src)
            if not layout.has_bearer(line, bearer):
                allowed = f"a {line} bearer of site {layout.name!r} ({layout.bearer_range(line)})"
                raise config_error(f"{kind}[{i}].bearer", bearer, allowed, src)

        def side_ok(kind: str, i: int, side: str) -> None:
            if side not in SIDES:
                raise config_error(f"{kind}[{i}].side", side, "one of cess, 6ft", src)

        def positive(kind: str, i: int, name: str, v: float, allow_zero: bool = True, hi: float = math.inf,
                     unit_scale: float = 1.0, unit: str = "") -> None:
            ok = math.isfinite(v) and (v >= 0 if allow_zero else v > 0) and v <= hi
            if not ok:
                rng = f"{'≥' if allow_zero else '>'} 0"
                if math.isfinite(hi):
                    rng += f" and ≤ {hi * unit_scale:g}"
                raise config_error(f"{kind}[{i}].{name}", v * unit_scale, f"finite, {rng}{unit}", src)

        for i, v in enumerate(self.voids):
            bearer_ok("voids", i, v.line, v.bearer)
            side_ok("voids", i, v.side)
            positive("voids", i, "gap_mm", v.gap, hi=0.05, unit_scale=1e3, unit=" mm")
        for i, c in enumerate(self.connections):
            if not layout.has_joint(c.bearer):
                raise config_error(f"connections[{i}].bearer", c.bearer,
                                   f"a jointed bearer ({layout.joint_range()})", src)
            if c.state is not None and c.state not in CONNECTION_PRESETS:
                allowed = "one of " + ", ".join(CONNECTION_PRESETS)
                raise config_error(f"connections[{i}].state", c.state, allowed, src)
            if c.state is None and (c.kv is None or c.kr is None):
                raise config_error(f"connections[{i}]", "missing stiffness",
                                   "a state, or both vertical_MN_per_mm and roll_MNm_per_rad", src)
            if c.kv is not None:
                positive("connections", i, "vertical_MN_per_mm", c.kv, unit_scale=1e-9)
            if c.kr is not None:
                positive("connections", i, "roll_MNm_per_rad", c.kr, unit_scale=1e-6)
        for i, t in enumerate(self.trackbed):
            bearer_ok("trackbed", i, t.line, t.bearer)
            side_ok("trackbed", i, t.side)
            positive("trackbed", i, "k_kN_per_mm", t.k, allow_zero=False, hi=1e10, unit_scale=1e-6)
        for i, u in enumerate(self.usp):
            bearer_ok("usp", i, u.line, u.bearer)
            if u.type not in USP_TYPES:
                raise config_error(f"usp[{i}].type", u.type, "one of none, soft, medium", src)
        for i, w in enumerate(self.welds):
            if w.line not in LINES:
                raise config_error(f"welds[{i}].line", w.line, "one of down, up", src)
            side_ok("welds", i, w.rail)
            lo, hi = layout.x_range(w.line)
            if not (math.isfinite(w.x) and lo <= w.x <= hi):
                allowed = f"within the {w.line} line, {lo:.2f} to {hi:.2f} m"
                raise config_error(f"welds[{i}].x_m", w.x, allowed, src)
            positive("welds", i, "depth_mm", w.depth, hi=0.02, unit_scale=1e3, unit=" mm")
            positive("welds", i, "length_m", w.length, allow_zero=False, hi=20.0)
