"""Assembly of the linear rigid-body train model (vertical, pitch, roll).

Degrees of freedom per car (kind ``car``), in this order::

    body  (w, θ, φ)   bogie 1 (w, θ, φ)   bogie 2 (w, θ, φ)   wheelset 1..4 (w, φ)

17 DOF per car; a ``wheelset`` vehicle has 2 DOF (w, φ). Bogie 1 and wheelset 1 are at the
front (larger x). Frames and signs are those of :mod:`crossover_twin.core.vehicle.params`.
Every suspension element is a vertical spring–damper between a point of an upper body and a
point of a lower body; its compression ``q = w_lower_point - w_upper_point`` is ``g·u`` for a
constant gradient ``g``, so it adds ``k g gᵀ`` to K and ``c g gᵀ`` to C.

The wheel–rail contact is not part of these matrices: each wheel exposes its gradient
``wheel_g[i]`` (wheel displacement = ``wheel_g[i] @ u``) for the coupled solver.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crossover_twin.core.laws import hertz_array, hertz_compression_array
from crossover_twin.core.vehicle.params import GRAVITY, Consist
from crossover_twin.errors import SolverError, config_error

SIDE_CESS = 0
"""Wheel on the cess-side rail (y < 0)."""
SIDE_6FT = 1
"""Wheel on the 6ft-side rail (y > 0)."""


@dataclass(frozen=True)
class TrainModel:
    """Linear matrices and wheel geometry of a consist. Arrays are float64, SI units."""

    consist: Consist
    M: NDArray[np.float64]
    """Mass matrix (n, n) [kg, kg·m²] (diagonal)."""
    K: NDArray[np.float64]
    """Suspension stiffness matrix (n, n) [N/m, N·m/rad]."""
    C: NDArray[np.float64]
    """Suspension damping matrix (n, n) [N·s/m]."""
    f_gravity: NDArray[np.float64]
    """Gravity and applied loads (n,) [N], positive down."""
    wheel_g: NDArray[np.float64]
    """(n_wheels, n): wheel contact-point displacement = wheel_g @ u [m, down]."""
    wheel_offset_m: NDArray[np.float64]
    """(n_wheels,): distance of each wheel behind the front of the train [m], ≥ 0."""
    wheel_side: NDArray[np.int64]
    """(n_wheels,): SIDE_CESS or SIDE_6FT."""
    wheel_vehicle: NDArray[np.int64]
    """(n_wheels,): index of the vehicle in the consist."""
    wheel_axle: NDArray[np.int64]
    """(n_wheels,): axle number within its vehicle, 1 = front."""
    wheel_radius_m: NDArray[np.float64]
    """(n_wheels,): rolling radius [m], for the Hertz constant."""
    dof_labels: tuple[str, ...]
    """Human-readable DOF names, e.g. ``v0.body.w``."""

    @property
    def n_dof(self) -> int:
        return int(self.M.shape[0])

    @property
    def n_wheels(self) -> int:
        return int(self.wheel_g.shape[0])

    def wheel_labels(self) -> list[str]:
        """Labels such as ``v0.a1.cess`` (vehicle 0, axle 1, cess wheel)."""
        side = ("cess", "6ft")
        return [f"v{v}.a{a}.{side[s]}" for v, a, s in
                zip(self.wheel_vehicle, self.wheel_axle, self.wheel_side, strict=True)]

    def unsprung_mass_per_wheel_kg(self) -> NDArray[np.float64]:
        """Half the wheelset mass for each wheel [kg] (Jenkins' M_u)."""
        out = np.empty(self.n_wheels)
        for i, v in enumerate(self.wheel_vehicle):
            out[i] = 0.5 * self.consist.vehicles[int(v)].wheelset_mass_kg
        return out


def _point(n: int, w: int, th: int | None, ph: int | None, s: float, y: float) -> NDArray[np.float64]:
    """Gradient of the displacement of point (s, y) of a body whose DOFs are w, θ, φ."""
    g = np.zeros(n)
    g[w] = 1.0
    if th is not None:
        g[th] = -s
    if ph is not None:
        g[ph] = y
    return g


def build_train(consist: Consist) -> TrainModel:
    """Assemble M, K, C, gravity and wheel gradients of ``consist`` (front vehicle first)."""
    if not consist.vehicles:
        raise config_error(f"consist {consist.name!r} vehicles", (), "at least one vehicle")
    sizes = [2 if v.kind == "wheelset" else 17 for v in consist.vehicles]
    n = int(sum(sizes))
    M = np.zeros((n, n))
    K = np.zeros((n, n))
    C = np.zeros((n, n))
    f = np.zeros(n)
    labels: list[str] = []
    wg: list[NDArray[np.float64]] = []
    woff: list[float] = []
    wside: list[int] = []
    wveh: list[int] = []
    waxle: list[int] = []
    wrad: list[float] = []

    def spring(g: NDArray[np.float64], k: float, c: float) -> None:
        K[:] += k * np.outer(g, g)
        C[:] += c * np.outer(g, g)

    base = 0
    front = 0.0  # distance of this vehicle's front behind the train front [m]
    for iv, v in enumerate(consist.vehicles):
        centre = front + 0.5 * v.length_m
        if v.kind == "wheelset":
            w, ph = base, base + 1
            M[w, w] = v.wheelset_mass_kg
            M[ph, ph] = v.wheelset_roll_inertia_kgm2
            f[w] = v.wheelset_mass_kg * GRAVITY + v.applied_load_N
            labels += [f"v{iv}.ws1.w", f"v{iv}.ws1.phi"]
            for side, y in ((0, -v.contact_semi_lateral_m), (1, v.contact_semi_lateral_m)):
                wg.append(_point(n, w, None, ph, 0.0, y))
                woff.append(centre)
                wside.append(side)
                wveh.append(iv)
                waxle.append(1)
                wrad.append(v.wheel_radius_m)
        else:
            body = (base, base + 1, base + 2)
            bogies = [(base + 3, base + 4, base + 5), (base + 6, base + 7, base + 8)]
            wsets = [(base + 9 + 2 * j, base + 10 + 2 * j) for j in range(4)]
            M[body[0], body[0]] = v.body_mass_kg
            M[body[1], body[1]] = v.body_pitch_inertia_kgm2
            M[body[2], body[2]] = v.body_roll_inertia_kgm2
            f[body[0]] = v.body_mass_kg * GRAVITY
            labels += [f"v{iv}.body.{q}" for q in ("w", "theta", "phi")]
            for ib, bg in enumerate(bogies):
                M[bg[0], bg[0]] = v.bogie_mass_kg
                M[bg[1], bg[1]] = v.bogie_pitch_inertia_kgm2
                M[bg[2], bg[2]] = v.bogie_roll_inertia_kgm2
                f[bg[0]] = v.bogie_mass_kg * GRAVITY
                labels += [f"v{iv}.bogie{ib + 1}.{q}" for q in ("w", "theta", "phi")]
            for j, ws in enumerate(wsets):
                M[ws[0], ws[0]] = v.wheelset_mass_kg
                M[ws[1], ws[1]] = v.wheelset_roll_inertia_kgm2
                f[ws[0]] = v.wheelset_mass_kg * GRAVITY
                labels += [f"v{iv}.ws{j + 1}.w", f"v{iv}.ws{j + 1}.phi"]
            # secondary: body point above each bogie centre, each side
            for ib, bg in enumerate(bogies):
                s_b = v.semi_bogie_spacing_m * (1.0 if ib == 0 else -1.0)
                for y in (-v.secondary_semi_lateral_m, v.secondary_semi_lateral_m):
                    g = _point(n, bg[0], bg[1], bg[2], 0.0, y) - _point(n, *body, s_b, y)
                    spring(g, v.secondary_k_N_per_m, v.secondary_c_Ns_per_m)
                # primary: bogie point above each axlebox
                for jw in range(2):
                    s_w = v.semi_wheelbase_m * (1.0 if jw == 0 else -1.0)
                    ws = wsets[2 * ib + jw]
                    for y in (-v.primary_semi_lateral_m, v.primary_semi_lateral_m):
                        g = _point(n, ws[0], None, ws[1], 0.0, y) - _point(n, *bg, s_w, y)
                        spring(g, v.primary_k_N_per_m, v.primary_c_Ns_per_m)
                    for side, y in ((0, -v.contact_semi_lateral_m), (1, v.contact_semi_lateral_m)):
                        wg.append(_point(n, ws[0], None, ws[1], 0.0, y))
                        woff.append(centre - s_b - s_w)
                        wside.append(side)
                        wveh.append(iv)
                        waxle.append(2 * ib + jw + 1)
                        wrad.append(v.wheel_radius_m)
        base += sizes[iv]
        front += v.length_m
    return TrainModel(
        consist=consist, M=M, K=K, C=C, f_gravity=f, wheel_g=np.array(wg),
        wheel_offset_m=np.array(woff), wheel_side=np.array(wside, dtype=np.int64),
        wheel_vehicle=np.array(wveh, dtype=np.int64), wheel_axle=np.array(waxle, dtype=np.int64),
        wheel_radius_m=np.array(wrad), dof_labels=tuple(labels))


def static_on_rigid_rails(train: TrainModel, c_h: NDArray[np.float64] | float,
                          tol: float = 1e-9, max_iter: int = 60) -> NDArray[np.float64]:
    """Static equilibrium of the train standing on level rigid rails with Hertz contacts.

    Solves ``K u + Σ_i g_i P_i = f`` by Newton, ``P_i`` the Hertz law
    (:func:`crossover_twin.core.laws.hertz`).
    Returns the displacement (n,) [m, down]; contact forces follow from the contact law.
    """
    n = train.n_dof
    ch = np.broadcast_to(np.asarray(c_h, dtype=float), (train.n_wheels,))
    G = train.wheel_g
    # start: every wheel compressed by its nominal share, bodies floating on the suspension
    u = np.zeros(n)
    share = float(train.f_gravity.sum()) / train.n_wheels
    ch = np.ascontiguousarray(ch, dtype=np.float64)
    d0 = hertz_compression_array(np.full(train.n_wheels, share), ch)
    kc = hertz_array(d0, ch)[1]
    A = train.K + G.T @ (kc[:, None] * G)
    u = np.asarray(np.linalg.solve(A, train.f_gravity), dtype=np.float64)
    for _ in range(max_iter):
        P, dP = hertz_array(np.ascontiguousarray(G @ u), ch)
        r = train.f_gravity - train.K @ u - G.T @ P
        kt = dP + 1e-3 * float(np.mean(kc))
        du = np.linalg.solve(train.K + G.T @ (kt[:, None] * G), r)
        u += du
        if np.max(np.abs(du)) < tol * max(1e-6, float(np.max(np.abs(u)))):
            return u
    raise SolverError("static equilibrium of the train on rigid rails did not converge")
