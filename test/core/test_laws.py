"""``core/laws.py``: each law against its reference, and each law written nowhere else.

The home check parses every module of ``crossover_twin`` and fails on a formula of one of the
laws outside ``core/laws.py``:

* Hertz: a power with exponent 1.5 (``x ** 1.5``, ``x ** -1.5``) or ``2/3`` (the inverse), or a
  product of 1.5 with a square root (the tangent stiffness);
* the tensionless gap spring: a comparison ``… > gap`` (the contact test) or
  ``np.maximum(… − gap, 0)`` (the stretch);
* eq. 5.2: a division by ``1 + 1e3 · …`` (the gap in mm);
* springs in series: ``1 / (1/a + 1/b)``;
* the Kelvin rule: a product divided by ``2π · f``.

The checker is tested on a snippet that holds each pattern, so it can fail.
"""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from crossover_twin.core import laws
from crossover_twin.core.contact import HertzContact, hertz_constant
from crossover_twin.core.layout import TrackParams

PKG = Path(__file__).resolve().parents[2] / "crossover_twin"
HOME = PKG / "core" / "laws.py"


# -- the laws against their references ----------------------------------------------------------
def test_hertz_is_the_three_halves_power_with_loss_of_contact() -> None:
    ch = HertzContact().c_h()
    for d in (1e-6, 2.5e-5, 1e-4):
        P, dP = laws.hertz(d, ch)
        assert P == pytest.approx(ch * d ** 1.5, rel=1e-14)
        h = 1e-6 * d  # central difference of the force
        fd = (laws.hertz(d + h, ch)[0] - laws.hertz(d - h, ch)[0]) / (2 * h)
        assert dP == pytest.approx(fd, rel=1e-7)
        assert laws.hertz_compression(P, ch) == pytest.approx(d, rel=1e-12)
    assert laws.hertz(0.0, ch) == (0.0, 0.0) and laws.hertz(-1e-5, ch) == (0.0, 0.0)
    assert laws.hertz_compression(-5.0, ch) == 0.0
    # 100 kN on a 0.46 m wheel compresses the contact by ~0.1 mm (C_H ≈ 1e11 N/m^1.5)
    assert 5e-5 < laws.hertz_compression(1e5, ch) < 1.5e-4
    # circular limit: crossed cylinders of equal radius = a sphere on a plane, 4/3 E* sqrt(R)
    Estar = 210e9 / (2 * (1 - 0.3**2))
    assert hertz_constant(0.3, 0.3) == pytest.approx(4.0 / 3.0 * Estar * math.sqrt(0.3), rel=1e-6)
    P_arr, dP_arr = laws.hertz_array(np.array([-1e-5, 1e-4]), np.array([ch, ch]))
    assert P_arr[0] == 0.0 and P_arr[1] == pytest.approx(laws.hertz(1e-4, ch)[0], rel=1e-15)


def test_the_gap_spring_is_tensionless_and_closes_at_the_gap() -> None:
    # eq. 5.1 / 5.3: no force until the compression exceeds the gap, then linear in d − gap
    assert not laws.support_in_contact(1.0e-3, 1.5e-3, True)
    assert not laws.support_in_contact(1.5e-3, 1.5e-3, True)
    assert laws.support_in_contact(1.6e-3, 1.5e-3, True)
    assert laws.support_stretch(1.0e-3, 1.5e-3, True) == 0.0
    assert laws.support_stretch(2.0e-3, 1.5e-3, True) == pytest.approx(0.5e-3, rel=1e-12)
    # tensionless without a gap: lifts off in tension
    assert not laws.support_in_contact(-1e-4, 0.0, True) and laws.support_stretch(-1e-4, 0.0, True) == 0.0
    # a linear spring is always in contact and pulls back in tension
    assert laws.support_in_contact(-1e-4, 0.0, False)
    assert laws.support_stretch(-1e-4, 0.0, False) == -1e-4
    d = np.array([[0.0, 2e-3], [-1e-4, 1e-4]])
    gap = np.array([1e-3, 0.0])
    nl = np.array([True, False])
    assert laws.support_in_contact_columns(d, gap, nl).tolist() == [[False, True], [True, True]]
    np.testing.assert_allclose(laws.support_stretch_columns(d, gap, nl), [[0.0, 1e-3], [-1e-4, 1e-4]])


def test_eq_5_2_divides_by_one_plus_the_gap_in_mm() -> None:
    k = 4e7
    assert laws.voided_stiffness(k, 0.0) == k
    assert laws.voided_stiffness(k, 1e-3) == pytest.approx(k / 2, rel=1e-12)  # 1 mm halves it
    assert laws.voided_stiffness(k, 3e-3) == pytest.approx(k / 4, rel=1e-12)
    np.testing.assert_allclose(laws.voided_stiffness_array(np.array([k, k]), np.array([0.0, 1e-3])),
                               [k, k / 2])


def test_usp_in_series_follows_eq_4_4_and_table_4_3() -> None:
    assert laws.series_stiffness(4e7, 4e7) == pytest.approx(2e7, rel=1e-12)
    assert laws.series_stiffness(4e7, math.inf) == 4e7  # no pad
    p = TrackParams()
    # 40 kN/mm trackbed under a 53.5 kN/mm soft USP: k_a k_b / (k_a + k_b)
    assert p.trackbed_k == 40e6 and p.usp_k("soft") == 53.5e6
    want = 40e6 * 53.5e6 / 93.5e6
    assert laws.series_stiffness(p.trackbed_k, p.usp_k("soft")) == pytest.approx(want, rel=1e-14)
    np.testing.assert_allclose(laws.series_stiffness_array(np.array([4e7, 4e7]), np.array([4e7, np.inf])),
                               [2e7, 4e7])


