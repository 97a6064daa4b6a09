"""Where the bearer sensors are, and the displacement a sensor sees on its bearer.

A :class:`SensorSpec` is one logger glued to one bearer; a :class:`SensorLayout` is the
campaign (the content of ``sensors.yaml`` in a site bag, DESIGN §6). Frames: ``x`` runs along
the Down line in the direction of travel; ``y`` is the lateral offset from the Down-line
centreline, positive towards the 6ft (towards the Up line). Vertical displacement is positive
downwards (see :mod:`crossover_twin.core`).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline

from crossover_twin.errors import ConfigError, config_error, shown

LINES = ("down", "up")
SIDES = ("cess", "6ft")
KINDS = ("mems", "geophone")
#: A sensor id becomes a ROS topic token and a file-name part: letters, digits, underscore.
SENSOR_ID_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,63}$")


def seat_sensor_id(line: str, bearer: int, side: str) -> str:
    """The id of the sensor under the (line, bearer, side) rail seat: ``D045_6ft``,
    ``Um020_cess`` for bearer −20 (ids must match :data:`SENSOR_ID_RE`, so no minus sign)."""
    sign = "" if bearer >= 0 else "m"
    return f"{line[0].upper()}{sign}{abs(bearer):03d}_{side}"


@dataclass(frozen=True)
class SensorSpec:
    """One bearer sensor of a campaign."""

    sensor_id: str
    """Unique id, also the topic token ``/site/sensors/<id>/imu``, e.g. ``"D045_6ft"``."""
    line: str
    """Track the bearer belongs to: ``"down"`` or ``"up"``."""
    bearer: int
    """Bearer number on that line (Down 1–117 as in the site's second campaign), e.g. 45."""
    side: str
    """``"cess"`` or ``"6ft"`` end of the bearer."""
    lateral_offset_m: float
    """y of the sensor from the Down-line centreline [m], + towards the 6ft; e.g. -1.05 (Down cess)."""
    sample_rate_hz: float = 400.0
    """Output data rate [Hz]: 400 for the X16/ADXL345 loggers, 500 for the geophone system."""
    range_g: float = 2.0
    """Full-scale range [g] (±2/4/8/16 for the ADXL345); data at the limit are saturated."""
    kind: str = "mems"
    """``"mems"`` (acceleration, ``sensor_msgs/Imu``) or ``"geophone"`` (velocity)."""
    x_m: float | None = None
    """Chainage of the bearer centreline along the Down line [m], + in the direction of travel;
    e.g. 29.4. Needed for the train speed from the array; ``None`` when unknown."""

    def __post_init__(self) -> None:
        if not SENSOR_ID_RE.match(self.sensor_id):
            raise ConfigError(
                f"sensor_id = {shown(self.sensor_id)} is not allowed (allowed: a letter then "
                "letters, digits or '_', at most 64 characters)"
            )
        if self.line not in LINES:
            raise ConfigError(
                f"{self.sensor_id}: line = {shown(self.line)} is not allowed (allowed: down, up)"
            )
        if self.side not in SIDES:
            raise ConfigError(
                f"{self.sensor_id}: side = {shown(self.side)} is not allowed (allowed: cess, 6ft)"
            )
        if self.kind not in KINDS:
            raise ConfigError(
                f"{self.sensor_id}: kind = {shown(self.kind)} is not allowed (allowed: mems, geophone)"
            )
        if not (np.isfinite(self.lateral_offset_m) and abs(self.lateral_offset_m) < 20.0):
            raise ConfigError(
                f"{self.sensor_id}: lateral_offset_m = {shown(self.lateral_offset_m)} is not allowed "
                "(allowed: finite, |y| < 20 m)"
            )
        if not (np.isfinite(self.sample_rate_hz) and 50.0 <= self.sample_rate_hz <= 10000.0):
            raise ConfigError(
                f"{self.sensor_id}: sample_rate_hz = {shown(self.sample_rate_hz)} is not allowed "
                "(allowed: 50 to 10000 Hz)"
            )
        if not (np.isfinite(self.range_g) and 0.5 <= self.range_g <= 200.0):
            raise ConfigError(
                f"{self.sensor_id}: range_g = {shown(self.range_g)} is not allowed (allowed: 0.5 to 200 g)"
            )
        if self.x_m is not None and not (np.isfinite(self.x_m) and abs(self.x_m) < 1e5):
            raise ConfigError(
                f"{self.sensor_id}: x_m = {shown(self.x_m)} is not allowed (allowed: finite, |x| < 1e5 m)"
            )


@dataclass(frozen=True)
class SensorLayout:
    """The sensors of a campaign, in a stable order (as listed)."""

    sensors: tuple[SensorSpec, ...]
    _by_id: dict[str, SensorSpec] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        by_id: dict[str, SensorSpec] = {}
        for s in self.sensors:
            if s.sensor_id in by_id:
                raise ConfigError(
                    f"sensor_id = {shown(s.sensor_id)} is not allowed (allowed: unique ids; it appears twice)"
                )
            by_id[s.sensor_id] = s
        object.__setattr__(self, "_by_id", by_id)

    @classmethod
    def of(cls, sensors: Iterable[SensorSpec]) -> SensorLayout:
        return cls(tuple(sensors))

    def __iter__(self) -> Iterator[SensorSpec]:
        return iter(self.sensors)

    def __len__(self) -> int:
        return len(self.sensors)

    def __contains__(self, sensor_id: object) -> bool:
        return sensor_id in self._by_id

    def __getitem__(self, sensor_id: str) -> SensorSpec:
        return self._by_id[sensor_id]

    @property
    def ids(self) -> list[str]:
        return [s.sensor_id for s in self.sensors]


def displacement_at_offset(
    seat_w: NDArray[np.float64], seat_y: NDArray[np.float64], y: float, flexible: bool
) -> NDArray[np.float64]:
    """Vertical displacement history at lateral offset ``y`` on a bearer.

    ``seat_w``: shape (n_t, n_seats), displacement under each rail seat [m, + down];
    ``seat_y``: shape (n_seats,), lateral offsets of those seats [m] (strictly increasing after
    sorting); ``y``: the sensor offset [m]. Returns shape (n_t,).

    * rigid bearer (vertical + roll): the bearer stays straight, so ``w(y)`` is the
      least-squares line through the seats (exact for two seats), extrapolated to the ends;
    * flexible (semi-flexible long bearer): a natural cubic spline through the seats (the
      bending shape of a beam loaded at the seats), continued as a straight line with the end
      slope beyond the outer seats (an unloaded overhang carries no moment).
    """
    seat_w = np.atleast_2d(np.asarray(seat_w, dtype=np.float64))
    seat_y = np.asarray(seat_y, dtype=np.float64)
    if seat_w.shape[1] != seat_y.size or seat_y.size < 1:
        raise ValueError(f"seat_w has {seat_w.shape[1]} seats but seat_y has {seat_y.size}")
    order = np.argsort(seat_y)
    ys, ws = seat_y[order], seat_w[:, order]
    if ys.size > 1 and np.any(np.diff(ys) <= 0.0):
        raise config_error("seat offsets", seat_y, "distinct lateral offsets")
    if ys.size == 1:
        return ws[:, 0].copy()
    if not flexible or ys.size == 2:
        yc = ys - ys.mean()
        slope = ws @ yc / float(yc @ yc)
        return ws.mean(axis=1) + slope * (y - ys.mean())
    spline = CubicSpline(ys, ws, axis=1, bc_type="natural")
    if ys[0] <= y <= ys[-1]:
        return np.asarray(spline(y), dtype=np.float64)
    end = ys[0] if y < ys[0] else ys[-1]
    return np.asarray(spline(end) + spline(end, 1) * (y - end), dtype=np.float64)
