"""Translate the generated loop's Python (the numba subset that :mod:`tsfault.model.codegen`
and the estimators write) into C99, statement for statement.

The compiled loop is Python source: the generated ``rhs`` and ``update`` of
:mod:`tsfault.sim.specialise` and the public compiled helpers they call (membership grades,
interpolation, a kind's own helper such as ``rsmo_rhs``). :class:`Translator` reads that
source with :mod:`ast` (nothing is executed) and writes one C function per Python function and
per call signature: array arguments become pointers with their shapes known, integer and
boolean arguments given as literals become constants (so every loop bound is a constant and a
branch on a constant is decided here), and every floating-point operation is written in the
Python's order, so the C performs the same operations as the compiled loop.

What it accepts: assignments (also tuple and augmented), ``for … in range(…)`` with bounds
known here, ``if``/``elif``/``else``, ``return``, ``continue``, ``break``; arithmetic,
comparisons, ``and``/``or``/``not``, conditional expressions; ``math`` functions, ``abs``,
``min``, ``max``, ``float``, ``int``; element access and slices of flat vectors, ``.reshape``
and ``.shape``; calls of compiled helpers. Anything else is a :class:`Untranslatable` naming the
construct, the function and its line. Each translated function also carries its worst-case
operation count (:class:`Flops`): floating-point ``+ − × ÷`` and elementary function calls,
loops counted at their bounds, the costlier branch of each ``if``.
"""

from __future__ import annotations

import ast
import inspect
import math
import textwrap
from dataclasses import dataclass, field
from typing import Any, NoReturn

REAL, INT, BOOL = "real", "int", "bool"

#: ``math`` functions and their C99 names (double; ``f`` suffix in single precision).
_MATH = {
    "sin": "sin", "cos": "cos", "tan": "tan", "exp": "exp", "log": "log", "sqrt": "sqrt",
    "tanh": "tanh", "atan": "atan", "asin": "asin", "acos": "acos", "sinh": "sinh",
    "cosh": "cosh", "atan2": "atan2", "pow": "pow", "log1p": "log1p", "expm1": "expm1",
    "hypot": "hypot", "fabs": "fabs", "copysign": "copysign",
}  # fmt: skip
_RESERVED = {
    "auto", "break", "case", "char", "const", "continue", "default", "do", "double", "else",
    "enum", "extern", "float", "for", "goto", "if", "inline", "int", "long", "register",
    "restrict", "return", "short", "signed", "sizeof", "static", "struct", "switch", "typedef",
    "union", "unsigned", "void", "volatile", "while", "main", "y0", "y1", "yn", "j0", "j1",
    "jn", "gamma", "signbit", "isnan", "isinf", "isfinite", "floor", "ceil", "round", "fmin",
    "fmax", "NAN", "INFINITY", "abs", "labs", *_MATH,
}  # fmt: skip
_BINOP = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}
_CMP = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==", ast.NotEq: "!="}


class Untranslatable(Exception):
    """A construct of the compiled loop that the C translation does not cover."""


@dataclass(frozen=True)
class Precision:
    """The C floating type and how literals and ``math`` functions are spelt in it."""

    name: str  # "double" or "float"

    @property
    def ctype(self) -> str:
        return self.name

    def literal(self, value: float) -> str:
        if math.isnan(value):
            return "NAN"
        if math.isinf(value):
            return "INFINITY" if value > 0 else "-INFINITY"
        text = repr(float(value))
        if self.name == "float":
            import numpy as np

            with np.errstate(over="ignore"):
                single = float(np.float32(value))
            if math.isinf(single):  # beyond the float range: what the conversion gives
                return "INFINITY" if single > 0 else "-INFINITY"
            text = repr(single)
            if "e" not in text and "." not in text:
                text += ".0"
            return text + "f"
        return text

    def func(self, name: str) -> str:
        return _MATH[name] + ("f" if self.name == "float" else "")


@dataclass
class Flops:
    """Worst-case operations: floating ``+ − × ÷`` (``arith``) and elementary function calls."""

    arith: int = 0
    calls: int = 0

    def __iadd__(self, other: Flops) -> Flops:
        self.arith += other.arith
        self.calls += other.calls
        return self

    def scaled(self, k: int) -> Flops:
        return Flops(self.arith * k, self.calls * k)

    @staticmethod
    def worst(a: Flops, b: Flops) -> Flops:
        return Flops(max(a.arith, b.arith), max(a.calls, b.calls))


# -- what a Python name is bound to ----------------------------------------------------------


@dataclass(frozen=True)
class Scalar:
    """A run-time scalar held in the C variable ``c`` of type REAL/INT/BOOL."""

    c: str
    type: str


@dataclass(frozen=True)
class Const:
    """A value known when translating (a literal argument, a module constant)."""

    value: Any

    @property
    def type(self) -> str:
        if isinstance(self.value, bool):
            return BOOL
        return INT if isinstance(self.value, int) else REAL


@dataclass(frozen=True)
class Array:
    """A flat C array ``base`` (pointer expression) viewed with ``shape``; ``elem`` REAL/INT."""

    base: str
    shape: tuple[int, ...]
    elem: str = REAL
    const: bool = False  # a read-only global (parameters)

    def sig(self) -> tuple:
        return ("array", self.shape, self.elem, self.const)


