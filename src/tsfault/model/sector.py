"""Exact T–S model by sector nonlinearity (Tanaka and Wang, 2001, §2.2).

A plant ``x' = f(x, u + mu)``, ``y = h(x)`` that can be written on a compact region as

    x' = A(z) x + B(z) (u + mu),    y = C(z) x,

where every entry of ``A``, ``B``, ``C`` is affine in each of ``k`` scalar nonlinear terms
``z_1(x) .. z_k(x)``, is represented EXACTLY on that region by ``2^k`` rules. With
``[lo_j, hi_j]`` the range of ``z_j`` on the region,

    z_j = M_j(z_j) hi_j + (1 - M_j(z_j)) lo_j,      M_j = (z_j - lo_j) / (hi_j - lo_j),

so the two fuzzy sets of premise ``j`` are ``1 - M_j`` (a left shoulder on ``[lo_j, hi_j]``,
"z_j at its minimum") and ``M_j`` (a right shoulder, "z_j at its maximum"). Rule ``i`` takes the
vertex ``z^(i)`` (each ``z_j`` at ``lo_j`` or ``hi_j``) and ``A_i = A(z^(i))`` etc.; the product
weights ``h_i = prod_j`` (``M_j`` or ``1 - M_j``) blend them back to ``A(z)`` because ``A`` is
multi-affine in ``z``. Outside the region the premise values are clipped (the model is then no
longer exact, and the simulator's region metrics say so).

:func:`sector_model` builds the model. The terms are given, or found (:func:`find_terms`); the
matrices ``A(z), B(z), C(z)`` are given, or extracted from ``f`` and ``h`` by writing each
additive term of ``f(x, 0)`` as (coefficient) x (a state) and each coefficient in the terms.
The ranges ``[lo_j, hi_j]`` come from a dense sample of the declared state bounds refined by a
bounded local optimisation (the user may give wider ones). :func:`check_sector_model` compares
the blended model with the plant at random points of the region (max error ~1e-12 expected).

A constant part ``a`` of ``f(x, 0)`` (gravity on a hanging mass, a bias) is every rule's affine
term, ``x' = A(z) x + B(z) (u + mu) + a`` (our extension of (3); without it the plant would
have to be shifted to an equilibrium first); ``h`` may not have one.

The premise variables are stored as strings in the state names (parameters substituted, floats
printed with ``repr``, which round-trips), exactly what the simulator parses with
:func:`~tsfault.model.expressions.parse_expression`.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
import sympy as sp
from scipy.optimize import minimize
from sympy.printing.str import StrPrinter

from tsfault.errors import ExpressionError, InvalidValueError, NotApplicableError, ShapeError
from tsfault.model.expressions import parse_expression
from tsfault.model.membership import FuzzyPartition, MembershipFunction
from tsfault.model.plant import NonlinearPlant
from tsfault.model.premise import Premise
from tsfault.model.sector_form import (
    MAX_EXPANDED_TERMS,
    constant_terms,
    expanded_size,
    find_terms,
    sector_form,
)
from tsfault.model.tape import Tape, compile_tape
from tsfault.model.ts_model import TSModel
from tsfault.symbolic import budget

__all__ = [
    "MAX_EXPANDED_TERMS",
    "MAX_TERMS",
    "SectorModel",
    "SectorTerm",
    "expanded_size",
    "expression_text",
    "find_terms",
    "sector_form",
    "sector_model",
    "term_range",
]

#: At most this many nonlinear terms (2^k rules).
MAX_TERMS = 10
#: Relative tolerance for "the term's range exceeds the given bounds".
RANGE_TOL = 1e-9


# --------------------------------------------------------------------------------------------
# printing (strings that parse_expression reads back)
# --------------------------------------------------------------------------------------------


class _Printer(StrPrinter):
    """``str`` with full-precision floats and the parser's spellings of e, min, max."""

    def _print_Float(self, expr):
        return repr(float(expr))

    def _print_Exp1(self, expr):
        return "e"

    def _print_Min(self, expr):
        return "min(" + ", ".join(self._print(a) for a in expr.args) + ")"

    def _print_Max(self, expr):
        return "max(" + ", ".join(self._print(a) for a in expr.args) + ")"

    def _print_Heaviside(self, expr):
        return f"heaviside({self._print(expr.args[0])})"


