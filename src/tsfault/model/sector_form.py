"""The linear-in-the-state form ``x' = A(z) x + B(z) u``, ``y = C(z) x`` of a plant.

Used by :mod:`tsfault.model.sector`. Each additive term of the expanded ``f(x, 0)`` (and of
``h``) is assigned to one state it is a multiple of (polynomial factors first), which gives
``A(x)`` (``C(x)``); ``B(x) = df/du``. :func:`find_terms` collects the non-constant parts of
the entries as the nonlinear terms ``z_j``; :func:`sector_form` rewrites the entries in given
terms. Expansion is bounded (:func:`expanded_size`), so a hostile expression cannot make
``sympy.expand`` run away.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import cast

import numpy as np
import sympy as sp

from tsfault.errors import ExpressionError, NotApplicableError
from tsfault.model.plant import NonlinearPlant
from tsfault.symbolic.budget import expanded_size

__all__ = ["MAX_EXPANDED_TERMS", "expanded_size", "find_terms", "sector_form"]

#: Largest number of additive terms :func:`sector_form` agrees to expand an expression into.
MAX_EXPANDED_TERMS = 5000


# --------------------------------------------------------------------------------------------
# size guards
# --------------------------------------------------------------------------------------------


def _expand(expr: sp.Expr, what: str) -> sp.Expr:
    bound = expanded_size(expr)
    if bound > MAX_EXPANDED_TERMS:
        raise ExpressionError(
            f"{what} = {str(expr)[:200]} would expand into up to {bound} terms; at most "
            f"{MAX_EXPANDED_TERMS} allowed (give the matrices A(z), B(z), C(z) explicitly)"
        )
    return sp.expand(expr)


# --------------------------------------------------------------------------------------------
# the linear-in-the-state form
# --------------------------------------------------------------------------------------------


def _state_factor_order(term: sp.Expr, states: Sequence[sp.Symbol]) -> list[int]:
    """States to try as the factor of ``term``: polynomial factors first, then the others."""
    factors = sp.Mul.make_args(term)
    poly = []
    for j, s in enumerate(states):
        for f in factors:
            if f == s or (isinstance(f, sp.Pow) and f.base == s and f.exp.is_positive):
                poly.append(j)
                break
    rest = [j for j, s in enumerate(states) if j not in poly and term.has(s)]
    return poly + rest


def _coefficient_rows(
    exprs: Sequence[sp.Expr],
    states: Sequence[sp.Symbol],
    labels: Sequence[str],
    prefer=None,
    constants: list[sp.Expr] | None = None,
) -> list[list[sp.Expr]]:
    """Rows ``r`` with ``exprs[r] = sum_j row[j] * states[j]`` (entries still in ``x``), plus
    ``constants[r]`` when a list is given (the constant terms, added to it); without one a
    constant term is refused.

    Each additive term of the expanded ``exprs[r]`` goes to one state it is a multiple of:
    the first of :func:`_state_factor_order` for which ``prefer(coefficient)`` is true, else
    the first of that order.
    """
    out = []
    for r, e in enumerate(exprs):
        row = [sp.Integer(0)] * len(states)
        for t in sp.Add.make_args(_expand(e, labels[r])):
            if t == 0:
                continue
            order = _state_factor_order(t, states)
            if not order and constants is not None:  # f's constant: the affine term
                constants[r] += t
                continue
            if not order:
                raise NotApplicableError(
                    f"{labels[r]} has the constant term {t}; the T–S output y = C(z) x has no "
                    "offset (measure y minus the constant)"
                )
            pick = order[0]
            if prefer is not None:
                pick = next((j for j in order if prefer(t / states[j])), order[0])
            row[pick] += t / states[pick]
        out.append(row)
    return out


def _numeric_plant(plant: NonlinearPlant) -> tuple[list[sp.Expr], list[sp.Expr], list[sp.Expr]]:
    """``(f(x, 0), df/du, h)`` with parameters substituted; f must be affine in u."""
    f = list(plant.f_numeric())
    h = list(plant.h_numeric())
    u = list(plant.inputs)
    zero = dict.fromkeys(u, sp.Integer(0))
    f0 = [e.xreplace(zero) for e in f]
    fu = [[sp.diff(e, s) for s in u] for e in f]
    for r, row in enumerate(fu):
        for k, d in enumerate(row):
            if d.free_symbols & set(u):
                raise NotApplicableError(
                    f"d{plant.state_names[r]}/dt is not affine in the input "
                    f"{u[k].name} (d/d{u[k].name} = {d}); the sector form x' = A(z) x + B(z) u "
                    "needs f affine in u"
                )
    return f0, [e for row in fu for e in row], h


def _x_form(plant: NonlinearPlant, prefer=None):
    """``(A(x), B(x), C(x))`` as lists of rows of expressions in the states."""
    f0, fu, h = _numeric_plant(plant)
    states = list(plant.states)
    consts = [sp.Integer(0)] * plant.n_states  # the affine term, see constant_terms
    a = _coefficient_rows(f0, states, [f"d{s}/dt" for s in plant.state_names], prefer, consts)
    assert plant.output_names is not None  # NonlinearPlant.__post_init__ fills it in
    c = _coefficient_rows(h, states, [f"output {s}" for s in plant.output_names], prefer)
    m = plant.n_inputs
    b = [fu[r * m : (r + 1) * m] for r in range(plant.n_states)]
    return a, b, c


def constant_terms(plant: NonlinearPlant) -> np.ndarray:
    """The constant part ``a`` (n,) of ``f(x, 0)`` (parameters substituted): the affine term
    of ``x' = A(z) x + B(z) u + a`` (our extension of (3); zero for most plants)."""
    f0, _fu, _h = _numeric_plant(plant)
    consts = [sp.Integer(0)] * plant.n_states
    _coefficient_rows(f0, list(plant.states), [f"d{s}/dt" for s in plant.state_names],
                      constants=consts)  # fmt: skip
    return np.array([float(sp.N(c)) for c in consts])


