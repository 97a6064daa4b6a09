"""A void: a gap between a bearer side and the ballast (thesis §5.2.3).

On a semi-flexible long bearer the gap is spread as in Fig. 5.21, in metres
(``core/degradation.VoidSpread``: full over one 0.6 m body at the rail of that side, 0.5 mm less
over the adjacent bodies, 1 mm less over the other part's first body when the collar is inside
the void); on a rigid sleeper it becomes the stiffness reduction of
eq. 5.2, K/(1 + gap_mm). Signature: the model under-predicts the deflection of that side, the
calibrated stiffness runs to its 5 kN/mm bound, and the deflection is NOT proportional to the
axle load (a light axle first has to close the gap), so the heavy/light axle ratio falls.
"""

from __future__ import annotations

from crossover_twin.core.degradation import DegradationState, Void
from crossover_twin.core.effects.base import Effect, ParamSpec, Place, register


@register
class VoidEffect(Effect):
    name = "void"
    description = "gap under a bearer side (Fig. 5.21 on flexible bearers, eq. 5.2 on rigid ones)"
    params = (ParamSpec("gap", "m", 0.0, 0.01, (0.5e-3, 1.0e-3, 1.5e-3, 2.0e-3, 3.0e-3, 4.0e-3)),)
    linear_screen = False  # a gap closes under load: the grid search stays for the top candidates

    def places(self, layout, fmap):  # type: ignore[no-untyped-def]
        return [Place(r.line, (r.bearer,), r.side) for r in fmap.hot(under=True)]

    def state(self, place: Place, values: tuple[float, ...]) -> DegradationState:
        assert place.line is not None and place.side is not None
        return DegradationState(
            voids=tuple(Void(place.line, b, place.side, float(values[0])) for b in place.bearers)
        )