@dataclass(frozen=True)
class Struct:
    """A tuple of named fields (the generated loop's signal tuple ``sig``)."""

    fields: dict


@dataclass(frozen=True)
class Func:
    """A compiled helper (its Python function)."""

    py: Any


@dataclass(frozen=True)
class Module:
    """A module whose attributes are helpers or constants (``math`` is handled apart)."""

    obj: Any


@dataclass
class Value:
    """A translated expression: C source and type (REAL/INT/BOOL), or a binding."""

    c: str
    type: str
    flops: Flops = field(default_factory=Flops)
    const: Any = None  # its value when known here
    interval: tuple[int, int] | None = None  # bounds of an integer whose value is not known


@dataclass
class CFunction:
    name: str
    source: str
    returns: str | None  # REAL/INT/BOOL or None (void)
    flops: Flops
    writes: frozenset[int]  # indices of the (Python) parameters whose arrays it writes
    passed: tuple[bool, ...]  # per Python parameter: a C argument (else a constant)


class Translator:
    """Translates Python functions into C functions of one module (names prefixed)."""

    def __init__(self, prefix: str, precision: Precision):
        self.prefix = prefix
        self.precision = precision
        self.functions: dict[tuple, CFunction] = {}  # signature -> translated
        self.order: list[CFunction] = []

    def ctype(self, t: str) -> str:
        return {REAL: self.precision.ctype, INT: "int64_t", BOOL: "int"}[t]

    # -- entry points -----------------------------------------------------------------------
    def translate_source(
        self, source: str, func: str, params: dict, cname: str, globals_: dict,
        *, restrict: bool = False,
    ) -> CFunction:
        """Translate function ``func`` of the module ``source`` with its parameters bound as
        ``params`` (name -> binding); ``globals_`` resolves the module's other names.
        ``restrict``: its array arguments are distinct arrays (C99 ``restrict``), as the
        loop's ``rhs`` and ``update`` are called."""
        tree = ast.parse(source)
        fn = next(
            (n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == func), None
        )
        if fn is None:
            raise Untranslatable(f"the generated loop has no function {func!r}")
        ft = _FunctionTranslator(self, fn, params, cname, globals_, where=func)
        ft.restrict = "restrict " if restrict else ""
        return ft.run()

    def helper(self, py, args: list) -> CFunction:
        """The C function of helper ``py`` for the arguments ``args`` (bindings)."""
        key = (py.__module__, py.__qualname__, tuple(_sig(a) for a in args))
        have = self.functions.get(key)
        if have is not None:
            return have
        fn = _parse_function(py)
        names = [a.arg for a in fn.args.args]
        if len(names) != len(args) or fn.args.vararg or fn.args.kwonlyargs:
            raise Untranslatable(
                f"helper {py.__qualname__} takes {len(names)} arguments; called with {len(args)}"
            )
        assigned = _assigned_names(fn)
        params: dict[str, Any] = {}
        for name, arg in zip(names, args, strict=True):
            if isinstance(arg, Array):
                arg = Array(_c_name(name), arg.shape, arg.elem, arg.const)
            elif not isinstance(arg, Const) or name in assigned:
                arg = Scalar(_c_name(name), arg.type)  # also a literal it reassigns
            params[name] = arg
        cname = f"{self.prefix}_{py.__name__}_{len(self.functions)}"
        where = f"{py.__module__}.{py.__qualname__}"
        glb = getattr(py, "py_func", py).__globals__
        out = _FunctionTranslator(self, fn, params, cname, glb, where=where).run()
        self.functions[key] = out
        self.order.append(out)
        return out


def source_globals(source: str) -> dict:
    """The names a generated module's ``import`` lines bind: ``math`` and the public compiled
    helpers of tsfault modules (imported here by module and name; nothing else is run)."""
    import importlib

    out: dict[str, Any] = {}
    for node in ast.parse(source).body:
        if isinstance(node, ast.Import) and any(a.name == "math" for a in node.names):
            out["math"] = math
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("tsfault."):
            mod = importlib.import_module(node.module or "")
            for a in node.names:
                out[a.asname or a.name] = getattr(mod, a.name)
    return out


def _sig(binding) -> tuple:
    if isinstance(binding, Array):
        return binding.sig()
    if isinstance(binding, Const):
        return ("const", type(binding.value).__name__, binding.value)
    if isinstance(binding, (Scalar, Value)):
        return ("scalar", binding.type)
    raise Untranslatable(f"cannot pass {binding!r} to a helper")


def _parse_function(py) -> ast.FunctionDef:
    func = getattr(py, "py_func", py)
    try:
        src = textwrap.dedent(inspect.getsource(func))
    except (OSError, TypeError) as exc:
        raise Untranslatable(f"the source of helper {func.__qualname__} is not available") from exc
    node = ast.parse(src).body[0]
    if not isinstance(node, ast.FunctionDef):
        raise Untranslatable(f"helper {func.__qualname__} is not a plain function")
    return node


