"""Compile sympy expressions into a flat instruction tape: the intermediate form of every
expression the simulator runs.

A plant, a controller or an inverse system given as sympy expressions becomes a tape (an integer
instruction array and a constant array, after common-subexpression elimination).
:mod:`tsfault.model.codegen` turns a tape into straight-line numba source for the time loop of
one setup, one assignment per instruction, with the constants as run-time parameters (so a plant
with other parameter values reuses the compiled loop); :func:`tape_run` evaluates a tape
directly, for Python-side use. Nothing generated from user text is executed as Python code: the
source is built from opcodes and register numbers only.

The tape is a register machine. Registers ``[0, n_in)`` hold the inputs, ``[n_in, n_in +
n_const)`` the constants, the rest the temporaries. Every instruction is a row
``(opcode, dst, a, b)`` of an int64 array of shape ``(n_instr, 4)``; ``a`` and ``b`` are register
indices, except for ``IPOW`` where ``b`` is the integer exponent. Common subexpressions are
shared (``sympy.cse``), so an expression used by several outputs is computed once.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field

import numba
import numpy as np
import sympy as sp

from tsfault.cache import numba_load
from tsfault.errors import ExpressionError, ShapeError
from tsfault.model.removable import (
    AsinRatio,
    AtanRatio,
    SinhRatio,
    SinRatio,
    TanhRatio,
    define_by_limit,
)

# --- opcodes ------------------------------------------------------------------------------------
MUL, ADD, SUB, DIV, NEG, IPOW, POW, COPY = 0, 1, 2, 3, 4, 5, 6, 7
SIN, COS, TAN, EXP, LOG, SQRT, ABS, SIGN, TANH = 10, 11, 12, 13, 14, 15, 16, 17, 18
ATAN, ASIN, ACOS, SINH, COSH, ATAN2, MIN, MAX, HEAVISIDE = 19, 20, 21, 22, 23, 24, 25, 26, 27
#: f(a)/a, 1 at a = 0 (removable singularities, :mod:`tsfault.model.removable`)
SINC, TANHC, SINHC, ATANC, ASINC = 28, 29, 30, 31, 32

_UNARY = {
    sp.sin: SIN,
    sp.cos: COS,
    sp.tan: TAN,
    sp.exp: EXP,
    sp.log: LOG,
    sp.Abs: ABS,
    sp.sign: SIGN,
    sp.tanh: TANH,
    sp.atan: ATAN,
    sp.asin: ASIN,
    sp.acos: ACOS,
    sp.sinh: SINH,
    sp.cosh: COSH,
}
_BINARY = {sp.atan2: ATAN2}
_NARY = {sp.Min: MIN, sp.Max: MAX}

#: Names of the functions a tape can evaluate (the same set the config parser accepts).
SUPPORTED_FUNCTIONS = (
    *sorted(f.__name__ for f in (*_UNARY, *_BINARY, *_NARY, sp.Heaviside)),
    "sqrt",
)
# the quotients defined by their limit at 0: produced by the compiler, never written by a user
_UNARY.update(
    {SinRatio: SINC, TanhRatio: TANHC, SinhRatio: SINHC, AtanRatio: ATANC, AsinRatio: ASINC}
)


@numba.njit(cache=True, error_model="numpy")
def tape_run(code, regs, out_idx, out):
    """Run a tape: ``regs`` (n_regs,) holds inputs and constants; writes ``out`` (n_out,)."""
    for k in range(code.shape[0]):
        op = code[k, 0]
        d = code[k, 1]
        a = regs[code[k, 2]]
        if op == MUL:
            regs[d] = a * regs[code[k, 3]]
        elif op == ADD:
            regs[d] = a + regs[code[k, 3]]
        elif op == SUB:
            regs[d] = a - regs[code[k, 3]]
        elif op == DIV:
            regs[d] = a / regs[code[k, 3]]
        elif op == NEG:
            regs[d] = -a
        elif op == IPOW:
            e = code[k, 3]
            n = e if e >= 0 else -e
            r = 1.0
            base = a
            while n > 0:  # exponentiation by squaring
                if n & 1:
                    r *= base
                base *= base
                n >>= 1
            regs[d] = r if e >= 0 else 1.0 / r
        elif op == POW:
            regs[d] = a ** regs[code[k, 3]]
        elif op == COPY:
            regs[d] = a
        elif op == SIN:
            regs[d] = math.sin(a)
        elif op == COS:
            regs[d] = math.cos(a)
        elif op == TAN:
            regs[d] = math.tan(a)
        elif op == EXP:
            regs[d] = math.exp(a)
        elif op == LOG:
            regs[d] = math.log(a) if a > 0.0 else (-math.inf if a == 0.0 else math.nan)
        elif op == SQRT:
            regs[d] = math.sqrt(a) if a >= 0.0 else math.nan
        elif op == ABS:
            regs[d] = abs(a)
        elif op == SIGN:
            regs[d] = 1.0 if a > 0.0 else (-1.0 if a < 0.0 else 0.0)
        elif op == TANH:
            regs[d] = math.tanh(a)
        elif op == ATAN:
            regs[d] = math.atan(a)
        elif op == ASIN:
            regs[d] = math.asin(a) if -1.0 <= a <= 1.0 else math.nan
        elif op == ACOS:
            regs[d] = math.acos(a) if -1.0 <= a <= 1.0 else math.nan
        elif op == SINH:
            regs[d] = math.sinh(a)
        elif op == COSH:
            regs[d] = math.cosh(a)
        elif op == ATAN2:
            regs[d] = math.atan2(a, regs[code[k, 3]])
        elif op == MIN:
            b = regs[code[k, 3]]
            regs[d] = a if a < b else b
        elif op == MAX:
            b = regs[code[k, 3]]
            regs[d] = a if a > b else b
        elif op == HEAVISIDE:
            regs[d] = 1.0 if a > 0.0 else (0.0 if a < 0.0 else 0.5)
        elif op == SINC:
            regs[d] = math.sin(a) / a if a != 0.0 else 1.0
        elif op == TANHC:
            regs[d] = math.tanh(a) / a if a != 0.0 else 1.0
        elif op == SINHC:
            regs[d] = math.sinh(a) / a if a != 0.0 else 1.0
        elif op == ATANC:
            regs[d] = math.atan(a) / a if a != 0.0 else 1.0
        elif op == ASINC:
            regs[d] = (math.asin(a) / a if a != 0.0 else 1.0) if -1.0 <= a <= 1.0 else math.nan
    for j in range(out_idx.shape[0]):
        out[j] = regs[out_idx[j]]


@numba.njit(cache=True, error_model="numpy")
def tape_rows(code, regs, out_idx, X, out):  # pragma: no cover - compiled
    """:func:`tape_run` at every row of ``X`` (N, n_in) into ``out`` (N, n_out). In this file,
    beside ``tape_run``: numba's disk cache is invalidated by its own file only, so a caller in
    another module would keep stale code when the opcodes change."""
    n_in = X.shape[1]
    for k in range(X.shape[0]):
        for j in range(n_in):
            regs[j] = X[k, j]
        tape_run(code, regs, out_idx, out[k])


@dataclass(frozen=True)
class Tape:
    """A compiled list of expressions ``out = F(inputs)``.

    ``code`` (n_instr, 4) int64, ``consts`` (n_const,) float64, ``out_idx`` (n_out,) int64;
    ``n_regs`` registers in all. Use :meth:`registers` to get a register file with the
    constants loaded, then write the inputs into ``regs[:n_in]`` and call :func:`tape_run`.
    """

    code: np.ndarray
    consts: np.ndarray
    out_idx: np.ndarray
    n_in: int
    n_regs: int
    input_names: tuple[str, ...]
    output_exprs: tuple[str, ...] = field(repr=False, default=())

    @property
    def n_out(self) -> int:
        return int(self.out_idx.shape[0])

    def registers(self) -> np.ndarray:
        """A fresh register file (n_regs,) with the constants in place."""
        regs = np.zeros(max(self.n_regs, 1))
        regs[self.n_in : self.n_in + self.consts.shape[0]] = self.consts
        return regs

    def __call__(self, values) -> np.ndarray:
        """Evaluate at ``values`` (n_in,); returns (n_out,) float64."""
        v = np.asarray(values, dtype=float).reshape(-1)
        if v.shape[0] != self.n_in:
            raise ShapeError(
                f"tape input has shape {v.shape}; expected ({self.n_in},) "
                f"for inputs {', '.join(self.input_names)}"
            )
        regs = self.registers()
        regs[: self.n_in] = v
        out = np.empty(self.n_out)
        tape_run(self.code, regs, self.out_idx, out)
        return out

    def rows(self, X) -> np.ndarray:
        """Evaluate at every row of ``X`` (N, n_in); returns (N, n_out) float64."""
        X = np.ascontiguousarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.n_in:
            raise ShapeError(
                f"tape rows have shape {X.shape}; expected (N, {self.n_in}) "
                f"for inputs {', '.join(self.input_names)}"
            )
        out = np.empty((X.shape[0], self.n_out))
        tape_rows(self.code, self.registers(), self.out_idx, X, out)
        return out


class _Emitter:
    def __init__(self, inputs: Sequence[sp.Symbol]):
        self.reg_of: dict[sp.Basic, int] = {s: i for i, s in enumerate(inputs)}
        self.n_in = len(inputs)
        self.consts: list[float] = []
        self.const_reg: dict[float, int] = {}
        self.instrs: list[tuple[int, int, int, int]] = []
        self.n_tmp = 0
        self.cse_syms: set[sp.Symbol] = set()

    # registers of temporaries are numbered after the constants, fixed at the end
    def _tmp(self) -> int:
        self.n_tmp += 1
        return -self.n_tmp  # placeholder, remapped in finish()

    def const(self, value: float) -> int:
        if not math.isfinite(value):
            raise ExpressionError(f"expression contains the non-finite constant {value}")
        key = float(value)
        if key not in self.const_reg:
            self.const_reg[key] = -(10**9) - len(self.consts)  # placeholder
            self.consts.append(key)
        return self.const_reg[key]

    def op(self, code: int, a: int, b: int = 0) -> int:
        d = self._tmp()
        self.instrs.append((code, d, a, b))
        return d

    def emit(self, e: sp.Basic) -> int:
        if e in self.reg_of:
            return self.reg_of[e]
        r = self._emit_new(e)
        self.reg_of[e] = r
        return r

    def _emit_new(self, e: sp.Basic) -> int:
        if isinstance(e, sp.Symbol):
            raise ExpressionError(f"unknown symbol {e!s} in expression")
        if e.is_Number or e in (sp.pi, sp.E):
            if e in (sp.nan, sp.zoo, sp.oo, -sp.oo):
                raise ExpressionError(f"expression contains {e} (a division by zero or infinity)")
            return self.const(float(e))
        if e.is_NumberSymbol:
            return self.const(float(e))
        if isinstance(e, sp.Add):
            terms = list(e.args)
            r = self.emit(terms[0])
            for t in terms[1:]:
                c, rest = t.as_coeff_Mul()
                if c.is_Number and c < 0:
                    r = self.op(SUB, r, self.emit(-t))
                else:
                    r = self.op(ADD, r, self.emit(t))
            return r
        if isinstance(e, sp.Mul):
            c, rest = e.as_coeff_Mul()
            if c == -1:
                return self.op(NEG, self.emit(rest))
            num, den = [], []
            for f in e.args:
                if isinstance(f, sp.Pow) and f.exp.is_Number and f.exp < 0:
                    den.append(sp.Pow(f.base, -f.exp))
                elif isinstance(f, sp.Rational) and not f.is_Integer:
                    if f.p != 1:
                        num.append(sp.Integer(f.p))
                    den.append(sp.Integer(f.q))
                else:
                    num.append(f)
            r = self._product(num) if num else self.const(1.0)
            if den:
                r = self.op(DIV, r, self._product(den))
            return r
        if isinstance(e, sp.Pow):
            base, ex = e.args
            if ex.is_Integer:
                return self.op(IPOW, self.emit(base), int(ex))
            if ex == sp.Rational(1, 2):
                return self.op(SQRT, self.emit(base))
            if ex == -sp.Rational(1, 2):
                return self.op(DIV, self.const(1.0), self.op(SQRT, self.emit(base)))
            return self.op(POW, self.emit(base), self.emit(ex))
        fn = e.func
        if fn in _UNARY and len(e.args) == 1:
            return self.op(_UNARY[fn], self.emit(e.args[0]))
        if fn is sp.Heaviside:
            return self.op(HEAVISIDE, self.emit(e.args[0]))
        if fn in _BINARY and len(e.args) == 2:
            return self.op(_BINARY[fn], self.emit(e.args[0]), self.emit(e.args[1]))
        if fn in _NARY:
            r = self.emit(e.args[0])
            for a in e.args[1:]:
                r = self.op(_NARY[fn], r, self.emit(a))
            return r
        raise ExpressionError(
            f"unsupported operation {fn.__name__} in {e}; supported functions: "
            f"{', '.join(SUPPORTED_FUNCTIONS)}"
        )

    def _product(self, factors: list[sp.Basic]) -> int:
        r = self.emit(factors[0])
        for f in factors[1:]:
            r = self.op(MUL, r, self.emit(f))
        return r

    def finish(self, outs: list[int]):
        n_c = len(self.consts)
        base_tmp = self.n_in + n_c

        def remap(r: int) -> int:
            if r >= 0:
                return r
            if r <= -(10**9):
                return self.n_in + (-(10**9) - r)
            return base_tmp + (-r - 1)

        code = np.array(
            [(c, remap(d), remap(a), b if c == IPOW else remap(b)) for c, d, a, b in self.instrs],
            dtype=np.int64,
        ).reshape(-1, 4)
        out_idx = np.array([remap(r) for r in outs], dtype=np.int64)
        consts = np.array(self.consts, dtype=float)
        return code, consts, out_idx, base_tmp + self.n_tmp


def compile_tape(exprs: Sequence, inputs: Sequence[sp.Symbol]) -> Tape:
    """Compile ``exprs`` (sympy expressions or numbers) into a :class:`Tape` over ``inputs``.

    Raises :class:`~tsfault.errors.ExpressionError` for a symbol not in ``inputs``, a
    non-finite constant, or a function outside :data:`SUPPORTED_FUNCTIONS`.
    """
    inputs = tuple(inputs)
    if len(set(inputs)) != len(inputs):
        raise ExpressionError(f"tape inputs are not distinct: {inputs}")
    for s in inputs:
        if not isinstance(s, sp.Symbol):
            raise ExpressionError(f"tape input {s!r} is not a sympy Symbol")
    exprs = [sp.sympify(e) if not isinstance(e, sp.Basic) else e for e in exprs]
    exprs = [define_by_limit(e) for e in exprs]
    for e in exprs:
        unknown = e.free_symbols - set(inputs)
        if unknown:
            names = ", ".join(sorted(str(s) for s in unknown))
            raise ExpressionError(
                f"expression {e} uses {names}, not among the inputs "
                f"({', '.join(str(s) for s in inputs) or 'none'})"
            )
    taken = {str(s) for s in inputs}
    cse_names = (sp.Symbol(f"_cse{k}") for k in range(10**9) if f"_cse{k}" not in taken)
    replacements, reduced = sp.cse(exprs, symbols=cse_names, order="none")
    em = _Emitter(inputs)
    for sym, sub in replacements:
        em.reg_of[sym] = em.emit(sub)
    outs = [em.emit(e) for e in reduced]
    code, consts, out_idx, n_regs = em.finish(outs)
    return Tape(
        code=code,
        consts=consts,
        out_idx=out_idx,
        n_in=len(inputs),
        n_regs=n_regs,
        input_names=tuple(str(s) for s in inputs),
        output_exprs=tuple(str(e) for e in exprs),
    )


# cached overloads load without numba's whole start-up (tsfault.cache.numba_load)
numba_load.light_loading(sys.modules[__name__])
