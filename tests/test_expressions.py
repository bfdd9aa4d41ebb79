"""The safe equation parser: valid strings become sympy, hostile ones are refused."""

import pytest
import sympy as sp

from tsfault.errors import ExpressionError
from tsfault.model.expressions import parse_expression

x1, x2, u = sp.symbols("x1 x2 u")
SYMS = {"x1": x1, "x2": x2, "u": u}


def test_parses_the_example_1_equation():
    text = "(-21.96 + 21.96*cos(x1))*sin(x1) + (6.1 - 5.55*cos(x1))*x2 + u/(1.54 - 0.54*cos(x1))"
    got = parse_expression(text, SYMS)
    want = (
        (-21.96 + 21.96 * sp.cos(x1)) * sp.sin(x1)
        + (6.1 - 5.55 * sp.cos(x1)) * x2
        + u / (1.54 - 0.54 * sp.cos(x1))
    )
    assert sp.simplify(got - want) == 0


def test_constants_and_functions():
    got = parse_expression("pi/2 + abs(x1) + max(x1, x2, u) + atan2(x1, x2) + e", SYMS)
    assert got.has(sp.Abs) and got.has(sp.Max) and got.has(sp.atan2)


HOSTILE = [
    "__import__('os').system('echo hacked')",
    "open('/etc/passwd').read()",
    "x1.__class__",
    "lambda: 1",
    "[x1 for x1 in range(3)]",
    "x1 if x2 else u",
    "x1 < x2",
    "x1 and x2",
    "'text'",
    "x1[0]",
    "exec('1')",
    "sin(x1, x2)",
    "sin(x=x1)",
    "x1 / 0",
    "x1 ** 1000",
    "1e400",
    "y3 + x1",
    "x1 +",
    "",
    "-" * 200 + "x1",
    "sin(" * 80 + "x1" + ")" * 80,
    "(" * 5000 + "x1" + ")" * 5000,
    "x1 " + "+ x1 " * 3000,
    "log(0)",
    "0 ** -1",
    "x1 @ x2",
    "x1 // x2",
    "True + x1",
    "{x1: 1}",
    "f'{x1}'",
]


@pytest.mark.parametrize("text", HOSTILE)
def test_hostile_or_broken_strings_are_refused(text):
    with pytest.raises(ExpressionError):
        parse_expression(text, SYMS, what="equation")


def test_unknown_name_is_named():
    with pytest.raises(ExpressionError, match="unknown name 'y3'"):
        parse_expression("y3 + x1", SYMS)


def test_reserved_symbol_names_refused():
    with pytest.raises(ExpressionError, match="reserved"):
        parse_expression("sin + 1", {"sin": sp.Symbol("sin")})


def test_non_string_refused():
    with pytest.raises(ExpressionError, match="expected a string"):
        parse_expression(3, SYMS)  # type: ignore[arg-type]
