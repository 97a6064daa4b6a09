"""The collar joining a Down long bearer to its Up partner: degraded, broken/pinned, or an
explicit stiffness (thesis §5.2.3 cases 2–3, §6.4). A weaker joint lets the Down bearer's 6ft
end deflect more (the Up track no longer props it) and, for a train on the Down line, lifts
the Up bearer less; neighbouring joints share the change."""

from __future__ import annotations

from crossover_twin.core.degradation import CONNECTION_PRESETS, ConnectionState, DegradationState
from crossover_twin.core.effects.base import Effect, ParamSpec, Place, neighbours, register

# parameter: the fraction of the rigid collar's stiffness left (1e-1 = degraded, 0 = broken)
_RIGID_KV, _RIGID_KR = CONNECTION_PRESETS["rigid"]


@register
class ConnectionEffect(Effect):
    name = "connection"
    description = "degraded, broken or pinned Down-Up bearer joint, or an explicit stiffness"
    params = (ParamSpec("stiffness_fraction", "-", 0.0, 1.0, (0.1, 0.01, 0.0), neutral=1.0),)

    def places(self, layout, fmap):  # type: ignore[no-untyped-def]
        joints = set(layout.joints())
        out: set[int] = set()
        for r in fmap.hot(under=True):
            if r.line == "down":
                out.update(b for b in neighbours(layout, "down", r.bearer, 1) if b in joints)
        return [Place("down", (b,), None) for b in sorted(out)]

    def state(self, place: Place, values: tuple[float, ...]) -> DegradationState:
        f = float(values[0])
        preset = {0.1: "degraded", 0.0: "broken"}.get(round(f, 6))
        if preset == "degraded" and CONNECTION_PRESETS["degraded"] == (f * _RIGID_KV, f * _RIGID_KR):
            return DegradationState(connections=tuple(ConnectionState(b, "degraded") for b in place.bearers))
        if preset == "broken":
            return DegradationState(connections=tuple(ConnectionState(b, "broken") for b in place.bearers))
        return DegradationState(
            connections=tuple(ConnectionState(b, None, f * _RIGID_KV, f * _RIGID_KR) for b in place.bearers)
        )