def find_terms(plant: NonlinearPlant) -> tuple[sp.Expr, ...]:
    """The nonlinear terms of ``plant``: one per distinct non-constant part of an entry of
    ``A(x)``, ``B(x)``, ``C(x)`` (up to a numeric factor), in the order met.

    ``A(x)``, ``C(x)``: each additive term of ``f(x, 0)``, ``h(x)`` goes to the first state it
    is a polynomial multiple of (else to the first state it contains); ``B(x) = df/du``.
    """
    a, b, c = _x_form(plant)
    states = set(plant.states)
    found: list[sp.Expr] = []
    for e in [e for mat in (a, b, c) for row in mat for e in row]:
        e = _expand(e, "a matrix entry")
        rest = sp.Add(*(t for t in sp.Add.make_args(e) if t.free_symbols & states))
        if rest == 0:
            continue
        parts = [t.as_coeff_Mul() for t in sp.Add.make_args(rest)]
        lead = parts[0][0]
        g = sp.Add(*(_tidy(c / lead) * mono for c, mono in parts))
        if not any(sp.expand(g - k) == 0 for k in found):
            found.append(g)
    return tuple(found)


def _tidy(c: sp.Expr) -> sp.Expr:
    """A float coefficient with an integer value as an Integer (``1.0 * x -> x``)."""
    if isinstance(c, sp.Float) and float(c) == int(c):
        return sp.Integer(int(c))
    return c


def _substitute_terms(expr: sp.Expr, terms: Sequence[sp.Expr], zs: Sequence[sp.Symbol]):
    """``expr`` with the term expressions replaced by the z symbols (most complex first)."""
    order = sorted(range(len(terms)), key=lambda k: -sp.count_ops(terms[k]))
    out = sp.expand(expr)
    for k in order:
        term = _expand(terms[k], f"the term {zs[k].name}")
        coeff, mono = term.as_coeff_Mul()
        if isinstance(term, sp.Add):
            out = _replace_sum(out, term, zs[k])
        elif coeff != 0:  # c * m: replace m by z / c, so that multiples of the term are found
            out = sp.expand(out.subs(mono, zs[k] / coeff))
    return out