def test_kelvin_damping_gives_the_loss_factor_at_its_frequency() -> None:
    k, eta, f = 1.2e8, 0.6, 250.0  # rail pad, eq. 4.5
    c = laws.kelvin_damping(k, eta, f)
    assert c * 2 * math.pi * f / k == pytest.approx(eta, rel=1e-14)  # η = c ω / k at f
    assert c == pytest.approx(45837.0, rel=1e-4)
    np.testing.assert_allclose(laws.kelvin_damping_array(np.array([k]), eta, f), [c])


# -- the home check -----------------------------------------------------------------------------
def _num(node: ast.AST) -> float | None:
    """The value of a numeric literal, ``-literal`` or ``a / b`` of literals, else None."""
    v = node.value if isinstance(node, ast.Constant) else None
    if isinstance(v, int | float) and not isinstance(v, bool):
        return float(v)
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        v = _num(node.operand)
        return None if v is None else -v
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div):
        a, b = _num(node.left), _num(node.right)
        return None if a is None or b is None or b == 0 else a / b
    return None


def _names(node: ast.AST) -> set[str]:
    out: set[str] = set()
    for n in ast.walk(node):
        if isinstance(n, ast.Name):
            out.add(n.id)
        elif isinstance(n, ast.Attribute):
            out.add(n.attr)
    return out


def _factors(node: ast.AST) -> list[ast.AST]:
    """The factors of a product ``a * b * c`` (nested multiplications flattened)."""
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Mult):
        return _factors(node.left) + _factors(node.right)
    return [node]


def _is_call_to(node: ast.AST, name: str) -> bool:
    return isinstance(node, ast.Call) and name in _names(node.func)


def _is_gap(node: ast.AST) -> bool:
    """Whether ``node`` names a spring gap: ``gap``, ``sp_gap[q]``, ``self._gap``, ``sup.gap``."""
    while isinstance(node, ast.Subscript):
        node = node.value
    ident = node.id if isinstance(node, ast.Name) else node.attr if isinstance(node, ast.Attribute) else ""
    return ident.lower().endswith("gap")


def law_copies(source: str) -> list[tuple[int, str]]:
    """(line, law) of every formula of a law of ``core/laws.py`` in ``source``."""
    hits: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(source)):
        line = getattr(node, "lineno", 0)
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
            e = _num(node.right)
            if e is not None and (abs(abs(e) - 1.5) < 1e-12 or abs(abs(e) - 2.0 / 3.0) < 1e-12):
                hits.append((line, "Hertz power"))
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Mult):
            factors = _factors(node)
            if any(_num(f) == 1.5 for f in factors) and any(_is_call_to(f, "sqrt") for f in factors):
                hits.append((line, "Hertz tangent stiffness"))
        if isinstance(node, ast.Compare) and any(isinstance(op, ast.Gt) for op in node.ops):
            if any(_is_gap(c) for c in node.comparators):
                hits.append((line, "gap spring contact"))
        if _is_call_to(node, "maximum") and isinstance(node, ast.Call):
            if any(isinstance(a, ast.BinOp) and isinstance(a.op, ast.Sub) and _is_gap(a.right)
                   for a in node.args):
                hits.append((line, "gap spring stretch"))
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div):
            den, num = node.right, node.left
            if (isinstance(den, ast.BinOp) and isinstance(den.op, ast.Add) and _num(den.left) == 1.0
                    and isinstance(den.right, ast.BinOp) and isinstance(den.right.op, ast.Mult)
                    and 1000.0 in (_num(den.right.left), _num(den.right.right))):
                hits.append((line, "eq. 5.2"))
            if (_num(num) == 1.0 and isinstance(den, ast.BinOp) and isinstance(den.op, ast.Add)
                    and all(isinstance(t, ast.BinOp) and isinstance(t.op, ast.Div) and _num(t.left) == 1.0
                            for t in (den.left, den.right))):
                hits.append((line, "springs in series"))
            den_f = _factors(den)
            if (len(den_f) == 3 and _num(den_f[0]) == 2.0 and "pi" in _names(den_f[1])
                    and isinstance(num, ast.BinOp) and isinstance(num.op, ast.Mult)):
                hits.append((line, "Kelvin damping"))
    return hits


def test_the_checker_finds_each_law() -> None:
    snippet = "\n".join([
        "P = ch * d ** 1.5",
        "G = x ** -1.5",
        "d0 = (P / ch) ** (2.0 / 3.0)",
        "kt = 1.5 * ch * np.sqrt(d)",
        "a = d > sp_gap[q]",
        "phi = np.maximum(d - self._gap, 0.0)",
        "k = k / (1.0 + 1e3 * void)",
        "k = 1.0 / (1.0 / a + 1.0 / b)",
        "c = eta * k / (2.0 * math.pi * f)",
    ])
    found = [law for _, law in law_copies(snippet)]
    assert found.count("Hertz power") == 3
    for law in ("Hertz tangent stiffness", "gap spring contact", "gap spring stretch", "eq. 5.2",
                "springs in series", "Kelvin damping"):
        assert law in found, law
    # what is not a law: a gap on the left, a frequency from ω, a free exponent
    assert law_copies("x = v.gap > step\nf = w / (2 * np.pi)\ny = kb ** expo\nz = t > max_gap_s\n"
                      "a = 3.0 * P * K / (2.0 * np.pi * a * Estar)\n") == []


def test_each_law_has_one_home() -> None:
    bad = []
    for path in sorted(PKG.rglob("*.py")):
        if path == HOME:
            continue
        for line, law in law_copies(path.read_text(encoding="utf-8")):
            bad.append(f"{path.relative_to(PKG.parent)}:{line}: {law} (its home is core/laws.py)")
    assert not bad, "\n".join(bad)
