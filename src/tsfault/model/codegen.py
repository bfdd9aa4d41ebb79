"""Straight-line numba source from the parts of a setup.

The simulator specialises its time loop to each setup: every component (plant, premises,
controller, estimator, derivative estimator, fault reconstruction) writes the Python source of
its share of one right-hand-side evaluation into a :class:`CodeWriter`. The writer keeps the
three named layouts of the generated function in one place:

* **run-time parameters** ``pf`` (float64) and ``pi`` (int64): every number a study may vary
  (gains, τ, the constants of the plant's equations, membership breakpoints) is a named block
  of these flat vectors, so a sweep or a Monte Carlo over them reuses the compiled code;
* **work vectors** ``wk``: named scratch vectors (``y``, ``u``, ``h``, …) allocated once per run;
* **imports**: the compiled helpers (public ``numba.njit`` functions of tsfault modules) that the
  source calls.

Expressions arrive as :class:`~tsfault.model.tape.Tape` (sympy → common-subexpression
elimination → tape) and leave as one assignment per instruction, in the tape's order: the
generated code performs exactly the tape's floating-point operations, so it gives the tape
interpreter's numbers to the last bit. Nothing the user wrote is executed: the source is built
from opcodes, register numbers and ``repr`` of floats only.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from tsfault.model.layout import Block, Layout
from tsfault.model.tape import (
    ABS,
    ACOS,
    ADD,
    ASIN,
    ASINC,
    ATAN,
    ATAN2,
    ATANC,
    COPY,
    COS,
    COSH,
    DIV,
    EXP,
    HEAVISIDE,
    IPOW,
    LOG,
    MAX,
    MIN,
    MUL,
    NEG,
    POW,
    SIGN,
    SIN,
    SINC,
    SINH,
    SINHC,
    SQRT,
    SUB,
    TAN,
    TANH,
    TANHC,
    Tape,
)

_ATOM = re.compile(r"[A-Za-z_][A-Za-z_0-9]*(\[[A-Za-z_0-9, +*]+\])?")
_NAME = re.compile(r"[A-Za-z_][A-Za-z_0-9]*")
_BIN = {MUL: "*", ADD: "+", SUB: "-", DIV: "/"}
_CALL = {
    SIN: "math.sin",
    COS: "math.cos",
    TAN: "math.tan",
    EXP: "math.exp",
    TANH: "math.tanh",
    ATAN: "math.atan",
    SINH: "math.sinh",
    COSH: "math.cosh",
    ABS: "abs",
}
# the tape interpreter's guarded forms, copied so both give the same numbers
_GUARDED = {
    LOG: "(math.log({a}) if {a} > 0.0 else (-math.inf if {a} == 0.0 else math.nan))",
    SQRT: "(math.sqrt({a}) if {a} >= 0.0 else math.nan)",
    SIGN: "(1.0 if {a} > 0.0 else (-1.0 if {a} < 0.0 else 0.0))",
    HEAVISIDE: "(1.0 if {a} > 0.0 else (0.0 if {a} < 0.0 else 0.5))",
    ASIN: "(math.asin({a}) if -1.0 <= {a} <= 1.0 else math.nan)",
    ACOS: "(math.acos({a}) if -1.0 <= {a} <= 1.0 else math.nan)",
    MIN: "({a} if {a} < {b} else {b})",
    MAX: "({a} if {a} > {b} else {b})",
    ATAN2: "math.atan2({a}, {b})",
    POW: "{a} ** {b}",
    SINC: "(math.sin({a}) / {a} if {a} != 0.0 else 1.0)",
    TANHC: "(math.tanh({a}) / {a} if {a} != 0.0 else 1.0)",
    SINHC: "(math.sinh({a}) / {a} if {a} != 0.0 else 1.0)",
    ATANC: "(math.atan({a}) / {a} if {a} != 0.0 else 1.0)",
    ASINC: "((math.asin({a}) / {a} if {a} != 0.0 else 1.0) if -1.0 <= {a} <= 1.0 else math.nan)",
}


# -- the vocabulary of generated code: sizes and the names every component may read ---------


@dataclass(frozen=True)
class Dims:
    """Sizes of a setup: states ``n``, inputs ``m``, outputs ``p``, rules ``L``."""

    n: int
    m: int
    p: int
    L: int


class Names:
    """Names that the generated right-hand side binds before the components' code.

    ``t`` time; ``x`` (n,) the plant state (recorded in data mode); ``xs`` (n_e,) and ``dxs``
    (n_e,) the estimator's states and their derivative; ``ds_states`` (n_d,) and ``dds`` the
    derivative estimator's; ``xe`` (n,) the state estimate ``x̂``; ``y`` (p,) the measured output;
    ``u`` (m,) the input; ``h`` (L,) the rule weights (7)-(8); ``d`` (a + 1, p) the output and its
    estimated derivatives, ``d[k, j] = y_j^{(k)}``; ``muhat`` (m,) the fault estimate (NaN without
    a reconstruction); ``xc`` (n_c,) and ``dxc`` a controller's own states (e.g. the integrator
    of :class:`tsfault.control.pi.PIController`) and their derivative, bound only for a
    controller that has some; ``dist`` (q,) the plant's disturbance inputs ``d(t)``, bound only
    in closed loop for a plant that has some and read only by an estimator that is told they
    are known (e.g. ``NonlinearInverseObserver(disturbance="known")``).
    """

    t = "t"
    x = "x"
    xs = "xs"
    dxs = "dxs"
    ds_states = "xd"
    dds = "dxd"
    xe = "xe"
    y = "y"
    u = "u"
    h = "h"
    d = "d"
    muhat = "muhat"
    xc = "xc"
    dxc = "dxc"
    dist = "dist"


class CodeWriter:
    """Collects the source lines, parameter blocks, work vectors and imports of one function.

    Generated code reads and writes named blocks by flat indexing with literal offsets
    (:meth:`at`), not through array views: a view costs two atomic reference-count updates per
    evaluation, which dominates a small right-hand side.
    """

    def __init__(self) -> None:
        self.pf = Layout("pf")
        self.pi = Layout("pi")
        self.wk = Layout("wk")
        self.pf_values: dict[str, np.ndarray] = {}
        self.pi_values: dict[str, np.ndarray] = {}
        self.imports: dict[str, str] = {}  # local name -> "module:function"
        self.names: dict[str, tuple[str, Block]] = {}  # block name -> (vector, block)
        self.lines: list[str] = []
        self._indent = 1

    # -- layouts -------------------------------------------------------------------------------
    def bind(self, name: str, vector: str, block: Block) -> None:
        """Make block ``name`` of ``vector`` (e.g. a block of the state ``s``) addressable."""
        if name in self.names:
            raise ValueError(f"name {name!r} bound twice")
        self.names[name] = (vector, block)

    def param(self, name: str, values, *, integer: bool = False) -> str:
        """A run-time parameter block named ``name`` holding ``values``; returns ``name``."""
        arr = np.ascontiguousarray(values, dtype=np.int64 if integer else float)
        if arr.ndim == 0:
            arr = arr.reshape(1)
        layout, store = (self.pi, self.pi_values) if integer else (self.pf, self.pf_values)
        self.bind(name, layout.vector, layout.add(name, arr.shape))
        store[name] = arr
        return name

    def work(self, name: str, shape: tuple[int, ...] | int) -> str:
        """A scratch block named ``name`` (contents undefined at entry); returns ``name``."""
        self.bind(name, "wk", self.wk.add(name, shape))
        return name

    def at(self, name: str, *index) -> str:
        """Source of element ``name[index]`` (ints or source expressions), flat-indexed."""
        vector, block = self.names[name]
        if len(index) != len(block.shape):
            raise ValueError(f"{name} has shape {block.shape}; indexed with {index}")
        const, terms = block.offset, []
        stride = 1
        for size, idx in zip(reversed(block.shape), reversed(index), strict=True):
            if isinstance(idx, int):
                const += idx * stride
            else:
                idx = str(idx) if _NAME.fullmatch(str(idx)) else f"({idx})"
                terms.append(idx if stride == 1 else f"{idx} * {stride}")
            stride *= size
        parts = [*reversed(terms), str(const)] if const or not terms else list(reversed(terms))
        return f"{vector}[{' + '.join(parts)}]"

    def view(self, name: str) -> str:
        """Source of an array view of block ``name`` (for compiled helpers that take arrays)."""
        vector, block = self.names[name]
        flat = f"{vector}[{block.offset}:{block.stop}]"
        return flat if len(block.shape) == 1 else f"{flat}.reshape({block.shape!r})"

    def helper(self, func) -> str:
        """Import a public compiled helper into the generated module; returns its local name."""
        module, qual = func.__module__, func.__name__
        if qual.startswith("_"):
            raise ValueError(f"helper {module}.{qual} is private; expose a public name")
        have = self.imports.get(qual)
        if have is not None and have != f"{module}:{qual}":
            raise ValueError(f"two helpers named {qual!r}: {have} and {module}:{qual}")
        self.imports[qual] = f"{module}:{qual}"
        return qual

    # -- source --------------------------------------------------------------------------------
    def line(self, text: str) -> None:
        self.lines.append("    " * self._indent + text)

    def comment(self, text: str) -> None:
        self.line(f"# {text}")

    def indent(self) -> _Indent:
        return _Indent(self)

    def tape(self, tape: Tape, prefix: str, inputs: list[str], outputs: list[str]) -> None:
        """Inline ``tape`` with its input registers bound to ``inputs`` (source expressions) and
        its outputs assigned to ``outputs`` (source l-values). The constants become the run-time
        block ``{prefix}c``; temporaries are locals ``{prefix}{register}``."""
        if len(inputs) != tape.n_in:
            raise ValueError(f"tape {prefix!r} has {tape.n_in} inputs; got {len(inputs)}")
        if len(outputs) != tape.n_out:
            raise ValueError(f"tape {prefix!r} has {tape.n_out} outputs; got {len(outputs)}")
        n_in, n_c = tape.n_in, tape.consts.shape[0]
        consts = self.param(f"{prefix}c", tape.consts) if n_c else ""
        inputs = [v if _ATOM.fullmatch(v) else f"({v})" for v in inputs]

        def reg(r: int) -> str:
            if r < n_in:
                return inputs[r]
            if r < n_in + n_c:
                return self.at(consts, r - n_in)
            return f"{prefix}{r}"

        for op, d, a, b in tape.code.tolist():
            self.line(f"{reg(d)} = {_instruction(op, reg(a), b, reg)}")
        for j, r in enumerate(tape.out_idx.tolist()):
            self.line(f"{outputs[j]} = {reg(r)}")

    def body(self) -> list[str]:
        return list(self.lines)

    def section(self) -> _Section:
        """``with w.section() as lines:`` the lines written inside go to ``lines`` (the body of
        another generated function over the same ``pf``, ``pi``, ``wk`` and bindings) instead
        of this function's body."""
        return _Section(self)


