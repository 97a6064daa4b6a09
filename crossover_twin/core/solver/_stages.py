"""The stages of one time step of the passage kernel (:func:`crossover_twin.core.solver._kernels.run_window`).

Each stage is a numba function that can be called (and tested) alone; inside ``run_window``
the per-step stages are inlined at Numba IR level (``inline="always"``), and their arrays are
non-owning views (:func:`borrow`): an array argument otherwise costs an atomic NRT
incref/decref pair per stage and step, inlined or not. The stages take arrays and scalars,
not tuples (an inlined tuple argument increfs every member). The set-up stages run once per
window and are plain calls. A call has at most 30 arguments (CPython compiles a longer call
as ``f(*args)``, which numba's inliner refuses).

A step, in order: the linear predictor (:func:`vehicle_predictor` and the track's
``ldl_solve_pairs`` of ``rhs``), the contact elements (:func:`wheel_vehicle_side`,
:func:`wheel_track_side`, :func:`spring_elements`), their compliance (:func:`ensure_columns`,
:func:`mutual_compliance`), the Newton iteration on their compressions (:func:`newton`), the
forces applied through the compliance columns (:func:`apply_axles`, :func:`apply_elements`),
the state test of the springs (:func:`support_states`, repeated while springs change state),
then the accept (:func:`accept_vehicle`, :func:`track_forces`, :func:`accept_track`,
:func:`accept_supports`) and the outputs (:func:`record_wheels`, :func:`record_seats`,
:func:`record_connections`).

The elements (``el_type, el_id, el_nt, el_li`` (m, 4), ``el_bv`` (m, 4), ``el_s0, el_e,
el_gff``: type, id, number of DOFs, local DOFs, weights b, predictor compression s0, damping
term e, in-element compliance g_ff): type 0 is a wheel (id = wheel, compression
δ = s0 − b·Δu), type 1 a trackbed spring whose state differs from the static one (id = spring
row). ``coef`` = [a0, a1, a2, a3, a4, a5, alpha, gamma, beta] of HHT-α
(:meth:`crossover_twin.core.solver.passage.PassageOptions.scheme`).
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic
from numpy.typing import NDArray

from crossover_twin.core.laws import hertz, support_in_contact, support_stretch
from crossover_twin.core.solver.lowrank import axpy_row
from crossover_twin.core.track.beam import clamped_compliance_nb, shape_w_nb

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
Bundle = tuple[Any, ...]


# ---- set-up, once per window ------------------------------------------------------------------
if TYPE_CHECKING:
    _T = TypeVar("_T")

    def borrow(bundle: _T) -> _T:
        """The bundle with each array as a non-owning view (the numba intrinsic below)."""
else:
    @intrinsic
    def borrow(typingctx: Any, bundle: Any) -> Any:
        """The bundle (a tuple) with each array as a non-owning view (no NRT meminfo). An array
        passed to an inlined stage is otherwise increfed and decrefed (atomically) once per
        stage and step; the caller keeps the owners alive for as long as the views are used."""
        if not isinstance(bundle, types.BaseTuple):
            return None

        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            items = []
            for i, ty in enumerate(bundle.types):
                v = builder.extract_value(args[0], i)
                if isinstance(ty, types.Array):
                    a = context.make_array(ty)(context, builder, value=v)
                    a.meminfo = cgutils.get_null_value(a.meminfo.type)
                    a.parent = cgutils.get_null_value(a.parent.type)
                    v = a._getvalue()
                items.append(v)
            return context.make_tuple(builder, bundle, items)

        return bundle(bundle), codegen


def step_work(n: int, nv: int, nw: int, ns: int, nseat: int, nslot: int, mats: FloatArray) -> Bundle:
    """The work arrays of ``run_window`` for a window of ``n`` DOFs, ``nv`` vehicle DOFs, ``nw``
    wheels, ``ns`` springs, ``nseat`` seat rows and ``nslot`` column slots, initialised:
    (r, u*, rhs, M·r, C·r, f_v, u*_v; the element bundle: type, id, n_dof, DOFs, weights, s0,
    e, g_ff; s, ψ, dψ, S, J, R, J and R of a group, group, members; in_set, element DOFs,
    shape functions, wheel level, wheel node, f_nl DOFs, seat values, new compressions, spring
    forces; the fused-pass columns lo, hi, base, f; axle done, last ψ of the wheels; spring
    slot, slot lo, slot hi; the images M·du, M·dv, M·da, C·du, C·dv, C·da, K·du; d, ḋ, d̈ of the
    springs; the stacked vehicle state). The three (nw + ns)² matrices S, J and J of a group
    are views of ``mats`` (at least 3 (nw + ns)² long, kept by the caller across windows): only
    their leading m × m corner is used, each entry written before it is read, so they are
    neither allocated nor zeroed per window (that was ~14 % of the default passage)."""
    mmax = nw + ns
    mm = mmax * mmax
    S, J, Jc = (mats[k * mm:(k + 1) * mm].reshape(mmax, mmax) for k in range(3))
    return (np.empty(n), np.empty(n), np.empty(n), np.empty(n + 1), np.empty(n + 1), np.empty(nv),
            np.empty(nv),
            np.zeros(mmax, np.int64), np.zeros(mmax, np.int64), np.zeros(mmax, np.int64),
            np.zeros((mmax, 4), np.int64), np.zeros((mmax, 4)), np.zeros(mmax), np.zeros(mmax),
            np.zeros(mmax),
            np.zeros(mmax), np.zeros(mmax), np.zeros(mmax), S, J, np.zeros(mmax), Jc, np.zeros(mmax),
            np.zeros(mmax, np.int64), np.zeros(mmax, np.int64),
            np.zeros(ns, np.int64), np.empty(4, np.int64), np.empty(4), np.zeros(nw),
            np.full(nw, -1, np.int64),
            np.zeros(4 * mmax, np.int64), np.empty(nseat), np.empty(ns), np.empty(ns),
            np.zeros(8, np.int64), np.zeros(8, np.int64), np.zeros(8, np.int64), np.zeros(8),
            np.zeros(nw, np.int64), np.empty(nw),
            np.full(ns, -1, np.int64), np.zeros(nslot, np.int64), np.full(nslot, n, np.int64),
            np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n),
            np.empty(ns), np.empty(ns), np.empty(ns), np.empty(4 * nv))


@njit(cache=True)
def window_images(Up: Any, Ui: Any, UV: FloatArray, du: FloatArray, dv: FloatArray, da: FloatArray,
                  tMu: FloatArray, tMv: FloatArray, tMa: FloatArray, tCu: FloatArray, tCv: FloatArray,
                  tCa: FloatArray, tKu: FloatArray) -> None:
    """The images of the track state, exact, into ``tMu`` = M·du, ``tMv`` = M·dv, ``tMa`` =
    M·da, ``tCu`` = C·du, ``tCv`` = C·dv, ``tCa`` = C·da, ``tKu`` = K·du: ``UV`` (nnz, 3)
    holds [M, C, K] on the CSR pattern ``Up, Ui``."""
    for i in range(du.shape[0]):
        mu = 0.0
        mv = 0.0
        ma = 0.0
        cu = 0.0
        cv = 0.0
        ca = 0.0
        ku = 0.0
        for q in range(Up[i], Up[i + 1]):
            c = Ui[q]
            mu += UV[q, 0] * du[c]
            mv += UV[q, 0] * dv[c]
            ma += UV[q, 0] * da[c]
            cu += UV[q, 1] * du[c]
            cv += UV[q, 1] * dv[c]
            ca += UV[q, 1] * da[c]
            ku += UV[q, 2] * du[c]
        tMu[i] = mu
        tMv[i] = mv
        tMa[i] = ma
        tCu[i] = cu
        tCv[i] = cv
        tCa[i] = ca
        tKu[i] = ku


@njit(cache=True)
def predictor_rhs(coef: FloatArray, tMu: FloatArray, tMv: FloatArray, tMa: FloatArray, tCu: FloatArray,
                  tCv: FloatArray, tCa: FloatArray, tKu: FloatArray, fnl_prev: FloatArray, rhs: FloatArray,
                  ustar: FloatArray) -> None:
    """The predictor's right-hand side ``A1 du + A2 dv + A3 da + α f_nl`` from the images, with
    A1 = a0 M + (1+α) a1 C + α K, A2 = a2 M + ((1+α) a4 + α) C, A3 = a3 M + (1+α) a5 C,
    into ``rhs`` and ``ustar`` (solved in place by the caller)."""
    a0, a1, a2, a3, a4, a5, alpha = coef[0], coef[1], coef[2], coef[3], coef[4], coef[5], coef[6]
    opa = 1.0 + alpha
    for i in range(rhs.shape[0]):
        acc = (a0 * tMu[i] + a2 * tMv[i] + a3 * tMa[i]
               + opa * (a1 * tCu[i] + a4 * tCv[i] + a5 * tCa[i])
               + alpha * (tCv[i] + tKu[i] + fnl_prev[i]))
        rhs[i] = acc
        ustar[i] = acc


@njit(cache=True)
def support_rates(sp_ptr: IntArray, sp_idx: IntArray, sp_val: FloatArray, sp_ds: FloatArray,
                  du: FloatArray, dv: FloatArray, da: FloatArray, sd: FloatArray, svd: FloatArray,
                  sad: FloatArray) -> None:
    """Support compressions ``sd`` = d_static + B du and their rates ``svd`` = B dv, ``sad`` =
    B da (carried by the Newmark recursion from here on: exact up to rounding, B is constant)."""
    for q in range(sp_ds.shape[0]):
        d = sp_ds[q]
        vq = 0.0
        aq = 0.0
        for z in range(sp_ptr[q], sp_ptr[q + 1]):
            d += sp_val[z] * du[sp_idx[z]]
            vq += sp_val[z] * dv[sp_idx[z]]
            aq += sp_val[z] * da[sp_idx[z]]
        sd[q] = d
        svd[q] = vq
        sad[q] = aq


@njit(inline="always")
def stack_set(zv: FloatArray, vb_lo: IntArray, vb_hi: IntArray, i: int, u: float, v: float, a: float,
              f: float) -> None:
    """Vehicle DOF ``i``'s state in the per-block stack ``zv`` = [u_v, v_v, a_v, f_nl,v] of
    its block (the right operand of ``Pcat``'s rows)."""
    lo = vb_lo[i]
    bl = vb_hi[i] - lo
    zv[4 * lo + i - lo] = u
    zv[4 * lo + bl + i - lo] = v
    zv[4 * lo + 2 * bl + i - lo] = a
    zv[4 * lo + 3 * bl + i - lo] = f


@njit(cache=True)
def vehicle_stack(vb_lo: IntArray, vb_hi: IntArray, uv: FloatArray, vv: FloatArray, av: FloatArray,
                  fnlv: FloatArray, zv: FloatArray) -> None:
    """The stacked vehicle state of :func:`stack_set` for every DOF, into ``zv``."""
    for i in range(uv.shape[0]):
        stack_set(zv, vb_lo, vb_hi, i, uv[i], vv[i], av[i], fnlv[i])


# ---- the predictor ----------------------------------------------------------------------------
@njit(inline="always")
def vehicle_predictor(Pcat: FloatArray, qv: FloatArray, zv: FloatArray, vb_lo: IntArray, vb_hi: IntArray,
                      uvs: FloatArray) -> None:
    """The vehicle's predictor u*_v = ``qv`` + P1 u_v + P2 v_v + P3 a_v + α K_v,eff⁻¹ f_nl,v
    into ``uvs``, with ``qv`` = K_v,eff⁻¹ f_g, P1 = K_v,eff⁻¹ (a0 M + (1+α) a1 C + α K), P2 =
    K_v,eff⁻¹ (a2 M + ((1+α) a4 + α) C), P3 = K_v,eff⁻¹ (a3 M + (1+α) a5 C), all block
    diagonal (one block per vehicle, DOFs ``[vb_lo[i], vb_hi[i])``): ``Pcat`` (nv, 4 b_max)
    row i holds [P1, P2, P3, α K_v,eff⁻¹] over the b columns of its block side by side, so
    u*_v,i is one dot product of length 4b with the stacked state ``zv``."""
    for i in range(uvs.shape[0]):
        acc = qv[i]
        zb = np.uint64(4 * vb_lo[i])
        for t in range(np.uint64(4 * (vb_hi[i] - vb_lo[i]))):
            acc += Pcat[i, t] * zv[zb + t]
        uvs[i] = acc


# ---- contact elements -------------------------------------------------------------------------
@njit(inline="always")
def wheel_node_at(xw: float, rail_x: FloatArray, p0: int, p1: int, last: int) -> int:
    """The wheel's rail node (largest node ≤ ``xw`` of nodes ``[p0, p1)``, at most the last
    element's start): a forward walk from ``last`` (wheels only move forward), a binary search
    when ``last`` is not a valid start."""
    lo = last
    if lo < p0 or lo > p1 - 2 or rail_x[lo] > xw:
        lo = p0
        hi = p1 - 1
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if rail_x[mid] <= xw:
                lo = mid
            else:
                hi = mid
    else:
        while lo + 1 < p1 - 1 and rail_x[lo + 1] <= xw:
            lo += 1
    return lo


@njit(inline="always")
def wheel_vehicle_side(xf: float, wheel_off: FloatArray, ex_row: IntArray, ex_x0: float, ex_dx: float,
                       ex_eta: FloatArray, Wg: FloatArray, vb_lo: IntArray, vb_hi: IntArray,
                       wheel_veh: IntArray,
                       uvs: FloatArray, el_type: IntArray, el_id: IntArray, el_s0: FloatArray) -> int:
    """Elements 0..nw−1 are the wheels (front position ``xf``): their compressions' vehicle
    side W_g u*_v − η (η: the rail irregularity under the wheel, linear in row ``ex_row[w]``
    of ``ex_eta``'s table: the wheel's rail, or its own row of a per-wheel table) into
    ``el_s0``. Returns the number of wheels."""
    nw = wheel_off.shape[0]
    for w in range(nw):
        xw = xf - wheel_off[w]
        rl = ex_row[w]
        el_type[w] = 0
        el_id[w] = w
        sv = 0.0
        es = (xw - ex_x0) / ex_dx
        if es > 0.0 and es < ex_eta.shape[1] - 1:  # as eta_at_nb, without a row view
            ei = int(es)
            ef = es - ei
            sv = -(ex_eta[rl, ei] * (1.0 - ef) + ex_eta[rl, ei + 1] * ef)
        jb = vb_lo[wheel_veh[w]]
        for j in range(jb, vb_hi[jb]):
            sv += Wg[w, j] * uvs[j]
        el_s0[w] = sv
    return nw


@njit(inline="always")
def wheel_track_side(xf: float, rail_x: FloatArray, rail_w: IntArray, rail_t: IntArray, rail_L: FloatArray,
                     rail_phi: FloatArray, rail_EI: FloatArray, rail_kGA: FloatArray, rail_ptr: IntArray,
                     rail_ept: IntArray, rail_end_level: FloatArray, wheel_off: FloatArray,
                     wheel_side: IntArray,
                     gmap: IntArray, u_static: FloatArray, ustar: FloatArray, el_nt: IntArray,
                     el_li: IntArray,
                     el_bv: FloatArray, el_s0: FloatArray, el_gff: FloatArray, wheel_node: IntArray,
                     wheel_level: FloatArray, dofs: IntArray, Nw: FloatArray) -> None:
    """The wheels' compressions' track side: on its rail, a wheel's element (its window DOFs
    with weights −N, the shape functions at the wheel), its predictor rail level N·(u_static
    + u*) subtracted from ``el_s0`` and the element's in-element compliance ``el_gff``; off
    the rails, the level of the rigid run-in."""
    for w in range(wheel_off.shape[0]):
        xw = xf - wheel_off[w]
        rl = wheel_side[w]
        p0 = rail_ptr[rl]
        p1 = rail_ptr[rl + 1]
        sv = el_s0[w]
        el_nt[w] = 0
        el_gff[w] = 0.0
        if xw >= rail_x[p0] and xw <= rail_x[p1 - 1]:
            lo = wheel_node_at(xw, rail_x, p0, p1, wheel_node[w])
            wheel_node[w] = lo
            ee = rail_ept[rl] + lo - p0
            Le = rail_L[ee]
            xi = (xw - rail_x[lo]) / Le
            shape_w_nb(xi, Le, rail_phi[ee], Nw)
            dofs[0] = rail_w[lo]
            dofs[1] = rail_t[lo]
            dofs[2] = rail_w[lo + 1]
            dofs[3] = rail_t[lo + 1]
            lev = 0.0
            for a in range(4):
                g = dofs[a]
                lev += Nw[a] * u_static[g]
                li = gmap[g]
                if li >= 0:
                    el_li[w, el_nt[w]] = li
                    el_bv[w, el_nt[w]] = -Nw[a]
                    el_nt[w] += 1
                    sv -= Nw[a] * ustar[li]
            # in-element deflection of the clamped element under its own load (exact statics)
            el_gff[w] = clamped_compliance_nb(xi, Le, rail_EI[ee], rail_kGA[ee])
        else:
            lev = rail_end_level[2 * rl] if xw < rail_x[p0] else rail_end_level[2 * rl + 1]
        wheel_level[w] = lev
        el_s0[w] = sv - lev


@njit(inline="always")
def spring_elements(m_w: int, in_set: IntArray, sp_ptr: IntArray, sp_idx: IntArray, sp_val: FloatArray,
                    sp_ds: FloatArray, coef: FloatArray, sd: FloatArray, svd: FloatArray, sad: FloatArray,
                    ustar: FloatArray, el_type: IntArray, el_id: IntArray, el_nt: IntArray, el_li: IntArray,
                    el_bv: FloatArray, el_s0: FloatArray, el_e: FloatArray, el_gff: FloatArray) -> int:
    """Elements from ``m_w`` on: the springs of ``in_set`` (state differing from the static
    one), with s0 = d_static + B u* and the damping term e = −(a1 d + a4 ḋ + a5 d̈) of the
    last state. Returns the number of elements."""
    a1, a4, a5 = coef[1], coef[4], coef[5]
    m = m_w
    for q in range(in_set.shape[0]):
        if in_set[q] == 1:
            el_type[m] = 1
            el_id[m] = q
            el_nt[m] = 0
            el_gff[m] = 0.0
            sv = sp_ds[q]
            for z in range(sp_ptr[q], sp_ptr[q + 1]):
                li = sp_idx[z]
                el_li[m, el_nt[m]] = li
                el_bv[m, el_nt[m]] = sp_val[z]
                el_nt[m] += 1
                sv += sp_val[z] * ustar[li]
            el_s0[m] = sv
            el_e[m] = -a1 * sd[q] - a4 * svd[q] - a5 * sad[q]
            m += 1
    return m


# ---- compliance of the elements ---------------------------------------------------------------
@njit(cache=True, fastmath=True)
def lu_solve(Lp: Any, Li: Any, Lx: FloatArray, Up: Any, Ui: Any, Ux: FloatArray, b: FloatArray) -> None:
    """Solve ``A x = b`` in place with a sparse factor ``A = L U`` in CSC storage (no
    permutation): ``L`` strictly lower (unit diagonal implied), ``U`` upper with the diagonal
    the LAST entry of each column (sorted row indices). Both sweeps are column-oriented
    scatters; zeros of the right-hand side are skipped (a unit vector touches only its reach)."""
    n = b.shape[0]
    for j in range(n):
        xj = b[j]
        if xj != 0.0:
            for q in range(Lp[j], Lp[j + 1]):
                b[Li[q]] -= Lx[q] * xj
    for j in range(n - 1, -1, -1):
        q1 = Up[j + 1] - 1
        xj = b[j] / Ux[q1]
        b[j] = xj
        if xj != 0.0:
            for q in range(Up[j], q1):
                b[Ui[q]] -= Ux[q] * xj


@njit(cache=True, fastmath=True)
def ldl_solve_pairs(lptr: Any, lrow: Any, lval: FloatArray, l10: FloatArray, id0: FloatArray,
                    id1: FloatArray, idl: float, b: FloatArray) -> None:
    """``A x = b`` in place for a symmetric factor ``A = L D Lᵀ`` (``window_ldl``) from the
    L column pairs of ``build_pairs`` alone: the forward sweep as the paired LU solve of
    the test reference, the backward sweep ``x_c = b_c / D_c − Σ_{r>c} L_rc x_r`` as a
    gather over the same pairs' rows (the rows below a pair merge better than the rows above
    it: 24 % fewer entries than the U pairs on a crossover window). ``id0, id1``: 1/D of the
    pairs' columns, ``idl``: 1/D of the last column when n is odd. Equal to the paired LU
    solve up to rounding."""
    n = b.shape[0]
    npair = n // 2
    for p in range(npair):
        c0 = 2 * p
        x0 = b[c0]
        x1 = b[c0 + 1] - l10[p] * x0
        b[c0 + 1] = x1
        for q in range(lptr[p], lptr[p + 1]):
            r = lrow[q]
            b[r] -= lval[q, 0] * x0 + lval[q, 1] * x1
    if n % 2 == 1:  # the last column alone (L has nothing below it)
        b[n - 1] *= idl
    for p in range(npair - 1, -1, -1):
        c0 = 2 * p
        t0 = 0.0
        t1 = 0.0
        for q in range(lptr[p], lptr[p + 1]):
            x = b[lrow[q]]
            t0 += lval[q, 0] * x
            t1 += lval[q, 1] * x
        x1 = b[c0 + 1] * id1[p] - t1
        x0 = b[c0] * id0[p] - l10[p] * x1 - t0
        b[c0] = x0
        b[c0 + 1] = x1


@njit(inline="always")
def ensure_columns(m: int, el_type: IntArray, el_id: IntArray, el_nt: IntArray, el_li: IntArray,
                   el_bv: FloatArray, fLp: Any, fLi: Any, fLx: FloatArray, fUp: Any, fUi: Any,
                   fUx: FloatArray,
                   l2g: IntArray, gcol_lo: IntArray, dof_slot: IntArray, slots: FloatArray, col_rtol: float,
                   sp_slot: IntArray, slot_lo: IntArray, slot_hi: IntArray, n_used: int,
                   stats: IntArray) -> int:
    """Give every element DOF without a stored rail column, and every spring element, its
    compliance column in a slot (a window solve with ``fac``: K_eff⁻¹ e_j, or K_eff⁻¹ Bᵀ_q per
    spring row, clipped to the rows above ``col_rtol`` of its peak). When the slots run out
    they are all freed and the gathering restarts, so that every DOF of this step has a valid
    slot (freeing them mid-gathering would leave earlier DOFs of the step at slot −1, which
    numba wraps to the last slot). Returns the number of slots in use."""
    n = slots.shape[1]
    nslot = slots.shape[0]
    n_reset = 0
    while True:
        full = False
        for i in range(m):
            if el_type[i] == 1:
                q = el_id[i]
                if sp_slot[q] < 0:
                    if n_used >= nslot:
                        full = True
                        break
                    sl = n_used
                    for qq in range(n):
                        slots[sl, qq] = 0.0
                    for a in range(el_nt[i]):
                        slots[sl, el_li[i, a]] += el_bv[i, a]
                    lu_solve(fLp, fLi, fLx, fUp, fUi, fUx, slots[sl])
                    big = 0.0
                    for qq in range(n):
                        if abs(slots[sl, qq]) > big:
                            big = abs(slots[sl, qq])
                    thr = col_rtol * big
                    lo = 0
                    while lo < n - 1 and abs(slots[sl, lo]) <= thr:
                        lo += 1
                    hi = n
                    while hi > lo + 1 and abs(slots[sl, hi - 1]) <= thr:
                        hi -= 1
                    slot_lo[sl] = lo
                    slot_hi[sl] = hi
                    sp_slot[q] = sl
                    n_used += 1
                    stats[3] += 1
                continue
            for a in range(el_nt[i]):
                li = el_li[i, a]
                if gcol_lo[l2g[li]] < 0 and dof_slot[li] < 0:
                    if n_used >= nslot:
                        full = True
                        break
                    for qq in range(n):
                        slots[n_used, qq] = 0.0
                    slots[n_used, li] = 1.0
                    lu_solve(fLp, fLi, fLx, fUp, fUi, fUx, slots[n_used])
                    slot_lo[n_used] = 0
                    slot_hi[n_used] = n
                    dof_slot[li] = n_used
                    n_used += 1
                    stats[3] += 1
            if full:
                break
        if not full:
            break
        n_reset += 1
        if n_reset > 1:
            raise ValueError("passage kernel: more DOFs need compliance columns in one step "
                             "than there are slots")
        for qq in range(n):
            dof_slot[qq] = -1
        for qq in range(sp_slot.shape[0]):
            sp_slot[qq] = -1
        n_used = 0
    return n_used


@njit(inline="always")
def mutual_compliance(m: int, el_type: IntArray, el_id: IntArray, el_nt: IntArray, el_li: IntArray,
                      el_bv: FloatArray, Gvv: FloatArray, wheel_off: FloatArray, wheel_veh: IntArray,
                      l2g: IntArray, gcol_lo: IntArray, gcol_ptr: IntArray, gcol_end: IntArray,
                      gcol_val: FloatArray, dof_slot: IntArray, slots: FloatArray, sp_slot: IntArray,
                      opa: float, S: FloatArray) -> None:
    """The exact mutual compliance S (m, m) of the elements: (1+α) bᵢ·K_eff⁻¹ bⱼ from the
    stored rail columns and the slots, plus the vehicle's (1+α) G_vv between two wheels of
    one vehicle. Two wheels' track part is zero when one is off the rails or they are more
    than 8 m apart (the compliance columns are below 1e-13 beyond ~5 m)."""
    for i in range(m):
        for j in range(i, m):
            acc = 0.0
            if el_type[i] == 0 and el_type[j] == 0:
                far = abs(wheel_off[el_id[i]] - wheel_off[el_id[j]]) > 8.0
                if el_nt[i] == 0 or el_nt[j] == 0 or far:
                    acc = 0.0
                    if wheel_veh[el_id[i]] == wheel_veh[el_id[j]]:
                        acc = opa * Gvv[el_id[i], el_id[j]]
                    S[i, j] = acc
                    S[j, i] = acc
                    continue
            if el_type[j] == 1:
                # a spring's own column K_eff⁻¹ Bᵀ_j: S_ij = b_i · column
                sl = sp_slot[el_id[j]]
                for a in range(el_nt[i]):
                    acc += el_bv[i, a] * slots[sl, el_li[i, a]]
                acc *= opa
                S[i, j] = acc
                S[j, i] = acc
                continue
            for b in range(el_nt[j]):
                lj = el_li[j, b]
                gj = l2g[lj]
                clo = gcol_lo[gj]
                bvj = el_bv[j, b]
                if clo >= 0:
                    cq0 = gcol_ptr[gj] - clo
                    cq1 = gcol_end[gj]
                    for a in range(el_nt[i]):
                        gi = l2g[el_li[i, a]]
                        if gi >= clo:
                            cq = cq0 + gi
                            if cq < cq1:
                                acc += el_bv[i, a] * bvj * gcol_val[cq]
                else:
                    sl = dof_slot[lj]
                    for a in range(el_nt[i]):
                        acc += el_bv[i, a] * bvj * slots[sl, el_li[i, a]]
            acc *= opa
            if el_type[i] == 0 and el_type[j] == 0:
                acc += opa * Gvv[el_id[i], el_id[j]]
            S[i, j] = acc
            S[j, i] = acc


# ---- the Newton iteration on the elements' compressions ----------------------------------------
@njit(cache=True)
def gauss(A: FloatArray, b: FloatArray, m: int) -> None:
    """Solve the leading m×m system A x = b in place (partial pivoting); x overwrites b."""
    for k in range(m):
        piv = k
        big = abs(A[k, k])
        for i in range(k + 1, m):
            if abs(A[i, k]) > big:
                big = abs(A[i, k])
                piv = i
        if piv != k:
            for j in range(m):
                t = A[k, j]
                A[k, j] = A[piv, j]
                A[piv, j] = t
            t = b[k]
            b[k] = b[piv]
            b[piv] = t
        d = A[k, k]
        for i in range(k + 1, m):
            f = A[i, k] / d
            if f != 0.0:
                for j in range(k + 1, m):
                    A[i, j] -= f * A[k, j]
                b[i] -= f * b[k]
    for i in range(m - 1, -1, -1):
        acc = b[i]
        for j in range(i + 1, m):
            acc -= A[i, j] * b[j]
        b[i] = acc / A[i, i]


@njit(cache=True)
def components(S: FloatArray, m: int, comp: IntArray, tol: float) -> int:
    """Label the connected groups of the leading m×m coupling matrix (an entry below ``tol``
    of the geometric mean of the two diagonals counts as none); returns their number."""
    for i in range(m):
        comp[i] = i
    for i in range(m):
        for j in range(i + 1, m):
            if abs(S[i, j]) > tol * np.sqrt(abs(S[i, i] * S[j, j])) + 1e-300:
                a = i
                while comp[a] != a:
                    a = comp[a]
                b = j
                while comp[b] != b:
                    b = comp[b]
                if a != b:
                    if a < b:
                        comp[b] = a
                    else:
                        comp[a] = b
    k = 0
    for i in range(m):
        r = i
        while comp[r] != r:
            r = comp[r]
        comp[i] = r
    lab = np.full(m, -1, np.int64)
    for i in range(m):
        r = comp[i]
        if lab[r] < 0:
            lab[r] = k
            k += 1
        comp[i] = lab[r]
    return k


@njit(cache=True)
def gauss_groups(J: FloatArray, R: FloatArray, m: int, comp: IntArray, ncomp: int, Jc: FloatArray,
                 Rc: FloatArray, members: IntArray) -> None:
    """Solve J x = R group by group (J has no coupling between groups); x overwrites R."""
    for c in range(ncomp):
        k = 0
        for i in range(m):
            if comp[i] == c:
                members[k] = i
                k += 1
        for a in range(k):
            Rc[a] = R[members[a]]
            for b in range(k):
                Jc[a, b] = J[members[a], members[b]]
        gauss(Jc, Rc, k)
        for a in range(k):
            R[members[a]] = Rc[a]


@njit(inline="always")
def element_force(i: int, s: float, el_type: IntArray, el_id: IntArray, el_e: FloatArray,
                  wheel_ch: FloatArray,
                  sp_k: FloatArray, sp_c: FloatArray, sp_gap: FloatArray, sp_ref: IntArray,
                  a1: float) -> tuple[float, float]:
    """(ψ, dψ/ds) of element ``i`` at compression ``s``: Hertz for a wheel; for a spring, its
    force change from the static state (a spring in contact in the static state: minus its
    force once it lifts; one lifted in the static state: its force once in contact)."""
    if el_type[i] == 0:
        return hertz(s, wheel_ch[el_id[i]])
    q = el_id[i]
    contact = support_in_contact(s, sp_gap[q], True)
    kq = sp_k[q]
    cq = sp_c[q]
    f_act = kq * (s - sp_gap[q]) + cq * (a1 * s + el_e[i])
    if sp_ref[q] == 1:
        if contact:
            return 0.0, 0.0
        return -f_act, -(kq + cq * a1)
    if contact:
        return f_act, kq + cq * a1
    return 0.0, 0.0


@njit(inline="always")
def newton(m: int, m_w: int, el_type: IntArray, el_id: IntArray, el_s0: FloatArray, el_e: FloatArray,
           el_gff: FloatArray, S: FloatArray, psi_w: FloatArray, wheel_ch: FloatArray, sp_k: FloatArray,
           sp_c: FloatArray, sp_gap: FloatArray, sp_ref: IntArray, a1: float, s: FloatArray, psi: FloatArray,
           dpsi: FloatArray, J: FloatArray, R: FloatArray, Jc: FloatArray, Rc: FloatArray, comp: IntArray,
           members: IntArray, stats: IntArray) -> None:
    """Solve s = s0 − (S + g_ff) ψ(s) for the elements' compressions s and forces ψ (into
    ``work``'s ``s, psi``), by Newton from the wheels' compressions under last step's forces
    ``psi_w`` (the springs from their predictor value), to |residual| < 1e-14 + 1e-11 max|s|.
    Independent groups of elements (:func:`components`) are solved apart."""
    ncomp = components(S, m, comp, 1e-10)
    for i in range(m):
        acc = el_s0[i]
        if i < m_w:
            acc -= el_gff[i] * psi_w[el_id[i]]
            for j in range(m_w):
                acc -= S[i, j] * psi_w[el_id[j]]
        s[i] = acc
    for _it in range(40):
        for i in range(m):
            psi[i], dpsi[i] = element_force(i, s[i], el_type, el_id, el_e, wheel_ch, sp_k, sp_c, sp_gap,
                                            sp_ref, a1)
        rmax = 0.0
        smax = 1e-9
        for i in range(m):
            acc = s[i] - el_s0[i] + el_gff[i] * psi[i]
            for j in range(m):
                acc += S[i, j] * psi[j]
                J[i, j] = S[i, j] * dpsi[j]
            J[i, i] += 1.0 + el_gff[i] * dpsi[i]
            R[i] = acc
            if abs(acc) > rmax:
                rmax = abs(acc)
            if abs(s[i]) > smax:
                smax = abs(s[i])
        if rmax < 1e-14 + 1e-11 * smax:
            break
        if ncomp == 1:
            gauss(J, R, m)
        else:
            gauss_groups(J, R, m, comp, ncomp, Jc, Rc, members)
        for i in range(m):
            s[i] -= R[i]
        stats[1] += 1


# ---- the forces applied through the compliance columns ----------------------------------------
@njit(inline="always")
def clip_column(k: int, lj: int, fa: float, l2g: IntArray, gcol_lo: IntArray, gcol_ptr: IntArray,
                gcol_end: IntArray, l_rlo: IntArray, l_rhi: IntArray, ap_lo: IntArray, ap_hi: IntArray,
                ap_base: IntArray, ap_f: FloatArray) -> None:
    """Slot ``k`` of a fused column pass: the stored compliance column of window DOF ``lj``
    (global ``l2g[lj]``) clipped to the index range of that DOF's sub-window (local = global −
    shift), as rows ``[ap_lo, ap_hi)`` of ``gcol_val[ap_base + row]``, with its force factor
    ``fa``."""
    gj = l2g[lj]
    ca = gcol_lo[gj] - (gj - lj)
    rlo = l_rlo[lj]
    rhi = l_rhi[lj]
    ap_lo[k] = ca if ca > rlo else rlo
    e = ca + gcol_end[gj] - gcol_ptr[gj]
    ap_hi[k] = e if e < rhi else rhi
    ap_base[k] = gcol_ptr[gj] - ca
    ap_f[k] = fa


@njit(inline="always")
def axpy_outside(r: FloatArray, gcol_val: FloatArray, ap_lo: IntArray, ap_hi: IntArray, ap_base: IntArray,
                 ap_f: FloatArray, na: int, ilo: int, ihi: int) -> None:
    """``r −= f_a · column_a`` for the ``na`` clipped columns of a fused pass, over the rows
    OUTSIDE ``[ilo, ihi)`` (the rows all of them cover, which the caller does in one pass).
    Unsigned offsets instead of views: no wraparound test and no NRT incref/decref pair per
    view."""
    for a in range(na):
        fa = ap_f[a]
        b0 = ap_base[a]
        for seg in range(2):
            z0 = ap_lo[a] if seg == 0 else (ihi if ihi > ap_lo[a] else ap_lo[a])
            z1 = (ilo if ilo < ap_hi[a] else ap_hi[a]) if seg == 0 else ap_hi[a]
            if z1 > z0:
                ur = np.uint64(z0)
                ug = np.uint64(b0 + z0)
                for z in range(np.uint64(z1 - z0)):
                    r[ur + z] -= fa * gcol_val[ug + z]


@njit(inline="always")
def fused_range(na: int, ap_lo: IntArray, ap_hi: IntArray, n: int) -> tuple[int, int]:
    """The rows ``[ilo, ihi)`` that all ``na`` clipped columns of a fused pass cover (empty:
    ``ihi == ilo``)."""
    ilo = 0
    ihi = n
    for a in range(na):
        if ap_lo[a] > ilo:
            ilo = ap_lo[a]
        if ap_hi[a] < ihi:
            ihi = ap_hi[a]
    if ihi < ilo:
        ihi = ilo
    return ilo, ihi


@njit(inline="always")
def apply_axles(r: FloatArray, m_w: int, el_nt: IntArray, el_li: IntArray, el_bv: FloatArray, psi: FloatArray,
                wheel_mate: IntArray, opa: float, l2g: IntArray, gcol_lo: IntArray, gcol_ptr: IntArray,
                gcol_end: IntArray, gcol_val: FloatArray, l_rlo: IntArray, l_rhi: IntArray, ap_lo: IntArray,
                ap_hi: IntArray, ap_base: IntArray, ap_f: FloatArray, axle_done: IntArray) -> None:
    """``r −= (1+α) ψ K_eff⁻¹ b`` for the two wheels of an axle (``wheel_mate``; wheel w is
    element w) with 8 stored columns, in one pass over the rows all 8 cover (one load/store
    of r for 8 columns), the rest column by column; ``axle_done`` marks the wheels applied."""
    n = r.shape[0]
    for i in range(m_w):
        axle_done[i] = 0
    for i in range(m_w):
        i2 = wheel_mate[i]
        if i2 <= i or psi[i] == 0.0 or psi[i2] == 0.0 or el_nt[i] != 4 or el_nt[i2] != 4:
            continue
        ok = True
        for a in range(8):
            e_ = i if a < 4 else i2
            if gcol_lo[l2g[el_li[e_, a & 3]]] < 0:
                ok = False
        if not ok:
            continue
        for a in range(8):
            e_ = i if a < 4 else i2
            clip_column(a, el_li[e_, a & 3], opa * el_bv[e_, a & 3] * psi[e_], l2g, gcol_lo, gcol_ptr,
                        gcol_end, l_rlo, l_rhi, ap_lo, ap_hi, ap_base, ap_f)
        ilo, ihi = fused_range(8, ap_lo, ap_hi, n)
        axpy_outside(r, gcol_val, ap_lo, ap_hi, ap_base, ap_f, 8, ilo, ihi)
        if ihi > ilo:
            f0 = ap_f[0]
            f1 = ap_f[1]
            f2 = ap_f[2]
            f3 = ap_f[3]
            f4 = ap_f[4]
            f5 = ap_f[5]
            f6 = ap_f[6]
            f7 = ap_f[7]
            ur = np.uint64(ilo)
            u0 = np.uint64(ap_base[0] + ilo)
            u1 = np.uint64(ap_base[1] + ilo)
            u2 = np.uint64(ap_base[2] + ilo)
            u3 = np.uint64(ap_base[3] + ilo)
            u4 = np.uint64(ap_base[4] + ilo)
            u5 = np.uint64(ap_base[5] + ilo)
            u6 = np.uint64(ap_base[6] + ilo)
            u7 = np.uint64(ap_base[7] + ilo)
            for z in range(np.uint64(ihi - ilo)):
                r[ur + z] -= ((f0 * gcol_val[u0 + z] + f1 * gcol_val[u1 + z]
                               + f2 * gcol_val[u2 + z] + f3 * gcol_val[u3 + z])
                              + (f4 * gcol_val[u4 + z] + f5 * gcol_val[u5 + z]
                                 + f6 * gcol_val[u6 + z] + f7 * gcol_val[u7 + z]))
        axle_done[i] = 1
        axle_done[i2] = 1


@njit(inline="always")
def apply_elements(r: FloatArray, m: int, m_w: int, el_type: IntArray, el_id: IntArray, el_nt: IntArray,
                   el_li: IntArray, el_bv: FloatArray, psi: FloatArray, opa: float, l2g: IntArray,
                   gcol_lo: IntArray, gcol_ptr: IntArray, gcol_end: IntArray, gcol_val: FloatArray,
                   l_rlo: IntArray, l_rhi: IntArray, dof_slot: IntArray, slots: FloatArray, sp_slot: IntArray,
                   slot_lo: IntArray, slot_hi: IntArray, ap_lo: IntArray, ap_hi: IntArray, ap_base: IntArray,
                   ap_f: FloatArray, axle_done: IntArray) -> None:
    """``r −= (1+α) ψ K_eff⁻¹ b`` for the elements not applied by :func:`apply_axles`: a spring
    by its slot column, a wheel on its element with 4 stored columns in one pass over the
    rows all four cover, any other DOF by its stored column (clipped to its sub-window) or
    its slot."""
    n = r.shape[0]
    for i in range(m):
        if i < m_w and axle_done[i] == 1:
            continue
        if psi[i] != 0.0 and el_type[i] == 1:
            sl = sp_slot[el_id[i]]
            axpy_row(r, slots, sl, -(opa * psi[i]), slot_lo[sl], slot_hi[sl])
        elif psi[i] != 0.0 and el_nt[i] == 4 and gcol_lo[l2g[el_li[i, 0]]] >= 0 \
                and gcol_lo[l2g[el_li[i, 1]]] >= 0 and gcol_lo[l2g[el_li[i, 2]]] >= 0 \
                and gcol_lo[l2g[el_li[i, 3]]] >= 0:
            for a in range(4):
                clip_column(a, el_li[i, a], opa * el_bv[i, a] * psi[i], l2g, gcol_lo, gcol_ptr, gcol_end,
                            l_rlo, l_rhi, ap_lo, ap_hi, ap_base, ap_f)
            ilo, ihi = fused_range(4, ap_lo, ap_hi, n)
            axpy_outside(r, gcol_val, ap_lo, ap_hi, ap_base, ap_f, 4, ilo, ihi)
            if ihi > ilo:
                f0 = ap_f[0]
                f1 = ap_f[1]
                f2 = ap_f[2]
                f3 = ap_f[3]
                ur = np.uint64(ilo)
                u0 = np.uint64(ap_base[0] + ilo)
                u1 = np.uint64(ap_base[1] + ilo)
                u2 = np.uint64(ap_base[2] + ilo)
                u3 = np.uint64(ap_base[3] + ilo)
                for z in range(np.uint64(ihi - ilo)):
                    r[ur + z] -= (f0 * gcol_val[u0 + z] + f1 * gcol_val[u1 + z]
                                  + f2 * gcol_val[u2 + z] + f3 * gcol_val[u3 + z])
        elif psi[i] != 0.0:
            for a in range(el_nt[i]):
                lj = el_li[i, a]
                fa = opa * el_bv[i, a] * psi[i]
                gj = l2g[lj]
                clo = gcol_lo[gj]
                if clo >= 0:
                    cq0 = gcol_ptr[gj]
                    ln = gcol_end[gj] - cq0
                    ca = clo - (gj - lj)
                    rlo = l_rlo[lj]
                    rhi = l_rhi[lj]
                    z0 = rlo - ca if ca < rlo else 0
                    z1 = rhi - ca if rhi - ca < ln else ln
                    if z1 > z0:
                        ur = np.uint64(ca + z0)
                        ug = np.uint64(cq0 + z0)
                        for z in range(np.uint64(z1 - z0)):
                            r[ur + z] -= fa * gcol_val[ug + z]
                else:
                    axpy_row(r, slots, dof_slot[lj], -fa, 0, n)


@njit(inline="always")
def support_states(r: FloatArray, sp_gap: FloatArray, sp_nl: IntArray, sp_ds: FloatArray, sp_ref: IntArray,
                   sp4_idx: Any, sp4_val: FloatArray, in_set: IntArray, dnew: FloatArray) -> int:
    """The springs' compressions ``dnew`` from the corrected track state ``r`` (rows padded to
    4 entries: no scatter, no variable trip count), then the springs whose contact state now
    differs from the static one added to ``in_set``; returns how many were added."""
    ns = sp_ds.shape[0]
    for q in range(ns):
        dnew[q] = (sp_ds[q] + sp4_val[q, 0] * r[sp4_idx[q, 0]] + sp4_val[q, 1] * r[sp4_idx[q, 1]]
                   + sp4_val[q, 2] * r[sp4_idx[q, 2]] + sp4_val[q, 3] * r[sp4_idx[q, 3]])
    added = 0
    for q in range(ns):
        if sp_nl[q] == 1 and in_set[q] == 0:
            st = 1 if support_in_contact(dnew[q], sp_gap[q], True) else 0
            if st != sp_ref[q]:
                in_set[q] = 1
                added += 1
    return added


# ---- the accept -------------------------------------------------------------------------------
@njit(inline="always")
def accept_vehicle(m_w: int, el_id: IntArray, psi: FloatArray, KWg: FloatArray, wv_lo: IntArray,
                   wv_hi: IntArray, uv: FloatArray, vv: FloatArray, av: FloatArray, fnlv_prev: FloatArray,
                   Wg: FloatArray, vb_lo: IntArray, vb_hi: IntArray, wheel_veh: IntArray, coef: FloatArray,
                   dt: float, uvs: FloatArray, zv: FloatArray, rv: FloatArray) -> None:
    """The vehicle's corrected state u_v = u*_v − (1+α) KWg ψ and its Newmark update (in
    place in ``uv, vv, av``, the stack ``zv``), and its contact forces f_nl,v = W_gᵀ ψ into
    ``fnlv_prev``. ``KWg`` (nv, nw) = K_v,eff⁻¹ W_gᵀ within each vehicle's block, over the
    wheels ``[wv_lo[i], wv_hi[i])`` of DOF i's vehicle."""
    a0, a2, a3, gam = coef[0], coef[2], coef[3], coef[7]
    opa = 1.0 + coef[6]
    nv = uv.shape[0]
    for j in range(nv):
        rv[j] = 0.0
    for i in range(m_w):
        w = el_id[i]
        jb = vb_lo[wheel_veh[w]]
        for j in range(jb, vb_hi[jb]):
            rv[j] += Wg[w, j] * psi[i]
    for i in range(nv):
        acc = 0.0
        for w in range(wv_lo[i], wv_hi[i]):  # wheel w is element w
            acc += KWg[i, w] * psi[w]
        un = uvs[i] - opa * acc
        an = a0 * (un - uv[i]) - a2 * vv[i] - a3 * av[i]
        vv[i] = vv[i] + dt * ((1.0 - gam) * av[i] + gam * an)
        av[i] = an
        uv[i] = un
        fnlv_prev[i] = rv[i]
        stack_set(zv, vb_lo, vb_hi, i, un, vv[i], an, rv[i])


@njit(inline="always")
def track_forces(first: bool, m: int, el_nt: IntArray, el_li: IntArray, el_bv: FloatArray, psi: FloatArray,
                 fnl_prev: FloatArray, fnl_idx: IntArray, fnl_cnt: int) -> int:
    """The track's contact forces f_nl = Σ bᵀ ψ of this step in ``fnl_prev`` (the last
    step's entries, listed in ``fnl_idx``, cleared first; all of it on the ``first`` step of
    a window, whose forces came from the previous window). Returns the new list length."""
    if first:
        for z in range(fnl_prev.shape[0]):
            fnl_prev[z] = 0.0
    else:
        for z in range(fnl_cnt):
            fnl_prev[fnl_idx[z]] = 0.0
    cnt = 0
    for i in range(m):
        for a in range(el_nt[i]):
            li = el_li[i, a]
            fnl_prev[li] += el_bv[i, a] * psi[i]
            fnl_idx[cnt] = li
            cnt += 1
    return cnt


@njit(inline="always")
def accept_track(r: FloatArray, MCp: Any, MCi: Any, MCv: FloatArray, coef: FloatArray, dt: float,
                 du: FloatArray, dv: FloatArray, da: FloatArray, tMu: FloatArray, tMv: FloatArray,
                 tMa: FloatArray, tCu: FloatArray, tCv: FloatArray, tCa: FloatArray, rhs: FloatArray,
                 ustar: FloatArray, pmv: FloatArray, pcv: FloatArray) -> None:
    """The track's corrected state ``r`` accepted (Newmark update of du, dv, da), its images
    M·u and C·u by one product over the paired rows (``MCv`` (nnz, 4) = [M, C of row 2p, M, C
    of row 2p+1] on the pattern ``MCp, MCi``: one gather of r serves two rows), the
    other images by the Newmark recursion, and the next step's predictor right-hand side
    into ``rhs`` and ``ustar``, with K·u + f_nl = (rhs − a0 M·u)/(1+α) − a1 C·u (from
    K_eff·u = rhs − (1+α) f_nl: K·u itself is not stored)."""
    a0, a1, a2, a3, a4, a5 = coef[0], coef[1], coef[2], coef[3], coef[4], coef[5]
    alpha, gam = coef[6], coef[7]
    opa = 1.0 + alpha
    iopa = 1.0 / opa
    for p in range(MCp.shape[0] - 1):
        pm0 = 0.0
        pc0 = 0.0
        pm1 = 0.0
        pc1 = 0.0
        for q in range(MCp[p], MCp[p + 1]):
            x = r[MCi[q]]
            pm0 += MCv[q, 0] * x
            pc0 += MCv[q, 1] * x
            pm1 += MCv[q, 2] * x
            pc1 += MCv[q, 3] * x
        pmv[2 * p] = pm0
        pcv[2 * p] = pc0
        pmv[2 * p + 1] = pm1
        pcv[2 * p + 1] = pc1
    for i in range(r.shape[0]):
        un = r[i]
        an = a0 * (un - du[i]) - a2 * dv[i] - a3 * da[i]
        dv[i] = dv[i] + dt * ((1.0 - gam) * da[i] + gam * an)
        da[i] = an
        du[i] = un
        pm = pmv[i]
        pc = pcv[i]
        ma = a0 * (pm - tMu[i]) - a2 * tMv[i] - a3 * tMa[i]
        tMv[i] += dt * ((1.0 - gam) * tMa[i] + gam * ma)
        tMa[i] = ma
        tMu[i] = pm
        ca = a0 * (pc - tCu[i]) - a2 * tCv[i] - a3 * tCa[i]
        tCv[i] += dt * ((1.0 - gam) * tCa[i] + gam * ca)
        tCa[i] = ca
        tCu[i] = pc
        acc = (a0 * pm + a2 * tMv[i] + a3 * ma + opa * (a1 * pc + a4 * tCv[i] + a5 * ca)
               + alpha * (tCv[i] + (rhs[i] - a0 * pm) * iopa - a1 * pc))
        rhs[i] = acc
        ustar[i] = acc


@njit(inline="always")
def accept_supports(dnew: FloatArray, sp_k: FloatArray, sp_c: FloatArray, sp_gap: FloatArray, sp_nl: IntArray,
                    sp_ref: IntArray, sp_w: FloatArray, side_ptr: IntArray, side_q: IntArray,
                    coef: FloatArray,
                    dt: float, sd: FloatArray, svd: FloatArray, sad: FloatArray, in_set: IntArray,
                    fq: FloatArray, bal_rows: IntArray, bal_work: FloatArray) -> None:
    """The springs' new compressions ``dnew`` accepted (Newmark update of their rates), the
    next step's ``in_set`` (state differing from the static one), their forces, and the
    ballast force per side as a gather over its springs (``side_ptr / side_q``)."""
    a0, a2, a3, gam = coef[0], coef[2], coef[3], coef[7]
    for q in range(dnew.shape[0]):
        d = dnew[q]
        an = a0 * (d - sd[q]) - a2 * svd[q] - a3 * sad[q]
        vq = svd[q] + dt * ((1.0 - gam) * sad[q] + gam * an)
        sad[q] = an
        svd[q] = vq
        sd[q] = d
        nlq = sp_nl[q] == 1
        c_on = support_in_contact(d, sp_gap[q], nlq)
        in_set[q] = 1 if (nlq and (1 if c_on else 0) != sp_ref[q]) else 0
        f = sp_k[q] * support_stretch(d, sp_gap[q], nlq) + sp_c[q] * vq
        fq[q] = sp_w[q] * f if c_on else 0.0
    for z in range(bal_rows.shape[0]):
        acc = 0.0
        for t in range(side_ptr[z], side_ptr[z + 1]):
            acc += fq[side_q[t]]
        bal_work[bal_rows[z]] = acc


# ---- outputs ----------------------------------------------------------------------------------
@njit(inline="always")
def record_wheels(step: int, m_w: int, el_id: IntArray, el_nt: IntArray, el_li: IntArray, el_bv: FloatArray,
                  el_gff: FloatArray, psi: FloatArray, du: FloatArray, wheel_level: FloatArray,
                  psi_w: FloatArray, out_P: Any, out_wr: Any, pk_P: FloatArray) -> None:
    """Step ``step + 1``'s contact force and rail level under each wheel (level + in-element
    deflection g_ff ψ − b·Δu), and the peak contact forces."""
    for i in range(m_w):
        w = el_id[i]
        out_P[step + 1, w] = psi[i]
        psi_w[w] = psi[i]
        if psi[i] > pk_P[w]:
            pk_P[w] = psi[i]
        wr = wheel_level[w] + el_gff[i] * psi[i]
        for a in range(el_nt[i]):
            wr -= el_bv[i, a] * du[el_li[i, a]]
        out_wr[step + 1, w] = wr


@njit(inline="always")
def record_seats(rec: bool, irec: int, du: FloatArray, seat_p: IntArray, seat_i: IntArray, seat_x: FloatArray,
                 seat_row: IntArray, seat_s: FloatArray, bal_rows: IntArray, bal_work: FloatArray,
                 out_seat: Any, out_bal: Any, pk_seat_max: FloatArray, pk_seat_min: FloatArray,
                 pk_bal: FloatArray, seat_val: FloatArray) -> None:
    """The seat displacements (static + S·Δu) and the ballast forces into their peaks, and
    into the histories' row ``irec`` when ``rec``."""
    for i in range(seat_row.shape[0]):
        acc = seat_s[i]
        for z in range(seat_p[i], seat_p[i + 1]):
            acc += seat_x[z] * du[seat_i[z]]
        seat_val[i] = acc
        k = seat_row[i]
        if acc > pk_seat_max[k]:
            pk_seat_max[k] = acc
        if acc < pk_seat_min[k]:
            pk_seat_min[k] = acc
    nb = bal_rows.shape[0]
    for z in range(nb):
        zz = bal_rows[z]
        if bal_work[zz] > pk_bal[zz]:
            pk_bal[zz] = bal_work[zz]
    if rec:
        for i in range(seat_row.shape[0]):
            out_seat[irec, seat_row[i]] = seat_val[i]
        for z in range(nb):
            zz = bal_rows[z]
            out_bal[irec, zz] = bal_work[zz]


@njit(inline="always")
def record_connections(rec: bool, irec: int, du: FloatArray, cv_p: IntArray, cv_i: IntArray, cv_x: FloatArray,
                       cr_p: IntArray, cr_i: IntArray, cr_x: FloatArray, conn_row: IntArray,
                       conn_kv: FloatArray,
                       conn_kr: FloatArray, conn_sv: FloatArray, conn_sr: FloatArray, out_cf: Any,
                       out_ct: Any,
                       pk_cf: FloatArray, pk_ct: FloatArray) -> None:
    """The connection force k_v (static + B_v·Δu) and torque k_r (static + B_r·Δu) of each
    joint into their peaks (absolute), and into the histories' row ``irec`` when ``rec``."""
    for i in range(conn_row.shape[0]):
        fv = conn_sv[i]
        for z in range(cv_p[i], cv_p[i + 1]):
            fv += conn_kv[i] * cv_x[z] * du[cv_i[z]]
        tr = conn_sr[i]
        for z in range(cr_p[i], cr_p[i + 1]):
            tr += conn_kr[i] * cr_x[z] * du[cr_i[z]]
        k = conn_row[i]
        if abs(fv) > pk_cf[k]:
            pk_cf[k] = abs(fv)
        if abs(tr) > pk_ct[k]:
            pk_ct[k] = abs(tr)
        if rec:
            out_cf[irec, k] = fv
            out_ct[irec, k] = tr