def expression_text(expr: sp.Expr) -> str:
    """``expr`` as a string that :func:`~tsfault.model.expressions.parse_expression` reads
    back to the same numbers (floats printed by ``repr``, ``E`` as ``e``, ``Min`` as ``min``)."""
    return _Printer().doprint(expr)


# --------------------------------------------------------------------------------------------
# batch evaluation of a tape
# --------------------------------------------------------------------------------------------


def _rows(tape: Tape, X: np.ndarray) -> np.ndarray:
    """``tape`` at every row of ``X`` (N, n_in): (N, n_out)."""
    return tape.rows(X)


# --------------------------------------------------------------------------------------------
# terms and their ranges
# --------------------------------------------------------------------------------------------


def _param_values(plant: NonlinearPlant, exprs: Sequence[sp.Expr]) -> dict[sp.Symbol, sp.Float]:
    states = set(plant.states) | set(plant.inputs)
    found: set[sp.Symbol] = set()
    for e in exprs:
        found |= e.free_symbols
    return {
        s: sp.Float(plant.params[s.name])
        for s in found
        if s not in states and s.name in plant.params
    }


def _box(plant: NonlinearPlant, states: Sequence[sp.Symbol], what: str) -> np.ndarray:
    """Finite bounds (len(states), 2) of ``states``, else NotApplicableError naming them."""
    bounds = plant.bounds or tuple((-math.inf, math.inf) for _ in plant.states)
    index = {s: k for k, s in enumerate(plant.states)}
    out = np.empty((len(states), 2))
    for r, s in enumerate(states):
        lo, hi = bounds[index[s]]
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise NotApplicableError(
                f"{what} depends on {s.name}, whose bounds are [{lo:g}, {hi:g}]; the sector "
                f"construction needs a compact region: declare finite bounds for {s.name}"
            )
        out[r] = lo, hi
    return out


def _sample_points(box: np.ndarray, per_dim: int, rng: np.random.Generator) -> np.ndarray:
    d = box.shape[0]
    if d == 0:
        return np.zeros((1, 0))
    if d <= 3:
        per = per_dim if d <= 2 else max(11, min(per_dim, 51))
        axes = [np.linspace(lo, hi, per) for lo, hi in box]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, d)
    corners = np.array(list(itertools.product(*box)))
    random = box[:, 0] + (box[:, 1] - box[:, 0]) * rng.random((100_000, d))
    return np.vstack([corners, random, 0.5 * box.sum(axis=1)])


def term_range(
    plant: NonlinearPlant,
    expr: sp.Expr,
    *,
    samples: int = 201,
    what: str = "term",
    seed: int = 0,
) -> tuple[float, float]:
    """``(min, max)`` of ``expr`` (in the plant's states, parameters substituted) on the region.

    A grid of ``samples`` points per state (2 states or fewer; 51 for 3; 100 000 random points
    and the corners beyond) over the declared bounds of the states ``expr`` depends on, then a
    bounded L-BFGS-B refinement from the best grid point of each side.

    Raises
    ------
    NotApplicableError
        A state of ``expr`` has no finite bounds.
    ExpressionError
        ``expr`` is not finite at a sampled point (the point is named).
    """
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 2:
        raise InvalidValueError(f"samples is {samples!r}; expected an integer >= 2")
    used = [s for s in plant.states if s in expr.free_symbols]
    extra = sorted(s.name for s in expr.free_symbols - set(plant.states))
    if extra:
        raise ExpressionError(
            f"{what} = {expr} uses {extra}; expected only the states "
            f"({', '.join(plant.state_names)}) after substituting the parameters"
        )
    if not used:
        v = float(expr)
        return v, v
    box = _box(plant, used, f"{what} = {expr}")
    tape = compile_tape([expr], used)
    pts = _sample_points(box, samples, np.random.default_rng(seed))
    vals = _rows(tape, pts)[:, 0]
    bad = np.flatnonzero(~np.isfinite(vals))
    if bad.size:
        where = ", ".join(f"{s.name} = {v:.6g}" for s, v in zip(used, pts[bad[0]], strict=True))
        raise ExpressionError(
            f"{what} = {expr} is not finite ({vals[bad[0]]}) at {where}; the sector "
            "construction needs every term finite on the whole region (narrow the bounds or "
            "choose another term)"
        )
    lo, hi = float(vals.min()), float(vals.max())

    def f(xv, sign):
        v = tape(xv)[0]
        return sign * v if math.isfinite(v) else math.inf

    for sign, start in ((1.0, pts[int(np.argmin(vals))]), (-1.0, pts[int(np.argmax(vals))])):
        res = minimize(f, start, args=(sign,), method="L-BFGS-B", bounds=list(map(tuple, box)))
        if math.isfinite(res.fun):
            v = sign * float(res.fun)
            lo, hi = min(lo, v), max(hi, v)
    return lo, hi


