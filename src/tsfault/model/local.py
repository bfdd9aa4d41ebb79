"""Build a T–S model (3)–(6) from a :class:`~tsfault.model.plant.NonlinearPlant`.

Two constructions, both returning a :class:`~tsfault.model.ts_model.TSModel` whose rule ``i``
is the local linear model ``x' = A_i x + B_i (u + mu)``, ``y = C_i x`` of (3)–(4):

:func:`local_approximation`
    The paper's "local approximation in fuzzy partition space" (Tanaka and Wang, 2001), used in
    Example 1: in each rule the nonlinear terms are replaced by chosen linear ones (e.g.
    ``sin(x1) -> x1``, ``cos(x1) -> 1`` near ``x1 = 0``). After the substitution ``f`` must be
    linear in ``(x, u)`` with no constant term; then ``A_i = df/dx``, ``B_i = df/du``,
    ``C_i = dh/dx`` exactly.

:func:`jacobian_linearisation`
    Linearisation at one operating point per rule (the rule centres): ``A_i = df/dx``,
    ``B_i = df/du``, ``C_i = dh/dx`` at ``(x_i, u_i)`` (``u_i = 0`` by default). Away from an
    equilibrium the first-order expansion is affine,
    ``f(x, u) ≈ f(x_i, u_i) + A_i (x - x_i) + B_i (u - u_i)``, i.e.
    ``A_i x + B_i u + r_i`` with ``r_i = f(x_i, u_i) - A_i x_i - B_i u_i``. The paper's T–S form
    (3) has no constant term: by default ``r_i`` is DROPPED (the model then misses ``f`` by
    ``r_i`` at its own operating point); with ``affine=True`` it is kept as the rule's affine
    term ``a_i = r_i`` (our extension, :class:`~tsfault.model.ts_model.TSModel`), and rule ``i``
    equals ``f`` at ``(x_i, u_i)`` exactly. Either way ``r_i`` is returned in
    :class:`LinearisationInfo` (and by :func:`affine_residuals`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
import sympy as sp

from tsfault.errors import ExpressionError, InvalidValueError, ShapeError
from tsfault.model.plant import NonlinearPlant
from tsfault.model.premise_code import premise_tape
from tsfault.model.ts_model import TSModel
from tsfault.symbolic import budget

__all__ = [
    "LinearisationInfo",
    "affine_residuals",
    "jacobian_linearisation",
    "local_approximation",
    "operating_point_errors",
]

#: Absolute tolerance below which a numeric constant (constant term, second derivative) counts
#: as zero in :func:`local_approximation`.
ZERO_TOL = 1e-12


def _n_rules(premise: Any) -> int:
    try:
        return int(premise.n_rules)
    except AttributeError:
        raise InvalidValueError(
            f"premise is {type(premise).__name__}; expected a tsfault Premise (with n_rules)"
        ) from None


def _is_zero(expr: sp.Expr) -> bool:
    """True if ``expr`` is identically zero (numerically, for constants: ``|c| <= ZERO_TOL``)."""
    if expr == 0:
        return True
    if not expr.free_symbols:
        value = complex(sp.N(expr))
        return abs(value) <= ZERO_TOL
    return budget.is_zero(expr, "local model: linearity test")


def _make_model(
    plant: NonlinearPlant,
    premise: Any,
    a: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    name: str,
    affine: np.ndarray | None = None,
) -> TSModel:
    return TSModel(
        a,
        b,
        c,
        premise,
        name=name,
        state_names=plant.state_names,
        input_names=plant.input_names,
        output_names=plant.output_names,
        affine=affine,
    )


def _constant_float(expr: sp.Expr, what: str) -> float:
    if expr.free_symbols:
        raise ExpressionError(f"{what} = {expr} is not a constant; expected a number")
    value = complex(sp.N(expr))
    if abs(value.imag) > ZERO_TOL:
        raise ExpressionError(f"{what} = {expr} is complex ({value}); expected a real number")
    return float(value.real)


def _check_linear(
    exprs: Sequence[sp.Expr],
    variables: Sequence[sp.Symbol],
    *,
    rule: int,
    label: str,
    names: Sequence[str],
) -> None:
    """Raise ExpressionError unless each ``exprs[k]`` is linear in ``variables``, no constant."""
    var_text = ", ".join(v.name for v in variables)
    allowed = set(variables)
    for k, e in enumerate(exprs):
        where = f"local_approximation rule {rule} component {label}[{k}] ({names[k]})"
        extra = sorted(s.name for s in e.free_symbols - allowed)
        if extra:
            raise ExpressionError(
                f"{where} = {e} contains symbol(s) {extra} after substitution; expected only "
                f"({var_text})"
            )
        for i, vi in enumerate(variables):
            di = sp.diff(e, vi)
            for vj in variables[i:]:
                dij = sp.diff(di, vj)
                if not _is_zero(dij):
                    raise ExpressionError(
                        f"{where} = {e} is not linear in ({var_text}) after substitution: "
                        f"d2/d{vi.name}d{vj.name} = {dij}; expected every nonlinear term to "
                        "be replaced by the rule's substitutions"
                    )
        const = e.xreplace(dict.fromkeys(variables, sp.Integer(0)))
        if not _is_zero(const):
            raise ExpressionError(
                f"{where} = {e} has a constant term {label}(0, 0) = {sp.N(const)}; expected a "
                "linear form without constant (the local approximation builds the paper's "
                "rule (3), which has none; method = 'jacobian' with affine = true keeps one)"
            )


def local_approximation(
    plant: NonlinearPlant,
    premise: Any,
    substitutions: Sequence[Mapping[sp.Expr, Any]],
    *,
    name: str | None = None,
) -> TSModel:
    """T–S model by local approximation in fuzzy partition space (Tanaka and Wang), §5.1.

    Parameters
    ----------
    plant : NonlinearPlant
        ``x' = f(x, u + mu)``, ``y = h(x)``, paper (2).
    premise : Premise
        Rule base with ``L`` rules; rule ``i`` of the result uses ``substitutions[i]``.
    substitutions : sequence of L mappings
        One dict of sympy replacements per rule, applied simultaneously to ``f`` and ``h``
        before the parameters are substituted, e.g. ``{sin(x1): x1, cos(x1): 1}`` for rule 1 of
        Example 1. Keys are sympy expressions in the plant's symbols; values sympy expressions
        or numbers.
    name : str, optional
        Model name; default ``f"{plant.name} (local approximation)"``.

    Returns
    -------
    TSModel
        ``A`` (L, n, n) = df/dx, ``B`` (L, n, m) = df/du, ``C`` (L, p, n) = dh/dx of the
        substituted expressions, rule (3)–(4).

    Raises
    ------
    ExpressionError
        After substitution a component of ``f`` (or ``h``) is not linear in ``(x, u)``
        (resp. ``x``), has a constant term, or contains a foreign symbol; the message names
        the rule (1-based) and the component.
    ShapeError
        ``len(substitutions) != premise.n_rules``.
    """
    n_rules = _n_rules(premise)
    subs_list = list(substitutions)
    if len(subs_list) != n_rules:
        raise ShapeError(
            f"substitutions has {len(subs_list)} entries; expected {n_rules} (one per rule of "
            "the premise)"
        )
    n, m, p = plant.n_states, plant.n_inputs, plant.n_outputs
    x, u = list(plant.states), list(plant.inputs)
    pm = plant._param_map()
    a = np.zeros((n_rules, n, n))
    b = np.zeros((n_rules, n, m))
    c = np.zeros((n_rules, p, n))
    f_names = [f"d{s}/dt" for s in plant.state_names]
    for i, subs in enumerate(subs_list):
        rule = i + 1
        if not isinstance(subs, Mapping):
            raise InvalidValueError(
                f"substitutions[{i}] (rule {rule}) is {type(subs).__name__}; expected a mapping "
                "expression -> expression"
            )
        clean: dict[sp.Expr, sp.Expr] = {}
        for key, val in subs.items():
            if not isinstance(key, sp.Basic):
                raise ExpressionError(
                    f"substitutions[{i}] (rule {rule}) key {key!r} is {type(key).__name__}; "
                    "expected a sympy expression"
                )
            if isinstance(val, sp.Basic):
                clean[key] = val
            elif isinstance(val, int | float | np.integer | np.floating) and not isinstance(
                val, bool
            ):
                clean[key] = sp.Float(float(val))
            else:
                raise ExpressionError(
                    f"substitutions[{i}] (rule {rule}) value for {key} is "
                    f"{type(val).__name__}; expected a sympy expression or a number"
                )
        f_i = [sp.sympify(e.subs(clean, simultaneous=True)).xreplace(pm) for e in plant.f]
        h_i = [sp.sympify(e.subs(clean, simultaneous=True)).xreplace(pm) for e in plant.h]
        _check_linear(f_i, x + u, rule=rule, label="f", names=f_names)
        out_names = list(cast(tuple[str, ...], plant.output_names))
        _check_linear(h_i, x, rule=rule, label="h", names=out_names)
        for r in range(n):
            for k, xs in enumerate(x):
                a[i, r, k] = _constant_float(sp.diff(f_i[r], xs), f"A_{rule}[{r},{k}]")
            for k, us in enumerate(u):
                b[i, r, k] = _constant_float(sp.diff(f_i[r], us), f"B_{rule}[{r},{k}]")
        for r in range(p):
            for k, xs in enumerate(x):
                c[i, r, k] = _constant_float(sp.diff(h_i[r], xs), f"C_{rule}[{r},{k}]")
    return _make_model(
        plant, premise, a, b, c, name if name is not None else f"{plant.name} (local approximation)"
    )


@dataclass(frozen=True, eq=False)
class LinearisationInfo:
    """The constant terms of :func:`jacobian_linearisation`, per rule, and whether they were kept.

    Attributes
    ----------
    operating_points : float64 array (L, n)
        States ``x_i`` at which rule ``i`` was linearised.
    operating_inputs : float64 array (L, m)
        Inputs ``u_i`` (zero by default).
    affine_terms : float64 array (L, n)
        ``r_i = f(x_i, u_i) - A_i x_i - B_i u_i``, the constant term of the first-order
        expansion: dropped by the paper's form (3), kept as ``a_i`` when ``kept``.
    affine_norms : float64 array (L,)
        ``||r_i||_2``.
    rhs_norms : float64 array (L,)
        ``||f(x_i, u_i)||_2`` for scale: the rule-``i`` model evaluated at its own centre gives
        ``f(x_i, u_i) - r_i`` when the term is dropped, ``f(x_i, u_i)`` when it is kept.
    kept : bool
        Whether the model holds ``r_i`` as its affine term (``affine=True``).
    """

    operating_points: np.ndarray
    operating_inputs: np.ndarray
    affine_terms: np.ndarray
    affine_norms: np.ndarray
    rhs_norms: np.ndarray
    kept: bool = False

    def __post_init__(self) -> None:
        for fld in (
            "operating_points",
            "operating_inputs",
            "affine_terms",
            "affine_norms",
            "rhs_norms",
        ):
            arr = np.array(getattr(self, fld), dtype=np.float64)
            arr.setflags(write=False)
            object.__setattr__(self, fld, arr)

    def summary(self) -> str:
        """One line per rule: operating point and its affine term (kept or dropped)."""
        word = "kept" if self.kept else "dropped"
        lines = []
        for i, (xi, ri, nr, nf) in enumerate(
            zip(
                self.operating_points,
                self.affine_terms,
                self.affine_norms,
                self.rhs_norms,
                strict=True,
            )
        ):
            lines.append(
                f"rule {i + 1}: x_i = {np.array2string(xi, precision=4)}, {word} affine term "
                f"r_i = {np.array2string(ri, precision=4)} (|r_i| = {nr:.4g}, "
                f"|f(x_i, u_i)| = {nf:.4g})"
            )
        return "\n".join(lines)


def _points(plant: NonlinearPlant, n_rules: int | None, points: Any, inputs: Any):
    """Validated ``(operating_points (L, n), operating_inputs (L, m))``; L free if None."""
    try:
        xs = np.array(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidValueError(f"operating_points is {points!r}; expected numbers") from None
    if n_rules is None and xs.ndim == 2:
        n_rules = xs.shape[0]
    expected = "L" if n_rules is None else str(n_rules)
    if xs.shape != (n_rules, plant.n_states):
        raise ShapeError(
            f"operating_points has shape {xs.shape}; expected ({expected}, {plant.n_states}) "
            "(one state per rule)"
        )
    if inputs is None:
        us = np.zeros((cast(int, n_rules), plant.n_inputs))  # xs.shape == (n_rules, n) above
    else:
        try:
            us = np.array(inputs, dtype=np.float64)
        except (TypeError, ValueError):
            raise InvalidValueError(f"operating_inputs is {inputs!r}; expected numbers") from None
        if us.shape != (n_rules, plant.n_inputs):
            raise ShapeError(
                f"operating_inputs has shape {us.shape}; expected ({n_rules}, {plant.n_inputs})"
            )
    if not (np.all(np.isfinite(xs)) and np.all(np.isfinite(us))):
        raise InvalidValueError("operating_points/operating_inputs contain NaN or inf")
    return xs, us


def affine_residuals(
    plant: NonlinearPlant, operating_points: Any, *, operating_inputs: Any = None
) -> np.ndarray:
    """Dropped affine terms ``r_i = f(x_i, u_i) - A_i x_i - B_i u_i``, shape (L, n).

    ``operating_points`` (L, n), ``operating_inputs`` (L, m) or None (zeros). ``A_i``, ``B_i``
    are the Jacobians at ``(x_i, u_i)``. ``r_i = 0`` for every rule exactly when each
    linearisation passes through the origin (e.g. an equilibrium at the origin).
    """
    xs, us = _points(plant, None, operating_points, operating_inputs)
    out = np.empty_like(xs)
    for i, (xi, ui) in enumerate(zip(xs, us, strict=True)):
        ai, bi, _ = plant.jacobians(xi, ui)
        out[i] = plant.rhs(xi, ui) - ai @ xi - bi @ ui
    return out


def jacobian_linearisation(
    plant: NonlinearPlant,
    premise: Any,
    operating_points: Any,
    *,
    operating_inputs: Any = None,
    name: str | None = None,
    affine: bool = False,
) -> tuple[TSModel, LinearisationInfo]:
    """T–S model by Jacobian linearisation at one operating point per rule.

    Parameters
    ----------
    plant : NonlinearPlant
        Paper (2).
    premise : Premise
        Rule base with ``L`` rules.
    operating_points : array (L, n)
        State ``x_i`` of rule ``i`` (typically the rule centre with zero velocity).
    operating_inputs : array (L, m), optional
        Input ``u_i``; default zero.
    name : str, optional
        Model name; default ``f"{plant.name} (Jacobian linearisation)"``.
    affine : bool
        Keep ``r_i`` as the rule's affine term ``a_i`` (``x' = A_i x + B_i u + a_i``, our
        extension); default False, the paper's form (3), which drops it.

    Returns
    -------
    (TSModel, LinearisationInfo)
        ``A_i = df/dx``, ``B_i = df/du``, ``C_i = dh/dx`` at ``(x_i, u_i)``, shapes (L, n, n),
        (L, n, m), (L, p, n), and ``affine`` (L, n) ``= r_i`` or zero; and the per-rule
        remainder ``r_i = f(x_i, u_i) - A_i x_i - B_i u_i``.
    """
    n_rules = _n_rules(premise)
    xs, us = _points(plant, n_rules, operating_points, operating_inputs)
    n, m, p = plant.n_states, plant.n_inputs, plant.n_outputs
    a = np.zeros((n_rules, n, n))
    b = np.zeros((n_rules, n, m))
    c = np.zeros((n_rules, p, n))
    r = np.zeros((n_rules, n))
    fnorm = np.zeros(n_rules)
    for i, (xi, ui) in enumerate(zip(xs, us, strict=True)):
        a[i], b[i], c[i] = plant.jacobians(xi, ui)
        fi = plant.rhs(xi, ui)
        with np.errstate(over="ignore", invalid="ignore"):
            r[i] = fi - a[i] @ xi - b[i] @ ui
        if not (np.all(np.isfinite(r[i])) and np.all(np.isfinite(c[i]))):
            raise InvalidValueError(
                f"{plant.name}: at the operating point x = {xi.tolist()}, u = {ui.tolist()} of "
                f"rule {i + 1} the plant's right-hand side, its Jacobians or the output's are "
                "not finite (or overflow): the plant cannot be linearised there"
            )
        fnorm[i] = _norm(fi)
    info = LinearisationInfo(
        operating_points=xs,
        operating_inputs=us,
        affine_terms=r,
        affine_norms=np.array([_norm(ri) for ri in r]),
        rhs_norms=fnorm,
        kept=bool(affine),
    )
    model = _make_model(
        plant,
        premise,
        a,
        b,
        c,
        name if name is not None else f"{plant.name} (Jacobian linearisation)",
        affine=r if affine else None,
    )
    return model, info


def _norm(v: np.ndarray) -> float:
    """The 2-norm of ``v`` without overflow in the squares (entries up to the float range)."""
    top = float(np.max(np.abs(v))) if v.size else 0.0
    return top * float(np.linalg.norm(v / top)) if top > 0.0 else 0.0


def operating_point_errors(model: TSModel, plant: NonlinearPlant, info: LinearisationInfo):
    """``|f(x_i, u_i) - f_TS(x_i, u_i)|_inf`` (L,) of the blended model at each rule's own
    operating point, the weights from the model's premise at ``x_i``.

    Where rule ``i`` alone is active at ``x_i`` (a triangle's centre), this is ``|r_i|_inf``
    for a model that dropped the affine terms and 0 (to rounding) for one that kept them.
    """
    z = premise_tape(model.premise, plant)
    out = np.empty(len(info.operating_points))
    for i, (xi, ui) in enumerate(zip(info.operating_points, info.operating_inputs, strict=True)):
        h = model.premise.weights(z(xi))
        out[i] = float(np.max(np.abs(plant.rhs(xi, ui) - model.rhs(xi, ui, h=h))))
    return out
