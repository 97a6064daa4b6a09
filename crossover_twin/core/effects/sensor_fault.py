"""Sensor faults — data effects, not physics: a swapped side (cess and 6ft loggers exchanged),
a dead sensor (no motion), a noisy or saturated one. A swap shows as opposite residuals on the
two sides of one bearer that vanish when the two records are exchanged; a dead/noisy/saturated
sensor as one isolated outlier, a large spread over passages, or quality flags. The fix edits
the measurements (exchange, or exclude the sensor) and changes no model parameter."""

from __future__ import annotations

from typing import TYPE_CHECKING

from crossover_twin.core.effects.base import Effect, Place, register

if TYPE_CHECKING:
    from crossover_twin.core.calibration.data import Measurements


@register
class SensorFaultEffect(Effect):
    name = "sensor_fault"
    description = "swapped side, dead, noisy or saturated sensor (edits the data)"
    params = ()
    data_effect = True

    def places(self, layout, fmap):  # type: ignore[no-untyped-def]
        out = []
        rows = {(r.line, r.bearer, r.side): r for r in fmap.rows}
        for (line, b, side), r in rows.items():
            if side != "cess":
                continue
            o = rows.get((line, b, "6ft"))
            if o is not None and r.z * o.z < -4.0:
                out.append(Place(line, (b,), None, "swap"))
        for r in fmap.rows:
            if r.flagged or r.spread_rel > 0.25 or abs(r.z) > 4.0:
                out.append(Place(r.line, (r.bearer,), r.side, "exclude"))
        return out

    def edit_measurements(self, meas: Measurements, place: Place, values: tuple[float, ...]) -> Measurements:
        assert place.line is not None
        if place.detail == "swap":
            return meas.swapped(place.line, place.bearers[0])
        i = meas.index(place.line, place.bearers[0], str(place.side))
        return meas.without(meas.sensors[i].sensor_id)