def _monomials(expr: sp.Expr) -> dict[sp.Expr, sp.Expr]:
    out: dict[sp.Expr, sp.Expr] = {}
    for t in sp.Add.make_args(expr):
        c, m = t.as_coeff_Mul()
        out[m] = out.get(m, sp.Integer(0)) + c
    return out


def _replace_sum(expr: sp.Expr, term: sp.Expr, z: sp.Symbol, rtol: float = 1e-12) -> sp.Expr:
    """``expr`` (expanded) with ``q * term`` replaced by ``q * z``, where ``q`` makes the first
    monomial of ``term`` vanish; unchanged unless every monomial of ``term`` then vanishes (up
    to ``rtol`` relative, for float coefficients)."""
    have = _monomials(expr)
    want = _monomials(term)
    first = next(iter(want))
    if first not in have or want[first] == 0:
        return expr
    q = have[first] / want[first]
    rest = dict(have)
    for m, c in want.items():
        left = rest.get(m, sp.Integer(0)) - q * c
        scale = max(abs(complex(sp.N(rest.get(m, 0)))), abs(complex(sp.N(q * c))))
        if left != 0 and abs(complex(sp.N(left))) > rtol * scale:
            return expr
        rest.pop(m, None)
    return sp.Add(*(c * m for m, c in rest.items())) + q * z


def sector_form(
    plant: NonlinearPlant,
    terms: Sequence[sp.Expr],
    zs: Sequence[sp.Symbol],
    *,
    greedy: bool = True,
) -> tuple[sp.Matrix, sp.Matrix, sp.Matrix]:
    """``(A(z) (n, n), B(z) (n, m), C(z) (p, n))`` with ``f = A x + B u``, ``h = C x``.

    Each additive term of the expanded ``f(x, 0)`` (and of ``h``) goes to a state it is a
    multiple of (e.g. ``-0.1 x1^3 -> A[., x1] += -0.1 x1^2``): with ``greedy`` the first state
    whose coefficient alone is an expression of the terms, else (and for the terms of
    :func:`find_terms`) the first polynomial factor. Every entry, with ``terms[k]`` replaced
    by ``zs[k]``, must be free of the states. ``B = df/du``. Parameters are substituted.

    Raises
    ------
    NotApplicableError
        ``f`` not affine in ``u``, a constant term in ``h``, or an entry that the terms do
        not express (the entry is named).
    """
    state_set = set(plant.states)

    def expressible(c: sp.Expr) -> bool:
        return not (_substitute_terms(c, terms, zs).free_symbols & state_set)

    a, b, c = _x_form(plant, expressible if greedy else None)
    names = plant.state_names
    declared = ", ".join(f"{z.name} = {t}" for z, t in zip(zs, terms, strict=True))
    out = []
    for label, mat, rows, cols in (
        ("A", a, [f"d{s}/dt" for s in names], names),
        ("B", b, [f"d{s}/dt" for s in names], plant.input_names),
        ("C", c, list(cast(tuple[str, ...], plant.output_names)), names),
    ):
        zmat = []
        for r, row in enumerate(mat):
            zrow = []
            for k, e in enumerate(row):
                z = _substitute_terms(e, terms, zs)
                left = sorted(s.name for s in z.free_symbols & state_set)
                if left:
                    raise NotApplicableError(
                        f"{label}[{r},{k}] (the coefficient of {cols[k]} in {rows[r]}) = {e} "
                        f"still depends on {left} after replacing the declared terms "
                        f"({declared}); declare a term for it (e.g. {sp.expand(e)}), or leave "
                        "the terms out to let tsfault find them"
                    )
                zrow.append(z)
            zmat.append(zrow)
        out.append(sp.Matrix(zmat) if zmat else sp.zeros(len(mat), len(cols)))
    return out[0], out[1], out[2]
