"""The one-rule T–S model of a linear plant.

A plant whose ``f`` is affine in ``(x, u)`` with constant coefficients and whose ``h`` is
linear in ``x``,

    x' = A x + B (u + mu) + a,    y = C x,

is its own T–S model with one rule (premise ``"1"``, weight 1 everywhere): ``A = df/dx``,
``B = df/du``, ``C = dh/dx`` and the constant ``a = f(0, 0)`` as the rule's affine term (our
extension of (3), zero for ``x' = A x + B u``). There is nothing for the sector construction to
do (no nonlinear term), so :func:`one_rule_model` replaces it; a TOML plant without ``[ts]``,
or with ``method = "sector"`` or ``"linear"``, gets it automatically.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from tsfault.errors import NotApplicableError
from tsfault.model.plant import NonlinearPlant
from tsfault.model.ts_model import TSModel
from tsfault.symbolic import budget

__all__ = ["linear_matrices", "nonlinear_entry", "one_rule_model"]


def _constant(expr: sp.Expr, variables: set[sp.Symbol]) -> sp.Expr | None:
    """``expr`` if it does not depend on ``variables`` (after simplification), else None.

    The test is :func:`tsfault.symbolic.budget.is_zero` on ``d expr / d v`` for each ``v``
    (symbolic on small expressions, numeric on large ones); a constant that still shows the
    variables is returned as its simplified form when small enough, else evaluated at
    ``v = 1/2``.
    """
    used = expr.free_symbols & variables
    if not used:
        return expr
    for v in sorted(used, key=str):
        if not budget.is_zero(sp.diff(expr, v), f"linearity test: d/d{v.name} of an entry"):
            return None
    simple = budget.simplify(expr, "linearity test: a constant entry")
    if simple.free_symbols & variables:
        simple = simple.xreplace(dict.fromkeys(used, sp.Rational(1, 2)))
    return simple


def nonlinear_entry(plant: NonlinearPlant) -> str | None:
    """None when the plant is linear (affine ``f``, linear ``h``); otherwise the first entry
    that is not, in words (``"d x2/dt: d/dx1 = -cos(x1)"``)."""
    xs, us = list(plant.states), list(plant.inputs)
    variables = set(xs) | set(us)
    assert plant.output_names is not None  # NonlinearPlant.__post_init__ fills it in
    for label, exprs, over in (
        ("d{}/dt", plant.f_numeric(), xs + us),
        ("output {}", plant.h_numeric(), xs),
    ):
        names = plant.state_names if label.startswith("d") else plant.output_names
        for r, e in enumerate(exprs):
            for v in over:
                d = sp.diff(e, v)
                if _constant(d, variables) is None:
                    return f"{label.format(names[r])}: d/d{v.name} = {d}"
    for j, e in enumerate(plant.h_numeric()):
        c = sp.N(e.xreplace(dict.fromkeys(xs, sp.Integer(0))))
        if c != 0:
            return f"output {plant.output_names[j]}: the constant {c} (y = C x has none)"
    return None


def _as_float(expr: sp.Expr, what: str) -> float:
    value = complex(sp.N(expr))
    if value.imag != 0.0:
        raise NotApplicableError(f"{what} = {expr} is complex; expected a real number")
    return float(value.real)


def linear_matrices(plant: NonlinearPlant):
    """``(A (n, n), B (n, m), C (p, n), a (n,))`` of a linear plant, ``x' = A x + B u + a``,
    ``y = C x``; NotApplicableError naming the first nonlinear entry otherwise."""
    bad = nonlinear_entry(plant)
    if bad is not None:
        raise NotApplicableError(
            f"plant {plant.name!r} is not linear ({bad}); a one-rule model needs f affine in "
            "(x, u) with constant coefficients and y = C x: build a T–S model by the sector, "
            "Jacobian or local construction"
        )
    xs, us = list(plant.states), list(plant.inputs)
    zero = dict.fromkeys(xs + us, sp.Integer(0))
    f, h = plant.f_numeric(), plant.h_numeric()
    A = np.array([[_as_float(sp.diff(e, v), f"A[{r}]") for v in xs] for r, e in enumerate(f)])
    B = np.array([[_as_float(sp.diff(e, v), f"B[{r}]") for v in us] for r, e in enumerate(f)])
    C = np.array([[_as_float(sp.diff(e, v), f"C[{r}]") for v in xs] for r, e in enumerate(h)])
    a = np.array([_as_float(e.xreplace(zero), f"a[{r}]") for r, e in enumerate(f)])
    return A.reshape(len(xs), len(xs)), B.reshape(len(xs), len(us)), C.reshape(-1, len(xs)), a


def one_rule_model(plant: NonlinearPlant, *, name: str | None = None) -> TSModel:
    """The exact one-rule T–S model ``x' = A x + B (u + mu) + a``, ``y = C x`` of a linear
    plant (:func:`linear_matrices`; ``a`` is the affine term, zero unless ``f`` has a constant);
    NotApplicableError for a nonlinear plant."""
    A, B, C, a = linear_matrices(plant)
    return TSModel.linear(
        A,
        B,
        C,
        name=name if name is not None else f"{plant.name} (linear, one rule)",
        state_names=plant.state_names,
        input_names=plant.input_names,
        output_names=plant.output_names,
        affine=a if np.any(a != 0.0) else None,
    )