# --------------------------------------------------------------------------------------------
# the model
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SectorTerm:
    """One nonlinear term ``z_j(x)`` and its range on the region.

    ``expr`` is in the plant's states (parameters substituted); ``text`` is its premise-variable
    string; ``[lo, hi]`` its range (``sampled`` the sampled range, inside ``[lo, hi]``).
    """

    name: str
    expr: sp.Expr
    text: str
    lo: float
    hi: float
    sampled: tuple[float, float]


@dataclass(frozen=True, eq=False)
class SectorModel:
    """A sector-nonlinearity T–S model: ``model`` (2^k rules), its ``premise``, the terms and
    the matrices ``A(z) (n, n)``, ``B(z) (n, m)``, ``C(z) (p, n)`` in the symbols ``z``."""

    model: TSModel
    premise: Premise
    terms: tuple[SectorTerm, ...]
    z: tuple[sp.Symbol, ...]
    A_z: sp.ImmutableMatrix
    B_z: sp.ImmutableMatrix
    C_z: sp.ImmutableMatrix

    def summary(self) -> str:
        """One line per term: name, expression and range."""
        return "\n".join(f"{t.name} = {t.text} on [{t.lo:.6g}, {t.hi:.6g}]" for t in self.terms)


def _as_matrix(value, shape: tuple[int, int], what: str, allowed: set[sp.Symbol]) -> sp.Matrix:
    try:
        mat = sp.Matrix(value)
    except (TypeError, ValueError, sp.SympifyError):
        raise ShapeError(f"{what} is not a matrix: {value!r}") from None
    if mat.shape != shape:
        raise ShapeError(f"{what} has shape {mat.shape}; expected {shape}")
    for (r, c), e in np.ndenumerate(np.array(mat.tolist(), dtype=object)):
        extra = sorted(s.name for s in sp.sympify(e).free_symbols - allowed)
        if extra:
            raise ExpressionError(
                f"{what}[{r},{c}] = {e} uses {extra}; expected only the terms "
                f"{sorted(s.name for s in allowed)}"
            )
    return mat


def _check_affine(mats: Mapping[str, sp.Matrix], zs: Sequence[sp.Symbol]) -> None:
    for label, mat in mats.items():
        for (r, c), e in np.ndenumerate(np.array(mat.tolist(), dtype=object)):
            for z in zs:
                d2 = sp.diff(e, z, 2)
                if d2 != 0 and not budget.is_zero(d2, f"sector: {label}[{r},{c}] affine test"):
                    raise NotApplicableError(
                        f"{label}[{r},{c}] = {e} is not affine in {z.name}; the sector "
                        "construction needs every entry affine in each term (declare the "
                        f"nonlinear expression of {z.name} in {label}[{r},{c}] as a term of "
                        "its own)"
                    )


def _vertex_matrix(mat: sp.Matrix, subs: dict, what: str) -> np.ndarray:
    out = np.empty(mat.shape)
    for (r, c), e in np.ndenumerate(np.array(mat.tolist(), dtype=object)):
        v = complex(sp.N(sp.sympify(e).xreplace(subs)))
        if abs(v.imag) > 1e-12 or not math.isfinite(v.real):
            raise ExpressionError(f"{what}[{r},{c}] = {v} at the vertex; expected a real number")
        out[r, c] = v.real
    return out


