"""Apply a :class:`~crossover_twin.core.degradation.DegradationState` to an assembled track.

``core/degradation.py`` holds the condition as data; this module turns it into the springs and
joints of a :class:`~crossover_twin.core.track.model.TrackModel` without re-meshing: per spring
the trackbed stiffness in series with its USP (eq. 4.4), eq. 5.2 for a void under a rigid
bearer, the Fig. 5.21 spread of a void over a semi-flexible bearer (gaps, tensionless), the
Kelvin damping of the result, and the joint stiffnesses. The laws are those of
:mod:`crossover_twin.core.laws`.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from crossover_twin.core.degradation import VOID_SPREAD, DegradationState, VoidSpread
from crossover_twin.core.laws import kelvin_damping_array, series_stiffness_array, voided_stiffness_array

if TYPE_CHECKING:
    from crossover_twin.core.layout import SiteLayout
    from crossover_twin.core.track.model import SupportBasis, TrackModel

FloatArray = NDArray[np.float64]


def support_arrays(
    layout: SiteLayout,
    k_side: FloatArray,
    usp: NDArray[np.str_],
    basis: SupportBasis,
    rigid_void: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """Spring k (N/m), c (N·s/m) and tensionless flags from side stiffnesses and USP types."""
    p = layout.params
    k_usp = np.array([p.usp_k(str(u)) for u in usp], dtype=np.float64)
    k_eq = series_stiffness_array(np.ascontiguousarray(k_side, dtype=np.float64), k_usp)
    if rigid_void is not None:
        k_eq = voided_stiffness_array(k_eq, np.ascontiguousarray(rigid_void, dtype=np.float64))
    k = basis.frac * k_eq
    c = kelvin_damping_array(k, p.trackbed_loss, p.f_damping)
    return k, c, basis.tensionless.copy()



def apply_degradation(model: TrackModel, state: DegradationState | None,
                      spread: VoidSpread = VOID_SPREAD) -> TrackModel:
    """A new TrackModel with ``state`` applied to the as-designed springs and joints; voids on
    semi-flexible bearers spread as ``spread`` says (default: thesis Fig. 5.21, in metres)."""
    state = state or DegradationState()
    sup = model.supports
    basis = model.basis
    lay = model.layout

    # side-level overrides -------------------------------------------------------------
    k_side = basis.k_side.copy()
    # a wider string dtype: the basis array is as wide as its longest kind ("<U4" on a site
    # with no medium USP), and numpy would silently cut "medium" to "medi"
    usp = basis.usp.astype("<U16")
    key_line, key_bearer, key_side = sup.line, sup.bearer, sup.side
    for t in state.trackbed:
        m = (key_line == t.line) & (key_bearer == t.bearer) & (key_side == t.side)
        k_side[m] = t.k
    for u in state.usp:
        m = (key_line == u.line) & (key_bearer == u.bearer)
        usp[m] = u.type
    gap = np.zeros(sup.n)
    void_mask = np.zeros(sup.n, dtype=bool)   # springs under a void entry obey eq. 5.3 (even at gap 0)
    rigid_void = np.zeros(sup.n)          # gap (m) for eq. 5.2 on rigid bearers
    for v in state.voids:
        m = (key_line == v.line) & (key_bearer == v.bearer)
        if not np.any(m):
            continue
        flex = bool(np.any(basis.flexible[m]))
        if not flex:
            ms = m & (key_side == v.side)
            rigid_void[ms] = np.maximum(rigid_void[ms], v.gap)
            continue
        # Fig. 5.21 in metres: full gap over the body under the rail of that side, −0.5 mm
        # over the adjacent bodies, profile sampled at each spring's own position
        part_springs = np.nonzero(m & (basis.part >= 0))[0]
        side_springs = part_springs[key_side[part_springs] == v.side]
        if side_springs.size == 0:
            continue
        centre = side_springs[0]
        y_rail = float(basis.rail_y[centre])
        same_part = np.nonzero(basis.part == basis.part[centre])[0]
        d = np.abs(sup.y[same_part] - y_rail)
        g = spread.same_part(v.gap, d)
        gap[same_part] = np.maximum(gap[same_part], g)
        void_mask[same_part[d <= spread.reach() + 1e-9]] = True
        # Fig. 5.21 / §5: a 6ft void on a jointed bearer whose collar lies inside the void's
        # extent continues over the first body of the other track's part, 1 mm less
        if v.side == "6ft" and v.gap > spread.cross_step:
            other = "up" if v.line == "down" else "down"
            j = np.nonzero(model.connections.bearer == v.bearer)[0]
            partner = np.nonzero((key_line == other) & (key_bearer == v.bearer) & basis.flexible)[0]
            if j.size and partner.size:
                yj = float(model.connections.y[j[0]])
                if abs(yj - y_rail) <= spread.reach() + 1e-9:
                    near = partner[np.abs(sup.y[partner] - yj) <= spread.body_length + 1e-9]
                    gap[near] = np.maximum(gap[near], v.gap - spread.cross_step)
                    void_mask[near] = True
    k, c, tensionless = support_arrays(lay, k_side, usp, basis, rigid_void)
    tensionless = tensionless | (gap > 0) | void_mask
    new_sup = replace(sup, k=k, c=c, gap=gap, tensionless=tensionless)

    # connections ---------------------------------------------------------------------
    conn = model.connections
    kv = conn.kv.copy()
    kr = conn.kr.copy()
    base_kv, base_kr = model.params["conn_kv0"], model.params["conn_kr0"]
    kv[:] = base_kv
    kr[:] = base_kr
    for cs in state.connections:
        hit = np.nonzero(conn.bearer == cs.bearer)[0]
        if hit.size:
            a, b = cs.stiffness()
            kv[hit] = a
            kr[hit] = b
    new_conn = replace(conn, kv=kv, kr=kr)
    K = sp.csr_matrix(model.K_no_conn + new_conn.stiffness_matrix())
    return replace(model, supports=new_sup, connections=new_conn, K=K, degradation=state)
