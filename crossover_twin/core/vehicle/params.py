"""Vehicle parameters: one frozen dataclass per vehicle type, defaults in one place.

The defaults of :class:`VehicleParams` are the Manchester benchmark passenger vehicle
(Iwnicki, *The Manchester benchmarks for rail vehicle simulation*, Vehicle System Dynamics
30 (1998)). Check of the masses against the thesis (§3.2.1): the sprung mass carried by one
axle is (32 000 + 2·2615) / 4 = 9307.5 kg, i.e. 91.307 kN — exactly the "full axle load"
the thesis applies to its single wheelset. ``config/vehicles.yaml`` overrides these defaults
for the other vehicles; ``crossover_twin.io.vehicles`` validates the file once.

Frames: x along the track in the direction of travel, y lateral positive towards the 6ft,
w vertical positive downwards (right-handed x-y-w). Pitch θ is a right-hand rotation about y
(positive = nose up), roll φ about x (positive = 6ft side down). A point at longitudinal
offset ``s`` ahead of a body's centre and lateral offset ``y`` moves by ``w - s·θ + y·φ``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Protocol

from crossover_twin.errors import config_error

GRAVITY = 9.81
"""Gravitational acceleration used throughout the vehicle model [m/s²] (thesis value)."""


@dataclass(frozen=True)
class VehicleParams:
    """A rigid-body vehicle: car body, two bogies, four wheelsets (``kind='car'``), or a single
    wheelset under an applied vertical load (``kind='wheelset'``, thesis §3.2.1)."""

    name: str = "manchester"
    """Vehicle type name as in config/vehicles.yaml, e.g. ``manchester``."""
    kind: str = "car"
    """``car`` (body + 2 bogies + 4 wheelsets) or ``wheelset`` (one wheelset, applied load)."""
    length_m: float = 24.0
    """Length over buffers [m], used only to place vehicles in a consist; e.g. 24 m."""

    body_mass_kg: float = 32_000.0
    """Car body mass [kg]; Manchester 32 000 kg."""
    body_pitch_inertia_kgm2: float = 1.97e6
    """Car body pitch inertia about its centre of mass [kg·m²]; Manchester 1.97e6."""
    body_roll_inertia_kgm2: float = 5.68e4
    """Car body roll inertia [kg·m²]; Manchester 5.68e4."""

    bogie_mass_kg: float = 2615.0
    """Bogie frame mass [kg]; Manchester 2615 kg."""
    bogie_pitch_inertia_kgm2: float = 1476.0
    """Bogie frame pitch inertia [kg·m²]; Manchester 1476."""
    bogie_roll_inertia_kgm2: float = 1722.0
    """Bogie frame roll inertia [kg·m²]; Manchester 1722."""

    wheelset_mass_kg: float = 1813.0
    """Wheelset mass [kg] (unsprung); Manchester 1813 kg."""
    wheelset_roll_inertia_kgm2: float = 1120.0
    """Wheelset roll inertia [kg·m²]; Manchester 1120."""

    semi_bogie_spacing_m: float = 9.5
    """Half the distance between bogie centres [m]; Manchester 19 m / 2."""
    semi_wheelbase_m: float = 1.28
    """Half the bogie wheelbase [m]; Manchester 2.56 m / 2."""

    primary_k_N_per_m: float = 1.22e6
    """Primary vertical stiffness per axlebox [N/m]; Manchester 1.22 MN/m."""
    primary_c_Ns_per_m: float = 4.0e3
    """Primary vertical damping per axlebox [N·s/m]; Manchester 4 kN·s/m."""
    primary_semi_lateral_m: float = 1.0
    """Lateral half-spacing of the primary springs [m]; Manchester 1.0 m."""

    secondary_k_N_per_m: float = 4.3e5
    """Secondary vertical stiffness per side [N/m]; Manchester 0.43 MN/m."""
    secondary_c_Ns_per_m: float = 2.0e4
    """Secondary vertical damping per side [N·s/m]; Manchester 20 kN·s/m."""
    secondary_semi_lateral_m: float = 1.0
    """Lateral half-spacing of the secondary springs [m]; Manchester 1.0 m."""

    wheel_radius_m: float = 0.46
    """Nominal rolling radius [m]; Manchester 0.46 m. Used for the Hertz constant."""
    contact_semi_lateral_m: float = 0.75
    """Lateral half-distance between the two wheel–rail contact points [m]; 0.75 m for
    standard gauge (1.435 m + head width)."""

    applied_load_N: float = 0.0
    """Constant vertical force on the wheelset centre [N], positive down; ``wheelset`` kind
    only: 91 307 N in thesis §3.2.1."""

    def total_mass_kg(self) -> float:
        """Mass of the whole vehicle [kg] (excludes ``applied_load_N``)."""
        if self.kind == "wheelset":
            return self.wheelset_mass_kg
        return self.body_mass_kg + 2 * self.bogie_mass_kg + 4 * self.wheelset_mass_kg

    def n_axles(self) -> int:
        return 1 if self.kind == "wheelset" else 4

    def static_wheel_load_N(self) -> float:
        """Nominal static load per wheel on level rigid track [N]."""
        return (self.total_mass_kg() * GRAVITY + self.applied_load_N) / (2 * self.n_axles())


@dataclass(frozen=True)
class Consist:
    """A train: vehicles in running order (front first), coupled without coupler dynamics."""

    name: str
    """Consist name as in config/vehicles.yaml, e.g. ``intercity``."""
    vehicles: tuple[VehicleParams, ...] = field(default_factory=tuple)
    """Vehicles front to back."""

    def length_m(self) -> float:
        """Train length over buffers [m]."""
        return float(sum(v.length_m for v in self.vehicles))


class AxleLoads(Protocol):
    """A named train of static axle loads [N], front first (e.g. the calibrator's AxleTrain)."""

    @property
    def name(self) -> str: ...
    @property
    def axle_loads(self) -> tuple[float, ...]: ...


def consist_for(train: AxleLoads, consist: Consist, load_factor: float = 1.0,
                g: float = GRAVITY) -> Consist:
    """``consist`` with each vehicle's body mass set so its 4 static axle loads sum to those
    of ``train``'s matching 4 axles times ``load_factor`` (the payload rides on the body)."""
    n = len(consist.vehicles)
    if len(train.axle_loads) != 4 * n:
        raise config_error(f"train {train.name!r} axles", len(train.axle_loads),
                           f"{4 * n}, 4 axles each for the {n} vehicles of consist {consist.name!r}")
    out = []
    for i, v in enumerate(consist.vehicles):
        total = load_factor * sum(train.axle_loads[4 * i : 4 * i + 4]) / g
        body = total - 2.0 * v.bogie_mass_kg - 4.0 * v.wheelset_mass_kg
        if body <= 0.0:
            raise config_error(f"train {train.name!r} axle loads of vehicle {i} ({v.name})",
                               f"{load_factor * sum(train.axle_loads[4 * i : 4 * i + 4]):.0f} N",
                               "more than the vehicle's bogie and wheelset weight")
        out.append(replace(v, body_mass_kg=body))
    return Consist(consist.name, tuple(out))