def sector_model(
    plant: NonlinearPlant,
    terms: Sequence[sp.Expr] | None = None,
    *,
    names: Sequence[str] | None = None,
    bounds: Sequence[tuple[float, float] | None] | None = None,
    A=None,
    B=None,
    C=None,
    samples: int = 201,
    name: str | None = None,
) -> SectorModel:
    """The exact T–S model of ``plant`` on its declared region by sector nonlinearity.

    Parameters
    ----------
    plant : NonlinearPlant
        ``x' = f(x, u + mu)``, ``y = h(x)`` (2), ``f`` affine in ``u``; every state a term
        depends on needs finite :attr:`~NonlinearPlant.bounds`.
    terms : sequence of k sympy expressions, optional
        ``z_j(x)`` in the plant's states and parameters. Default :func:`find_terms`.
    names : sequence of k str, optional
        Names of the terms (symbols of ``A``, ``B``, ``C``); default ``z1 .. zk``.
    bounds : sequence of k (lo, hi) or None, optional
        Given ranges; each must contain the sampled range. Default: the sampled range.
    A, B, C : matrices (n, n), (n, m), (p, n) of sympy expressions in the term symbols, optional
        ``A(z)``, ``B(z)``, ``C(z)``. Default :func:`sector_form`. Given matrices are not
        trusted: :func:`check_sector_model` measures them against the plant.
    samples : int
        Grid points per state for the ranges (:func:`term_range`).
    name : str, optional
        Model name; default ``f"{plant.name} (sector nonlinearity)"``.

    Returns
    -------
    SectorModel
        ``model`` has ``2^k`` rules in :meth:`Premise.grid` order (the first term varying
        slowest; set 0 = "at min", set 1 = "at max").

    Raises
    ------
    NotApplicableError
        No finite bounds for a state of a term; ``f`` not affine in ``u``; an affine term; a
        coefficient the terms do not express; an entry not affine in a term; a term constant
        on the region; more than :data:`MAX_TERMS` terms.
    ExpressionError
        A term is not finite on the region, uses a symbol other than states and parameters, or
        cannot be printed as a premise variable.
    ShapeError
        ``names``, ``bounds``, ``A``, ``B`` or ``C`` of the wrong size.
    """
    if not isinstance(plant, NonlinearPlant):
        raise InvalidValueError(f"plant is {type(plant).__name__}; expected a NonlinearPlant")
    raw = list(find_terms(plant) if terms is None else terms)
    names = _term_names(plant, raw, names)
    if bounds is not None and len(bounds) != len(raw):
        raise ShapeError(f"bounds has {len(bounds)} entries; expected {len(raw)} (one per term)")
    exprs = []
    for j, t in enumerate(raw):
        if not isinstance(t, sp.Expr):
            raise ExpressionError(f"term {names[j]} is {type(t).__name__}; expected sympy")
        exprs.append(t.xreplace(_param_values(plant, [t])))
    zs = tuple(sp.Symbol(s) for s in names)
    out_terms = [
        _sector_term(plant, nm, e, None if bounds is None else bounds[j], samples)
        for j, (nm, e) in enumerate(zip(names, exprs, strict=True))
    ]
    a_z, b_z, c_z = _sector_matrices(plant, exprs, zs, (A, B, C), greedy=terms is not None)
    premise, a, b, c = _vertex_rules(out_terms, zs, a_z, b_z, c_z)
    const = constant_terms(plant)  # f's constant part: every rule's affine term
    model = TSModel(
        a,
        b,
        c,
        premise,
        name=name if name is not None else f"{plant.name} (sector nonlinearity)",
        state_names=plant.state_names,
        input_names=plant.input_names,
        output_names=plant.output_names,
        affine=np.repeat(const[None], len(a), axis=0) if np.any(const != 0.0) else None,
    )
    return SectorModel(
        model=model,
        premise=premise,
        terms=tuple(out_terms),
        z=zs,
        A_z=sp.ImmutableMatrix(a_z),
        B_z=sp.ImmutableMatrix(b_z),
        C_z=sp.ImmutableMatrix(c_z),
    )


def _term_names(plant: NonlinearPlant, raw: list, names: Sequence[str] | None) -> list[str]:
    """The names of the ``k`` terms (default ``z1 .. zk``), checked: at least one term, at most
    :data:`MAX_TERMS`, distinct, and none a state, input or parameter of the plant."""
    if not raw:
        raise NotApplicableError(
            f"plant {plant.name!r} has no nonlinear terms in A(x), B(x), C(x): it is linear; "
            "use tsfault.model.linear_model.one_rule_model (in TOML: no [ts] table, or "
            "method = 'linear')"
        )
    k = len(raw)
    if k > MAX_TERMS:
        raise NotApplicableError(
            f"{k} nonlinear terms give 2^{k} rules; at most {MAX_TERMS} terms allowed"
        )
    names = [f"z{j + 1}" for j in range(k)] if names is None else [str(s) for s in names]
    if len(names) != k:
        raise ShapeError(f"names has {len(names)} entries; expected {k} (one per term)")
    taken = {s.name for s in (*plant.states, *plant.inputs)} | set(plant.params)
    clash = sorted(set(names) & taken)
    if clash or len(set(names)) != k:
        raise InvalidValueError(
            f"term names {names} must be distinct and differ from the plant's states, inputs "
            f"and parameters (clash: {clash})"
        )
    return names


