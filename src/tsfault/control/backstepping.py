r"""Backstepping tracking law for a mechanical plant ``M(q) q'' + C(q, q') q' + G(q) = tau``.

Example 2 of the paper (§5.2) drives the two-link robot (58) with "the normal nonlinear
controller based on backstepping control" and says the gains ``k1``, ``k2`` "can be selected
following Xu et al. (2011b)"; no values are given. We use ``k1 = k2 = 5`` by default
(:data:`DEFAULT_K1`, :data:`DEFAULT_K2`; recorded in docs/paper-notes.md).

The law (derivation in :func:`backstepping_tracking_law`) is computed symbolically here; the
simulator compiles the returned expressions once.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import sympy as sp

from tsfault.errors import ExpressionError, InvalidValueError, ShapeError

__all__ = ["DEFAULT_K1", "DEFAULT_K2", "backstepping_tracking_law"]

#: Default position-error gain (our choice; the paper gives none).
DEFAULT_K1 = 5.0
#: Default velocity-error gain (our choice; the paper gives none).
DEFAULT_K2 = 5.0


def _gain(value: Any, what: str) -> sp.Number:
    """A validated gain as a sympy number (ints and sympy rationals stay exact)."""
    if isinstance(value, bool) or not isinstance(value, int | float | sp.Number):
        raise InvalidValueError(f"{what} is {value!r}; expected a real number > 0")
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise InvalidValueError(f"{what} is {v}; expected a finite number > 0")
    if isinstance(value, sp.Rational):
        return value
    if isinstance(value, int):
        return sp.Integer(value)
    return sp.Float(v)


def _symbols(values: Any, what: str) -> list[sp.Symbol]:
    try:
        items = list(values)
    except TypeError:
        raise InvalidValueError(f"{what} is {values!r}; expected a sequence of Symbols") from None
    for k, s in enumerate(items):
        if not isinstance(s, sp.Symbol):
            raise InvalidValueError(f"{what}[{k}] is {s!r}; expected a sympy Symbol")
    return items


def _matrix(value: Any, shape: tuple[int, int], what: str) -> sp.Matrix:
    try:
        mat = sp.Matrix(value)
    except (TypeError, ValueError, sp.SympifyError):
        raise ShapeError(f"{what} is {value!r}; expected a sympy Matrix {shape}") from None
    if mat.shape != shape:
        raise ShapeError(f"{what} has shape {mat.shape}; expected {shape}")
    return mat


def backstepping_tracking_law(
    M: Any,
    Cmat: Any,
    G: Any,
    q: Sequence[sp.Symbol],
    qd: Sequence[sp.Symbol],
    *,
    reference: Sequence[sp.Expr],
    t: sp.Symbol,
    k1: float = DEFAULT_K1,
    k2: float = DEFAULT_K2,
) -> tuple[sp.Expr, ...]:
    r"""Torque ``tau(q, q', t)`` that makes ``q`` track ``q_d(t)`` for plant (58).

    Parameters
    ----------
    M : sympy Matrix (n, n)
        Inertia matrix ``M(q)``, invertible on the region of interest.
    Cmat : sympy Matrix (n, n)
        Coriolis/centripetal matrix ``C(q, q')``.
    G : sympy Matrix (n, 1) or sequence of n expressions
        Gravity vector ``G(q)``.
    q, qd : sequences of n sympy Symbols
        Generalised coordinates ``q`` and velocities ``q'`` (e.g. the plant states
        ``x1, x2`` and ``x3, x4`` of Example 2).
    reference : sequence of n sympy expressions in ``t``
        Desired trajectory ``q_d(t)`` (twice differentiable), e.g. ``sin(0.5 t)``.
    t : sympy Symbol
        Time.
    k1, k2 : float > 0
        Gains (default :data:`DEFAULT_K1` = :data:`DEFAULT_K2` = 5, our choice).

    Returns
    -------
    tuple of n sympy expressions
        ``tau`` in the symbols ``q``, ``qd`` and ``t`` only.

    Notes
    -----
    With ``e1 = q - q_d``, the virtual velocity ``alpha = q_d' - k1 e1`` and
    ``e2 = q' - alpha``, the law is

    .. math::

        \tau = M(q)\,(\ddot q_d - k_1(\dot q - \dot q_d) - e_1 - k_2 e_2)
               + C(q, \dot q)\,\dot q + G(q).

    Why it works, for the exact model: ``e1' = q' - q_d' = e2 + alpha - q_d' = e2 - k1 e1``.
    Substituting ``tau`` into (58), ``M q'' = M(q_d'' - k1 (q' - q_d') - e1 - k2 e2)``, and
    since ``M`` is invertible ``q'' = q_d'' - k1 (q' - q_d') - e1 - k2 e2``. Then
    ``alpha' = q_d'' - k1 e1' = q_d'' - k1 (q' - q_d')``, so
    ``e2' = q'' - alpha' = -e1 - k2 e2``. For ``V = |e1|^2/2 + |e2|^2/2``,

    .. math::

        \dot V = e_1^T(e_2 - k_1 e_1) + e_2^T(-e_1 - k_2 e_2)
               = -k_1 |e_1|^2 - k_2 |e_2|^2 \le -2 \min(k_1, k_2)\, V,

    the cross terms ``e1^T e2`` cancelling (that is what the ``-e1`` in ``tau`` is for). Hence
    ``V`` decays exponentially and ``q -> q_d``, ``q' -> q_d'``. The closed-loop error
    dynamics ``[e1; e2]' = [[-k1 I, I], [-I, -k2 I]] [e1; e2]`` are linear and time-invariant.
    With an actuator fault ``mu`` the plant receives ``tau + mu`` and ``e2'`` gains
    ``M^{-1} mu``: the law does not reject faults, which is why the fault must be estimated.

    Raises
    ------
    ShapeError
        ``M``, ``Cmat``, ``G``, ``qd`` or ``reference`` do not match ``len(q)``.
    InvalidValueError
        Non-positive or non-finite gain, or ``q``/``qd``/``t`` not Symbols.
    ExpressionError
        ``M``, ``Cmat``, ``G`` contain symbols other than ``q``, ``qd``; ``reference`` contains
        symbols other than ``t``.
    """
    k1v = _gain(k1, "k1")
    k2v = _gain(k2, "k2")
    qs = _symbols(q, "q")
    qds = _symbols(qd, "qd")
    n = len(qs)
    if n == 0:
        raise ShapeError("q has length 0; expected >= 1 generalised coordinate")
    if len(qds) != n:
        raise ShapeError(f"qd has length {len(qds)}; expected {n} (one per coordinate in q)")
    if not isinstance(t, sp.Symbol):
        raise InvalidValueError(f"t is {t!r}; expected a sympy Symbol")
    if len(set(qs) | set(qds) | {t}) != 2 * n + 1:
        raise InvalidValueError("q, qd and t must be distinct symbols")
    m_mat = _matrix(M, (n, n), "M")
    c_mat = _matrix(Cmat, (n, n), "Cmat")
    g_vec = _matrix(G, (n, 1), "G")
    try:
        ref = [sp.sympify(r) if isinstance(r, int | float) else r for r in reference]
    except TypeError:
        raise ShapeError(f"reference is {reference!r}; expected {n} expressions") from None
    if len(ref) != n:
        raise ShapeError(f"reference has length {len(ref)}; expected {n} (one per coordinate)")
    for k, r in enumerate(ref):
        if not isinstance(r, sp.Expr):
            raise ExpressionError(f"reference[{k}] is {r!r}; expected a sympy expression in t")
        extra = sorted(s.name for s in r.free_symbols - {t})
        if extra:
            raise ExpressionError(
                f"reference[{k}] = {r} contains symbol(s) {extra}; expected only {t.name!r}"
            )
    allowed = set(qs) | set(qds)
    allowed_names = sorted(s.name for s in allowed)
    for what, mat in (("M", m_mat), ("Cmat", c_mat), ("G", g_vec)):
        extra = sorted(s.name for s in mat.free_symbols - allowed)
        if extra:
            raise ExpressionError(
                f"{what} contains symbol(s) {extra}; expected only {allowed_names}"
                " (substitute parameter values first)"
            )

    qv = sp.Matrix(qs)
    qdv = sp.Matrix(qds)
    r0 = sp.Matrix(ref)
    r1 = r0.diff(t)
    r2 = r1.diff(t)
    e1 = qv - r0
    alpha = r1 - k1v * e1
    e2 = qdv - alpha
    tau = m_mat * (r2 - k1v * (qdv - r1) - e1 - k2v * e2) + c_mat * qdv + g_vec
    return tuple(tau[k, 0] for k in range(n))
