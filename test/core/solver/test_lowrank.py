"""The low-rank contact primitive (core/solver/lowrank.py) against a dense reference."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

from crossover_twin.core.solver import lowrank
from crossover_twin.core.solver.banded import BandedCholesky

PKG = Path(__file__).resolve().parents[3] / "crossover_twin"
HOME = PKG / "core" / "solver" / "lowrank.py"


def _banded_spd(rng: np.random.Generator, n: int, bw: int) -> sp.csr_matrix:
    """A random SPD matrix of half-bandwidth ``bw`` (diagonally dominant), shuffled so the
    banded factor has to find its band ordering."""
    A = np.zeros((n, n))
    for d in range(1, bw + 1):
        v = rng.uniform(-1.0, 1.0, n - d)
        A += np.diag(v, d) + np.diag(v, -d)
    A += np.diag(np.abs(A).sum(axis=1) + rng.uniform(0.1, 1.0, n))
    p = rng.permutation(n)
    return sp.csr_matrix(A[p][:, p] * 1e7)


def _case(seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    n, n_s, bw = int(rng.integers(30, 80)), int(rng.integers(6, 20)), int(rng.integers(1, 5))
    K = _banded_spd(rng, n, bw)
    B = np.zeros((n_s, n))  # each spring compresses two DOFs (a bearer end, the ground)
    for i in range(n_s):
        j = rng.choice(n, 2, replace=False)
        B[i, j] = rng.uniform(0.3, 1.0), rng.uniform(-0.5, 0.5)
    k = rng.uniform(2e7, 8e7, n_s)
    gap = np.where(rng.random(n_s) < 0.5, rng.uniform(0.0, 2e-3, n_s), 0.0)
    A0 = rng.random(n_s) < 0.6
    A = A0.copy()
    A[rng.choice(n_s, int(rng.integers(1, n_s)), replace=False)] ^= True
    f = rng.normal(0.0, 1e4, n)
    return K.toarray(), B, k, gap, A0, A, f


@pytest.mark.parametrize("seed", range(12))
def test_woodbury_equals_the_dense_solve_of_the_switched_springs(seed: int) -> None:
    """Factorise K₀ = K + Bᵀ diag(k A₀) B once (banded), switch the springs where A ≠ A₀ through
    the primitive, and compare with numpy's solve of the fully assembled K + Bᵀ diag(k A) B."""
    K, B, k, gap, A0, A, f = _case(seed)
    K0 = K + B.T @ np.diag(k * A0) @ B
    rhs0 = f + B.T @ (k * A0 * gap)
    fac = BandedCholesky(sp.csr_matrix(K0))
    u0 = fac.solve(rhs0)
    C = np.nonzero(A != A0)[0]
    Z = fac.solve(np.ascontiguousarray(B[C].T))  # (n, m) compliance columns K₀⁻¹ b_jᵀ
    Zr = np.ascontiguousarray(Z.T)  # row-major: row a is spring C[a]'s column
    Gr = np.ascontiguousarray((B @ Z).T)  # (m, n_s): row a = B K₀⁻¹ b_aᵀ
    G = np.ascontiguousarray(Gr.T)  # (n_s, m) indexed (spring, stored column)
    delta = np.where(A[C], k[C], -k[C])
    m = C.size
    M = np.empty((m, m))
    lowrank.capacitance(G, C, np.arange(m), delta, m, M)
    np.testing.assert_array_equal(M, lowrank.capacitance_matrix(G, C, np.arange(m), delta))
    y = gap[C] - (B @ u0)[C]
    assert lowrank.capacitance_solve(M, y)
    u = u0.copy()
    d = B @ u0
    for a in range(m):
        lowrank.axpy_row(u, Zr, a, y[a], 0, u.size)
        lowrank.axpy_row(d, Gr, a, y[a], 0, d.size)
    KA = K + B.T @ np.diag(k * A) @ B
    u_ref = np.linalg.solve(KA, f + B.T @ (k * A * gap))
    scale = np.max(np.abs(u_ref))
    np.testing.assert_allclose(u, u_ref, rtol=0.0, atol=1e-10 * scale)
    np.testing.assert_allclose(d, B @ u_ref, rtol=0.0, atol=1e-10 * scale)


def test_axpy_row_touches_only_its_range() -> None:
    out = np.zeros(10)
    Z = np.arange(30.0).reshape(3, 10)
    lowrank.axpy_row(out, Z, 1, -2.0, 3, 7)
    expect = np.zeros(10)
    expect[3:7] = -2.0 * Z[1, 3:7]
    np.testing.assert_array_equal(out, expect)