class _Section:
    def __init__(self, writer: CodeWriter) -> None:
        self.writer = writer
        self.lines: list[str] = []

    def __enter__(self) -> list[str]:
        self.saved = self.writer.lines
        self.writer.lines = self.lines
        return self.lines

    def __exit__(self, *exc) -> None:
        self.writer.lines = self.saved


class _Indent:
    def __init__(self, writer: CodeWriter) -> None:
        self.writer = writer

    def __enter__(self) -> None:
        self.writer._indent += 1

    def __exit__(self, *exc) -> None:
        self.writer._indent -= 1


def _instruction(op: int, a: str, b: int, reg) -> str:
    """Source of one tape instruction (the same operations as :func:`tape.tape_run`)."""
    if op in _BIN:
        return f"{a} {_BIN[op]} {reg(b)}"
    if op == NEG:
        return f"-{a}"
    if op == COPY:
        return a
    if op == IPOW:
        return _ipow(a, b)
    if op in _CALL:
        return f"{_CALL[op]}({a})"
    if op in _GUARDED:
        return _GUARDED[op].format(a=a, b=reg(b) if op in (MIN, MAX, ATAN2, POW) else "")
    raise ValueError(f"unknown tape opcode {op}")


def _ipow(a: str, e: int) -> str:
    """``a ** e`` by the interpreter's squaring sequence, unrolled for the literal ``e``."""
    n = abs(e)
    result: str | None = None
    base = a
    while n > 0:
        if n & 1:
            result = base if result is None else f"({result} * {base})"
        n >>= 1
        if n:
            base = f"({base} * {base})"
    if result is None:
        return "1.0"
    return result if e >= 0 else f"(1.0 / {result})"
