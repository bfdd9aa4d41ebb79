"""Safe parsing of equation strings into sympy.

A string is parsed by Python's :mod:`ast` and the tree is walked with a whitelist: numbers,
declared names, ``+ - * / **``, unary minus, and calls of a fixed set of functions. Nothing is
ever executed: ``sympify``, ``parse_expr`` and ``eval`` are not used, because they run code.
Length, nesting depth and integer exponents are bounded; division by a literal zero, infinities
and undeclared names are rejected with a message that names the offending part.
"""

from __future__ import annotations

import ast
import math
import sys
from collections.abc import Callable, Mapping

import sympy as sp

from tsfault.errors import ExpressionError

MAX_LENGTH = 4000
MAX_DEPTH = 60
MAX_EXPONENT = 64

FUNCTIONS: Mapping[str, Callable[..., sp.Expr]] = {
    "sin": sp.sin,
    "cos": sp.cos,
    "tan": sp.tan,
    "exp": sp.exp,
    "log": sp.log,
    "sqrt": sp.sqrt,
    "abs": sp.Abs,
    "Abs": sp.Abs,
    "sign": sp.sign,
    "tanh": sp.tanh,
    "atan": sp.atan,
    "asin": sp.asin,
    "acos": sp.acos,
    "sinh": sp.sinh,
    "cosh": sp.cosh,
    "atan2": sp.atan2,
    "min": sp.Min,
    "max": sp.Max,
    "heaviside": sp.Heaviside,
}
_ARITY = {"atan2": (2, 2), "min": (2, 16), "max": (2, 16)}
CONSTANTS: Mapping[str, sp.Expr] = {"pi": sp.pi, "e": sp.E}


def parse_expression(
    text: str, symbols: Mapping[str, sp.Symbol], *, what: str = "expression"
) -> sp.Expr:
    """Parse ``text`` into a sympy expression over the declared ``symbols``.

    ``what`` names the expression in error messages (e.g. ``"equation for x1'"``).
    """
    if not isinstance(text, str):
        raise ExpressionError(f"{what}: expected a string, found {type(text).__name__}")
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"{what}: {len(text)} characters; at most {MAX_LENGTH} allowed")
    if not text.strip():
        raise ExpressionError(f"{what} is empty")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"{what}: not a valid expression ({exc.msg}): {text!r}") from None
    except (RecursionError, MemoryError):  # the parser's own nesting limit (e.g. 3000 signs)
        raise ExpressionError(
            f"{what}: nested too deeply to parse (more than {MAX_DEPTH} levels)"
        ) from None
    for name in symbols:
        if name in FUNCTIONS or name in CONSTANTS:
            raise ExpressionError(f"{what}: the name {name!r} is reserved for a function/constant")
    return _Walker(symbols, what, text).visit(tree.body, 0)


class _Walker:
    def __init__(self, symbols: Mapping[str, sp.Symbol], what: str, text: str):
        self.symbols = symbols
        self.what = what
        self.text = text

    def fail(self, msg: str) -> ExpressionError:
        return ExpressionError(f"{self.what}: {msg} in {self.text!r}")

    def visit(self, node: ast.AST, depth: int) -> sp.Expr:
        if depth > MAX_DEPTH:
            raise self.fail(f"nesting deeper than {MAX_DEPTH}")
        if isinstance(node, ast.Constant):
            v = node.value
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise self.fail(f"the literal {v!r} is not a number")
            if isinstance(v, float) and not math.isfinite(v):
                raise self.fail("an infinite number")
            return sp.Integer(v) if isinstance(v, int) else sp.Float(v)
        if isinstance(node, ast.Name):
            if node.id in self.symbols:
                return self.symbols[node.id]
            if node.id in CONSTANTS:
                return CONSTANTS[node.id]
            known = ", ".join(sorted(self.symbols)) or "none"
            raise self.fail(f"unknown name {node.id!r} (declared: {known})")
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
            arg = self.visit(node.operand, depth + 1)
            return -arg if isinstance(node.op, ast.USub) else arg
        if isinstance(node, ast.BinOp):
            return self.finite(self.binop(node, depth), node)
        if isinstance(node, ast.Call):
            return self.finite(self.call(node, depth), node)
        raise self.fail(
            f"{type(node).__name__} is not allowed (only numbers, names, + - * / ** "
            f"and the functions {', '.join(sorted(FUNCTIONS))})"
        )

    def finite(self, value: sp.Expr, node: ast.AST) -> sp.Expr:
        """``value``, refused if it is a number outside the float64 range (``1e308*10``,
        ``sinh(1e5)``): the compiled equations compute in float64."""
        if value.is_number and value.is_real and value.is_finite is not False:
            if not math.isfinite(float(sp.N(value, 20))):
                part = ast.get_source_segment(self.text.strip(), node) or "a constant"
                raise self.fail(f"{part} overflows (beyond +-{sys.float_info.max:.4g})")
        return value

    def binop(self, node: ast.BinOp, depth: int) -> sp.Expr:
        a = self.visit(node.left, depth + 1)
        b = self.visit(node.right, depth + 1)
        op = node.op
        if isinstance(op, ast.Add):
            return a + b
        if isinstance(op, ast.Sub):
            return a - b
        if isinstance(op, ast.Mult):
            return a * b
        if isinstance(op, ast.Div):
            if b.is_zero:
                raise self.fail("division by zero")
            return a / b
        if isinstance(op, ast.Pow):
            if b.is_number and (not b.is_real or abs(float(b)) > MAX_EXPONENT):
                raise self.fail(f"exponent {b} outside [-{MAX_EXPONENT}, {MAX_EXPONENT}]")
            if a.is_zero and b.is_number and float(b) < 0:
                raise self.fail("division by zero")
            return a**b
        raise self.fail(f"the operator {type(op).__name__} is not allowed")

    def call(self, node: ast.Call, depth: int) -> sp.Expr:
        if not isinstance(node.func, ast.Name):
            raise self.fail(
                "only calls of the allowed functions by name are allowed (no attribute access, "
                f"method calls or computed callees); allowed: {', '.join(sorted(FUNCTIONS))}"
            )
        if node.func.id not in FUNCTIONS:
            raise self.fail(
                f"unknown function {node.func.id!r}; allowed: {', '.join(sorted(FUNCTIONS))}"
            )
        if node.keywords:
            raise self.fail("keyword arguments are not allowed")
        name = node.func.id
        lo, hi = _ARITY.get(name, (1, 1))
        if not lo <= len(node.args) <= hi:
            raise self.fail(
                f"{name} takes {lo if lo == hi else f'{lo} to {hi}'} argument(s), "
                f"found {len(node.args)}"
            )
        args = [self.visit(a, depth + 1) for a in node.args]
        out = FUNCTIONS[name](*args)
        if out.has(sp.zoo, sp.oo, -sp.oo, sp.nan):
            raise self.fail(f"{name}{tuple(args)} is not finite")
        return out