def _target_names(target) -> list[str]:
    """The names an assignment target binds (not those read in a subscript)."""
    if isinstance(target, ast.Name):
        return [target.id]
    if isinstance(target, (ast.Tuple, ast.List)):
        return [n for t in target.elts for n in _target_names(t)]
    return []


def _assignments(fn: ast.FunctionDef) -> dict[str, int]:
    """How often each name is bound in ``fn`` (an augmented assignment or a loop counts 2)."""
    out: dict[str, int] = {}
    for node in ast.walk(fn):
        if isinstance(node, (ast.Assign, ast.AugAssign, ast.For)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for t in targets:
                for name in _target_names(t):
                    out[name] = out.get(name, 0) + (1 if isinstance(node, ast.Assign) else 2)
    return out


def _assigned_names(fn: ast.FunctionDef) -> set[str]:
    return set(_assignments(fn))


def _c_name(name: str) -> str:
    return f"{name}_" if name in _RESERVED or name.startswith("__") else name


class _FunctionTranslator:
    def __init__(self, tr: Translator, fn, params: dict, cname: str, globals_: dict, where: str):
        self.tr, self.fn, self.params, self.cname = tr, fn, dict(params), cname
        self.globals, self.where = globals_, where
        self.prec = tr.precision
        self.restrict = ""
        self.counts = _assignments(fn)

    # -- driver -----------------------------------------------------------------------------
    def run(self) -> CFunction:
        local_types: dict[str, str] = {}
        for _ in range(4):  # until the locals' types are stable (an int later assigned a real)
            self.local_types = dict(local_types)
            self.env: dict[str, Any] = {}
            self.intervals: dict[str, tuple[int, int]] = {}
            self.returns: str | None = None
            self.writes: set[str] = set()
            self.tmp = 0
            body, flops = self.block(self._body(), 1)
            if self.local_types == local_types:
                break
            local_types = self.local_types
        else:  # pragma: no cover - types settle in two passes
            raise Untranslatable(f"{self.where}: the types of its variables do not settle")
        args, passed, writes = [], [], set()
        for i, (name, b) in enumerate(self.params.items()):
            cn = _c_name(name)
            if isinstance(b, Array) and b.base == cn:
                const = "const " if name not in self.writes else ""
                args.append(f"{const}{self.tr.ctype(b.elem)} *{self.restrict}{cn}")
                if name in self.writes:
                    writes.add(i)
            elif isinstance(b, Scalar) and b.c == cn:
                args.append(f"{self.tr.ctype(b.type)} {cn}")
            elif isinstance(b, Struct):  # its arrays are arguments (the signal tables)
                for fname, fb in b.fields.items():
                    if isinstance(fb, Array) and fb.base == fname:
                        const = "const " if fname not in self.writes else ""
                        args.append(f"{const}{self.tr.ctype(fb.elem)} *{self.restrict}{fname}")
                passed.append(False)
                continue
            else:
                passed.append(False)
                continue
            passed.append(True)
        decls = [f"    {self.tr.ctype(t)} {_c_name(n)} = 0; (void){_c_name(n)};"
                 for n, t in sorted(self.local_types.items())]  # fmt: skip
        unused = [f"    (void){a.rsplit(' ', 1)[1].lstrip('*')};" for a in args]
        unused = [u.replace("(void)restrict ", "(void)") for u in unused]
        ret = "void" if self.returns is None else self.tr.ctype(self.returns)
        head = f"static {ret} {self.cname}({', '.join(args) or 'void'})"
        text = "\n".join([head + "\n{", *unused, *decls, *body, "}"])
        return CFunction(
            self.cname, text, self.returns, flops, frozenset(writes), tuple(passed)
        )

    def _body(self) -> list:
        body = list(self.fn.body)
        if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
            body = body[1:]  # the docstring
        return body

    def fail(self, node, what: str) -> NoReturn:
        line = getattr(node, "lineno", "?")
        raise Untranslatable(f"{self.where}, line {line}: {what} has no C translation")

    # -- statements -------------------------------------------------------------------------
    def block(self, stmts: list, depth: int) -> tuple[list[str], Flops]:
        lines: list[str] = []
        flops = Flops()
        for st in stmts:
            out, f, ends = self.stmt(st, depth)
            lines += out
            flops += f
            if ends:  # the rest is unreachable (a decided branch returned)
                break
        return lines, flops

    def stmt(self, st, depth: int) -> tuple[list[str], Flops, bool]:
        pad = "    " * depth
        if isinstance(st, ast.Assign):
            if len(st.targets) != 1:
                self.fail(st, "a chained assignment")
            self._flops = Flops()
            lines = self.assign(st.targets[0], st.value, pad)
            return lines, self._flops, False
        if isinstance(st, ast.AugAssign):
            op = _BINOP.get(type(st.op))
            if op is None:
                self.fail(st, f"augmented assignment {type(st.op).__name__}")
            target = self.lvalue(st.target)
            v = self.expr(st.value)
            tt = target.type
            flops = v.flops
            if REAL in (tt, v.type):
                flops = Flops(flops.arith + 1, flops.calls)
            if isinstance(st.target, ast.Name):
                self._set_type(st.target.id, REAL if REAL in (tt, v.type) or op == "/" else tt)
                target = self.lvalue(st.target)
            return [f"{pad}{target.c} {op}= {v.c};"], flops, False
        if isinstance(st, ast.For):
            return (*self.for_(st, depth), False)
        if isinstance(st, ast.If):
            return self.if_(st, depth)
        if isinstance(st, ast.Return):
            if st.value is None:
                return [f"{pad}return;"], Flops(), True
            v = self.expr(st.value)
            self.returns = REAL if REAL in (self.returns, v.type) else v.type
            return [f"{pad}return {v.c};"], v.flops, True
        if isinstance(st, ast.Expr):
            if isinstance(st.value, ast.Constant):
                return [], Flops(), False
            if not isinstance(st.value, ast.Call):
                self.fail(st, "an expression statement")
            v = self.expr(st.value, statement=True)
            return [f"{pad}{v.c};"], v.flops, False
        if isinstance(st, ast.Continue):
            return [f"{pad}continue;"], Flops(), True
        if isinstance(st, ast.Break):
            return [f"{pad}break;"], Flops(), True
        if isinstance(st, ast.Pass):
            return [], Flops(), False
        if isinstance(st, ast.Raise):
            self.fail(st, "a raise that a constant argument does not rule out")
        self.fail(st, type(st).__name__)
        raise AssertionError  # unreachable

    def assign(self, target, value, pad: str) -> list[str]:
        if isinstance(target, ast.Tuple):
            if not isinstance(value, ast.Tuple) or len(value.elts) != len(target.elts):
                self.fail(target, "an unpacking assignment of a non-tuple")
            names = {n.id for t in target.elts for n in ast.walk(t) if isinstance(n, ast.Name)}
            later = [
                {n.id for n in ast.walk(v) if isinstance(n, ast.Name)} for v in value.elts
            ]
            for i in range(len(target.elts)):
                if any(names & later[j] for j in range(i + 1, len(target.elts))):
                    self.fail(target, "a tuple assignment whose values read its targets")
            out: list[str] = []
            for t, part in zip(target.elts, value.elts, strict=True):
                out += self.assign(t, part, pad)
            return out
        v = self.expr(value)
        self._flops += v.flops
        if isinstance(target, ast.Name):
            if isinstance(v.c, str) and v.type in ("array", "struct", "func"):
                self.env[target.id] = v.const  # an alias of a binding: no code
                return []
            if target.id in self.params:
                self.fail(target, f"an assignment to the argument {target.id!r}")
            once = self.counts.get(target.id, 0) == 1
            if once and v.const is not None and v.type in (INT, BOOL):
                self.env[target.id] = Const(v.const)  # a constant: no variable
                return []
            self._set_type(target.id, v.type)
            self.intervals.pop(target.id, None)
            if once and v.interval is not None:
                self.intervals[target.id] = v.interval
            return [f"{pad}{_c_name(target.id)} = {v.c};"]
        lv = self.lvalue(target)
        self._flops += lv.flops
        return [f"{pad}{lv.c} = {v.c};"]

    def _set_type(self, name: str, t: str) -> None:
        have = self.local_types.get(name)
        if have is None or (have != REAL and t == REAL):
            self.local_types[name] = t if have is None or t == REAL else have

    def lvalue(self, node) -> Value:
        if isinstance(node, ast.Name):
            if node.id not in self.local_types:
                self.fail(node, f"a read of {node.id!r} before its assignment")
            return Value(_c_name(node.id), self.local_types[node.id])
        if isinstance(node, ast.Subscript):
            arr = self.binding(node.value)
            if not isinstance(arr, Array):
                self.fail(node, "a store into a non-array")
            if arr.const:
                self.fail(node, "a store into a read-only parameter vector")
            self.writes.add(_root(node.value))
            return self.element(node, arr)
        self.fail(node, "this assignment target")
        raise AssertionError

    def for_(self, st, depth: int) -> tuple[list[str], Flops]:
        pad = "    " * depth
        it = st.iter
        if not (
            isinstance(st.target, ast.Name)
            and isinstance(it, ast.Call)
            and isinstance(it.func, ast.Name)
            and it.func.id == "range"
            and not st.orelse
        ):
            self.fail(st, "a loop other than 'for name in range(...)'")
        args = [self.expr(a) for a in it.args]
        if any(a.type != INT for a in args):
            self.fail(st, "range() of a non-integer")
        lo, hi, step = (
            (Value("0", INT, const=0), args[0], Value("1", INT, const=1))
            if len(args) == 1
            else (args[0], args[1], args[2] if len(args) > 2 else Value("1", INT, const=1))
        )
        if step.const is None or step.const == 0:
            self.fail(st, "range() with a step that is not a non-zero constant")
        lo_b, hi_b = _bounds(lo), _bounds(hi)
        if lo_b is None or hi_b is None:
            self.fail(st, "a loop whose bound is not known before run time")
        s = int(step.const)
        if s > 0:
            trips = max(0, -(-(hi_b[1] - lo_b[0]) // s))
            var_iv = (lo_b[0], hi_b[1] - 1)
        else:
            trips = max(0, -(-(lo_b[1] - hi_b[0]) // -s))
            var_iv = (hi_b[0] + 1, lo_b[1])
        name = st.target.id
        self._set_type(name, INT)
        self.intervals[name] = var_iv
        v = _c_name(name)
        self.tmp += 1
        end = f"end_{self.tmp}"
        body, f = self.block(st.body, depth + 1)
        self.intervals.pop(name, None)
        cmp = "<" if s > 0 else ">"
        lines = [
            f"{pad}{{",
            f"{pad}    const int64_t {end} = {_literal(hi)};",
            f"{pad}    for ({v} = {_literal(lo)}; {v} {cmp} {end}; {v} += {s}) {{",
            *["    " + b for b in body],
            f"{pad}    }}",
            f"{pad}}}",
        ]
        total = Flops(lo.flops.arith + hi.flops.arith, lo.flops.calls + hi.flops.calls)
        total += f.scaled(trips)
        return lines, total

    def if_(self, st, depth: int) -> tuple[list[str], Flops, bool]:
        pad = "    " * depth
        cond = self.expr(st.test)
        if cond.const is not None:  # decided here: only the taken branch exists
            return (*self.block(st.body if cond.const else st.orelse, depth), _ends(
                st.body if cond.const else st.orelse))
        body, fb = self.block(st.body, depth + 1)
        lines = [f"{pad}if ({_outer_parens_off(cond.c)}) {{", *body]
        fe = Flops()
        if st.orelse:
            other, fe = self.block(st.orelse, depth + 1)
            lines += [f"{pad}}} else {{", *other]
        lines.append(f"{pad}}}")
        flops = Flops(cond.flops.arith, cond.flops.calls)
        flops += Flops.worst(fb, fe)
        return lines, flops, _ends(st.body) and bool(st.orelse) and _ends(st.orelse)

    # -- expressions ------------------------------------------------------------------------
    def binding(self, node):
        """What ``node`` (a name, attribute or slice) refers to, when it is not a number."""
        if isinstance(node, ast.Name):
            if node.id in self.env:
                return self.env[node.id]
            if node.id in self.params:
                return self.params[node.id]
            if node.id in self.local_types:
                return Scalar(_c_name(node.id), self.local_types[node.id])
            if node.id in self.globals:
                g = self.globals[node.id]
                if g is math or (inspect.ismodule(g) and g.__name__ == "numpy"):
                    return "math"  # numpy's scalar functions: those of math (np.sqrt, np.nan)
                if isinstance(g, (bool, int, float)):
                    return Const(g)
                if callable(g) and hasattr(g, "py_func"):
                    return Func(g)
                if inspect.ismodule(g):
                    return Module(g)
            if node.id in ("range", "abs", "min", "max", "float", "int", "True", "False"):
                return node.id
            self.fail(node, f"the name {node.id!r}")
        if isinstance(node, ast.Attribute):
            base = self.binding(node.value)
            if isinstance(base, Struct):
                if node.attr not in base.fields:
                    self.fail(node, f"the signal {node.attr!r}")
                return base.fields[node.attr]
            if isinstance(base, Module):
                g = getattr(base.obj, node.attr, None)
                if callable(g) and hasattr(g, "py_func"):
                    return Func(g)
                if isinstance(g, (bool, int, float)):
                    return Const(g)
            if base == "math":
                return ("math", node.attr)
            if isinstance(base, Array) and node.attr == "shape":
                return ("shape", base.shape)
            self.fail(node, f"the attribute .{node.attr}")
        if isinstance(node, ast.Subscript):
            base = self.binding(node.value)
            if isinstance(base, Array) and isinstance(node.slice, ast.Slice):
                return self.slice_(node, base)
            if isinstance(base, tuple) and base and base[0] == "shape":
                idx = self.expr(node.slice)
                if idx.const is None:
                    self.fail(node, "a shape indexed at run time")
                return Const(int(base[1][int(idx.const)]))
            return None
        if isinstance(node, ast.Call):
            f = node.func
            if isinstance(f, ast.Attribute) and f.attr == "reshape":
                base = self.binding(f.value)
                if not isinstance(base, Array):
                    self.fail(node, "reshape of a non-array")
                shape = tuple(int(self.const(a)) for a in _reshape_args(node))
                if math.prod(shape) != math.prod(base.shape):
                    self.fail(node, f"reshape of {base.shape} to {shape}")
                return Array(base.base, shape, base.elem, base.const)
        return None

    def const(self, node) -> Any:
        v = self.expr(node)
        if v.const is None:
            self.fail(node, "a value that must be known before run time")
        return v.const

    def slice_(self, node, arr: Array) -> Array:
        if len(arr.shape) != 1:
            self.fail(node, "a slice of a multi-dimensional array")
        sl = node.slice
        lo = 0 if sl.lower is None else int(self.const(sl.lower))
        hi = arr.shape[0] if sl.upper is None else int(self.const(sl.upper))
        if sl.step is not None or not 0 <= lo <= hi <= arr.shape[0]:
            self.fail(node, "this slice")
        base = arr.base if lo == 0 else f"({arr.base} + {lo})"
        return Array(base, (hi - lo,), arr.elem, arr.const)

    def element(self, node, arr: Array) -> Value:
        idx = node.slice
        items = list(idx.elts) if isinstance(idx, ast.Tuple) else [idx]
        if len(items) != len(arr.shape):
            self.fail(node, f"an index of {len(items)} into an array of shape {arr.shape}")
        parts, flops, const_off = [], Flops(), 0
        stride = 1
        for size, it in zip(reversed(arr.shape), reversed(items), strict=True):
            v = self.expr(it)
            if v.type != INT:
                self.fail(node, "a non-integer index")
            if v.const is not None:
                const_off += int(v.const) * stride
            else:
                parts.append(v.c if stride == 1 else f"({v.c}) * {stride}")
            stride *= size
        parts = list(reversed(parts))
        if const_off or not parts:
            parts.append(str(const_off))
        return Value(f"{arr.base}[{' + '.join(parts)}]", arr.elem, flops)

    def expr(self, node, statement: bool = False) -> Value:
        if isinstance(node, ast.Constant):
            c = node.value
            if isinstance(c, bool):
                return Value(str(int(c)), BOOL, const=c)
            if isinstance(c, int):
                return Value(str(c), INT, const=c)
            if isinstance(c, float):
                return Value(self.prec.literal(c), REAL, const=c)
            self.fail(node, f"the constant {c!r}")
        if isinstance(node, ast.Name) and node.id in ("True", "False"):
            return Value(str(int(node.id == "True")), BOOL, const=node.id == "True")
        if isinstance(node, (ast.Name, ast.Attribute, ast.Subscript)) or (
            isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
            and node.func.attr == "reshape"
        ):
            b = self.binding(node)
            if isinstance(b, Const):
                return self._const_value(b.value, node)
            if isinstance(b, Scalar):
                iv = self.intervals.get(node.id) if isinstance(node, ast.Name) else None
                return Value(b.c, b.type, interval=iv)
            if isinstance(b, tuple) and b[0] == "math":
                if b[1] in ("nan", "inf", "pi", "e"):
                    return Value(self.prec.literal(getattr(math, b[1])), REAL, const=None)
                self.fail(node, f"{ast.unparse(node)}")
            if isinstance(b, (Array, Struct, Func, Module)):
                return Value("", "array" if isinstance(b, Array) else "struct", const=b)
            if b is None and isinstance(node, ast.Subscript):
                arr = self.binding(node.value)
                if isinstance(arr, Array):
                    return self.element(node, arr)
            self.fail(node, "this expression")
        if isinstance(node, ast.BinOp):
            return self.binop(node)
        if isinstance(node, ast.UnaryOp):
            v = self.expr(node.operand)
            if isinstance(node.op, ast.USub):
                const = -v.const if v.const is not None else None
                return Value(f"(-{v.c})", v.type if v.type != BOOL else INT, v.flops, const)
            if isinstance(node.op, ast.UAdd):
                return v
            if isinstance(node.op, ast.Not):
                const = (not v.const) if v.const is not None else None
                return Value(f"(!{v.c})", BOOL, v.flops, const)
            self.fail(node, "this unary operator")
        if isinstance(node, ast.BoolOp):
            vals = [self.expr(v) for v in node.values]
            op = " && " if isinstance(node.op, ast.And) else " || "
            flops = Flops()
            for v in vals:
                flops += v.flops
            consts = [v.const for v in vals]
            const = None
            if all(c is not None for c in consts):
                const = all(consts) if op == " && " else any(consts)
            return Value("(" + op.join(v.c for v in vals) + ")", BOOL, flops, const)
        if isinstance(node, ast.Compare):
            return self.compare(node)
        if isinstance(node, ast.IfExp):
            cond, a, b = self.expr(node.test), self.expr(node.body), self.expr(node.orelse)
            if cond.const is not None:
                return a if cond.const else b
            t = REAL if REAL in (a.type, b.type) else a.type
            flops = Flops(cond.flops.arith, cond.flops.calls)
            flops += Flops.worst(a.flops, b.flops)
            return Value(f"({cond.c} ? {a.c} : {b.c})", t, flops)
        if isinstance(node, ast.Call):
            return self.call(node, statement)
        self.fail(node, type(node).__name__)
        raise AssertionError

    def _const_value(self, value, node) -> Value:
        if isinstance(value, bool):
            return Value(str(int(value)), BOOL, const=value)
        if isinstance(value, int):
            return Value(str(value), INT, const=value)
        if isinstance(value, float):
            return Value(self.prec.literal(value), REAL, const=value)
        self.fail(node, f"the constant {value!r}")
        raise AssertionError

    def binop(self, node) -> Value:
        a, b = self.expr(node.left), self.expr(node.right)
        flops = Flops(a.flops.arith + b.flops.arith, a.flops.calls + b.flops.calls)
        ints = a.type != REAL and b.type != REAL
        known = a.const is not None and b.const is not None
        op = type(node.op)
        if op in _BINOP and op is not ast.Div:
            if ints:
                const = _fold(op, a.const, b.const) if known else None
                iv = _interval(op, _bounds(a), _bounds(b))
                return Value(f"({a.c} {_BINOP[op]} {b.c})", INT, flops, const, iv)
            return Value(f"({a.c} {_BINOP[op]} {b.c})", REAL, Flops(flops.arith + 1, flops.calls))
        if op is ast.Div:
            ca = a.c if a.type == REAL else f"(({self.tr.ctype(REAL)}){a.c})"
            return Value(f"({ca} / {b.c})", REAL, Flops(flops.arith + 1, flops.calls))
        if op in (ast.FloorDiv, ast.Mod) and ints:
            fn = "floordiv" if op is ast.FloorDiv else "mod"
            const = _fold(op, a.const, b.const) if known else None
            return Value(f"{self.tr.prefix}_i{fn}({a.c}, {b.c})", INT, flops, const)
        if op is ast.Pow:
            if b.type != REAL and not (a.type == REAL and b.const is not None):
                self.fail(node, "a power with an integer exponent")
            if b.type != REAL:
                self.fail(node, "a power of a real to an integer exponent")
            return Value(
                f"{self.prec.func('pow')}({a.c}, {b.c})", REAL, Flops(flops.arith, flops.calls + 1)
            )
        self.fail(node, f"the operator {op.__name__} on these types")
        raise AssertionError

    def compare(self, node) -> Value:
        vals = [self.expr(node.left)] + [self.expr(c) for c in node.comparators]
        parts, flops, consts = [], Flops(), []
        for v in vals:
            flops += v.flops
        for i, op in enumerate(node.ops):
            c = _CMP.get(type(op))
            if c is None:
                self.fail(node, f"the comparison {type(op).__name__}")
            a, b = vals[i], vals[i + 1]
            parts.append(f"({a.c} {c} {b.c})")
            consts.append(
                _compare(type(op), a.const, b.const)
                if a.const is not None and b.const is not None
                else None
            )
        const = all(consts) if all(c is not None for c in consts) else None
        text = parts[0] if len(parts) == 1 else "(" + " && ".join(parts) + ")"
        return Value(text, BOOL, flops, const)

    def call(self, node, statement: bool) -> Value:
        f = self.binding(node.func)
        if node.keywords:
            self.fail(node, "a call with keyword arguments")
        if isinstance(f, tuple) and f[0] == "math":
            return self.math_call(node, f[1])
        if f in ("abs", "min", "max", "float", "int"):
            return self.builtin_call(node, f)
        if isinstance(f, Func):
            return self.helper_call(node, f, statement)
        self.fail(node, "this call")
        raise AssertionError

    def math_call(self, node, name: str) -> Value:
        args = [self.expr(a) for a in node.args]
        flops = Flops()
        for a in args:
            flops += a.flops
        cs = [a.c for a in args]
        if name == "isnan":
            return Value(f"isnan({cs[0]})", BOOL, flops)
        if name == "isfinite":
            return Value(f"isfinite({cs[0]})", BOOL, flops)
        if name == "isinf":
            return Value(f"isinf({cs[0]})", BOOL, flops)
        if name in ("floor", "ceil"):
            fn = name + ("f" if self.prec.name == "float" else "")
            return Value(f"((int64_t){fn}({cs[0]}))", INT, flops)
        if name in _MATH:
            return Value(f"{self.prec.func(name)}({', '.join(cs)})", REAL,
                         Flops(flops.arith, flops.calls + 1))  # fmt: skip
        self.fail(node, f"{ast.unparse(node.func)}()")
        raise AssertionError

    def builtin_call(self, node, name: str) -> Value:
        args = [self.expr(a) for a in node.args]
        flops = Flops()
        for a in args:
            flops += a.flops
        if name == "abs":
            (a,) = args
            if a.type == REAL:
                return Value(f"{self.prec.func('fabs')}({a.c})", REAL, flops)
            return Value(f"{self.tr.prefix}_iabs({a.c})", INT, flops)
        if name == "float":
            return Value(f"(({self.tr.ctype(REAL)}){args[0].c})", REAL, flops)
        if name == "int":
            return Value(f"((int64_t){args[0].c})", INT, flops)
        if len(args) < 2:
            self.fail(node, f"{name}() of one argument")
        # Python's (and numba's) rule: the later argument wins only if strictly smaller/larger
        acc = args[0]
        for b in args[1:]:
            t = REAL if REAL in (acc.type, b.type) else INT
            suffix = "r" if t == REAL else "i"
            const = None
            iv = None
            if t == INT:
                if acc.const is not None and b.const is not None:
                    const = (min if name == "min" else max)(acc.const, b.const)
                ba, bb = _bounds(acc), _bounds(b)
                if ba and bb:
                    pick = min if name == "min" else max
                    iv = (pick(ba[0], bb[0]), pick(ba[1], bb[1]))
            acc = Value(f"{self.tr.prefix}_{name}{suffix}({acc.c}, {b.c})", t, flops, const, iv)
        return acc

    def helper_call(self, node, f: Func, statement: bool) -> Value:
        args: list[Any] = []
        for a in node.args:
            b = self.binding(a)
            if isinstance(b, Array):
                args.append(b)
                continue
            v = self.expr(a)
            if v.const is not None and v.type in (INT, BOOL):
                args.append(Const(v.const))
            else:
                args.append(v)
        cf = self.tr.helper(f.py, args)
        for i in cf.writes:
            arr = args[i]
            if isinstance(arr, Array) and arr.const:
                self.fail(node, "a helper that writes a read-only parameter vector")
            self.writes.add(_root(node.args[i]))
        cargs, flops = [], Flops()
        for a, passed in zip(args, cf.passed, strict=True):
            if not passed:  # a literal: a constant of the specialised function
                continue
            if isinstance(a, Array):
                cargs.append(a.base)
            elif isinstance(a, Const):
                cargs.append(self._const_value(a.value, node).c)
            else:
                cargs.append(a.c)
                flops += a.flops
        flops += cf.flops
        if cf.returns is None and not statement:
            self.fail(node, f"the value of {f.py.__name__}, which returns nothing")
        return Value(f"{cf.name}({', '.join(cargs)})", cf.returns or "void", flops)


def _outer_parens_off(text: str) -> str:
    """``(a == b)`` -> ``a == b`` (clang warns of ``if ((a == b))``); other text as it is."""
    if not (text.startswith("(") and text.endswith(")")):
        return text
    depth = 0
    for i, ch in enumerate(text):
        depth += ch == "("
        depth -= ch == ")"
        if depth == 0 and i < len(text) - 1:
            return text  # "(a) && (b)": the first group closes early
    return text[1:-1]


def _literal(v: Value) -> str:
    return str(int(v.const)) if v.const is not None else v.c


def _root(node: Any) -> str:
    while isinstance(node, (ast.Subscript, ast.Attribute, ast.Call)):
        node = node.func.value if isinstance(node, ast.Call) else node.value  # type: ignore[attr-defined]
    return node.id if isinstance(node, ast.Name) else ""


def _reshape_args(node) -> list:
    if len(node.args) == 1 and isinstance(node.args[0], ast.Tuple):
        return list(node.args[0].elts)
    return list(node.args)


def _ends(stmts: list) -> bool:
    if not stmts:
        return False
    last = stmts[-1]
    if isinstance(last, (ast.Return, ast.Raise)):
        return True
    if isinstance(last, ast.If):
        return _ends(last.body) and _ends(last.orelse)
    return False


def _bounds(v: Value) -> tuple[int, int] | None:
    if v.const is not None:
        return (int(v.const), int(v.const))
    return v.interval


def _interval(op, a, b) -> tuple[int, int] | None:
    if a is None or b is None:
        return None
    if op is ast.Add:
        return (a[0] + b[0], a[1] + b[1])
    if op is ast.Sub:
        return (a[0] - b[1], a[1] - b[0])
    if op is ast.Mult:
        ps = [x * y for x in a for y in b]
        return (min(ps), max(ps))
    return None


def _fold(op, a, b):
    if op is ast.Add:
        return a + b
    if op is ast.Sub:
        return a - b
    if op is ast.Mult:
        return a * b
    if op is ast.FloorDiv:
        return a // b if b else None
    if op is ast.Mod:
        return a % b if b else None
    return None


def _compare(op, a, b) -> bool:
    return {
        ast.Lt: a < b, ast.LtE: a <= b, ast.Gt: a > b, ast.GtE: a >= b,
        ast.Eq: a == b, ast.NotEq: a != b,
    }[op]  # fmt: skip


def runtime_helpers(prefix: str, precision: Precision, used: str) -> str:
    """The small functions the translation calls (those that ``used``, the translated source,
    calls): Python's ``min``/``max`` (the later argument wins only if strictly smaller/larger,
    as in numba), integer ``abs``, ``//``, ``%``."""
    r = precision.ctype
    lines = [
        f"static {r} {prefix}_minr({r} a, {r} b) {{ return b < a ? b : a; }}",
        f"static {r} {prefix}_maxr({r} a, {r} b) {{ return b > a ? b : a; }}",
        f"static int64_t {prefix}_mini(int64_t a, int64_t b) {{ return b < a ? b : a; }}",
        f"static int64_t {prefix}_maxi(int64_t a, int64_t b) {{ return b > a ? b : a; }}",
        f"static int64_t {prefix}_iabs(int64_t a) {{ return a < 0 ? -a : a; }}",
        f"static int64_t {prefix}_ifloordiv(int64_t a, int64_t b)",
        "{ int64_t q = a / b; return (q * b != a && ((a < 0) != (b < 0))) ? q - 1 : q; }",
        f"static int64_t {prefix}_imod(int64_t a, int64_t b)",
        f"{{ return a - b * {prefix}_ifloordiv(a, b); }}",
    ]  # fmt: skip
    if f"{prefix}_imod(" in used:
        used += f" {prefix}_ifloordiv("
    out = []
    for i, line in enumerate(lines):
        if line.startswith("static"):
            name = line.split("(")[0].split()[-1]
            if f"{name}(" in used:
                out.append(line)
                if not line.rstrip().endswith("}"):
                    out.append(lines[i + 1])
    return "\n".join(out)
