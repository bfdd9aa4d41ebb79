"""The nonlinear inverse system (37)-(40) of §3.2, used by strategy 1 (44) and Remark 4.

For the plant ``x' = f(x, v)``, ``y = h(x)`` with ``v = u + mu`` (2), the output derivatives are
repeated Lie derivatives along ``f``::

    y_j^(0) = h_j(x),   y_j^(k) = (d y_j^(k-1) / dx) f(x, v)

and ``r_j`` is the first ``k`` at which ``y_j^(k)`` depends on ``v`` (the systems ``S_k`` of
(38); the rank condition (39) becomes the invertibility of ``D(x)`` below). If the stacked top
derivatives are affine in ``v``,

    y^(r) = a(x) + D(x) v,     a(x) = y^(r)|_(v=0),   D(x) = d y^(r) / dv    (p x m)

and ``D(x)`` is invertible, the inverse (40) is ``v = g^-1(x, y^(r)) = D(x)^-1 (y^(r) - a(x))``
and the fault is ``mu = v - u`` (44), (46).

**More outputs than inputs** (p > m, beyond the paper): the inverse uses a set ``T`` of
``q >= m`` outputs (chosen, or every output), ``y_T^(r) = a_T(x) + D_T(x) v`` with ``D_T``
(q, m). For ``q = m`` it is (40) of the square system of those outputs; for ``q > m``, the left
inverse ``v = D_T(x)^+ (y_T^(r) - a_T(x))``, ``D_T^+ = (D_T' D_T)^-1 D_T'`` (51+ of
:mod:`tsfault.inverse.linear`), exact when the derivatives obey the equation (noise-free, exact
derivatives) and the least-squares ``v`` otherwise; ``D_T(x)`` must have full column rank on
the region.

The compiled loop evaluates the inverse on the input vector ``[x (n), d_0 (p), d_1 (p), ...,
d_a (p)]`` (``a = max r_j``; ``d_k`` the k-th filtered derivatives of (45), ``d_0 = y``), whose
symbols are :attr:`NonlinearInverse.input_symbols` (``y{j+1}_d{k}`` for output ``j``, order
``k``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import numpy as np
import sympy as sp

from tsfault.errors import InvalidValueError, NotApplicableError
from tsfault.inverse.linear import inverse_outputs, relative_degree
from tsfault.model.plant import NonlinearPlant
from tsfault.model.scaling import balance_model, equilibrate, relative_rank
from tsfault.model.tape import Tape, compile_tape
from tsfault.model.ts_model import TSModel
from tsfault.symbolic import budget

__all__ = [
    "NonlinearInverse",
    "derivative_symbol",
    "nonlinear_inverse",
    "rank_CB",
    "sample_region",
]

#: Half-width of the interval used for a state without (finite) bounds.
UNBOUNDED_HALF_WIDTH = 1.0


def derivative_symbol(j: int, k: int) -> sp.Symbol:
    """Symbol ``y{j+1}_d{k}`` of the k-th derivative of output ``j`` (0-based ``j``)."""
    return sp.Symbol(f"y{j + 1}_d{k}")


def sample_region(plant: NonlinearPlant, samples: int, seed: int | np.random.Generator = 0):
    """``samples`` points (samples, n) of the plant's declared region, uniform per state.

    A state with finite bounds ``(lo, hi)`` is sampled in ``[lo, hi]``; a state without bounds
    (``plant.bounds is None`` or both ends infinite) in ``[-1, 1]``; a half-bounded state in
    ``[lo, lo + 2]`` or ``[hi - 2, hi]``. The centre of the box is always the first point.
    ``seed`` is an int or a ``numpy.random.Generator``.
    """
    if isinstance(samples, bool) or not isinstance(samples, int | np.integer) or samples < 1:
        raise InvalidValueError(f"samples is {samples!r}; expected an integer >= 1")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    n = plant.n_states
    bounds = plant.bounds or tuple((-math.inf, math.inf) for _ in range(n))
    lo = np.empty(n)
    hi = np.empty(n)
    w = UNBOUNDED_HALF_WIDTH
    for k, (a, b) in enumerate(bounds):
        if math.isfinite(a) and math.isfinite(b):
            lo[k], hi[k] = a, b
        elif math.isfinite(a):
            lo[k], hi[k] = a, a + 2 * w
        elif math.isfinite(b):
            lo[k], hi[k] = b - 2 * w, b
        else:
            lo[k], hi[k] = -w, w
    pts = lo + (hi - lo) * rng.random((int(samples), n))
    pts[0] = 0.5 * (lo + hi)
    return pts


def _param_map(plant: NonlinearPlant) -> dict[sp.Symbol, sp.Float]:
    declared = set(plant.states) | set(plant.inputs) | set(plant.disturbances)
    symbols: set[sp.Symbol] = set()
    for e in (*plant.f, *plant.h, *(plant.f_disturbed or ())):
        symbols |= e.free_symbols
    return {
        s: sp.Float(plant.params[s.name])
        for s in symbols
        if s not in declared and s.name in plant.params
    }


def _cancel(mat: sp.Matrix, cheap: bool, what: str) -> sp.Matrix:
    """``mat`` with :func:`tsfault.symbolic.budget.cancel` on each entry (size-guarded: a large
    entry stays as it is and is evaluated numerically), if ``cheap``."""
    return mat.applyfunc(lambda e: budget.cancel(e, what)) if cheap else mat


def _inverse_matrix(d: sp.Matrix, cheap: bool) -> sp.Matrix:
    """``d^-1`` by the explicit 1x1 / 2x2 formula, the adjugate (3x3) or LU (larger)."""
    m = d.shape[0]
    if m == 1:
        out = sp.Matrix([[1 / d[0, 0]]])
    elif m in (2, 3):
        if m == 2:
            det = d[0, 0] * d[1, 1] - d[0, 1] * d[1, 0]
            adj = sp.Matrix([[d[1, 1], -d[0, 1]], [-d[1, 0], d[0, 0]]])
        else:
            det, adj = d.det(method="berkowitz"), d.adjugate()
        if cheap:
            det = budget.cancel(det, "inverse: det D(x)")
        out = adj / det
    else:
        budget.check_size(list(d), "inverse: LU solve of D(x)")
        out = d.LUsolve(sp.eye(m))
    return _cancel(out, cheap, "inverse: D(x)^-1")


def _left_inverse_matrix(d: sp.Matrix, cheap: bool) -> sp.Matrix:
    """``d^-1`` of a square ``d``, else the left inverse ``(d' d)^-1 d'`` (q > m, (51+))."""
    if d.shape[0] == d.shape[1]:
        return _inverse_matrix(d, cheap)
    gram = _cancel(d.T * d, cheap, "left inverse: D(x)' D(x)")
    return _cancel(_inverse_matrix(gram, cheap) * d.T, cheap, "left inverse: D(x)^+")


@dataclass(frozen=True, eq=False)
class NonlinearInverse:
    """Inverse ``v = D(x)^-1 (y^(r) - a(x))`` of a plant, (37)-(40); ``mu = v - u`` (44).

    Attributes
    ----------
    plant_name : str
    relative_degree : tuple of int, length q
        ``r_j`` per output the inverse uses (:attr:`outputs`).
    order : int
        ``a = max r_j``: the filter (45) must deliver derivatives up to order ``a``.
    states : tuple of sympy.Symbol, length n
    inputs : tuple of sympy.Symbol, length m
        The plant's input symbols, standing for ``v = u + mu`` in :attr:`lie_derivatives`.
    input_symbols : tuple of sympy.Symbol, length n + (a + 1) p
        ``[x_1..x_n, y1_d0..yp_d0, y1_d1..yp_d1, ..., y1_da..yp_da]``, the order in which the
        compiled loop passes ``[x, d_0, ..., d_a]``.
    exprs : tuple of sympy.Expr, length m
        ``v = g^-1(x, y, ..., y^(a))`` in :attr:`input_symbols` (parameters substituted); only
        ``x`` and the symbols of ``y_j^(r_j)`` occur.
    D_expr : sympy.ImmutableMatrix (q, m)
        Decoupling matrix ``D(x) = d y^(r) / dv``.
    a_expr : sympy.ImmutableMatrix (q, 1)
        ``a(x) = y^(r)`` at ``v = 0``.
    lie_derivatives : tuple (length q) of tuples of sympy.Expr
        ``(y_j^(0), ..., y_j^(r_j))`` in ``x`` and the plant's input symbols ``v``.
    min_singular_value : float
        Smallest singular value of ``D(x)`` over the checked samples.
    worst_point : array (n,)
        The sample where it occurred.
    outputs : tuple of int, length q
        The 0-based outputs the inverse uses (every output unless chosen); ``q > m``: the left
        inverse.
    disturbances : tuple of sympy.Symbol
        Known disturbance inputs ``d`` the inverse reads (the last entries of
        :attr:`input_symbols`); empty when the disturbances are unknown (the default).
    """

    plant_name: str
    relative_degree: tuple[int, ...]
    order: int
    states: tuple[sp.Symbol, ...]
    inputs: tuple[sp.Symbol, ...]
    input_symbols: tuple[sp.Symbol, ...]
    exprs: tuple[sp.Expr, ...]
    D_expr: sp.ImmutableMatrix
    a_expr: sp.ImmutableMatrix
    lie_derivatives: tuple[tuple[sp.Expr, ...], ...]
    min_singular_value: float
    worst_point: np.ndarray
    outputs: tuple[int, ...] = ()
    disturbances: tuple[sp.Symbol, ...] = ()

    @property
    def n_states(self) -> int:
        return len(self.states)

    @property
    def n_outputs(self) -> int:
        """The plant's number of outputs ``p`` (the derivatives the inverse is fed)."""
        fed = len(self.input_symbols) - self.n_states - len(self.disturbances)
        return fed // (self.order + 1)

    def tape(self) -> Tape:
        """The inverse compiled to a :class:`~tsfault.model.tape.Tape` on :attr:`input_symbols`."""
        return compile_tape(list(self.exprs), list(self.input_symbols))

    def evaluate(self, x, derivatives, d=None) -> np.ndarray:
        """``v`` (m,) at state ``x`` (n,) and ``derivatives`` (a + 1, p), row ``k`` = ``d_k``
        (and the known disturbances ``d``, if the inverse reads some).

        A convenience for tests and scripts (the loop uses :meth:`tape`).
        """
        xv = np.asarray(x, dtype=np.float64).reshape(-1)
        dv = np.asarray(derivatives, dtype=np.float64)
        shape = (self.order + 1, self.n_outputs)
        if xv.shape != (self.n_states,) or dv.shape != shape:
            raise InvalidValueError(
                f"evaluate got x {xv.shape}, derivatives {dv.shape}; expected "
                f"({self.n_states},) and {shape}"
            )
        dist = np.asarray(d if d is not None else np.zeros(len(self.disturbances)), dtype=float)
        if dist.shape != (len(self.disturbances),):
            raise InvalidValueError(
                f"evaluate got d {dist.shape}; expected ({len(self.disturbances)},)"
            )
        return self.tape()(np.concatenate([xv, dv.reshape(-1), dist]))


def nonlinear_inverse(
    plant: NonlinearPlant,
    *,
    max_order: int | None = None,
    samples: int = 2000,
    seed: int | np.random.Generator = 0,
    sv_tol: float = 1e-8,
    simplify: bool = True,
    outputs=None,
    known_disturbances: bool = False,
) -> NonlinearInverse:
    """The inverse system of ``plant``, (37)-(40) and Remark 4.

    ``outputs`` (0-based indices, at least ``m``): the outputs the inverse uses; ``None``:
    every output, with the left inverse (module doc) when ``p > m``.

    ``known_disturbances``: the plant's disturbance inputs ``d`` are measured; the Lie
    derivatives run along the whole ``f(x, v, d)`` (``plant.f_disturbed``) with ``d`` held
    constant (its derivatives are taken as zero: exact for a constant or piecewise-constant
    ``d`` between its jumps, an error of the order of ``d'`` otherwise) and the inverse reads
    ``d`` (:attr:`NonlinearInverse.disturbances`). Default: ``d`` unknown, the model at
    ``d = 0``.

    ``max_order`` (default ``n``) bounds the number of Lie derivatives per output. Dependence
    on ``v`` is structural (after sympy's automatic simplification): a dependence that
    vanishes identically but is not recognised shows up as a singular ``D(x)`` below.
    ``simplify`` applies ``sympy.cancel`` to ``det D``, the entries of ``D^-1`` and of
    ``D^-1 a`` (computed with the parameters still symbolic, so cancellation is exact), no
    full ``simplify``.

    ``D(x)`` is checked at ``samples`` points of the declared region (:func:`sample_region`:
    ``plant.bounds``, states without bounds in ``[-1, 1]``; seeded by ``seed``): it must be
    finite and of full rank ``min(p, m)`` relative to ``sv_tol`` after its rows and columns
    are equilibrated (:func:`tsfault.model.scaling.equilibrate`: the same verdict in any units).

    Raises
    ------
    NotApplicableError
        Fewer (chosen) outputs than inputs; a used output does not depend on the input within
        ``max_order`` derivatives;
        ``y^(r)`` is not affine in ``v`` (the input enters non-affinely); ``D(x)`` singular,
        ill-conditioned or not finite at a sample (the point and the value are named).
    """
    if not isinstance(plant, NonlinearPlant):
        raise InvalidValueError(f"plant is {type(plant).__name__}; expected a NonlinearPlant")
    name = plant.name
    n, m, p = plant.n_states, plant.n_inputs, plant.n_outputs
    if max_order is None:
        max_order = n
    if isinstance(max_order, bool) or not isinstance(max_order, int) or max_order < 1:
        raise InvalidValueError(f"max_order is {max_order!r}; expected an integer >= 1")
    if not (math.isfinite(sv_tol) and sv_tol > 0):
        raise InvalidValueError(f"sv_tol is {sv_tol!r}; expected a finite number > 0")
    sel = inverse_outputs(outputs, p, m, f"plant {name!r}")

    known = tuple(plant.disturbances) if known_disturbances else ()
    if known_disturbances and not known:
        raise NotApplicableError(
            f"plant {name!r} declares no disturbance inputs; a known disturbance needs one"
        )
    f = sp.Matrix(plant.f_known if known else plant.f)

    with budget.step("inverse: Lie derivatives"):
        chains = [_lie_chain(plant, j, f, max_order) for j in sel]
    with budget.step("inverse: D(x)^-1, a(x) and the check of D(x)"):
        return _build(plant, sel, chains, simplify, known, samples, seed, sv_tol)


def _build(plant, sel, chains, simplify, known, samples, seed, sv_tol) -> NonlinearInverse:
    """The inverse from the Lie derivative ``chains`` of the outputs ``sel``."""
    name, p = plant.name, plant.n_outputs
    v = tuple(plant.inputs)
    zero_v = {s: sp.Integer(0) for s in v}
    pmap = _param_map(plant)
    degrees = [len(c) - 1 for c in chains]
    top = sp.Matrix([c[-1] for c in chains])
    d_sym = top.jacobian(sp.Matrix(v))
    bad = sorted({s.name for s in d_sym.free_symbols & set(v)})
    if bad:
        rows = [sel[k] + 1 for k in range(len(sel)) if d_sym.row(k).free_symbols & set(v)]
        raise NotApplicableError(
            f"plant {name!r}: the input enters non-affinely: y^(r) of output(s) {rows} is not "
            f"affine in {bad} (d y^(r)/dv still depends on them); the inverse (40) in the form "
            "v = D(x)^-1 (y^(r) - a(x)) needs y^(r) = a(x) + D(x) v"
        )
    a_sym = top.xreplace(zero_v)

    dinv_sym = _left_inverse_matrix(d_sym, simplify)
    offset = _cancel(dinv_sym * a_sym, simplify, "inverse: D(x)^-1 a(x)")
    a_max = max(degrees)
    names = {s.name for s in (*plant.states, *v, *known)} | set(plant.params)
    dsyms = [[derivative_symbol(j, k) for j in range(p)] for k in range(a_max + 1)]
    clash = sorted({s.name for row in dsyms for s in row} & names)
    if clash:
        raise InvalidValueError(
            f"plant {name!r}: symbol name(s) {clash} clash with the derivative symbols "
            "y{j}_d{k}; expected states, inputs and parameters with other names"
        )
    top_syms = sp.Matrix([dsyms[r_j][j] for j, r_j in zip(sel, degrees, strict=True)])
    exprs = dinv_sym * top_syms - offset
    exprs = tuple(sp.sympify(e).xreplace(pmap) for e in exprs)
    d_num = sp.ImmutableMatrix(d_sym.xreplace(pmap))
    a_num = sp.ImmutableMatrix(a_sym.xreplace(pmap))
    lie = tuple(tuple(e.xreplace(pmap) for e in c) for c in chains)

    d_check = d_num.xreplace({s: 0 for s in known})  # checked at d = 0
    smin, worst = _check_decoupling(plant, d_check, samples=samples, seed=seed, sv_tol=sv_tol)
    inputs = tuple(plant.states) + tuple(s for row in dsyms for s in row) + known
    return NonlinearInverse(
        plant_name=name,
        relative_degree=tuple(degrees),
        order=a_max,
        states=tuple(plant.states),
        inputs=v,
        input_symbols=inputs,
        exprs=exprs,
        D_expr=d_num,
        a_expr=a_num,
        lie_derivatives=lie,
        min_singular_value=smin,
        worst_point=worst,
        outputs=sel,
        disturbances=known,
    )


def _lie_chain(plant: NonlinearPlant, j: int, f: sp.Matrix, max_order: int) -> list[sp.Expr]:
    """``[y_j, y_j', ..., y_j^(r_j)]``: Lie derivatives of output ``j`` along ``f`` up to the
    first that depends on the input (37)-(38); NotApplicableError if none within
    ``max_order``."""
    x, v = sp.Matrix(plant.states), set(plant.inputs)
    names = cast(tuple[str, ...], plant.output_names)  # NonlinearPlant.__post_init__ sets them
    chain = [plant.h[j]]
    for k in range(max_order):
        what = f"inverse: Lie derivative {k + 1} of output {names[j]}"
        budget.check_size(chain[-1], what)
        chain.append((sp.Matrix([chain[-1]]).jacobian(x) * f)[0, 0])
        if chain[-1].free_symbols & v:
            return chain
    raise NotApplicableError(
        f"plant {plant.name!r}: output {names[j]} = {plant.h[j]} does not depend on "
        f"the input {tuple(s.name for s in plant.inputs)} within {max_order} derivatives; "
        "expected a finite relative degree"
    )


def _check_decoupling(plant, d_num, *, samples, seed, sv_tol) -> tuple[float, np.ndarray]:
    """Smallest singular value of ``D(x)`` over the sampled region, and its point."""
    p, m = d_num.shape
    tape = compile_tape(list(d_num), list(plant.states))
    pts = sample_region(plant, samples, seed)
    smin_all, worst = math.inf, pts[0]
    for pt in pts:
        dv = tape(pt).reshape(p, m)
        where = ", ".join(f"{s.name}={val:.6g}" for s, val in zip(plant.states, pt, strict=True))
        if not np.all(np.isfinite(dv)):
            raise NotApplicableError(
                f"plant {plant.name!r}: the decoupling matrix D(x) is not finite at ({where}): "
                f"{dv.tolist()}; expected a finite invertible matrix on the declared region"
            )
        sv = np.linalg.svd(dv, compute_uv=False)
        if relative_rank(equilibrate(dv), sv_tol) < min(p, m):  # units-free (scaling.py)
            raise NotApplicableError(
                f"plant {plant.name!r}: the decoupling matrix D(x) is singular at ({where}): "
                f"smallest singular value {sv[-1]:.3e} (largest {sv[0]:.3e}); rank below "
                f"{min(p, m)} relative to {sv_tol:g} with its rows and columns equilibrated; "
                "the inverse (40) does not exist there"
            )
        if sv[-1] < smin_all:
            smin_all, worst = float(sv[-1]), pt
    worst = np.array(worst)
    worst.setflags(write=False)
    return smin_all, worst


def rank_CB(
    model_or_plant: TSModel | NonlinearPlant,
    *,
    tol: float = 1e-9,
    require: bool = True,
    samples: int = 200,
    seed: int | np.random.Generator = 0,
) -> int:
    """``rank(C B)``, Assumption 1 of strategy 1 (needs ``rank(C_i B_i) = m``).

    For a :class:`TSModel`: the smallest ``rank(C_i B_i)`` over the rules (singular values
    of the balanced ``C̃_i B̃_i`` above ``tol σ_max``: units-free). For a :class:`NonlinearPlant`:
    ``C B (x, v) = (dh/dx)(df/dv)`` (the coefficient of ``v`` in ``y'``), smallest rank over
    ``samples`` points of the declared region (:func:`sample_region`) with ``v`` uniform in
    ``[-1, 1]``.

    With ``require=True`` (default), a rank below ``m`` raises :class:`NotApplicableError`
    explaining that strategy 1 needs relative degree 1 and pointing to strategy 2.
    """
    if isinstance(model_or_plant, TSModel):
        model = model_or_plant
        label = model.name or "T–S model"
        m = model.n_inputs
        ranks = []
        sc = balance_model(model)  # the rank of the balanced C̃_i B̃_i: units-free
        for i in range(model.n_rules):
            cb = model.C[i] @ model.B[i]
            ranks.append(relative_rank(cb * (sc.u[None, :] / sc.y[:, None]), tol))
        rank = min(ranks)
        where = f"rule {ranks.index(rank) + 1}"
        try:
            rdeg = relative_degree(model.A[0], model.B[0], model.C[0])
        except NotApplicableError:
            rdeg = None
    elif isinstance(model_or_plant, NonlinearPlant):
        plant = model_or_plant
        label = plant.name
        m = plant.n_inputs
        _fx, fu, hx = plant.jacobian_exprs()
        cb_expr = hx * fu
        tape = compile_tape(list(cb_expr), list(plant.states) + list(plant.inputs))
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        pts = sample_region(plant, samples, rng)
        vs = rng.uniform(-1.0, 1.0, (pts.shape[0], m))
        rank = m
        where = "everywhere sampled"
        for pt, vv in zip(pts, vs, strict=True):
            cb = tape(np.concatenate([pt, vv])).reshape(plant.n_outputs, m)
            if not np.all(np.isfinite(cb)):
                continue
            rk = relative_rank(equilibrate(cb), tol)
            if rk < rank:
                rank = rk
                where = "first at x = " + np.array2string(pt, precision=4)
        rdeg = None
    else:
        raise InvalidValueError(
            f"rank_CB got {type(model_or_plant).__name__}; expected a TSModel or a NonlinearPlant"
        )
    if require and rank < m:
        extra = f" (the relative degree is r = {rdeg})" if rdeg is not None else ""
        raise NotApplicableError(
            f"{label}: strategy 1 (sliding mode observer + inverse, Section 3, Assumption 1) "
            f"needs relative degree 1, i.e. rank(C B) = m = {m}; here rank(CB) = {rank} "
            f"({where}){extra}. Use strategy 2, the inverse-based observer of Section 4, "
            'which handles higher relative degree: in TOML, set kind = "s2" in [estimator]; '
            "in Python, tsfault.estimators.inverse_observer.NonlinearInverseObserver."
        )
    return rank