def _sector_term(plant: NonlinearPlant, nm: str, e: sp.Expr, given, samples: int) -> SectorTerm:
    """Term ``nm = e`` with its range on the region (sampled, or ``given`` if that contains
    it), refused if constant there or if it cannot be printed as a premise variable."""
    what = f"term {nm}"
    lo, hi = term_range(plant, e, samples=samples, what=what)
    sampled = (lo, hi)
    if given is not None:
        glo, ghi = float(given[0]), float(given[1])
        tol = RANGE_TOL * max(1.0, abs(lo), abs(hi))
        if not (glo < ghi):
            raise InvalidValueError(f"{what} bounds [{glo:g}, {ghi:g}]; expected lo < hi")
        if glo > lo + tol or ghi < hi - tol:
            raise InvalidValueError(
                f"{what} = {e} ranges over [{lo:.10g}, {hi:.10g}] on the region; the given "
                f"bounds [{glo:g}, {ghi:g}] do not contain it (widen them or leave them out)"
            )
        lo, hi = glo, ghi
    if not hi - lo > 1e-12 * max(1.0, abs(lo), abs(hi)):
        raise NotApplicableError(
            f"{what} = {e} is constant ({lo:.10g}) on the region; it is not a nonlinearity "
            "(leave it out)"
        )
    text = expression_text(e)
    state_syms = {s.name: s for s in plant.states}
    try:
        back = parse_expression(text, state_syms, what=f"premise variable of {what}")
    except ExpressionError as exc:
        raise ExpressionError(f"{what} = {e} cannot serve as a premise variable: {exc}") from None
    if back.free_symbols - set(plant.states):
        raise ExpressionError(f"{what} = {text} does not depend on the states only")
    return SectorTerm(nm, e, text, lo, hi, sampled)


def _sector_matrices(plant: NonlinearPlant, exprs, zs, given, *, greedy: bool):
    """``A(z)``, ``B(z)``, ``C(z)``: the given ones (checked in shape and symbols), the others
    from :func:`sector_form`; each entry affine in every term."""
    n, m, p = plant.n_states, plant.n_inputs, plant.n_outputs
    A, B, C = given
    auto = None
    if A is None or B is None or C is None:
        auto = sector_form(plant, exprs, zs, greedy=greedy)
    allowed = set(zs)
    auto = cast(tuple[Any, Any, Any], auto)  # None only when A, B and C are all given
    a_z = auto[0] if A is None else _as_matrix(A, (n, n), "A(z)", allowed)
    b_z = auto[1] if B is None else _as_matrix(B, (n, m), "B(z)", allowed)
    c_z = auto[2] if C is None else _as_matrix(C, (p, n), "C(z)", allowed)
    _check_affine({"A(z)": a_z, "B(z)": b_z, "C(z)": c_z}, zs)
    return a_z, b_z, c_z


def _vertex_rules(out_terms, zs, a_z, b_z, c_z):
    """The premise (two shoulders per term, :meth:`Premise.grid` order) and the matrices of
    each rule: ``A(z)``, ``B(z)``, ``C(z)`` at the rule's vertex of the terms' box."""
    parts = tuple(
        FuzzyPartition(
            t.name,
            t.lo,
            t.hi,
            (
                MembershipFunction.left_shoulder(t.lo, t.hi, label=f"at min {t.lo:.4g}"),
                MembershipFunction.right_shoulder(t.lo, t.hi, label=f"at max {t.hi:.4g}"),
            ),
        )
        for t in out_terms
    )
    premise = Premise.grid(tuple(t.text for t in out_terms), parts)
    L = premise.n_rules
    a = np.empty((L, *a_z.shape))
    b = np.empty((L, *b_z.shape))
    c = np.empty((L, *c_z.shape))
    for i in range(L):
        vertex = {
            z: sp.Float(t.lo if premise.rule_sets[i, j] == 0 else t.hi)
            for j, (z, t) in enumerate(zip(zs, out_terms, strict=True))
        }
        a[i] = _vertex_matrix(a_z, vertex, f"A_{i + 1}")
        b[i] = _vertex_matrix(b_z, vertex, f"B_{i + 1}")
        c[i] = _vertex_matrix(c_z, vertex, f"C_{i + 1}")
    return premise, a, b, c
