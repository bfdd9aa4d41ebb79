"""The Takagi–Sugeno fuzzy model, paper (3)–(6) and (11), with optional affine local models.

Rule ``i`` (paper numbering ``i + 1``; Python indices are 0-based, names in messages 1-based
as in the paper):

    IF z_1 is M_1^i and ... and z_q is M_q^i THEN  x' = A_i x + B_i u + B_i mu,  y = C_i x  (3)-(4)

and the global model blends the local ones with the weights ``h_i(z)`` of the premise (7):

    x' = sum_i h_i(z) [A_i x + B_i u + B_i mu]   (5)
    y  = sum_i h_i(z) C_i x                      (6)

Our extension (the paper has none): a constant term ``a_i`` per rule,
``x' = A_i x + B_i (u + mu) + a_i``, the first-order expansion of ``f`` at an operating point
that is not an equilibrium through the origin (:func:`tsfault.model.local.
jacobian_linearisation` with ``affine=True``). ``affine`` is zero by default, and every
consumer emits the term only when it is non-zero, so a model without it runs exactly the code
it ran before. With the observer's premises equal to the model's, ``a_i`` enters the plant's
T–S form and the observer identically and cancels in the estimation error: the error
dynamics, hence every LMI and gain design, are those of the model without it
(docs/paper-notes.md, "Affine local models").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import cast

import numpy as np

from tsfault._validate import freeze as _freeze
from tsfault.errors import InvalidValueError, ShapeError
from tsfault.model.membership import FuzzyPartition, MembershipFunction
from tsfault.model.premise import Premise, rule_index

__all__ = ["TSModel"]

#: Tolerance on ``|sum(h) - 1|`` accepted by :meth:`TSModel.blend`, paper (8).
WEIGHT_SUM_TOL = 1e-9


def _matrix(name: str, value) -> np.ndarray:
    """``value`` as a 2-D float64 array, else an error naming ``name``."""
    try:
        m = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidValueError(f"{name} is not a numeric matrix: {value!r}") from None
    if m.ndim != 2:
        raise ShapeError(f"{name} has shape {m.shape}; expected a 2-D matrix")
    return m


def _split_stack(name: str, value, *, allow_single: bool) -> tuple[list[np.ndarray], bool]:
    """Split a rule stack (array (L, r, c) or a sequence of L matrices) into its matrices.

    Returns the matrices and whether ``value`` was a single 2-D matrix (only if
    ``allow_single``).
    """
    if isinstance(value, np.ndarray):
        arr = value
    else:
        try:
            arr = np.array(value, dtype=np.float64)
        except (TypeError, ValueError):
            arr = None  # ragged: check the matrices one by one
    if arr is not None:
        if arr.ndim == 2 and allow_single:
            return [_matrix(name, arr)], True
        if arr.ndim != 3:
            expected = "(n_rules, rows, cols)" + (" or (rows, cols)" if allow_single else "")
            raise ShapeError(f"{name} has shape {arr.shape}; expected {expected}")
        items = list(arr)
    else:
        try:
            items = list(value)
        except TypeError:
            raise InvalidValueError(
                f"{name} is {type(value).__name__}; expected a stack of matrices"
            ) from None
    return [_matrix(f"{name}_{i}", item) for i, item in enumerate(items, start=1)], False


def _check_shapes(name: str, mats: list[np.ndarray], shape: tuple[int, int]) -> None:
    for i, m in enumerate(mats, start=1):
        if m.shape != shape:
            raise ShapeError(f"{name}_{i} has shape {m.shape}; expected {shape}")


def _check_finite(name: str, stack: np.ndarray) -> None:
    bad = np.argwhere(~np.isfinite(stack))
    if bad.size:
        i, r, c = (int(k) for k in bad[0])
        raise InvalidValueError(
            f"{name}_{i + 1} has the non-finite entry {stack[i, r, c]} at [{r}, {c}] "
            "(0-based); expected finite numbers"
        )


def _names(field_name: str, value, expected: int, what: str) -> tuple[str, ...] | None:
    if value is None:
        return None
    if isinstance(value, str):
        raise InvalidValueError(f"{field_name} is the string {value!r}; expected a sequence")
    names = tuple(str(v) for v in value)
    if len(names) != expected:
        raise ShapeError(f"{field_name} has {len(names)} names; expected {expected} ({what})")
    return names


def _vector(name: str, value, length: int) -> np.ndarray:
    try:
        v = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidValueError(f"{name} is {value!r}; expected numbers") from None
    if v.shape != (length,):
        raise ShapeError(f"{name} has shape {v.shape}; expected ({length},)")
    return v


def _affine_stack(value, n_rules: int, n: int) -> np.ndarray:
    """The constant terms ``a_i`` as a read-only (L, n) array; zeros for ``None``."""
    if value is None:
        return _freeze(np.zeros((n_rules, n)))
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidValueError(
            f"affine is {value!r}; expected numbers, (rules, states) = ({n_rules}, {n})"
        ) from None
    if arr.shape != (n_rules, n):
        raise ShapeError(
            f"affine has shape {arr.shape}; expected ({n_rules}, {n}) = (rules, states)"
        )
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        i, r = (int(k) for k in bad[0])
        raise InvalidValueError(
            f"affine term a_{i + 1} has the non-finite entry {arr[i, r]} at [{r}] (0-based); "
            "expected finite numbers"
        )
    return _freeze(arr)


@dataclass(frozen=True, eq=False)
class TSModel:
    """A T–S fuzzy model with ``L`` local linear models, paper (3)–(6).

    Parameters
    ----------
    A : array (L, n, n) or sequence of L matrices (n, n)
        Local state matrices ``A_i``.
    B : array (L, n, m) or sequence of L matrices (n, m)
        Local input matrices ``B_i``; the fault ``mu`` enters through ``B_i`` too, (3).
    C : array (L, p, n), sequence of L matrices (p, n), or one matrix (p, n) for every rule
        Local output matrices ``C_i``, (4).
    premise : Premise
        Premise variables, fuzzy sets and rule base; ``premise.n_rules`` must equal ``L``.
    name, state_names, input_names, output_names
        Optional labels; the name tuples have lengths n, m, p.
    affine : array (L, n), optional
        Constant terms ``a_i`` of the local models ``x' = A_i x + B_i (u + mu) + a_i`` (our
        extension; the paper's (3) has none). ``None`` (the default) stores zeros.

    Notes
    -----
    ``A``, ``B``, ``C``, ``affine`` are stored as read-only float64 copies.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    premise: Premise
    name: str = ""
    state_names: tuple[str, ...] | None = None
    input_names: tuple[str, ...] | None = None
    output_names: tuple[str, ...] | None = None
    affine: np.ndarray | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.premise, Premise):
            raise InvalidValueError(f"premise is {type(self.premise).__name__}; expected Premise")
        n_rules = self.premise.n_rules
        a_mats, _ = _split_stack("A", self.A, allow_single=False)
        b_mats, _ = _split_stack("B", self.B, allow_single=False)
        c_mats, c_single = _split_stack("C", self.C, allow_single=True)
        for label, mats in (("A", a_mats), ("B", b_mats)):
            if len(mats) != n_rules:
                raise ShapeError(
                    f"{label} has {len(mats)} matrices; expected {n_rules} (premise.n_rules)"
                )
        n = a_mats[0].shape[0]
        if a_mats[0].shape[1] != n:
            raise ShapeError(f"A_1 has shape {a_mats[0].shape}; expected ({n}, {n})")
        _check_shapes("A", a_mats, (n, n))
        if b_mats[0].shape[0] != n:
            raise ShapeError(
                f"B_1 has shape {b_mats[0].shape}; expected ({n}, {b_mats[0].shape[1]})"
            )
        m = b_mats[0].shape[1]
        _check_shapes("B", b_mats, (n, m))
        p = c_mats[0].shape[0]
        if c_single:
            if c_mats[0].shape != (p, n):
                raise ShapeError(f"C has shape {c_mats[0].shape}; expected ({p}, {n})")
            c_mats = c_mats * n_rules
        elif len(c_mats) != n_rules:
            raise ShapeError(
                f"C has {len(c_mats)} matrices; expected {n_rules} (premise.n_rules) "
                "or a single matrix"
            )
        _check_shapes("C", c_mats, (p, n))
        stacks = {}
        for label, mats in (("A", a_mats), ("B", b_mats), ("C", c_mats)):
            stack = np.stack(mats)
            _check_finite(label, stack)
            stacks[label] = _freeze(stack)
        for label, stack in stacks.items():
            object.__setattr__(self, label, stack)
        object.__setattr__(self, "affine", _affine_stack(self.affine, n_rules, n))
        object.__setattr__(self, "name", str(self.name))
        object.__setattr__(
            self, "state_names", _names("state_names", self.state_names, n, "n_states")
        )
        object.__setattr__(
            self, "input_names", _names("input_names", self.input_names, m, "n_inputs")
        )
        object.__setattr__(
            self, "output_names", _names("output_names", self.output_names, p, "n_outputs")
        )

    @classmethod
    def linear(
        cls,
        A,
        B,
        C,
        *,
        name: str = "",
        state_names=None,
        input_names=None,
        output_names=None,
        affine=None,
    ) -> TSModel:
        """One-rule model of the linear system ``x' = A x + B u + B mu (+ a)``, ``y = C x``.

        The premise is one variable ``"1"`` with a single set equal to 1 everywhere; ``affine``
        is the constant ``a`` (n,), zero by default.
        """
        always = MembershipFunction.trapezoid(
            -math.inf, -math.inf, math.inf, math.inf, label="always"
        )
        premise = Premise.grid(("1",), (FuzzyPartition("1", -1.0, 1.0, (always,)),))
        return cls(
            [_matrix("A", A)],
            [_matrix("B", B)],
            _matrix("C", C),
            premise,
            name=name,
            state_names=state_names,
            input_names=input_names,
            output_names=output_names,
            affine=None if affine is None else [_vector("affine", affine, len(_matrix("A", A)))],
        )

    # sizes --------------------------------------------------------------------------------
    @property
    def n_rules(self) -> int:
        """Number of rules ``L``."""
        return int(self.A.shape[0])

    @property
    def n_states(self) -> int:
        """State dimension ``n``."""
        return int(self.A.shape[1])

    @property
    def n_inputs(self) -> int:
        """Input (and fault) dimension ``m``."""
        return int(self.B.shape[2])

    @property
    def n_outputs(self) -> int:
        """Output dimension ``p``."""
        return int(self.C.shape[1])

    def local_matrices(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A_i, B_i, C_i)`` of rule ``i`` (0-based; the paper's rule ``i + 1``), read-only."""
        rule_index(i, self.n_rules)
        return self.A[i], self.B[i], self.C[i]

    @property
    def is_affine(self) -> bool:
        """True when some rule has a non-zero constant term ``a_i``."""
        return bool(np.any(self.affine != 0.0))

    def renamed(self, name: str) -> TSModel:
        """The same model under another name (every other field kept, the affine terms too)."""
        return replace(self, name=name)

    # blending -----------------------------------------------------------------------------
    def _weights(self, h) -> tuple[np.ndarray, np.ndarray]:
        """Validated ``h`` (L,) and the indices of the rules with ``h_i > 0``."""
        hv = _vector("h", h, self.n_rules)
        if not np.all(np.isfinite(hv)):
            raise InvalidValueError(f"h has non-finite entries {hv}; expected finite weights")
        if np.any(hv < 0.0):
            k = int(np.flatnonzero(hv < 0.0)[0])
            raise InvalidValueError(f"h[{k}] = {hv[k]:g}; expected weights >= 0 (paper (8))")
        total = float(np.sum(hv))
        if abs(total - 1.0) > WEIGHT_SUM_TOL:
            raise InvalidValueError(
                f"h sums to {total!r}; expected 1 within {WEIGHT_SUM_TOL:g} (paper (8))"
            )
        return hv, np.flatnonzero(hv > 0.0)

    def blend(self, h) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Blended ``(A(h), B(h), C(h)) = sum_i h_i (A_i, B_i, C_i)``, paper (11).

        ``h``: (L,), ``h_i >= 0``, ``sum h_i = 1`` within ``WEIGHT_SUM_TOL``. Returns new arrays
        (n, n), (n, m), (p, n); only rules with ``h_i > 0`` are used.
        """
        hv, active = self._weights(h)
        w = hv[active]
        return (
            np.tensordot(w, self.A[active], axes=1),
            np.tensordot(w, self.B[active], axes=1),
            np.tensordot(w, self.C[active], axes=1),
        )

    def blend_affine(self, h) -> np.ndarray:
        """Blended constant term ``sum_i h_i a_i`` (n,); zeros for a model without one."""
        hv, active = self._weights(h)
        return np.tensordot(hv[active], cast(np.ndarray, self.affine)[active], axes=1)

    def rhs(self, x, u, mu=None, *, h) -> np.ndarray:
        """State derivative ``sum_i h_i [A_i x + B_i u + B_i mu + a_i]``, paper (5) (+ ``a_i``).

        ``x``: (n,); ``u``, ``mu``: (m,) (``mu=None`` means no fault); ``h``: (L,). Returns (n,).
        """
        xv = _vector("x", x, self.n_states)
        uv = _vector("u", u, self.n_inputs)
        if mu is not None:
            uv = uv + _vector("mu", mu, self.n_inputs)
        hv, active = self._weights(h)
        out = np.zeros(self.n_states)
        for i in active:
            out += hv[i] * (self.A[i] @ xv + self.B[i] @ uv + cast(np.ndarray, self.affine)[i])
        return out

    def output(self, x, *, h) -> np.ndarray:
        """Output ``sum_i h_i C_i x``, paper (6). ``x``: (n,); ``h``: (L,). Returns (p,)."""
        xv = _vector("x", x, self.n_states)
        hv, active = self._weights(h)
        out = np.zeros(self.n_outputs)
        for i in active:
            out += hv[i] * (self.C[i] @ xv)
        return out

    # value semantics (fields are arrays) ----------------------------------------------------
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, TSModel):
            return NotImplemented
        return (
            np.array_equal(self.A, other.A)
            and np.array_equal(self.B, other.B)
            and np.array_equal(self.C, other.C)
            and np.array_equal(cast(np.ndarray, self.affine), cast(np.ndarray, other.affine))
            and self.premise == other.premise
            and self.name == other.name
            and self.state_names == other.state_names
            and self.input_names == other.input_names
            and self.output_names == other.output_names
        )

    def __hash__(self) -> int:
        return hash(
            (
                self.A.tobytes(),
                self.B.tobytes(),
                self.C.tobytes(),
                cast(np.ndarray, self.affine).tobytes(),
                self.premise,
                self.name,
                self.state_names,
                self.input_names,
                self.output_names,
            )
        )
