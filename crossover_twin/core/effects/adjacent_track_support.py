"""Softer support under the adjacent (Up) track of the joined long bearers (thesis eq. 5.4):
K_reduced = K / (1 + r), r the relative extra deflection wanted. Through the collars, a soft Up
side lets the Down 6ft ends deflect more over a stretch of several bearers (a broad, smooth
under-prediction on the 6ft, unlike a void's local one); with Up trains measured, the Up
sensors of the stretch deflect more themselves.

Where it may apply: (a) a run of joined bearers where the calibrated Up stiffness map (what the
baseline absorbed, :attr:`FailureMap.stiffness`) is more than ``SOFT_FRACTION`` below the sound
Up bed (the map's upper quartile), as the run itself, one bearer shorter at each end and one
longer; (b) blocks of ±3 joints around a Down 6ft under-prediction at a joint. The effect is a
STEP in the bed (its edges are sharp), which a smoothness-regularised stiffness map can only
approximate by a ramp (over-predicting just outside the zone, under-predicting just inside).
"""

from __future__ import annotations

import math

import numpy as np

from crossover_twin.core.degradation import DegradationState, TrackbedStiffness
from crossover_twin.core.effects.base import Effect, ParamSpec, Place, register

SOFT_FRACTION = 0.3
"""-: a joined Up bearer whose calibrated bed (geometric mean of both sides) is more than this
fraction below the sound Up bed counts as soft (0.3: twice the 15 % neighbour spread of the
smoothness prior, SMOOTH_SIGMA, in ln k: ln 0.7 = -0.36)."""


def soft_runs(layout, fmap, line: str = "up") -> list[tuple[int, ...]]:  # type: ignore[no-untyped-def]
    """Runs (consecutive in the joint list) of joined bearers whose calibrated bed on ``line``
    is softer than (1 - SOFT_FRACTION) × the line's upper-quartile bed."""
    joints = layout.joints()
    kmap = fmap.stiffness_of(line)
    kb: dict[int, float] = {}
    for b in joints:
        ks = [kmap[(b, s)] for s in ("cess", "6ft") if (b, s) in kmap]
        if ks:
            kb[b] = math.exp(float(np.mean(np.log(ks))))
    if len(kb) < 4:
        return []
    ref = float(np.quantile(list(kb.values()), 0.75))
    soft = [b for b in joints if b in kb and kb[b] < (1.0 - SOFT_FRACTION) * ref]
    runs: list[list[int]] = []
    for b in soft:
        if runs and joints.index(b) == joints.index(runs[-1][-1]) + 1:
            runs[-1].append(b)
        else:
            runs.append([b])
    return [tuple(r) for r in runs if len(r) >= 2]


@register
class AdjacentTrackSupport(Effect):
    name = "adjacent_track_support"
    description = "Up-line trackbed of the joined bearers softened by K/(1 + r) (eq. 5.4)"
    params = (ParamSpec("r", "-", 0.0, 20.0, (1.0, 3.0, 7.0)),)
    k_ref = 40e6  # N/m per sleeper end: the layout value the softening applies to

    def places(self, layout, fmap):  # type: ignore[no-untyped-def]
        joints = layout.joints()
        out: list[Place] = []
        for run in soft_runs(layout, fmap, "up"):
            i0, i1 = joints.index(run[0]), joints.index(run[-1])
            for a, b in ((i0, i1), (i0 + 1, i1 - 1), (i0 - 1, i1 + 1)):
                a, b = max(a, 0), min(b, len(joints) - 1)
                if b - a >= 1:
                    out.append(Place("up", tuple(joints[a : b + 1]), None))
        hot = sorted(
            {
                r.bearer
                for r in fmap.hot(under=True)
                if r.line == "down" and r.side == "6ft" and r.bearer in joints
            }
        )
        for h in hot:
            block = tuple(b for b in joints if h - 3 <= b <= h + 3)
            if block:
                out.append(Place("up", block, None))
        return list(dict.fromkeys(out))

    def state(self, place: Place, values: tuple[float, ...]) -> DegradationState:
        r = float(values[0])
        assert place.line is not None
        return DegradationState(
            trackbed=tuple(
                TrackbedStiffness(place.line, b, s, self.k_ref / (1.0 + r))
                for b in place.bearers
                for s in ("cess", "6ft")
            )
        )
