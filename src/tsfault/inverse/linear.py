"""The inverse system of the T–S fuzzy form, paper (47)–(51), and the matrix ``Ā_i`` of (56).

For one linear system ``x' = A x + B v``, ``y = C x`` (``v = u + mu``, the input the plant
actually receives, (3)), the relative degree of output ``j`` is the smallest ``r_j`` with

    C^j A^k B = 0  for k = 0 .. r_j - 2,    C^j A^(r_j - 1) B != 0        (47)-(48)

(``C^j`` is row ``j`` of ``C``). Then ``y_j^(r_j) = C^j A^(r_j) x + C^j A^(r_j - 1) B v`` (49);
stacking the rows gives ``y^(r) = Γ x + D v`` (50) with the decoupling matrix ``D`` (p, m) and
``Γ`` (p, n), and if ``D`` is square and invertible

    v = D^-1 (y^(r) - Γ x),     mu = D^-1 (y^(r) - Γ x) - u                (51)

**More outputs than inputs** (p > m, beyond the paper). The inverse is built from a set ``T``
of ``q >= m`` outputs: the rows of (49)-(50) for ``j`` in ``T`` give ``y_T^(r) = Γ_T x + D_T v``
with ``D_T`` (q, m). ``T`` is the user's choice (``outputs``), by default every output. For
``q = m``, (51) with ``D_T^-1``: exactly the square system of the chosen outputs. For ``q > m``
and ``D_T`` of full column rank, the left inverse

    v = D_T^+ (y_T^(r) - Γ_T x),    D_T^+ = (D_T' D_T)^-1 D_T'            (51+)

(the Moore–Penrose pseudo-inverse, ``D_T^+ D_T = I_m``): exact whenever the derivatives obey
(50) (a noise-free run with exact derivatives), the least-squares ``v`` otherwise. Every
formula below then holds with ``D_T^+`` for ``D^-1`` (stored as ``Dinv``).

The paper writes ``D`` and ``Γ`` without a rule index (``C^j A^k B`` of the blended model).
Here they are computed **per rule** from ``(A_i, B_i, C_i)`` and blended with the weights
``h_i``: the rules must share one vector relative degree ``r`` (otherwise the stacked
derivative orders differ between rules and (50) has no common left-hand side), and

    Ā_i = A_i - B_i D_i^-1 Γ_i                                               (56)

is the matrix that appears in the estimation error (56) when rule ``i`` of the observer (52)
injects ``B_i mu_hat_i`` with its own estimate ``mu_hat_i = D_i^-1 (y_e^(r) - Γ_i x_hat) - u``
(53) (with the corrected sign of the OCR typo in (53)); the fault estimate reported is the
blend ``sum_i h_i mu_hat_i`` (:meth:`TSInverse.input_estimate`).

Affine local models (our extension, :class:`~tsfault.model.ts_model.TSModel` ``affine``):
for ``x' = A x + B v + a`` the derivatives below the relative degree gain constants,
``y_j^(k) = C^j A^k x + C^j A^(k-1) a`` (k < r_j), and (49) becomes
``y_j^(r_j) = C^j A^(r_j) x + C^j A^(r_j - 1) B v + C^j A^(r_j - 1) a``, so (50)-(51) read

    y^(r) = Γ x + D v + e,     v = D^-1 (y^(r) - Γ x - e),     e_j = C^j A^(r_j - 1) a

with the offset ``e`` per rule (:attr:`TSInverse.offset`). ``Ā_i`` of (56) is unchanged: the
offset enters the plant's inverse and the estimate (53) alike and cancels in the error.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import numpy as np

from tsfault._validate import freeze as _freeze
from tsfault.errors import InvalidValueError, NotApplicableError, ShapeError
from tsfault.model.scaling import balance
from tsfault.model.ts_model import TSModel

__all__ = [
    "TSInverse",
    "decoupling",
    "decoupling_offset",
    "inverse_outputs",
    "left_inverse",
    "relative_degree",
    "ts_inverse",
]


def _matrix(name: str, value) -> np.ndarray:
    try:
        m = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidValueError(f"{name} is not a numeric matrix: {value!r}") from None
    if m.ndim != 2:
        raise ShapeError(f"{name} has shape {m.shape}; expected a 2-D matrix")
    if not np.all(np.isfinite(m)):
        raise InvalidValueError(f"{name} has non-finite entries; expected finite numbers")
    return m


def _check_system(A, B, C) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    a, b, c = _matrix("A", A), _matrix("B", B), _matrix("C", C)
    n = a.shape[0]
    if a.shape != (n, n):
        raise ShapeError(f"A has shape {a.shape}; expected a square matrix (n, n)")
    if b.shape[0] != n:
        raise ShapeError(f"B has shape {b.shape}; expected ({n}, m)")
    if c.shape[1] != n:
        raise ShapeError(f"C has shape {c.shape}; expected (p, {n})")
    return a, b, c


def relative_degree(A, B, C, *, tol: float = 1e-9) -> tuple[int, ...]:
    """Vector relative degree ``(r_1, ..., r_p)`` of ``x' = A x + B v``, ``y = C x``, (47)-(48).

    ``A`` (n, n), ``B`` (n, m), ``C`` (p, n). ``r_j`` is the smallest ``r >= 1`` with
    ``||C^j A^(r-1) B|| > tol * ||C^j|| ||A||^(r-1) ||B||`` (spectral norms, so the ratio is
    at most 1 and ``tol`` is relative to the sizes of the matrices), evaluated on the balanced
    system ``(D_x⁻¹ A D_x, D_x⁻¹ B D_u, D_y⁻¹ C D_x)`` of :func:`tsfault.model.scaling.balance`
    (``C̃ Ã^k B̃ = D_y⁻¹ C A^k B D_u``: the same zeros, the same verdict in any units).

    Raises
    ------
    NotApplicableError
        Output ``j`` does not see the input within ``n`` steps (``C^j A^k B = 0`` for
        ``k < n``, hence for every ``k`` by Cayley–Hamilton): infinite relative degree.
    """
    a0, b0, c0 = _check_system(A, B, C)
    if not (np.isfinite(tol) and tol >= 0.0):
        raise InvalidValueError(f"tol is {tol!r}; expected a finite number >= 0")
    sc = balance(a0, b0, c0)
    a, b, c = sc.A(a0), sc.B(b0), sc.C(c0)
    n = a.shape[0]
    norm_a = float(np.linalg.norm(a, 2)) if a.size else 0.0
    norm_b = float(np.linalg.norm(b, 2)) if b.size else 0.0
    degrees = []
    for j in range(c.shape[0]):
        row = c[j]
        norm_c = float(np.linalg.norm(row))
        vec = row.copy()  # C^j A^k
        found = None
        for k in range(n):
            val = float(np.linalg.norm(vec @ b))
            scale = norm_c * norm_a**k * norm_b
            if val > 0.0 and val > tol * scale:
                found = k + 1
                break
            vec = vec @ a
        if found is None:
            raise NotApplicableError(
                f"output {j + 1} (C row {c0[j].tolist()}) never sees the input: "
                f"C^{j + 1} A^k B = 0 (relative to tol={tol:g}) for k = 0..{n - 1}; "
                "expected a finite relative degree <= n"
            )
        degrees.append(found)
    return tuple(degrees)


def decoupling(A, B, C, r) -> tuple[np.ndarray, np.ndarray]:
    """``(D, Γ)`` of (50): ``D`` (p, m) rows ``C^j A^(r_j-1) B``, ``Γ`` (p, n) rows ``C^j A^r_j``.

    ``r`` is the vector relative degree (length p, entries >= 1), so that
    ``y^(r) = Γ x + D v`` (49)-(50) for ``x' = A x + B v``, ``y = C x``.
    """
    a, b, c = _check_system(A, B, C)
    p, n = c.shape
    try:
        rr = tuple(int(k) for k in r)
    except (TypeError, ValueError):
        raise InvalidValueError(f"r is {r!r}; expected a sequence of {p} integers") from None
    if len(rr) != p:
        raise ShapeError(f"r has length {len(rr)}; expected {p} (one per output)")
    if any(k < 1 for k in rr):
        raise InvalidValueError(f"r is {rr}; expected every relative degree >= 1")
    d = np.zeros((p, b.shape[1]))
    gam = np.zeros((p, n))
    for j, k in enumerate(rr):
        vec = c[j] @ np.linalg.matrix_power(a, k - 1)
        d[j] = vec @ b
        gam[j] = vec @ a
    return d, gam


def decoupling_offset(A, C, a, r) -> np.ndarray:
    """Offset ``e`` (p,) of ``y^(r) = Γ x + D v + e`` for ``x' = A x + B v + a``: rows
    ``e_j = C^j A^(r_j - 1) a`` (zero for ``a = 0``). ``A`` (n, n), ``C`` (p, n), ``a`` (n,),
    ``r`` the vector relative degree (length p)."""
    a_mat, c = _matrix("A", A), _matrix("C", C)
    av = np.asarray(a, dtype=np.float64)
    if av.shape != (a_mat.shape[0],):
        raise ShapeError(f"a has shape {av.shape}; expected ({a_mat.shape[0]},)")
    return np.array(
        [c[j] @ np.linalg.matrix_power(a_mat, int(k) - 1) @ av for j, k in enumerate(r)]
    )


@dataclass(frozen=True, eq=False)
class TSInverse:
    """T–S inverse system (50)-(51) with the per-rule matrices of (56).

    Attributes
    ----------
    r : tuple of int, length q
        Common vector relative degree of every rule (of the outputs ``outputs``).
    D : array (L, q, m)
        Decoupling matrices ``D_i`` (rows ``C_i^j A_i^(r_j-1) B_i``, ``j`` in ``outputs``), (50).
    Gamma : array (L, q, n)
        ``Γ_i`` (rows ``C_i^j A_i^r_j``), (50).
    Dinv : array (L, m, q)
        ``D_i^-1`` (q = m), or the left inverse ``D_i^+`` (51+) (q > m).
    A_bar : array (L, n, n)
        ``Ā_i = A_i - B_i D_i^-1 Γ_i``, (56).
    C : array (L, p, n)
        The model's ``C_i`` (needed with ``A_bar`` for the gain design of (56)).
    cond : array (L,)
        Condition numbers of the balanced D̃_i = D_y⁻¹ D_i D_u (units-free).
    model_name : str
        Name of the model it was built from.
    offset : array (L, q)
        ``e_i`` (rows ``C_i^j A_i^(r_j-1) a_i``) of an affine model; zeros without ``a_i``.
    outputs : tuple of int, length q
        The 0-based outputs the inverse uses (every output unless chosen; ``q >= m``).
    """

    r: tuple[int, ...]
    D: np.ndarray
    Gamma: np.ndarray
    Dinv: np.ndarray
    A_bar: np.ndarray
    C: np.ndarray
    cond: np.ndarray
    model_name: str = ""
    offset: np.ndarray | None = None
    outputs: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        L, p = self.D.shape[0], self.D.shape[1]
        off = np.zeros((L, p)) if self.offset is None else np.asarray(self.offset, float)
        if off.shape != (L, p):
            raise ShapeError(
                f"offset has shape {off.shape}; expected ({L}, {p}) = (rules, outputs)"
            )
        object.__setattr__(self, "offset", _freeze(off))

    @property
    def is_affine(self) -> bool:
        """True when some rule has a non-zero offset ``e_i``."""
        return bool(np.any(self.offset != 0.0))

    @property
    def left(self) -> bool:
        """True for the left inverse (51+) of more outputs than inputs."""
        return self.D.shape[1] > self.D.shape[2]

    @property
    def order(self) -> int:
        """Highest derivative order ``a = max r_j`` the filter (45) must provide."""
        return max(self.r)

    @property
    def n_rules(self) -> int:
        return int(self.D.shape[0])

    def local_inputs(self, x, y_r) -> np.ndarray:
        """Per-rule inverse ``v_i = D_i^-1 (y^(r) - Γ_i x - e_i)``, (51); shape (L, m).

        ``x`` (n,), ``y_r`` (q,): entry ``k`` is ``y_j^(r_k)`` of output ``j = outputs[k]``.
        """
        xv = np.asarray(x, dtype=np.float64)
        yv = np.asarray(y_r, dtype=np.float64)
        n, p = self.Gamma.shape[2], self.Gamma.shape[1]
        if xv.shape != (n,):
            raise ShapeError(f"x has shape {xv.shape}; expected ({n},)")
        if yv.shape != (p,):
            raise ShapeError(f"y_r has shape {yv.shape}; expected ({p},)")
        resid = yv[None, :] - self.Gamma @ xv - self.offset  # (L, p)
        return np.einsum("imp,ip->im", self.Dinv, resid)

    def input_estimate(self, h, x, y_r) -> np.ndarray:
        """Blended inverse ``sum_i h_i D_i^-1 (y^(r) - Γ_i x - e_i)``; minus ``u`` is ``mu``, (53).

        ``h`` (L,), ``x`` (n,), ``y_r`` (p,); returns (m,).
        """
        hv = np.asarray(h, dtype=np.float64)
        if hv.shape != (self.n_rules,):
            raise ShapeError(f"h has shape {hv.shape}; expected ({self.n_rules},)")
        return hv @ self.local_inputs(x, y_r)


def inverse_outputs(outputs, p: int, m: int, name: str) -> tuple[int, ...]:
    """The outputs an inverse uses: ``outputs`` (0-based, distinct, at least ``m``) or, when
    ``None``, every output; NotApplicableError for fewer outputs than inputs."""
    sel = tuple(range(p)) if outputs is None else tuple(int(j) for j in outputs)
    if len(set(sel)) != len(sel) or any(not 0 <= j < p for j in sel):
        raise InvalidValueError(
            f"{name}: inverse outputs {list(sel)}; expected distinct indices in 0..{p - 1}"
        )
    if len(sel) < m:
        which = f"the {len(sel)} chosen output(s)" if outputs is not None else f"p = {p} outputs"
        raise NotApplicableError(
            f"{name}: the inverse (51) recovers m = {m} inputs from {which}: it needs at least "
            f"as many outputs as inputs (the decoupling matrix D must have full column rank m)"
        )
    return sel


def left_inverse(d: np.ndarray) -> np.ndarray:
    """``D^-1`` of a square ``D`` (q = m), else the left inverse ``(D' D)^-1 D'`` (51+)."""
    if d.shape[0] == d.shape[1]:
        return np.linalg.inv(d)
    return np.linalg.solve(d.T @ d, d.T)


def ts_inverse(
    model: TSModel, *, outputs=None, cond_max: float = 1e8, tol: float = 1e-9
) -> TSInverse:
    """Build the :class:`TSInverse` of ``model``, (47)-(51) and ``Ā_i`` of (56).

    ``outputs`` (0-based indices, at least ``m``): the outputs the inverse uses; ``None``:
    every output, with the left inverse (51+) when ``p > m`` (module doc).

    Raises
    ------
    NotApplicableError
        Fewer (chosen) outputs than inputs; a rule's output never sees the input; the rules
        have different vector relative degrees (the rules and their degrees are named); some
        ``D_i`` is rank-deficient or has condition number above ``cond_max`` (the rule,
        1-based, and its smallest singular value are named).
    """
    if not isinstance(model, TSModel):
        raise InvalidValueError(f"model is {type(model).__name__}; expected a TSModel")
    if not (np.isfinite(cond_max) and cond_max > 1.0):
        raise InvalidValueError(f"cond_max is {cond_max!r}; expected a finite number > 1")
    name = model.name or "T–S model"
    m = model.n_inputs
    sel = inverse_outputs(outputs, model.n_outputs, m, name)
    p = len(sel)
    C = [np.asarray(model.C[i])[list(sel)] for i in range(model.n_rules)]
    degrees = []
    for i in range(model.n_rules):
        try:
            degrees.append(relative_degree(model.A[i], model.B[i], C[i], tol=tol))
        except NotApplicableError as exc:
            raise NotApplicableError(f"{name}, rule {i + 1}: {exc}") from None
    groups: dict[tuple[int, ...], list[int]] = {}
    for i, rr in enumerate(degrees):
        groups.setdefault(rr, []).append(i + 1)
    if len(groups) > 1:
        parts = "; ".join(f"rules {rules}: r = {rr}" for rr, rules in groups.items())
        raise NotApplicableError(
            f"{name}: the rules have different vector relative degrees ({parts}); expected one "
            "common relative degree so that (50) stacks the same derivatives in every rule"
        )
    r = degrees[0]
    L, n = model.n_rules, model.n_states
    d = np.zeros((L, p, m))
    gam = np.zeros((L, p, n))
    dinv = np.zeros((L, m, p))
    abar = np.zeros((L, n, n))
    cond = np.zeros(L)
    off = np.zeros((L, p))
    sc = balance(model.A, model.B, np.stack(C))  # cond D̃_i in balanced units
    for i in range(L):
        d[i], gam[i] = decoupling(model.A[i], model.B[i], C[i], r)
        sv = np.linalg.svd(d[i] * (sc.u[None, :] / sc.y[:, None]), compute_uv=False)
        smin, smax = float(sv[-1]), float(sv[0])
        if smin == 0.0 or smax / smin > cond_max:
            cnd = np.inf if smin == 0.0 else smax / smin
            raise NotApplicableError(
                f"{name}, rule {i + 1}: the decoupling matrix D_{i + 1} = {d[i].tolist()} is "
                f"singular or ill-conditioned (balanced: smallest singular value {smin:.3e}, "
                f"condition number {cnd:.3e}); expected condition number <= cond_max = "
                f"{cond_max:g}"
            )
        cond[i] = smax / smin
        dinv[i] = left_inverse(d[i])
        abar[i] = model.A[i] - model.B[i] @ dinv[i] @ gam[i]
        if model.is_affine:
            affine = cast(np.ndarray, model.affine)  # TSModel.__post_init__ sets an array
            off[i] = decoupling_offset(model.A[i], C[i], affine[i], r)
    return TSInverse(
        r=r,
        D=_freeze(d),
        Gamma=_freeze(gam),
        Dinv=_freeze(dinv),
        A_bar=_freeze(abar),
        C=_freeze(np.array(model.C)),
        cond=_freeze(cond),
        model_name=name,
        offset=off,
        outputs=sel,
    )