def test_a_switch_that_leaves_a_dof_unsupported_is_reported_singular() -> None:
    """One DOF held by one spring only: lifting it off makes K_A singular, M singular too."""
    k = 1e7
    G = np.array([[1.0 / k]])  # K₀ = k: the flexibility of the only spring
    M = lowrank.capacitance_matrix(G, np.array([0]), np.array([0]), np.array([-k]))
    assert M[0, 0] == 0.0
    with pytest.raises(np.linalg.LinAlgError):
        lowrank.capacitance_solve(M, np.array([1.0]))


def test_contact_set_history_and_union() -> None:
    d = np.array([1e-3, -1e-3, 2e-3, 0.5e-3])
    gap = np.array([0.0, 0.0, 1e-3, 1e-3])
    nl = np.array([True, True, True, False])
    old = np.array([True, True, True, True])
    new = np.empty(4, dtype=np.bool_)
    assert not lowrank.contact_set(d, gap, nl, old, new)
    np.testing.assert_array_equal(new, [True, False, True, True])  # d > gap, or linear
    assert lowrank.contact_set(d, gap, nl, new, new.copy())
    hist = np.array([[True, True, True, True], [True, False, True, True]])
    assert lowrank.in_history(hist, 2, new) and not lowrank.in_history(hist, 1, new)
    A = np.array([False, True, False, False])
    lowrank.union_into(A, new)
    np.testing.assert_array_equal(A, [True, True, True, True])


# -- every contact path uses the primitive, and nobody writes the capacitance out again ---------
SOLVER, CALIB = PKG / "core" / "solver", PKG / "core" / "calibration"
PATHS = {
    "static": [SOLVER / "_static_kernels.py", SOLVER / "static.py"],
    "passage": [SOLVER / "_stages.py"],
    "calibration": [CALIB / "_kernels.py", CALIB / "forward.py"],
}


def _lowrank_calls(source: str) -> set[str]:
    """Names of the primitive's functions imported from core.solver.lowrank and called."""
    tree = ast.parse(source)
    imported = {
        a.asname or a.name
        for node in ast.walk(tree)
        if isinstance(node, ast.ImportFrom) and node.module == "crossover_twin.core.solver.lowrank"
        for a in node.names
    }
    return {
        node.func.id
        for node in ast.walk(tree)
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in imported
    }


def _is_inverse(node: ast.AST) -> bool:
    """Whether ``node`` is ``1.0 / something``."""
    if not (isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div)):
        return False
    return isinstance(node.left, ast.Constant) and node.left.value == 1.0


def capacitance_copies(source: str) -> list[int]:
    """Lines that write a capacitance diagonal out: ``X[a, a] += 1.0 / δ`` (the same index
    twice) or ``np.diag(1.0 / δ)`` / ``X[np.diag_indices_from(X)] += 1.0 / δ``."""
    hits = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.AugAssign) and isinstance(node.op, ast.Add):
            val = node.value
            inv = _is_inverse(val)
            tgt = node.target
            if inv and isinstance(tgt, ast.Subscript):
                idx = tgt.slice
                if isinstance(idx, ast.Tuple) and len(idx.elts) == 2 \
                        and ast.dump(idx.elts[0]) == ast.dump(idx.elts[1]):
                    hits.append(node.lineno)
                if "diag_indices_from" in ast.dump(idx):
                    hits.append(node.lineno)
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "diag":
            if node.args and _is_inverse(node.args[0]):
                hits.append(node.lineno)
    return sorted(hits)


def test_the_capacitance_check_finds_a_copy() -> None:
    snippet = "S[a, a] += 1.0 / delta\nM = np.diag(1.0 / sk) + G\nS[np.diag_indices_from(S)] += 1.0 / d\n"
    assert capacitance_copies(snippet) == [1, 2, 3]
    assert capacitance_copies("S[a, b] += 1.0 / d\nx = np.diag(v)\nJ[i, i] += 1.0 + g\n") == []


def test_each_contact_path_calls_the_primitive() -> None:
    for path_name, files in PATHS.items():
        used = set().union(*(_lowrank_calls(f.read_text(encoding="utf-8")) for f in files))
        assert used, f"the {path_name} path does not call core/solver/lowrank.py"
    # the static and calibration paths switch springs through the capacitance matrix
    for path_name in ("static", "calibration"):
        used = set().union(*(_lowrank_calls(f.read_text(encoding="utf-8")) for f in PATHS[path_name]))
        assert {"capacitance", "capacitance_solve"} <= used or "capacitance_matrix" in used, path_name
        assert "axpy_row" in used, path_name


def test_the_capacitance_has_one_home() -> None:
    bad = [
        f"{p.relative_to(PKG.parent)}:{line}: capacitance diagonal (its home is core/solver/lowrank.py)"
        for p in sorted(PKG.rglob("*.py"))
        if p != HOME
        for line in capacitance_copies(p.read_text(encoding="utf-8"))
    ]
    assert not bad, "\n".join(bad)
