"""Generated source against independent computations: the tape interpreter, numpy indexing."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
import sympy as sp

from tsfault.model.codegen import CodeWriter, Layout
from tsfault.model.tape import compile_tape


def _compile(writer: CodeWriter, n_in: int):
    """Wrap the writer's lines in ``f(x, pf, out)`` and compile it with numba."""
    src = "def f(x, pf, out):\n" + "\n".join(writer.body()) + "\n"
    space = {"math": math}
    exec(compile(src, "<generated>", "exec"), space)  # the test's own generated source
    return numba.njit(error_model="numpy")(space["f"])


X, Y, Z = sp.symbols("x y z")
EXPRS = [
    sp.sin(X) * sp.cos(Y) + sp.tan(Z / 7),
    sp.exp(-(X**2)) - sp.log(sp.Abs(Y) + 0.5) + sp.sqrt(Z**2 + 1),
    sp.tanh(X) + sp.atan(Y) + sp.atan2(Y, X),
    sp.asin(sp.sin(X) / 2) + sp.acos(sp.cos(Y) / 3) + sp.sinh(Z / 5) - sp.cosh(X / 4),
    sp.Min(X, Y, Z) + sp.Max(X, Y) + sp.Heaviside(X) + sp.sign(Y),
    X**5 + Y ** (-3) + Z**0 + X ** sp.Rational(1, 3) * 0 + sp.Abs(X) ** 1.7,
    1 / sp.sqrt(sp.Abs(Z) + 2) + 3 * X * Y - Z / 4,
    sp.log(X),  # negative inputs give NaN, zero gives -inf: the interpreter's guards
]


@pytest.mark.parametrize("k", range(len(EXPRS)))
def test_inlined_tape_equals_the_interpreter_bit_for_bit(k):
    tape = compile_tape([EXPRS[k]], (X, Y, Z))
    w = CodeWriter()
    w.tape(tape, "t_", [f"x[{i}]" for i in range(3)], ["out[0]"])
    f = _compile(w, 3)
    pf = w.pf.fill(w.pf_values)
    rng = np.random.default_rng(k)
    pts = np.vstack([rng.normal(0, 2, (200, 3)), [[0.0, 1.0, -1.0], [-1.0, 2.0, 0.0]]])
    for p in pts:
        out = np.empty(1)
        f(p, pf, out)
        ref = tape(p)
        assert np.array_equal(out, ref, equal_nan=True), (EXPRS[k], p, out, ref)


@pytest.mark.parametrize("e", [-7, -2, -1, 0, 1, 2, 3, 8, 13])
def test_integer_powers_follow_the_interpreter(e):
    tape = compile_tape([X**e], (X,))
    w = CodeWriter()
    w.tape(tape, "p_", ["x[0]"], ["out[0]"])
    f = _compile(w, 1)
    pf = w.pf.fill(w.pf_values)
    for v in (1.0000001, -1.3, 0.7, 3.1, -0.2):
        out = np.empty(1)
        f(np.array([v]), pf, out)
        assert out[0] == tape([v])[0]
        assert out[0] == pytest.approx(v**e, rel=1e-13)


def test_flat_indexing_agrees_with_numpy():
    w = CodeWriter()
    w.work("a", 5)
    w.param("b", np.arange(24.0).reshape(2, 3, 4))
    w.param("c", np.arange(6).reshape(3, 2), integer=True)
    blk = w.pf["b"]
    for idx in [(0, 0, 0), (1, 2, 3), (1, 0, 2)]:
        flat = blk.offset + int(np.ravel_multi_index(idx, blk.shape))
        assert w.at("b", *idx) == f"pf[{flat}]"
    # symbolic indices: evaluate the emitted expression for every index
    expr = w.at("b", "i", "j + 1", "k")[3:-1]
    for i in range(2):
        for j in range(2):
            for k in range(4):
                got = eval(expr, {"i": i, "j": j, "k": k})  # our own index arithmetic
                assert got == blk.offset + int(np.ravel_multi_index((i, j + 1, k), blk.shape))
    assert w.at("c", 2, 1) == f"pi[{w.pi['c'].offset + 5}]"


def test_layout_refuses_a_block_twice_and_wrong_shapes():
    lay = Layout("v")
    lay.add("x", (2, 2))
    with pytest.raises(ValueError, match="allocated twice"):
        lay.add("x", 3)
    with pytest.raises(ValueError, match=r"has shape \(3,\); expected \(2, 2\)"):
        lay.fill({"x": np.zeros(3)})
